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
Monitor node: running PSDs, RMS, peaks and the identified modes; records the run.

Subscribes (``raw=True``: payloads are recorded as they arrived, decoded only where
computed on) to ``state``, the IMUs and ``excitation``; the computations live in
:class:`building_vibration.monitor.ResponseMonitor`.  Publishes at a set period, as
std_msgs/Float64MultiArray with a self-describing layout:

- ``psd``: dim[0].label = "frequency_hz|z1|y1|phi1|z2|y2|phi2" (rows: the frequency
  axis [Hz], then one-sided PSDs per Hz [m^2/Hz or rad^2/Hz]), dim[1].label = "bin";
- ``psd_exact``: the same layout, the exact analytic PSD of the configured stationary
  excitation (:mod:`building_vibration.spectra`);
- ``statistics``: dim[0].label = "rms|rms_exact|peak|fidelity|peak_frequency_1_hz|..."
  (rows), dim[1].label = "z1|y1|phi1|z2|y2|phi2" (columns); fidelity is the fraction of
  bins inside the 99 % chi-square band around the exact PSD as the Welch estimator sees
  it (smoothed by the window's spectral kernel, :meth:`RunningWelch.expected`);
- ``modes/identified`` (std_msgs/String, JSON of :class:`building_vibration.oma.
  Identification`) every ``identification_period``: the modes identified from the two
  IMUs (SSI-cov with uncertainty) against the exact complex modes, each with its reason
  when not identified (docs/identification.md).

With ``record`` (default on) every topic of ``record_topics`` goes into a rosbag2 MCAP
run directory (:class:`building_vibration.recorder.Recorder`): flushed to disk every
``record_flush_interval`` seconds, finalised on SIGINT/SIGTERM; a disk fault stops the
recording (what was written stays readable) and is reported as an ERROR on
/diagnostics while the monitoring goes on.
"""

from __future__ import annotations

import json

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, String

from building_vibration.cdr import JointStateDecoder, decode_imu
from building_vibration.link import BATCH_TOPIC, STATE_BATCH_TOPIC, InProcessLink, QueuedReader
from building_vibration.monitor import BackgroundIdentification, array_payload, build_monitor
from building_vibration.node_parameters import MONITOR, RECORDING
from building_vibration.nodes.common import (
    ERROR,
    LEVELS,
    NodeStartError,
    build_model,
    declare_all,
    diagnostic_array,
    load_model_config,
    run_node,
    write_summary,
)
from building_vibration.nodes.raw_topics import (
    BATCH_COVERS,
    offered_qos,
    subscribe_batches,
    subscribe_raw,
)
from building_vibration.recorder import RecorderSettings, Recording
from building_vibration.streaming import InputWatch, duplicate_publishers
from building_vibration.structure import DOF_NAMES, assemble
from building_vibration.summaries import MonitorSummary


class MonitorNode(Node):
    """Publishes ``psd``, ``psd_exact``, ``statistics``, ``modes/identified``, /diagnostics."""

    def __init__(self, link: InProcessLink | None = None) -> None:
        super().__init__("monitor")
        self.link, self._queues = link, list[QueuedReader]()
        config = load_model_config(self)
        p = declare_all(self, MONITOR + RECORDING, config)
        self.rate, self._depth, self.summary_file = p["rate"], p["subscription_depth"], \
            p["summary_file"]
        self._batched = p["input_batches"]
        self._decode_state, self._decode_excitation = JointStateDecoder(), JointStateDecoder()
        _, params, scenario = build_model(config, {"excitation.wind": p["wind"],
                                                   "excitation.earthquake": p["earthquake"],
                                                   "excitation.rate": self.rate})
        log = self.get_logger()
        try:
            settings = RecorderSettings.from_parameters(p)
        except ValueError as exc:
            raise NodeStartError(f"parameter {exc}") from None
        try:
            self.monitor = build_monitor(p, assemble(params), scenario, params.c)
            self.recording = Recording(settings, self.get_namespace(),
                                       lambda topic: offered_qos(self, topic), log.error)
        except ValueError as exc:
            raise NodeStartError(str(exc)) from None
        self.undecodable = 0
        self.state_watch = InputWatch("state", timeout=max(2.0, 20.0 / self.rate))
        self._subscribe(self.recording.topics)
        self.psd_pub = self.create_publisher(Float64MultiArray, "psd", 10)
        self.exact_pub = self.create_publisher(Float64MultiArray, "psd_exact", 10)
        self.stats_pub = self.create_publisher(Float64MultiArray, "statistics", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(p["publish_period"], self._publish)
        self.background: BackgroundIdentification | None = None
        if self.monitor.identification is not None:
            modes_pub = self.create_publisher(String, "modes/identified", 10)
            self.background = BackgroundIdentification(
                self.monitor, lambda result: modes_pub.publish(
                    String(data=json.dumps(result, allow_nan=False))),
                lambda exc: log.error(f"identification failed: {exc}"))
            self.create_timer(p["identification_period"], self.background.start)
        rec = self.recording.recorder
        if rec is not None:
            # Wall (steady) time: under use_sim_time a stopped clock must not stop flushing.
            self.create_timer(rec.settings.flush_interval, rec.tick,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        segment = p["segment_length"]
        log.info(f"monitoring at {self.rate:g} Hz, segments of {segment} samples "
                 f"({self.rate / segment:.4g} Hz bins)"
                 + (f"; recording to {rec.path}" if rec else ""))

    def _subscribe(self, recorded) -> None:
        """
        The raw subscriptions: state and excitation analysed, every recorded topic recorded.

        The IMUs are read when the modes are identified or the IMUs recorded: every
        subscription costs rclpy's ~150 us per message.
        """
        analysed = {"state": self._on_state, "excitation": self._on_excitation,
                    "roof/imu": lambda d: self._on_imu("roof", d),
                    "foundation/imu": lambda d: self._on_imu("foundation", d)}
        imus = ["roof/imu", "foundation/imu"] if self.monitor.identification else []
        names = list(dict.fromkeys(["state", "excitation", *imus, *recorded]))
        rec = self.recording.recorder
        if self._batched:  # the batches carry these (building_vibration.link)
            mon = self.monitor

            def steps(stamps, rows) -> None:
                self.state_watch.seen()
                mon.add_step_rows(stamps, rows)

            self._queues = subscribe_batches(
                self, {BATCH_TOPIC: lambda _, rows: mon.add_excitation_rows(rows),
                       STATE_BATCH_TOPIC: steps},
                rec, recorded, self._count_undecodable, self._depth, self.link)
            covered = {t for topics in BATCH_COVERS.values() for t in topics}
            names = [t for t in names if t not in covered]
        subscribe_raw(self, names, analysed, rec, recorded, self._count_undecodable,
                      self._depth)

    def _count_undecodable(self) -> None:
        self.undecodable += 1

    def _on_state(self, data: bytes) -> None:
        self.state_watch.seen()
        msg = self._decode_state(data)
        self.monitor.add_state(msg.stamp_ns, msg.position)

    def _on_excitation(self, data: bytes) -> None:
        self.monitor.add_excitation(self._decode_excitation(data).position)

    def _on_imu(self, name: str, data: bytes) -> None:
        msg = decode_imu(data)
        self.monitor.add_imu(name, msg.stamp_ns, msg.linear_acceleration,
                             msg.angular_velocity)

    def _publish(self) -> None:
        mon = self.monitor
        s = mon.statistics()
        f = s["frequency_hz"]
        rows = ["frequency_hz", *DOF_NAMES]
        self.psd_pub.publish(array_payload(rows, "bin", np.vstack([f, s["psd"].T])))
        self.exact_pub.publish(array_payload(rows, "bin", np.vstack([f, mon.exact.T])))
        labels, table = mon.statistics_table(s)
        self.stats_pub.publish(array_payload(labels, "|".join(DOF_NAMES), table))
        severity, values = mon.health(s)
        problems = [self.state_watch.problem(), duplicate_publishers(
            "state", self.count_publishers("state"), "simulators")]
        found = "; ".join(p for p in problems if p)
        level, message = LEVELS[max(severity, 1 if found else 0)], found or "monitoring"
        values["messages_undecodable"] = self.undecodable
        if self._queues:  # the in-process link's queues (a drop is also a missed sample)
            values["batches_dropped"] = sum(q.dropped for q in self._queues)
        error, recording = self.recording.status()
        values.update(recording)
        if error is not None:
            level, message = ERROR, error
        self.diag_pub.publish(diagnostic_array(self, level, message, values))

    def summary(self) -> MonitorSummary:
        out: MonitorSummary = {"node": "monitor", **self.monitor.summary(),
                               "messages_undecodable": self.undecodable,
                               "batches_dropped": sum(q.dropped for q in self._queues)}
        recording = self.recording.summary()
        if recording is not None:
            out["recording"] = recording
        return out

    def destroy_node(self) -> None:
        """Finish the identification and the recording, write the summary, destroy."""
        for queue in self._queues:  # the last batches of the nodes in this process
            queue.drain()
        if self.background is not None:
            self.background.close()
        self.recording.close(self.get_logger().info)
        write_summary(self.summary_file, self.summary())
        super().destroy_node()


def main(args=None) -> None:
    """Entry point of ``ros2 run building_vibration monitor``."""
    raise SystemExit(run_node(MonitorNode, args))


if __name__ == "__main__":
    main()
