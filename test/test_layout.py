"""Install layout as colcon makes it, ros2 run resolution, and the launch file."""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXECUTABLES = ("excitation", "simulator", "monitor")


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
    for name in EXECUTABLES:
        exe = Path(prefix) / "lib" / "building_vibration" / name
        assert exe.is_file() and os.access(exe, os.X_OK), exe
    for name in ("package.xml", "config/building.yaml", "config/excitation.yaml",
                 "config/simulator.yaml", "config/monitor.yaml",
                 "config/records/synthetic_pulse.AT2", "launch/bringup.launch.py"):
        assert (Path(share) / name).is_file(), name


def test_an_installed_executable_runs(colcon_prefix, tmp_path):
    site = next(colcon_prefix.glob("lib/python3*/site-packages"))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(colcon_prefix), PYTHONPATH=str(site),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID="87")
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
    import signal
    import time
    site = next(colcon_prefix.glob("lib/python3*/site-packages"))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(colcon_prefix), PYTHONPATH=str(site),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID="88")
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
