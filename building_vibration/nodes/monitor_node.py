"""
Monitor node: running PSDs, RMS, peaks and identified frequencies of the response.

Subscribes to ``state``, the IMUs and ``excitation``, keeps a running Welch PSD of the six
displacements (:class:`building_vibration.psd.RunningWelch`) and publishes at a set
period, as std_msgs/Float64MultiArray with a self-describing layout:

- ``psd``: dim[0].label = "frequency_hz|z1|y1|phi1|z2|y2|phi2" (rows: the frequency
  axis [Hz], then one-sided PSDs per Hz [m^2/Hz or rad^2/Hz]), dim[1].label = "bin";
- ``psd_exact``: the same layout, the exact analytic PSD of the configured stationary
  excitation (:mod:`building_vibration.spectra`);
- ``statistics``: dim[0].label = "rms|rms_exact|peak|fidelity|peak_frequency_1_hz|..."
  (rows), dim[1].label = "z1|y1|phi1|z2|y2|phi2" (columns); fidelity is the fraction of
  bins inside the 99 % chi-square band around the exact PSD as the Welch estimator sees
  it (smoothed by the window's spectral kernel, :meth:`RunningWelch.expected`).

Every received message also goes to the callables in :attr:`MonitorNode.sinks`
(topic, message, receive time [ns]), the seam for recording.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from building_vibration.modal import modal_analysis
from building_vibration.nodes.common import (OK, SENSOR_QOS, WARN, NodeStartError, declare,
                                             diagnostic_array, load_model_config, run_node,
                                             stamp_ns, write_summary)
from building_vibration.excitation import input_spectra
from building_vibration.psd import AVERAGING, RunningWelch, fidelity, identify_peaks
from building_vibration.spectra import frf, response_psd
from building_vibration.structure import DOF_NAMES, INPUT_NAMES, assemble

Sink = Callable[[str, object, int], None]


def multi_array(rows: list[str], columns: list[str], data: np.ndarray) -> Float64MultiArray:
    """A Float64MultiArray whose labels name its rows and columns ('|'-separated)."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="|".join(rows), size=len(rows),
                                          stride=data.size),
                      MultiArrayDimension(label="|".join(columns), size=len(columns),
                                          stride=len(columns))]
    msg.data = np.ascontiguousarray(data, dtype=float).ravel().tolist()
    return msg


class MonitorNode(Node):
    """Publishes ``psd``, ``psd_exact``, ``statistics`` and /diagnostics."""

    def __init__(self) -> None:
        super().__init__("monitor")
        config, _, _ = load_model_config(self)
        exc = config["excitation"]
        self.rate = declare(self, "rate", float(exc["rate"]), "sample rate of the state "
                            "stream [Hz]", read_only=True, low=1.0, high=5000.0)
        wind = declare(self, "wind", bool(exc["wind"]), "the excitation includes wind (for "
                       "the exact PSD)", read_only=True)
        quake = declare(self, "earthquake", bool(exc["earthquake"]), "the excitation includes "
                        "the stationary earthquake (for the exact PSD)", read_only=True)
        segment = declare(self, "segment_length", 1024, "Welch segment length [samples]",
                          read_only=True, low=16, high=2 ** 22)
        overlap = declare(self, "overlap", 0.5, "Welch segment overlap [fraction]",
                          read_only=True, low=0.0, high=0.95)
        window = declare(self, "window", "hann", "Welch window (a scipy.signal window name)",
                         read_only=True)
        averaging = declare(self, "averaging", "cumulative", "cumulative or exponential "
                            "(forgetting) averaging of the segments", read_only=True)
        forgetting = declare(self, "forgetting", 0.98, "weight kept by the old average per "
                             "segment (exponential averaging) [-]", read_only=True, low=0.5,
                             high=0.9999)
        period = declare(self, "publish_period", 2.0, "period of the outputs [s] (node "
                         "clock: simulated time with use_sim_time)", read_only=True,
                         low=0.05, high=3600.0)
        self.peak_count = declare(self, "peak_count", 3, "identified peak frequencies per "
                                  "channel", read_only=True, low=1, high=20)
        self.summary_file = declare(self, "summary_file", "", "write a JSON summary here at "
                                    "the end (used by the runner)", read_only=True)
        if averaging not in AVERAGING:
            raise NodeStartError(f"parameter averaging = {averaging!r}: allowed "
                                 f"{', '.join(AVERAGING)}")
        try:
            self.welch = RunningWelch(self.rate, 6, segment_length=segment, overlap=overlap,
                                      window=window, averaging=averaging,
                                      forgetting=forgetting)
        except ValueError as exc:
            raise NodeStartError(f"monitor parameters: {exc}") from None
        _, params, scenario = load_model_config(self, [
            f"excitation.wind={str(wind).lower()}", f"excitation.earthquake={str(quake).lower()}",
            f"excitation.rate={self.rate}"])
        model = assemble(params)
        self.modal = modal_analysis(model)

        def exact(f):
            return np.einsum("kii->ki", response_psd(frf(model, f),
                                                     input_spectra(scenario, f))).real

        f = self.welch.frequency_hz
        self.exact = exact(f)
        # Fidelity compares against what the estimator returns on average (window
        # leakage included), not the raw PSD: a displacement PSD is steep.
        self.expected = self.welch.expected(exact)
        fine = np.linspace(0.0, self.rate / 2, 20001)
        self.rms_exact = np.sqrt(np.trapezoid(exact(fine), fine, axis=0))

        self.sinks: list[Sink] = []
        self._pending: list[list[float]] = []
        self.received = 0
        self.lost = 0
        self.repeated = 0
        self._last_stamp = None
        self._dt_ns = round(1e9 / self.rate)
        self._sum_sq = np.zeros(6)
        self._peak = np.zeros(6)
        self._imu_peak = {"roof": 0.0, "foundation": 0.0}
        self.create_subscription(JointState, "state", self._on_state, SENSOR_QOS)
        self.create_subscription(JointState, "excitation", self._on_excitation, SENSOR_QOS)
        self.excitation_received = 0
        self._pending_inputs: list = []  # batched in _absorb: callbacks stay cheap
        self._input_sum_sq = np.zeros(6)
        for name in self._imu_peak:
            self.create_subscription(Imu, f"{name}/imu",
                                     lambda m, n=name: self._on_imu(n, m), SENSOR_QOS)
        self.psd_pub = self.create_publisher(Float64MultiArray, "psd", 10)
        self.exact_pub = self.create_publisher(Float64MultiArray, "psd_exact", 10)
        self.stats_pub = self.create_publisher(Float64MultiArray, "statistics", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(period, self._publish)
        self.get_logger().info(f"monitoring at {self.rate:g} Hz, segments of {segment} "
                               f"samples ({self.rate / segment:.4g} Hz bins)")

    def _on_state(self, msg: JointState) -> None:
        stamp = stamp_ns(msg)
        for sink in self.sinks:
            sink("state", msg, self.get_clock().now().nanoseconds)
        if self._last_stamp is not None:
            steps = round((stamp - self._last_stamp) / self._dt_ns)
            if steps <= 0:
                self.repeated += 1
                return
            self.lost += steps - 1
        self._last_stamp = stamp
        self.received += 1
        self._pending.append(list(msg.position))

    def _on_excitation(self, msg: JointState) -> None:
        for sink in self.sinks:
            sink("excitation", msg, self.get_clock().now().nanoseconds)
        if len(msg.position) >= 6:
            self._pending_inputs.append(msg.position[:6])

    def _on_imu(self, name: str, msg: Imu) -> None:
        for sink in self.sinks:
            sink(f"{name}/imu", msg, self.get_clock().now().nanoseconds)
        self._imu_peak[name] = max(self._imu_peak[name], abs(msg.linear_acceleration.y))

    def _absorb(self) -> None:
        if self._pending_inputs:
            inputs = np.array(self._pending_inputs, dtype=float)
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

    def _publish(self) -> None:
        s = self.statistics()
        f = s["frequency_hz"]
        rows = ["frequency_hz", *DOF_NAMES]
        self.psd_pub.publish(multi_array(rows, ["bin"], np.vstack([f, s["psd"].T])))
        self.exact_pub.publish(multi_array(rows, ["bin"], np.vstack([f, self.exact.T])))
        peak_rows = np.full((self.peak_count, 6), math.nan)
        for i, p in enumerate(s["peaks"]):
            peak_rows[:len(p), i] = p
        table = np.vstack([s["rms"], self.rms_exact, s["peak"], s["fidelity"], peak_rows])
        labels = ["rms", "rms_exact", "peak", "fidelity",
                  *[f"peak_frequency_{k + 1}_hz" for k in range(self.peak_count)]]
        self.stats_pub.publish(multi_array(labels, list(DOF_NAMES), table))
        level = OK if self.lost == 0 and self.repeated == 0 else WARN
        values = {"samples_received": self.received, "samples_missing": self.lost,
                  "messages_rejected": self.repeated, "segments": self.welch.segments,
                  "dof": s["dof"], **{f"fidelity_{d}": float(v)
                                      for d, v in zip(DOF_NAMES, s["fidelity"])}}
        self.diag_pub.publish(diagnostic_array(self, level, "monitoring", values))

    def summary(self) -> dict:
        s = self.statistics()
        f = s["frequency_hz"]
        bin_hz = float(f[1] - f[0])
        identified = sorted({float(x) for p in s["peaks"] for x in p})
        modes = []
        for fn, zn in zip(self.modal.frequencies_hz, self.modal.damping_ratios):
            near = min(identified, key=lambda x: abs(x - fn)) if identified else math.nan
            modes.append({"eigenfrequency_hz": float(fn), "damping_ratio": float(zn),
                          "nearest_identified_hz": near,
                          "within_one_bin": bool(abs(near - fn) <= bin_hz)})
        return {"node": "monitor", "samples_received": self.received,
                "samples_missing": self.lost, "repeated": self.repeated,
                "segments": self.welch.segments, "bin_hz": bin_hz,
                "rms": dict(zip(DOF_NAMES, s["rms"].tolist())),
                "rms_exact": dict(zip(DOF_NAMES, self.rms_exact.tolist())),
                "fidelity": dict(zip(DOF_NAMES, s["fidelity"].tolist())),
                "identified_hz": {d: p.tolist() for d, p in zip(DOF_NAMES, s["peaks"])},
                "modes": modes, "imu_peak_y_m_s2": self._imu_peak,
                "excitation_received": self.excitation_received,
                "input_rms": dict(zip(INPUT_NAMES, np.sqrt(
                    self._input_sum_sq / max(self.excitation_received, 1)).tolist()))}

    def close(self) -> None:
        """Write the summary."""
        write_summary(self.summary_file, self.summary())


def main(args=None) -> None:
    """Entry point of ``ros2 run building_vibration monitor``."""
    raise SystemExit(run_node(MonitorNode, args))


if __name__ == "__main__":
    main()
