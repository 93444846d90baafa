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
Modal analysis (paper §4.1-4.3): real modes of (K, M), modal damping, complex modes.

The paper decouples the equations with the undamped modes and keeps only the diagonal
of chi^T R chi.  R here is not proportional to M and K, so that is an approximation;
:attr:`ModalAnalysis.nonproportionality` measures what is dropped and the complex
modes of the full damped system show its effect on frequencies and damping.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypedDict

import numpy as np
from numpy.typing import NDArray

from building_vibration.linalg import assign, generalized_eigh
from building_vibration.structure import DOF_NAMES, StructuralModel

__all__ = ["ModalAnalysis", "ComplexModes", "ModalSummary", "modal_analysis", "complex_modes"]


@dataclass(frozen=True)
class ComplexModes:
    """
    Eigen-solution of the damped first-order system, one entry per mode.

    Attributes
    ----------
    eigenvalues : (6,) complex ndarray
        lambda_n with positive imaginary part (one of each conjugate pair) [1/s]; for an
        overdamped mode its slower real root.
    frequencies_hz : (6,) ndarray
        Undamped-equivalent natural frequencies |lambda_n| / 2 pi [Hz] (overdamped:
        sqrt(l1 l2) / 2 pi of its two real roots).
    damping_ratios : (6,) ndarray
        -Re(lambda_n) / |lambda_n| [-] (overdamped: -(l1 + l2) / (2 sqrt(l1 l2)) >= 1).
    shapes : (6, 6) complex ndarray
        Displacement part of each eigenvector (columns), scaled so the component of
        largest modulus is 1.
    overdamped : (6,) bool ndarray
        Modes whose two eigenvalues are real (no oscillation): heavily damped, physics,
        not an error.
    """

    eigenvalues: NDArray[np.complex128]
    frequencies_hz: NDArray[np.float64]
    damping_ratios: NDArray[np.float64]
    shapes: NDArray[np.complex128]
    overdamped: NDArray[np.bool_]


class ModalSummary(TypedDict):
    """
    A modal analysis as JSON: the ``modal`` topic's text and the CLI's ``model --json``.

    Frequencies [Hz], damping ratios [-], mode shapes (rows: DOFs in ``dof``, columns:
    modes; mass-normalised), the complex modes' frequencies and damping ratios, and
    the damping non-proportionality [-].
    """

    dof: list[str]
    frequencies_hz: list[float]
    damping_ratios: list[float]
    mode_shapes: list[list[float]]
    complex_frequencies_hz: list[float]
    complex_damping_ratios: list[float]
    complex_overdamped: list[bool]
    damping_nonproportionality: float


@dataclass(frozen=True)
class ModalAnalysis:
    """
    Real (classical) modal analysis of the model.

    Attributes
    ----------
    omegas : (6,) ndarray
        Undamped natural circular frequencies omega_n, ascending [rad/s].
    shapes : (6, 6) ndarray
        Mass-normalised mode shapes chi (columns): chi^T M chi = I.
    modal_damping : (6, 6) ndarray
        chi^T R chi [1/s]; its diagonal is 2 D_n omega_n.
    damping_ratios : (6,) ndarray
        D_n = (chi^T R chi)_nn / (2 omega_n) [-].
    complex : ComplexModes
        The damped system's complex modes, matched to the real ones.
    """

    omegas: NDArray[np.float64]
    shapes: NDArray[np.float64]
    modal_damping: NDArray[np.float64]
    damping_ratios: NDArray[np.float64]
    complex: ComplexModes

    @property
    def frequencies_hz(self) -> NDArray[np.float64]:
        """Undamped natural frequencies [Hz]."""
        return self.omegas / (2.0 * np.pi)

    @property
    def nonproportionality(self) -> float:
        """
        Size of the damping coupling the paper neglects [-].

        ||offdiag(chi^T R chi)||_F / ||diag(chi^T R chi)||_F: zero for proportional
        (classical) damping.
        """
        c = self.modal_damping
        diag = np.diag(np.diag(c))
        return float(np.linalg.norm(c - diag) / np.linalg.norm(diag))

    def summary(self) -> ModalSummary:
        """The one serialisation of a modal analysis (see :class:`ModalSummary`)."""
        return ModalSummary(
            dof=list(DOF_NAMES), frequencies_hz=self.frequencies_hz.tolist(),
            damping_ratios=self.damping_ratios.tolist(), mode_shapes=self.shapes.tolist(),
            complex_frequencies_hz=self.complex.frequencies_hz.tolist(),
            complex_damping_ratios=self.complex.damping_ratios.tolist(),
            complex_overdamped=self.complex.overdamped.tolist(),
            damping_nonproportionality=self.nonproportionality)


def complex_modes(model: StructuralModel, reference_shapes: NDArray[np.float64] | None = None
                  ) -> ComplexModes:
    """
    Complex modes of the damped system x' = A x.

    Parameters
    ----------
    model : StructuralModel
    reference_shapes : (6, 6) ndarray, optional
        Real mode shapes to order the complex modes by (modal assurance criterion);
        without it the modes are sorted by frequency.

    Returns
    -------
    ComplexModes
    """
    a, _ = model.state_space()
    lam_all, vec_all = np.linalg.eig(a)
    real = np.abs(lam_all.imag) <= 1e-9 * np.abs(lam_all).max()
    upper = np.nonzero(~real & (lam_all.imag > 0))[0]
    reals = np.nonzero(real)[0]
    if len(upper) + len(reals) // 2 != 6 or len(reals) % 2:
        raise ValueError(f"the state matrix has {len(upper)} oscillatory pairs and "
                         f"{len(reals)} real eigenvalues; expected 6 modes")
    by_frequency = reference_shapes is None
    ref: NDArray[np.float64] = (generalized_eigh(model.K, model.M)[1]
                                if reference_shapes is None else reference_shapes)

    def mac(rows: NDArray[np.intp], modes: list[int]) -> NDArray[np.float64]:
        shapes, r = vec_all[:6, rows], ref[:, modes]
        return np.abs(r.T @ shapes).T ** 2 / np.outer(np.sum(np.abs(shapes) ** 2, axis=0),
                                                      np.sum(r ** 2, axis=0))

    # Each oscillatory pair (one of each conjugate pair) takes a mode; the modes left
    # take the real eigenvalues two each - an overdamped mode (damping ratio >= 1) has
    # two real roots l1, l2 with l1 l2 = omega_n^2 and l1 + l2 = -2 zeta omega_n.  Both
    # by the modal assurance criterion against the real mode shapes.
    members: dict[int, list[int]] = {}
    rows, cols = assign(mac(upper, list(range(6))))
    for r, c in zip(rows, cols):
        members[int(c)] = [int(upper[r])]
    left = [m for m in range(6) if m not in members]
    if left:
        rows, cols = assign(mac(reals, left * 2))
        for r, c in zip(rows, cols):
            members.setdefault(left[c % len(left)], []).append(int(reals[r]))
    lam = np.zeros(6, dtype=complex)
    shapes = np.zeros((6, 6), dtype=complex)
    omega, zeta = np.zeros(6), np.zeros(6)
    overdamped = np.zeros(6, dtype=bool)
    for m, idx in members.items():
        if len(idx) == 1:
            lam[m], shapes[:, m] = lam_all[idx[0]], vec_all[:6, idx[0]]
            omega[m] = abs(lam[m])
            zeta[m] = -lam[m].real / omega[m]
        else:
            slow, fast = sorted(idx, key=lambda i: abs(lam_all[i]))
            l1, l2 = lam_all[slow].real, lam_all[fast].real
            lam[m], shapes[:, m], overdamped[m] = l1, vec_all[:6, slow], True
            omega[m] = np.sqrt(l1 * l2)
            zeta[m] = -(l1 + l2) / (2.0 * omega[m])
    if by_frequency:
        order = np.argsort(omega)
        lam, shapes, omega, zeta = lam[order], shapes[:, order], omega[order], zeta[order]
        overdamped = overdamped[order]
    peak = shapes[np.argmax(np.abs(shapes), axis=0), np.arange(6)]
    return ComplexModes(eigenvalues=lam, frequencies_hz=omega / (2 * np.pi),
                        damping_ratios=zeta, shapes=shapes / peak, overdamped=overdamped)


def _assign(score: NDArray[np.float64]) -> NDArray[np.intp]:
    """Column for each row maximising the total score (a permutation)."""
    rows, cols = assign(score)
    order = np.empty(score.shape[0], dtype=np.intp)
    order[rows] = cols
    return order


def modal_analysis(model: StructuralModel) -> ModalAnalysis:
    """
    Solve (K - omega^2 M) chi = 0 and project the damping (paper §4.1-4.3).

    Parameters
    ----------
    model : StructuralModel

    Returns
    -------
    ModalAnalysis
    """
    w2, chi = generalized_eigh(model.K, model.M)
    # A deterministic sign: the largest component of each shape is positive.
    signs = np.sign(chi[np.argmax(np.abs(chi), axis=0), np.arange(6)])
    chi = chi * signs
    omegas = np.sqrt(w2)
    c = chi.T @ model.R @ chi
    return ModalAnalysis(omegas=omegas, shapes=chi, modal_damping=c,
                         damping_ratios=np.diag(c) / (2.0 * omegas),
                         complex=complex_modes(model, chi))
