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
from typing import Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from building_vibration.cdr import CdrError
from building_vibration.link import (
    BATCH_TOPIC,
    REAL_TIME_BATCH_S,
    STATE_BATCH_TOPIC,
    STEP_COLUMNS,
    TAIL_S,
    BatchCollector,
    InProcessLink,
    InputReader,
    StepPayloads,
    encode_batches,
)
from building_vibration.modal import modal_analysis
from building_vibration.node_parameters import SIMULATOR
from building_vibration.nodes.common import (
    LEVELS,
    STATIC_QOS,
    STREAM_QOS,
    InputThread,
    NodeStartError,
    RateMeter,
    build_model,
    declare_all,
    diagnostic_array,
    in_process_reader,
    load_model_config,
    run_node,
    write_summary,
)
from building_vibration.nodes.step_messages import StepPublishers
from building_vibration.runlog import modal_json
from building_vibration.simulation import LiveSimulation
from building_vibration.streaming import (
    InputWatch,
    ReaderCount,
    duplicate_publishers,
    paced,
    use_fifo,
)
from building_vibration.summaries import SimulatorSummary

#: the longest a step waits for its state/batch message while steps come [s]
HOLD_S = REAL_TIME_BATCH_S


class SimulatorNode(Node):
    """Publishes ``state``, ``roof/imu``, ``foundation/imu``, ``modal``, /diagnostics."""

    def __init__(self, link: InProcessLink | None = None) -> None:
        super().__init__("simulator")
        config, params, _ = build_model(load_model_config(self))
        p = declare_all(self, SIMULATOR, config)
        self.rate, self.free, self.duration = p["rate"], p["free_vibration"], p["duration"]
        self.summary_file, x0 = p["summary_file"], p["initial_state"]
        if len(x0) != 12 or not all(math.isfinite(v) for v in x0):
            raise NodeStartError(f"parameter initial_state: expected 12 finite numbers, got "
                                 f"{list(x0)}")
        self.sim = LiveSimulation(params, self.rate, x0, max_gap=p["max_gap"])
        if p["fifo_priority"]:  # the thread that spins the callbacks (and free vibration)
            done, line = use_fifo(p["fifo_priority"])
            (self.get_logger().info if done else self.get_logger().warn)(f"stepping: {line}")

        self.outputs = StepPublishers(self)
        # Transient local for late joiners, and published again whenever a subscriber
        # matches, so a default (volatile) subscriber receives it too.
        self._modal_msg = String()
        modal_pub = self.create_publisher(
            String, "modal", STATIC_QOS, event_callbacks=PublisherEventCallbacks(
                matched=lambda info: self._republish_modal(info, modal_pub)))
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_timer(p["diagnostics_period"], self._publish_diagnostics)
        modal = modal_analysis(self.sim.model)
        self._modal_msg.data = modal_json(modal)
        modal_pub.publish(self._modal_msg)

        self.meter = RateMeter()
        self.input_watch = InputWatch("excitation", timeout=max(2.0, 20.0 / self.rate))
        self._wall_stamps = not self.get_parameter("use_sim_time").value
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None
        self.input_thread: InputThread | None = None
        self.payloads, self._read = StepPayloads(), InputReader(p["input_batches"])
        # state/batch: one per input batch, or collected (output_batch steps, <= 50 ms)
        self.batch_pub, self._held = None, BatchCollector(p["output_batch"], STEP_COLUMNS)
        self.link, self._batch_topic = link, self.resolve_topic_name(STATE_BATCH_TOPIC)
        self._batch_readers: Callable[[], object] = lambda: True
        if p["input_batches"] or p["output_batch"]:
            self.batch_pub = self.create_publisher(JointState, STATE_BATCH_TOPIC, STREAM_QOS)
            # a monitor in this process takes state/batch from the link; the middleware
            # then serves only readers elsewhere
            self._batch_readers = (ReaderCount(self.batch_pub)
                                   if link is not None and link.readers(self._batch_topic)
                                   else lambda: True)
            if not p["input_batches"]:
                self.create_timer(TAIL_S, self._flush_held,
                                  clock=Clock(clock_type=ClockType.STEADY_TIME))
        if self.free:
            self._thread = threading.Thread(target=self._free_vibration, daemon=True)
            self._thread.start()
        elif link is not None:  # one process: the excitation's pacer hands the samples
            link.subscribe(self.resolve_topic_name("excitation"),
                           in_process_reader(self._on_samples))
        else:  # raw: read by InputReader, on the input thread or drained by run_node
            sub = self.create_subscription(JointState, BATCH_TOPIC if p["input_batches"]
                                           else "excitation", self._on_input, STREAM_QOS,
                                           raw=True)
            # batches: through the executor, whose drain loop takes a burst at once (the
            # thread fell behind at 200 Hz x20: 6,650-23,300 of 120,000 filled, the drain 0)
            if p["input_thread"] and not p["input_batches"]:
                self.input_thread = InputThread(self, sub, self._on_input)
                if not self.input_thread.start():
                    self.get_logger().warn("this rclpy has no persistent wait set (private "
                                           "API changed): the input goes through the "
                                           "executor")
        self.get_logger().info(f"simulating at {self.rate:g} Hz; fundamental "
                               f"{modal.frequencies_hz[0]:.4f} Hz")

    def _republish_modal(self, info, publisher) -> None:
        if info.current_count_change > 0 and self._modal_msg.data:
            publisher.publish(self._modal_msg)

    # -- stepping -------------------------------------------------------------------------
    def _on_input(self, data: bytes, info=None) -> None:
        """Integrate one excitation message; publish each step's messages (those read)."""
        self._integrate(data, self._read)

    def _on_samples(self, samples: tuple, info=None) -> None:
        """Integrate samples (stamps [ns], names, rows) handed over in this process."""
        self._integrate(samples, tuple)

    def _integrate(self, data, read: Callable) -> None:
        received = time.perf_counter()
        self.input_watch.seen()
        with self._lock:
            try:
                stamps, names, rows = read(data)
            except CdrError as exc:
                refused = [self.sim.refuse_message(str(exc))]
            else:
                steps, table, refused = self.sim.accept_batch(stamps, names, rows)
                if len(steps):
                    self._publish_steps(steps, table, stamped_input=True)
        if refused:
            self.get_logger().warn(f"excitation sample rejected: {refused[0]}",
                                   throttle_duration_sec=1.0)
        self.sim.latency.add(time.perf_counter() - received)

    def _publish_steps(self, stamps: np.ndarray, rows: np.ndarray,
                       stamped_input: bool = False) -> None:
        """Each step's messages (those read) as CDR bytes, then state/batch."""
        self.outputs.publish_rows(stamps, rows, self.payloads)
        if stamped_input and self._wall_stamps:
            # the last sample's time (ROS time = system time here) to its state's
            # publication - before the batches for the monitor, an internal link
            self.sim.stream_latency.add(1e-9 * (time.time_ns() - int(stamps[-1])))
        if self.batch_pub is not None:
            if self._read.batched:
                batches = encode_batches(stamps, STEP_COLUMNS, rows)
            else:  # collected: full batches, and what has waited HOLD_S
                batches = self._held.add(stamps, rows)
                if self._held.age() >= HOLD_S:
                    batches += self._held.flush()
            self._send_batches(batches)
        self.meter.tick(len(stamps))

    def _send_batches(self, batches: list[bytes]) -> None:
        """state/batch: to the middleware's readers, and to a monitor in this process."""
        if batches and self.batch_pub is not None and self._batch_readers():
            for payload in batches:
                self.batch_pub.publish(payload)
        if batches and self.link is not None:
            for payload in batches:
                self.link.deliver(self._batch_topic, payload)

    def _flush_held(self, everything: bool = False) -> None:
        """Publish the collected steps of state/batch (the stream's tail: no step came)."""
        with self._lock:
            if self.batch_pub is not None and (everything or self._held.age() >= HOLD_S):
                self._send_batches(self._held.flush())

    def _free_vibration(self) -> None:
        total = int(round(self.duration * self.rate)) if self.duration > 0 else None
        dt_ns, t0 = round(1e9 / self.rate), self.get_clock().now().nanoseconds
        zero = np.zeros((1, 6))
        for k in paced(self.rate, self._stop, total):
            with self._lock:
                y = self.sim.advance(zero[0])  # the outputs once, by step_table
                self._publish_steps(np.array([t0 + k * dt_ns]),
                                    self.sim.step_table(y[None, :], zero))

    def _on_reset(self, request, response):
        with self._lock:
            self.sim.reset()
        response.success = True
        response.message = "state reset to initial_state"
        return response

    # -- reporting ------------------------------------------------------------------------
    def summary(self) -> SimulatorSummary:
        return self.sim.summary()

    def _publish_diagnostics(self) -> None:
        level, values = self.sim.health()
        problems = [] if self.free else [
            self.input_watch.problem(), self.sim.rate_problem(),
            duplicate_publishers("excitation", self.count_publishers("excitation")),
            duplicate_publishers("state", self.count_publishers("state"))]
        found = "; ".join(p for p in problems if p)
        self.diag_pub.publish(diagnostic_array(
            self, LEVELS[max(level, 1 if found else 0)], found or "simulating",
            {"rate_achieved_hz": self.meter.rate, **values}))

    def destroy_node(self) -> None:
        """Stop the free-vibration thread and write the summary, then destroy the node."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.input_thread is not None:
            self.input_thread.close()
        try:
            self._flush_held(everything=True)
        except Exception:  # the context may be gone already: those steps are not sent
            pass
        write_summary(self.summary_file, self.summary())
        super().destroy_node()


def main(args=None) -> None:
    """Entry point of ``ros2 run building_vibration simulator``."""
    raise SystemExit(run_node(SimulatorNode, args))


if __name__ == "__main__":
    main()
