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

"""The exact-discretisation integrator against independent solutions."""

import numpy as np
import pytest
import scipy.integrate

from building_vibration.integrate import Stepper, discretise, simulate
from building_vibration.spectra import frf

SCALE = np.array([1e-2, 1e-3, 1e-2, 1e-3, 1e7, 1e9])  # [m, m/s, m, m/s, N, N m]


def smooth_input(t, rng):
    u = np.zeros((len(t), 6))
    for j in range(6):
        for _ in range(4):
            f, ph = rng.uniform(0.05, 3.0), rng.uniform(0, 2 * np.pi)
            u[:, j] += SCALE[j] * np.sin(2 * np.pi * f * t + ph)
    return u


def test_stepper_and_block_agree(model, rng):
    disc = discretise(model, 0.005)
    u = smooth_input(np.arange(20000) * 0.005, rng)  # longer than one block chunk
    x0 = rng.normal(size=12) * 1e-3
    block = simulate(disc, u, x0)
    stepper = Stepper(disc, x0)
    stream = np.array([stepper.step(uk) for uk in u])
    scale = np.abs(block).max(axis=0)
    np.testing.assert_allclose(stream / scale, block / scale, rtol=0, atol=1e-9)
    np.testing.assert_allclose(stepper.state, block[-1, :12], rtol=1e-9, atol=1e-15)
    stepper.reset(x0)
    np.testing.assert_allclose(stepper.step(u[0]), block[0], rtol=1e-12, atol=1e-18)


def test_against_solve_ivp_on_interpolated_input(model, rng):
    """First-order hold is exact for the linear interpolant of the samples."""
    dt, n = 0.02, 300
    t = np.arange(n) * dt
    u = smooth_input(t, rng)
    x0 = np.zeros(12)
    ours = simulate(discretise(model, dt), u, x0)
    ref = np.empty((n, 12))
    ref[0] = x0
    for k in range(n - 1):
        slope = (u[k + 1] - u[k]) / dt

        def rhs(tt, x, k=k, slope=slope):
            return model.dynamics(tt, x, u[k] + slope * (tt - t[k]))

        sol = scipy.integrate.solve_ivp(rhs, (t[k], t[k + 1]), ref[k], method="DOP853",
                                        rtol=1e-12, atol=1e-18)
        ref[k + 1] = sol.y[:, -1]
    scale = np.abs(ref).max(axis=0)
    np.testing.assert_allclose(ours[:, :12] / scale, ref / scale, rtol=0, atol=1e-8)
    acc = np.array([model.dynamics(0, ref[k], u[k])[6:] for k in range(n)])
    scale = np.abs(acc).max(axis=0)
    np.testing.assert_allclose(ours[:, 12:] / scale, acc / scale, rtol=0, atol=1e-8)


@pytest.mark.parametrize("mode", [0, 2, 5])
def test_free_decay_of_a_complex_mode_is_exact(model, modal, mode):
    a, _ = model.state_space()
    lam, vec = np.linalg.eig(a)
    target = modal.complex.eigenvalues[mode]
    j = np.argmin(np.abs(lam - target))
    v = vec[:, j] / vec[np.argmax(np.abs(vec[:6, j])), j] * 1e-3
    dt = 0.01
    t = np.arange(3000) * dt
    out = simulate(discretise(model, dt), np.zeros((len(t), 6)), v.real)
    exact = np.real(v[None, :] * np.exp(lam[j] * t)[:, None])
    np.testing.assert_allclose(out[:, :12], exact, rtol=0, atol=1e-10 * np.abs(v).max())


def test_unconditionally_stable_for_a_huge_step(model):
    x0 = np.zeros(12)
    x0[4] = 0.1
    out = simulate(discretise(model, 10.0), np.zeros((200, 6)), x0)
    assert np.all(np.isfinite(out))
    assert np.abs(out[-1, :6]).max() < 1e-6 * 0.1


@pytest.mark.parametrize("freq", [0.1, 0.2863, 1.0, 2.5])
@pytest.mark.parametrize("channel", ["wind", "ground"])
def test_sinusoid_steady_state_matches_frf(model, freq, channel):
    dt, duration = 0.002, 400.0
    t = np.arange(int(duration / dt)) * dt
    w = 2 * np.pi * freq
    phasor = np.zeros(6, dtype=complex)
    if channel == "wind":
        phasor[4] = 1e7
    else:
        phasor[2], phasor[3] = 1e-2, 1e-2 * 1j * w  # Uy and its velocity
    u = np.imag(phasor[None, :] * np.exp(1j * w * t)[:, None])
    out = simulate(discretise(model, dt), u)
    q_hat = frf(model, [freq])[0] @ phasor
    expected = np.imag(q_hat[None, :] * np.exp(1j * w * t)[:, None])
    tail = t > duration - 20
    amp = np.abs(q_hat)
    np.testing.assert_allclose(out[tail, :6], expected[tail], rtol=0, atol=5e-4 * amp.max())
    for i in (1, 4, 5):  # the responding DOF, each to its own amplitude
        err = np.abs(out[tail, i] - expected[tail, i]).max()
        assert err < 1e-3 * amp[i]


def test_bad_step_and_shapes_are_refused(model):
    with pytest.raises(ValueError, match="positive finite number of seconds"):
        discretise(model, 0.0)
    with pytest.raises(ValueError, match=r"shape \(N, 6\)"):
        simulate(discretise(model, 0.01), np.zeros((10, 5)))


@pytest.mark.parametrize("n", [1, 2, 7, 8192, 10001])
def test_the_prefix_scan_is_the_first_order_recursion(n):
    """The block route's modal recursion equals scipy.signal.lfilter to rounding."""
    import scipy.signal

    from building_vibration.integrate import _first_order_scan
    rng = np.random.default_rng(n)
    lam = np.exp(-rng.uniform(1e-4, 2.0, 6) + 1j * rng.uniform(0, np.pi, 6))
    forcing = rng.normal(size=(6, n)) + 1j * rng.normal(size=(6, n))
    eta0 = rng.normal(size=6) + 1j * rng.normal(size=6)
    got = _first_order_scan(lam, eta0, forcing)
    for j in range(6):
        ref, _ = scipy.signal.lfilter([0.0, 1.0], [1.0, -lam[j]], forcing[j], zi=[eta0[j]])
        np.testing.assert_allclose(got[j], ref, rtol=0, atol=1e-13 * np.abs(ref).max())
