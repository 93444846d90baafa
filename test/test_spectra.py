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

"""Frequency response and response PSDs against answers known in closed form."""

import numpy as np
import pytest
import scipy.linalg

from building_vibration.modal import modal_analysis
from building_vibration.spectra import frequency_grid, frf, frf_modal, mean_square, response_psd
from building_vibration.structure import StructuralModel

W = 4  # input index of the wind force


def white_input(nf, index, level):
    g = np.zeros((nf, 6, 6), dtype=complex)
    g[:, index, index] = level
    return g


def test_static_limit_is_the_stiffness_solution(model):
    np.testing.assert_allclose(frf(model, [0.0])[0].real, np.linalg.solve(model.K, model.B),
                               rtol=1e-12, atol=1e-20)


def test_frf_solves_the_dynamic_equation(model, rng):
    f = rng.uniform(0.01, 10, size=5)
    h = frf(model, f)
    for k, fk in enumerate(f):
        w = 2 * np.pi * fk
        lhs = (model.K - w ** 2 * model.M + 1j * w * model.R) @ h[k]
        np.testing.assert_allclose(lhs, model.B, rtol=0, atol=1e-12 * np.abs(model.B).max())


def test_modal_route_is_exact_for_proportional_damping(model):
    prop = StructuralModel(M=model.M, R=0.1 * model.M + 0.004 * model.K, K=model.K, B=model.B)
    f = np.linspace(0, 6, 301)
    np.testing.assert_allclose(frf_modal(prop, modal_analysis(prop), f), frf(prop, f),
                               rtol=1e-9, atol=1e-9 * np.abs(frf(prop, f)).max())


def test_white_noise_response_variance_matches_lyapunov(model, modal):
    """Mean square by eq. 63 against the exact stationary covariance (independent route)."""
    g0 = 1e12  # one-sided white force PSD on W [N^2/Hz]
    f = frequency_grid(modal, f_max=200.0)
    g_qq = response_psd(frf(model, f), white_input(len(f), W, g0))
    ms = mean_square(f, np.einsum("kii->ki", g_qq))
    a, bc = model.state_space()
    # E[w(t) w(t+tau)] = q delta(tau) has one-sided PSD 2 q, so q = g0 / 2.
    p = scipy.linalg.solve_continuous_lyapunov(a, -(g0 / 2) * np.outer(bc[:, W], bc[:, W]))
    exact = np.diag(p)[:6]
    responding = exact > 1e-12 * exact.max()  # W does not move z1, z2 (vertical)
    assert responding.sum() == 4
    np.testing.assert_allclose(ms[responding], exact[responding], rtol=2e-3)
    assert np.all(np.abs(ms[~responding]) < 1e-12 * exact.max())


def test_white_noise_into_a_single_mode(model, modal):
    """sigma^2 = G_F / (8 zeta omega^3) for one mode under white modal force."""
    g0 = 1e12
    f = frequency_grid(modal, f_max=200.0)
    n = 0
    h = frf_modal(model, modal, f, modes=[n])
    ms = mean_square(f, np.einsum("kii->ki", response_psd(h, white_input(len(f), W, g0))))
    chi = modal.shapes[:, n]
    modal_force_psd = g0 * chi[4] ** 2
    w, z = modal.omegas[n], modal.damping_ratios[n]
    np.testing.assert_allclose(ms, chi ** 2 * modal_force_psd / (8 * z * w ** 3), rtol=1e-3)


def test_modal_approximation_is_close_for_the_fundamental(model, modal):
    f = frequency_grid(modal, f_max=50.0)
    g = white_input(len(f), W, 1e12)
    exact = mean_square(f, np.einsum("kii->ki", response_psd(frf(model, f), g)))
    approx = mean_square(f, np.einsum("kii->ki", response_psd(frf_modal(model, modal, f), g)))
    assert approx[4] == pytest.approx(exact[4], rel=0.05)  # y2, dominated by mode 1


def test_frequency_grid_refuses_bad_bounds(modal):
    with pytest.raises(ValueError, match="0 < f_min < f_max"):
        frequency_grid(modal, f_min=1.0, f_max=0.5)
