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
import inspect
import pkgutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import building_vibration
from building_vibration.errors import BuildingVibrationError
from building_vibration.nodes.testing import node_environment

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
from building_vibration.node_parameters import TABLES
declared = {{p.name: node.get_parameter(p.name).value for p in TABLES["{name}"]}}
print(json.dumps({{"loads": loads, "builds": len(built), "params": params.as_dict(),
                  "rate": config["excitation"]["rate"], "wind": config["excitation"]["wind"],
                  "declared": declared}}))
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
    env = node_environment()
    name = module.split("_")[0]
    proc = subprocess.run([sys.executable, "-c", NODE_PROBE.format(module=module, cls=cls,
                                                                   name=name),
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
    # every parameter of the node's table is declared, with the table's default unless
    # given (by the command line or the shipped parameter file)
    import yaml

    from building_vibration.node_parameters import TABLES
    shipped = yaml.safe_load(params_file.read_text())["/**"]["ros__parameters"]
    given = {"building_config", "overrides", "rate", "record", "wait_for_subscribers",
             *shipped}
    table = TABLES[name]
    assert set(node["declared"]) == {p.name for p in table}
    for p in table:
        if p.name not in given and not isinstance(p.default, type):
            assert node["declared"][p.name] == p.default, p.name


MIRRORS = [("building_vibration/wind.py", "WindParameters", "wind", {}),
           ("building_vibration/ground.py", "Envelope", "ground_motion", {"kind": "envelope"})]


@pytest.mark.parametrize("path, cls, section, renamed", MIRRORS,
                         ids=[m[1] for m in MIRRORS])
def test_the_dataclasses_defaults_are_the_schemas_and_written_once(path, cls, section,
                                                                   renamed):
    import ast
    import dataclasses

    from building_vibration.config import SCHEMA
    module = importlib.import_module(path[:-3].replace("/", "."))
    klass = getattr(module, cls)
    with_default = [f for f in dataclasses.fields(klass)
                    if f.default is not dataclasses.MISSING]
    assert with_default, cls
    for f in with_default:
        key = renamed.get(f.name, f.name)
        assert key in SCHEMA[section], f"{cls}.{f.name} mirrors no {section} key"
        assert f.default == SCHEMA[section][key].default, f"{cls}.{f.name}"
    # ... and no default is a literal in the class body: the schema is its only home
    tree = ast.parse((REPO / path).read_text())
    body = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls).body
    literals = [n.target.id for n in body if isinstance(n, ast.AnnAssign)
                and isinstance(n.value, ast.Constant)]
    assert literals == []


def test_every_schema_default_passes_its_own_check():
    from building_vibration.config import SCHEMA
    from building_vibration.fields import validate_value
    for section, fields in SCHEMA.items():
        for key, field in fields.items():
            if field.default is not None:
                assert validate_value(section, key, field, field.default) == field.default


def test_the_modal_topic_and_model_json_are_one_serialisation(modal):
    import json

    from building_vibration.cli import main
    from building_vibration.runlog import modal_json
    topic = json.loads(modal_json(modal))
    assert set(topic) == set(modal.summary()) and topic["dof"][4] == "y2"
    assert topic["frequencies_hz"] == pytest.approx(modal.frequencies_hz.tolist())
    assert topic["complex_damping_ratios"] == pytest.approx(
        modal.complex.damping_ratios.tolist())
    import contextlib
    import io
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["model", "--json"]) == 0
    report = json.loads(out.getvalue())
    for key, value in topic.items():
        if key == "dof":
            assert report[key] == value
        else:
            np.testing.assert_allclose(report[key], value, rtol=1e-12, atol=1e-30,
                                       err_msg=key)


def test_the_runner_reads_the_summaries_the_nodes_write_by_the_shared_keys():
    import typing

    from building_vibration import runner, summaries
    source = inspect.getsource(runner.format_summary)
    keys = {k for cls in (summaries.ExcitationSummary, summaries.SimulatorSummary,
                          summaries.MonitorSummary)
            for k in typing.get_type_hints(cls)}
    import re
    read = set(re.findall(r"\[['\"]([a-z_0-9]+)['\"]\]", source))
    assert read and read <= keys, sorted(read - keys)


def test_the_numerical_core_never_imports_rclpy():
    import ast
    core = [p for p in (REPO / "building_vibration").glob("*.py")]
    assert len(core) > 20
    offenders = []
    for path in core:
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if any(n.split(".")[0] in {"rclpy", "rosidl_runtime_py"} or
                   n.startswith("building_vibration.nodes") for n in names):
                offenders.append(path.name)
    # the CLI's replay and run commands start ROS only through the node modules, in
    # the functions that need them (checked in test_plain_python.py)
    assert sorted(set(offenders)) == ["cli.py"]


def test_one_record_layer_checks_the_time_step_of_both_csv_readers(tmp_path):
    from building_vibration.accelerogram import RecordFormatError, read_record
    from building_vibration.records import RecordError, read_input_csv, write_csv
    inputs = tmp_path / "in.csv"
    inputs.write_text("t,W\n0,1\n0.01,2\n0.03,3\n")
    record = tmp_path / "rec.csv"
    record.write_text("t,a\n0,1\n0.01,2\n0.03,3\n")
    messages = []
    for read, path in ((read_input_csv, inputs), (read_record, record)):
        with pytest.raises(RecordError) as info:
            read(path)
        messages.append(str(info.value).replace(str(path), "F"))
    assert messages[0] == messages[1] == ("F:4: time step 0.02 s differs from the first "
                                          "step 0.01 s; the time step must be uniform")
    assert issubclass(RecordFormatError, RecordError)
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    for read in (read_input_csv, read_record):
        with pytest.raises(RecordError, match="not a text file"):
            read(binary)
    # writes are atomic: an existing file is replaced whole, nothing is left beside it
    out = tmp_path / "out.csv"
    out.write_text("old")
    write_csv(out, ["t", "x"], np.array([[0.0, 1.0], [0.5, 2.0]]))
    assert out.read_text().splitlines() == ["t,x", "0,1", "0.5,2"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bin.csv", "in.csv", "out.csv",
                                                          "rec.csv"]


@pytest.mark.parametrize("rate", ["0.5", "1e308", "5001"])
def test_the_runs_rate_is_checked_once_by_the_schema_and_named_as_given(rate, capsys):
    from building_vibration.cli import main
    assert main(["run", "--rate", rate, "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"building-vibration: error: --rate {float(rate):g}: must be in [1, 5000] "
                   "Hz (sample rate of the excitation stream)"]


def test_the_configuration_is_loaded_into_frozen_typed_sections_of_the_schema(config):
    import dataclasses

    from building_vibration.config import SCHEMA, SECTIONS, Configuration, with_values
    assert isinstance(config, Configuration)
    assert [f.name for f in dataclasses.fields(Configuration)] == list(SCHEMA)
    for name, section_type in SECTIONS.items():
        assert [f.name for f in dataclasses.fields(section_type)] == list(SCHEMA[name])
        section = getattr(config, name)
        assert isinstance(section, section_type) and dict(section) == dict(config[name])
        assert all(f.default is dataclasses.MISSING for f in dataclasses.fields(section_type))
    assert config.wind.mean_speed == config["wind"]["mean_speed"] == 30.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.wind.mean_speed = 50.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        config["wind"]["mean_speed"] = 50.0  # type: ignore[index]
    faster = with_values(config, {"wind.mean_speed": "40 m/s", "excitation.rate": 100})
    assert (faster.wind.mean_speed, faster.excitation.rate) == (40.0, 100.0)
    assert config.wind.mean_speed == 30.0 and faster.building == config.building


def _without_pyarrow(monkeypatch):
    """Make ``import pyarrow`` fail, as on an install without the test extra."""
    import builtins
    real_import = builtins.__import__

    def no_pyarrow(name, *args, **kwargs):
        if name.startswith("pyarrow"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)


@pytest.mark.parametrize("writer", ["pyarrow", "savetxt"])
def test_csv_values_read_back_to_the_same_doubles_with_either_writer(tmp_path, monkeypatch,
                                                                     writer):
    from building_vibration.records import write_csv
    if writer == "pyarrow":
        pytest.importorskip("pyarrow")
    else:  # as without pyarrow installed: numpy.savetxt
        _without_pyarrow(monkeypatch)
    rng = np.random.default_rng(5)
    data = rng.normal(size=(500, 6)) * np.logspace(-300, 300, 6)
    data[:9, 0] = [0.0, -0.0, 5e-324, -1e-310, 1e308, -1.7976931348623157e308, np.nan,
                   np.inf, -np.inf]
    out = tmp_path / "x.csv"
    write_csv(out, ["a", "b", "c", "d", "e", "f"], data)
    lines = out.read_text().splitlines()
    assert lines[0] == "a,b,c,d,e,f" and len(lines) == 501
    back = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.array_equal(back, data, equal_nan=True)
    assert np.array_equal(np.signbit(back), np.signbit(data))
    assert lines[7:10] == [f"{v}," + ",".join(lines[k].split(",")[1:])
                           for v, k in (("nan", 7), ("inf", 8), ("-inf", 9))]
    write_csv(out, ["a"], np.zeros((0, 1)))  # no rows: the header alone
    assert out.read_text() == "a\n"


def _read_outcome(path):
    from building_vibration.records import RecordError, read_input_csv
    try:
        return read_input_csv(path)
    except RecordError as exc:
        return str(exc)


@pytest.mark.parametrize("body", [
    "0,1.5,2\n0.01,-0,5e-324\n0.02,1e308,-1.7976931348623157e308\n",
    '0,1,2\n0.01,"3",4\n',          # quoted: not a number for either reader
    "0,1,2\n# a comment\n0.01,3,4\n",  # numpy skips comments
    "0,1,2\n0.01, 3 ,4\n",           # numpy accepts spaces around a number
    "0,1,2\n0.01,,4\n",              # an empty cell
    "0,1,2\n0.01,nan,4\n",           # not finite: named by the checks after parsing
    "0,1,2\n0.01,3\n",               # a short row
    "0,1,2\n0.01,3,4,5\n",           # a long row
    "0,1,2\n\n0.01,3,4\n",           # a blank line
    "0,1,2\n0.01,0x10,4\n",          # not a decimal number
])
def test_the_fast_csv_reader_gives_what_numpy_gives(tmp_path, monkeypatch, body):
    pytest.importorskip("pyarrow")
    path = tmp_path / "in.csv"
    path.write_text("t,W,Mw\n" + body)
    fast = _read_outcome(path)
    _without_pyarrow(monkeypatch)
    slow = _read_outcome(path)
    if isinstance(slow, str):
        assert fast == slow
    else:
        assert not isinstance(fast, str)
        for a, b in zip(fast, slow):
            assert np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


def test_the_fast_csv_reader_rounds_every_double_as_numpy(tmp_path, monkeypatch):
    pytest.importorskip("pyarrow")
    from building_vibration.records import read_input_csv
    rng = np.random.default_rng(8)
    values = rng.normal(size=(3000, 2)) * np.logspace(-310, 307, 3000)[:, None]
    lines = [f"{k * 0.01!r},{float(a)!r},{b:.25g}" for k, (a, b) in enumerate(values)]
    path = tmp_path / "in.csv"
    path.write_text("t,W,Mw\n" + "\n".join(lines) + "\n")
    fast = read_input_csv(path)
    _without_pyarrow(monkeypatch)
    slow = read_input_csv(path)
    assert np.array_equal(fast[1], slow[1]) and np.array_equal(fast[0], slow[0])
    assert np.array_equal(fast[1][:, 4], values[:, 0])  # the shortest repr reads back


def test_csv_rows_written_on_several_threads_are_the_bytes_of_one(tmp_path, monkeypatch):
    pytest.importorskip("pyarrow")
    from building_vibration import records
    data = np.random.default_rng(9).normal(size=(1001, 4)) * 1e3
    one, several = tmp_path / "one.csv", tmp_path / "several.csv"
    records.write_csv(one, ["a", "b", "c", "d"], data)  # 1,001 rows: one thread
    monkeypatch.setattr(records, "_ROWS_PER_THREAD", 100)
    monkeypatch.setattr(records.os, "cpu_count", lambda: 4)
    threads = []
    real = records.np.array_split

    def split(rows, parts):
        threads.append(parts)
        return real(rows, parts)

    monkeypatch.setattr(records.np, "array_split", split)
    records.write_csv(several, ["a", "b", "c", "d"], data)
    assert threads == [4]
    assert several.read_bytes() == one.read_bytes()
