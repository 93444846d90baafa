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
A launch_testing example for a ROS 2 Jazzy install: bringup.launch.py under test.

Run it with ``colcon test --packages-select building_vibration`` or
``launch_test test/test_bringup_launch.py`` after ``colcon build`` and sourcing the
workspace.  It launches the installed bring-up, checks that ``state`` and the roof IMU
stream at the configured rate to a default (reliable) subscriber, and that every node
exits cleanly at shutdown.  Where launch_testing is not installed (the PyPI wheels of
these machines) pytest skips it; test_layout.py checks it statically.
"""

import os
import time
import unittest

import pytest

pytest.importorskip(
    "launch_testing", reason="launch_testing is not installed: the launch_testing example "
    "runs on a ROS 2 Jazzy install (colcon test)")

# isort: split

import launch
import launch_testing.actions
import launch_testing.asserts
import rclpy
from ament_index_python.packages import get_package_share_directory
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from sensor_msgs.msg import Imu, JointState

RATE_HZ = 200.0  # config/excitation.yaml's rate
SECONDS = 5.0  # of streaming to check


@pytest.mark.launch_test
def generate_test_description():
    bringup = os.path.join(get_package_share_directory("building_vibration"), "launch",
                           "bringup.launch.py")
    return launch.LaunchDescription([
        IncludeLaunchDescription(PythonLaunchDescriptionSource(bringup),
                                 launch_arguments={"real_time_factor": "1.0"}.items()),
        launch_testing.actions.ReadyToTest(),
    ])


class TestStreams(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        rclpy.init()
        cls.node = rclpy.create_node("bringup_probe")

    @classmethod
    def tearDownClass(cls):
        cls.node.destroy_node()
        rclpy.shutdown()

    def test_state_and_roof_imu_stream_at_the_rate(self):
        got = {"state": [], "roof/imu": []}
        self.node.create_subscription(JointState, "state", got["state"].append, 10)
        self.node.create_subscription(Imu, "roof/imu", got["roof/imu"].append, 10)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not got["state"]:
            rclpy.spin_once(self.node, timeout_sec=0.1)
        start = {k: len(v) for k, v in got.items()}
        t0 = time.monotonic()
        while time.monotonic() - t0 < SECONDS:
            rclpy.spin_once(self.node, timeout_sec=0.05)
        for topic, messages in got.items():
            rate = (len(messages) - start[topic]) / (time.monotonic() - t0)
            self.assertGreater(rate, 0.8 * RATE_HZ, topic)
        state = got["state"][-1]
        self.assertEqual(list(state.name), ["z1", "y1", "phi1", "z2", "y2", "phi2"])
        imu = got["roof/imu"][-1]
        self.assertEqual(imu.header.frame_id, "building_roof")
        self.assertAlmostEqual(imu.linear_acceleration.z, 9.80665, delta=0.5)  # +g at rest


@launch_testing.post_shutdown_test()
class TestShutdown(unittest.TestCase):

    def test_every_node_exits_cleanly(self, proc_info):
        launch_testing.asserts.assertExitCodes(proc_info)
