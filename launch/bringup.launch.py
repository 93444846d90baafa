"""
Bring up building_vibration on a ROS 2 Jazzy install: ``ros2 launch building_vibration
bringup.launch.py``.

The three nodes with their config files from the package's share directory, the same
bring-up as ``building-vibration run`` on machines without the launch package.  Pass
``real_time_factor:=10`` to run faster than real time (the excitation node publishes
/clock and the others use sim time).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.conditions import UnlessCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory("building_vibration")
    config = os.path.join(share, "config")
    rtf = LaunchConfiguration("real_time_factor")
    sim_time = PythonExpression(["'", rtf, "' not in ('1', '1.0')"])
    return LaunchDescription([
        DeclareLaunchArgument("real_time_factor", default_value="1.0",
                              description="simulated seconds per wall second"),
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST",
                               condition=UnlessCondition(PythonExpression(
                                   ["'", os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", ""),
                                    "' != ''"]))),
        Node(package="building_vibration", executable="simulator", name="simulator",
             parameters=[os.path.join(config, "simulator.yaml"), {"use_sim_time": sim_time}]),
        Node(package="building_vibration", executable="monitor", name="monitor",
             parameters=[os.path.join(config, "monitor.yaml"), {"use_sim_time": sim_time}]),
        Node(package="building_vibration", executable="excitation", name="excitation",
             parameters=[os.path.join(config, "excitation.yaml"),
                         {"real_time_factor": rtf, "wait_for_subscribers": 2}]),
    ])
