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

"""Converged wind-load spectra (the paper's integrals over z) and the direct generator."""

import dataclasses

import numpy as np
import pytest
import scipy.signal
import scipy.stats
import sympy

from building_vibration.psd import RunningWelch
from building_vibration.wind import WindParameters, force_spectra, turbulence_psd
from building_vibration.wind_loads import (
    CONVERGED_TOLERANCE,
    ConvergedWindLoad,
    DirectWindLoad,
    LoadSpectra,
    integrate_load_spectra,
    load_spectra,
    mean_loads,
    spectral_root,
)

from statchecks import (
    assert_cross_spectrum_matches,
    assert_psd_matches,
    bins_in_band,
    mean_square_sd,
    welch,
)

FREQUENCIES = np.array([1e-3, 0.01, 0.05, 0.29, 1.21, 3.0, 5.0, 20.0, 100.0, 500.0])


def reference(**changes):
    base = dict(mean_speed=30.0, alpha=0.16, spectrum="davenport", surface_drag=0.005,
                roughness_length=0.05, coherence_decay=10.0, heights=20, air_density=1.25,
                pressure_coefficient=1.3, width=40.0, height=150.0)
    return WindParameters(**{**base, **changes})


def uniform_closed_form():
    """G_WW and G_MM / (g^2 G_U) for a uniform speed: the double integrals in closed form."""
    k, c, z1, z2 = sympy.symbols("k c z1 z2", positive=True)
    ww = 2 * sympy.integrate(sympy.integrate(sympy.exp(-k * (z1 - z2)), (z2, 0, z1)),
                             (z1, 0, c))
    mm = 2 * sympy.integrate(sympy.integrate(
        (z1 - c / 2) * (z2 - c / 2) * sympy.exp(-k * (z1 - z2)), (z2, 0, z1)), (z1, 0, c))
    assert sympy.simplify(ww - 2 * (k * c - 1 + sympy.exp(-k * c)) / k ** 2) == 0
    return (sympy.lambdify((k, c), sympy.simplify(ww), "mpmath"),
            sympy.lambdify((k, c), sympy.simplify(mm), "mpmath"))


def test_uniform_speed_equals_the_closed_form_at_every_frequency():
    import mpmath
    mpmath.mp.dps = 40  # the closed forms cancel catastrophically at small k c
    p = reference(alpha=0.0)
    g, error = integrate_load_spectra(p, FREQUENCIES)
    ww, mm = uniform_closed_form()
    scale = (p.pressure_coefficient * p.air_density * p.width * p.mean_speed) ** 2 * \
        turbulence_psd(p, [10.0], FREQUENCIES)[:, 0]
    for j, n in enumerate(FREQUENCIES):
        k = mpmath.mpf(p.coherence_decay * n / p.mean_speed)
        assert g[j, 0, 0] == pytest.approx(float(ww(k, p.height)) * scale[j], rel=1e-10)
        assert g[j, 1, 1] == pytest.approx(float(mm(k, p.height)) * scale[j], rel=1e-10)
        # the moment arm is odd about mid-height and the kernel even: no cross-spectrum
        assert abs(g[j, 0, 1]) < 1e-10 * np.sqrt(g[j, 0, 0] * g[j, 1, 1])
    assert error.max() < 1e-8


def test_a_cheaper_pair_of_rules_still_bounds_its_error():
    """8 points a panel checked against 6 (model's report): the estimate bounds the error."""
    p = reference()
    n = np.array([0.29, 1.21, 1.95, 2.95, 4.4])
    exact, _ = integrate_load_spectra(p, n, points=16)
    g, error = integrate_load_spectra(p, n, points=8, coarse=6)
    truth = np.stack([np.abs(g[:, 0, 0] / exact[:, 0, 0] - 1),
                      np.abs(g[:, 1, 1] / exact[:, 1, 1] - 1),
                      np.abs(g[:, 0, 1] - exact[:, 0, 1])
                      / np.sqrt(exact[:, 0, 0] * exact[:, 1, 1])], axis=1)
    assert (truth <= error).all() and error.max() < 1e-8, (truth, error)
    for coarse in (1, 8, 9):
        with pytest.raises(ValueError, match=f"coarse = {coarse}: from 2 to points - 1 = 7"):
            integrate_load_spectra(p, n, points=8, coarse=coarse)


@pytest.mark.parametrize("spectrum", ["davenport", "kaimal"])
def test_strip_quadratures_converge_to_the_integrals(spectrum):
    """
    N-strip midpoint sums converge to the integrals as N grows.

    O(1/N^2) once the strips are shorter than the coherence length: the Richardson
    extrapolation from N = 1000 and 2000 agrees to 0.1 %.
    """
    p = reference(spectrum=spectrum)
    n = np.array([0.01, 0.29, 1.21, 3.0, 5.0])
    converged, error = integrate_load_spectra(p, n)
    assert error.max() < 1e-8
    scale = np.sqrt(converged[:, 0, 0] * converged[:, 1, 1])
    by_strips = {}
    for heights in [250, 500, 1000, 2000]:
        by_strips[heights] = np.stack([
            force_spectra(dataclasses.replace(p, heights=heights), [nk], "points")[0]
            for nk in n])
    for a in (0, 1):  # G_WW and G_MM: better with every doubling of the strips
        errors = [np.abs(g[:, a, a] / converged[:, a, a] - 1) for g in by_strips.values()]
        assert np.all(np.diff(errors, axis=0) < 0), (a, errors)
    g1000, g2000 = by_strips[1000], by_strips[2000]
    extrapolated = (4 * g2000 - g1000) / 3
    for a, b in [(0, 0), (1, 1)]:
        np.testing.assert_allclose(extrapolated[:, a, b], converged[:, a, b], rtol=1e-3)
    np.testing.assert_allclose(extrapolated[:, 0, 1] / scale, converged[:, 0, 1] / scale,
                               atol=1e-3)
    # and the default 20 strips are far off where the issue measured them
    g20 = force_spectra(p, [0.29, 1.21], "points")
    if spectrum == "davenport":
        ratio = g20[:, 0, 0] / converged[1:3, 0, 0]
        assert ratio[0] == pytest.approx(1.06, abs=0.01) and ratio[1] > 1.7


def test_the_interpolated_spectra_equal_the_rule_within_the_stated_error():
    p = reference(spectrum="kaimal", alpha=0.3)
    spectra = LoadSpectra(p, f_max=600.0)
    # the grid's 6-point rule: estimated (against 4 points) far below the 0.1 % contract,
    # and what it gives between the grid points is the 12-point rule's (below)
    assert spectra.quadrature_error < 1e-5
    assert spectra.interpolation_error < CONVERGED_TOLERANCE
    n = np.geomspace(2e-4, 550.0, 37)  # between the grid points
    direct, _ = integrate_load_spectra(p, n)
    got = spectra(n)
    scale = np.sqrt(direct[:, 0, 0] * direct[:, 1, 1])
    assert np.all(np.abs(got[:, 0, 0] / direct[:, 0, 0] - 1) < spectra.interpolation_error)
    assert np.all(np.abs(got[:, 1, 1] / direct[:, 1, 1] - 1) < spectra.interpolation_error)
    assert np.all(np.abs(got[:, 0, 1] - direct[:, 0, 1]) / scale <
                  spectra.interpolation_error)
    # outside the grid: integrated directly
    outside = np.array([0.0, 5e-5, 700.0])
    np.testing.assert_array_equal(spectra(outside), integrate_load_spectra(p, outside)[0])


def test_the_spectral_root_squares_back_and_the_mean_load_is_the_integral():
    rng = np.random.default_rng(4)
    a = rng.normal(size=(50, 2, 2))
    g = a @ np.swapaxes(a, 1, 2)
    r = spectral_root(g)
    np.testing.assert_allclose(r @ r, g, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(r, np.swapaxes(r, 1, 2))
    assert np.all(spectral_root(np.zeros((3, 2, 2))) == 0)
    p = reference(alpha=0.25)
    z = (np.arange(200000) + 0.5) * p.height / 200000
    q = 0.5 * p.pressure_coefficient * p.air_density * p.width * p.mean_profile(z) ** 2
    dz = p.height / 200000
    np.testing.assert_allclose(mean_loads(p), [q.sum() * dz, (q * (z - 75.0)).sum() * dz],
                               rtol=1e-8)


FS = 20.0


@pytest.fixture(scope="module")
def direct_record():
    p = reference()
    load = DirectWindLoad(p, FS, np.random.default_rng(21))
    return p, load, load.next_block(2 ** 20)  # 14.6 h at 20 Hz


def test_generated_w_and_m_have_the_converged_spectra(direct_record):
    """Welch PSDs inside per-bin chi-square bands around the converged target, 0.01-5 Hz."""
    p, _, x = direct_record
    nperseg = 4096
    f, g, nu = welch(x, FS, nperseg)
    welch_of = RunningWelch(FS, 2, segment_length=nperseg)  # the leakage of the estimate
    target = welch_of.expected(lambda n: np.stack(
        [load_spectra(p, n)[:, 0, 0], load_spectra(p, n)[:, 1, 1]], axis=1))
    bins = bins_in_band(f, 0.01, 5.0)
    assert f[bins[0]] < 0.015 and f[bins[-1]] > 4.9
    assert_psd_matches(f, g[:, 0], target[:, 0], nu, bins, label="G_WW")
    assert_psd_matches(f, g[:, 1], target[:, 1], nu, bins, label="G_MM")
    # and not around the 20-strip quadrature, which is 84 % high at 1.21 Hz
    strips = force_spectra(p, f[bins], "points")[:, 0, 0]
    ratio = g[bins, 0] / strips
    assert np.mean(ratio[f[bins] > 1.0]) < 0.6


def test_generated_cross_spectrum_and_coherence_match(direct_record):
    p, _, x = direct_record
    nperseg = 4096
    f, c = scipy.signal.csd(x[:, 0], x[:, 1], fs=FS, nperseg=nperseg)
    _, _, nu = welch(x[:, :1], FS, nperseg)
    t = load_spectra(p, f)
    bins = bins_in_band(f, 0.02, 5.0)
    assert_cross_spectrum_matches(c.real[bins], t[bins, 0, 1], t[bins, 0, 0], t[bins, 1, 1],
                                  nu, label="G_WM")
    # the target is real: the quadrature spectrum has zero mean
    zi = c.imag[bins] / np.sqrt(t[bins, 0, 0] * t[bins, 1, 1] / nu)
    assert abs(zi.mean()) < 5 / np.sqrt(len(bins) / 2)
    # magnitude-squared coherence in ten bands: the band mean against the target, with
    # the estimator's bias (1 - gamma^2)^2 / nu and its spread
    _, coh = scipy.signal.coherence(x[:, 0], x[:, 1], fs=FS, nperseg=nperseg)
    gamma2 = t[bins, 0, 1] ** 2 / (t[bins, 0, 0] * t[bins, 1, 1])
    coh = coh[bins]
    for band in np.array_split(np.arange(len(bins)), 10):
        expected = gamma2[band] + (1 - gamma2[band]) ** 2 / nu
        spread = np.sqrt(2 * gamma2[band] * (1 - gamma2[band]) ** 2 / nu + 1 / nu ** 2)
        assert abs(np.mean(coh[band] - expected)) < 5 * np.mean(spread), f[bins[band[0]]]
    assert gamma2.max() > 0.08  # a coherence to find (W, M_W about s2: weak)


def test_the_generator_is_seamless_and_independent_of_block_sizes():
    p = reference()
    one = DirectWindLoad(p, FS, np.random.default_rng(5)).next_block(30000)
    gen = DirectWindLoad(p, FS, np.random.default_rng(5))
    sizes = [1, 7, 12001, 0, 3, 17988]
    np.testing.assert_array_equal(one, np.concatenate([gen.next_block(s) for s in sizes]))
    other = DirectWindLoad(p, FS, np.random.default_rng(6)).next_block(30000)
    # independent seeds: uncorrelated (the differences: the levels wander for minutes)
    assert np.abs(np.corrcoef(np.diff(one[:, 0]), np.diff(other[:, 0]))[0, 1]) < 0.05
    # the kernel length is the same in seconds at every rate (no power-of-two steps)
    for rate in (20.0, 200.0, 1000.0 / 3):
        kernel_s = DirectWindLoad(dataclasses.replace(p, load_kernel_duration=60.0), rate,
                                  np.random.default_rng(0)).length / rate
        assert 60.0 <= kernel_s < 60.6


def test_the_kernel_truncation_error_is_bounded_from_the_stated_lowest_frequency():
    """1200 s kernels (the default): within 0.2 % of the converged spectra from 0.01 Hz."""
    p = reference()
    assert p.load_kernel_duration == 1200.0
    load = DirectWindLoad(p, FS, np.random.default_rng(0))
    n = np.geomspace(0.01, 9.0, 60)
    realised, target = load.realised_spectra(n), load_spectra(p, n)
    assert np.all(np.abs(realised[:, 0, 0] / target[:, 0, 0] - 1) < 0.002)
    assert np.all(np.abs(realised[:, 1, 1] / target[:, 1, 1] - 1) < 0.002)
    longer = DirectWindLoad(dataclasses.replace(p, load_kernel_duration=3600.0), FS,
                            np.random.default_rng(0))
    low = np.array([0.001, 0.002, 0.003])
    worse = np.abs(load.realised_spectra(low)[:, 0, 0] / load_spectra(p, low)[:, 0, 0] - 1)
    better = np.abs(longer.realised_spectra(low)[:, 0, 0] / load_spectra(p, low)[:, 0, 0] - 1)
    # 3600 s: within 5.5 % at 0.001 Hz and 1.5 % from 0.002 Hz (README)
    assert worse.max() > 0.05 and better[0] < 0.055 and better[1:].max() < 0.015
    # the memory of a kernel is estimated before it is built
    from building_vibration.config import ConfigError
    with pytest.raises(ConfigError, match="wind.load_kernel_duration = 3600 s at 5000 Hz"):
        DirectWindLoad(longer.params, 5000.0, np.random.default_rng(0))


def test_the_static_mean_is_added_and_the_quadratic_term_needs_the_field():
    p = reference(include_mean=True)
    x = ConvergedWindLoad(p, FS, np.random.default_rng(2)).next_block(2 ** 16)
    y = DirectWindLoad(p, FS, np.random.default_rng(2)).next_block(2 ** 16)
    np.testing.assert_allclose(x - y, np.broadcast_to(mean_loads(p), x.shape), rtol=1e-12)
    with pytest.raises(ValueError, match="quadratic term needs the field"):
        ConvergedWindLoad(reference(include_quadratic=True), FS, np.random.default_rng(2))


def test_roof_and_foundation_accelerations_match_the_converged_analytic_rms():
    """
    y1'' and y2'' RMS of a 24 h run at 50 Hz match the converged analytic values.

    Within 4.5 sd of a mean square from the record length plus 1 % for the first-order
    hold (the 20-strip loads made y1'' 63 % too high).
    """
    from building_vibration.config import load_config
    from building_vibration.excitation import Excitation, build_scenario, input_spectra
    from building_vibration.integrate import discretise, simulate
    from building_vibration.modal import modal_analysis
    from building_vibration.parameters import resolve
    from building_vibration.spectra import frequency_grid, frf, response_psd
    from building_vibration.structure import DOF_NAMES, assemble
    rate, duration = 50.0, 24 * 3600.0
    cfg = load_config()
    params = resolve(cfg)
    scenario = dataclasses.replace(build_scenario(cfg, params), rate=rate)
    model = assemble(params)
    f = frequency_grid(modal_analysis(model), f_max=rate / 2)
    h = frf(model, f)
    psd = np.einsum("kii->ki", response_psd(h, input_spectra(scenario, f))).real
    accel = psd * (2 * np.pi * f[:, None]) ** 4
    u = Excitation(scenario, np.random.default_rng(41)).next_block(int(duration * rate))
    y = simulate(discretise(model, 1 / rate), u)
    for dof in ("y1", "y2"):
        i = DOF_NAMES.index(dof)
        expected = np.trapezoid(accel[:, i], f)
        sd = mean_square_sd(f, accel[:, i], duration)
        got = np.mean(y[:, 12 + i] ** 2)
        bound = 4.5 * sd + 0.01 * expected
        assert abs(got - expected) < bound, (dof, got / expected - 1, bound / expected)
        assert bound / expected < 0.15, (dof, bound / expected)


def test_model_json_states_the_wind_discretisation_and_its_error(capsys):
    import json

    from building_vibration.cli import main
    assert main(["model", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    wind = report["wind_load"]
    assert wind["generator"] == "direct" and 1200.0 <= wind["kernel_s"] < 1212.0
    assert [row["frequency_hz"] for row in wind["at_frequencies"]] == pytest.approx(
        report["frequencies_hz"])
    assert all(abs(row[k]) < 1e-4 for row in wind["at_frequencies"]
               for k in ("error_ww", "error_mm", "error_wm"))
    assert wind["converged_spectra_error"] < 1e-8
    assert main(["model", "--json", "--set", "wind.include_quadratic=true"]) == 0
    field = json.loads(capsys.readouterr().out)["wind_load"]
    # wind.heights = 0 (the default) chose 40 strips (test_automatic_strips_...)
    assert field["generator"] == "field" and "40 strips" in field["description"]
    # the strips with the strip-averaged coherence: within 0.5 % (W) and 1 % (M_W)
    # at every eigenfrequency (the point coherence of the strip centres was +6 % at the
    # fundamental and +84 % at mode 2: test_the_strip_field_gives_the_converged_loads...)
    rows = [r for r in field["at_frequencies"] if r["error_ww"] is not None]
    assert len(rows) == len(report["frequencies_hz"])
    assert all(abs(r["error_ww"]) < 0.005 and abs(r["error_mm"]) < 0.01
               and abs(r["error_wm"]) < 0.01 for r in rows), rows
    assert main(["model", "--json", "--set", "excitation.wind=false"]) == 0
    assert json.loads(capsys.readouterr().out)["wind_load"] is None


@pytest.mark.parametrize("length", [64, 65, 1000, 2 ** 17, 240_001])
def test_the_numpy_taper_is_scipys_tukey_window(length):
    from building_vibration.fir import _taper
    np.testing.assert_allclose(_taper(length), scipy.signal.windows.tukey(length, 0.2),
                               rtol=0, atol=1e-15)


def test_a_wind_whose_spectra_need_a_denser_grid_gets_one():
    """A 1 m tower in a 0.1 m/s Kaimal wind: 24 points a decade are not enough."""
    from building_vibration.wind_loads import _spectra
    p = reference(spectrum="kaimal", alpha=0.01, mean_speed=0.1, coherence_decay=0.1,
                  height=1.0, roughness_length=0.05)
    assert LoadSpectra(p).interpolation_error > CONVERGED_TOLERANCE  # the first grid
    spectra = _spectra(p)
    assert len(spectra.grid) > 300 and spectra.error < CONVERGED_TOLERANCE
    n = np.geomspace(1e-3, 100.0, 23)
    np.testing.assert_allclose(load_spectra(p, n)[:, 0, 0],
                               integrate_load_spectra(p, n)[0][:, 0, 0], rtol=1e-3)


def test_eigenfrequencies_above_the_nyquist_frequency_get_no_error_figure(capsys):
    import json

    from building_vibration.cli import main
    assert main(["model", "--json", "--set", "excitation.rate=4"]) == 0
    rows = json.loads(capsys.readouterr().out)["wind_load"]["at_frequencies"]
    assert [r["error_ww"] is None for r in rows] == [r["frequency_hz"] >= 2.0 for r in rows]
    assert any(r["error_ww"] is None for r in rows) and rows[0]["error_ww"] is not None
    assert main(["model", "--set", "excitation.rate=1"]) == 0
    assert "above the stream's Nyquist frequency" in capsys.readouterr().out


@pytest.mark.parametrize("spectrum", ["davenport", "kaimal"])
def test_automatic_strips_are_the_fewest_within_one_percent_of_the_converged_loads(spectrum):
    from building_vibration.config import load_config
    from building_vibration.excitation import build_scenario
    from building_vibration.parameters import resolve
    from building_vibration.wind_loads import FIELD_HEIGHTS, FIELD_LOWEST_HZ, field_heights
    p = reference(spectrum=spectrum, include_quadratic=True)
    chosen = field_heights(p, 200.0)
    n = np.geomspace(FIELD_LOWEST_HZ, 100.0, 57)  # not the frequencies it looked at
    converged, _ = integrate_load_spectra(p, n)

    def worst(heights):
        g = force_spectra(dataclasses.replace(p, heights=heights), n)
        return max(np.abs(g[:, 0, 0] / converged[:, 0, 0] - 1).max(),
                   np.abs(g[:, 1, 1] / converged[:, 1, 1] - 1).max())

    i = FIELD_HEIGHTS.index(chosen)
    assert worst(chosen) < 0.0105 and (i == 0 or worst(FIELD_HEIGHTS[i - 1]) > 0.0095)
    # a configuration asking for the field gets it (wind.heights = 0, the default); one
    # without the quadratic term generates no field and reports 20 strips
    config = load_config(overrides=["wind.include_quadratic=true", f"wind.spectrum={spectrum}",
                                    "wind.mean_speed=30", "excitation.rate=200"])
    assert build_scenario(config, resolve(config)).wind.heights == chosen
    plain = load_config()
    assert build_scenario(plain, resolve(plain)).wind.heights == 20


def test_the_grid_values_are_cached_on_disk_and_read_back_only_when_valid(tmp_path,
                                                                          monkeypatch):
    from building_vibration import wind_loads
    monkeypatch.setenv(wind_loads.CACHE_VARIABLE, str(tmp_path / "cache"))
    p = reference(mean_speed=27.0)
    first = LoadSpectra(p, f_max=50.0, f_min=0.01, per_decade=8)
    files = list((tmp_path / "cache").glob("load_spectra_*.npz"))
    assert len(files) == 1
    calls = []
    real = wind_loads.integrate_load_spectra

    def counted(*args, **kwargs):
        calls.append(args[1])
        return real(*args, **kwargs)

    monkeypatch.setattr(wind_loads, "integrate_load_spectra", counted)
    n = np.geomspace(0.02, 40.0, 9)
    second = LoadSpectra(p, f_max=50.0, f_min=0.01, per_decade=8)
    assert calls == [] and np.array_equal(second(n), first(n))
    assert second.error == first.error
    # another wind, another file; a garbled file is recomputed and replaced
    LoadSpectra(reference(mean_speed=28.0), f_max=50.0, f_min=0.01, per_decade=8)
    assert len(calls) == 1 and len(list((tmp_path / "cache").glob("*.npz"))) == 2
    files[0].write_bytes(b"\x93NUMPY garbage")
    third = LoadSpectra(p, f_max=50.0, f_min=0.01, per_decade=8)
    assert len(calls) == 2 and np.array_equal(third(n), first(n))
    with np.load(files[0]) as held:
        assert np.array_equal(held["g"], real(p, third.grid, wind_loads.GRID_POINTS)[0])
    assert sorted(f.name[0] for f in (tmp_path / "cache").iterdir()) == ["l", "l"]
    # off: nothing read or written; an unwritable place: computed all the same
    monkeypatch.setenv(wind_loads.CACHE_VARIABLE, "off")
    assert wind_loads.cache_dir() is None
    LoadSpectra(p, f_max=50.0, f_min=0.01, per_decade=8)
    assert len(calls) == 3
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv(wind_loads.CACHE_VARIABLE, str(blocker / "cache"))
    assert np.array_equal(LoadSpectra(p, f_max=50.0, f_min=0.01, per_decade=8)(n),
                          first(n))
    assert len(calls) == 4
    monkeypatch.delenv(wind_loads.CACHE_VARIABLE)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert wind_loads.cache_dir() == tmp_path / "xdg" / "building_vibration"
