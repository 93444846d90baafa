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

"""Install building_vibration: an ament_python package that also installs with pip."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "building_vibration"

setup(
    name=PACKAGE,
    version="0.1.0",
    description="Tall building and foundation under stochastic wind and earthquake: "
    "6-DOF model, spectra, real-time ROS 2 streaming",
    license="Apache-2.0",
    python_requires=">=3.10",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={PACKAGE: ["py.typed", "message_definitions.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/config/records", sorted(glob("config/records/*"))),
        (f"share/{PACKAGE}/config/scenarios", sorted(glob("config/scenarios/*.yaml"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.py"))),
    ],
    # mcap writes and reads the logs (zstandard, lz4: its chunk compressions); matplotlib
    # draws the report; tqdm shows progress on long work.
    install_requires=["numpy>=1.25", "scipy>=1.10", "mcap>=1.6", "zstandard>=0.22",
                      "lz4>=4", "PyYAML>=6", "matplotlib>=3.7", "tqdm>=4.60"],
    extras_require={
        # ROS 2 Jazzy from PyPI wheels, for machines without a ROS install.
        "ros": ["ros-jazzy-rclpy[fastrtps]", "ros-jazzy-common-interfaces"],
        # rosbags and mcap-ros2-support are independent readers of the logs in the tests;
        # test_msgs provides the types of rosbag2's own test files; ruff and mypy are the
        # lint and type checks test_lint.py runs; pytest-xdist runs the untimed tests on
        # every core (make test).
        "test": ["pytest>=7", "pytest-xdist>=3.5", "sympy>=1.12", "hypothesis>=6",
                 "rosbags>=0.10", "ruff>=0.5", "mypy>=1.8", "mcap-ros2-support>=0.5",
                 "ros-jazzy-test-msgs",
                 # the ensemble tests run a dask LocalCluster and read the Parquet table
                 "dask[distributed]>=2024.1", "pyarrow>=14"],
        "bench": ["openseespy>=3.5", "pyoma-2>=1.4"],
        # ensembles on a Dask cluster (dask.distributed) and their Parquet table (pyarrow)
        "ensemble": ["dask[distributed]>=2024.1", "pyarrow>=14"],
    },
    zip_safe=False,
    entry_points={
        # pytest fixtures for users' topic-level tests (building_vibration/nodes/testing.py)
        "pytest11": ["building_vibration = building_vibration.nodes.testing"],
        "console_scripts": [
            "building-vibration = building_vibration.quick:main",
            "excitation = building_vibration.nodes.excitation_node:main",
            "simulator = building_vibration.nodes.simulator_node:main",
            "monitor = building_vibration.nodes.monitor_node:main",
            "replay = building_vibration.nodes.replay_node:main",
            "pipeline = building_vibration.nodes.pipeline_node:main",
        ],
    },
)
