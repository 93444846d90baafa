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
The batched excitation link and the pre-serialised per-sample messages (no ROS).

Faster than real time one message per sample is what limits the pipeline: rclpy spends
about 150-200 us of CPU on every message it delivers to a callback.  The excitation node
can therefore hand the simulator ``k`` samples per message on the internal topic
``excitation/batch`` (excitation parameter ``batch``, simulator parameter
``input_batches``; whenever the real-time factor is not 1 the runner uses the samples of
10 ms of wall time, at least 10: :func:`link_batch`).  It
is a sensor_msgs/JointState whose

- ``header.stamp`` is the first sample's stamp,
- ``name`` are the excitation channels (:data:`~building_vibration.topics.
  EXCITATION_CHANNELS`),
- ``position`` the k x len(name) samples, row after row (SI),
- ``effort`` each sample's stamp less the first [ns] (exact integers as float64),
- ``velocity`` empty.

A simulator reading batches answers in kind: besides its per-sample topics it publishes
``state/batch``, the same layout with the :data:`STEP_COLUMNS` of each step, which a
monitor with ``input_batches`` reads instead of ``state`` and the IMUs (it records the
per-sample messages rebuilt from the batches here, the same bytes).

Every other topic stays one message per sample, for every reader: the excitation node
still publishes ``excitation`` and ``wind/load``, the simulator ``state``, the IMUs and
the accelerations.  Those they publish as CDR bytes built here in numpy for the whole
batch at once (the encoders of :mod:`building_vibration.cdr`: the bytes Fast DDS carries
for the same messages, and what rclpy deserialises from them equals the messages the
per-sample path publishes; tested), which saves rclpy's per-message conversion.
See docs/realtime.md.
"""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from building_vibration.cdr import (
    CdrError,
    ImuBatch,
    JointStateBatch,
    JointStateData,
    JointStateDecoder,
    VectorPairBatch,
    decode_joint_state,
    encode_joint_state,
)
from building_vibration.topics import (
    ACCEL_FRAMES,
    IMU_FRAMES,
    OUTPUT,
    STATE_NAMES,
    WIND_LOAD_FRAME,
)

__all__ = ["BATCH_TOPIC", "STATE_BATCH_TOPIC", "STEP_COLUMNS", "MAX_BATCH", "TAIL_S", "EXECUTORS",
           "OFF_REAL_TIME_BATCH", "OFF_REAL_TIME_BATCH_S", "REAL_TIME_BATCH_S", "AUTO_BATCH_MAX",
           "link_batch", "excitation_batch",
           "link_parameters", "encode_batch", "decode_batch", "ExcitationPayloads",
           "StepPayloads", "InputReader", "encode_batches", "BatchCollector", "InProcessLink",
           "QueuedReader"]

#: the internal topic of the batched link (relative to the nodes' namespace)
BATCH_TOPIC = "excitation/batch"
#: the simulator's batched output for a monitor with ``input_batches``
STATE_BATCH_TOPIC = "state/batch"
#: the most samples one batch message may carry
MAX_BATCH = 1000
#: the fewest samples of an automatic batch (off real time, and the monitor's in real
#: time): at 4,000 samples/s one message per sample lost most samples here, ten per
#: message none (README, Benchmarks)
OFF_REAL_TIME_BATCH = 10
#: off real time a batch holds the samples of this much wall time [s] (at least
#: OFF_REAL_TIME_BATCH): each message costs the middleware and the executors about the
#: same whatever it carries, so at 200 Hz x50 (10,000 samples/s, recording) batches of
#: 10 held the excitation and simulator process to 31x; of 100 (10 ms), none lost at
#: 50x (README, Benchmarks)
OFF_REAL_TIME_BATCH_S = 0.01
#: in real time the monitor's batches (excitation/batch, and state/batch, which the
#: simulator sends 50 ms after its first step) hold this much time [s]: the monitor's
#: executor wakes once a message, and rebuilding its wait set cost more than half of
#: its CPU at 1 kHz with batches of 10 (py-spy; README, Benchmarks)
REAL_TIME_BATCH_S = 0.05
#: the most samples an automatic batch holds: the per-sample topics' publishers keep
#: 200 messages (topics.OUTPUT), and a batch's steps are published at once
AUTO_BATCH_MAX = OUTPUT.depth
_EXACT_NS = 2 ** 53  # offsets up to this are exact in float64


def link_batch(rate: float, real_time_factor: float, requested: int | None = None) -> int:
    """
    Samples per message on the link: ``requested``, else 1 in real time.

    Off real time: the samples of :data:`OFF_REAL_TIME_BATCH_S` of wall time at ``rate``
    [Hz] x ``real_time_factor``, at least :data:`OFF_REAL_TIME_BATCH` and at most
    :data:`AUTO_BATCH_MAX` (200 Hz x20: 40; x50: 100).
    """
    if requested is not None:
        return int(requested)
    if real_time_factor == 1.0:
        return 1
    return _samples_in(rate * real_time_factor * OFF_REAL_TIME_BATCH_S)


def _samples_in(samples: float) -> int:
    """An automatic batch of about ``samples``: at least 10, at most AUTO_BATCH_MAX."""
    return min(AUTO_BATCH_MAX, max(OFF_REAL_TIME_BATCH, math.ceil(samples - 1e-9)))


#: the longest a simulator collecting steps for state/batch (``output_batch``) holds the
#: last steps of a stream before it sends them [s] (a timer of this period: each wake
#: costs rclpy ~2 ms on a slow day); the runner waits this long after the stream ends
TAIL_S = 1.0
#: the executors a node can spin (nodes.common.run_node); the first is the default (here,
#: beside the links, so that the CLI's parser gets it without the node parameter tables)
EXECUTORS = ("single", "events")


def excitation_batch(rate: float, real_time_factor: float) -> int:
    """
    The excitation node's ``batch`` 0 (automatic).

    In real time only the monitor reads the batches: the samples of
    :data:`REAL_TIME_BATCH_S` (10 at 200 Hz, 50 at 1 kHz); off real time the simulator
    too, :func:`link_batch` (10 ms of wall time a message).
    """
    if real_time_factor == 1.0:
        return _samples_in(rate * REAL_TIME_BATCH_S)
    return link_batch(rate, real_time_factor)


def link_parameters(real_time_factor: float, requested: int | None = None
                    ) -> dict[str, dict[str, int | bool]]:
    """
    The link's ROS parameters of each node ({node: {parameter: value}}).

    Off real time, or with ``requested`` k > 1: excitation -> simulator -> monitor all in
    batches (of k; by default the excitation node's ``batch`` 0, which it resolves by
    :func:`excitation_batch` from its rate: 10 ms of wall time, at least 10).  In real
    time by default the simulator reads one sample a message (its latency) while the
    monitor reads the batches (``state/batch`` collected by the simulator,
    ``excitation/batch``): a monitor reading every per-sample topic is what costs most
    CPU at 1 kHz.  ``requested`` 1: one message per sample everywhere.
    """
    if requested is None:
        batched = real_time_factor != 1.0
        # automatic: excitation_batch; in real time the simulator sends state/batch
        # 50 ms after its first step (below 4 kHz a batch is never full)
        return {"excitation": {"batch": 0},
                "simulator": {"input_batches": batched,
                              "output_batch": 0 if batched else AUTO_BATCH_MAX},
                "monitor": {"input_batches": True}}
    batch = int(requested)
    return {"excitation": {"batch": batch},
            "simulator": {"input_batches": batch > 1, "output_batch": 0},
            "monitor": {"input_batches": batch > 1}}


def encode_batch(stamps_ns: ArrayLike, names: Sequence[str], rows: ArrayLike) -> bytes:
    """
    The CDR payload of one batch message.

    Parameters
    ----------
    stamps_ns : (k,) array_like of int
        The samples' stamps [ns], strictly increasing.
    names : sequence of str
        The channels.
    rows : (k, len(names)) array_like
        The samples (SI).
    """
    stamps = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
    values = np.asarray(rows, dtype=float).reshape(len(stamps), len(names))
    listed = stamps.tolist()  # (checked as a list: see decode_batch)
    if not 0 < len(listed) <= MAX_BATCH or listed[-1] - listed[0] >= _EXACT_NS or \
            not all(a < b for a, b in zip(listed, listed[1:])):
        raise CdrError(f"a batch carries 1 to {MAX_BATCH} samples with increasing stamps "
                       f"within {_EXACT_NS} ns of the first; got {len(stamps)}")
    return encode_joint_state(listed[0], names, values, (),
                              (stamps - listed[0]).astype(float))


def decode_batch(payload: bytes, decode: Callable[[bytes], JointStateData] = decode_joint_state
                 ) -> tuple[NDArray[np.int64], list[str], NDArray[np.float64]]:
    """
    Stamps (k,) [ns], channel names and samples (k, len(names)) of one batch payload.

    ``decode`` reads the JointState (a :class:`~building_vibration.cdr.JointStateDecoder`
    per stream saves reading the same names again).

    Raises :class:`~building_vibration.cdr.CdrError` for a payload that is not a batch:
    no names, a position length that is not k times the names', a velocity, or stamp
    offsets that are not whole, finite, increasing nanoseconds starting at 0.
    """
    msg = decode(payload)
    k, width = len(msg.effort), len(msg.names)
    if width == 0 or not 0 < k <= MAX_BATCH or len(msg.position) != k * width or \
            len(msg.velocity):
        raise CdrError(f"not a batch: {width} names, {len(msg.position)} positions, "
                       f"{len(msg.velocity)} velocities and {k} stamp offsets (expected "
                       f"1 to {MAX_BATCH} offsets, positions = offsets x names, no velocity)")
    # (checked on a list: numpy's calls cost 8-22 us each on ten offsets here, the
    # whole check 2 us; is_integer() is False for nan and inf)
    offsets = msg.effort.tolist()
    if not (offsets[0] == 0.0 and offsets[-1] < _EXACT_NS
            and all(x.is_integer() for x in offsets)
            and all(a < b for a, b in zip(offsets, offsets[1:]))):
        raise CdrError("not a batch: the stamp offsets are not whole, increasing "
                       "nanoseconds from 0")
    stamps = msg.stamp_ns + msg.effort.astype(np.int64)
    return stamps, msg.names, msg.position.reshape(k, width)


def encode_batches(stamps_ns: ArrayLike, names: Sequence[str], rows: ArrayLike
                   ) -> list[bytes]:
    """
    The batch payloads of samples: one, or one per sample where one cannot hold them.

    Stamps more than 2^53 ns (104 days) apart, or more than :data:`MAX_BATCH` samples,
    do not fit one batch (a restarted stream after a jump in time): each sample then
    goes alone.
    """
    try:
        return [encode_batch(stamps_ns, names, rows)]
    except CdrError:
        stamps, values = np.asarray(stamps_ns).reshape(-1), np.asarray(rows)
        return [encode_batch(stamps[k:k + 1], names, values[k:k + 1])
                for k in range(len(stamps))]


class BatchCollector:
    """
    Samples collected into batch payloads of ``size`` samples (the last one shorter).

    For a publisher whose samples come one (or a few) at a time but whose reader takes
    batches: :meth:`add` returns the payloads that are full, :meth:`flush` the rest;
    :meth:`age` says how long the oldest held sample has waited [s].  A stamp that does
    not advance past the held ones (a restarted stream) first flushes them.
    """

    def __init__(self, size: int, names: Sequence[str] = (),
                 clock: Callable[[], float] | None = None) -> None:
        self.size, self.names = max(1, int(size)), list(names)
        self._clock = clock or time.monotonic
        self._stamps: list[int] = []
        self._rows: list[NDArray[np.float64]] = []
        self._since = 0.0

    @property
    def held(self) -> int:
        """Samples held."""
        return len(self._stamps)

    def age(self) -> float:
        """Seconds the oldest held sample has waited (0 when none is held)."""
        return self._clock() - self._since if self._stamps else 0.0

    def add(self, stamps_ns: ArrayLike, rows: ArrayLike) -> list[bytes]:
        """Hold samples (k,) stamps [ns] and (k, len(names)) rows; the full payloads."""
        out: list[bytes] = []
        values = np.asarray(rows, dtype=float)
        for stamp, row in zip(np.asarray(stamps_ns, dtype=np.int64).tolist(), values):
            if self._stamps and stamp <= self._stamps[-1]:
                out += self.flush()
            if not self._stamps:
                self._since = self._clock()
            self._stamps.append(stamp)
            self._rows.append(row)
            if len(self._stamps) >= self.size:
                out += self.flush()
        return out

    def flush(self) -> list[bytes]:
        """The payloads of every held sample (none when nothing is held)."""
        if not self._stamps:
            return []
        out = encode_batches(self._stamps, self.names, np.vstack(self._rows))
        self._stamps, self._rows = [], []
        return out


class InputReader:
    """
    Stamps, channel names and rows of one input message: a batch, or a single sample.

    One per input stream (it keeps the stream's fixed layout,
    :class:`~building_vibration.cdr.JointStateDecoder`); raises
    :class:`~building_vibration.cdr.CdrError` for a payload it cannot read.
    """

    def __init__(self, batched: bool) -> None:
        self.batched, self._decode = batched, JointStateDecoder()

    def __call__(self, payload: bytes) -> tuple[NDArray[np.int64], list[str],
                                                NDArray[np.float64]]:
        if self.batched:
            return decode_batch(payload, self._decode)
        msg = self._decode(payload)
        return (np.array([msg.stamp_ns], dtype=np.int64), msg.names,
                np.asarray(msg.position, dtype=float)[None, :])


class ExcitationPayloads:
    """
    Per-sample ``excitation`` and ``wind/load`` payloads of many samples at once.

    ``wind/load`` is the WrenchStamped the excitation node publishes: force.y = W,
    torque.x = -M_W (columns 4 and 5 of the samples), frame
    :data:`~building_vibration.topics.WIND_LOAD_FRAME`.
    """

    def __init__(self, channels: Sequence[str]) -> None:
        self.excitation = JointStateBatch(channels, (len(channels), 0, 0))
        self.load = VectorPairBatch(WIND_LOAD_FRAME)

    def encode(self, stamps_ns: ArrayLike, rows: ArrayLike) -> tuple[list[bytes], list[bytes]]:
        """(excitation payloads, wind/load payloads) of samples (k, channels)."""
        rows = np.asarray(rows, dtype=float)
        force, torque = np.zeros((len(rows), 3)), np.zeros((len(rows), 3))
        force[:, 1], torque[:, 0] = rows[:, 4], -rows[:, 5]
        return (self.excitation.encode(stamps_ns, rows),
                self.load.encode(stamps_ns, force, torque))


#: the columns of one step in ``state/batch`` (the simulator's batched output to a monitor
#: with ``input_batches``): everything its per-sample messages carry, SI
STEP_COLUMNS = (*STATE_NAMES, *(f"{d}_rate" for d in STATE_NAMES),
                *(f"{d}_effort" for d in STATE_NAMES),
                *(f"{body}_{q}" for body in ACCEL_FRAMES
                  for q in ("accel_y", "accel_z", "alpha_x")),
                *(f"{name}_{q}" for name in IMU_FRAMES
                  for q in ("force_x", "force_y", "force_z", "gyro_x", "quat_x", "quat_w")))


class StepPayloads:
    """
    Per-sample payloads of the simulator's outputs from step rows (:data:`STEP_COLUMNS`).

    The same fields as the simulator's messages: ``state`` (position, velocity, effort),
    ``<body>/accel`` (linear y, z and angular x; the rest 0) and ``<name>/imu`` (the
    specific force, the angular velocity about x and the quaternion's x and w; the rest
    0), each a list of bytes in step order.
    """

    def __init__(self) -> None:
        self.state = JointStateBatch(STATE_NAMES, (6, 6, 6))
        self.accel = {body: VectorPairBatch(frame) for body, frame in ACCEL_FRAMES.items()}
        self.imu = {name: ImuBatch(frame) for name, frame in IMU_FRAMES.items()}
        self.topics = ("state", *(f"{b}/accel" for b in ACCEL_FRAMES),
                       *(f"{n}/imu" for n in IMU_FRAMES))

    def encode(self, stamps_ns: ArrayLike, rows: ArrayLike,
               topics: Sequence[str] | None = None) -> dict[str, list[bytes]]:
        """{topic: payloads} of step rows (n, len(STEP_COLUMNS)) (``topics``: only those)."""
        rows = np.asarray(rows, dtype=float)
        wanted = self.topics if topics is None else [t for t in self.topics if t in topics]
        n, out = len(rows), {}
        if "state" in wanted:
            out["state"] = self.state.encode(stamps_ns, rows[:, :6], rows[:, 6:12],
                                             rows[:, 12:18])
        for i, (body, pair) in enumerate(self.accel.items()):
            if f"{body}/accel" in wanted:
                first, second = np.zeros((n, 3)), np.zeros((n, 3))
                col = 18 + 3 * i
                first[:, 1:], second[:, 0] = rows[:, col:col + 2], rows[:, col + 2]
                out[f"{body}/accel"] = pair.encode(stamps_ns, first, second)
        for i, (name, imu) in enumerate(self.imu.items()):
            if f"{name}/imu" in wanted:
                col = 24 + 6 * i
                quat, gyro = np.zeros((n, 4)), np.zeros((n, 3))
                gyro[:, 0] = rows[:, col + 3]
                quat[:, 0], quat[:, 3] = rows[:, col + 4], rows[:, col + 5]
                out[f"{name}/imu"] = imu.encode(stamps_ns, quat, gyro, rows[:, col:col + 3])
        return out


#: what an in-process reader is handed with each message: the receive and source
#: stamps [ns, system time], as rclpy's raw subscriptions give them (``info``)
MessageInfo = dict


class InProcessLink:
    """
    Topics between nodes of one process, without the middleware.

    The one-process pipeline (``ros2 run building_vibration pipeline``) builds one of
    these and hands it to its three nodes: a node that would publish a message on a topic
    some node of the process reads calls :meth:`deliver` with it, and every reader's
    ``callback(data, info)`` runs at once, on the publisher's thread, in the order of
    :meth:`subscribe` (a reader on another thread takes them through a
    :class:`QueuedReader`).  ``data`` is what the topic's messages carry: the CDR bytes
    the node would publish (``state/batch``, ``excitation/batch``), and on
    ``excitation`` the samples themselves, (stamps [ns] (k,), channel names, rows
    (k, channels)) as the excitation node's pacer emits them - serialising a sample only
    for the simulator to decode it again took 23 % of the process's interpreter time at
    1 kHz (py-spy --gil).
    rclpy spends 100-200 us of CPU on each message it delivers (docs/realtime.md); this is
    a function call.  Readers in other processes are served by the middleware as before:
    the nodes publish there too whenever the topic has a subscriber.  Topics are keyed by
    their resolved (absolute) names, so a remapping connects or separates nodes as the
    middleware would.
    """

    def __init__(self) -> None:
        self._readers: dict[str, list[Callable[[Any, MessageInfo], None]]] = {}

    def subscribe(self, topic: str, callback: Callable[[Any, MessageInfo], None]) -> None:
        """Hand every message delivered on ``topic`` (a resolved name) to ``callback``."""
        self._readers.setdefault(topic, []).append(callback)

    def readers(self, topic: str) -> int:
        """How many in-process readers ``topic`` has."""
        return len(self._readers.get(topic, ()))

    def deliver(self, topic: str, data: Any) -> None:
        """Give ``data`` (the message: CDR bytes, or samples) to the topic's readers."""
        readers = self._readers.get(topic)
        if readers:
            now = time.time_ns()
            info = {"received_timestamp": now, "source_timestamp": now}
            for callback in readers:
                callback(data, info)


class QueuedReader:
    """
    An in-process reader whose callback runs on its own thread, not the publisher's.

    :meth:`put` (the publisher's thread) queues the message and calls ``wake()``; the
    reader's thread calls :meth:`drain`, which hands every queued message to
    ``callback(data, info)`` in order.  At most ``depth`` messages wait: a message put
    onto a full queue pushes out the oldest, counted in ``dropped`` (the keep-last
    history of a subscription of that depth).
    """

    def __init__(self, callback: Callable[[bytes, MessageInfo], None], depth: int,
                 wake: Callable[[], None] = lambda: None) -> None:
        if int(depth) < 1:
            raise ValueError(f"depth: a queue holds at least 1 message, got {depth}")
        self.callback, self.depth, self.wake = callback, int(depth), wake
        self.dropped = 0
        self._queue: deque[tuple[bytes, MessageInfo]] = deque()

    def put(self, data: bytes, info: MessageInfo) -> None:
        """Queue one message (any thread) and wake the reader."""
        self._queue.append((data, info))
        while len(self._queue) > self.depth:
            try:
                self._queue.popleft()
            except IndexError:  # the reader took it meanwhile
                break
            self.dropped += 1
        self.wake()

    def drain(self) -> int:
        """Hand every queued message to the callback (the reader's thread); how many."""
        done = 0
        while True:
            try:
                item = self._queue.popleft()
            except IndexError:
                return done
            self.callback(*item)
            done += 1
