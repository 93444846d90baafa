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
The monitor's computations: running PSD, exact PSD, fidelity, statistics, mode matching.

:class:`ResponseMonitor` takes the state stream sample by sample (or in blocks) and
keeps a running Welch PSD of the six displacements (:class:`building_vibration.psd.
RunningWelch`), RMS and peaks, and compares them with the exact analytic PSD of the
configured stationary excitation (:mod:`building_vibration.spectra`).  The monitor node,
the ``report`` command and the tests use it; it imports no ROS.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from concurrent.futures import Future, ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from building_vibration.cdr import encode_float64_multi_array
from building_vibration.excitation import Scenario, input_spectra
from building_vibration.link import STEP_COLUMNS
from building_vibration.modal import modal_analysis
from building_vibration.oma import Identification, OperationalModalAnalysis, update_from
from building_vibration.psd import AVERAGING, RunningWelch, fidelity, identify_peaks
from building_vibration.spectra import frf, response_psd
from building_vibration.structure import DOF_NAMES, INPUT_NAMES, StructuralModel
from building_vibration.summaries import ResponseSummary
from building_vibration.topics import IMU_FRAMES

__all__ = ["ResponseMonitor", "exact_response_psd", "array_layout", "array_payload",
           "build_monitor", "BackgroundIdentification"]

#: IMU name -> column of its specific force x in a ``state/batch`` row
IMU_COLUMNS = {name: STEP_COLUMNS.index(f"{name}_force_x") for name in IMU_FRAMES}


def array_layout(row_labels: list[str], column_label: str, shape: tuple[int, int]
                 ) -> list[tuple[str, int, int]]:
    """
    Return the std_msgs/MultiArrayLayout dims (label, size, stride) of a table.

    The table is row-major (rows, columns); by the stride rule dim[0].stride = rows x
    columns (the whole array), dim[1].stride = columns; element [i, j] is data[i *
    dim[1].stride + j]. Row labels are joined with '|'; the column label names the
    columns ('bin', or the DOF names joined with '|').
    """
    rows, columns = shape
    if len(row_labels) != rows:
        raise ValueError(f"{len(row_labels)} row labels for {rows} rows")
    return [("|".join(row_labels), rows, rows * columns), (column_label, columns, columns)]


def array_payload(row_labels: list[str], column_label: str, data: ArrayLike) -> bytes:
    """The std_msgs/Float64MultiArray CDR payload of a table, laid out by :func:`array_layout`."""
    table = np.asarray(data, dtype=float)
    return encode_float64_multi_array(array_layout(row_labels, column_label, table.shape),
                                      table)


def exact_response_psd(model: StructuralModel, scenario: Scenario,
                       frequency_hz: NDArray[np.float64]) -> NDArray[np.float64]:
    """One-sided PSD per Hz (nf, 6) of the six DOF for the scenario's stationary input."""
    return np.einsum("kii->ki", response_psd(frf(model, frequency_hz),
                                             input_spectra(scenario, frequency_hz))).real


class ResponseMonitor:
    """
    Running statistics of the response against the exact ones.

    Parameters
    ----------
    model : StructuralModel
    scenario : Scenario
        The stationary excitation the exact PSD is computed for.
    rate : float
        Sample rate of the state stream [Hz].
    welch : RunningWelch
        The estimator (segment length, overlap, window, averaging).
    peak_count : int
        Identified peak frequencies per channel.
    identification : OperationalModalAnalysis, optional
        The live modal identification fed from the two IMUs (:meth:`add_imu`); without
        it no modes are identified.
    """

    def __init__(self, model: StructuralModel, scenario: Scenario, rate: float,
                 welch: RunningWelch, peak_count: int = 3,
                 identification: OperationalModalAnalysis | None = None) -> None:
        self.rate = float(rate)
        self.welch = welch
        self.peak_count = int(peak_count)
        self.modal = modal_analysis(model)

        def exact(f):
            return exact_response_psd(model, scenario, f)

        f = welch.frequency_hz
        self.exact = exact(f)
        # Fidelity compares against what the estimator returns on average (window
        # leakage included), not the raw PSD: a displacement PSD is steep.
        self.expected = welch.expected(exact)
        fine = np.linspace(0.0, self.rate / 2, 20001)
        self.rms_exact = np.sqrt(np.trapezoid(exact(fine), fine, axis=0))
        self.received = 0
        self.lost = 0
        self.repeated = 0
        self._last_stamp: int | None = None
        self._dt_ns = round(1e9 / self.rate)
        self._pending: list[NDArray[np.float64]] = []
        self._sum_sq = np.zeros(6)
        self._peak = np.zeros(6)
        self.excitation_received = 0
        self._pending_inputs: list[NDArray[np.float64]] = []
        self._input_sum_sq = np.zeros(6)
        self.imu_peak = {"roof": 0.0, "foundation": 0.0}
        self.identification = identification
        # IMU readings by stamp until both sensors' are in: roof, foundation channels
        self._imu_waiting: dict[int, list[NDArray[np.float64] | None]] = {}
        self._imu_last: int | None = None
        self._imu_rows: list[NDArray[np.float64]] = []
        self.imu_samples_unpaired = 0

    def add_state(self, stamp_ns: int, position: NDArray[np.float64]) -> bool:
        """
        Add one state sample (stamp [ns], six displacements).

        Returns False for a sample
        whose stamp does not advance (counted in :attr:`repeated`); a gap in the stamps
        is counted in :attr:`lost`, and no Welch segment spans it: the PSD is estimated
        from runs of consecutive received samples only.
        """
        if self._last_stamp is not None:
            steps = round((stamp_ns - self._last_stamp) / self._dt_ns)
            if steps <= 0:
                self.repeated += 1
                return False
            if steps > 1:
                self.lost += steps - 1
                self._absorb()
                self.welch.restart()
        self._last_stamp = stamp_ns
        self.received += 1
        self._pending.append(np.asarray(position[:6], dtype=float))
        return True

    def add_excitation(self, values: NDArray[np.float64]) -> None:
        """One excitation sample (its first six channels are the inputs, SI)."""
        if len(values) >= 6:
            self._pending_inputs.append(np.asarray(values[:6], dtype=float))

    def add_excitation_rows(self, rows: NDArray[np.float64]) -> None:
        """Excitation samples (k, channels), as from an ``excitation/batch`` message."""
        rows = np.asarray(rows, dtype=float)
        if rows.ndim == 2 and rows.shape[1] >= 6:
            self._pending_inputs.extend(rows[:, :6])
            return
        for row in rows:
            self.add_excitation(row)

    def _follows(self, stamps: NDArray[np.int64], last: int | None) -> bool:
        """Whether the stamps go on one sample period at a time from ``last``."""
        steps = np.diff(stamps)
        return bool((steps == self._dt_ns).all() and
                    (last is None or stamps[0] - last == self._dt_ns))

    def add_step_rows(self, stamps_ns: NDArray[np.int64], rows: NDArray[np.float64]) -> None:
        """
        Steps as from a ``state/batch`` message (rows of ``link.STEP_COLUMNS``).

        Each row is one state sample and the two IMUs' readings of its stamp: the same
        as :meth:`add_state` and :meth:`add_imu` for each row, a whole batch at a time
        when its stamps follow on from the last ones one period apart (the usual case),
        row by row otherwise.
        """
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        rows = np.asarray(rows, dtype=float)
        if len(stamps) and self._follows(stamps, self._last_stamp) and (
                self.identification is None or (not self._imu_waiting and
                                                self._follows(stamps, self._imu_last))):
            self._last_stamp = int(stamps[-1])
            self.received += len(stamps)
            self._pending.extend(rows[:, :6])
            channels = []
            for name in ("roof", "foundation"):  # the order of SENSOR_CHANNELS
                col = IMU_COLUMNS[name]
                along = np.abs(rows[:, col + 1])
                along = along[~np.isnan(along)]
                if len(along):
                    self.add_imu_acceleration(name, float(along.max()))
                channels.append(rows[:, col + 1:col + 4])
            if self.identification is not None:
                self._imu_last = int(stamps[-1])
                imu = np.concatenate(channels, axis=1)
                self._imu_rows.extend(imu[np.isfinite(imu).all(axis=1)])
            return
        for stamp, row in zip(stamps.tolist(), rows):
            self.add_state(stamp, row[:6])
            for name, col in IMU_COLUMNS.items():
                self.add_imu(name, stamp, row[col:col + 3], np.array([row[col + 3], 0.0, 0.0]))

    def add_imu_acceleration(self, sensor: str, acceleration_y: float) -> None:
        """A virtual IMU's along-wind specific force [m/s^2] (its peak is kept)."""
        self.imu_peak[sensor] = max(self.imu_peak.get(sensor, 0.0), abs(acceleration_y))

    def add_imu(self, sensor: str, stamp_ns: int, acceleration: NDArray[np.float64],
                angular_velocity: NDArray[np.float64]) -> None:
        """
        One IMU reading ("roof" or "foundation"): its peak, and the identification's input.

        The two sensors' readings of one stamp make one sample of the identification's
        channels (:data:`building_vibration.oma.SENSOR_CHANNELS`); a stamp that only one
        sensor delivered, or a gap in the stamps, restarts the covariances' lag history
        (no product spans it).
        """
        self.add_imu_acceleration(sensor, float(acceleration[1]))
        if self.identification is None:
            return
        slot = self._imu_waiting.setdefault(stamp_ns, [None, None])
        slot[0 if sensor == "roof" else 1] = np.array(
            [acceleration[1], acceleration[2], angular_velocity[0]], dtype=float)
        if slot[0] is None or slot[1] is None:
            if len(self._imu_waiting) > 1000:   # a sensor went silent: forget its partner
                self.imu_samples_unpaired += len(self._imu_waiting)
                self._imu_waiting.clear()
            return
        del self._imu_waiting[stamp_ns]
        if self._imu_last is not None:
            steps = round((stamp_ns - self._imu_last) / self._dt_ns)
            if steps <= 0:
                return
            if steps > 1:
                self._absorb_imu()
                self.identification.restart()
        self._imu_last = stamp_ns
        row = np.concatenate([slot[0], slot[1]])
        if np.all(np.isfinite(row)):
            self._imu_rows.append(row)

    def _absorb_imu(self) -> None:
        if self._imu_rows and self.identification is not None:
            self.identification.add(np.array(self._imu_rows))
        self._imu_rows = []

    def identification_snapshot(self):
        """
        The identification's input so far (None without one): see :meth:`identify`.

        With :func:`building_vibration.oma.update_from` and ``identification.settings()``
        the update can run in another process, never holding this one's GIL.
        """
        if self.identification is None:
            return None
        self._absorb_imu()
        return self.identification.snapshot()

    def identify(self, snapshot=None) -> Identification | None:
        """
        The identified modes against the exact ones (None without an identification).

        ``snapshot`` (from :meth:`identification_snapshot`) lets another thread do the
        work while samples go on arriving.
        """
        if self.identification is None:
            return None
        return self.identification.update(snapshot if snapshot is not None
                                          else self.identification_snapshot())

    def _absorb(self) -> None:
        self._absorb_imu()   # every publish period: the IMU rows never pile up
        if self._pending_inputs:
            inputs = np.array(self._pending_inputs)
            self._pending_inputs = []
            inputs = inputs[np.all(np.isfinite(inputs), axis=1)]
            self._input_sum_sq += np.sum(inputs ** 2, axis=0)
            self.excitation_received += len(inputs)
        if not self._pending:
            return
        block = np.array(self._pending)
        self._pending = []
        self._sum_sq += np.sum(block ** 2, axis=0)
        self._peak = np.maximum(self._peak, np.abs(block).max(axis=0))
        self.welch.add(block)

    def statistics(self) -> dict:
        """Running RMS, peaks, fidelity and identified frequencies of the six DOF."""
        self._absorb()
        f = self.welch.frequency_hz
        g = self.welch.estimate()
        dof = self.welch.degrees_of_freedom
        rms = np.sqrt(self._sum_sq / max(self.received, 1))
        # Skip DC, the two bins next to it (biased by each segment's mean removal) and
        # Nyquist.
        fid = [fidelity(g[3:-1, i], self.expected[3:-1, i], dof) for i in range(6)]
        peaks = [identify_peaks(f, g[:, i], count=self.peak_count, f_min=f[1])
                 if self.welch.segments else np.zeros(0) for i in range(6)]
        return {"frequency_hz": f, "psd": g, "rms": rms, "peak": self._peak.copy(),
                "fidelity": np.array(fid), "peaks": peaks, "dof": dof}

    def statistics_table(self, s: dict | None = None) -> tuple[list[str], NDArray]:
        """Rows (labels) and the (rows, 6) table the ``statistics`` topic carries."""
        s = self.statistics() if s is None else s
        peak_rows = np.full((self.peak_count, 6), math.nan)
        for i, p in enumerate(s["peaks"]):
            peak_rows[:len(p), i] = p
        table = np.vstack([s["rms"], self.rms_exact, s["peak"], s["fidelity"], peak_rows])
        labels = ["rms", "rms_exact", "peak", "fidelity",
                  *[f"peak_frequency_{k + 1}_hz" for k in range(self.peak_count)]]
        return labels, table

    def health(self, s: dict) -> tuple[int, dict[str, float | int | str]]:
        """
        Severity (0 OK, 1 WARN: samples lost or repeated) and diagnostic values.

        ``s`` is the current :meth:`statistics`.
        """
        lost, repeated = self.lost, self.repeated  # read once: the level matches them
        level = 0 if lost == 0 and repeated == 0 else 1
        return level, {"samples_received": self.received, "samples_missing": lost,
                       "messages_rejected": repeated, "segments": self.welch.segments,
                       "dof": s["dof"], **{f"fidelity_{d}": float(v)
                                           for d, v in zip(DOF_NAMES, s["fidelity"])}}

    def summary(self) -> ResponseSummary:
        """The end-of-run summary: counts, RMS against exact, identified modes."""
        s = self.statistics()
        f = s["frequency_hz"]
        bin_hz = float(f[1] - f[0])
        return {"samples_received": self.received, "samples_missing": self.lost,
                "repeated": self.repeated, "segments": self.welch.segments,
                "bin_hz": bin_hz,
                "rms": dict(zip(DOF_NAMES, s["rms"].tolist())),
                "rms_exact": dict(zip(DOF_NAMES, self.rms_exact.tolist())),
                # null where there is nothing to compare yet (no samples): never NaN
                "fidelity": {d: (v if math.isfinite(v) else None)
                             for d, v in zip(DOF_NAMES, s["fidelity"].tolist())},
                "identified_hz": {d: p.tolist() for d, p in zip(DOF_NAMES, s["peaks"])},
                "identification": self.identify(),
                "imu_peak_y_m_s2": dict(self.imu_peak),
                "excitation_received": self.excitation_received,
                "input_rms": dict(zip(INPUT_NAMES, np.sqrt(
                    self._input_sum_sq / max(self.excitation_received, 1)).tolist()))}


def build_monitor(p: Mapping[str, Any], model: StructuralModel, scenario: Scenario,
                  tower_height: float) -> ResponseMonitor:
    """
    The monitor the node's parameters describe.

    ``p`` holds ``rate``, the Welch settings, ``peak_count`` and
    ``identification_period`` (0: no identification).

    Raises
    ------
    ValueError
        For an averaging or Welch setting the estimator refuses (the message names it).
    """
    if p["averaging"] not in AVERAGING:
        raise ValueError(f"parameter averaging = {p['averaging']!r}: allowed "
                         f"{', '.join(AVERAGING)}")
    try:
        welch = RunningWelch(p["rate"], 6, segment_length=p["segment_length"],
                             overlap=p["overlap"], window=p["window"],
                             averaging=p["averaging"], forgetting=p["forgetting"])
    except ValueError as exc:
        raise ValueError(f"monitor parameters: {exc}") from None
    ident = (OperationalModalAnalysis.for_scenario(model, tower_height, scenario, p["rate"])
             if p["identification_period"] > 0 else None)
    return ResponseMonitor(model, scenario, p["rate"], welch, p["peak_count"], ident)


class BackgroundIdentification:
    """
    Identification updates in a worker process, one at a time.

    An update holds the interpreter for up to ~0.5 s (Python between the LAPACK calls);
    in a thread of the monitor that starved its subscriptions (72 of 60,000 samples
    lost at 4,000 messages/s, measured), in a niced process of its own it costs the
    monitor nothing but the snapshot of the sums.

    Parameters
    ----------
    monitor : ResponseMonitor
        With an identification.
    done : callable
        Called (in a worker-pool thread) with each update's result.
    failed : callable
        Called with the exception of an update that failed.
    """

    def __init__(self, monitor: ResponseMonitor, done: Callable[[Identification], None],
                 failed: Callable[[BaseException], None]) -> None:
        self.monitor = monitor
        self._done, self._failed = done, failed
        self._pool: ProcessPoolExecutor | None = None
        self._running: Future | None = None

    def start(self) -> bool:
        """
        Start an update on what has arrived so far; False while one still runs.

        Before the record could identify anything (:meth:`OperationalModalAnalysis.
        worthwhile`) the result - every mode with its reason - is given at once, here,
        and no worker is started.
        """
        ident = self.monitor.identification
        if ident is None or (self._running is not None and not self._running.done()):
            return False
        snapshot = self.monitor.identification_snapshot()
        if not ident.worthwhile(snapshot[1]):
            self._done(ident.update(snapshot, solve=False))
            return True
        if self._pool is None:
            self._pool = ProcessPoolExecutor(1, mp_context=get_context("spawn"),
                                             initializer=os.nice, initargs=(10,))
        self._running = self._pool.submit(update_from, ident.settings(), snapshot)
        self._running.add_done_callback(self._finished)
        return True

    def _finished(self, future: Future) -> None:
        if future.cancelled():
            return
        error = future.exception()
        if error is not None:
            self._failed(error)
        else:
            self._done(future.result())

    def close(self) -> None:
        """Wait for a running update (its result is still delivered) and stop the worker."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
