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
Playback of a recorded MCAP log: which messages, on which topics, with which QoS, when.

:class:`Playback` reads a log (:func:`building_vibration.bag.iter_bag`: this package's
files, ``ros2 bag record``'s, or any writer's with ros2msg schemas), applies the topic
selection and remapping, and yields each message with the wall time it is due at,
scheduled by log_time and divided by the rate factor, as ``ros2 bag play`` does.  The
replay node publishes what it yields; no ROS import here.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Iterator, NamedTuple

from building_vibration.bag import BagContents, BagError, TopicInfo, bag_files, iter_bag, scan_bag
from building_vibration.msgdefs import QosProfile, parse_qos_yaml

__all__ = ["ReplaySettings", "Playback", "Due", "parse_remaps", "playback_qos"]


def parse_remaps(items: list[str]) -> dict[str, str]:
    """``["/a:=/b", ...]`` -> {"/a": "/b"}; raises ValueError for a malformed entry."""
    out = {}
    for item in items:
        if not item:
            continue
        src, sep, dst = item.partition(":=")
        if not sep or not src.strip() or not dst.strip():
            raise ValueError(f"remap {item!r}: expected FROM:=TO, e.g. /excitation:=/input")
        out[src.strip()] = dst.strip()
    return out


def playback_qos(info: TopicInfo) -> QosProfile:
    """
    The QoS to publish a recorded topic with.

    That is the recorded publisher's (transient local kept), or reliable, volatile,
    keep_last 10 when none is recorded (rosbag2's rule).
    """
    try:
        offered = parse_qos_yaml(info.offered_qos_profiles)
    except ValueError:
        offered = []
    if not offered:
        return QosProfile()
    first = offered[0]
    durable = any(p.durability == "transient_local" for p in offered)
    reliable = all(p.reliability != "best_effort" for p in offered)
    depth = max(p.depth for p in offered)
    return QosProfile(depth=depth if depth > 0 else 10,
                      reliability="reliable" if reliable else "best_effort",
                      durability="transient_local" if durable else "volatile",
                      history="keep_last" if first.history != "keep_all" else "keep_all")


@dataclass(frozen=True)
class ReplaySettings:
    """What to play: the log, the speed factor, looping, topics and remapping."""

    path: str
    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] = ()
    remap: dict[str, str] = field(default_factory=dict)

    def check(self) -> None:
        """Raise ValueError (or BagError for the log) naming what is not allowed."""
        if not (0.01 <= self.rate <= 1000.0):
            raise ValueError(f"rate = {self.rate}: allowed 0.01 to 1000")
        if not self.path:
            raise ValueError("file is empty: give the .mcap file or run directory to play")
        bag_files(self.path)


class Due(NamedTuple):
    """A message to publish: its output topic, type, payload and due time [s, monotonic]."""

    topic: str
    type: str
    data: bytes
    due: float
    log_time: int


class Playback:
    """
    Iterate over the messages of a log, timed for playback.

    Parameters
    ----------
    settings : ReplaySettings
    clock : callable
        Monotonic seconds (tests inject one).
    """

    def __init__(self, settings: ReplaySettings, clock: Callable[[], float] = time.monotonic
                 ) -> None:
        settings.check()
        self.settings = settings
        self._clock = clock
        self.contents = BagContents()
        self.topics = self._scan()
        self.published = 0
        self.skipped_topics: dict[str, str] = {}

    def _scan(self) -> dict[str, TopicInfo]:
        """Topics and types of the log (reads the summary or streams it once)."""
        scan = scan_bag(self.settings.path)
        self.contents.problems = list(scan.problems)
        self.contents.skipped = scan.skipped
        wanted = self.settings.topics
        missing = [t for t in wanted if t not in scan.topics]
        if missing:
            raise BagError(f"topic {missing[0]} is not in the log (topics: "
                           f"{', '.join(sorted(scan.topics))})")
        return {name: info for name, info in scan.topics.items()
                if not wanted or name in wanted}

    def output_topic(self, name: str) -> str:
        """The topic a recorded topic is published on (after remapping)."""
        return self.settings.remap.get(name, name)

    def skip_topic(self, name: str, reason: str) -> None:
        """Do not publish a topic (e.g. its type is not installed)."""
        self.skipped_topics[name] = reason

    def messages(self, stop: Callable[[], bool] = lambda: False) -> Iterator[Due]:
        """Yield the selected messages with their due times, once or looping."""
        while True:
            start_wall = self._clock()
            first_log: int | None = None
            for m in iter_bag(self.settings.path, BagContents()):
                if stop():
                    return
                if m.topic not in self.topics or m.topic in self.skipped_topics:
                    continue
                if first_log is None:
                    first_log = m.log_time
                due = start_wall + (m.log_time - first_log) / 1e9 / self.settings.rate
                yield Due(self.output_topic(m.topic), m.type, m.data, due, m.log_time)
                self.published += 1
            if not self.settings.loop or first_log is None or stop():
                return

