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
The package without ROS: the core suite runs, the ROS tests skip, MCAP logs are written.

A plain Python install is simulated in child processes: a ``sitecustomize`` on their
PYTHONPATH refuses every ROS module (rclpy, the message packages, ament, launch) and
hides the ament index from :mod:`building_vibration.msgdefs`, so only the message
definitions shipped with the package are left.
"""

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from building_vibration import msgdefs
from building_vibration.topics import TOPICS

REPO = Path(__file__).resolve().parents[1]

BLOCKER = textwrap.dedent('''
    import importlib.abc
    import importlib.machinery
    import sys

    ROS = {"rclpy", "rosidl_runtime_py", "rosidl_parser", "rpyutils", "ament_index_python",
           "launch", "launch_ros", "launch_testing", "builtin_interfaces", "std_msgs",
           "sensor_msgs", "geometry_msgs", "diagnostic_msgs", "rosgraph_msgs",
           "rcl_interfaces", "std_srvs", "test_msgs", "rosbag2_py"}


    class NoRos(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ROS:
                raise ModuleNotFoundError(f"No module named {name!r} (plain Python)",
                                          name=name)
            if name == "building_vibration.msgdefs":
                spec = importlib.machinery.PathFinder.find_spec(name, path)
                run = spec.loader.exec_module

                def exec_module(module):
                    run(module)
                    module._prefixes = lambda: []  # no ament index, no ROS share

                spec.loader.exec_module = exec_module
                return spec
            return None


    sys.meta_path.insert(0, NoRos())
''')


@pytest.fixture(scope="module")
def plain_env(tmp_path_factory):
    site = tmp_path_factory.mktemp("plain_site")
    (site / "sitecustomize.py").write_text(BLOCKER)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in [str(site), env.get("PYTHONPATH", "")]
                                        if p)
    env.pop("AMENT_PREFIX_PATH", None)
    return env


def test_the_shipped_message_definitions_equal_the_installed_ones():
    pytest.importorskip("sensor_msgs", reason="ROS 2 message packages are not installed")
    shipped = json.loads(msgdefs.SHIPPED.read_text(encoding="utf-8"))
    installed = msgdefs.snapshot(sorted({t.type for t in TOPICS.values()}))
    assert sorted(shipped) == sorted(installed)
    for name, entry in installed.items():
        assert shipped[name] == entry, f"{name}: rerun python -m building_vibration.msgdefs"
    assert all(e["hash"].startswith("RIHS01_") for e in shipped.values())


def test_the_blocker_really_hides_ros(plain_env):
    code = ("import building_vibration.msgdefs as m\n"
            "print(m._prefixes())\n"
            "import rclpy\n")
    proc = subprocess.run([sys.executable, "-c", code], env=plain_env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 1
    assert proc.stdout.strip() == "[]"
    assert "No module named 'rclpy' (plain Python)" in proc.stderr


def test_without_ros_the_offline_pipeline_writes_an_mcap_log_rosbags_reads(plain_env,
                                                                          tmp_path):
    cli = [sys.executable, "-m", "building_vibration"]
    steps = [["excite", "--duration", "2", "--rate", "100", "--seed", "1", "--output",
              str(tmp_path / "exc.mcap")],
             ["simulate", "--input", str(tmp_path / "exc.mcap"), "--output",
              str(tmp_path / "run.mcap")]]
    for args in steps:
        proc = subprocess.run(cli + args, env=plain_env, capture_output=True, text=True,
                              timeout=180, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr[-2000:]
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    with AnyReader([tmp_path / "run.mcap"],
                   default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        assert by_topic["/state"].msgtype == "sensor_msgs/msg/JointState"
        count = sum(1 for _ in reader.messages(connections=[by_topic["/state"]]))
        inputs = sum(1 for _ in reader.messages(connections=[by_topic["/excitation"]]))
    assert count == inputs == 201  # 2 s at 100 Hz, both ends
    shipped = json.loads(msgdefs.SHIPPED.read_text(encoding="utf-8"))
    from mcap.reader import make_reader
    with open(tmp_path / "run.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
    channels = {c.topic: c for c in summary.channels.values()}
    schema = summary.schemas[channels["/state"].schema_id]
    assert channels["/state"].metadata["topic_type_hash"] == \
        shipped["sensor_msgs/msg/JointState"]["hash"]
    assert schema.data.decode().startswith(shipped["sensor_msgs/msg/JointState"]["msg"])
    assert "MSG: std_msgs/Header" in schema.data.decode()


def test_on_plain_python_the_core_tests_pass_and_the_ros_tests_skip_with_a_reason(
        plain_env, tmp_path):
    ros_files = ["test_integration.py", "test_recording.py", "test_plugin.py",
                 "test_bringup_launch.py"]
    # (the offline MCAP path without ROS: test_without_ros_the_offline_pipeline_...)
    core_files = ["test_layout.py", "test_bag.py"]
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p",
                           "no:cacheprovider", "--rootdir", str(REPO),
                           *[str(REPO / "test" / f) for f in ros_files + core_files]],
                          env=plain_env, capture_output=True, text=True, timeout=400,
                          cwd=tmp_path)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    for name in ros_files:
        assert re.search(rf"SKIPPED \[\d+\] \S*test/{name}:\d+: .*is not (importable|installed)",
                         out), f"{name} was not skipped with a reason:\n{out[-3000:]}"
    passed = int(re.search(r"(\d+) passed", out).group(1))
    assert passed >= 20, out[-3000:]
    assert "error" not in out.splitlines()[-1]


@pytest.mark.parametrize("command", [["run", "--duration", "5"], ["replay", "any.mcap"]])
def test_without_ros_the_ros_commands_are_refused_in_one_line(plain_env, tmp_path, command):
    proc = subprocess.run([sys.executable, "-m", "building_vibration", *command],
                          env=plain_env, capture_output=True, text=True, timeout=60,
                          cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"building-vibration: error: {command[0]} runs ROS 2 nodes and needs rclpy, which is "
        "not importable: pip install 'building_vibration[ros]' (the ROS 2 wheels) or "
        "source a ROS 2 Jazzy install"]
    assert list(tmp_path.iterdir()) == []
