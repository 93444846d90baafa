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

"""The seams between the parts: one error family, one home per default, typed code."""

import importlib
import os
import inspect
import pkgutil
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import building_vibration
from building_vibration.errors import BuildingVibrationError

REPO = Path(__file__).resolve().parents[1]


def _modules():
    for info in pkgutil.walk_packages(building_vibration.__path__, "building_vibration."):
        if info.name.endswith("__main__"):
            continue
        if info.name.startswith("building_vibration.nodes."):
            try:
                import rclpy  # noqa: F401
            except ImportError:
                continue
        yield importlib.import_module(info.name)


def test_every_error_the_package_defines_is_a_building_vibration_error():
    errors = {}
    for module in _modules():
        for name, obj in vars(module).items():
            if inspect.isclass(obj) and issubclass(obj, BaseException) and \
                    obj.__module__ == module.__name__:
                errors[f"{module.__name__}.{name}"] = obj
    assert len(errors) >= 10, sorted(errors)
    outside = [name for name, cls in errors.items()
               if not issubclass(cls, BuildingVibrationError)]
    assert outside == []
    # the standard bases callers may catch today are kept
    from building_vibration.config import ConfigError
    from building_vibration.units import UnitError
    assert issubclass(ConfigError, ValueError) and issubclass(UnitError, ValueError)


NODE_PROBE = r'''
import json, sys
import rclpy
from building_vibration import config as cfg
from building_vibration.nodes import common
import building_vibration.nodes.{module} as node_module
loads = []
read_yaml = cfg.read_yaml
def counting(path):
    loads.append(str(path))
    return read_yaml(path)
cfg.read_yaml = counting
built = []
def capture(config, values=None):
    out = common.build_model(config, values)
    built.append(out)
    return out
node_module.build_model = capture
rclpy.init(args=sys.argv[1:])
node = node_module.{cls}()
config, params, scenario = built[-1]
print(json.dumps({{"loads": loads, "builds": len(built), "params": params.as_dict(),
                  "rate": config["excitation"]["rate"], "wind": config["excitation"]["wind"]}}))
node.destroy_node()
rclpy.shutdown()
'''


@pytest.mark.parametrize("module, cls", [("simulator_node", "SimulatorNode"),
                                         ("monitor_node", "MonitorNode"),
                                         ("excitation_node", "ExcitationNode")])
def test_a_node_reads_its_configuration_once_and_builds_the_clis_model(tmp_path, module, cls):
    pytest.importorskip("rclpy", reason="rclpy is not importable: ROS 2 tests skipped")
    import json
    building = tmp_path / "tall.yaml"
    building.write_text((REPO / "config" / "building.yaml").read_text())
    overrides = ["building.c=150", "connection.sway_frequency=0.25"]
    params_file = REPO / "config" / f"{module.split('_')[0]}.yaml"
    args = ["--ros-args", "--params-file", str(params_file),
            "-p", f"building_config:={building}",
            "-p", "overrides:=[" + ",".join(f"'{o}'" for o in overrides) + "]",
            "-p", "rate:=100", "-p", "record:=false", "-p", "wait_for_subscribers:=0"]
    env = dict(os.environ, ROS_DOMAIN_ID="93", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.run([sys.executable, "-c", NODE_PROBE.format(module=module, cls=cls),
                           *args], capture_output=True, text=True, timeout=120, env=env,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    node = json.loads(proc.stdout.strip().splitlines()[-1])
    assert node["loads"] == [str(building)]  # the building YAML, read once
    assert node["builds"] == 1
    cli = subprocess.run([sys.executable, "-m", "building_vibration", "model", "--json",
                          "--config", str(building), *[a for o in overrides
                                                       for a in ("--set", o)]],
                         capture_output=True, text=True, timeout=120)
    assert cli.returncode == 0, cli.stderr
    expected = json.loads(cli.stdout)["parameters"]
    assert node["params"].keys() == expected.keys()
    for key, value in expected.items():
        assert node["params"][key] == pytest.approx(value, rel=1e-12), key
    assert node["params"]["c"] == 150.0
    if module != "simulator_node":  # the simulator takes the rate, not the scenario
        assert node["rate"] == 100.0
