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

:class:`StepPublishers` creates the five publishers (best-effort sensor streams whose
QoS users may override by parameter, ``qos_overrides./state.publisher.reliability``
...) and fills and publishes pre-allocated messages from a
:class:`~building_vibration.simulation.StepOutput`, stamped with the sample's time.
"""

from __future__ import annotations

from geometry_msgs.msg import AccelStamped
from rclpy.node import Node
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Imu, JointState

from building_vibration.link import StepPayloads
from building_vibration.nodes.common import rclpy_qos, to_time
from building_vibration.simulation import StepOutput
from building_vibration.structure import DOF_NAMES
from building_vibration.topics import ACCEL_FRAMES, OUTPUT
from building_vibration.topics import IMU_FRAMES as FRAMES

__all__ = ["StepPublishers"]


class StepPublishers:
    """Publishers and pre-allocated messages of ``state``, ``*/accel`` and ``*/imu``."""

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
        self._state = JointState(name=list(DOF_NAMES))
        self._imu = {name: Imu() for name in FRAMES}
        for name, msg in self._imu.items():
            msg.header.frame_id = FRAMES[name]
        self._accel = {body: AccelStamped() for body in ACCEL_FRAMES}
        for body, msg in self._accel.items():
            msg.header.frame_id = ACCEL_FRAMES[body]

    def publish_rows(self, stamps, rows, encoder: StepPayloads) -> None:
        """
        Publish steps given as rows of :data:`~building_vibration.link.STEP_COLUMNS`.

        Each topic that has a subscriber gets one message per step, as CDR bytes built
        for all the steps at once by ``encoder``; a topic nobody reads costs nothing.
        """
        pubs = {"state": self.state_pub, **{f"{b}/accel": p for b, p in self.accel_pub.items()},
                **{f"{n}/imu": p for n, p in self.imu_pub.items()}}
        read = [t for t, pub in pubs.items() if pub.get_subscription_count() > 0]
        if not read:
            return
        payloads = encoder.encode(stamps, rows, read)
        for k in range(len(stamps)):
            for topic in read:
                pubs[topic].publish(payloads[topic][k])

    def publish(self, out: StepOutput) -> None:
        """Fill and publish the messages of one step."""
        y, header_stamp = out.y, to_time(out.stamp_ns)
        state = self._state
        state.header.stamp = header_stamp
        state.position = y[:6].tolist()
        state.velocity = y[6:12].tolist()
        state.effort = out.effort.tolist()  # soil reactions, connection forces [N, N m]
        self.state_pub.publish(state)
        for body, msg in self._accel.items():
            linear, angular = out.accel[body]
            msg.header.stamp = header_stamp
            msg.accel.linear.y, msg.accel.linear.z = float(linear[1]), float(linear[2])
            msg.accel.angular.x = float(angular[0])
            self.accel_pub[body].publish(msg)
        for name, msg in self._imu.items():
            accel, gyro, quat = out.imu[name]
            msg.header.stamp = header_stamp
            msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = (
                float(a) for a in accel)
            msg.angular_velocity.x = float(gyro[0])
            msg.orientation.x, msg.orientation.w = float(quat[0]), float(quat[3])
            self.imu_pub[name].publish(msg)
