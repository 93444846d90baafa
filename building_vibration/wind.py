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

Generation (up to :data:`FACTOR_MAX_HEIGHTS` strips; more are the calibrated AR(1)
chain of :mod:`building_vibration.wind_chain`): FIR factorisation streamed by
overlap-save (docs/excitation.md).  Each column is a strip's average of U'; their
cross-spectral matrix factor is H(n) = D(n) L(n), D = diag(sqrt(G_U(z_i, n))) and L
the Cholesky factor of the strip coherence (full where strips two apart are still
coherent, bidiagonal above).  Unit
white noise streams pass first through L and then through D (one kernel per height, or
one shared kernel for the height-independent Davenport spectrum).  Each stage is an
exact linear convolution of continuous white noise with a fixed causal kernel, so
blocks join without a seam and the output never repeats; the only error is kernel
truncation.  From :data:`SPLIT_RATE` up the field is two independent bands whose
powers add up to the whole spectrum: the low band (below about 1 Hz) with the long
kernels at a few Hz, interpolated to the full rate, and the high band at the full rate
with short kernels - the long kernels' history is not kept at the full rate.  Spectral
representation (SRM) was not used because a period over an hour at 1 kHz and N = 50
would hold ~10^8 samples, and cross-fading blocks would not be exact.

Forces: with heights z_i at the centres of N equal strips of the face and weights
w_i = C_p rho U(z_i) a dz, W(t) = sum_i w_i U'(z_i, t) and
M_W(t) = sum_i w_i (z_i - c/2) U'(z_i, t) (about s2), the midpoint quadrature of the
paper's integrals; their exact spectra follow from the same weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from building_vibration.fields import (
    ConfigError,
    Field,
    Section,
    bounded,
    choice,
    flag,
    optional,
    positive,
    zero_or_at_least_two,
)
from building_vibration.fir import (
    OverlapSave,
    causal_kernel,
    kernel_length,
    rfft,
    take_rows,
)

__all__ = ["WindParameters", "WindField", "WindLoad", "turbulence_psd", "coherence",
           "cross_spectral_matrix", "strip_coherence", "strip_coherence_band",
           "strip_cross_spectral_matrix", "force_weights", "force_spectra", "admittances",
           "psd_at", "SPECTRA", "WIND_FIELDS", "WindSection", "crossover_weights",
           "SPLIT_RATE", "LOW_BAND_RATE", "CROSSOVER", "HIGH_BAND_KERNEL",
           "INTERPOLATION_KERNEL", "FACTOR_MAX_HEIGHTS", "Band", "strip_variance_factor"]

SPECTRA = ("davenport", "kaimal")
_COHERENCE_NEGLIGIBLE = 1e-7  # coherence below this is treated as zero
_JITTER = 1e-12  # added to the coherence's diagonal: the factor of a singular matrix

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
    "heights": Field("integer", "number N of strips of the wind field (generated only "
                     "with the quadratic term); 0: the fewest of 10, 20, 40, 80, 160 whose "
                     "loads are within 1 % of the converged integrals over the height from "
                     "0.003 Hz to the Nyquist frequency; up to 200 by the Cholesky factor "
                     "of the strip coherence, above by the AR(1) chain along the height "
                     "calibrated to the converged loads", zero_or_at_least_two,
                     required=False, default=0),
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
    "heights": (None, 2000), "air_density": (0.5, 2.0), "pressure_coefficient": (0.1, 5.0),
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


def strip_variance_factor(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """
    A strip average's variance over the point variance, 2 (x - 1 + e^(-x)) / x^2.

    x = k dz (k = C_z n / U): the mean of exp(-k |z - z'|) over one strip squared; its
    series 1 - x / 3 + x^2 / 12 below x = 1e-4, where the closed form cancels.
    """
    tiny = x < 1e-4
    safe = np.where(tiny, 1.0, x)
    return np.where(tiny, 1.0 - x / 3.0 + x ** 2 / 12.0,
                    2.0 * (safe + np.expm1(-safe)) / safe ** 2)


def _strip_average(k: NDArray[np.float64], d: NDArray[np.float64], dz: float
                   ) -> NDArray[np.float64]:
    """The mean of exp(-k |z - z'|) over two strips of height dz with centres d apart."""
    x = k * dz
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        xs = np.minimum(x, 1.0)  # where it is used (x < 1)
        sinhc = np.where(xs > 0, np.sinh(0.5 * xs) / (0.5 * xs), 1.0)
        near = np.exp(-k * d) * sinhc ** 2              # x < 1: no cancellation
        far = (np.exp(-k * (d - dz)) - 2.0 * np.exp(-k * d) + np.exp(-k * (d + dz))) / x ** 2
        off = np.where(x < 1.0, near, far)
    return np.where(d < 0.5 * dz, strip_variance_factor(x), off)


def strip_coherence(p: WindParameters, n: ArrayLike) -> NDArray[np.float64]:
    """
    Coherence of the strip averages of U', shape (len(n), N, N) [-].

    The Davenport coherence exp(-k |z - z'|), k = C_z n / U_m (U_m the mean of the two
    strip centres' speeds), averaged over the two strips of height dz:
    exp(-k d) (sinh(k dz / 2) / (k dz / 2))^2 between strips d apart and
    2 (k dz - 1 + exp(-k dz)) / (k dz)^2 on the diagonal.  Exact for a uniform speed,
    so the N strips give the loads of the integral over the height with any N (the
    rest is the profile's variation within a strip; docs/excitation.md).  The diagonal is
    below 1: a strip's average fluctuates less than the speed at a point where the
    coherence length U / (C_z n) is shorter than dz.
    """
    z = p.z
    n = np.atleast_1d(np.asarray(n, float))
    u = p.mean_profile(z)
    k = p.coherence_decay * n[:, None, None] / (0.5 * (u[:, None] + u[None, :]))[None]
    return _strip_average(k, np.abs(z[:, None] - z[None, :])[None], p.strip)


def strip_coherence_band(p: WindParameters, n: ArrayLike
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The diagonal (len(n), N) and first sub-diagonal (len(n), N - 1) of strip_coherence."""
    n = np.atleast_1d(np.asarray(n, float))[:, None]
    u = p.mean_profile(p.z)
    diag = _strip_average(p.coherence_decay * n / u[None], np.zeros((1, p.heights)),
                          p.strip)
    k = p.coherence_decay * n / (0.5 * (u[1:] + u[:-1]))[None]
    return diag, _strip_average(k, np.full((1, p.heights - 1), p.strip), p.strip)


def _bidiagonal_factor(diag: NDArray[np.float64], sub: NDArray[np.float64]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The Cholesky factor of tridiagonal matrices (m, N) / (m, N - 1): its two diagonals."""
    low, below = np.empty_like(diag), np.empty_like(sub)
    low[:, 0] = np.sqrt(diag[:, 0])
    for i in range(1, diag.shape[1]):
        with np.errstate(divide="ignore", invalid="ignore"):
            below[:, i - 1] = np.where(low[:, i - 1] > 0, sub[:, i - 1] / low[:, i - 1], 0.0)
        low[:, i] = np.sqrt(np.clip(diag[:, i] - below[:, i - 1] ** 2, 0.0, None))
    return low, below


def cross_spectral_matrix(p: WindParameters, n: ArrayLike, z: ArrayLike | None = None
                          ) -> NDArray[np.float64]:
    """One-sided cross-spectral matrix G_ij(n) of U' at points z, (len(n), N, N)."""
    z = p.z if z is None else np.asarray(z, float)
    g = turbulence_psd(p, z, n)
    return np.sqrt(g[:, :, None] * g[:, None, :]) * coherence(p, z, n)


def strip_cross_spectral_matrix(p: WindParameters, n: ArrayLike) -> NDArray[np.float64]:
    """
    One-sided cross-spectral matrix of the strip averages of U', (len(n), N, N).

    What :class:`WindField` generates: sqrt(G_i G_j) times :func:`strip_coherence`,
    G_i the turbulence spectrum at strip i's centre.
    """
    g = turbulence_psd(p, p.z, n)
    return np.sqrt(g[:, :, None] * g[:, None, :]) * strip_coherence(p, n)


def force_weights(p: WindParameters) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    Quadrature weights of W and M_W on the field [N s/m, N s].

    Returns (w_W, w_M) with W = w_W . U' and M_W = w_M . U'.
    """
    w = p.pressure_coefficient * p.air_density * p.mean_profile(p.z) * p.width * p.strip
    return w, w * (p.z - 0.5 * p.height)


def force_spectra(p: WindParameters, n: ArrayLike, coherence_of: str = "strips"
                  ) -> NDArray[np.float64]:
    """
    Exact one-sided spectra of [W, M_W] of the N-strip field, shape (len(n), 2, 2).

    G_WW = w^T G w, G_MM = w_M^T G w_M, G_WM = w^T G w_M (real: the coherence is real),
    G the cross-spectral matrix of the strips: of their averages (``"strips"``, what
    :class:`WindField` generates; within 1 % of the converged integrals at N = 40), or
    of the point coherence of their centres (``"points"``, the plain midpoint sum, far
    too coherent where the coherence length is shorter than a strip).
    """
    w_w, w_m = force_weights(p)
    weights = np.stack([w_w, w_m])
    if coherence_of not in ("strips", "points"):
        raise ValueError(f"coherence_of = {coherence_of!r}: 'strips' or 'points'")
    g = (strip_cross_spectral_matrix(p, n) if coherence_of == "strips"
         else cross_spectral_matrix(p, n))
    return np.einsum("ai,kij,bj->kab", weights, g, weights)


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
    return np.einsum("ai,kij,bj->kab", g, strip_coherence(p, n), g)


#: the most strips the Cholesky factor of the strip coherence serves (WindField); more
#: are generated by the calibrated AR(1) chain (building_vibration.wind_chain)
FACTOR_MAX_HEIGHTS = 200
#: from this sample rate [Hz] up the field is generated in two bands (below: one band)
SPLIT_RATE = 16.0
#: least sample rate of the low band [Hz]: rate / R for the largest integer R >= 2 with
#: rate / R >= LOW_BAND_RATE
LOW_BAND_RATE = 4.0
#: the crossover [Hz]: below its start only the low band, above its end only the high
#: band; in between cos / sin amplitude weights (their powers sum to one)
CROSSOVER = (0.25, 1.0)
#: length of the high band's coherence and spectrum kernels [s] (at most the configured
#: ones): above the crossover the spectra are smooth on this scale, and the coherence of
#: strips d apart, exp(-C_z n d / U), on the scale U / (C_z d) (50 s for d = H on the
#: reference building; 20 s left 0.8 % at 0.5 Hz there, 60 s leaves 0.03 %)
HIGH_BAND_KERNEL = 60.0
#: length of the kernel that brings the low band to the full rate [s]
INTERPOLATION_KERNEL = 8.0


def _smooth_step(x: ArrayLike) -> NDArray[np.float64]:
    """0 below 0, 1 above 1, 3x^2 - 2x^3 between (zero slope at both ends)."""
    c = np.clip(np.asarray(x, float), 0.0, 1.0)
    return c * c * (3.0 - 2.0 * c)


def crossover_weights(n: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    Amplitude weights (low, high) of the two bands at frequencies n [Hz].

    cos and sin of (pi / 2) s((n - n_a) / (n_b - n_a)), s the smooth step, (n_a, n_b) =
    :data:`CROSSOVER`: low^2 + high^2 = 1, so two independent bands with these weights
    on their spectra add up to the whole spectrum exactly.
    """
    n = np.asarray(n, float)
    theta = 0.5 * np.pi * _smooth_step((n - CROSSOVER[0]) / (CROSSOVER[1] - CROSSOVER[0]))
    return np.cos(theta), np.sin(theta)


class Band(Protocol):
    """What WindField takes of a band: its rate, its samples, its spectra, its blocks."""

    params: WindParameters
    rate: float

    def next_block(self, n: int) -> NDArray[np.float64]: ...

    def realised_spectra(self, weights: NDArray[np.float64]
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...

    @property
    def blocks(self) -> tuple[int, ...]: ...


class _Band:
    """
    The field's two FIR stages at one rate: strip coherence factor, then spectrum.

    ``weight(n)`` (default 1) multiplies the spectrum stage's amplitude: the band
    carries weight^2 times the strips' cross-spectral matrix.
    """

    def __init__(self, params: WindParameters, rate: float, rng: np.random.Generator,
                 durations: tuple[float, float], weight=None) -> None:
        self.params, self.rate, self._rng = params, float(rate), rng
        self._weight = weight
        self._k1 = kernel_length(durations[0], rate)
        # the spectrum stage takes whole blocks of the coherence stage
        self._k2 = self._k1 * max(1, -(-kernel_length(durations[1], rate) // self._k1))
        self._stage1 = self._coherence_stage()
        self._stage2 = self._spectrum_stage()
        self._buffer = np.zeros((0, params.heights))

    @property
    def blocks(self) -> tuple[int, ...]:
        """The stages' block lengths [samples at the band's rate]."""
        return (self._k1, self._k2)

    def _coherence_stage(self) -> OverlapSave:
        p, k1, n_h = self.params, self._k1, self.params.heights
        f = np.fft.rfftfreq(k1, 1.0 / self.rate)
        u = p.mean_profile(p.z)
        # Beyond f_cut only neighbouring strips are coherent (every other pair's strip
        # coherence is below exp(-k dz) < _COHERENCE_NEGLIGIBLE): the factor is
        # bidiagonal there, O(N) per frequency.
        f_cut = -math.log(_COHERENCE_NEGLIGIBLE) * u.max() / (p.coherence_decay * p.strip)
        n_low = int(min(np.searchsorted(f, f_cut) + 1, len(f)))
        # Strips m >= 2 apart: their coherence, and so their factor entries, fall as
        # exp(-C_z n (m - 1) dz / U) (x >= 1), below _COHERENCE_NEGLIGIBLE above
        # f_cut / (m - 1); each such diagonal of the factor is kept only below that
        # (O(N log N) in all, not N^2 per frequency).  What is dropped is measured.
        offsets = np.arange(2, n_h)
        n_kept = np.minimum(np.searchsorted(f, f_cut / np.maximum(offsets - 1, 1)) + 1, n_low)
        responses = [np.zeros((n, n_h - m)) for m, n in zip(offsets, n_kept)]
        diag, sub = np.empty((len(f), n_h)), np.empty((len(f), max(n_h - 1, 0)))
        self.dropped_factor = 0.0   # the largest factor entry left out
        for start in range(0, n_low, 256):  # the N x N matrices a few at a time
            stop = min(start + 256, n_low)
            factor = np.linalg.cholesky(strip_coherence(p, f[start:stop]) + _JITTER * np.eye(n_h))
            diag[start:stop] = np.einsum("kii->ki", factor)
            sub[start:stop] = np.diagonal(factor, offset=-1, axis1=1, axis2=2)
            for m, n, response in zip(offsets, n_kept, responses):
                entries = np.diagonal(factor, offset=-m, axis1=1, axis2=2)  # [i + m, i]
                response[start:min(stop, n)] = entries[:max(min(stop, n) - start, 0)]
                if stop > n:
                    self.dropped_factor = max(self.dropped_factor,
                                              float(np.abs(entries[max(n - start, 0):]).max()))
        diag[n_low:], sub[n_low:] = _bidiagonal_factor(*strip_coherence_band(p, f[n_low:]))
        n_fft = 2 * k1

        def spectrum(response: NDArray[np.float64]) -> NDArray[np.complex128]:
            return rfft(causal_kernel(response, k1), n=n_fft, axis=0)

        d_spec, s_spec = spectrum(diag), spectrum(sub)
        # each far diagonal's kernels: their response is zero above its kept bins (a
        # margin beyond them for the taper's leakage)
        far = []
        for m, n, kept in zip(offsets, n_kept, responses):
            response = np.zeros((len(f), n_h - m))
            response[:n] = kept
            # a copy: a view would keep the whole spectrum alive
            far.append((int(m), spectrum(response)[:int(min(2 * n + 64, k1 + 1))].copy()))
        self._stage1_spectra = (d_spec, s_spec, far)

        def apply(x: NDArray[np.complex128], _: slice) -> NDArray[np.complex128]:
            y = d_spec * x
            y[:, 1:] += s_spec * x[:, :-1]
            for m, kernel in far:   # y_i += L_{i, i - m} x_{i - m}
                y[:len(kernel), m:] += kernel * x[:len(kernel), :-m]
            return y

        return OverlapSave(k1, apply, self._rng.standard_normal((k1, n_h)))

    def _spectrum_stage(self) -> OverlapSave:
        p, k2 = self.params, self._k2
        f = np.fft.rfftfreq(k2, 1.0 / self.rate)
        z = p.z[:1] if p.spectrum == "davenport" else p.z  # Davenport: one shared kernel
        # Unit-variance white noise at rate fs has one-sided PSD 2 / fs.
        amplitude = np.sqrt(turbulence_psd(p, z, f) * self.rate / 2.0)
        if self._weight is not None:
            amplitude *= self._weight(f)[:, None]
        spec = rfft(causal_kernel(amplitude, k2), n=2 * k2, axis=0)
        shared = spec.shape[1] == 1
        self._stage2_spectrum = spec

        def apply(x: NDArray[np.complex128], columns: slice) -> NDArray[np.complex128]:
            return x * (spec if shared else spec[:, columns])

        return OverlapSave(k2, apply, self._coherence_block(k2), per_column=True)

    def _coherence_block(self, n: int) -> NDArray[np.float64]:
        """N samples (a multiple of the stage-1 block) of the coherent unit field."""
        parts = [self._stage1.process(self._rng.standard_normal((self._k1, self.params.heights)))
                 for _ in range(n // self._k1)]
        return np.concatenate(parts, axis=0)

    def next_block(self, n: int) -> NDArray[np.float64]:
        """The next n samples, shape (n, N)."""
        out, self._buffer = take_rows(self._buffer, n,
                                  lambda: self._stage2.process(self._coherence_block(self._k2)))
        return out

    def realised_spectra(self, weights: NDArray[np.float64]
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(f, G) of ``weights`` @ band at the frequencies m rate / (2 k1) (exact there)."""
        d_spec, s_spec, far = self._stage1_spectra
        q = self._k2 // self._k1
        h2 = self._stage2_spectrum[::q][:len(d_spec)]          # (bins, 1 or N)
        h2 = np.broadcast_to(h2, d_spec.shape)
        ah = weights[:, None, :] * h2[None]                    # (A, bins, N): a_i H2_i
        # v[a, bin, l] = sum_i a_i H2_i H1_il with H1 = diag + sub-diagonal + far pairs
        v = ah * d_spec[None]
        v[:, :, :-1] += ah[:, :, 1:] * s_spec[None]
        for m, kernel in far:  # v_l += a_{l + m} H2_{l + m} L_{l + m, l}
            v[:, :len(kernel), :-m] += ah[:, :len(kernel), m:] * kernel[None]
        g = np.einsum("aki,bki->kab", v, np.conj(v)).real * 2.0 / self.rate
        return np.arange(len(d_spec)) * self.rate / (2 * self._k1), g


class _Upsampled:
    """
    A low-rate band brought to the full rate: zero-stuffed, then an interpolation FIR.

    The interpolation response is R (the rate ratio) up to the crossover's end n_b and
    falls smoothly to zero at rate_low - n_b, where the first image of the band (which
    carries nothing above n_b) begins.
    """

    def __init__(self, band: Band, factor: int) -> None:
        self.band, self.factor = band, factor
        rate = band.rate * factor
        taps = factor * -(-kernel_length(INTERPOLATION_KERNEL, rate) // factor)
        f = np.fft.rfftfreq(taps, 1.0 / rate)
        edge = CROSSOVER[1]
        response = factor * (1.0 - _smooth_step((f - edge) / (band.rate - 2.0 * edge)))
        kernel = causal_kernel(response, taps)
        self.kernel = kernel / factor   # unit gain: its response is |I| on the band
        spec = rfft(kernel, n=2 * taps)[:, None]
        self._taps = taps
        self._ols = OverlapSave(taps, lambda x, _: x * spec, self._stuffed(), group=64)
        self._buffer = np.zeros((0, band.params.heights))

    def _stuffed(self) -> NDArray[np.float64]:
        low = self.band.next_block(self._taps // self.factor)
        out = np.zeros((self._taps, low.shape[1]))
        out[::self.factor] = low
        return out

    def next_block(self, n: int) -> NDArray[np.float64]:
        out, self._buffer = take_rows(self._buffer, n, lambda: self._ols.process(self._stuffed()))
        return out

    def response(self, n: ArrayLike) -> NDArray[np.complex128]:
        """The interpolation kernel's transfer function at frequencies n [Hz] (unit gain)."""
        n = np.atleast_1d(np.asarray(n, float))
        t = np.arange(self._taps) / (self.band.rate * self.factor)
        # a few frequencies at a time: (frequencies x taps) would be 0.5 GB for 4,000 x 8,000
        return np.concatenate([np.exp(-2j * np.pi * np.outer(n[i:i + 256], t)) @ self.kernel
                               for i in range(0, len(n), 256)] or [np.zeros(0)]).astype(complex)

    @property
    def block(self) -> int:
        """Samples per interpolation block (at the full rate)."""
        return self._taps


class WindField:
    """
    Continuous stream of the turbulent field over the N strips [m/s].

    Each column is the average of U'(z, t) over one strip (centre z_i, height dz).
    Its cross-spectral matrix is :func:`strip_cross_spectral_matrix`: with the
    coherence averaged over the strips the loads of N strips are those of the paper's
    integrals over the height (within 1 % at N = 40 from 0.003 Hz to 500 Hz on the
    reference building; :func:`force_spectra`, ``wind.heights`` = 0 chooses N).
    Generated in two FIR stages: the Cholesky factor of the strip coherence per
    frequency (full below the frequency where only neighbouring strips stay coherent,
    bidiagonal above it: O(N) per frequency there), then each strip's turbulence
    spectrum.

    From :data:`SPLIT_RATE` up the field is the sum of two independent bands (the
    weights of :func:`crossover_weights`, whose powers add up to one): a low band below
    :data:`CROSSOVER`'s end at about :data:`LOW_BAND_RATE` with the configured long
    kernels, brought to the full rate by an interpolation kernel, and a high band above
    the crossover's start at the full rate with :data:`HIGH_BAND_KERNEL` kernels.  The
    long kernels' history is then kept at a few Hz, not at the full rate: at 1 kHz and
    N = 40 the field needs 0.43 GB and starts in 6 s, where one band needed 1.4 GB and
    22 s (README, bench_excitation.py).

    Parameters
    ----------
    params : WindParameters
    rate : float
        Sample rate [Hz].
    rng : numpy.random.Generator
        The only source of randomness; the same seed gives the same samples whatever
        block sizes are drawn (the two bands draw from generators spawned from it).

    Notes
    -----
    The white-noise history of every filter stage is drawn at construction, so the
    field is stationary from the first sample.  The kernels are
    ``coherence_kernel_duration`` and ``spectrum_kernel_duration`` long (the low band's
    when split) at every rate.
    """

    def __init__(self, params: WindParameters, rate: float, rng: np.random.Generator) -> None:
        # the rate is checked where it enters (configuration, CLI, node, Excitation)
        self.params, self.rate = params, float(rate)
        if params.heights > FACTOR_MAX_HEIGHTS:
            raise ConfigError(f"wind.heights = {params.heights}: the factor generator takes "
                              f"at most {FACTOR_MAX_HEIGHTS} strips (more: "
                              f"building_vibration.wind_chain.ChainField)")
        durations = (params.coherence_kernel_duration, params.spectrum_kernel_duration)
        if self.rate < SPLIT_RATE:
            self._low: _Upsampled | None = None
            self._high: Band = _Band(params, self.rate, rng, durations)
            return
        low_rng, high_rng = rng.spawn(2)
        factor = int(self.rate // LOW_BAND_RATE)
        low = _Band(params, self.rate / factor, low_rng, durations,
                    lambda n: crossover_weights(n)[0])
        self._low = _Upsampled(low, factor)
        self._high = _Band(params, self.rate, high_rng,
                           (min(durations[0], HIGH_BAND_KERNEL),
                            min(durations[1], HIGH_BAND_KERNEL)),
                           lambda n: crossover_weights(n)[1])

    def next_block(self, n: int) -> NDArray[np.float64]:
        """Return the next n samples of U' at the N heights, shape (n, N) [m/s]."""
        n = int(n)
        out = self._high.next_block(n)
        if self._low is not None:
            out = out + self._low.next_block(n)
        return out

    def realised_spectra(self, weights: ArrayLike
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """
        The spectra of ``weights`` @ field that the truncated kernels actually produce.

        Returns (f [Hz], G (len(f), A, A)) for ``weights`` of shape (A, N), e.g. those of
        W and M_W (:func:`force_weights`); their difference from the converged spectra
        is the kernels' truncation (the README quotes it).  One band: at the frequencies
        m rate / (2 k1) of the coherence kernel's length k1, where the kernels' transfer
        functions are their FFTs exactly.  Two bands: the low band's frequencies below
        the crossover's end, the high band's above; each band exact at its own
        frequencies (the low band times the interpolation kernel's |I|^2, computed
        exactly), the other band's contribution interpolated linearly (the high band
        varies on scales of 1 / HIGH_BAND_KERNEL; the low band is only its kernels'
        leakage above the crossover).  The low band's images above its Nyquist
        frequency are left out: the interpolation kernel removes them to below
        |I|^2 < 1e-6 there (tested), so they add less than 1e-4 of the spectrum.
        """
        a = np.atleast_2d(np.asarray(weights, float))
        f_hi, g_hi = self._high.realised_spectra(a)
        if self._low is None:
            return f_hi, g_hi
        f_lo, g_lo = self._low.band.realised_spectra(a)
        g_lo = g_lo * (np.abs(self._low.response(f_lo)) ** 2)[:, None, None]
        f = np.concatenate([f_lo[f_lo < CROSSOVER[1]], f_hi[f_hi >= CROSSOVER[1]]])

        def at(f_from: NDArray[np.float64], g: NDArray[np.float64]) -> NDArray[np.float64]:
            flat = g.reshape(len(f_from), -1)
            out = np.stack([np.interp(f, f_from, col, right=0.0) for col in flat.T], axis=1)
            return out.reshape((len(f),) + g.shape[1:])

        return f, at(f_lo, g_lo) + at(f_hi, g_hi)

    @property
    def block_lengths(self) -> tuple[int, ...]:
        """Every internal block length of the stream [samples at the full rate]."""
        high = self._high.blocks
        if self._low is None:
            return high
        r = self._low.factor
        return high + tuple(k * r for k in self._low.band.blocks) + (self._low.block,)


class WindLoad:
    """
    Stream of the wind force W(t) [N] and moment M_W(t) about s2 [N m].

    Parameters
    ----------
    params : WindParameters
    rate : float
        Sample rate [Hz].
    rng : numpy.random.Generator
    field : WindField, optional
        The field to take the loads of (default: a WindField of ``params``; the
        calibrated chain's for more than FACTOR_MAX_HEIGHTS strips, see
        :func:`building_vibration.wind_loads.wind_load`).
    """

    def __init__(self, params: WindParameters, rate: float, rng: np.random.Generator,
                 field: WindField | None = None) -> None:
        self.params = params
        self.field = WindField(params, rate, rng) if field is None else field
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
