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

"""The combined excitation stream and its CLI: determinism, channels, CSV."""

import json
from dataclasses import replace

import numpy as np
import pytest

from building_vibration.cli import main
from building_vibration.config import load_config
from building_vibration.excitation import Excitation, build_scenario, input_spectra
from building_vibration.records import read_input_csv

from helpers import SHIPPED_RECORD as SHIPPED


def scenario(params, *overrides):
    return build_scenario(load_config(overrides=list(overrides)), params)


def test_wind_and_earthquake_stream_is_block_size_independent(params):
    sc = scenario(params, "excitation.earthquake=true")
    one = Excitation(replace(sc, rate=20.0), np.random.default_rng(9)).next_block(10000)
    exc = Excitation(replace(sc, rate=20.0), np.random.default_rng(9))
    many = np.concatenate([exc.next_block(100) for _ in range(100)])
    np.testing.assert_array_equal(one, many)
    assert np.all(np.abs(one).max(axis=0) > 0)  # every channel is driven
    again = Excitation(replace(sc, rate=20.0), np.random.default_rng(9)).next_block(10000)
    np.testing.assert_array_equal(one, again)
    other = Excitation(replace(sc, rate=20.0), np.random.default_rng(10)).next_block(10000)
    assert not np.allclose(one, other)


def test_channels_follow_the_configuration(params):
    wind_only = Excitation(replace(scenario(params), rate=20.0),
                           np.random.default_rng(1)).next_block(500)
    assert np.all(wind_only[:, :4] == 0) and np.all(wind_only[:, 4:] != 0)
    quake = Excitation(replace(scenario(params, "excitation.wind=false",
                                        "excitation.earthquake=true"), rate=20.0),
                       np.random.default_rng(1))
    u = quake.next_block(500)
    assert np.all(u[:, 4:] == 0) and np.all(u[:, :4] != 0)
    assert quake.last_ground_acceleration.shape == (500, 2)
    # Horizontal and vertical are independent streams with V/H = 2/3 in amplitude.
    long = quake.next_block(200000)
    assert abs(np.corrcoef(long[:, 0], long[:, 2])[0, 1]) < 0.05
    assert np.std(long[:, 0]) / np.std(long[:, 2]) == pytest.approx(2 / 3, rel=0.1)


def test_recorded_motion_drives_the_chosen_component(params):
    sc = scenario(params, "excitation.wind=false", "excitation.earthquake=true",
                  f"ground_motion.record={SHIPPED}", "ground_motion.record_component=vertical")
    u = Excitation(replace(sc, rate=100.0), np.random.default_rng(0)).next_block(2500)
    assert np.all(u[:, 2:] == 0)
    t = np.arange(2001) / 100.0
    pulse = 0.05 * np.sin(np.pi * t / 20) ** 4 * np.sin(2 * np.pi * t)
    assert np.abs(u[:2001, 0] - pulse).max() < 1e-3 * 0.05
    assert np.all(u[2001:, :2] == 0)


def test_input_spectra_velocity_terms(params):
    sc = scenario(params, "excitation.earthquake=true")
    f = np.array([0.1, 1.0, 3.0])
    g = input_spectra(sc, f)
    w = 2 * np.pi * f
    np.testing.assert_allclose(g[:, 3, 3], w ** 2 * g[:, 2, 2])
    np.testing.assert_allclose(g[:, 2, 3], -1j * w * g[:, 2, 2])
    np.testing.assert_allclose(g, np.conj(np.swapaxes(g, 1, 2)))  # Hermitian
    assert np.all(g[:, :2, 2:4] == 0) and np.all(g[:, :4, 4:] == 0)  # independent


def test_excite_cli_writes_what_simulate_reads(tmp_path, params):
    out = tmp_path / "exc.csv"
    args = ["excite", "--duration", "10", "--rate", "50", "--seed", "4", "--output", str(out),
            "--set", "excitation.earthquake=true"]
    assert main(args) == 0
    t, u = read_input_csv(out)
    assert len(t) == 501 and t[-1] == pytest.approx(10.0)
    sc = scenario(params, "excitation.earthquake=true")
    np.testing.assert_allclose(u, Excitation(replace(sc, rate=50.0), np.random.default_rng(4))
                               .next_block(501), rtol=1e-15)
    assert main(["simulate", "--input", str(out), "--output", str(tmp_path / "r.csv")]) == 0


@pytest.mark.parametrize("args, message", [
    (["--duration", "-1"], "--duration -1.0: must be a positive number of seconds"),
    (["--duration", "5", "--rate", "0"], "--rate 0: must be in [1, 5000] Hz"),
])
def test_excite_cli_refuses_bad_arguments(tmp_path, capsys, args, message):
    assert main(["excite", *args, "--output", str(tmp_path / "x.csv")]) == 2
    assert message in capsys.readouterr().err


def test_spectra_json_and_csv(tmp_path, capsys):
    out = tmp_path / "s.csv"
    assert main(["spectra", "--json", "--output", str(out), "--set",
                 "excitation.earthquake=true"]) == 0
    report = json.loads(capsys.readouterr().out)
    for key in ("frequency_hz", "inputs", "responses_exact", "responses_modal", "rms_exact",
                "rms_modal"):
        assert key in report
    assert set(report["inputs"]) == {"Uz", "dUz", "Uy", "dUy", "W", "Mw", "W_Mw"}
    f = np.array(report["frequency_hz"])
    y2 = np.array(report["responses_exact"]["y2"])
    assert report["rms_exact"]["y2"] == pytest.approx(np.sqrt(np.trapezoid(y2, f)))
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 0], f)
    header = out.read_text().splitlines()[0].split(",")
    np.testing.assert_allclose(data[:, header.index("exact_y2")], y2)
    # The modal approximation is close to the exact response for the sway (mode 1).
    assert report["rms_modal"]["y2"] == pytest.approx(report["rms_exact"]["y2"], rel=0.02)


def test_model_json_reports_the_excitation(capsys):
    assert main(["model", "--json", "--set", "excitation.earthquake=true"]) == 0
    exc = json.loads(capsys.readouterr().out)["excitation"]
    assert exc["wind"]["spectrum"] == "davenport" and exc["wind"]["coherence"]
    assert len(exc["wind"]["z_m"]) == 20 and exc["wind"]["z_m"][0] == pytest.approx(3.75)
    assert exc["ground_horizontal"]["omega_g"] == 10.0
    assert exc["envelope"]["kind"] == "stationary"


def test_live_wind_change_cross_fades_without_a_jump_or_dip(params):
    import dataclasses
    sc = scenario(params)
    exc = Excitation(replace(sc, rate=10.0), np.random.default_rng(2))
    before = exc.wind_block(3000)[:, 0]
    exc.change_wind(dataclasses.replace(sc.wind, mean_speed=40.0), fade_duration=60.0)
    fade = exc.wind_block(600)[:, 0]
    after = exc.wind_block(20000)[:, 0]
    step = np.abs(np.diff(np.concatenate([before[-1:], fade[:1]])))[0]
    assert step < 5 * np.std(np.diff(before))  # no jump at the switch
    assert exc._fade is None  # the new field has taken over
    # The variance moves to the new speed's (G_WW grows as U^2 x the turbulence spectrum)
    # with no dip in between: both fields are independent and weighted cos, sin.
    assert np.var(after) > 1.5 * np.var(before)
    assert np.var(fade) > 0.5 * np.var(before)


def test_earthquake_switches_on_and_off_in_the_core(params):
    sc = scenario(params, "excitation.wind=false", "excitation.earthquake=true")
    exc = Excitation(replace(sc, rate=50.0), np.random.default_rng(5), earthquake_active=False)
    quiet = exc.next_block(500)
    assert np.all(quiet == 0.0)  # starts at rest, not from a stationary state
    exc.set_earthquake(True)
    shaking = exc.next_block(5000)
    assert np.abs(shaking[:, 2]).max() > 0 and abs(shaking[0, 2]) < 1e-6  # builds from rest
    exc.set_earthquake(False)
    decay = exc.next_block(50 * 120)
    assert np.abs(decay[-500:, 2]).max() < 1e-3 * np.abs(shaking[:, 2]).max()
