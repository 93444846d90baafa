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

"""Hostile input: every configuration key with extreme and garbage values, bad files."""

import contextlib
import io
import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from building_vibration.cli import main
from building_vibration.config import SCHEMA

KEYS = [f"{section}.{key}" for section, fields in SCHEMA.items() for key in fields
        if key != "record"]
EXTREMES = ["0", "-1", "1e-300", "1e308", "-1e308", "1e308 km", "nan", "inf", "-inf", "",
            "null", "abc", "true", "[1, 2]", "{a: 1}", "1e-10", "1e10", "'30 parsec'",
            "&a 1", "*a", "x" * 2000]


def run(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


def finite(value):
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(finite(v) for v in value.values())
    if isinstance(value, list):
        return all(finite(v) for v in value)
    return True


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(KEYS), value=st.sampled_from(EXTREMES))
def test_every_key_with_an_extreme_value_is_refused_in_one_line_or_gives_finite_output(
        key, value):
    code, out, err = run("model", "--json", "--set", f"{key}={value}")
    if code == 0:
        assert finite(json.loads(out)), (key, value)
    else:
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and len(lines[0]) < 300, (key, value, err)
        assert lines[0].startswith("building-vibration: error: ")
        assert key.split(".")[1] in lines[0] or "--set" in lines[0], (key, value, err)


@pytest.mark.parametrize("content, message", [
    (b"\x89PNG\r\n\x1a\n\x00\x00binary", "not a text file"),
    (b"[" * 3000 + b"]" * 3000, "nested too deeply"),
    (b"building: &a {a: 40}\nfoundation: *a\n", "aliases are not allowed"),
    (b"a: &x [1,2]\nb: &y [*x,*x,*x,*x,*x,*x,*x,*x,*x]\nc: [*y,*y,*y,*y,*y,*y,*y,*y,*y]\n",
     "aliases are not allowed"),
    (b"building:\n  a: 40\n  a: 41\n", "'a' is given twice"),
    (b"building:\n  a: 40\nbuilding:\n  b: 30\n", "'building' is given twice"),
    (b"building: [1, 2\n", "is not valid YAML"),
])
def test_garbage_configuration_files_are_refused_in_one_line(tmp_path, content, message):
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    code, _, err = run("model", "--config", str(path))
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and len(lines[0]) < 300, err[:500]
    assert message in lines[0] and str(path) in lines[0]


@pytest.mark.parametrize("argv, message", [
    (["excite", "--duration", "1e9", "--output", "{tmp}/x.csv"], "GB allowed"),
    (["excite", "--duration", "10", "--rate", "1e9", "--output", "{tmp}/x.csv"],
     "--rate 1e+09: must be in [1, 5000] Hz"),
    (["excite", "--duration", "1", "--seed", "-1", "--output", "{tmp}/x.csv"],
     "--seed -1: allowed 0 to"),
    (["spectra", "--f-max", "1e-4"], "--f-max 0.0001: allowed"),
    (["spectra", "--f-max", "1e300"], "--f-max 1e+300: allowed"),
    (["model", "--set", "wind.heights=1000000"], "must be at most 2000"),
    (["model", "--set", "wind.spectrum_kernel_duration=1e9"], "must be at most 3600"),
    (["run", "--rate", "5000", "--set", "wind.load_kernel_duration=3600"],
     "needs about 8.1 GB for its kernel (4 GB allowed)"),
    (["run", "--rate", "5000", "--set", "wind.heights=2000", "--set",
      "wind.include_quadratic=true"], "wind.heights = 2000 at 5000 Hz: the field would "
     "need about 8.2 GB (allowed 4 GB)"),
    (["model", "--set", "wind.mean_speed="], "no value after '='"),
    (["model", "--set", "wind.mean_speed=null"], "no value after '='"),
])
def test_resource_bombs_and_empty_values_are_refused_before_any_work(tmp_path, argv,
                                                                     message):
    code, _, err = run(*[a.format(tmp=tmp_path) for a in argv])
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and message in lines[0], err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("content, suffix, message", [
    ("t,W\n0,1\n1e300,2\n", ".csv", "time step 1e+300 s; allowed"),
    ("t,W\n", ".csv", "only a header"),
    ("\xff\xfe binary", ".csv", "not a text file"),
])
def test_malformed_input_records_are_refused_in_one_line(tmp_path, content, suffix,
                                                          message):
    path = tmp_path / f"in{suffix}"
    path.write_bytes(content.encode("latin-1"))
    code, _, err = run("simulate", "--input", str(path), "--output",
                       str(tmp_path / "out.csv"))
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and message in lines[0], err
    assert not (tmp_path / "out.csv").exists()


@pytest.mark.parametrize("dt, message", [("1e-300", "allowed DT"), ("1e300", "allowed DT")])
def test_accelerograms_with_absurd_steps_are_refused(tmp_path, dt, message):
    path = tmp_path / "rec.AT2"
    path.write_text(f"a\nb\nc\nNPTS= 3, DT= {dt} SEC\n0.1 0.2 0.3\n")
    code, _, err = run("excite", "--set", "excitation.earthquake=true", "--set",
                       f"ground_motion.record={path}", "--output", str(tmp_path / "x.csv"))
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def test_an_output_that_is_an_input_is_refused_also_through_links(tmp_path):
    from building_vibration.config import default_config_path
    config = tmp_path / "b.yaml"
    config.write_bytes(default_config_path().read_bytes())
    (tmp_path / "hard.yaml").hardlink_to(config)
    (tmp_path / "soft.yaml").symlink_to(config)
    before = config.read_bytes()
    for output in ("b.yaml", "hard.yaml", "soft.yaml"):
        for argv in (["excite", "--duration", "1"], ["spectra"]):
            code, _, err = run(*argv, "--config", str(config), "--output",
                               str(tmp_path / output))
            assert code == 2 and "is an input" in err, (argv, output, err)
    assert config.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.yaml", "hard.yaml",
                                                          "soft.yaml"]


def test_a_full_disk_leaves_the_previous_output_whole_and_says_why(tmp_path, monkeypatch):
    import errno

    from building_vibration import records
    out = tmp_path / "exc.csv"
    out.write_text("the previous output\n")

    def full(fh, data):
        fh.write(b"1,2,3\n")  # part of the rows, then the disk is full
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(records, "_write_rows", full)  # either writer, pyarrow or savetxt
    code, _, err = run("excite", "--duration", "1", "--output", str(out))
    assert code == 2 and err.strip().splitlines() == [
        f"building-vibration: error: --output {out}: not written: No space left on "
        "device (the previous file is unchanged)"]
    assert out.read_text() == "the previous output\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exc.csv"]


NUMBERS = ["0", "-1", "1e-300", "1e-10", "0.5", "3", "1e308", "-1e308", "nan", "inf",
           "1e9"]


@settings(max_examples=60, deadline=None, suppress_health_check=[
    HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(command=st.sampled_from([("excite", "--duration"), ("excite", "--rate"),
                                ("excite", "--seed"), ("spectra", "--f-max")]),
       value=st.sampled_from(NUMBERS))
def test_every_numeric_option_with_an_extreme_value_is_refused_or_gives_finite_output(
        tmp_path, command, value):
    name, option = command
    out_file = tmp_path / f"{name}-{option}-{value}.csv"
    argv = [name, f"{option}={value}", "--output", str(out_file)]  # "=": -1e308 is a value
    if name == "excite" and option != "--duration":
        argv += ["--duration", "2"]
    if option == "--seed" and value not in ("0", "3", "-1"):
        return  # argparse takes integers only: its own usage error, exit 2
    code, _, err = run(*argv)
    if code == 0:
        import numpy as np
        data = np.loadtxt(out_file, delimiter=",", skiprows=1, ndmin=2)
        assert data.size and np.all(np.isfinite(data)), (argv, data[:3])
    else:
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and len(lines[0]) < 300, (argv, err)
        assert option in lines[0], (argv, err)


class _Started(Exception):
    """Raised by the stand-in for the node pipeline: the options were accepted."""


@settings(max_examples=40, deadline=None, suppress_health_check=[
    HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(option=st.sampled_from(["--duration", "--rate", "--real-time-factor", "--seed",
                                "--link-batch", "--fifo-priority"]),
       value=st.sampled_from(NUMBERS))
def test_every_run_option_with_an_extreme_value_is_refused_before_any_node_starts(
        monkeypatch, option, value):
    """`run` refuses in one line, or hands the pipeline finite options in range."""
    from building_vibration import runner
    started = []

    def pipeline(opts):
        started.append(opts)
        raise _Started

    monkeypatch.setattr(runner, "run_pipeline", pipeline)
    integers = ("--seed", "--link-batch", "--fifo-priority")
    if option in integers and value not in ("0", "3", "-1"):
        return  # argparse takes integers only: its own usage error, exit 2
    argv = ["run", "--no-record", f"{option}={value}"]
    try:
        code, _, err = run(*argv)
    except _Started:
        opts = started[0]
        assert math.isfinite(opts.duration) and opts.duration > 0, argv
        assert 0.01 <= opts.real_time_factor <= 1000, argv
        assert 1 <= opts.config["excitation"]["rate"] <= 5000, argv
        assert opts.link_batch is None or 1 <= opts.link_batch <= 1000, argv
        assert 0 <= opts.fifo_priority <= 99, argv
        return
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and len(lines[0]) < 300, (argv, err)
    assert option in lines[0], (argv, err)
    assert not started


@pytest.mark.parametrize("argv, words", [
    (["--link-batch", "1001"], "--link-batch 1001: allowed 1 to 1000 samples"),
    (["--fifo-priority", "100"], "--fifo-priority 100: allowed 0 (off) to 99"),
    (["--one-process", "--processes", "2"], "--one-process with --processes 2: give one "
                                            "of them"),
])
def test_run_refuses_a_link_batch_or_fifo_priority_above_its_range(argv, words):
    code, _, err = run("run", "--no-record", *argv)
    assert code == 2 and err.strip().splitlines() == [f"building-vibration: error: {words}"]


def test_run_warns_in_one_line_naming_the_measured_rate(monkeypatch, tmp_path, capsys):
    from building_vibration import runner

    def pipeline(opts):
        raise _Started

    monkeypatch.setattr(runner, "run_pipeline", pipeline)
    for argv, words in ((["--real-time-factor", "80", "--no-record"], "15,000 /s"),
                        (["--real-time-factor", "20", "--link-batch", "1", "--no-record"],
                         "2,000 /s"),
                        (["--real-time-factor", "10", "--link-batch", "1", "--record-dir",
                          str(tmp_path)], "1,000 /s the three nodes kept up with on a "
                                          "2-core machine on this link with recording"),
                        (["--real-time-factor", "75", "--no-record"], None)):
        with pytest.raises(_Started):
            main(["run", *argv])
        err = capsys.readouterr().err.strip().splitlines()
        if words is None:
            assert err == [], argv
        else:
            assert len(err) == 1 and words in err[0] and "warning" in err[0], (argv, err)
