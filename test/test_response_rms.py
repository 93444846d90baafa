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
Analytic response (spectra) against the time domain (excite -> simulate).

The tolerance on a mean square estimated from a Gaussian record of length T is
sd = sqrt(int G^2 dn / T) (docs/verification.md); the test allows 4.5 sd (a false-failure
probability below 1e-5 per DOF) plus a stated allowance for discretisation: the
first-order hold of the sampled inputs and the FIR truncation of the wind field.
"""

import json
from dataclasses import replace

import numpy as np
import pytest

from building_vibration.cli import main

from statchecks import mean_square_sd

CASES = {
    # name: (overrides, rate [Hz], duration [s], discretisation allowance [relative])
    "wind": ([], 20.0, 4 * 3600.0, 0.01),
    "earthquake": (["excitation.wind=false", "excitation.earthquake=true"], 50.0, 3600.0,
                   0.01),
}


@pytest.mark.parametrize("case", CASES)
def test_rms_from_spectra_matches_simulation(tmp_path, capsys, case):
    overrides, rate, duration, allowance = CASES[case]
    sets = [a for o in overrides for a in ("--set", o)]
    assert main(["spectra", "--json", "--f-max", str(rate / 2), *sets]) == 0
    report = json.loads(capsys.readouterr().out)
    exc, out = tmp_path / "exc.csv", tmp_path / "out.csv"
    assert main(["excite", "--duration", str(duration), "--rate", str(rate), "--seed", "12",
                 "--output", str(exc), *sets]) == 0
    assert main(["simulate", "--input", str(exc), "--output", str(out), *sets]) == 0
    sim = np.loadtxt(out, delimiter=",", skiprows=1)
    f = np.array(report["frequency_hz"])
    checked = 0
    for i, dof in enumerate(("z1", "y1", "phi1", "z2", "y2", "phi2"), start=1):
        expected = report["rms_exact"][dof] ** 2
        if expected == 0.0:
            # e.g. wind does not move z: only rounding of the modal block integrator
            assert np.abs(sim[:, i]).max() < 1e-12 * np.abs(sim[:, 1:7]).max(), dof
            continue
        sd = mean_square_sd(f, report["responses_exact"][dof], duration)
        got = np.mean(sim[:, i] ** 2)
        bound = 4.5 * sd + allowance * expected
        assert abs(got - expected) < bound, (f"{case} {dof}: mean square {got:.4e}, analytic "
                                             f"{expected:.4e} +/- {bound:.2e}")
        checked += 1
    assert checked == (4 if case == "wind" else 6)


LONG = {
    # name: (overrides, rate [Hz], duration [s], allowance); the core route without CSV
    # files, for records long enough to make the statistical tolerance tight.
    "wind": ([], 20.0, 24 * 3600.0, 0.01),
    "earthquake": (["excitation.wind=false", "excitation.earthquake=true"], 25.0,
                   12 * 3600.0, 0.02),
}


@pytest.mark.parametrize("case", LONG)
def test_rms_from_spectra_matches_a_long_simulation(case):
    from building_vibration.config import load_config
    from building_vibration.excitation import Excitation, build_scenario, input_spectra
    from building_vibration.integrate import discretise, simulate
    from building_vibration.modal import modal_analysis
    from building_vibration.parameters import resolve
    from building_vibration.spectra import frequency_grid, frf, response_psd
    from building_vibration.structure import assemble
    overrides, rate, duration, allowance = LONG[case]
    cfg = load_config(overrides=overrides)
    params = resolve(cfg)
    scenario = build_scenario(cfg, params)
    model = assemble(params)
    f = frequency_grid(modal_analysis(model), f_max=rate / 2)
    psd = np.einsum("kii->ki", response_psd(frf(model, f), input_spectra(scenario, f))).real
    u = Excitation(replace(scenario, rate=rate), np.random.default_rng(31)).next_block(
        int(duration * rate))
    y = simulate(discretise(model, 1 / rate), u)[:, :6]
    expected = np.trapezoid(psd, f, axis=0)
    sd = mean_square_sd(f, psd, duration)
    driven = expected > 0
    bound = 4.5 * sd[driven] + allowance * expected[driven]
    got = np.mean(y[:, driven] ** 2, axis=0)
    assert np.all(np.abs(got - expected[driven]) < bound), (got / expected[driven] - 1,
                                                            bound / expected[driven])
    assert np.all(bound / expected[driven] < 0.2)  # the check is tight enough to mean something
