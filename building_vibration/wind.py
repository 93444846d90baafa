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

r"""
Turbulent wind over the tower's height and the wind force and moment (paper §2.2.1).

The along-wind turbulence U'(z_i, t) at N heights is a stationary Gaussian field with
the one-sided cross-spectral matrix

.. math:: G_{ij}(n) = \sqrt{G_U(z_i, n) G_U(z_j, n)}\; \mathrm{coh}(z_i, z_j, n),
    \qquad \mathrm{coh} = \exp(-C_z n |z_i - z_j| / U_m)

(Davenport 1961 coherence, U_m the mean of the two mean speeds).  Turbulence spectra:
Davenport (1961, height-independent, the paper's assumption 12) and Kaimal (1972).

Generation: FIR factorisation streamed by overlap-save (docs/excitation.md).  The
matrix factor is split as H(n) = D(n) L(n) with D = diag(sqrt(G_U(z_i, n))) and
L = Coh^{1/2} (symmetric square root).  Unit white noise streams pass first through L
(short kernels: the coherence only matters below a few Hz, so L - I is stored for the
low bins only) and then through D (long kernels, one per height, or one shared kernel
for the height-independent Davenport spectrum).  Each stage is an exact linear
convolution of continuous white noise with a fixed causal kernel, so blocks join
without a seam and the output never repeats; the only error is kernel truncation
(kernels much longer than the turbulence time scales).  This keeps memory at
O(N^2 x low bins + N x kernel length) where a direct N x N FIR of the long kernels
would need gigabytes at 1 kHz.  Spectral representation (SRM) was not used because a
period over an hour at 1 kHz and N = 50 would hold ~10^8 samples, and cross-fading
blocks would not be exact.

Forces: with heights z_i at the centres of N equal strips of the face and weights
w_i = C_p rho U(z_i) a dz, W(t) = sum_i w_i U'(z_i, t) and
M_W(t) = sum_i w_i (z_i - c/2) U'(z_i, t) (about s2), the midpoint quadrature of the
paper's integrals; their exact spectra follow from the same weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft
from numpy.typing import ArrayLike, NDArray

from building_vibration.fields import (
    Field,
    Section,
    at_least_two,
    bounded,
    choice,
    flag,
    optional,
    positive,
)
from building_vibration.fir import FFT_WORKERS, OverlapSave, causal_kernel, kernel_length

__all__ = ["WindParameters", "WindField", "WindLoad", "turbulence_psd", "coherence",
           "cross_spectral_matrix", "force_weights", "force_spectra", "admittances", "psd_at",
           "SPECTRA", "WIND_FIELDS", "WindSection"]

SPECTRA = ("davenport", "kaimal")
_COHERENCE_NEGLIGIBLE = 1e-7  # coherence below this is treated as zero (L = I there)

#: the ``wind`` section of a configuration: the keys of :class:`WindParameters`, with
#: their defaults (their only home), units and ranges
WIND_FIELDS: dict[str, Field] = {
    "mean_speed": optional("velocity", "mean wind speed U(H) at the top, H = c",
                           default=30.0),
    "alpha": optional("dimensionless", "power-law profile exponent (0.16 open "
                      "country, 0.28 suburbs, 0.40 city centre)", positive, 0.16),
    "spectrum": choice("turbulence spectrum: davenport (height-independent, paper "
                       "assumption 12) or kaimal", SPECTRA, "davenport"),
    "surface_drag": optional("dimensionless", "Davenport surface drag coefficient "
                             "kappa (0.005 open country, 0.015-0.02 suburbs)",
                             positive, 0.005),
    "roughness_length": optional("length", "terrain roughness length z0 (Kaimal "
                                 "friction velocity)", default=0.05),
    "coherence_decay": optional("dimensionless", "Davenport coherence decay C_z",
                                positive, 10.0),
    "heights": Field("integer", "number N of heights (strips) of the wind field",
                     at_least_two, required=False, default=20),
    "air_density": optional("density", "air density rho", default=1.25),
    "pressure_coefficient": optional("dimensionless", "average load factor C_p of "
                                     "the building (paper assumption 11)",
                                     positive, 1.3),
    "include_mean": flag("add the static mean wind load to W and M_W", False),
    "include_quadratic": flag("add the quadratic turbulence term C_p rho/2 U'^2",
                              False),
    "spectrum_kernel_duration": optional("time", "length of the turbulence-spectrum "
                                         "FIR kernels", default=600.0),
    "coherence_kernel_duration": optional("time", "length of the coherence FIR "
                                          "kernels", default=120.0),
    "load_kernel_duration": optional("time", "length of the FIR kernel of the direct "
                                     "W, M_W generator (its spectra are within 0.13 % "
                                     "of the converged ones from 0.01 Hz up at 1200 s, "
                                     "0.21 % from 0.003 Hz at 3600 s)", default=1200.0),
}
# physically sensible (least, greatest) SI values of the wind keys
WIND_FIELDS = bounded(WIND_FIELDS, {
    "mean_speed": (0.1, 100.0), "alpha": (0.01, 1.0), "surface_drag": (0.0001, 0.1),
    "roughness_length": (1e-05, 10.0), "coherence_decay": (0.1, 100.0),
    "heights": (None, 200), "air_density": (0.5, 2.0), "pressure_coefficient": (0.1, 5.0),
    "spectrum_kernel_duration": (1.0, 3600.0), "coherence_kernel_duration": (1.0, 3600.0),
    "load_kernel_duration": (10.0, 3600.0),
})


@dataclass(frozen=True)
class WindSection(Section):
    """The validated ``wind`` section (SI; keys and meanings: ``WIND_FIELDS``)."""

    mean_speed: float
    alpha: float
    spectrum: str
    surface_drag: float
    roughness_length: float
    coherence_decay: float
    heights: int
    air_density: float
    pressure_coefficient: float
    include_mean: bool
    include_quadratic: bool
    spectrum_kernel_duration: float
    coherence_kernel_duration: float
    load_kernel_duration: float


@dataclass(frozen=True)
class WindParameters:
    """
    Wind field and load parameters [SI].

    Attributes
    ----------
    mean_speed : float
        Mean wind speed at the top, U(H), H = c [m/s].
    alpha : float
        Power-law profile exponent [-].
    spectrum : str
        "davenport" or "kaimal".
    surface_drag : float
        Davenport's surface drag coefficient kappa (referred to U10) [-].
    roughness_length : float
        z0 for Kaimal's friction velocity u* = 0.4 U(H) / ln(H / z0) [m].
    coherence_decay : float
        Davenport coherence decay C_z [-].
    heights : int
        Number N of heights (strips) over the face.
    air_density : float
        rho [kg/m^3].
    pressure_coefficient : float
        C_p, the building's average load factor (paper assumption 11) [-].
    width : float
        Windward width a [m].
    height : float
        Tower height c = H [m].
    include_mean : bool
        Add the static mean load to W and M_W.
    include_quadratic : bool
        Add the quadratic term C_p rho / 2 U'^2 (dropped by the paper).
    spectrum_kernel_duration, coherence_kernel_duration : float
        FIR kernel lengths of the field's two stages [s].
    load_kernel_duration : float
        FIR kernel length of the direct W, M_W generator [s]
        (:class:`~building_vibration.wind_loads.DirectWindLoad`).
    """

    mean_speed: float
    alpha: float
    spectrum: str
    surface_drag: float
    roughness_length: float
    coherence_decay: float
    heights: int
    air_density: float
    pressure_coefficient: float
    width: float
    height: float
    include_mean: bool = WIND_FIELDS["include_mean"].default
    include_quadratic: bool = WIND_FIELDS["include_quadratic"].default
    spectrum_kernel_duration: float = WIND_FIELDS["spectrum_kernel_duration"].default
    coherence_kernel_duration: float = WIND_FIELDS["coherence_kernel_duration"].default
    load_kernel_duration: float = WIND_FIELDS["load_kernel_duration"].default

    @property
    def z(self) -> NDArray[np.float64]:
        """Heights of the strip centres [m]."""
        return (np.arange(self.heights) + 0.5) * self.height / self.heights

    @property
    def strip(self) -> float:
        """Strip height dz [m]."""
        return self.height / self.heights

    def mean_profile(self, z: ArrayLike) -> NDArray[np.float64]:
        """U(z) = (z / H)^alpha U(H) [m/s]."""
        return (np.asarray(z, float) / self.height) ** self.alpha * self.mean_speed


def turbulence_psd(p: WindParameters, z: ArrayLike, n: ArrayLike) -> NDArray[np.float64]:
    """
    One-sided PSD of U' per Hz at heights z and frequencies n [m^2/s^2/Hz].

    Returns an array of shape (len(n), len(z)).

    Davenport (1961): n G / (kappa U10^2) = 4 x^2 / (1 + x^2)^(4/3), x = 1200 n / U10,
    U10 = U(10 m) of the profile.  Kaimal (1972): n G / u*^2 = 105 f / (1 + 33 f)^(5/3),
    f = n z / U(z), u* = 0.4 U(H) / ln(H / z0).
    """
    z = np.atleast_1d(np.asarray(z, float))
    n = np.atleast_1d(np.asarray(n, float))
    return psd_at(p, z[None, :], n[:, None])


def psd_at(p: WindParameters, z: ArrayLike, n: ArrayLike) -> NDArray[np.float64]:
    """The PSD of U' (:func:`turbulence_psd`) at heights z and frequencies n broadcast."""
    z, n = np.asarray(z, float), np.asarray(n, float)
    shape = np.broadcast_shapes(z.shape, n.shape)
    if p.spectrum == "davenport":
        u10 = float(p.mean_profile(10.0))
        x = 1200.0 * n / u10
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.where(n > 0, 4.0 * p.surface_drag * u10 ** 2 * x ** 2
                         / (n * (1.0 + x ** 2) ** (4.0 / 3.0)), 0.0)
        return np.broadcast_to(g, shape).copy()
    ustar = 0.4 * p.mean_speed / math.log(p.height / p.roughness_length)
    uz = p.mean_profile(z)
    f = n * z / uz
    return np.broadcast_to(105.0 * ustar ** 2 * (z / uz) / (1.0 + 33.0 * f) ** (5.0 / 3.0),
                           shape).copy()


def coherence(p: WindParameters, z: ArrayLike, n: ArrayLike) -> NDArray[np.float64]:
    """Davenport coherence exp(-C_z n |dz| / U_m), shape (len(n), len(z), len(z))."""
    z = np.atleast_1d(np.asarray(z, float))
    n = np.atleast_1d(np.asarray(n, float))
    u = p.mean_profile(z)
    um = 0.5 * (u[:, None] + u[None, :])
    dz = np.abs(z[:, None] - z[None, :])
    return np.exp(-p.coherence_decay * n[:, None, None] * (dz / um)[None])


def cross_spectral_matrix(p: WindParameters, n: ArrayLike, z: ArrayLike | None = None
                          ) -> NDArray[np.float64]:
    """Target one-sided cross-spectral matrix G_ij(n) of U', shape (len(n), N, N)."""
    z = p.z if z is None else np.asarray(z, float)
    g = turbulence_psd(p, z, n)
    return np.sqrt(g[:, :, None] * g[:, None, :]) * coherence(p, z, n)


def force_weights(p: WindParameters) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    Quadrature weights of W and M_W on the field [N s/m, N s].

    Returns (w_W, w_M) with W = w_W . U' and M_W = w_M . U'.
    """
    w = p.pressure_coefficient * p.air_density * p.mean_profile(p.z) * p.width * p.strip
    return w, w * (p.z - 0.5 * p.height)


def force_spectra(p: WindParameters, n: ArrayLike) -> NDArray[np.float64]:
    """
    Exact one-sided spectra of [W, M_W] for the field, shape (len(n), 2, 2).

    G_WW = w^T G w, G_MM = w_M^T G w_M, G_WM = w^T G w_M (real: the coherence is real).
    """
    w_w, w_m = force_weights(p)
    weights = np.stack([w_w, w_m])
    return np.einsum("ai,kij,bj->kab", weights, cross_spectral_matrix(p, n), weights)


def admittances(p: WindParameters, n: ArrayLike) -> NDArray[np.float64]:
    r"""
    The paper's aerodynamic admittances X11, X12, X21, X22 (eqs. 53-55), by quadrature.

    .. math:: X_{ab}(n) = \frac{1}{c^2} \int_0^c \int_0^c (z_1/H)^\alpha (z_2/H)^\alpha
        \mathrm{coh}(z_1, z_2, n)\, g_a(z_1) g_b(z_2)\, dz_1 dz_2

    with g_1 = 1 and g_2 = (z - c/2) / c, so that for a height-independent spectrum
    G_WW = (C_p rho a U(H) c)^2 G_U X11, G_WM = (C_p rho a U(H) c)^2 c G_U X12 and
    G_MM = (C_p rho a U(H) c)^2 c^2 G_U X22.  Returns shape (len(n), 2, 2).
    """
    z = p.z
    shape = (z / p.height) ** p.alpha * p.strip / p.height
    g = np.stack([shape, shape * (z - 0.5 * p.height) / p.height])
    return np.einsum("ai,kij,bj->kab", g, coherence(p, z, n), g)


class WindField:
    """
    Continuous stream of the turbulent field U'(z_i, t) at the N heights [m/s].

    Parameters
    ----------
    params : WindParameters
    rate : float
        Sample rate [Hz].
    rng : numpy.random.Generator
        The only source of randomness; the same seed gives the same samples whatever
        block sizes are drawn.

    Notes
    -----
    The white-noise history of both filter stages is drawn at construction, so the
    field is stationary from the first sample.
    """

    def __init__(self, params: WindParameters, rate: float, rng: np.random.Generator) -> None:
        # the rate is checked where it enters (configuration, CLI, node, Excitation)
        self.params, self.rate, self._rng = params, float(rate), rng
        n_h = params.heights
        self._k1 = kernel_length(params.coherence_kernel_duration, rate)
        self._k2 = max(kernel_length(params.spectrum_kernel_duration, rate), self._k1)
        self._stage1 = self._coherence_stage()
        self._stage2 = self._spectrum_stage()
        self._buffer = np.zeros((0, n_h))

    # -- construction ---------------------------------------------------------------
    def _coherence_stage(self) -> OverlapSave:
        p, k1, n_h = self.params, self._k1, self.params.heights
        f = np.fft.rfftfreq(k1, 1.0 / self.rate)
        u = p.mean_profile(p.z)
        dz_min = p.strip
        # Beyond f_cut every coherence (nearest neighbours included) is negligible.
        f_cut = -math.log(_COHERENCE_NEGLIGIBLE) * u.max() / (p.coherence_decay * dz_min)
        n_low = int(min(np.searchsorted(f, f_cut) + 1, len(f)))
        coh = coherence(p, p.z, f[:n_low])
        lam, vec = np.linalg.eigh(coh)
        # Coh is positive semi-definite; rounding can leave eigenvalues of -1e-16.
        delta = np.einsum("kij,kj,klj->kil", vec, np.sqrt(np.clip(lam, 0.0, None)), vec)
        delta -= np.eye(n_h)
        # Keep the bins where L - I is not negligible (a margin beyond f_cut for taper
        # leakage); above them the stage is a pure delay.  Built one row at a time so
        # that only (bins kept x N x N) is ever held.
        keep = int(min(2 * n_low + 64, k1 + 1))
        low = np.empty((keep, n_h, n_h), dtype=complex)
        for i in range(n_h):
            kernel = causal_kernel(delta[:, i, :], k1)  # zero-padded above n_low
            low[:, i, :] = scipy.fft.rfft(kernel, n=2 * k1, axis=0,
                                          workers=FFT_WORKERS.value)[:keep]
        delay = np.exp(-2j * np.pi * np.arange(k1 + 1) * (k1 // 2) / (2 * k1))[:, None]

        def apply(x: NDArray[np.complex128], _: slice) -> NDArray[np.complex128]:
            y = x * delay
            y[:keep] += np.einsum("kij,kj->ki", low, x[:keep])
            return y

        return OverlapSave(k1, apply, self._rng.standard_normal((k1, n_h)))

    def _spectrum_stage(self) -> OverlapSave:
        p, k2 = self.params, self._k2
        f = np.fft.rfftfreq(k2, 1.0 / self.rate)
        z = p.z[:1] if p.spectrum == "davenport" else p.z  # Davenport: one shared kernel
        # Unit-variance white noise at rate fs has one-sided PSD 2 / fs.
        amplitude = np.sqrt(turbulence_psd(p, z, f) * self.rate / 2.0)
        spec = scipy.fft.rfft(causal_kernel(amplitude, k2), n=2 * k2, axis=0,
                              workers=FFT_WORKERS.value)
        shared = spec.shape[1] == 1

        def apply(x: NDArray[np.complex128], columns: slice) -> NDArray[np.complex128]:
            return x * (spec if shared else spec[:, columns])

        return OverlapSave(k2, apply, self._coherence_block(k2), per_column=True)

    # -- streaming --------------------------------------------------------------------
    def _coherence_block(self, n: int) -> NDArray[np.float64]:
        """N samples (a multiple of the stage-1 block) of the coherent unit field."""
        parts = [self._stage1.process(self._rng.standard_normal((self._k1, self.params.heights)))
                 for _ in range(n // self._k1)]
        return np.concatenate(parts, axis=0)

    def _generate(self) -> None:
        block = self._stage2.process(self._coherence_block(self._k2))
        self._buffer = np.concatenate([self._buffer, block], axis=0)

    def next_block(self, n: int) -> NDArray[np.float64]:
        """Return the next n samples of U' at the N heights, shape (n, N) [m/s]."""
        n = int(n)
        while len(self._buffer) < n:
            self._generate()
        out, self._buffer = self._buffer[:n], self._buffer[n:]
        return out

    @property
    def kernel_lengths(self) -> tuple[int, int]:
        """(coherence, spectrum) kernel lengths [samples]."""
        return self._k1, self._k2


class WindLoad:
    """
    Stream of the wind force W(t) [N] and moment M_W(t) about s2 [N m].

    Parameters
    ----------
    params : WindParameters
    rate : float
        Sample rate [Hz].
    rng : numpy.random.Generator
    """

    def __init__(self, params: WindParameters, rate: float, rng: np.random.Generator) -> None:
        self.params = params
        self.field = WindField(params, rate, rng)
        self._w_w, self._w_m = force_weights(params)
        u = params.mean_profile(params.z)
        self._static = np.zeros(2)
        if params.include_mean:
            # W_mean = sum C_p rho / 2 U^2 a dz = sum w_i U_i / 2.
            self._static = np.array([self._w_w @ u, self._w_m @ u]) / 2.0
        self._quad = np.stack([self._w_w / u, self._w_m / u]) / 2.0  # C_p rho a dz / 2 (.. z)

    def next_block(self, n: int) -> NDArray[np.float64]:
        """Return the next n samples of [W, M_W], shape (n, 2)."""
        return self.loads(self.field.next_block(n))

    def loads(self, field: NDArray[np.float64]) -> NDArray[np.float64]:
        """[W, M_W] for given field samples (n, N)."""
        out = field @ np.stack([self._w_w, self._w_m]).T + self._static
        if self.params.include_quadratic:
            out += (field ** 2) @ self._quad.T
        return out
