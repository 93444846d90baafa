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
Bring up building_vibration on a ROS 2 Jazzy install.

``ros2 launch building_vibration bringup.launch.py``.

The three nodes with their config files from the package's share directory, the same
bring-up as ``building-vibration run`` on machines without the launch package.

Arguments:
- ``real_time_factor`` (default 1.0): simulated seconds per wall second; any other
  value makes the excitation node publish /clock and the other nodes use sim time
  (``real_time_factor:=10`` and ``:=10.0`` are the same: the value is a number);
- ``use_sim_time`` (default: automatic, true when real_time_factor != 1);
- ``building_config`` (default: the reference building): the building YAML for all
  three nodes;
- ``namespace`` (default: none): the namespace of the three nodes and their topics.

DDS discovery is left to the environment (ROS_AUTOMATIC_DISCOVERY_RANGE).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    share = get_package_share_directory("building_vibration")
    config = os.path.join(share, "config")
    rtf = LaunchConfiguration("real_time_factor")
    namespace = LaunchConfiguration("namespace")
    building = LaunchConfiguration("building_config")
    # A number, not a string, decides sim time: 1, 1.0 and 1.00 are all real time.
    sim_time = PythonExpression([
        "(float('", rtf, "') != 1.0) if '", LaunchConfiguration("use_sim_time"),
        "' == 'auto' else ('", LaunchConfiguration("use_sim_time"),
        "'.lower() in ('true', '1'))"])
    # The internal links as building-vibration run sets them (building_vibration.link.
    # link_parameters, docs/realtime.md): the monitor always reads batches (50 ms of
    # samples a message in real time, 10 ms of wall time off it: the excitation's batch
    # 0); the simulator too off real time, one sample a message in real time (its
    # latency), collecting its steps for the monitor (sent 50 ms after the first).
    batched = PythonExpression(["float('", rtf, "') != 1.0"])
    collected = PythonExpression(["0 if float('", rtf, "') != 1.0 else 200"])
    common = {"building_config": building}
    timed = {"use_sim_time": ParameterValue(sim_time, value_type=bool)}
    return LaunchDescription([
        DeclareLaunchArgument("real_time_factor", default_value="1.0",
                              description="simulated seconds per wall second [-]"),
        DeclareLaunchArgument("use_sim_time", default_value="auto",
                              description="true, false, or auto (true when "
                                          "real_time_factor != 1)"),
        DeclareLaunchArgument("building_config", default_value="",
                              description="building YAML for all three nodes ('' : the "
                                          "reference building)"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of the nodes and their topics"),
        Node(package="building_vibration", executable="simulator", name="simulator",
             namespace=namespace,
             parameters=[os.path.join(config, "simulator.yaml"), common, timed,
                         {"input_batches": ParameterValue(batched, value_type=bool),
                          "output_batch": ParameterValue(collected, value_type=int)}]),
        Node(package="building_vibration", executable="monitor", name="monitor",
             namespace=namespace,
             parameters=[os.path.join(config, "monitor.yaml"), common, timed,
                         {"input_batches": True}]),
        Node(package="building_vibration", executable="excitation", name="excitation",
             namespace=namespace,
             parameters=[os.path.join(config, "excitation.yaml"), common,
                         {"real_time_factor": ParameterValue(rtf, value_type=float),
                          "batch": 0,  # automatic (10 ms of wall time, at least 10)
                          "wait_for_subscribers": 2}]),
    ])
