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

"""Wind field and wind load: spectra, coherence, streaming, and bad input."""

import dataclasses

import numpy as np
import pytest
import scipy.integrate
import scipy.signal
import scipy.stats

from building_vibration.config import ConfigError, load_config
from building_vibration.excitation import build_scenario
from building_vibration.parameters import resolve
from building_vibration.wind import (
    CROSSOVER,
    LOW_BAND_RATE,
    SPLIT_RATE,
    WindField,
    WindLoad,
    WindParameters,
    admittances,
    coherence,
    crossover_weights,
    force_spectra,
    force_weights,
    strip_coherence,
    strip_coherence_band,
    strip_cross_spectral_matrix,
    turbulence_psd,
)

from statchecks import assert_cross_spectrum_matches, assert_psd_matches, bins_in_band, welch

FS = 10.0  # Hz: the turbulence and the loads are tested at a low rate to keep runs short


@pytest.fixture(scope="module")
def wind():
    return WindParameters(mean_speed=30.0, alpha=0.16, spectrum="davenport",
                          surface_drag=0.005, roughness_length=0.05, coherence_decay=10.0,
                          heights=20, air_density=1.25, pressure_coefficient=1.3,
                          width=40.0, height=150.0)


@pytest.fixture(scope="module")
def wind_record(wind):
    """7.3 h of field and loads at 10 Hz."""
    load = WindLoad(wind, FS, np.random.default_rng(7))
    field = load.field.next_block(2 ** 18)
    return field, load.loads(field)


def test_davenport_variance_is_six_kappa_u10_squared(wind):
    n = np.concatenate([[0.0], np.logspace(-6, 4, 200001)])
    g = turbulence_psd(wind, [10.0], n)[:, 0]
    u10 = float(wind.mean_profile(10.0))
    assert scipy.integrate.trapezoid(g, n) == pytest.approx(6 * 0.005 * u10 ** 2, rel=2e-3)


def test_kaimal_variance_is_4_77_ustar_squared(wind):
    kaimal = dataclasses.replace(wind, spectrum="kaimal")
    n = np.concatenate([[0.0], np.logspace(-7, 5, 400001)])
    g = turbulence_psd(kaimal, [20.0, 150.0], n)
    ustar = 0.4 * 30.0 / np.log(150.0 / 0.05)
    np.testing.assert_allclose(scipy.integrate.trapezoid(g, n, axis=0),
                               105 / 22 * ustar ** 2, rtol=5e-3)
    assert g[1, 1] > g[1, 0]  # height-dependent: the top has the longer time scale z / U


def test_coherence_and_force_spectra_by_admittance(wind):
    n = np.array([0.0, 0.05, 0.3, 1.0])
    coh = coherence(wind, wind.z, n)
    np.testing.assert_allclose(coh[0], 1.0)
    np.testing.assert_allclose(np.einsum("kii->ki", coh), 1.0)
    u = wind.mean_profile(wind.z)
    expected = np.exp(-10 * 0.3 * 7.5 / ((u[0] + u[1]) / 2))
    assert coh[2, 0, 1] == pytest.approx(expected)
    # Height-independent spectrum: G_WW = (C_p rho a U(H) c)^2 G_U X11 (paper eq. 53-55).
    scale = (1.3 * 1.25 * 40.0 * 30.0 * 150.0) ** 2 * turbulence_psd(wind, [150.0], n)[:, 0]
    x = admittances(wind, n)
    g = force_spectra(wind, n)
    np.testing.assert_allclose(g[:, 0, 0], scale * x[:, 0, 0], rtol=1e-12)
    np.testing.assert_allclose(g[:, 0, 1], scale * 150.0 * x[:, 0, 1], rtol=1e-12)
    np.testing.assert_allclose(g[:, 1, 1], scale * 150.0 ** 2 * x[:, 1, 1], rtol=1e-12)
    assert np.all(np.diff(x[:, 0, 0]) < 0)  # the admittance falls with frequency


def test_field_psd_matches_target_at_two_heights(wind, wind_record):
    # each column is a strip's average: the point spectrum times the strip coherence's
    # diagonal (below 1 where the coherence length is shorter than the strip)
    field, _ = wind_record
    f, g, nu = welch(field[:, [0, 19]], FS, 2048)
    target = np.einsum("kii->ki", strip_cross_spectral_matrix(wind, f))[:, [0, 19]]
    assert np.all(target <= turbulence_psd(wind, wind.z[[0, 19]], f) * (1 + 1e-12))
    bins = bins_in_band(f, 0.05, 4.5)
    for j, name in enumerate(("z = 3.75 m", "z = 146.25 m")):
        assert_psd_matches(f, g[:, j], target[:, j], nu, bins, label=f"U' at {name}")


def test_loads_psd_matches_exact_targets(wind, wind_record):
    _, loads = wind_record
    f, g, nu = welch(loads, FS, 2048)
    target = force_spectra(wind, f)
    bins = bins_in_band(f, 0.05, 4.5)
    assert_psd_matches(f, g[:, 0], target[:, 0, 0], nu, bins, label="G_WW")
    assert_psd_matches(f, g[:, 1], target[:, 1, 1], nu, bins, label="G_MM")


@pytest.mark.parametrize("pair", [(0, 1), (3, 9), (10, 19)], ids=str)
def test_cross_spectra_match_target(wind, wind_record, pair):
    """Re of the Welch cross-spectrum: z = (C_hat - C) / sqrt((G_ii G_jj + C^2) / nu)."""
    field, loads = wind_record
    i, j = pair
    f, c = scipy.signal.csd(field[:, i], field[:, j], fs=FS, nperseg=2048)
    _, _, nu = welch(field[:, :1], FS, 2048)
    target = strip_cross_spectral_matrix(wind, f)
    bins = bins_in_band(f, 0.05, 4.5)
    z = assert_cross_spectrum_matches(c.real[bins], target[bins, i, j], target[bins, i, i],
                                      target[bins, j, j], nu, label=str(pair))
    assert abs(z.mean()) < 5 / np.sqrt(len(bins) / 2)  # no bias (bins partly correlated)


def test_w_m_cross_spectrum_matches(wind, wind_record):
    _, loads = wind_record
    f, c = scipy.signal.csd(loads[:, 0], loads[:, 1], fs=FS, nperseg=2048)
    _, _, nu = welch(loads[:, :1], FS, 2048)
    t = force_spectra(wind, f)
    bins = bins_in_band(f, 0.05, 4.5)
    assert_cross_spectrum_matches(c.real[bins], t[bins, 0, 1], t[bins, 0, 0], t[bins, 1, 1],
                                  nu, label="G_WM (field)")


def test_strip_coherence_is_the_average_of_the_point_coherence_over_two_strips(wind):
    # independently: the point coherence's double integral over the two strips by
    # adaptive quadrature (the inner one told where |z - z'| has its kink)
    n = np.array([0.0, 0.02, 0.3, 2.0, 40.0])
    c = strip_coherence(wind, n)
    dz, u, z = wind.strip, wind.mean_profile(wind.z), wind.z
    for i, j in [(0, 0), (5, 5), (3, 4), (4, 3), (10, 12), (0, 19)]:
        for q, nq in enumerate(n):
            k = wind.coherence_decay * nq / (0.5 * (u[i] + u[j]))

            def inner(a, k=k):
                b0, b1 = z[j] - dz / 2, z[j] + dz / 2
                kink = [a] if b0 < a < b1 else None
                return scipy.integrate.quad(lambda b: np.exp(-k * abs(a - b)), b0, b1,
                                            points=kink, epsabs=1e-14, epsrel=1e-12)[0]

            brute = scipy.integrate.quad(inner, z[i] - dz / 2, z[i] + dz / 2,
                                         epsabs=1e-14, epsrel=1e-12)[0] / dz ** 2
            assert c[q, i, j] == pytest.approx(brute, rel=1e-9, abs=1e-15), (i, j, nq)
    assert np.allclose(c[0], 1.0) and np.all(np.diff(np.einsum("kii->ki", c), axis=0) < 0)
    diag, sub = strip_coherence_band(wind, n)
    assert np.array_equal(diag, np.einsum("kii->ki", c))
    assert np.array_equal(sub, np.einsum("kii->ki", c[:, 1:, :-1]))
    assert np.all(np.linalg.eigvalsh(c[1:]) > -1e-12)   # a covariance: semi-definite


@pytest.mark.parametrize("spectrum", ["davenport", "kaimal"])
def test_the_strip_field_gives_the_converged_loads_where_point_strips_do_not(wind, spectrum):
    # the paper's integrals over the height (converged, wind_loads) against the loads of
    # N strips: with the strip-averaged coherence within 1 % from 0.003 Hz to 500 Hz at
    # N = 40 and (W) 0.5 % at N = 20; with the point coherence of the strip centres
    # 6 % too high at the fundamental and several times too high at 5 Hz
    from building_vibration.wind_loads import integrate_load_spectra
    base = dataclasses.replace(wind, spectrum=spectrum)
    f = np.geomspace(0.003, 500.0, 30)
    converged, _ = integrate_load_spectra(base, f)

    def errors(heights, point=False):
        p = dataclasses.replace(base, heights=heights)
        g = force_spectra(p, f, "points" if point else "strips")
        scale = np.sqrt(converged[:, 0, 0] * converged[:, 1, 1])
        return (np.abs(g[:, 0, 0] / converged[:, 0, 0] - 1).max(),
                np.abs(g[:, 1, 1] / converged[:, 1, 1] - 1).max(),
                np.abs((g[:, 0, 1] - converged[:, 0, 1]) / scale).max())

    assert max(errors(40)) < 0.01 and errors(20)[0] < 0.005
    assert errors(80)[1] < errors(40)[1] < errors(20)[1]   # converging
    at = np.searchsorted(f, 5.0)
    p = dataclasses.replace(base, heights=20)
    assert force_spectra(p, f[at:at + 1], "points")[0, 0, 0] > 2 * converged[at, 0, 0]


@pytest.mark.parametrize("rate", [FS, 40.0], ids=["one band", "two bands"])
def test_same_seed_same_samples_whatever_the_block_sizes(wind, rate):
    one = WindField(wind, rate, np.random.default_rng(3)).next_block(10000)
    field = WindField(wind, rate, np.random.default_rng(3))
    many = np.concatenate([field.next_block(100) for _ in range(100)])
    np.testing.assert_array_equal(one, many)
    mixed = WindField(wind, rate, np.random.default_rng(3))
    sizes = [1, 7, 4095, 0, 3, 5894]
    np.testing.assert_array_equal(one, np.concatenate([mixed.next_block(s) for s in sizes]))
    other = WindField(wind, rate, np.random.default_rng(4)).next_block(10000)
    assert np.abs(other - one).max() > 0.1


@pytest.mark.parametrize("rate", [FS, 40.0], ids=["one band", "two bands"])
def test_no_seam_at_block_joins(wind, rate):
    """Increments across internal block joins have the statistics of all increments."""
    short = dataclasses.replace(wind, spectrum_kernel_duration=50.0,
                                coherence_kernel_duration=20.0)
    field = WindField(short, rate, np.random.default_rng(11))
    blocks = field.block_lengths
    assert len(blocks) == (2 if rate < SPLIT_RATE else 5)
    x = field.next_block(400 * max(blocks))[:, 10]
    inc = np.diff(x)
    for k in blocks:
        joins = np.arange(k, len(x) - 1, k) - 1  # increment from sample k-1 to k
        ratio = np.var(inc[joins]) / np.var(inc)
        dof = len(joins)
        lo, hi = scipy.stats.chi2.ppf([5e-5, 1 - 5e-5], dof) / dof
        assert lo < ratio < hi, f"block {k}: increment variance ratio {ratio:.3f}"
        level = np.var(x[joins + 1]) / np.var(x)
        assert 0.7 < level < 1.4  # no variance dip at the joins


def test_no_repetition_within_an_hour(config, params):
    scenario = build_scenario(config, params)
    field = WindField(scenario.wind, 20.0, np.random.default_rng(5))
    x = field.next_block(20 * 3600)[:, -1]
    x = (x - x.mean()) / x.std()
    n = len(x)
    spec = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(spec * np.conj(spec))[:n] / (n - np.arange(n))
    lags = np.arange(n) / 20.0
    far = (lags > 900.0) & (lags < 2700.0)  # beyond every kernel; a period would show here
    # Under no repetition the sample ACF at long lags has sd ~ sqrt(sum rho^2 / n_eff).
    assert np.abs(acf[far]).max() < 0.5
    assert np.abs(acf[far]).mean() < 0.15


@pytest.mark.parametrize("override, message", [
    ("wind.mean_speed=-5", "wind.mean_speed = -5: must be > 0 m/s"),
    ("wind.coherence_decay=0", "wind.coherence_decay = 0: must be > 0"),
    ("wind.coherence_decay=-3", "wind.coherence_decay = -3: must be > 0"),
    ("wind.heights=1", "wind.heights = 1: must be 0 (automatic) or >= 2"),
    ("wind.heights=2.5", "wind.heights = 2.5: must be an integer"),
    ("wind.spectrum=von_karman", "wind.spectrum = 'von_karman': one of davenport, kaimal"),
    ("wind.include_mean=yes please", "wind.include_mean = 'yes please': must be true or false"),
])
def test_bad_wind_input_is_refused(override, message):
    with pytest.raises(ConfigError) as info:
        resolve_and_build([override, "excitation.wind=true"])
    assert message in str(info.value)


def resolve_and_build(overrides):
    cfg = load_config(overrides=overrides)
    return build_scenario(cfg, resolve(cfg))


def test_mean_and_quadratic_terms(wind):
    base = WindLoad(wind, FS, np.random.default_rng(1))
    full = WindLoad(dataclasses.replace(wind, include_mean=True, include_quadratic=True),
                    FS, np.random.default_rng(1))
    field = base.field.next_block(1000)
    lin = base.loads(field)
    both = full.loads(field)
    z, dz, u = wind.z, wind.strip, wind.mean_profile(wind.z)
    q = 1.3 * 1.25 / 2 * 40.0 * dz
    mean_w = np.sum(q * u ** 2)
    quad_w = (field ** 2) @ (q * np.ones_like(z))
    np.testing.assert_allclose(both[:, 0], lin[:, 0] + mean_w + quad_w, rtol=1e-12)
    quad_m = (field ** 2) @ (q * (z - 75.0))
    np.testing.assert_allclose(both[:, 1], lin[:, 1] + np.sum(q * u ** 2 * (z - 75.0)) + quad_m,
                               rtol=1e-9, atol=1e-6 * np.abs(both[:, 1]).max())


def test_the_fields_kernel_truncation_is_what_its_realised_spectra_say(wind):
    # the realised load spectra of the truncated FIR kernels against the converged
    # integrals: the figures the README quotes (default kernels 120 s / 600 s: within
    # 0.5 % from 0.1 Hz; 1200 s / 2400 s: W 2 % and M_W 6 % from 0.003 Hz, 0.5 % from
    # 0.01 Hz)
    from building_vibration.wind_loads import integrate_load_spectra
    for kernels, lowest, bounds in (((120.0, 600.0), 0.1, (0.005, 0.005)),
                                    ((1200.0, 2400.0), 0.003, (0.02, 0.06)),
                                    ((1200.0, 2400.0), 0.01, (0.005, 0.005))):
        w = dataclasses.replace(wind, heights=40, coherence_kernel_duration=kernels[0],
                                spectrum_kernel_duration=kernels[1])
        f, g = WindField(w, 4.0, np.random.default_rng(0)).realised_spectra(
            np.stack(force_weights(w)))
        assert f[1] == pytest.approx(1 / (2 * kernels[0]), rel=0.02)
        inside = np.flatnonzero((f >= lowest) & (f <= 1.9))
        band = np.unique(inside[np.round(np.geomspace(1, len(inside), 60)).astype(int) - 1])
        converged, _ = integrate_load_spectra(w, f[band])
        for a, bound in enumerate(bounds):
            error = g[band, a, a] / converged[:, a, a] - 1
            assert np.abs(error).max() < bound, (kernels, a, np.abs(error).max())
    # and below that lowest frequency the default kernels are far off (why it is stated)
    w = dataclasses.replace(wind, heights=40)
    f, g = WindField(w, 4.0, np.random.default_rng(0)).realised_spectra(
        np.stack(force_weights(w)))
    converged, _ = integrate_load_spectra(w, f[1:2])
    assert abs(g[1, 0, 0] / converged[0, 0, 0] - 1) > 0.05


def test_the_two_bands_powers_add_up_to_one():
    n = np.linspace(0.0, 3.0, 3001)
    low, high = crossover_weights(n)
    np.testing.assert_allclose(low ** 2 + high ** 2, 1.0, rtol=0, atol=1e-15)
    assert np.all(low[n <= CROSSOVER[0]] == 1.0) and np.all(high[n <= CROSSOVER[0]] == 0.0)
    assert np.all(low[n >= CROSSOVER[1]] < 1e-16) and np.all(high[n >= CROSSOVER[1]] == 1.0)
    assert np.all(np.diff(low) <= 0) and np.all(np.diff(high) >= 0)


@pytest.mark.parametrize("rate", [40.0, 1000.0])
def test_the_low_bands_interpolation_passes_it_and_removes_its_images(wind, rate):
    field = WindField(wind, rate, np.random.default_rng(0))
    up = field._low
    assert up.band.rate == pytest.approx(rate / int(rate // LOW_BAND_RATE))
    passband = np.abs(up.response(np.linspace(0.0, CROSSOVER[1], 101))) ** 2
    assert np.abs(passband - 1).max() < 2e-3
    images = np.linspace(up.band.rate - CROSSOVER[1], rate / 2, 4001)
    assert (np.abs(up.response(images)) ** 2).max() < 1e-6


@pytest.fixture(scope="module")
def split_record(wind):
    """1.8 h of the field at 40 Hz (two bands) and its loads."""
    load = WindLoad(wind, 40.0, np.random.default_rng(17))
    assert load.field._low is not None
    field = load.field.next_block(2 ** 18)
    return field, load.loads(field)


def test_the_two_band_field_has_the_strip_spectra_across_the_crossover(wind, split_record):
    field, loads = split_record
    f, g, nu = welch(np.column_stack([field[:, [0, 19]], loads]), 40.0, 4096)
    strips = np.einsum("kii->ki", strip_cross_spectral_matrix(wind, f))[:, [0, 19]]
    forces = force_spectra(wind, f)
    targets = (strips[:, 0], strips[:, 1], forces[:, 0, 0], forces[:, 1, 1])
    bins = bins_in_band(f, 0.05, 5.0)
    for j, name in enumerate(("U' at z = 3.75 m", "U' at z = 146.25 m", "G_WW", "G_MM")):
        assert_psd_matches(f, g[:, j], targets[j], nu, bins, label=name)
    f, c = scipy.signal.csd(loads[:, 0], loads[:, 1], fs=40.0, nperseg=4096)
    assert_cross_spectrum_matches(c.real[bins], forces[bins, 0, 1], forces[bins, 0, 0],
                                  forces[bins, 1, 1], nu, label="G_WM (two bands)")


def test_the_two_band_fields_truncation_is_that_of_one_band_below_the_crossover(wind):
    from building_vibration.wind_loads import integrate_load_spectra
    w = dataclasses.replace(wind, heights=40)
    weights = np.stack(force_weights(w))
    f, g = WindField(w, 40.0, np.random.default_rng(0)).realised_spectra(weights)
    f1, g1 = WindField(w, 4.0, np.random.default_rng(0)).realised_spectra(weights)
    below = f1 < CROSSOVER[0]
    np.testing.assert_array_equal(f[:np.count_nonzero(below)], f1[below])
    # the low band below the crossover: one band times the interpolation's |I|^2
    np.testing.assert_allclose(g[:np.count_nonzero(below)], g1[below], rtol=2e-3)
    # from 0.1 Hz to the Nyquist frequency, across the crossover: within 0.5 %
    inside = np.flatnonzero((f >= 0.1) & (f <= 19.0))
    band = np.unique(inside[np.round(np.geomspace(1, len(inside), 80)).astype(int) - 1])
    converged, _ = integrate_load_spectra(w, f[band])
    for a in (0, 1):
        assert np.abs(g[band, a, a] / converged[:, a, a] - 1).max() < 0.005


def test_the_coherence_factor_keeps_each_far_diagonal_only_where_it_is_coherent(wind):
    w = dataclasses.replace(wind, heights=80)
    band = WindField(w, 40.0, np.random.default_rng(0))._high
    _, _, far = band._stage1_spectra
    assert [m for m, _ in far] == list(range(2, 80))
    lengths = np.array([len(kernel) for _, kernel in far])
    assert np.all(np.diff(lengths) <= 0) and lengths[-1] < lengths[0] / 10
    held = sum(kernel.size for _, kernel in far)
    assert held < 0.25 * lengths[0] * 78 * 79 / 2   # a full lower triangle: 4x more
    # what is left out of the factor: entries below the coherence treated as zero
    assert 0 < band.dropped_factor < 1e-6
