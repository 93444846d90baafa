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

"""The offline command line: model report, simulate, and refusal of bad input."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from building_vibration.cli import main
from building_vibration.integrate import OUTPUT_NAMES, discretise, simulate


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "building_vibration", *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def test_model_json_reports_matrices_modes_and_parameters(model, modal, params):
    proc = run_cli("model", "--json")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["dof"] == ["z1", "y1", "phi1", "z2", "y2", "phi2"]
    for key in ("M", "R", "K", "B"):
        np.testing.assert_allclose(report[key], getattr(model, key), rtol=1e-15)
    np.testing.assert_allclose(report["frequencies_hz"], modal.frequencies_hz, rtol=1e-12)
    np.testing.assert_allclose(report["damping_ratios"], modal.damping_ratios, rtol=1e-12)
    chi = np.array(report["mode_shapes"])
    np.testing.assert_allclose(chi.T @ model.M @ chi, np.eye(6), atol=1e-10)
    for key in ("a", "b", "c", "k_EV", "k_EH", "k_EK", "r_EV", "r_EH", "r_EK",
                "k_V", "k_H", "r_V", "r_H", "m1", "J1", "m2", "J2", "m_S", "l_F"):
        assert report["parameters"][key] == pytest.approx(getattr(params, key), rel=1e-15)


def test_model_set_override_and_table(capsys):
    assert main(["model", "--json", "--set", "building.c=200"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["parameters"]["c"] == 200.0
    assert report["parameters"]["m2"] == pytest.approx(250 * 40 * 40 * 200)
    assert main(["model"]) == 0
    table = capsys.readouterr().out
    assert "f [Hz]" in table and "k_EV" in table


def test_bad_parameter_exits_2_with_one_line():
    proc = run_cli("model", "--set", "building.c=-5")
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("building-vibration: error: building.c = -5: must be > 0 m "
                                   "(tower height)")
    assert "Traceback" not in proc.stderr


def write(path, text):
    path.write_text(text)
    return str(path)


def test_simulate_writes_the_response(tmp_path, model, rng):
    dt = 0.01
    t = np.arange(500) * dt
    w = 1e7 * rng.normal(size=len(t))
    uy = 1e-3 * np.sin(2 * np.pi * 0.5 * t)
    inp = tmp_path / "in.csv"
    np.savetxt(inp, np.column_stack([t, uy, w]), delimiter=",", header="t,Uy,W",
               comments="", fmt="%.17g")
    out = tmp_path / "out.csv"
    assert main(["simulate", "--input", str(inp), "--output", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["t", *OUTPUT_NAMES]
    assert header[1:7] == ["z1", "y1", "phi1", "z2", "y2", "phi2"]
    assert header[7] == "dz1" and header[13] == "ddz1"
    got = np.loadtxt(out, delimiter=",", skiprows=1)
    u = np.zeros((len(t), 6))
    u[:, 2], u[:, 4] = uy, w
    np.testing.assert_array_equal(got[:, 0], t)
    np.testing.assert_allclose(got[:, 1:], simulate(discretise(model, dt), u), rtol=1e-15)


@pytest.mark.parametrize("text, message", [
    ("t,W\n0,1\n0.1,abc\n0.2,3\n", "in.csv:3: cell 2 'abc' is not a number"),
    ("t,W\n0,1\n0.1,nan\n0.2,3\n", "in.csv:3: cell 2 (W) is nan, not finite"),
    ("t,W\n0,1\n0.1,2\n0.2,inf\n", "in.csv:4: cell 2 (W) is inf, not finite"),
    ("t,W\n0,1\n0.2,2\n0.1,3\n", "in.csv:4: time 0.1 s does not increase"),
    ("t,W\n0,1\n0.1,2\n0.25,3\n0.35,4\n", "in.csv:4: time step 0.15"),
    ("t,W\n0,1\n0.1,2,5\n", "in.csv:3: expected 2 cells, found 3"),
    ("t,Wind\n0,1\n0.1,2\n", "in.csv:1: unknown column 'Wind'"),
    ("W\n1\n2\n", "in.csv:1: the time column 't' is missing"),
    ("t,W\n0,1\n", "needs at least 2 rows"),
    ("", "empty file"),
])
def test_malformed_input_is_refused_with_the_line(tmp_path, capsys, text, message):
    path = write(tmp_path / "in.csv", text)
    out = tmp_path / "out.csv"
    assert main(["simulate", "--input", path, "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert not out.exists()


def test_help_explains_units():
    proc = run_cli("simulate", "--help")
    assert proc.returncode == 0
    assert "t,Uz,dUz,Uy,dUy,W,Mw" in proc.stdout and "N m" in proc.stdout


def test_config_prints_a_resolved_configuration_that_loads_back_to_the_same_model(tmp_path):
    proc = run_cli("config", "--set", "building.c=200", "--set", "soil.E_d=20e6 kp/m^2",
                   "--set", "excitation.earthquake=true")
    assert proc.returncode == 0, proc.stderr
    assert "E_d: 196133000.0" in proc.stdout  # 20e6 kp/m^2 in Pa
    path = tmp_path / "resolved.yaml"
    path.write_text(proc.stdout)
    again = json.loads(run_cli("model", "--config", path, "--json").stdout)
    direct = json.loads(run_cli("model", "--set", "building.c=200", "--set",
                                "soil.E_d=20e6 kp/m^2", "--set", "excitation.earthquake=true",
                                "--json").stdout)
    for key in ("M", "R", "K", "B", "frequencies_hz", "parameters", "excitation"):
        assert again[key] == direct[key], key
    second = run_cli("config", "--config", path)
    assert second.stdout.splitlines()[1:] == proc.stdout.splitlines()[1:]


SCENARIO_DIR = Path(__file__).resolve().parents[1] / "config" / "scenarios"


@pytest.mark.parametrize("name", ["wind_storm", "stochastic_earthquake", "recorded_earthquake",
                                  "wind_and_earthquake"])
def test_shipped_scenarios_are_current_complete_and_load(name):
    from building_vibration.config import SCHEMA, load_config
    from building_vibration.excitation import build_scenario
    from building_vibration.parameters import resolve
    from building_vibration.scenarios import scenario_text
    path = SCENARIO_DIR / f"{name}.yaml"
    assert path.read_text() == scenario_text(name), "run python -m building_vibration.scenarios"
    text = path.read_text()
    for section in ("excitation", "wind", "ground_motion"):
        for key in SCHEMA[section]:
            assert f"\n  {key}:" in text, (section, key)  # every key shown
    config = load_config(path)
    scenario = build_scenario(config, resolve(config))
    assert (scenario.wind is not None) == config["excitation"]["wind"]
    if name == "recorded_earthquake":
        assert Path(scenario.record).is_file()  # found relative to the scenario file


def test_a_record_driven_excite_defaults_its_duration_and_writes_the_accelerations(tmp_path):
    out = tmp_path / "rec.csv"
    proc = run_cli("excite", "--config", SCENARIO_DIR / "recorded_earthquake.yaml", "--rate",
                   "50", "--output", out)
    assert proc.returncode == 0, proc.stderr
    header = out.read_text().splitlines()[0]
    assert header == "t,Uz,dUz,Uy,dUy,W,Mw,ddUz,ddUy"
    from building_vibration.accelerogram import read_record
    rec = read_record(SCENARIO_DIR.parent / "records" / "synthetic_pulse.AT2")
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data[-1, 0] == pytest.approx(rec.dt * (len(rec.acceleration) - 1) + 30.0,
                                        abs=0.02)
    assert np.abs(data[:, 8]).max() > 0  # the horizontal ground acceleration is there
    sim = run_cli("simulate", "--input", out, "--output", tmp_path / "resp.csv")
    assert sim.returncode == 0, sim.stderr  # simulate accepts and ignores ddUz, ddUy


@pytest.mark.parametrize("overrides, message", [
    (["excitation.earthquake=false"], "excitation.earthquake is false, so nothing would be "
                                      "streamed"),
    (["ground_motion.vertical_ratio=0.5"], "applies to the stochastic motion only"),
])
def test_a_record_with_contradicting_settings_is_refused(overrides, message, tmp_path):
    args = ["excite", "--config", SCENARIO_DIR / "recorded_earthquake.yaml", "--duration", "5",
            "--output", tmp_path / "never.csv"]
    for o in overrides:
        args += ["--set", o]
    proc = run_cli(*args)
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "never.csv").exists()


@pytest.mark.parametrize("module", ["building_vibration.cli", "building_vibration"],
                         ids=["computed", "kept output"])
def test_a_reader_that_closes_the_pipe_early_ends_the_command_quietly(module, tmp_path):
    # as `model --json | head -c 100`: the reader is gone before the report is written
    # (closed at once here; the command takes a third of a second to import); "kept
    # output": the entry point's answer from the output of an identical earlier call
    repo = Path(__file__).resolve().parents[1]
    env = dict(os.environ, BUILDING_VIBRATION_CACHE=str(tmp_path))
    subprocess.run([sys.executable, "-m", module, "model", "--json"], cwd=repo, env=env,
                   capture_output=True, check=True)
    assert module == "building_vibration.cli" or list(tmp_path.glob("outputs/*.json"))
    proc = subprocess.Popen([sys.executable, "-m", module, "model",
                             "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            cwd=repo, env=env)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 1
    assert err == ""  # no "error: [Errno 32] Broken pipe", no traceback


def _model_call(tmp_path, *args, cache=None):
    """`model` in a fresh interpreter with its own cache; (stdout, imported numpy)."""
    env = dict(os.environ, BUILDING_VIBRATION_CACHE=str(cache or tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "building_vibration",
                           "model", *map(str, args)], capture_output=True, text=True,
                          timeout=120, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout, "| numpy\n" in proc.stderr or "numpy._core" in proc.stderr


def test_a_repeated_model_call_prints_the_kept_output_without_importing_numpy(tmp_path):
    first, computed = _model_call(tmp_path, "--json")
    again, imported = _model_call(tmp_path, "--json")
    assert computed and not imported  # the second answer came from the kept output
    assert again == first and json.loads(again)["dof"][0] == "z1"
    table, _ = _model_call(tmp_path)  # another command line: computed, its own entry
    assert table.startswith("building_vibration model (SI units)")
    assert len(list((tmp_path / "cache" / "outputs").glob("*.json"))) == 2


def test_a_kept_model_output_is_not_used_once_its_configuration_changes(tmp_path):
    config = tmp_path / "building.yaml"
    config.write_text(subprocess.run([sys.executable, "-m", "building_vibration", "config"],
                                     capture_output=True, text=True, check=True).stdout)
    first, _ = _model_call(tmp_path, "--json", "--config", config)
    text = config.read_text()
    assert "  c: 150.0\n" in text
    config.write_text(text.replace("  c: 150.0\n", "  c: 160.0\n"))  # same length
    os.utime(config, ns=(1, 1))  # and even an older time stamp: the size/time pair differs
    changed, imported = _model_call(tmp_path, "--json", "--config", config)
    assert imported and json.loads(changed)["parameters"]["c"] == 160.0
    assert json.loads(first)["parameters"]["c"] == 150.0
    # another override is another command line
    other, imported = _model_call(tmp_path, "--json", "--config", config, "--set",
                                  "building.c=140")
    assert imported and json.loads(other)["parameters"]["c"] == 140.0


@pytest.mark.parametrize("garbage", [b"", b"{not json", b'{"files": 3, "output": 4}',
                                     b'{"files": [["/nonexistent", 1, 2]], "output": "x"}'])
def test_a_garbled_kept_output_is_computed_afresh(tmp_path, garbage):
    first, _ = _model_call(tmp_path, "--json")
    (entry,) = (tmp_path / "cache" / "outputs").glob("*.json")
    entry.write_bytes(garbage)
    again, imported = _model_call(tmp_path, "--json")
    assert imported and again == first


def test_nothing_is_kept_with_the_cache_off_or_for_a_refused_command(tmp_path):
    env = dict(os.environ, BUILDING_VIBRATION_CACHE="off")
    proc = subprocess.run([sys.executable, "-m", "building_vibration", "model", "--json"],
                          capture_output=True, text=True, timeout=120, env=env,
                          cwd=tmp_path)
    assert proc.returncode == 0 and not (tmp_path / "off").exists()
    env["BUILDING_VIBRATION_CACHE"] = str(tmp_path / "cache")
    for _ in range(2):
        proc = subprocess.run([sys.executable, "-m", "building_vibration", "model",
                               "--set", "building.c=-1"], capture_output=True, text=True,
                              timeout=120, env=env)
        assert proc.returncode == 2 and "building.c" in proc.stderr
    assert not list((tmp_path / "cache").glob("outputs/*"))


def test_a_kept_model_output_follows_the_record_its_configuration_names(tmp_path):
    # a record (accelerogram) the configuration names is a file the answer depends on:
    # gone, the next call is computed, and refused as the configuration then is
    record = tmp_path / "quake.csv"
    t = np.arange(400) / 100.0
    np.savetxt(record, np.column_stack([t, 0.1 * np.sin(2 * np.pi * t)]), delimiter=",",
               header="t,a", comments="")
    args = ["--json", "--set", "excitation.earthquake=true", "--set",
            f"ground_motion.record={record}"]
    first, _ = _model_call(tmp_path, *args)
    again, imported = _model_call(tmp_path, *args)
    assert again == first and not imported
    record.unlink()
    env = dict(os.environ, BUILDING_VIBRATION_CACHE=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-m", "building_vibration", "model", *args],
                          capture_output=True, text=True, timeout=120, env=env,
                          cwd=tmp_path)
    assert proc.returncode == 2 and "quake.csv" in proc.stderr, proc.stderr
