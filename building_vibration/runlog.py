# Copyright 2026 building_vibration developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Runs as MCAP logs: the offline writer and the readers of recorded runs.

:func:`write_run` writes what a live run records by default - ``/excitation``,
``/state``, the two bodies' accelerations, the two IMUs and ``/modal`` - with the same
types, channel metadata and payload bytes as the nodes (:mod:`building_vibration.cdr`
templates), at batch speed.  Header stamps are simulated time from 0 (as a
faster-than-real-time live run under /clock); log and publish times are ``start_ns``
plus the sample time, so a replay keeps the timing.

:func:`read_excitation` and :func:`read_run` decode a recorded run (from this package's
nodes, its offline writer, or any writer of the same message layouts) into arrays.
No ROS import.
"""

from __future__ import annotations

import json
import os
import time
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from building_vibration.bag import BagError, BagWriter, read_bag
from building_vibration.cdr import (
    CdrError,
    ImuBatch,
    JointStateBatch,
    VectorPairBatch,
    decode_joint_state,
    decode_string,
    encode_string,
)
from building_vibration.sensors import BODIES, body_accelerations, sensor_records
from building_vibration.topics import (
    ACCEL_FRAMES,
    EXCITATION_CHANNELS,
    IMU_FRAMES,
    STATE_NAMES,
    TOPICS,
    absolute,
)

__all__ = ["write_run", "RunRecord", "read_excitation", "read_run", "modal_json",
           "default_run_dir"]


def default_run_dir(parent: str | os.PathLike = ".", prefix: str = "building_vibration"
                    ) -> str:
    """A timestamped run directory name, rosbag2 style (prefix_YYYY_MM_DD-HH_MM_SS)."""
    return os.path.join(os.fspath(parent), time.strftime(f"{prefix}_%Y_%m_%d-%H_%M_%S"))


def modal_json(modal) -> str:
    """The ``modal`` topic's JSON text of a modal analysis (the simulator publishes it)."""
    return json.dumps(modal.summary())


def _add(writer: BagWriter, name: str) -> str:
    topic = TOPICS[name]
    full = absolute(name)
    writer.add_topic(full, topic.type, [topic.qos])
    return full


def write_run(directory: str | os.PathLike, rate: float, *,
              excitation: NDArray[np.float64] | None = None,
              response: NDArray[np.float64] | None = None,
              effort: NDArray[np.float64] | None = None, tower_height: float = 0.0,
              modal=None, excitation_payloads: list[bytes] | None = None,
              start_ns: int | None = None, compression: str = "zstd",
              custom_data: dict | None = None, progress=None,
              file_name: str | None = None) -> BagWriter:
    """
    Write an offline run directory.

    Parameters
    ----------
    directory : path-like
        New run directory.
    rate : float
        Sample rate [Hz].
    excitation : (N, 6) or (N, 8) ndarray, optional
        Input samples (the excitation channels, :data:`EXCITATION_CHANNELS`, SI).
    response : (N, 18) ndarray, optional
        [q, q', q''] per sample; writes ``state`` (position, velocity, and ``effort``),
        the two bodies' ``<body>/accel`` and the IMUs (needs ``tower_height``).
    effort : (N, 6) ndarray, optional
        The state's effort: soil reactions and connection forces [N, N m]
        (:meth:`building_vibration.structure.ReactionModel.forces`); required with
        ``response``.
    tower_height : float
        c [m], the roof IMU's lever.
    modal : ModalAnalysis, optional
        Written once on ``modal``.
    excitation_payloads : list of bytes, optional
        Recorded excitation messages to copy unchanged instead of encoding ``excitation``.
    start_ns : int, optional
        Log time of sample 0 [ns since the epoch] (default: now).
    progress : callable, optional
        Called with a number of messages written (a progress bar's update).
    file_name : str, optional
        The name the files' metadata give them (when written under a temporary name).

    Returns
    -------
    BagWriter
        The closed writer (topics and counts).
    """
    start = time.time_ns() if start_ns is None else int(start_ns)
    dt_ns = 1e9 / rate
    writer = BagWriter(directory, compression=compression, flush_interval=0.0,
                       file_name=file_name,
                       custom_data={"source": "building-vibration offline",
                                    "rate_hz": f"{rate:.17g}", **(custom_data or {})})
    tick = progress or (lambda n: None)
    try:
        lengths = [len(x) for x in (excitation_payloads, excitation, response)
                   if x is not None]
        if not lengths:
            raise ValueError("write_run: nothing to write (no excitation and no response)")
        n = lengths[0]
        stamps = np.round(np.arange(n) * dt_ns).astype(np.int64)
        log_times = (start + stamps).tolist()
        streams: list[tuple[str, list[bytes]]] = []
        if modal is not None:
            full = _add(writer, "modal")
            writer.write(full, encode_string(modal_json(modal)), start, start)
        if excitation_payloads is not None:
            streams.append((_add(writer, "excitation"), excitation_payloads))
        elif excitation is not None:
            names = EXCITATION_CHANNELS[:excitation.shape[1]]
            batch = JointStateBatch(names, (len(names), 0, 0))
            streams.append((_add(writer, "excitation"), batch.encode(stamps, excitation)))
        if response is not None:
            if effort is None:
                raise ValueError("write_run: response needs its effort (N, 6)")
            batch = JointStateBatch(STATE_NAMES, (6, 6, 6))
            streams.append((_add(writer, "state"), batch.encode(
                stamps, response[:, :6], response[:, 6:12], effort)))
            for body, frame in ACCEL_FRAMES.items():
                linear, angular = body_accelerations(response, body)
                streams.append((_add(writer, f"{body}/accel"), VectorPairBatch(frame).encode(
                    stamps, linear, angular)))
            for sensor, frame in IMU_FRAMES.items():
                accel, gyro, quat = sensor_records(response, tower_height, sensor)
                streams.append((_add(writer, f"{sensor}/imu"), ImuBatch(frame).encode(
                    stamps, quat, gyro, accel)))
        # Interleave the topics sample by sample, as a live recording is ordered (a
        # replay publishes in file order at the log times).
        block = 4096
        for k in range(0, n, block):
            times = log_times[k:k + block]
            writer.write_interleaved([(topic, payloads[k:k + block])
                                      for topic, payloads in streams], times)
            tick(len(times) * len(streams))
    finally:
        writer.close()
    return writer


class RunRecord(NamedTuple):
    """A decoded run: sample times [s] from the first stamp and the arrays of each topic."""

    rate: float
    t: NDArray[np.float64]
    excitation: NDArray[np.float64] | None   # (N, channels)
    excitation_names: list[str]
    state: NDArray[np.float64] | None        # (N, 18) [q, q', q''] (q'' from <body>/accel)
    state_t: NDArray[np.float64] | None
    effort: NDArray[np.float64] | None       # (N, 6) soil reactions, connection forces
    imu: dict[str, dict[str, NDArray[np.float64]]]
    modal: dict | None
    counts: dict[str, int]
    problems: list[str]


def _joint_states(payloads: list[bytes], topic: str) -> tuple[NDArray[np.int64],
                                                             list[str], NDArray]:
    if not payloads:
        raise BagError(f"{topic}: no messages")
    first = decode_joint_state(payloads[0])
    widths = (len(first.position), len(first.velocity), len(first.effort))
    batch = JointStateBatch(first.names, widths, first.frame_id)
    try:
        stamps, arrays = batch.decode(payloads)
    except CdrError as exc:
        raise BagError(f"{topic}: {exc}") from None
    values = np.hstack([arrays[k] for k in ("position", "velocity", "effort") if k in arrays])
    return stamps, first.names, values


def _rate(stamps: NDArray[np.int64], topic: str) -> float:
    if len(stamps) < 2:
        raise BagError(f"{topic}: needs at least 2 messages to give a sample rate")
    steps = np.diff(stamps)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise BagError(f"{topic}: stamp of message {k + 1} does not advance")
    dt = float(np.median(steps))
    if np.any(np.abs(steps - dt) > max(2.0, 1e-6 * dt)):
        k = int(np.argmax(np.abs(steps - dt) > max(2.0, 1e-6 * dt)))
        raise BagError(f"{topic}: stamps are not uniform (step {int(steps[k])} ns after "
                       f"message {k}, typical {dt:.0f} ns): a sample is missing")
    return 1e9 / dt


def read_excitation(path: str | os.PathLike, topic: str = "/excitation"
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], list[bytes]]:
    """
    The excitation of a recorded run: t (N,) [s], u (N, 6) SI, and the raw payloads.

    Raises
    ------
    BagError
        For a file without the topic, with another layout, or with missing samples.
    """
    contents = read_bag(path)
    payloads = [m.data for m in contents.by_topic(topic)]
    if topic not in contents.topics:
        raise BagError(f"{path}: no {topic} topic (topics: "
                       f"{', '.join(sorted(contents.topics)) or 'none'})")
    stamps, names, values = _joint_states(payloads, topic)
    if list(names[:6]) != list(EXCITATION_CHANNELS[:6]):
        raise BagError(f"{topic}: joint names {names[:6]}; expected "
                       f"{list(EXCITATION_CHANNELS[:6])}")
    _rate(stamps, topic)  # uniform, nothing missing
    t = (stamps - stamps[0]) / 1e9
    return t, values[:, :6], payloads


def _accelerations(groups: dict[str, list[bytes]], stamps: NDArray[np.int64],
                   state: NDArray[np.float64], problems: list[str]) -> None:
    """Fill state[:, 12:18] from /foundation/accel and /tower/accel, matched by stamp."""
    for body, frame in ACCEL_FRAMES.items():
        topic = f"/{body}/accel"
        payloads = groups.get(topic)
        if not payloads:
            problems.append(f"{topic}: not recorded (its accelerations are NaN)")
            continue
        try:
            acc_stamps, arrays = VectorPairBatch(frame).decode(payloads)
        except CdrError as exc:
            problems.append(f"{topic}: {exc}")
            continue
        where = np.searchsorted(stamps, acc_stamps)
        ok = (where < len(stamps)) & (stamps[np.minimum(where, len(stamps) - 1)] == acc_stamps)
        k = 3 * BODIES[body]
        rows = where[ok]
        state[rows, 12 + k] = arrays["first"][ok, 2]
        state[rows, 12 + k + 1] = arrays["first"][ok, 1]
        state[rows, 12 + k + 2] = -arrays["second"][ok, 0]
        if len(rows) < len(stamps):
            problems.append(f"{topic}: {len(stamps) - len(rows)} of {len(stamps)} states "
                            f"without an acceleration (NaN)")


def read_run(path: str | os.PathLike, progress=None) -> RunRecord:
    """Decode every run topic found (excitation, state, IMUs, modal) of a log."""
    contents = read_bag(path, progress)
    counts = {name: info.message_count for name, info in contents.topics.items()}
    groups: dict[str, list[bytes]] = {}
    for m in contents.messages:
        groups.setdefault(m.topic, []).append(m.data)
    problems = list(contents.problems)
    exc = exc_names = state = state_t = effort = None
    rate = 0.0
    t = np.zeros(0)
    if groups.get("/excitation"):
        stamps, exc_names, exc = _joint_states(groups["/excitation"], "/excitation")
        t = (stamps - stamps[0]) / 1e9
        rate = _rate(stamps, "/excitation") if len(stamps) > 1 else 0.0
    if groups.get("/state"):
        stamps, _, values = _joint_states(groups["/state"], "/state")
        state_t = (stamps - stamps[0]) / 1e9
        effort = values[:, 12:18] if values.shape[1] >= 18 else None
        state = np.full((len(values), 18), np.nan)
        state[:, :12] = values[:, :12]
        _accelerations(groups, stamps, state, problems)
        if len(stamps) > 1:
            steps = np.diff(stamps)
            rate = rate or 1e9 / float(np.median(steps))
            gaps = int(np.sum(np.round(steps * rate / 1e9) - 1))
            if gaps:
                problems.append(f"/state: {gaps} samples missing in the record")
    imu = {}
    for sensor, frame in IMU_FRAMES.items():
        payloads = groups.get(f"/{sensor}/imu")
        if payloads:
            try:
                stamps, arrays = ImuBatch(frame).decode(payloads)
            except CdrError as exc_:
                problems.append(f"/{sensor}/imu: {exc_}")
                continue
            imu[sensor] = {"t": (stamps - stamps[0]) / 1e9, "stamp_ns": stamps, **arrays}
    modal = None
    if groups.get("/modal"):
        try:
            modal = json.loads(decode_string(groups["/modal"][-1]))
        except (CdrError, ValueError) as exc_:
            problems.append(f"/modal: {exc_}")
    return RunRecord(rate, t, exc, list(exc_names or []), state, state_t, effort, imu, modal,
                     counts, problems)


def imu_channels(record: RunRecord) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """
    The identification's sensor channels of a decoded run: stamps [ns] and (N, 6).

    From the two IMU topics, paired by stamp (a stamp only one IMU has is left out).

    Raises
    ------
    BagError
        When the log does not have both IMU topics.
    """
    from building_vibration.oma import channels_from_imu
    roof, foundation = record.imu.get("roof"), record.imu.get("foundation")
    if roof is not None and foundation is not None:
        common, i, j = np.intersect1d(roof["stamp_ns"], foundation["stamp_ns"],
                                      return_indices=True)
        if len(common) < 2:
            raise BagError("the /roof/imu and /foundation/imu stamps have fewer than 2 in "
                           "common")
        return common.astype(np.int64), channels_from_imu(roof["linear_acceleration"][i],
                                         roof["angular_velocity"][i],
                                         foundation["linear_acceleration"][j],
                                         foundation["angular_velocity"][j])
    raise BagError("the log has no /roof/imu and /foundation/imu topics (record them: "
                   "record_topics): nothing to identify from")
