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
The simulator's core, without ROS: one exact step per accepted excitation sample.

:class:`LiveSimulation` checks each stamped sample (:class:`~building_vibration.
synchronise.Synchroniser`: layout, finite values, advancing stamps, gaps filled),
steps the exact discretisation and returns, per step, everything the simulator node
publishes: the state, the spring and dashpot forces (the state's effort), the bodies'
accelerations and the virtual IMU readings.  :class:`LatencyLog` keeps the step
latencies the node reports.
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from building_vibration.integrate import Stepper, discretise
from building_vibration.link import STEP_COLUMNS
from building_vibration.parameters import PhysicalParameters
from building_vibration.sensors import (
    BODIES,
    body_accelerations,
    imu_point,
    quaternion_xw,
    sensor_readings,
    sensor_records,
    specific_force,
)
from building_vibration.structure import INPUT_NAMES, assemble, reaction_model
from building_vibration.summaries import SimulatorSummary
from building_vibration.synchronise import Rejected, Synchroniser
from building_vibration.topics import ACCEL_FRAMES, IMU_FRAMES

__all__ = ["StepOutput", "LiveSimulation", "LatencyLog", "INPUT_BOUNDS"]

#: the largest magnitude of each input a live stream may carry [m, m/s, m, m/s, N, N m]:
#: far beyond any earthquake or storm, small enough that the response stays finite
INPUT_BOUNDS = np.array([10.0, 10.0, 10.0, 10.0, 1e12, 1e15])


@dataclass(frozen=True)
class StepOutput:
    """
    One simulated sample (SI).

    ``y`` is [q, q', q''] (18,); ``effort`` the springs' and dashpots' force per DOF
    [N, N m]; ``accel[body]`` the (linear (3,), angular (3,)) acceleration of a body's
    centre of gravity in ground axes; ``imu[name]`` the (specific force (3,), angular
    velocity (3,), orientation quaternion [x, y, z, w]) of a virtual IMU.
    """

    stamp_ns: int
    y: NDArray[np.float64]
    effort: NDArray[np.float64]
    accel: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]
    imu: dict[str, tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]]


class LiveSimulation:
    """
    The model stepped sample by sample from a stamped excitation stream.

    Parameters
    ----------
    params : PhysicalParameters
    rate : float
        Sample rate of the stream [Hz].
    x0 : (12,) array_like
        Initial [q, q'] (also the state :meth:`reset` restores) [m, rad, m/s, rad/s].
    max_gap : float
        The longest gap in the stamps filled by interpolation [s]; a larger jump
        restarts the stream (counted in ``sync.restarts``).

    Inputs outside :data:`INPUT_BOUNDS` are refused (reason "range"); a step whose
    state is not finite is never returned: the state is reset and ``diverged`` counted.
    """

    def __init__(self, params: PhysicalParameters, rate: float, x0: ArrayLike,
                 max_gap: float = 1.0) -> None:
        self.rate = float(rate)
        self.x0 = np.array(x0, dtype=float)
        self.c = params.c
        self.model = assemble(params)
        self.stepper = Stepper(discretise(self.model, 1.0 / self.rate), self.x0)
        self.reactions = reaction_model(params)
        # _one_step: the linear map of step_table (made at first use), the IMU columns
        self._linear: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self._imu_columns = [(name, STEP_COLUMNS.index(f"{name}_force_y"))
                             for name in IMU_FRAMES]
        self.sync = Synchroniser(dt_ns=round(1e9 / self.rate), width=len(INPUT_NAMES),
                                 max_fill=max(1, int(round(max_gap * self.rate))))
        self.steps = 0
        self.diverged = 0
        self.latency = LatencyLog()  # wall s from a sample's receipt to its last publish
        self.stream_latency = LatencyLog()  # s from a sample's stamp to its publication
        self._first: tuple[int, int] | None = None  # (stamp, accepted) at a (re)start
        self._last_stamp = 0

    @property
    def state(self) -> NDArray[np.float64]:
        """The current [q, q'] (12,)."""
        return self.stepper.state

    def _todo(self, stamp_ns: int, names: Sequence[str], values: Sequence[float],
              beyond: bool | None = None) -> list[tuple[int, NDArray[np.float64]]]:
        """
        Check one stamped sample; the (stamp, input) steps it completes (Rejected: not).

        ``beyond``: whether the sample is finite and beyond :data:`INPUT_BOUNDS`, when the
        caller has checked the layout and that for a whole batch (None: checked here).
        """
        if beyond is None:
            if list(names[:6]) != list(INPUT_NAMES) or len(values) != len(names):
                self.sync.refuse(f"layout: {len(names)} names {list(names)[:6]}... with "
                                 f"{len(values)} values; expected names starting "
                                 f"{list(INPUT_NAMES)}, one value each")
            u = np.asarray(values[:6], dtype=float)
            beyond = bool(u.shape == (6,) and np.isfinite(u).all() and
                          (np.abs(u) > INPUT_BOUNDS).any())
        else:
            u = np.asarray(values[:6], dtype=float)
        if beyond:
            k = int(np.argmax(np.abs(u) > INPUT_BOUNDS))
            self.sync.refuse(f"{INPUT_NAMES[k]} = {u[k]:g} is beyond the physical bound "
                             f"{INPUT_BOUNDS[k]:g}", "range")
        restarts = self.sync.restarts
        todo = self.sync.accept(stamp_ns, u)
        if self._first is None or self.sync.restarts != restarts:
            self._first = (stamp_ns, self.sync.accepted)
        self._last_stamp = stamp_ns
        return todo

    def accept(self, stamp_ns: int, names: Sequence[str], values: Sequence[float]
               ) -> list[StepOutput]:
        """
        Integrate one stamped excitation message: the steps it completes, in order.

        ``names`` must start with the six input names, one value each (more channels,
        such as the ground accelerations, are ignored).  Raises
        :class:`~building_vibration.synchronise.Rejected` (counted) otherwise, for a
        non-finite value or a stamp that does not advance.
        """
        out = []
        for k_stamp, uk in self._todo(stamp_ns, names, values):
            step = self.step(k_stamp, uk)
            if not np.all(np.isfinite(step.y)):
                self.diverged += 1
                self.reset()
                break
            out.append(step)
        return out

    def accept_batch(self, stamps_ns: ArrayLike, names: Sequence[str], rows: ArrayLike
                     ) -> tuple[NDArray[np.int64], NDArray[np.float64], list[Rejected]]:
        """
        Integrate the samples of one batch message (:mod:`building_vibration.link`).

        Each row is checked and synchronised exactly as :meth:`accept` takes a one-sample
        message, so a batched stream gives the same states; the outputs of the steps are
        computed for the whole batch at once.  Returns the steps' stamps (m,) [ns], their
        outputs as rows of :data:`building_vibration.link.STEP_COLUMNS` (m, 36), and the
        refusals (each counted), which do not stop the rest of the batch.
        """
        refused: list[Rejected] = []
        stamps: list[int] = []
        ys: list[NDArray[np.float64]] = []
        us: list[NDArray[np.float64]] = []
        values = np.asarray(rows, dtype=float)
        # the layout and the bounds checked for the whole batch at once when it can be
        checked: list[bool | None] = [None] * len(values)
        if values.ndim == 2 and values.shape[1] == len(names) >= 6 and \
                list(names[:6]) == list(INPUT_NAMES):
            u = values[:, :6]
            checked = (np.isfinite(u).all(axis=1) &
                       (np.abs(u) > INPUT_BOUNDS).any(axis=1)).tolist()
        for stamp, row, beyond in zip(np.asarray(stamps_ns, dtype=np.int64).tolist(),
                                      values, checked):
            try:
                todo = self._todo(stamp, names, row, beyond)
            except Rejected as exc:
                refused.append(exc)
                continue
            for k_stamp, uk in todo:
                y = self.advance(uk)
                if not np.isfinite(y).all():
                    self.diverged += 1
                    self.reset()
                    break
                stamps.append(k_stamp)
                ys.append(y)
                us.append(uk)
        if not ys:
            return np.zeros(0, np.int64), np.zeros((0, len(STEP_COLUMNS))), refused
        table = (self._one_step(ys[0], us[0])[None, :] if len(ys) == 1 else
                 self._many_steps(np.array(ys), np.array(us)))
        return np.array(stamps, dtype=np.int64), table, refused

    def step_table(self, y: NDArray[np.float64], u: NDArray[np.float64]
                   ) -> NDArray[np.float64]:
        """
        What :meth:`step` returns, for many steps at once.

        Rows of :data:`building_vibration.link.STEP_COLUMNS` for outputs y (m, 18) and
        inputs u (m, 6).
        """
        parts = [y[:, :12], self.reactions.forces(y[:, :6], y[:, 6:12], u)]
        for body in ACCEL_FRAMES:
            linear, angular = body_accelerations(y, body)
            parts.append(np.column_stack([linear[:, 1:3], angular[:, 0]]))
        for name in IMU_FRAMES:
            accel, gyro, quat = sensor_records(y, self.c, name)
            parts.append(np.column_stack([accel, gyro[:, 0], quat[:, 0], quat[:, 3]]))
        return np.hstack(parts)

    def _one_step(self, y: NDArray[np.float64], u: NDArray[np.float64]
                  ) -> NDArray[np.float64]:
        """
        :meth:`step_table` of one step (36,), for one real-time sample.

        Without the dozens of numpy calls on one-row arrays that cost ~0.4 ms here.
        Every column but the IMUs' rotated force and quaternion is linear in (y, u): those
        come from one matrix product, the matrix taken from :meth:`step_table` itself (its
        response to each unit input, so both stay one formula); the rest from the
        formulas of :mod:`building_vibration.sensors` in ``math``.  Equal to step_table to
        rounding (tested).
        """
        matrix, offset = self._linear_map()
        row = matrix @ np.concatenate([y, u]) + offset
        floats = y.tolist()
        for name, first in self._imu_columns:
            a_y, up, angle = imu_point(floats, self.c, name)
            row[first], row[first + 1] = specific_force(a_y, up, angle)
            row[first + 3], row[first + 4] = quaternion_xw(angle)
        return row

    def _linear_map(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(matrix (36, 24), offset (36,)): step_table's response to each unit input."""
        if self._linear is None:
            zero = self.step_table(np.zeros((1, 18)), np.zeros((1, 6)))[0]
            unit = np.eye(24)
            self._linear = ((self.step_table(unit[:, :18], unit[:, 18:]) - zero).T, zero)
        return self._linear

    def _many_steps(self, y: NDArray[np.float64], u: NDArray[np.float64]
                    ) -> NDArray[np.float64]:
        """
        :meth:`step_table` of several steps, as :meth:`_one_step` computes one.

        One matrix product for the linear columns and the IMUs' rotation on whole
        columns: a batch of ten cost about a third of step_table's dozens of calls on
        ten-row arrays.  Equal to step_table to rounding (tested).
        """
        matrix, offset = self._linear_map()
        table = np.hstack([y, u]) @ matrix.T + offset
        for name, first in self._imu_columns:
            a_y, up, angle = imu_point(y, self.c, name)
            table[:, first], table[:, first + 1] = specific_force(a_y, up, angle, np.cos,
                                                                  np.sin)
            table[:, first + 3], table[:, first + 4] = quaternion_xw(angle, np.cos, np.sin)
        return table

    def refuse_message(self, reason: str) -> Rejected:
        """Count a message that carried no readable sample (layout); the refusal."""
        try:
            self.sync.refuse(reason)
        except Rejected as exc:
            return exc
        raise AssertionError("Synchroniser.refuse returned")  # pragma: no cover

    def advance(self, u: ArrayLike) -> NDArray[np.float64]:
        """One exact step with the input u (6,): the output [q, q', q''] (18,) only."""
        y = self.stepper.step(u)
        self.steps += 1
        return y

    def step(self, stamp_ns: int, u: ArrayLike) -> StepOutput:
        """One exact step with the input u (6,) held over the step."""
        u = np.asarray(u, dtype=float)
        y = self.advance(u)
        accel = {}
        for body in BODIES:
            linear, angular = body_accelerations(y[None, :], body)
            accel[body] = (linear[0], angular[0])
        return StepOutput(stamp_ns, y, self.reactions.forces(y[:6], y[6:12], u), accel,
                          {name: sensor_readings(y, self.c, name) for name in IMU_FRAMES})

    def reset(self) -> None:
        """Back to the initial state; the stream's next sample starts afresh."""
        self.stepper.reset(self.x0)
        self.sync.reset()
        self._first = None

    def stream_rate(self) -> float | None:
        """The rate the excitation arrives at [Hz], from its stamps (None: too few)."""
        if self._first is None:
            return None
        stamp0, count0 = self._first
        count = self.sync.accepted - count0
        if count < 20 or self._last_stamp <= stamp0:
            return None
        return count / (1e-9 * (self._last_stamp - stamp0))

    def rate_problem(self) -> str | None:
        """A one-line reason when the excitation's rate is not the simulator's."""
        measured = self.stream_rate()
        if measured is None or abs(measured / self.rate - 1.0) < 0.1:
            return None
        return (f"excitation arrives at {measured:.4g} Hz but the simulator runs at "
                f"{self.rate:g} Hz: give both the same rate")

    def summary(self) -> SimulatorSummary:
        """The end-of-run summary the simulator node writes (plain JSON types)."""
        sync, lat, stream = self.sync, self.latency, self.stream_latency
        return {"node": "simulator",
                "stream_latency_p50_ms": stream.percentile_ms(50, empty=math.nan),
                "stream_latency_p99_ms": stream.percentile_ms(99, empty=math.nan),
                "steps": self.steps, "accepted": sync.accepted,
                "gap_samples_filled": sync.filled, "gaps": sync.gaps,
                "rejected": sync.rejected, "rejected_by_reason": sync.reasons,
                "stream_restarts": sync.restarts, "diverged": self.diverged,
                "step_latency_p50_ms": lat.percentile_ms(50),
                "step_latency_p99_ms": lat.percentile_ms(99),
                "final_state": self.state.tolist()}

    def health(self) -> tuple[int, dict[str, float | int]]:
        """
        Severity and values of the simulator's diagnostics.

        Severity 0 is OK, 1 WARN (samples filled, rejected or restarted), 2 ERROR
        (diverged); the latencies are of the last 1,000 steps.
        """
        sync, lat = self.sync, self.latency
        # one reading of each counter: another thread may be stepping, and the level
        # must agree with the values it is published with
        filled, rejected, restarts, diverged = (sync.filled, sync.rejected, sync.restarts,
                                                self.diverged)
        level = 1 if filled or rejected or restarts else 0
        if diverged or not np.all(np.isfinite(self.state)):
            level = 2
        rate_in = self.stream_rate()
        return level, {
            "steps": self.steps, "step_latency_p50_ms": lat.percentile_ms(50, last=1000),
            "step_latency_p99_ms": lat.percentile_ms(99, last=1000),
            "step_latency_max_ms": 1e3 * lat.max, "samples_missing": filled,
            "gaps": sync.gaps, "messages_rejected": rejected,
            "stream_restarts": restarts, "diverged": diverged,
            "overruns": lat.count_above(1.0 / self.rate, last=1000),
            "excitation_rate_hz": rate_in if rate_in is not None else math.nan}


class LatencyLog:
    """
    Latencies [s]: percentiles [ms] of the whole run and of the most recent ones.

    The whole run is kept as a histogram of 1 us bins up to :attr:`HISTOGRAM_S`
    (0.8 MB; longer values in its last bin, which reads as the maximum, negative ones -
    a clock step - in its first), so a summary's p99 covers every sample of an hour at
    1 kHz to within 1 us; the most recent ``keep`` values are kept as they are for the
    live diagnostics (``last``).  Until 2026-12-20 only those were kept, and a run's
    percentiles were of its last 50,000-100,000 values.
    """

    #: the histogram's range [s]; its bins are 1 us wide
    HISTOGRAM_S = 0.1
    _BIN_S = 1e-6

    def __init__(self, keep: int = 100_000) -> None:
        self._keep = keep
        self._values: list[float] = []
        self._bins = int(round(self.HISTOGRAM_S / self._BIN_S))
        self._counts = array("q", bytes(8 * (self._bins + 1)))
        self.count = 0
        self.max = 0.0

    def add(self, seconds: float) -> None:
        """Record one latency [s] (of the recent ones the oldest half goes when full)."""
        self._values.append(seconds)
        if seconds > self.max:
            self.max = seconds
        i = int(seconds / self._BIN_S)
        self._counts[min(max(i, 0), self._bins)] += 1
        self.count += 1
        if len(self._values) > self._keep:
            del self._values[:self._keep // 2]

    def percentile_ms(self, q: float, last: int | None = None,
                      empty: float = 0.0) -> float:
        """
        The q-th percentile [ms] of the whole run (``last``: of the last values only).

        ``empty`` with none yet.  The whole run's is interpolated between bin centres as
        numpy's linear percentile is between values (exact to half a bin, 0.5 us).
        """
        if last:
            values = self._values[-last:]
            return 1e3 * float(np.percentile(values, q)) if values else 1e3 * empty
        if not self.count:
            return 1e3 * empty
        rank = q / 100.0 * (self.count - 1)
        below = int(math.floor(rank))
        cum = np.cumsum(np.frombuffer(self._counts, dtype=np.int64))
        lo, hi = (int(np.searchsorted(cum, k, side="right"))
                  for k in (below, min(below + 1, self.count - 1)))
        value_lo, value_hi = (self.max if j == self._bins else (j + 0.5) * self._BIN_S
                              for j in (lo, hi))
        return 1e3 * (value_lo + (rank - below) * (value_hi - value_lo))

    def count_above(self, seconds: float, last: int | None = None) -> int:
        """How many latencies exceed ``seconds`` (``last``: of the last values only)."""
        if last:
            return int(np.count_nonzero(np.asarray(self._values[-last:]) > seconds))
        first = int(seconds / self._BIN_S) + 1  # bins wholly above ``seconds``
        counts = np.frombuffer(self._counts, dtype=np.int64)
        return int(counts[min(first, self._bins):].sum())
