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

"""Stochastic ground motion: spectra, variances, drift, envelopes, and bad input."""

from dataclasses import replace

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from building_vibration.config import ConfigError, load_config
from building_vibration.excitation import build_scenario
from building_vibration.ground import (
    Envelope,
    FilterParameters,
    GroundMotionFilter,
    output_psd,
    state_matrices,
    stationary_covariance,
    unit_acceleration_variance,
)

from statchecks import assert_psd_matches, bins_in_band, mean_square_sd, welch

FS = 50.0
MEDIUM = FilterParameters(omega_g=10.0, zeta_g=0.4, omega_f=1.0, zeta_f=0.6, s0=0.01)


def aliased(f, order, params=MEDIUM, fs=FS, terms=200):
    """PSD of the samples: the continuous PSD folded about multiples of fs."""
    total = output_psd(params, f, order)
    for k in range(1, terms):
        total = total + output_psd(params, k * fs - f, order) + output_psd(params, k * fs + f,
                                                                            order)
    return total


@pytest.fixture(scope="module")
def motion():
    """8 h of stationary motion at 50 Hz: [U, U', U'']."""
    gen = GroundMotionFilter(MEDIUM, Envelope(), FS, np.random.default_rng(21))
    return gen.next_block(int(8 * 3600 * FS))


def test_psd_integrals_equal_lyapunov_variances():
    _, _, c = state_matrices(MEDIUM)
    var = np.diag(c @ stationary_covariance(MEDIUM) @ c.T)
    n = np.concatenate([[0.0], np.logspace(-5, 4, 400001)])
    for order in range(3):
        integral = scipy.integrate.trapezoid(output_psd(MEDIUM, n, order), n)
        assert integral == pytest.approx(var[order], rel=2e-3), order


def test_van_loan_noise_covariance_is_exact():
    gen = GroundMotionFilter(MEDIUM, Envelope(), FS, np.random.default_rng(0))
    p = stationary_covariance(MEDIUM)
    phi = gen.transition
    a, _, _ = state_matrices(MEDIUM)
    np.testing.assert_allclose(phi, scipy.linalg.expm(a / FS), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(gen.discrete_noise_covariance, p - phi @ p @ phi.T,
                               rtol=1e-8, atol=1e-12 * np.abs(p).max())


def test_variances_match_lyapunov(motion):
    _, _, c = state_matrices(MEDIUM)
    var = np.diag(c @ stationary_covariance(MEDIUM) @ c.T)
    duration = len(motion) / FS
    n = np.linspace(0, FS / 2, 200001)
    for order in range(3):
        sd = mean_square_sd(n, aliased(n, order, terms=3), duration)
        est = np.mean(motion[:, order] ** 2)
        assert abs(est - var[order]) < 4.5 * sd, (order, est, var[order], sd)


def test_psd_of_displacement_and_acceleration(motion):
    f, g, nu = welch(motion, FS, 4096)
    bins = bins_in_band(f, 0.03, 24.0)
    for order, name in ((0, "U"), (1, "U'"), (2, "U''")):
        assert_psd_matches(f, g[:, order], aliased(f, order), nu, bins, label=name)


def test_excitation_streams_uy_and_uz_with_their_target_spectra(params):
    """The configured scenario's own channels: Uy, Uz and their accelerations."""
    from building_vibration.excitation import Excitation
    sc = build_scenario(load_config(overrides=["excitation.wind=false",
                                               "excitation.earthquake=true"]), params)
    fs = 20.0
    exc = Excitation(replace(sc, rate=fs), np.random.default_rng(8))
    u = exc.next_block(int(6 * 3600 * fs))
    acc = exc.last_ground_acceleration
    f, g, nu = welch(np.column_stack([u[:, 0], u[:, 2], acc]), fs, 2048)
    bins = bins_in_band(f, 0.03, 9.0)
    for col, comp, order, name in ((0, sc.vertical, 0, "Uz"), (1, sc.horizontal, 0, "Uy"),
                                   (2, sc.vertical, 2, "Uz''"), (3, sc.horizontal, 2, "Uy''")):
        target = aliased(f, order, params=comp, fs=fs)
        assert_psd_matches(f, g[:, col], target, nu, bins, label=name)


def test_zero_mean_and_no_drift(motion):
    u = motion[:, 0]
    duration = len(u) / FS
    # Var(mean) = G(0) / (2 T) for a one-sided PSD per Hz.
    sd_mean = np.sqrt(output_psd(MEDIUM, [0.0], 0)[0] / (2 * duration))
    assert abs(u.mean()) < 4.5 * sd_mean
    quarters = np.array_split(u, 4)
    sd_q = np.sqrt(output_psd(MEDIUM, [0.0], 0)[0] / (2 * duration / 4))
    for q in quarters:
        assert abs(q.mean()) < 4.5 * sd_q
    var = [np.var(q) for q in quarters]
    assert max(var) / min(var) < 1.5  # no growing variance (a random walk would grow)


def test_enveloped_motion_returns_to_rest():
    env = Envelope(kind="jennings_housner_tsai", start=5.0, rise=2.0, plateau_end=12.0,
                   decay=0.3)
    gen = GroundMotionFilter(MEDIUM, env, 100.0, np.random.default_rng(2))
    x = gen.next_block(100 * 120)
    t = np.arange(len(x)) / 100.0
    assert np.all(x[t < 5.0] == 0.0)
    peak = np.abs(x[:, 0]).max()
    assert peak > 0
    after = t > env.end_of_shaking(1e-4) + 30.0  # + many filter time constants
    assert np.abs(x[after, 0]).max() < 1e-3 * peak
    assert np.abs(x[after, 1]).max() < 1e-3 * np.abs(x[:, 1]).max()


def _act(gen, action):
    """Silence (to rest), decay (silence: the motion dies out) or trigger a filter."""
    if action == "silence":
        gen.silence(at_rest=True)
    elif action == "decay":
        gen.silence()
    elif action == "trigger":
        gen.trigger()


def _reference_blocks(gen, sizes, actions):
    """next_block by the plain recursion (no shortcut), with silence/trigger between."""
    out = []
    for n, action in zip(sizes, actions):
        _act(gen, action)
        noise = gen._rng.standard_normal((n, 4)) @ gen._chol.T
        t_mid = (gen._k - gen._origin + np.arange(n) + 0.5) / gen.rate
        noise *= gen._gain * gen.envelope(t_mid)[:, None]
        states = np.empty((n, 4))
        x = gen._x
        for k in range(n):
            states[k] = x
            x = gen._phi @ x + noise[k]
        gen._x, gen._k = x, gen._k + n
        out.append(states @ gen._c.T)
    return np.concatenate(out)


def test_a_silent_filter_at_rest_gives_zeros_and_the_same_stream_after():
    env = Envelope(kind="jennings_housner_tsai", start=1.0, rise=2.0, plateau_end=6.0,
                   decay=0.3)
    sizes = [300, 700, 250, 1200, 900]
    actions = ["silence", None, "trigger", None, "decay"]
    fast, ref = (GroundMotionFilter(MEDIUM, env, 100.0, np.random.default_rng(4))
                 for _ in range(2))
    got = []
    for n, action in zip(sizes, actions):
        _act(fast, action)
        got.append(fast.next_block(n))
    assert np.array_equal(np.concatenate(got), _reference_blocks(ref, sizes, actions))
    assert not got[0].any() and not got[1].any() and np.abs(got[3]).max() > 0
    # silenced while moving: it decays (the recursion runs), not cut to zero
    assert got[4][0].any() and np.abs(got[4][-1]).max() < np.abs(got[4][0]).max()


def test_envelope_shapes():
    jht = Envelope(kind="jennings_housner_tsai", start=1.0, rise=2.0, plateau_end=10.0,
                   decay=0.5)
    np.testing.assert_allclose(jht([0.5, 2.0, 3.0, 8.0, 13.0]),
                               [0.0, 0.25, 1.0, 1.0, np.exp(-1.0)])
    sh = Envelope(kind="saragoni_hart", start=0.0, sh_b=2.0, sh_c=0.5)
    t = np.linspace(0, 40, 40001)
    e = sh(t)
    assert e.max() == pytest.approx(1.0, abs=1e-8)
    assert t[np.argmax(e)] == pytest.approx(4.0, abs=1e-3)  # peak at b / c


def test_pga_and_vertical_ratio_set_the_intensity(config, params):
    cfg = load_config(overrides=["excitation.earthquake=true", "ground_motion.pga=2.0",
                                 "ground_motion.peak_factor=4"])
    sc = build_scenario(cfg, params)
    h, v = sc.horizontal, sc.vertical
    _, _, c = state_matrices(h)
    sigma = np.sqrt(c[2] @ stationary_covariance(h) @ c[2])
    assert sigma == pytest.approx(2.0 / 4.0, rel=1e-10)
    assert v.s0 == pytest.approx(h.s0 * (2 / 3) ** 2)
    assert unit_acceleration_variance(h) * h.s0 == pytest.approx(0.25, rel=1e-10)
    kt = build_scenario(load_config(overrides=["excitation.earthquake=true",
                                               "ground_motion.model=kanai_tajimi"]), params)
    assert kt.horizontal.omega_f == pytest.approx(0.02 * kt.horizontal.omega_g)


@pytest.mark.parametrize("overrides, message", [
    (["ground_motion.envelope=jennings_housner_tsai", "ground_motion.rise=15",
      "ground_motion.plateau_end=10"], "envelope times out of order: rise = 15.0 s must be "
     "before plateau_end = 10.0 s"),
    (["ground_motion.start=-1"], "ground_motion.start = -1: must be >= 0 s"),
    (["ground_motion.envelope=gaussian"], "ground_motion.envelope = 'gaussian': one of "
     "stationary, jennings_housner_tsai, saragoni_hart"),
    (["ground_motion.model=boore"], "one of clough_penzien, kanai_tajimi"),
    (["ground_motion.omega_f=20"], "ground_motion.omega_f = 20.0 rad/s must be below "
     "omega_g = 10.0 rad/s"),
    (["ground_motion.pga=-1"], "ground_motion.pga = -1: must be > 0 m/s^2"),
    (["ground_motion.zeta_g=1.5"], "ground_motion.zeta_g = 1.5: must be in [0, 1)"),
    (["ground_motion.record=/nonexistent/quake.AT2"], "cannot read /nonexistent/quake.AT2"),
])
def test_bad_ground_motion_input_is_refused(params, overrides, message):
    with pytest.raises((ConfigError, ValueError)) as info:
        cfg = load_config(overrides=["excitation.earthquake=true", *overrides])
        build_scenario(cfg, params)
    assert message in str(info.value)
