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

"""Operational modal analysis: incremental covariances, SSI-cov, uncertainty, matching."""

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg

from building_vibration import oma
from building_vibration.config import load_config, with_values
from building_vibration.excitation import Excitation, build_scenario, input_spectra
from building_vibration.integrate import discretise, simulate
from building_vibration.parameters import resolve
from building_vibration.structure import assemble
from building_vibration.units import STANDARD_GRAVITY

RATE = 20.0  # Hz: the identification's own rate, so records are cheap to simulate


def test_incremental_covariances_equal_the_batch_computation():
    rng = np.random.default_rng(1)
    y = rng.normal(size=(5000, 3)) + [0.0, STANDARD_GRAVITY, 0.0]
    acc = oma.CovarianceAccumulator(3, lags=7, lag_step=3, segment_samples=777)
    k = 0
    while k < len(y):  # blocks of every size, single samples included, across segments
        n = int(rng.integers(1, 200))
        acc.add(y[k:k + n])
        k += n
    batch = oma.batch_covariances(y, 7, 3, acc.offset)
    assert len(acc.segments) == 5000 // 777
    np.testing.assert_allclose(acc.covariances(), batch, rtol=0, atol=1e-13)
    # the groups add up to the whole record
    assert sum(g.samples for g in acc.groups(4)) == 5000 and len(acc.groups(4)) == 4


def test_no_covariance_pair_spans_a_gap():
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=(400, 2)), rng.normal(size=(300, 2))
    acc = oma.CovarianceAccumulator(2, lags=5, lag_step=2, segment_samples=10_000,
                                    offset=np.zeros(2))
    acc.add(a)
    acc.restart()
    acc.add(b)
    (g,) = acc.groups(1)
    for k in range(6):
        d = 2 * k
        expected = a[d:].T @ a[:len(a) - d] + b[d:].T @ b[:len(b) - d]
        np.testing.assert_allclose(g.products[k], expected, atol=1e-12)
        assert g.pairs[k] == len(a) + len(b) - 2 * d


def test_the_accumulator_refuses_what_it_cannot_use():
    acc = oma.CovarianceAccumulator(2, lags=3)
    with pytest.raises(ValueError, match="not finite"):
        acc.add(np.array([[0.0, np.nan]]))
    with pytest.raises(ValueError, match=r"expected \(n, 2\)"):
        acc.add(np.zeros((4, 3)))
    acc.add(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="not enough samples"):
        acc.covariances()


def two_mode_record(seconds: float, seed: int):
    """A 2-DOF chain under white noise, two accelerations: modes known exactly."""
    m = np.diag([1.0, 1.0])
    k = np.array([[2.0, -1.0], [-1.0, 1.0]]) * (2 * np.pi * 1.0) ** 2
    w2, phi = scipy.linalg.eigh(k, m)
    zeta = np.array([0.02, 0.04])
    c = m @ phi @ np.diag(2 * zeta * np.sqrt(w2)) @ phi.T @ m   # classical damping
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-k, -c]])
    dt = 1 / RATE
    sub = 10  # integrate finer than the output rate (white noise held for dt / sub)
    ad = scipy.linalg.expm(a * dt / sub)
    bd = np.linalg.solve(a, (ad - np.eye(4)))[:, 2:]
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE)
    x = np.zeros(4)
    out = np.zeros((n, 2))
    f = rng.normal(size=(n, sub, 2))
    for i in range(n):
        for j in range(sub):
            x = ad @ x + bd @ f[i, j]
        out[i] = -k @ x[:2] - c @ x[2:] + f[i, -1]
    lam = np.linalg.eigvals(a)
    lam = np.sort(lam[lam.imag > 0])
    return out, np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam)


def test_a_synthetic_two_mode_system_is_identified():
    y, f_exact, z_exact = two_mode_record(1200.0, seed=4)
    acc = oma.CovarianceAccumulator(2, lags=59, segment_samples=600)
    acc.add(y)
    poles = oma.identify(acc, 1 / RATE, block_rows=30, max_order=30,
                         channels=np.array([True, True]))
    assert len(poles) >= 2
    for f, z in zip(f_exact, z_exact):
        p = min(poles, key=lambda p: abs(p.frequency_hz - f))
        assert p.frequency_hz == pytest.approx(f, rel=0.01)
        assert p.damping_ratio == pytest.approx(z, rel=0.3)
        # the exact value within 3 reported standard deviations
        assert abs(p.frequency_hz - f) < 3 * p.frequency_std_hz
        assert abs(p.damping_ratio - z) < 3 * p.damping_std


@pytest.fixture(scope="module")
def wind():
    config = load_config()
    params = resolve(config)
    model = assemble(params)
    scenario = replace(build_scenario(config, params), rate=RATE)
    refs = oma.OperationalModalAnalysis.for_scenario(model, params.c, scenario, RATE).refs
    return params, model, scenario, refs


def channels(params, model, scenario, seconds, seed):
    u = Excitation(scenario, np.random.default_rng(seed)).next_block(int(seconds * RATE))
    return oma.channels_from_outputs(simulate(discretise(model, 1 / RATE), u), params.c)


def test_the_sensor_matrix_is_the_imus_linearisation(params):
    rng = np.random.default_rng(3)
    y = rng.normal(size=(50, 18)) * 1e-6
    lin = y @ oma.sensor_matrix(params.c).T + [0, STANDARD_GRAVITY, 0] * 2
    np.testing.assert_allclose(oma.channels_from_outputs(y, params.c), lin, atol=1e-9)
    # (second order in the motion: 1e-6 squared times g and lever arms of 75 m)


def test_modes_the_wind_cannot_reach_come_from_the_model(wind):
    *_, refs = wind
    shares = [r.share for r in refs]
    # Wind loads W and M_W act along the wind: the two vertical modes (2 and 5) get
    # nothing; the sway mode carries almost all of the response.
    assert shares[1] < oma.NOT_EXCITED and shares[4] < oma.NOT_EXCITED
    assert shares[0] > 0.9 and min(shares[2], shares[3]) > 0.1


def test_vertical_ground_motion_excites_the_vertical_modes(params, model):
    config = with_values(load_config(), {"excitation.wind": False,
                                         "excitation.earthquake": True,
                                         "ground_motion.envelope": "stationary"})
    scenario = build_scenario(config, resolve(config))
    refs = oma.reference_modes(model, params.c, lambda f: input_spectra(scenario, f), 10.0)
    assert refs[1].share > 0.1 and refs[4].share > oma.TOO_WEAK


def test_mode_1_under_the_default_wind_from_one_hour_with_honest_uncertainty(wind):
    # Four seeds of 1 h (bench/bench_identification.py runs 20 and pyOMA2 beside it).
    params, model, scenario, refs = wind
    f1, z1 = refs[0].frequency_hz, refs[0].damping_ratio
    found = []
    for seed in (11, 12, 13, 14):
        ident = oma.OperationalModalAnalysis(refs, RATE)
        ident.add(channels(params, model, scenario, 3600.0, seed))
        result = ident.update()
        mode = result["modes"][0]
        assert mode["identified"] and mode["reason"] is None, mode
        assert mode["mac"] > 0.99
        found.append((mode["frequency_hz"], mode["frequency_std_hz"], mode["damping_ratio"],
                      mode["damping_std"]))
        # what cannot be reached or resolved is said, with the reason, never a number
        for m in result["modes"][1:]:
            if not m["identified"]:
                assert m["frequency_hz"] is None and m["reason"]
        assert result["modes"][1]["reason"] == "not excited by this excitation"
        assert result["modes"][4]["reason"] == "not excited by this excitation"
        assert "too heavily damped" in result["modes"][5]["reason"]
    v = np.array(found)
    # Theory (docs/identification.md): sigma_f / f ~ sqrt(zeta / (pi f T)) = 0.25 %,
    # sigma_zeta / zeta ~ 1 / sqrt(2 pi zeta f T) = 8.8 % for T = 1 h.
    assert np.all(v[:, 1] / f1 < 0.005) and np.all(v[:, 3] / z1 < 0.2)
    assert np.all(v[:, 1] / f1 > 0.0005) and np.all(v[:, 3] / z1 > 0.03)
    # each exact value within 3 reported sigma (99.7 %), and the errors no larger than
    # pyOMA2 SSI-cov's on 1 h records (f 0.22 %, damping 4.7 % + 2.6 % bias: 3 sigma)
    assert np.all(np.abs(v[:, 0] - f1) < 3 * v[:, 1])
    assert np.all(np.abs(v[:, 2] - z1) < 3 * v[:, 3])
    assert np.all(np.abs(v[:, 0] / f1 - 1) < 3 * 0.0022)
    assert np.all(np.abs(v[:, 2] / z1 - 1) < 0.026 + 3 * 0.097)


def test_a_50_hz_stream_is_seen_at_at_most_20_hz_with_lags_over_a_period():
    # At 25 Hz (lag step 2) 40 block rows span 0.92 periods of mode 1 and it was missed
    # in 3 of 3 records; the step is now 3 (16.7 Hz) and the rows cover 1.1 periods.
    config = load_config()
    params = resolve(config)
    model = assemble(params)
    scenario = replace(build_scenario(config, params), rate=50.0)
    ident = oma.OperationalModalAnalysis.for_scenario(model, params.c, scenario, 50.0)
    assert ident.lag_step == 3 and ident.block_rows == 40
    u = Excitation(scenario, np.random.default_rng(21)).next_block(int(1800 * 50))
    ident.add(oma.channels_from_outputs(simulate(discretise(model, 1 / 50.0), u), params.c))
    mode = ident.update()["modes"][0]
    assert mode["identified"], mode
    assert abs(mode["frequency_hz"] - mode["exact_frequency_hz"]) < 4 * mode["frequency_std_hz"]
    assert abs(mode["damping_ratio"] - mode["exact_damping_ratio"]) < 4 * mode["damping_std"]
    slow = oma.OperationalModalAnalysis([replace(ident.refs[0], frequency_hz=0.1)], 20.0)
    assert slow.block_rows == 110   # 1.1 periods of 0.1 Hz at 20 Hz


def test_a_short_record_says_so_instead_of_a_number(wind):
    params, model, scenario, refs = wind
    ident = oma.OperationalModalAnalysis(refs, RATE)
    ident.add(channels(params, model, scenario, 60.0, 5))
    result = ident.update()
    # the monitor does not even try (no worker process) and says the same
    assert not ident.worthwhile(ident.acc.samples)
    assert ident.worthwhile(int(1400 * RATE))   # mode 1 needs 50 decay times: 1385 s
    assert ident.update(solve=False)["modes"] == result["modes"]
    mode1 = result["modes"][0]
    assert not mode1["identified"] and mode1["frequency_hz"] is None
    assert mode1["reason"].startswith("record too short: 60 s, needs")


def test_a_record_broken_by_gaps_gets_a_reason_not_an_exception(wind):
    # Found by the 50x latency bench: a monitor that missed most samples raised
    # "not enough samples for the covariances at every lag" in its summary and exited 1.
    params, model, scenario, refs = wind
    ident = oma.OperationalModalAnalysis(refs, RATE)
    y = channels(params, model, scenario, 600.0, 6)
    run = ident.lag_step * 2 * ident.block_rows // 2   # shorter than the longest lag
    for k in range(0, len(y), run):
        ident.add(y[k:k + run])
        ident.restart()
    result = ident.update()
    assert result["samples"] == len(y)
    for mode in result["modes"]:
        assert not mode["identified"], mode
        assert mode["reason"] == "not excited by this excitation" or mode["reason"].startswith(
            f"too many gaps: 0 of {len(y)} samples have a partner"), mode


def test_a_pole_is_given_to_one_mode_at_most_and_never_to_another_mode(wind):
    *_, refs = wind
    ref = refs[0]
    pole = oma.IdentifiedPole(ref.frequency_hz * 1.01, 0.02, 1e-3, 2e-3, ref.shape, 20, 10)
    twin = replace(pole, frequency_hz=ref.frequency_hz * 1.02)
    far = replace(pole, frequency_hz=refs[2].frequency_hz)   # mode 3's frequency,
    result = oma.match([pole, twin, far], refs, 3600.0)       # mode 1's shape
    assert result[0]["identified"] and result[0]["frequency_hz"] == pole.frequency_hz
    assert [m["identified"] for m in result[1:]] == [False] * 5
    assert result[2]["reason"] == "too heavily damped: damping 0.269 >= 0.25"
    assert oma.match([], refs[:1], 3600.0)[0]["reason"] == "no stable pole near it"
    assert result[0]["mac"] == pytest.approx(1.0)
    assert oma.mac(ref.shape, 2j * ref.shape) == pytest.approx(1.0)
