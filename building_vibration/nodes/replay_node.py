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
Replay node: publishes a recorded MCAP log onto its topics, like ``ros2 bag play``.

``ros2 run building_vibration replay --ros-args -p file:=run_dir`` (or
``building-vibration replay run_dir``).  Each recorded topic gets a publisher of its
type with the recorded QoS (:func:`building_vibration.replay.playback_qos`: transient
local kept for ``modal``); the recorded payload bytes are published as they are
(``Publisher.publish(bytes)``), timed by log_time divided by ``rate``.  With ``clock``
> 0 it publishes rosgraph_msgs/Clock on /clock from the log time, as
``ros2 bag play --clock``.  It exits when the log is played (unless ``loop``).
"""

from __future__ import annotations

import threading
import time

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from building_vibration.bag import BagError
from building_vibration.node_parameters import REPLAY
from building_vibration.nodes.common import (
    SENSOR_QOS,
    NodeStartError,
    declare_all,
    message_class,
    rclpy_qos,
    run_node,
    to_time,
    wait_for_readers,
    write_summary,
)
from building_vibration.replay import Playback, ReplaySettings, parse_remaps, playback_qos


class ReplayNode(Node):
    """Publishes the messages of ``file`` on their recorded (or remapped) topics."""

    def __init__(self) -> None:
        super().__init__("replay")
        p = declare_all(self, REPLAY)
        path, rate, loop, topics, remap = (p[k] for k in ("file", "rate", "loop", "topics",
                                                           "remap"))
        self.clock_hz, self.summary_file = p["clock"], p["summary_file"]
        self.wait_count, self.wait_timeout = p["wait_for_subscribers"], p["wait_timeout"]
        try:
            settings = ReplaySettings(path, rate, loop, tuple(t for t in topics if t),
                                      parse_remaps(list(remap)))
            self.playback = Playback(settings)
        except (BagError, ValueError) as exc:
            raise NodeStartError(f"replay: {exc}") from None
        self.publishers_by_topic = {}
        for name, info in self.playback.topics.items():
            try:
                msg_type = message_class(info.type)
            except (ImportError, AttributeError, ValueError):
                self.playback.skip_topic(name, f"message type {info.type!r} is not installed")
                self.get_logger().warn(f"skipping {name}: message type {info.type!r} is not "
                                       f"installed")
                continue
            out = self.playback.output_topic(name)
            self.publishers_by_topic[out] = self.create_publisher(
                msg_type, out, rclpy_qos(playback_qos(info)))
        if not self.publishers_by_topic:
            raise NodeStartError(f"replay: no topic of {path} can be published")
        self.clock_pub = (self.create_publisher(Clock, "/clock", SENSOR_QOS)
                          if self.clock_hz > 0 else None)
        self.done = threading.Event()
        self._stop = threading.Event()
        self.failed = 0
        self._thread = threading.Thread(target=self._play, daemon=True)
        self._thread.start()
        self.get_logger().info(f"playing {path}: {len(self.publishers_by_topic)} topics at "
                               f"rate {rate:g}" + (", looping" if loop else ""))

    def _play(self) -> None:
        try:
            wait_for_readers(lambda: sum(p.get_subscription_count()
                                         for p in self.publishers_by_topic.values()),
                             self.wait_count, self.wait_timeout, self._stop,
                             settle=0.3 if self.wait_count else 0.0)
            clock_period = 1.0 / self.clock_hz if self.clock_hz > 0 else None
            next_clock = 0.0
            clock_msg = Clock()
            for due in self.playback.messages(self._stop.is_set):
                delay = due.due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if self.clock_pub is not None and clock_period is not None and \
                        due.due >= next_clock:
                    clock_msg.clock = to_time(due.log_time)
                    self.clock_pub.publish(clock_msg)
                    next_clock = due.due + clock_period
                try:
                    self.publishers_by_topic[due.topic].publish(due.data)
                except Exception:  # a payload rclpy refuses: counted, the replay goes on
                    if self._stop.is_set() or not self.context.ok():
                        return
                    self.failed += 1
        except Exception as exc:  # the context goes away under us at shutdown
            if not self._stop.is_set() and self.context.ok():
                self.get_logger().error(f"replay stopped: {exc}")
        finally:
            self.done.set()

    def summary(self) -> dict:
        return {"node": "replay", "published": self.playback.published - self.failed,
                "failed": self.failed, "skipped_topics": self.playback.skipped_topics,
                "problems": self.playback.contents.problems,
                "finished": self.done.is_set() and not self._stop.is_set()}

    def destroy_node(self) -> None:
        """Stop playing and write the summary, then destroy the node."""
        finished = self.done.is_set()
        self._stop.set()
        self._thread.join(timeout=2.0)
        summary = self.summary()
        summary["finished"] = finished
        write_summary(self.summary_file, summary)
        super().destroy_node()


def main(args=None, exit: bool = True) -> int:
    """Entry point of ``ros2 run building_vibration replay``."""
    code = run_node(ReplayNode, args,
                    until=lambda node: isinstance(node, ReplayNode) and node.done.is_set())
    if exit:
        raise SystemExit(code)
    return code


if __name__ == "__main__":
    main()
