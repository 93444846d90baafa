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
The simulator's messages of one step: state, two body accelerations, two virtual IMUs.

:class:`StepPublishers` creates the five publishers (sensor streams whose QoS users may
override by parameter, ``qos_overrides./state.publisher.reliability`` ...) and publishes
the steps' messages, stamped with the samples' time, as CDR bytes built in numpy
(:class:`building_vibration.link.StepPayloads`).
"""

from __future__ import annotations

from geometry_msgs.msg import AccelStamped
from rclpy.node import Node
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Imu, JointState

from building_vibration.link import StepPayloads
from building_vibration.nodes.common import rclpy_qos
from building_vibration.streaming import ReaderCount
from building_vibration.topics import ACCEL_FRAMES, OUTPUT
from building_vibration.topics import IMU_FRAMES as FRAMES

__all__ = ["StepPublishers"]


class StepPublishers:
    """The publishers of ``state``, ``*/accel`` and ``*/imu``."""

    def __init__(self, node: Node) -> None:
        # Keep-last: a slow reader never holds the simulator up.  A fresh profile per
        # publisher: rclpy applies the QoS overrides to the object it is given.
        overrides = QoSOverridingOptions.with_default_policies()

        def publisher(kind, topic):
            return node.create_publisher(kind, topic, rclpy_qos(OUTPUT),
                                         qos_overriding_options=overrides)

        self.state_pub = publisher(JointState, "state")
        self.imu_pub = {name: publisher(Imu, f"{name}/imu") for name in FRAMES}
        self.accel_pub = {body: publisher(AccelStamped, f"{body}/accel")
                          for body in ACCEL_FRAMES}
        self.by_topic = {"state": self.state_pub,
                         **{f"{b}/accel": p for b, p in self.accel_pub.items()},
                         **{f"{n}/imu": p for n, p in self.imu_pub.items()}}
        self._readers = {t: ReaderCount(p) for t, p in self.by_topic.items()}

    def publish_rows(self, stamps, rows, encoder: StepPayloads) -> None:
        """
        Publish steps given as rows of :data:`~building_vibration.link.STEP_COLUMNS`.

        Each topic that has a subscriber gets one message per step, as CDR bytes built
        for all the steps at once by ``encoder``; a topic nobody reads costs nothing
        (its subscriber count is asked every READER_RECHECK_S, not every step).
        """
        pubs = self.by_topic
        read = [t for t, count in self._readers.items() if count() > 0]
        if not read:
            return
        payloads = encoder.encode(stamps, rows, read)
        for k in range(len(stamps)):
            for topic in read:
                pubs[topic].publish(payloads[topic][k])
