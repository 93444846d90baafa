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
Frequency response and response power spectral densities (paper §4.4-4.8).

Conventions: frequencies n in Hz, Omega = 2 pi n; one-sided PSDs per Hz, G(n), with
integral_0^inf G dn = variance; cross-spectra S_xy = E[X Y*], so q = H u gives
G_qq = H G_uu H^H.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from building_vibration.modal import ModalAnalysis
from building_vibration.structure import StructuralModel

__all__ = ["frf", "frf_modal", "response_psd", "mean_square", "frequency_grid"]


def frf(model: StructuralModel, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
    """
    Exact frequency response of the coupled system, H(Omega) = (K - Omega^2 M + i Omega R)^-1 B.

    Parameters
    ----------
    model : StructuralModel
    frequency_hz : (nf,) array_like
        Frequencies [Hz].

    Returns
    -------
    (nf, 6, 6) complex ndarray
        H[k, i, j]: response of DOF i to a unit harmonic input j at frequency k.
    """
    omega = 2.0 * np.pi * np.asarray(frequency_hz, dtype=float)
    dyn = (model.K[None] - omega[:, None, None] ** 2 * model.M[None]
           + 1j * omega[:, None, None] * model.R[None])
    return np.linalg.solve(dyn, np.broadcast_to(model.B.astype(complex), dyn.shape))


def frf_modal(model: StructuralModel, modal: ModalAnalysis, frequency_hz: ArrayLike,
              modes: ArrayLike | None = None) -> NDArray[np.complex128]:
    """
    The paper's modal-decoupled frequency response (eqs. 56-62).

    Each mode n responds as 1 / (omega_n^2 - Omega^2 + 2 i D_n omega_n Omega) to the modal
    force chi_n^T B u; the off-diagonal modal damping is dropped.  Cross-modal terms
    are kept when the PSD is formed (``response_psd``), so the only approximation is
    the neglected damping coupling.

    Parameters
    ----------
    model : StructuralModel
    modal : ModalAnalysis
    frequency_hz : (nf,) array_like
        Frequencies [Hz].
    modes : array_like of int, optional
        Indices of the modes to superpose (all six by default).

    Returns
    -------
    (nf, 6, 6) complex ndarray
    """
    omega = 2.0 * np.pi * np.asarray(frequency_hz, dtype=float)
    sel = np.arange(6) if modes is None else np.asarray(modes, dtype=int)
    chi = modal.shapes[:, sel]
    wn, dn = modal.omegas[sel], modal.damping_ratios[sel]
    h = 1.0 / (wn[None] ** 2 - omega[:, None] ** 2 + 2j * dn[None] * wn[None] * omega[:, None])
    return np.einsum("im,km,mj->kij", chi, h, chi.T @ model.B)


def response_psd(h: NDArray[np.complex128], g_uu: NDArray[np.complex128]
                 ) -> NDArray[np.complex128]:
    """
    Response cross-spectral matrix G_qq = H G_uu H^H at each frequency.

    Parameters
    ----------
    h : (nf, p, m) complex ndarray
        Frequency response from m inputs to p outputs.
    g_uu : (nf, m, m) complex ndarray
        One-sided input cross-spectral matrix per Hz.

    Returns
    -------
    (nf, p, p) complex ndarray
    """
    return h @ g_uu @ np.conj(np.swapaxes(h, 1, 2))


def mean_square(frequency_hz: ArrayLike, psd: ArrayLike) -> NDArray[np.float64]:
    """
    Mean square by integration of a one-sided PSD over frequency (paper eq. 63).

    Parameters
    ----------
    frequency_hz : (nf,) array_like
        Increasing frequencies [Hz].
    psd : (nf, ...) array_like
        One-sided PSD per Hz; the integral runs over the first axis.
    """
    return np.trapezoid(np.real(psd), np.asarray(frequency_hz, float), axis=0)


def frequency_grid(modal: ModalAnalysis, *, f_min: float = 1e-3, f_max: float = 50.0,
                   points_per_decade: int = 400, points_per_peak: int = 400
                   ) -> NDArray[np.float64]:
    """
    A frequency grid fine enough to integrate lightly damped resonances [Hz].

    Zero, then a log-spaced grid from ``f_min`` to ``f_max`` merged with dense, linearly
    spaced points within +/- 20 half-power bandwidths of each natural frequency.
    """
    if not 0 < f_min < f_max:
        raise ValueError(f"frequency grid needs 0 < f_min < f_max, got {f_min}, {f_max}")
    decades = np.log10(f_max / f_min)
    parts = [np.logspace(np.log10(f_min), np.log10(f_max),
                         max(int(points_per_decade * decades), 2))]
    for f, zeta in zip(modal.frequencies_hz, modal.damping_ratios):
        half = 20.0 * max(zeta, 1e-4) * f
        lo, hi = max(f - half, f_min), min(f + half, f_max)
        if lo < hi:
            parts.append(np.linspace(lo, hi, points_per_peak))
    return np.unique(np.concatenate([[0.0], *parts]))
