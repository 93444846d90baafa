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

"""The wind field over many strips: the AR(1) chain along the height, calibrated."""

import dataclasses

import numpy as np
import pytest
import scipy.signal
import scipy.stats

from building_vibration.fields import ConfigError
from building_vibration.psd import RunningWelch
from building_vibration.wind import (
    FACTOR_MAX_HEIGHTS,
    WindField,
    WindLoad,
    WindParameters,
    force_weights,
    strip_coherence_band,
    turbulence_psd,
)
from building_vibration.wind_chain import (
    CALIBRATION_TOLERANCE,
    ChainField,
    calibrate,
    chain_coefficients,
    chain_loads,
)
from building_vibration.wind_loads import discretisation, load_spectra, wind_load

from statchecks import (
    assert_cross_spectrum_matches,
    assert_psd_matches,
    bins_in_band,
    mean_square_sd,
    welch,
)

FS = 20.0
N = FACTOR_MAX_HEIGHTS + 50   # the chain serves more strips than the factor


def reference(**changes):
    base = dict(mean_speed=30.0, alpha=0.16, spectrum="davenport", surface_drag=0.005,
                roughness_length=0.05, coherence_decay=10.0, heights=N, air_density=1.25,
                pressure_coefficient=1.3, width=40.0, height=150.0, include_quadratic=True)
    return WindParameters(**{**base, **changes})


def chain_matrix(p, n, theta):
    """The chain's cross-spectral matrix at one frequency, built densely (products of rho)."""
    s, rho, _ = chain_coefficients(p, [n], theta[None])
    log_rho = np.log(rho[0, 1:])
    cum = np.concatenate([[0.0], np.cumsum(log_rho)])
    corr = np.exp(-np.abs(cum[:, None] - cum[None, :]))
    return s[0][:, None] * s[0][None, :] * corr


def test_the_uncalibrated_chain_keeps_each_strip_and_its_neighbours_correlation():
    p = reference()
    n = np.concatenate([[0.0], np.geomspace(1e-5, 3000.0, 200)])
    s, rho, fresh = chain_coefficients(p, n, np.zeros((len(n), 3)))
    diag, sub = strip_coherence_band(p, n)
    np.testing.assert_allclose(rho[:, 1:], sub / np.sqrt(diag[:, 1:] * diag[:, :-1]),
                               rtol=1e-10, atol=1e-300)
    np.testing.assert_allclose(s ** 2, turbulence_psd(p, p.z, n) * diag, rtol=1e-12)
    assert np.all(rho[:, 0] == 0.0)
    np.testing.assert_allclose(fresh ** 2 + rho ** 2, 1.0, atol=1e-15)
    # strips lo..hi - 1 alone are the same numbers
    theta = np.tile([0.3, -0.1, 0.5], (len(n), 1))
    whole = chain_coefficients(p, n, theta)
    for part, full in zip(chain_coefficients(p, n, theta, 100, 150), whole):
        np.testing.assert_array_equal(part, full[:, 100:150])


@pytest.mark.parametrize("n", [0.003, 0.29, 4.0, 60.0])
def test_the_chain_loads_recursion_equals_the_dense_double_sum(n):
    p = reference()
    theta = np.array([0.4, -0.07, -0.9])
    w = np.stack(force_weights(p))
    dense = w @ chain_matrix(p, n, theta) @ w.T
    np.testing.assert_allclose(chain_loads(p, [n], theta[None])[0], dense, rtol=1e-10)


@pytest.fixture(scope="module")
def calibration_1k():
    p = reference(heights=1000)
    return p, calibrate(p, 500.0, load_spectra)


def test_the_calibrated_chain_has_the_converged_loads_between_its_grid_points(calibration_1k):
    p, cal = calibration_1k
    assert cal.grid[0] <= 1e-4 and cal.grid[-1] >= 500.0
    assert np.abs(cal.errors).max() <= 1e-6
    # between the grid points (t interpolated in log n) and off them
    n = np.sqrt(cal.grid[1:] * cal.grid[:-1])
    got, want = chain_loads(p, n, cal.at(n)), load_spectra(p, n)
    scale = np.sqrt(want[:, 0, 0] * want[:, 1, 1])
    errors = np.stack([got[:, 0, 0] / want[:, 0, 0] - 1, got[:, 1, 1] / want[:, 1, 1] - 1,
                       (got[:, 0, 1] - want[:, 0, 1]) / scale])
    assert np.abs(errors).max() < CALIBRATION_TOLERANCE, np.abs(errors).max(axis=1)
    # without the calibration the chain's loads are far off (strip averages and the
    # paper's coherence are not Markov): the calibration is what makes them right
    raw = chain_loads(p, n, np.zeros((len(n), 3)))
    assert np.abs(raw[:, 0, 0] / want[:, 0, 0] - 1).max() > 0.3
    assert np.abs(raw[:, 1, 1] / want[:, 1, 1] - 1).max() > 0.1


@pytest.fixture(scope="module")
def chain_record():
    p = reference()
    field = ChainField(p, FS, np.random.default_rng(21), load_spectra)
    x = np.concatenate([field.next_block(2 ** 14) for _ in range(4)])   # 55 min at 20 Hz
    return p, field, x


def test_generated_chain_loads_have_the_converged_spectra(chain_record):
    """Welch PSDs of W and M_W inside per-bin chi-square bands around the converged target."""
    p, _, x = chain_record
    loads = x @ np.stack(force_weights(p)).T
    nperseg = 2048
    f, g, nu = welch(loads, FS, nperseg)
    welch_of = RunningWelch(FS, 2, segment_length=nperseg)  # the estimate's leakage
    target = welch_of.expected(lambda n: np.stack(
        [load_spectra(p, n)[:, 0, 0], load_spectra(p, n)[:, 1, 1]], axis=1))
    bins = bins_in_band(f, 0.01, 5.0)
    assert f[bins[0]] < 0.02 and f[bins[-1]] > 4.9
    assert_psd_matches(f, g[:, 0], target[:, 0], nu, bins, label="G_WW")
    assert_psd_matches(f, g[:, 1], target[:, 1], nu, bins, label="G_MM")
    _, c = scipy.signal.csd(loads[:, 0], loads[:, 1], fs=FS, nperseg=nperseg)
    t = load_spectra(p, f)
    cross = bins_in_band(f, 0.02, 5.0)
    assert_cross_spectrum_matches(c.real[cross], t[cross, 0, 1], t[cross, 0, 0],
                                  t[cross, 1, 1], nu, label="G_WM")


def test_every_strip_has_the_variance_of_its_average(chain_record):
    p, field, x = chain_record
    f = np.fft.rfftfreq(2 ** 16, 1.0 / FS)[1:]
    for i in (0, N // 2, N - 1):
        s, _, _ = chain_coefficients(p, f, field.calibration.at(f), i, i + 1)
        psd = s[:, 0] ** 2
        expected = np.trapezoid(psd, f)
        sd = mean_square_sd(f, psd, len(x) / FS)
        assert abs(np.mean(x[:, i] ** 2) - expected) < 5 * sd, (i, np.var(x[:, i]), expected)


def test_the_kept_kernels_spectra_and_the_wrapped_share_are_small(chain_record):
    p, field, _ = chain_record
    f, g = field.realised_spectra(np.stack(force_weights(p)))
    want = load_spectra(p, f)
    keep = (f >= 0.05) & (f < FS / 2)
    err = np.abs(g[keep, 0, 0] / want[keep, 0, 0] - 1).max()
    assert err < 5e-3, err
    assert field.leakage() < 1e-3


def test_same_seed_same_chain_samples_whatever_the_block_sizes():
    p = reference(heights=FACTOR_MAX_HEIGHTS + 1, spectrum_kernel_duration=50.0,
                  coherence_kernel_duration=20.0)
    first = ChainField(p, FS, np.random.default_rng(3), load_spectra)
    one = first.next_block(5000)
    mixed = ChainField(p, FS, np.random.default_rng(3), load_spectra)
    assert mixed.calibration is first.calibration   # calibrated once per wind and rate
    sizes = [1, 7, 1399, 0, 3, 3590]
    np.testing.assert_array_equal(one, np.concatenate([mixed.next_block(s) for s in sizes]))
    other = ChainField(p, FS, np.random.default_rng(4), load_spectra).next_block(5000)
    assert np.abs(other - one).max() > 0.1


def test_no_seam_at_the_chain_blocks_joins():
    """Increments across the internal block joins have the statistics of all increments."""
    p = reference(heights=FACTOR_MAX_HEIGHTS + 1, spectrum_kernel_duration=30.0,
                  coherence_kernel_duration=10.0)
    field = ChainField(p, FS, np.random.default_rng(11), load_spectra)
    blocks = field.block_lengths
    assert len(blocks) == 3
    x = field.next_block(80 * max(blocks[:2]))[:, 100]
    inc = np.diff(x)
    for k in blocks:
        joins = np.arange(k, len(x) - 1, k) - 1
        ratio = np.var(inc[joins]) / np.var(inc)
        dof = len(joins)
        lo, hi = scipy.stats.chi2.ppf([5e-5, 1 - 5e-5], dof) / dof
        assert lo < ratio < hi, f"block {k}: increment variance ratio {ratio:.3f}"


def test_more_strips_than_the_factor_takes_get_the_chain():
    p = reference()
    load = wind_load(p, FS, np.random.default_rng(0))
    assert isinstance(load, WindLoad) and isinstance(load.field, ChainField)
    assert load.next_block(10).shape == (10, 2)
    with pytest.raises(ConfigError, match=r"wind.heights = 250: the factor generator takes "
                                          r"at most 200 strips"):
        WindField(p, FS, np.random.default_rng(0))
    factor = wind_load(dataclasses.replace(p, heights=40), FS, np.random.default_rng(0))
    assert type(factor.field) is WindField


def test_model_reports_the_chain_and_its_error_at_given_frequencies():
    p = reference(heights=1000)
    report = discretisation(p, 200.0, [0.29, 1.21, 50.0, 150.0])
    assert report["generator"] == "chain"
    assert "1000 strips of 0.15 m" in report["description"]
    rows = report["at_frequencies"]
    assert [r["frequency_hz"] for r in rows] == [0.29, 1.21, 50.0, 150.0]
    for row in rows[:3]:
        assert max(abs(row["error_ww"]), abs(row["error_mm"]), abs(row["error_wm"])) < 1e-3
    assert rows[3]["error_ww"] is None   # above the Nyquist frequency of 200 Hz


def test_a_chain_too_large_for_memory_is_refused_before_anything_is_allocated():
    p = reference(heights=2000)
    with pytest.raises(ConfigError, match=r"wind.heights = 2000 at 5000 Hz: the field would "
                                          r"need about 8\.\d GB \(allowed 4 GB\)"):
        ChainField(p, 5000.0, np.random.default_rng(0), load_spectra)
    # one band below 16 Hz: its blocks are the long kernels' (3600 s + 3600 s at 15 Hz)
    long = reference(heights=2000, spectrum_kernel_duration=3600.0,
                     coherence_kernel_duration=3600.0)
    with pytest.raises(ConfigError, match=r"at 15 Hz: the field would need about 8\.\d GB"):
        ChainField(long, 15.0, np.random.default_rng(0), load_spectra)


@pytest.mark.parametrize("changes", [dict(spectrum="kaimal"), dict(alpha=0.4)],
                         ids=["kaimal", "alpha 0.4"])
def test_other_winds_calibrate_too(changes):
    p = reference(**changes)
    cal = calibrate(p, 10.0, load_spectra)
    n = np.sqrt(cal.grid[1:] * cal.grid[:-1])
    got, want = chain_loads(p, n, cal.at(n)), load_spectra(p, n)
    assert np.abs(got[:, 0, 0] / want[:, 0, 0] - 1).max() < CALIBRATION_TOLERANCE
    assert np.abs(got[:, 1, 1] / want[:, 1, 1] - 1).max() < CALIBRATION_TOLERANCE


def test_a_chain_that_cannot_be_calibrated_is_refused_with_its_worst_error():
    """Few strips cannot match the loads at the lowest frequencies (docs/excitation.md)."""
    with pytest.raises(ConfigError, match=r"wind.heights = 40: the chain's loads could not "
                                          r"be calibrated to the converged ones within "
                                          r"0\.1% \(worst 0\.0\d+\); use at most 200 strips"):
        calibrate(reference(heights=40), 10.0, load_spectra)
