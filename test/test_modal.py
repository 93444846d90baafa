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

"""Modal analysis: orthogonality, modal damping, complex modes."""

import numpy as np
import pytest

from building_vibration.modal import modal_analysis
from building_vibration.structure import StructuralModel


def test_modes_are_mass_and_stiffness_orthogonal(model, modal):
    chi = modal.shapes
    np.testing.assert_allclose(chi.T @ model.M @ chi, np.eye(6), atol=1e-10)
    np.testing.assert_allclose(chi.T @ model.K @ chi, np.diag(modal.omegas ** 2),
                               rtol=1e-10, atol=1e-8 * modal.omegas.max() ** 2)
    for n in range(6):
        residual = (model.K - modal.omegas[n] ** 2 * model.M) @ chi[:, n]
        assert np.linalg.norm(residual) < 1e-8 * np.linalg.norm(model.K @ chi[:, n])
    assert np.all(np.diff(modal.omegas) > 0)


def test_modal_damping_is_the_diagonal_of_the_projection(model, modal):
    c = modal.shapes.T @ model.R @ modal.shapes
    np.testing.assert_allclose(2 * modal.damping_ratios * modal.omegas, np.diag(c), rtol=1e-12)
    assert modal.nonproportionality > 0.01  # the reference soil damping is not classical


def test_fundamental_is_the_tower_sway(modal):
    shape = modal.shapes[:, 0]
    assert np.argmax(np.abs(shape[[0, 1, 3, 4]])) == 3  # y2 dominates the translations
    assert 0.2 < modal.frequencies_hz[0] < 0.3  # the 0.3 Hz fixed-base sway, softened by soil


def test_proportional_damping_gives_exact_complex_modes(model):
    alpha, beta = 0.05, 0.002
    prop = StructuralModel(M=model.M, R=alpha * model.M + beta * model.K, K=model.K, B=model.B)
    modal = modal_analysis(prop)
    assert modal.nonproportionality < 1e-10
    expected = alpha / (2 * modal.omegas) + beta * modal.omegas / 2
    np.testing.assert_allclose(modal.damping_ratios, expected, rtol=1e-10)
    np.testing.assert_allclose(modal.complex.damping_ratios, expected, rtol=1e-8)
    np.testing.assert_allclose(modal.complex.frequencies_hz, modal.frequencies_hz, rtol=1e-8)
    for n in range(6):
        real = modal.shapes[:, n] / modal.shapes[np.argmax(np.abs(modal.shapes[:, n])), n]
        np.testing.assert_allclose(modal.complex.shapes[:, n], real, atol=1e-7)


def test_complex_modes_are_eigenvalues_of_the_state_matrix(model, modal):
    a, _ = model.state_space()
    for lam in modal.complex.eigenvalues:
        smallest = np.min(np.linalg.svd(a - lam * np.eye(12), compute_uv=False))
        assert smallest < 1e-8 * np.abs(a).max()
    # The paper's diagonal approximation is close for the lightly damped fundamental.
    assert modal.complex.frequencies_hz[0] == pytest.approx(modal.frequencies_hz[0], rel=1e-3)
    assert modal.complex.damping_ratios[0] == pytest.approx(modal.damping_ratios[0], rel=1e-2)


@pytest.mark.parametrize("override", ["building.c=800", "connection.sway_damping_ratio=0.2",
                                      "building.b=1"])
def test_overdamped_modes_are_physics_reported_from_their_real_eigenvalue_pairs(override):
    from building_vibration.config import load_config
    from building_vibration.integrate import discretise, simulate
    from building_vibration.parameters import resolve
    from building_vibration.structure import assemble
    model = assemble(resolve(load_config(None, [override])))
    result = modal_analysis(model)
    modes = result.complex
    assert modes.overdamped.any()  # these plausible buildings have one
    eig = np.linalg.eigvals(model.state_space()[0])
    used = []
    for m in range(6):
        w, z = 2 * np.pi * modes.frequencies_hz[m], modes.damping_ratios[m]
        if modes.overdamped[m]:
            # the two real roots of s^2 + 2 z w s + w^2 are eigenvalues of the system
            roots = np.roots([1.0, 2 * z * w, w * w])
            assert z >= 1.0 and np.all(np.abs(roots.imag) < 1e-6 * w)
        else:
            roots = np.array([complex(-z * w, w * np.sqrt(1 - z * z))])
            roots = np.concatenate([roots, roots.conj()])
        for r in roots:
            k = int(np.argmin(np.abs(eig - r)))
            assert abs(eig[k] - r) <= 1e-6 * abs(r), (m, r, eig[k])
            used.append(k)
    assert sorted(used) == list(range(12))  # every eigenvalue is one mode's, once
    summary = result.summary()
    assert summary["complex_overdamped"] == modes.overdamped.tolist()
    y = simulate(discretise(model, 0.01), np.tile([0, 0, 0, 0, 1e5, 1e7], (500, 1)))
    assert np.all(np.isfinite(y)) and np.abs(y[:, 4]).max() > 0  # and the model runs
