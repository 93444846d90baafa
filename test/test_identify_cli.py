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

"""``building-vibration identify``: the same identification offline, from CSV and MCAP."""

import json

import pytest

from building_vibration.cli import main


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    """30 minutes of the default wind at 20 Hz: excitation, response CSV and a run log."""
    d = tmp_path_factory.mktemp("identify")
    assert main(["excite", "--duration", "1800", "--rate", "20", "--seed", "3", "--output",
                 str(d / "exc.csv")]) == 0
    assert main(["simulate", "--input", str(d / "exc.csv"), "--output",
                 str(d / "out.csv")]) == 0
    assert main(["simulate", "--input", str(d / "exc.csv"), "--output", str(d / "run")]) == 0
    return d


def test_identify_prints_and_writes_the_modes_from_csv_and_mcap_alike(records, capsys):
    assert main(["identify", str(records / "out.csv")]) == 0
    printed = capsys.readouterr().out
    from_csv = json.loads((records / "out_identification.json").read_text())
    assert main(["identify", str(records / "run")]) == 0
    from_log = json.loads((records / "run" / "identification.json").read_text())
    # the recorded IMUs are the readings the CSV's accelerations give
    assert from_csv["modes"][0]["frequency_hz"] == pytest.approx(
        from_log["modes"][0]["frequency_hz"], rel=1e-9)
    first = from_csv["modes"][0]
    assert first["identified"] and first["mac"] > 0.99
    assert abs(first["frequency_hz"] - first["exact_frequency_hz"]) < 4 * first[
        "frequency_std_hz"]
    assert abs(first["damping_ratio"] - first["exact_damping_ratio"]) < 4 * first[
        "damping_std"]
    assert from_csv["record_s"] == pytest.approx(1800.0, abs=0.1)
    assert "mode 2:  1.2415 Hz, damping 0.1290  not identified (not excited by this " \
        "excitation)" in printed
    assert f"mode 1:  {first['exact_frequency_hz']:.4f} Hz" in printed
    assert "identified  0.28" in printed.splitlines()[1]


@pytest.mark.parametrize("text, message", [
    ("t,z1\n0,1\n0.1,2\n", "not a simulate output: the header must be t,z1,y1,phi1"),
    ("garbage\x00\x01", "not a simulate output"),
])
def test_identify_refuses_what_is_not_a_response_record(tmp_path, capsys, text, message):
    bad = tmp_path / "bad.csv"
    bad.write_text(text)
    assert main(["identify", str(bad)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err


def test_identify_refuses_a_log_without_the_imus_and_a_bad_output(records, tmp_path, capsys):
    import numpy as np

    from building_vibration.runlog import write_run
    write_run(tmp_path / "quiet", 20.0, excitation=np.zeros((100, 6)))
    assert main(["identify", str(tmp_path / "quiet")]) == 2
    err = capsys.readouterr().err
    assert "no /roof/imu and /foundation/imu topics" in err and len(err.splitlines()) == 1
    assert main(["identify", str(records / "out.csv"), "--output",
                 str(tmp_path / "x.txt")]) == 2
    assert "must end in .json" in capsys.readouterr().err
    assert main(["identify", str(records / "out.csv"), "--output",
                 str(records / "out.csv")]) == 2
    assert "must end in .json" in capsys.readouterr().err
    assert main(["identify", str(records / "exc.csv")]) == 2
    assert "not a simulate output" in capsys.readouterr().err
