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
Excitation node: streams the wind and ground-motion input vector at a fixed rate.

It is the pacer of the pipeline.  Every sample k is one ``excitation`` message stamped
t_0 + k dt.  With ``real_time_factor`` 1 the stamps are wall-clock ROS time; with any
other factor the node publishes rosgraph_msgs/Clock on /clock (sim time starting at 0)
and the other nodes run with use_sim_time, as under Gazebo.

The wind, the expensive part, is generated ahead by a producer thread (``prefetch``
wall seconds, at most 600 s of simulated wind); the ground motion is generated as it
is streamed, so switching the earthquake on or off acts on the next sample, while a
change of the mean wind speed is cross-faded in after the prefetch horizon.
"""

from __future__ import annotations

import gc
import sys
import threading
import time
from typing import Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from building_vibration.link import (
    BATCH_TOPIC,
    BatchCollector,
    ExcitationPayloads,
    InProcessLink,
    excitation_batch,
)
from building_vibration.node_parameters import EXCITATION
from building_vibration.nodes.common import (
    LEVELS,
    SENSOR_QOS,
    STREAM_QOS,
    NodeStartError,
    RateMeter,
    SetParametersResult,
    build_model,
    declare_all,
    diagnostic_array,
    load_model_config,
    rclpy_qos,
    run_node,
    to_time,
    wait_for_readers,
    write_summary,
)
from building_vibration.streaming import (
    STREAM_STARTED,
    ClockTicks,
    Pacer,
    ReaderCount,
    SourceError,
    build_source,
    fine_timer_slack,
    prefetch_horizon,
    stream_health,
    stream_summary,
    use_fifo,
)
from building_vibration.summaries import ExcitationSummary
from building_vibration.topics import OUTPUT


class ExcitationNode(Node):
    """Publishes ``excitation`` (sensor_msgs/JointState), /clock and /diagnostics."""

    def __init__(self, link: InProcessLink | None = None) -> None:
        super().__init__("excitation")
        # the one-process pipeline's readers in this process (building_vibration.link)
        self.link = link
        self._local = {name: self.resolve_topic_name(name) for name in ("excitation",
                                                                        BATCH_TOPIC)}
        config = load_model_config(self)
        p = self.p = declare_all(self, EXCITATION, config)  # as declared, read-only after
        self.rate, self.rtf = p["rate"], p["real_time_factor"]
        self.batch = p["batch"] or excitation_batch(self.rate, self.rtf)
        # The ground filters are always built, so the earthquake can be switched on live.
        _, _, scenario = build_model(config, {"excitation.rate": self.rate,
                                              "excitation.wind": p["wind"],
                                              "excitation.earthquake": True})
        try:
            self.source = build_source(
                scenario, self.rate, seed=p["seed"], input_csv=p["input_csv"],
                earthquake=p["earthquake"], prefetch=prefetch_horizon(p["prefetch"], self.rtf),
                log=self.get_logger().info)
        except SourceError as exc:
            raise NodeStartError(str(exc)) from None
        self.add_on_set_parameters_callback(self._on_parameters)
        self.add_post_set_parameters_callback(self._after_parameters)

        self.pub = self.create_publisher(JointState, "excitation", STREAM_QOS)
        # The internal batched link to a simulator with input_batches (building_vibration.
        # link); the per-sample topics stay for every other reader.
        self.batch_pub = (self.create_publisher(JointState, BATCH_TOPIC, STREAM_QOS)
                          if self.batch > 1 else None)
        # The wind load alone as a wrench about s2 (force.y = W, torque.x = -M_W), for
        # tools that plot wrenches; the simulator reads the one named vector above.
        self.load_pub = self.create_publisher(WrenchStamped, "wind/load", rclpy_qos(OUTPUT))
        self.clock_pub = (self.create_publisher(Clock, "/clock", SENSOR_QOS)
                          if self.rtf != 1.0 else None)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_service(SetBool, "~/set_earthquake", self._on_set_earthquake)
        self.create_timer(p["diagnostics_period"], self._publish_diagnostics)

        self.pacer = Pacer(1.0 / (self.rate * self.rtf), chunk=round(0.01 * self.rate))
        self._t0_ns = 0  # the stamp of sample 0 [ns]: set when the stream starts
        self.meter = RateMeter()
        self.finished = False
        self._had_readers = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._stream, daemon=True)
        self.source.start()
        self._thread.start()
        self.get_logger().info(f"streaming {', '.join(self.source.channels)} at "
                               f"{self.rate:g} Hz, real-time factor {self.rtf:g}"
                               + (f"; {self.batch} samples a message on {BATCH_TOPIC}"
                                  if self.batch > 1 else ""))

    # -- live changes ---------------------------------------------------------------------
    def _on_parameters(self, params) -> SetParametersResult:
        """Validate a live set (types and ranges are checked by ``declare``'s callback)."""
        for p in params:
            reason = self.source.change_problem(p.name, p.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _after_parameters(self, params) -> None:
        """Apply a set that every check accepted."""
        for p in params:
            if p.name == "earthquake":
                self.source.request_earthquake(bool(p.value))
            elif p.name == "mean_wind_speed":
                self.source.request_mean_speed(float(p.value))

    def _on_set_earthquake(self, request, response):
        result = self.set_parameters([Parameter("earthquake", value=bool(request.data))])[0]
        response.success = result.successful
        response.message = ("earthquake " + ("on" if request.data else "off")
                            if result.successful else result.reason)
        return response

    # -- threads --------------------------------------------------------------------------
    def _subscribers(self) -> int:
        batched = self.batch_pub.get_subscription_count() if self.batch_pub else 0
        return self.pub.get_subscription_count() + batched + sum(
            self._local_readers(name) for name in self._local)

    def _local_readers(self, name: str) -> int:
        """The readers of topic ``name`` in this process (the one-process pipeline)."""
        return self.link.readers(self._local[name]) if self.link is not None else 0

    def _stream(self) -> None:
        fifo = False
        if self.p["fifo_priority"]:  # this thread only: not the wind producer
            fifo, line = use_fifo(self.p["fifo_priority"])
            (self.get_logger().info if fifo else self.get_logger().warn)(f"pacer: {line}")
        # a busy wait at a real-time priority would hold a core from every normal thread
        busy_wait = self.p["busy_wait"] and self.rtf == 1.0 and not fifo
        if self.p["busy_wait"]:
            (self.get_logger().info if busy_wait else self.get_logger().warn)(
                "pacer: waiting for each sample by reading the clock (busy_wait; a whole "
                "core)" if busy_wait else "pacer: busy_wait is for real time under the "
                "normal scheduler (here: " + ("off real time" if self.rtf != 1.0 else
                                             "SCHED_FIFO") + "); the pacer sleeps")
        while not self.source.ready and not self._stop.is_set():
            time.sleep(0.05)  # the wind generated ahead first: no burst at the start
        wanted, timeout = self.p["wait_for_subscribers"], self.p["wait_timeout"]
        readers = wait_for_readers(self._subscribers, wanted, timeout, self._stop)
        if readers < wanted:
            self.get_logger().warn(f"only {readers} of {wanted} subscribers after {timeout} s;"
                                   f" streaming anyway")
        self.get_logger().info(f"{STREAM_STARTED} ({readers} subscribers)")
        duration = self.p["duration"]
        total = (self.source.length if self.source.replay is not None else
                 (int(round(duration * self.rate)) if duration > 0 else None))
        emit, flush = self._emitter()
        fine_timer_slack()  # this thread's sleeps end within 1 us of when they are due
        # What start-up built is never garbage: a full collection walked it for 23-40 ms
        # at 1 kHz, and the pacer waited (docs/realtime.md).
        gc.collect()
        gc.freeze()
        # sample k is stamped origin + k dt and handed over at start + k dt: one instant
        origin_ns, start = Pacer.origin(lambda: self.get_clock().now().nanoseconds)
        self._t0_ns = 0 if self.rtf != 1.0 else origin_ns
        try:  # paced one by one in real time: a sample is published when it is due
            done = self.pacer.run(self.source, emit, self._stop, total,
                                  self.batch if self.rtf != 1.0 else 1, start=start,
                                  busy_wait=busy_wait)
            flush()
        except Exception as exc:  # the context goes away under us at shutdown
            if not self._stop.is_set() and self.context.ok():
                raise
            self.get_logger().debug(f"stream stopped at shutdown: {exc}")
            return
        if not done or self._stop.is_set():
            return  # stopped before the end: destroy_node writes the summary
        self.finished = True
        self.get_logger().info(f"stream finished after {self.pacer.published} samples")
        write_summary(self.p["summary_file"], self.summary())

    def _emitter(self) -> tuple[Callable[[int, np.ndarray], None], Callable[[], None]]:
        """
        (emit, flush): publish samples k.. (a row, or rows): /clock, per sample, batches.

        The per-sample ``excitation`` and ``wind/load`` messages are CDR bytes built in
        numpy (building_vibration.link), published to the topics that have a reader; the
        samples are collected for ``excitation/batch`` until ``batch`` are held (``flush``
        publishes what is left at the end).
        """
        dt_ns = round(1e9 / self.rate)
        ticks, clock, channels = ClockTicks(self.rate, self.rtf), Clock(), self.source.channels
        payloads, held = ExcitationPayloads(channels), BatchCollector(self.batch, channels)
        readers = [(pub, ReaderCount(pub)) for pub in (self.pub, self.load_pub)]
        # in one process: the samples handed to the nodes here, the middleware serving
        # only readers elsewhere (the batches too, then)
        local = self._local
        deliver = self.link.deliver if self.link is not None else (lambda _t, _d: None)
        local_samples = self._local_readers("excitation") > 0
        local_batches = self._local_readers(BATCH_TOPIC) > 0
        batch_readers = ReaderCount(self.batch_pub) if local_batches else (lambda: True)

        def publish_batches(batches: list[bytes]) -> None:
            if batches and self.batch_pub is not None:
                dds = batch_readers()
                for payload in batches:
                    if dds:
                        self.batch_pub.publish(payload)
                    if local_batches:
                        deliver(local[BATCH_TOPIC], payload)

        def emit(k: int, rows: np.ndarray) -> None:
            rows = np.atleast_2d(rows)
            stamps = self._t0_ns + (k + np.arange(len(rows), dtype=np.int64)) * dt_ns
            if self.clock_pub is not None and ticks.due(k, len(rows)):
                clock.clock = to_time(int(stamps[-1]))
                self.clock_pub.publish(clock)
            read = [pub for pub, count in readers if count()]
            if read:
                for messages in zip(*payloads.encode(stamps, rows)):
                    for pub, payload in zip((self.pub, self.load_pub), messages):
                        if pub in read:
                            pub.publish(payload)
            if local_samples:  # the arrays, after the middleware's readers have theirs
                deliver(local["excitation"], (stamps, channels, rows))
            publish_batches(held.add(stamps, rows))
            self.meter.tick(len(rows))

        return emit, lambda: publish_batches(held.flush())

    # -- reporting ------------------------------------------------------------------------
    def summary(self) -> ExcitationSummary:
        return stream_summary(self.pacer, self.rate, self.rtf, self.finished)

    def _publish_diagnostics(self) -> None:
        readers = self.pub.get_subscription_count()
        self._had_readers = self._had_readers or readers > 0
        level, message, values = stream_health(self.pacer, self.source, self.finished,
                                               readers, self._had_readers)
        self.diag_pub.publish(diagnostic_array(self, LEVELS[level], message, {
            "rate_achieved_hz": self.meter.rate / self.rtf,
            "messages_per_s": self.meter.rate, **values}))

    def destroy_node(self) -> None:
        """Stop the threads and write the summary, then destroy the node."""
        self._stop.set()
        self.source.stop()
        self._thread.join(timeout=2.0)
        if not self.finished:
            write_summary(self.p["summary_file"], self.summary())
        super().destroy_node()


def main(args=None) -> None:
    """Entry point of ``ros2 run building_vibration excitation``."""
    # Hand the interpreter lock to the pacing thread promptly while the wind producer
    # computes (the default switch interval is 5 ms, longer than a period): a setting of
    # this process, so it is made here and not in the node.
    sys.setswitchinterval(2e-4)
    raise SystemExit(run_node(ExcitationNode, args))


if __name__ == "__main__":
    main()
