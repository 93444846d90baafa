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

"""Install layout as colcon makes it, ros2 run resolution, and the launch file."""

import ast
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from building_vibration.nodes.testing import node_environment

REPO = Path(__file__).resolve().parents[1]
EXECUTABLES = ("excitation", "simulator", "monitor")  # the launch file's nodes
INSTALLED = (*EXECUTABLES, "replay")


def _needs_rclpy():
    pytest.importorskip("rclpy", reason="rclpy is not importable: ROS 2 tests skipped")


@pytest.fixture(scope="module")
def colcon_prefix(tmp_path_factory):
    """setup.py install the way colcon's ament_python build does it."""
    work = tmp_path_factory.mktemp("colcon")
    prefix = work / "install"
    cmd = [sys.executable, "setup.py", "egg_info", "--egg-base", str(work / "egg"),
           "build", "--build-base", str(work / "build"), "install", "--prefix", str(prefix),
           "--record", str(work / "record.txt"), "--single-version-externally-managed"]
    (work / "egg").mkdir()
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return prefix


def test_executables_resolve_as_ros2_run_does(colcon_prefix):
    pytest.importorskip("ament_index_python", reason="ament_index_python is not "
                        "importable: ROS 2 tests skipped")
    env = dict(os.environ, AMENT_PREFIX_PATH=str(colcon_prefix))
    code = ("from ament_index_python.packages import get_package_prefix, "
            "get_package_share_directory\n"
            "print(get_package_prefix('building_vibration'))\n"
            "print(get_package_share_directory('building_vibration'))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    prefix, share = out.stdout.split()
    assert Path(prefix) == colcon_prefix
    for name in INSTALLED:
        exe = Path(prefix) / "lib" / "building_vibration" / name
        assert exe.is_file() and os.access(exe, os.X_OK), exe
    for name in ("package.xml", "config/building.yaml", "config/excitation.yaml",
                 "config/simulator.yaml", "config/monitor.yaml",
                 "config/records/synthetic_pulse.AT2", "launch/bringup.launch.py"):
        assert (Path(share) / name).is_file(), name


def test_an_installed_executable_runs(colcon_prefix, tmp_path):
    _needs_rclpy()
    site = next(colcon_prefix.glob("lib/python3*/site-packages"))
    env = dict(node_environment(), AMENT_PREFIX_PATH=str(colcon_prefix),
               PYTHONPATH=str(site))
    exe = colcon_prefix / "lib" / "building_vibration" / "simulator"
    # A bad parameter makes the real node start, load its config from the install's share
    # directory, refuse the value and exit 2: proof that the installed executable runs.
    proc = subprocess.run([str(exe), "--ros-args", "-p", "rate:=0.5"], env=env,
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "parameter rate = 0.5: out of range" in proc.stdout + proc.stderr
    from building_vibration import runner
    resolved = subprocess.run(
        [sys.executable, "-c", "from building_vibration.runner import node_command;"
         "print(node_command('monitor')[0])"], env=env, capture_output=True, text=True,
        timeout=60)
    assert resolved.stdout.strip() == str(colcon_prefix / "lib" / "building_vibration"
                                          / "monitor")
    assert runner.NODES == ("simulator", "monitor", "excitation")


def test_an_installed_node_runs_and_stops_cleanly(colcon_prefix, tmp_path):
    _needs_rclpy()
    import signal
    import time
    site = next(colcon_prefix.glob("lib/python3*/site-packages"))
    env = dict(node_environment(), AMENT_PREFIX_PATH=str(colcon_prefix),
               PYTHONPATH=str(site))
    exe = colcon_prefix / "lib" / "building_vibration" / "simulator"
    summary = tmp_path / "sim.json"
    proc = subprocess.Popen([str(exe), "--ros-args", "-p", "free_vibration:=true",
                             "-p", "initial_state:=[0.0,0.0,0.0,0.0,0.01,0.0,0.0,0.0,0.0,0.0,"
                             "0.0,0.0]", "-p", f"summary_file:={summary}"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(6.0)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "simulating at 200 Hz" in out
    import json
    steps = json.loads(summary.read_text())["steps"]
    assert steps > 200  # it integrated free vibration in real time for seconds


def _launch_nodes():
    tree = ast.parse((REPO / "launch" / "bringup.launch.py").read_text())
    nodes = []
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Node":
            kw = {k.arg: k.value for k in call.keywords}
            files = [a.args[-1].value for a in ast.walk(kw["parameters"])
                     if isinstance(a, ast.Call) and getattr(a.func, "attr", "") == "join"]
            nodes.append((kw["package"].value, kw["executable"].value, files))
    return nodes


def test_launch_file_names_only_installed_executables_and_files():
    setup = (REPO / "setup.py").read_text()
    nodes = _launch_nodes()
    assert sorted(n[1] for n in nodes) == sorted(EXECUTABLES)
    for package, executable, files in nodes:
        assert package == "building_vibration"
        assert f'"{executable} = building_vibration.nodes.{executable}_node:main"' in setup
        assert files == [f"{executable}.yaml"]
        assert (REPO / "config" / files[0]).is_file()


class _Launch:
    """Just enough of launch / launch_ros to evaluate the launch file's substitutions."""

    class LaunchDescription(list):
        pass

    class DeclareLaunchArgument:
        def __init__(self, name, default_value="", description=""):
            self.name, self.default, self.description = name, default_value, description

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

    class PythonExpression:
        def __init__(self, parts):
            self.parts = parts

    class Node:
        def __init__(self, **kwargs):
            self.kwargs = kwargs

    class ParameterValue:
        def __init__(self, value, value_type=None):
            self.value, self.value_type = value, value_type


def _perform(value, args):
    """Evaluate a substitution as launch does: configurations as text, then Python."""
    if isinstance(value, _Launch.LaunchConfiguration):
        return args[value.name]
    if isinstance(value, _Launch.PythonExpression):
        return str(eval("".join(str(_perform(p, args)) for p in value.parts)))
    if isinstance(value, _Launch.ParameterValue):
        text = _perform(value.value, args)
        # launch_ros parses the text as YAML, then checks/converts to value_type
        import yaml
        parsed = yaml.safe_load(text) if isinstance(text, str) else text
        if value.value_type is float and isinstance(parsed, int) and \
                not isinstance(parsed, bool):
            parsed = float(parsed)
        assert isinstance(parsed, value.value_type), (text, value.value_type)
        return parsed
    if isinstance(value, dict):
        return {k: _perform(v, args) for k, v in value.items()}
    if isinstance(value, list):
        return [_perform(v, args) for v in value]
    return value


def _run_launch(monkeypatch, **given):
    import importlib.util
    import sys
    import types
    modules = {"launch": {"LaunchDescription": _Launch.LaunchDescription},
               "launch.actions": {"DeclareLaunchArgument": _Launch.DeclareLaunchArgument},
               "launch.substitutions": {"LaunchConfiguration": _Launch.LaunchConfiguration,
                                        "PythonExpression": _Launch.PythonExpression},
               "launch_ros": {}, "launch_ros.actions": {"Node": _Launch.Node},
               "launch_ros.parameter_descriptions": {
                   "ParameterValue": _Launch.ParameterValue},
               "ament_index_python": {}, "ament_index_python.packages": {
                   "get_package_share_directory": lambda package: str(REPO)}}
    for name, attrs in modules.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix)
    spec = importlib.util.spec_from_file_location("bringup", REPO / "launch" /
                                                  "bringup.launch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    args = {a.name: a.default for a in description
            if isinstance(a, _Launch.DeclareLaunchArgument)}
    args.update(given)
    nodes = {}
    for node in description:
        if isinstance(node, _Launch.Node):
            params = {}
            for p in node.kwargs["parameters"]:
                if isinstance(p, dict):
                    params.update(_perform(p, args))
            nodes[node.kwargs["executable"]] = (params, _perform(node.kwargs["namespace"],
                                                                 args))
    return nodes


@pytest.mark.parametrize("given, sim_time", [
    ({}, False), ({"real_time_factor": "10"}, True), ({"real_time_factor": "1.00"}, False),
    ({"real_time_factor": "1"}, False), ({"real_time_factor": "0.5"}, True),
    ({"use_sim_time": "true"}, True), ({"real_time_factor": "10", "use_sim_time": "false"},
                                       False),
])
def test_launch_arguments_give_numbers_and_a_numeric_sim_time_decision(monkeypatch, given,
                                                                       sim_time):
    nodes = _run_launch(monkeypatch, **given)
    rtf = nodes["excitation"][0]["real_time_factor"]
    assert isinstance(rtf, float) and rtf == float(given.get("real_time_factor", "1.0"))
    for name in ("simulator", "monitor"):
        assert nodes[name][0]["use_sim_time"] is sim_time
    # the links as the runner sets them (the same function decides)
    from building_vibration.link import link_parameters
    for name, link in link_parameters(rtf).items():
        assert {key: nodes[name][0][key] for key in link} == link, name
    assert "use_sim_time" not in nodes["excitation"][0]  # the clock source runs on wall time


def test_launch_passes_the_namespace_and_building_config_to_every_node(monkeypatch):
    nodes = _run_launch(monkeypatch, namespace="bldg", building_config="/tmp/b.yaml")
    for params, namespace in nodes.values():
        assert namespace == "bldg" and params["building_config"] == "/tmp/b.yaml"


def test_the_one_private_rclpy_hook_the_executor_overrides_still_exists():
    """TolerantExecutor overrides Executor._take_subscription(sub); fail if rclpy changes it."""
    _needs_rclpy()
    import inspect

    from rclpy.executors import Executor, SingleThreadedExecutor

    from building_vibration.nodes.common import TolerantExecutor
    hook = getattr(Executor, "_take_subscription", None)
    assert hook is not None, "rclpy no longer has Executor._take_subscription"
    assert list(inspect.signature(hook).parameters) == ["self", "sub"]
    assert issubclass(TolerantExecutor, SingleThreadedExecutor)
    import rclpy.executors
    calls = inspect.getsource(rclpy.executors).count("self._take_subscription")
    assert calls >= 1, "rclpy's executor no longer takes messages through the hook"


def test_node_code_leaves_the_discovery_range_to_the_user():
    for path in (REPO / "building_vibration" / "nodes").glob("*.py"):
        if path.name == "testing.py":  # the test fixture sets it for the processes it starts
            continue
        assert "ROS_AUTOMATIC_DISCOVERY_RANGE" not in path.read_text().split('"""', 2)[-1], \
            path.name
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE" not in (REPO / "launch" /
                                                   "bringup.launch.py").read_text().split(
        '"""', 2)[-1]


def test_package_xml_depends_on_every_ros_package_the_code_imports():
    import re
    import xml.etree.ElementTree as ET
    root = ET.parse(REPO / "package.xml").getroot()
    depends = {e.text for e in root if e.tag in ("exec_depend", "depend")}
    imported = set()
    for path in list((REPO / "building_vibration").rglob("*.py")) + [
            REPO / "launch" / "bringup.launch.py"]:
        for match in re.finditer(r"^\s*(?:from|import) ([a-z_]+)", path.read_text(), re.M):
            name = match.group(1)
            if name.endswith(("_msgs", "_srvs", "_interfaces")) or name in (
                    "rclpy", "launch", "launch_ros", "ament_index_python"):
                imported.add(name)
    assert imported <= depends, f"not in package.xml: {sorted(imported - depends)}"
    assert "python3-mcap-pip" not in depends  # no such rosdep key
    tests = {e.text for e in root if e.tag == "test_depend"}
    assert {"ament_copyright", "ament_flake8", "ament_pep257", "python3-pytest",
            "launch_testing"} <= tests


def test_the_launch_testing_example_launches_the_installed_bringup_and_checks_real_topics():
    """Static check of test/test_bringup_launch.py (launch_testing is not installed here)."""
    from building_vibration.config import load_config
    from building_vibration.topics import IMU_FRAMES, TOPICS
    path = REPO / "test" / "test_bringup_launch.py"
    tree = ast.parse(path.read_text())
    functions = {n.name: n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    gen = functions["generate_test_description"]
    assert any(ast.unparse(d) == "pytest.mark.launch_test" for d in gen.decorator_list)
    strings = {n.value for n in ast.walk(gen) if isinstance(n, ast.Constant)}
    assert {"building_vibration", "launch", "bringup.launch.py"} <= strings
    assert (REPO / "launch" / "bringup.launch.py").exists()
    assert "ReadyToTest" in ast.unparse(gen)
    subscribed = [c.args[1].value for c in ast.walk(tree) if isinstance(c, ast.Call)
                  and getattr(c.func, "attr", "") == "create_subscription"]
    assert subscribed and set(subscribed) <= set(TOPICS)
    consts = {n.targets[0].id: n.value.value for n in tree.body if isinstance(n, ast.Assign)
              and isinstance(n.value, ast.Constant) and isinstance(n.targets[0], ast.Name)}
    assert consts["RATE_HZ"] == load_config()["excitation"]["rate"]  # the nodes' default
    assert IMU_FRAMES["roof"] in {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)}
    classes = [n for n in tree.body if isinstance(n, ast.ClassDef)]
    assert any("post_shutdown_test" in ast.unparse(d) for c in classes
               for d in c.decorator_list)
    assert "assertExitCodes" in path.read_text()


@pytest.fixture
def loopback_context(monkeypatch):
    """An rclpy context of its own on the session's domain, on loopback; shut down after."""
    _needs_rclpy()
    if "ROS_AUTOMATIC_DISCOVERY_RANGE" not in os.environ:  # loopback, even in a bare pytest
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.context import Context

    from building_vibration.nodes.testing import session_domain_id

    context = Context()
    rclpy.init(context=context, domain_id=session_domain_id())
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def test_the_drain_takes_every_message_of_a_burst_in_order_after_one_wait(loopback_context):
    """TolerantExecutor.drain (run_node's drain loop) against a real burst on loopback."""
    import rclpy
    from rclpy.qos import QoSProfile
    from std_msgs.msg import UInt32

    from building_vibration.nodes.common import TolerantExecutor

    context = loopback_context
    node = rclpy.create_node("drain_test", context=context)
    got: list[int] = []
    qos = QoSProfile(depth=1000)
    sub = node.create_subscription(UInt32, "drain_burst", lambda data: got.append(
        int.from_bytes(data[4:8], "little")), qos, raw=True)
    pub = node.create_publisher(UInt32, "drain_burst", qos)
    executor = TolerantExecutor(context=context)
    executor.add_node(node)
    for k in range(500):
        pub.publish(UInt32(data=k))
    time.sleep(0.5)  # the whole burst is in the reader's queue
    executor.spin_once(timeout_sec=1.0)  # one wait, one message
    assert got == [0]
    assert executor.drain([sub], limit=300) == 300  # the limit holds
    assert executor.drain([sub]) == 199 and executor.drain([sub]) == 0
    assert got == list(range(500))
    executor.shutdown()
    node.destroy_node()


def test_the_private_rclpy_api_of_the_input_thread_still_exists():
    """InputThread: _rclpy.WaitSet, Subscription.handle.take_message, Node._subscriptions."""
    _needs_rclpy()
    import inspect

    import rclpy.executors
    import rclpy.node
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    source = inspect.getsource(rclpy.executors)
    # the executors build their wait sets as InputThread does, and take messages so
    assert "_rclpy.WaitSet(" in source and "wait_set.add_subscription(" in source
    assert "sub.handle.take_message(sub.msg_type, sub.raw)" in source
    assert hasattr(_rclpy, "WaitSet")
    # and read the node's subscriptions from the list InputThread takes its one out of
    node_source = inspect.getsource(rclpy.node.Node)
    assert "self._subscriptions: List[Subscription] = []" in node_source
    assert "yield from self._subscriptions" in node_source


def test_the_input_thread_takes_a_burst_in_order_and_the_executor_never_sees_it(
        loopback_context):
    """InputThread against a real burst on loopback; close() gives the node its reader back."""
    import threading

    import rclpy
    from rclpy.qos import QoSProfile
    from std_msgs.msg import UInt32

    from building_vibration.nodes.common import InputThread, TolerantExecutor

    context = loopback_context
    node = rclpy.create_node("input_thread_test", context=context)
    got: list[tuple[int, str]] = []
    qos = QoSProfile(depth=1000)

    def read(data: bytes) -> None:
        got.append((int.from_bytes(data[4:8], "little"), threading.current_thread().name))

    sub = node.create_subscription(UInt32, "input_burst", read, qos, raw=True)
    thread = InputThread(node, sub, read)
    assert thread.start()
    try:
        assert sub not in list(node.subscriptions)
        assert not any(h in list(node.waitables) for h in sub.event_handlers)
        executor = TolerantExecutor(context=context)
        executor.add_node(node)
        pub = node.create_publisher(UInt32, "input_burst", qos)
        for k in range(500):
            pub.publish(UInt32(data=k))
        deadline = time.monotonic() + 10.0
        while len(got) < 500 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)  # the executor runs beside it, takes none
        assert [k for k, _ in got] == list(range(500)) and thread.taken == 500
        assert {name for _, name in got} == {"input /input_burst"}
    finally:  # a failed assertion must not leave the thread running
        thread.close()
    assert sub in list(node.subscriptions)
    assert all(h in list(node.waitables) for h in sub.event_handlers)
    pub.publish(UInt32(data=500))  # now the executor's again
    deadline = time.monotonic() + 5.0
    while len(got) < 501 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert got[-1] == (500, threading.current_thread().name)
    executor.shutdown()
    node.destroy_node()


def test_an_input_callback_that_raises_stops_its_thread_and_asks_the_node_to_end(
        loopback_context, monkeypatch):
    """The failure is kept for run_nodes (exit 1) and the main thread is interrupted."""
    import types

    import rclpy
    from rclpy.qos import QoSProfile
    from std_msgs.msg import UInt32

    from building_vibration.nodes import common

    interrupted: list[bool] = []
    monkeypatch.setattr(common, "_thread", types.SimpleNamespace(
        interrupt_main=lambda: interrupted.append(True)))
    monkeypatch.setattr(common.InputThread, "failures", [])
    node = rclpy.create_node("input_failure_test", context=loopback_context)
    qos = QoSProfile(depth=10)

    def read(data: bytes) -> None:
        raise ValueError(f"bad sample {int.from_bytes(data[4:8], 'little')}")

    sub = node.create_subscription(UInt32, "input_failure", read, qos, raw=True)
    thread = common.InputThread(node, sub, read)
    assert thread.start()
    try:
        pub = node.create_publisher(UInt32, "input_failure", qos)
        deadline = time.monotonic() + 10.0
        while not interrupted and time.monotonic() < deadline:
            pub.publish(UInt32(data=7))
            time.sleep(0.05)
        assert interrupted and [str(e) for e in common.InputThread.failures] == [
            "bad sample 7"]
        assert thread.taken == 0 and not thread._thread.is_alive()
    finally:
        thread.close()
    node.destroy_node()


def test_the_rate_meter_counts_bursts_and_never_divides_by_a_zero_span(monkeypatch):
    _needs_rclpy()
    from building_vibration.nodes import common
    now = [50.0]
    monkeypatch.setattr(common.time, "monotonic", lambda: now[0])
    meter = common.RateMeter(window=2.0)
    assert meter.rate == 0.0
    meter.tick(10)  # one batch: ten events at one instant, no span to divide by
    assert meter.rate == 0.0
    now[0] += 0.01
    meter.tick(10)
    assert meter.rate == pytest.approx(19 / 0.01)
    for _ in range(300):  # 1,000 events/s for 3 s: the window keeps the last 2 s
        now[0] += 0.01
        meter.tick(10)
    assert meter.rate == pytest.approx(1000.0, rel=0.01)


def test_the_pipeline_runs_the_nodes_named_by_its_nodes_option():
    pytest.importorskip("rclpy", reason="rclpy is not importable")
    from building_vibration.nodes.excitation_node import ExcitationNode
    from building_vibration.nodes.pipeline_node import NODES, chosen_nodes
    from building_vibration.nodes.simulator_node import SimulatorNode
    ros = ["--ros-args", "--params-file", "p.yaml"]
    assert chosen_nodes(["pipeline", *ros]) == (list(NODES), ["pipeline", *ros])
    # the build order stays the pipeline's (the pacer last), whatever the order given
    assert chosen_nodes(["pipeline", "--nodes", "excitation,simulator", *ros]) == (
        [SimulatorNode, ExcitationNode], ["pipeline", *ros])
    # an option after --ros-args belongs to ROS, not to the pipeline
    assert chosen_nodes(["pipeline", *ros, "--nodes"])[0] == list(NODES)
    for bad, why in ((["--nodes", "simulator,plotter"], "distinct names among monitor"),
                     (["--nodes", "simulator,simulator"], "distinct names"),
                     (["--nodes"], "expected a comma-separated list")):
        with pytest.raises(ValueError, match=why):
            chosen_nodes(["pipeline", *bad, *ros])


def test_the_pipeline_refuses_a_bad_nodes_option_in_one_line_with_status_2():
    pytest.importorskip("rclpy", reason="rclpy is not importable")
    from building_vibration.runner import node_command
    proc = subprocess.run(node_command("pipeline") + ["--nodes", "plotter", "--ros-args"],
                          env=node_environment(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "building_vibration pipeline: --nodes 'plotter': expected distinct names among "
        "monitor, simulator, excitation, comma-separated"]
