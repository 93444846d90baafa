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
Simulator node: integrates the 6-DOF model, one exact step per excitation sample.

Samples are synchronised by stamp (:mod:`building_vibration.synchronise`): each is
integrated once; a gap is counted and filled by linear interpolation; a sample with
NaN/inf, a wrong length or a stamp that does not advance is rejected and counted.
Per step it publishes the generalised state (effort: the soil reactions and connection
forces), the two bodies' accelerations and two virtual IMUs, stamped with the sample's
time.  With ``free_vibration`` it integrates free vibration from
``initial_state`` at ``rate`` without any excitation.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from building_vibration.integrate import Stepper, discretise
from building_vibration.modal import modal_analysis
from building_vibration.node_parameters import SIMULATOR
from building_vibration.nodes.common import (
    ERROR,
    OK,
    STATIC_QOS,
    STREAM_QOS,
    WARN,
    NodeStartError,
    RateMeter,
    build_model,
    declare_all,
    diagnostic_array,
    load_model_config,
    rclpy_qos,
    run_node,
    stamp_ns,
    to_time,
    write_summary,
)
from building_vibration.runlog import modal_json
from building_vibration.sensors import BODIES, sensor_readings
from building_vibration.structure import DOF_NAMES, INPUT_NAMES, assemble, reaction_model
from building_vibration.summaries import SimulatorSummary
from building_vibration.synchronise import Rejected, Synchroniser
from building_vibration.topics import ACCEL_FRAMES, OUTPUT
from building_vibration.topics import IMU_FRAMES as FRAMES


class SimulatorNode(Node):
    """Publishes ``state``, ``roof/imu``, ``foundation/imu``, ``modal``, /diagnostics."""

    def __init__(self) -> None:
        super().__init__("simulator")
        config, params, _ = build_model(load_model_config(self))
        p = declare_all(self, SIMULATOR, config)
        self.rate, self.free, self.duration = p["rate"], p["free_vibration"], p["duration"]
        self.summary_file, period, x0 = p["summary_file"], p["diagnostics_period"], \
            p["initial_state"]
        if len(x0) != 12 or not all(math.isfinite(v) for v in x0):
            raise NodeStartError(f"parameter initial_state: expected 12 finite numbers, got "
                                 f"{list(x0)}")
        self.x0 = np.array(x0, dtype=float)
        self.c = params.c
        model = assemble(params)
        self.reactions = reaction_model(params)
        self.stepper = Stepper(discretise(model, 1.0 / self.rate), self.x0)
        self.sync = Synchroniser(dt_ns=round(1e9 / self.rate), width=6)

        # Reliable (REP 2003), keep-last: a slow reader never holds the simulator up.
        # qos_overriding_options lets users set reliability, depth, history by parameter
        # (qos_overrides./state.publisher.reliability, ...).
        # (A fresh profile per publisher: rclpy applies the overrides to the object.)
        overrides = QoSOverridingOptions.with_default_policies()
        self.state_pub = self.create_publisher(JointState, "state", rclpy_qos(OUTPUT),
                                               qos_overriding_options=overrides)
        self.imu_pub = {name: self.create_publisher(Imu, f"{name}/imu", rclpy_qos(OUTPUT),
                                                    qos_overriding_options=overrides)
                        for name in FRAMES}
        self.accel_pub = {body: self.create_publisher(
            AccelStamped, f"{body}/accel", rclpy_qos(OUTPUT), qos_overriding_options=overrides)
            for body in ACCEL_FRAMES}
        # Transient local for late joiners, and published again whenever a subscriber
        # matches, so a default (volatile) subscriber receives it too.
        self._modal_msg = String()
        modal_pub = self.create_publisher(
            String, "modal", STATIC_QOS, event_callbacks=PublisherEventCallbacks(
                matched=lambda info: self._republish_modal(info, modal_pub)))
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_timer(period, self._publish_diagnostics)
        modal = modal_analysis(model)
        self._modal_msg.data = modal_json(modal)
        modal_pub.publish(self._modal_msg)

        self.steps = 0
        self.meter = RateMeter()
        self.latency: list[float] = []  # wall s from message receipt to the last publish
        self.stream_latency: list[float] = []  # s from a sample's stamp to its state's publication
        self._wall_stamps = not self.get_parameter("use_sim_time").value
        self.max_latency = 0.0
        self._lock = threading.Lock()
        self._state = JointState(name=list(DOF_NAMES))
        self._imu = {name: Imu() for name in FRAMES}
        for name, msg in self._imu.items():
            msg.header.frame_id = FRAMES[name]
        self._accel = {body: AccelStamped() for body in ACCEL_FRAMES}
        for body, msg in self._accel.items():
            msg.header.frame_id = ACCEL_FRAMES[body]
        self._stop = threading.Event()
        self._thread = None
        if self.free:
            self._thread = threading.Thread(target=self._free_vibration, daemon=True)
            self._thread.start()
        else:
            self.create_subscription(JointState, "excitation", self._on_excitation, STREAM_QOS)
        self.get_logger().info(f"simulating at {self.rate:g} Hz; fundamental "
                               f"{modal.frequencies_hz[0]:.4f} Hz")

    def _republish_modal(self, info, publisher) -> None:
        if info.current_count_change > 0 and self._modal_msg.data:
            publisher.publish(self._modal_msg)

    # -- stepping -------------------------------------------------------------------------
    def _on_excitation(self, msg: JointState) -> None:
        received = time.perf_counter()
        stamp = stamp_ns(msg)
        with self._lock:
            try:
                if list(msg.name[:6]) != list(INPUT_NAMES) or len(msg.position) != len(msg.name):
                    self.sync.refuse(f"layout: {len(msg.name)} names {list(msg.name)[:6]}... "
                                     f"with {len(msg.position)} values; expected names "
                                     f"starting {list(INPUT_NAMES)}, one value each")
                todo = self.sync.accept(stamp, msg.position[:6])
            except Rejected as exc:
                self.get_logger().warn(f"excitation sample rejected: {exc}",
                                       throttle_duration_sec=1.0)
                return
            for k_stamp, u in todo:
                self._step(k_stamp, u)
        if self._wall_stamps:
            # Sample time (ROS time = system time here) to its state being published.
            self.stream_latency.append(1e-9 * (time.time_ns() - stamp))
            if len(self.stream_latency) > 100000:
                del self.stream_latency[:50000]
        elapsed = time.perf_counter() - received
        self.latency.append(elapsed)
        self.max_latency = max(self.max_latency, elapsed)
        if len(self.latency) > 100000:
            del self.latency[:50000]

    def _step(self, stamp_ns: int, u) -> None:
        y = self.stepper.step(u)
        header_stamp = to_time(stamp_ns)
        state = self._state
        state.header.stamp = header_stamp
        state.position = y[:6].tolist()
        state.velocity = y[6:12].tolist()
        # soil reactions and connection forces [N, N m] (structure.ReactionModel)
        state.effort = self.reactions.forces(y[:6], y[6:12], np.asarray(u, float)).tolist()
        self.state_pub.publish(state)
        acc = y[12:18].tolist()
        for body, msg in self._accel.items():
            k = 3 * BODIES[body]
            msg.header.stamp = header_stamp
            msg.accel.linear.y, msg.accel.linear.z = acc[k + 1], acc[k]
            msg.accel.angular.x = -acc[k + 2]  # right-handed about x (sensors.py)
            self.accel_pub[body].publish(msg)
        for name, msg in self._imu.items():
            accel, gyro, quat = sensor_readings(y, self.c, name)
            msg.header.stamp = header_stamp
            msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = (
                float(a) for a in accel)
            msg.angular_velocity.x = float(gyro[0])
            msg.orientation.x, msg.orientation.w = float(quat[0]), float(quat[3])
            self.imu_pub[name].publish(msg)
        self.steps += 1
        self.meter.tick()

    def _free_vibration(self) -> None:
        total = int(round(self.duration * self.rate)) if self.duration > 0 else None
        dt_ns = round(1e9 / self.rate)
        t0 = self.get_clock().now().nanoseconds
        start = time.monotonic()
        zero = np.zeros(6)
        k = 0
        while not self._stop.is_set() and (total is None or k < total):
            delay = start + k / self.rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            with self._lock:
                self._step(t0 + k * dt_ns, zero)
            k += 1

    def _on_reset(self, request, response):
        with self._lock:
            self.stepper.reset(self.x0)
            self.sync.reset()
        response.success = True
        response.message = "state reset to initial_state"
        return response

    # -- reporting ------------------------------------------------------------------------
    def summary(self) -> SimulatorSummary:
        lat = np.array(self.latency) if self.latency else np.zeros(1)
        stream = np.array(self.stream_latency) if self.stream_latency else np.full(1, np.nan)
        return {"node": "simulator",
                "stream_latency_p50_ms": 1e3 * float(np.percentile(stream, 50)),
                "stream_latency_p99_ms": 1e3 * float(np.percentile(stream, 99)),
                "steps": self.steps, "accepted": self.sync.accepted,
                "gap_samples_filled": self.sync.filled, "gaps": self.sync.gaps,
                "rejected": self.sync.rejected, "rejected_by_reason": self.sync.reasons,
                "step_latency_p50_ms": 1e3 * float(np.percentile(lat, 50)),
                "step_latency_p99_ms": 1e3 * float(np.percentile(lat, 99)),
                "final_state": self.stepper.state.tolist()}

    def _publish_diagnostics(self) -> None:
        lat = np.array(self.latency[-1000:]) if self.latency else np.zeros(1)
        level = OK
        if self.sync.filled or self.sync.rejected:
            level = WARN
        if not np.all(np.isfinite(self.stepper.state)):
            level = ERROR
        values = {"rate_achieved_hz": self.meter.rate, "steps": self.steps,
                  "step_latency_p50_ms": 1e3 * float(np.percentile(lat, 50)),
                  "step_latency_p99_ms": 1e3 * float(np.percentile(lat, 99)),
                  "step_latency_max_ms": 1e3 * self.max_latency,
                  "samples_missing": self.sync.filled, "gaps": self.sync.gaps,
                  "messages_rejected": self.sync.rejected,
                  "overruns": int(np.count_nonzero(lat > 1.0 / self.rate))}
        self.diag_pub.publish(diagnostic_array(self, level, "simulating", values))

    def destroy_node(self) -> None:
        """Stop the free-vibration thread and write the summary, then destroy the node."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        write_summary(self.summary_file, self.summary())
        super().destroy_node()


def main(args=None) -> None:
    """Entry point of ``ros2 run building_vibration simulator``."""
    raise SystemExit(run_node(SimulatorNode, args))


if __name__ == "__main__":
    main()
