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
Converged spectra of the wind force W and moment M_W: the paper's integrals over z.

With g_W(z) = C_p rho a U(z) and g_M(z) = g_W(z) (z - c/2) (moment about s2),

.. math:: G_{ab}(n) = \int_0^c\!\int_0^c g_a(z_1) g_b(z_2)
    \sqrt{G_U(z_1, n) G_U(z_2, n)}\, e^{-C_z n |z_1 - z_2| / U_m}\, dz_1 dz_2,
    \qquad U_m = (U(z_1) + U(z_2)) / 2 .

The integrand has a kink on the diagonal, a z^alpha corner at the ground, and at high
frequency lives within a coherence length U / (C_z n) of the diagonal (3 mm at 1 kHz):
a quadrature over N equal strips over-correlates the load as soon as the strips are
longer than that (docs/excitation.md).  Here the square is folded onto its diagonal,
z_2 = z_1 + s with s in [0, c - z_1], and both variables are integrated by composite
Gauss-Legendre rules on panels graded geometrically towards every place where the
integrand changes on a small scale: z = 0 (the profile's corner), z = c (a boundary
layer one coherence length wide) and s = 0 (the coherence's decay and, near the
ground, the profile).  Each panel is at most a few times wider than its distance from
the nearest such point, so the rule converges geometrically whatever the frequency.
The error is estimated at every frequency from the difference of two rules (12 and 8
points per panel).

:class:`LoadSpectra` evaluates the rule on a logarithmic frequency grid and
interpolates (cubic splines of log G_WW, log G_MM and of the correlation
G_WM / sqrt(G_WW G_MM) in log n), with its interpolation error estimated from a spline
on every other grid point; frequencies outside the grid are integrated directly.  The
grid's values are kept on disk (:func:`cache_dir`) and read back by the next process
that needs the same wind: integrating them is most of a node's or ``model``'s start.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import math
import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from building_vibration.fields import ConfigError
from building_vibration.fir import (
    OverlapSave,
    causal_kernel,
    kernel_length,
    rfft,
    take_rows,
)
from building_vibration.linalg import CubicSpline
from building_vibration.quick import CACHE_VARIABLE, cache_dir
from building_vibration.wind import (
    FACTOR_MAX_HEIGHTS,
    WindLoad,
    WindParameters,
    force_spectra,
    psd_at,
)
from building_vibration.wind_chain import ChainField, calibrate, chain_loads, chain_memory

__all__ = ["LoadSpectra", "load_spectra", "integrate_load_spectra", "CONVERGED_TOLERANCE",
           "cache_dir", "CACHE_VARIABLE",
           "DirectWindLoad", "ConvergedWindLoad", "spectral_root", "mean_loads", "wind_load",
           "discretisation", "field_heights", "check_memory", "FIELD_HEIGHTS",
           "FIELD_TOLERANCE", "FIELD_LOWEST_HZ"]

#: the relative error the converged spectra are built to (checked by load_spectra)
CONVERGED_TOLERANCE = 1e-3
_PANELS = 16  # panels per graded interval
#: Gauss points per panel of the interpolation grid's rule: its estimated error (against
#: 4 points) is below 1e-5 and its difference from the 16-point rule about 1e-8 on the
#: reference building, 7 times faster than 12 points (5 s of every node's start-up on a
#: slow machine)
GRID_POINTS = 6
_GROUND_PANEL = 1e-7  # the first outer panel at the ground [fraction of c]
#: memory of the direct generator per kernel tap (kernel, its spectrum, set-up
#: temporaries; measured 1.2 M taps: 520 MB above the interpreter) and the most allowed
KERNEL_BYTES_PER_TAP = 450
KERNEL_MEMORY_LIMIT = 4e9
_CHUNK = 6  # frequencies integrated at once (memory: ~75,000 nodes per frequency)


@functools.cache
def _rule(points: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    x, w = np.polynomial.legendre.leggauss(points)
    return 0.5 * (x + 1.0), 0.5 * w


def _graded(length: NDArray[np.float64], first: NDArray[np.float64], points: int
            ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    Nodes and weights on [0, length] graded geometrically towards 0.

    ``length`` and ``first`` (the width of the first panel) broadcast together (shape
    S); the result has shape S + (panels x points,).
    """
    length = np.asarray(length, float)[..., None]
    first = np.minimum(np.asarray(first, float)[..., None], length / _PANELS)
    ratio = (first / length) ** (1.0 / (_PANELS - 1))
    powers = np.arange(_PANELS - 1, -1, -1)
    edges = np.concatenate([np.zeros_like(ratio), length * ratio ** powers], axis=-1)
    lo, width = edges[..., :-1], np.diff(edges, axis=-1)
    x, w = _rule(points)
    nodes = lo[..., None] + width[..., None] * x
    weights = width[..., None] * w
    return (nodes.reshape(*nodes.shape[:-2], -1), weights.reshape(*weights.shape[:-2], -1))


def _integrate(p: WindParameters, n: NDArray[np.float64], points: int
               ) -> NDArray[np.float64]:
    """The folded double integral at frequencies n (F,) with a given rule: (F, 2, 2)."""
    c, cz = p.height, p.coherence_decay
    f = n[:, None]
    positive = f > 0
    safe = np.where(positive, f, 1.0)
    top = np.where(positive, p.mean_speed / (cz * safe), c)  # coherence length at the top
    half = np.full(n.shape, 0.5 * c)
    z_low, w_low = _graded(half, np.full(n.shape, _GROUND_PANEL * c), points)
    x_up, w_up = _graded(half, 0.25 * top[:, 0], points)
    z = np.concatenate([z_low, c - x_up], axis=1)  # (F, Z)
    wz = np.concatenate([w_low, w_up], axis=1)
    uz = p.mean_profile(z)
    local = np.where(positive, uz / (cz * safe), np.inf)  # local coherence length
    s, ws = _graded(c - z, 0.25 * np.minimum(local, z), points)  # (F, Z, S)
    z2 = z[..., None] + s
    u2 = p.mean_profile(z2)
    coh = np.exp(-cz * f[..., None] * s / (0.5 * (uz[..., None] + u2)))
    root = np.sqrt(psd_at(p, z, f))  # (F, Z)
    root2 = np.sqrt(psd_at(p, z2, f[..., None]))
    base = p.pressure_coefficient * p.air_density * p.width
    g_w1, g_w2 = base * uz * root, base * u2 * root2
    g_m1, g_m2 = g_w1 * (z - 0.5 * c), g_w2 * (z2 - 0.5 * c)
    kernel = coh * ws

    def fold(a1, a2, b1, b2):
        inner = np.einsum("fzs,fzs->fz", kernel, a2 * b1[..., None] + a1[..., None] * b2)
        return np.einsum("fz,fz->f", wz, inner)

    # a1 b2 + a2 b1: the two halves of the square, folded onto s >= 0
    out = np.empty((len(n), 2, 2))
    out[:, 0, 0] = fold(g_w1, g_w2, g_w1, g_w2)
    out[:, 1, 1] = fold(g_m1, g_m2, g_m1, g_m2)
    out[:, 0, 1] = out[:, 1, 0] = fold(g_w1, g_w2, g_m1, g_m2)
    return out


def integrate_load_spectra(p: WindParameters, n: ArrayLike, points: int = 12,
                           coarse: int | None = None
                           ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    The converged G_WW, G_MM, G_WM at frequencies n [Hz] and their estimated error.

    Returns (g, error): g of shape (len(n), 2, 2) [N^2/Hz, N^2 m^2/Hz, N^2 m/Hz] and the
    estimated relative error per frequency (len(n), 3) of G_WW, G_MM and G_WM (the
    last relative to sqrt(G_WW G_MM), since G_WM may cross zero): the difference of
    the rules with ``points`` and ``coarse`` points per panel (default two thirds of
    ``points``; the cost of a rule grows with the square of its points).
    """
    n = np.atleast_1d(np.asarray(n, float))
    coarse = max(2, (2 * points) // 3) if coarse is None else int(coarse)
    if not 2 <= coarse < points:
        raise ValueError(f"coarse = {coarse}: from 2 to points - 1 = {points - 1}")
    g = np.empty((len(n), 2, 2))
    other = np.empty_like(g)
    for k in range(0, len(n), _CHUNK):
        part = n[k:k + _CHUNK]
        g[k:k + _CHUNK] = _integrate(p, part, points)
        other[k:k + _CHUNK] = _integrate(p, part, coarse)
    return g, _relative(g, other)


def _relative(g: NDArray[np.float64], other: NDArray[np.float64]) -> NDArray[np.float64]:
    scale = np.sqrt(np.abs(g[:, 0, 0] * g[:, 1, 1]))
    diff = np.abs(g - other)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.stack([diff[:, 0, 0] / g[:, 0, 0], diff[:, 1, 1] / g[:, 1, 1],
                        diff[:, 0, 1] / scale], axis=1)
    return np.where(np.isfinite(out), out, 0.0)


class LoadSpectra:
    """
    The converged load spectra of one wind, as a function of frequency.

    Parameters
    ----------
    params : WindParameters
    f_max : float
        Highest frequency of the interpolation grid [Hz] (the Nyquist frequency of the
        fastest run: 2,500 Hz at the highest rate allowed).
    f_min : float
        Lowest frequency of the grid [Hz]; below it, and above ``f_max``, frequencies
        are integrated directly.
    per_decade : int
        Grid points per decade.
    points : int
        Gauss points per panel of the rule on the grid (:data:`GRID_POINTS`).

    Attributes
    ----------
    quadrature_error : float
        Largest estimated relative error of the rule on the grid.
    interpolation_error : float
        Largest relative difference, at the points left out, between the spline and a
        spline on every other grid point (an upper bound: the error of a cubic spline
        falls with the fourth power of the spacing).
    """

    def __init__(self, params: WindParameters, f_max: float = 2500.0, f_min: float = 1e-4,
                 per_decade: int = 24, points: int = GRID_POINTS) -> None:
        self.params = params
        self.f_min, self.f_max = float(f_min), float(f_max)
        count = int(math.ceil(per_decade * math.log10(f_max / f_min))) + 1
        self.grid = np.geomspace(f_min, f_max, count)
        g, error = _grid_values(params, self.grid, points)
        self.quadrature_error = float(error.max())
        x = np.log(self.grid)
        ys = self._curves(g)
        self._splines = [CubicSpline(x, y) for y in ys]
        half = [CubicSpline(x[::2], y[::2]) for y in ys]
        left_out = x[1::2]
        g_half = self._assemble([s(left_out) for s in half])
        self.interpolation_error = float(_relative(g[1::2], g_half).max())

    @property
    def error(self) -> float:
        """The larger of the two estimated relative errors."""
        return max(self.quadrature_error, self.interpolation_error)

    @staticmethod
    def _curves(g: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        ww, mm = g[:, 0, 0], g[:, 1, 1]
        return [np.log(ww), np.log(mm), g[:, 0, 1] / np.sqrt(ww * mm)]

    @staticmethod
    def _assemble(curves: list[NDArray[np.float64]]) -> NDArray[np.float64]:
        ww, mm = np.exp(curves[0]), np.exp(curves[1])
        out = np.empty((len(ww), 2, 2))
        out[:, 0, 0], out[:, 1, 1] = ww, mm
        out[:, 0, 1] = out[:, 1, 0] = curves[2] * np.sqrt(ww * mm)
        return out

    def __call__(self, n: ArrayLike) -> NDArray[np.float64]:
        """[[G_WW, G_WM], [G_WM, G_MM]] at frequencies n [Hz], shape (len(n), 2, 2)."""
        n = np.atleast_1d(np.asarray(n, float))
        out = np.empty((len(n), 2, 2))
        inside = (n >= self.f_min) & (n <= self.f_max)
        if inside.any():
            x = np.log(n[inside])
            out[inside] = self._assemble([s(x) for s in self._splines])
        if (~inside).any():
            out[~inside] = integrate_load_spectra(self.params, n[~inside])[0]
        return out


@functools.cache
def _code_version() -> str:
    """A digest of the code the spectra come from (this module and the wind model)."""
    from building_vibration import wind
    digest = hashlib.sha256()
    for module in (__file__, wind.__file__):
        digest.update(Path(module).read_bytes())
    return digest.hexdigest()


def _grid_values(params: WindParameters, grid: NDArray[np.float64], points: int
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    integrate_load_spectra(params, grid, points), from the cache when it holds them.

    The file is named by a digest of the wind's parameters, the grid, the rule and the
    code (any edit of this module or of wind.py makes a new name); it is read only when
    its grid equals this one exactly and every value is finite, and written beside its
    name and moved into place, so concurrent nodes never read half a file.  A cache
    that cannot be read or written is passed over: the values are computed.
    """
    folder = cache_dir()
    path = None
    if folder is not None:
        key = hashlib.sha256(repr((dataclasses.astuple(params), grid.tobytes(), points,
                                   _code_version())).encode()).hexdigest()[:32]
        path = folder / f"load_spectra_{key}.npz"
        try:
            with np.load(path, allow_pickle=False) as held:
                g, error = held["g"], held["error"]
                if (np.array_equal(held["grid"], grid) and g.shape == (len(grid), 2, 2)
                        and error.shape == (len(grid), 3) and np.isfinite(g).all()
                        and np.isfinite(error).all()):
                    return g, error
        except (OSError, ValueError, KeyError, EOFError):
            pass  # absent or unusable: computed below and written again
    g, error = integrate_load_spectra(params, grid, points)
    if path is not None:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(tmp, "wb") as fh:
                np.savez(fh, grid=grid, g=g, error=error)
            os.replace(tmp, path)
        except OSError:
            pass  # a read-only or full disk: the next start computes them again
        finally:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)
    return g, error


@functools.lru_cache(maxsize=16)
def _spectra(params: WindParameters) -> LoadSpectra:
    """The spectra of a wind, on a grid twice as dense where 24 points a decade fall short."""
    spectra = LoadSpectra(params)
    if spectra.error > CONVERGED_TOLERANCE:
        spectra = LoadSpectra(params, per_decade=48)
    if spectra.error > CONVERGED_TOLERANCE:
        raise ConfigError(f"the wind load spectra of this wind could not be converged to "
                          f"{CONVERGED_TOLERANCE:.1%} (estimated error {spectra.error:.2g})")
    return spectra


def load_spectra(params: WindParameters, n: ArrayLike) -> NDArray[np.float64]:
    """
    The converged one-sided spectra of [W, M_W] at frequencies n [Hz], (len(n), 2, 2).

    Built once per wind (about a second; kept in memory and in :func:`cache_dir`); its
    estimated error is checked against :data:`CONVERGED_TOLERANCE`.
    """
    return _spectra(params)(n)


def spectral_root(g: NDArray[np.float64]) -> NDArray[np.float64]:
    """
    The symmetric square roots of real symmetric 2 x 2 PSD matrices g (..., 2, 2).

    sqrt(G) = (G + sqrt(det G) I) / sqrt(tr G + 2 sqrt(det G)) (0 where G = 0).
    """
    det = np.clip(g[..., 0, 0] * g[..., 1, 1] - g[..., 0, 1] * g[..., 1, 0], 0.0, None)
    root_det = np.sqrt(det)
    norm = np.sqrt(np.clip(g[..., 0, 0] + g[..., 1, 1] + 2.0 * root_det, 0.0, None))
    out = g + root_det[..., None, None] * np.eye(2)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(norm[..., None, None] > 0, out / norm[..., None, None], 0.0)
    return out


class DirectWindLoad:
    """
    Stream of the fluctuating [W, M_W] with the converged spectra, without a field.

    The two channels are white noise convolved with the causal kernel of the zero-phase
    response sqrt(G(n) fs / 2), G the converged 2 x 2 spectral matrix
    (:func:`spectral_root`): the cost per sample is independent of the number of
    heights, and blocks join without a seam (:class:`~building_vibration.fir.
    OverlapSave`).  The kernel is ``params.load_kernel_duration`` long at every rate;
    :meth:`realised_spectra` gives the spectra the truncated kernel actually produces,
    so its low-frequency error can be stated.

    Parameters
    ----------
    params : WindParameters
    rate : float
        Sample rate [Hz].
    rng : numpy.random.Generator
        The only source of randomness; the same seed gives the same samples whatever
        block sizes are drawn.
    """

    def __init__(self, params: WindParameters, rate: float, rng: np.random.Generator) -> None:
        self.params, self.rate = params, float(rate)
        self.length = self.check(params, self.rate)
        f = np.fft.rfftfreq(self.length, 1.0 / self.rate)
        # Unit-variance white noise at fs has the one-sided PSD 2 / fs.
        root = spectral_root(load_spectra(params, f) * (self.rate / 2.0))
        self.kernel = causal_kernel(root.reshape(len(f), 4), self.length).reshape(-1, 2, 2)
        spec = rfft(self.kernel, n=2 * self.length, axis=0)

        def apply(x: NDArray[np.complex128], _: slice) -> NDArray[np.complex128]:
            return np.einsum("kij,kj->ki", spec, x)

        self._rng = rng
        self._stage = OverlapSave(self.length, apply, rng.standard_normal((self.length, 2)))
        self._buffer = np.zeros((0, 2))

    @staticmethod
    def check(params: WindParameters, rate: float) -> int:
        """
        The kernel's taps at ``rate``, after checking that its memory fits.

        Raises :class:`~building_vibration.fields.ConfigError` (before anything is
        allocated) when the kernel would need more than ``KERNEL_MEMORY_LIMIT``.
        """
        taps = kernel_length(params.load_kernel_duration, rate)
        if taps * KERNEL_BYTES_PER_TAP > KERNEL_MEMORY_LIMIT:
            raise ConfigError(
                f"wind.load_kernel_duration = {params.load_kernel_duration:g} s at "
                f"{rate:g} Hz needs about {taps * KERNEL_BYTES_PER_TAP / 1e9:.1f} GB for "
                f"its kernel ({KERNEL_MEMORY_LIMIT / 1e9:g} GB allowed): a shorter kernel "
                f"or a lower rate")
        return taps

    def next_block(self, n: int) -> NDArray[np.float64]:
        """The next n samples of [W', M_W'], shape (n, 2) [N, N m]."""
        out, self._buffer = take_rows(self._buffer, int(n), lambda: self._stage.process(
            self._rng.standard_normal((self.length, 2))))
        return out

    def realised_spectra(self, n: ArrayLike) -> NDArray[np.float64]:
        """
        The spectra the generator produces at frequencies n [Hz], (len(n), 2, 2).

        H(n) H(n)^T 2 / fs with H the kernel's transfer function (by a direct sum: the
        truncation and taper of the kernel are what make it differ from the target).
        """
        n = np.atleast_1d(np.asarray(n, float))
        t = np.arange(self.length) / self.rate
        out = np.empty((len(n), 2, 2))
        for k, nk in enumerate(n):
            h = np.einsum("t,tij->ij", np.exp(-2j * np.pi * nk * t), self.kernel)
            out[k] = (h @ h.conj().T).real * 2.0 / self.rate
        return out


def mean_loads(params: WindParameters) -> NDArray[np.float64]:
    r"""
    The static mean [W, M_W] of the paper's integrals, in closed form [N, N m].

    With U(z) = U(H) (z / c)^alpha: W = C_p rho a U(H)^2 c / (2 (2 alpha + 1)) and
    M_W = C_p rho a U(H)^2 c^2 / 2 (1 / (2 alpha + 2) - 1 / (2 (2 alpha + 1))).
    """
    a2 = 2.0 * params.alpha
    q = 0.5 * params.pressure_coefficient * params.air_density * params.width * \
        params.mean_speed ** 2
    c = params.height
    return np.array([q * c / (a2 + 1.0), q * c * c * (1.0 / (a2 + 2.0) - 0.5 / (a2 + 1.0))])


class ConvergedWindLoad:
    """
    [W, M_W] [N, N m] with the converged spectra, without a field.

    The fluctuation is :class:`DirectWindLoad`'s, plus the static mean load when
    ``params.include_mean``; there is no field, so no quadratic term.
    """

    def __init__(self, params: WindParameters, rate: float, rng: np.random.Generator) -> None:
        if params.include_quadratic:
            raise ValueError("the quadratic term needs the field: use wind.WindLoad")
        self.params = params
        self.direct = DirectWindLoad(params, rate, rng)
        self._static = mean_loads(params) if params.include_mean else np.zeros(2)

    def next_block(self, n: int) -> NDArray[np.float64]:
        """Return the next n samples of [W, M_W], shape (n, 2)."""
        return self.direct.next_block(n) + self._static


def check_memory(params: WindParameters, rate: float) -> None:
    """
    Refuse (ConfigError) a wind generator that would not fit in memory at ``rate``.

    The direct generator's kernel, or the chain field's blocks (the factor field's
    at most 200 strips are bounded by the configuration).
    """
    if not params.include_quadratic:
        DirectWindLoad.check(params, rate)
    elif params.heights > FACTOR_MAX_HEIGHTS:
        chain_memory(params, rate)


def wind_load(params: WindParameters, rate: float, rng: np.random.Generator
              ) -> ConvergedWindLoad | WindLoad:
    """
    The wind load generator of a scenario.

    Without the quadratic term (the paper's linearisation, the default) the two
    channels come directly from their converged spectra; with it, from the field at
    the N heights (:class:`~building_vibration.wind.WindLoad`), whose linear part has
    the spectra of the N-strip quadrature (:func:`~building_vibration.wind.
    force_spectra`); above FACTOR_MAX_HEIGHTS strips the field is the calibrated chain
    (:class:`~building_vibration.wind_chain.ChainField`), whose loads are the converged
    ones.
    """
    if params.include_quadratic:
        if params.heights > FACTOR_MAX_HEIGHTS:
            return WindLoad(params, rate, rng, ChainField(params, rate, rng, load_spectra))
        return WindLoad(params, rate, rng)
    return ConvergedWindLoad(params, rate, rng)


#: the strip counts ``wind.heights = 0`` chooses from, and what it asks of them: the load
#: spectra of the strips within FIELD_TOLERANCE of the converged ones from FIELD_LOWEST_HZ
#: to the Nyquist frequency
FIELD_HEIGHTS = (10, 20, 40, 80, 160)
FIELD_TOLERANCE = 0.01
FIELD_LOWEST_HZ = 0.003


def _errors(g: NDArray[np.float64], converged: NDArray[np.float64]) -> NDArray[np.float64]:
    """Relative errors (len, 3) of spectra's G_WW, G_MM, G_WM (the last of sqrt(WW MM))."""
    scale = np.sqrt(converged[:, 0, 0] * converged[:, 1, 1])
    return np.stack([g[:, 0, 0] / converged[:, 0, 0] - 1, g[:, 1, 1] / converged[:, 1, 1] - 1,
                     (g[:, 0, 1] - converged[:, 0, 1]) / scale], axis=1)


def field_heights(params: WindParameters, rate: float) -> int:
    """
    The fewest strips of :data:`FIELD_HEIGHTS` whose load spectra are converged enough.

    Their G_WW, G_MM and G_WM (strip-averaged coherence, :func:`building_vibration.wind.
    force_spectra`) within :data:`FIELD_TOLERANCE` of the converged integrals at 40
    frequencies from :data:`FIELD_LOWEST_HZ` to rate / 2.  Raises ConfigError when even
    the most strips fall short.
    """
    n = np.geomspace(FIELD_LOWEST_HZ, max(rate / 2.0, 10 * FIELD_LOWEST_HZ), 40)
    converged, _ = integrate_load_spectra(params, n, GRID_POINTS)
    worst = math.inf
    for heights in FIELD_HEIGHTS:
        strips = force_spectra(dataclasses.replace(params, heights=heights), n)
        worst = float(np.abs(_errors(strips, converged)).max())
        if worst <= FIELD_TOLERANCE:
            return heights
    raise ConfigError(f"wind.heights = 0: even {FIELD_HEIGHTS[-1]} strips leave the field's "
                      f"load spectra {worst:.1%} from the converged ones (allowed "
                      f"{FIELD_TOLERANCE:.0%}); set wind.heights (at most 2000)")


def discretisation(params: WindParameters, rate: float, frequencies_hz: ArrayLike) -> dict:
    """
    The generator a wind uses and the error of its load spectra at given frequencies.

    The error is the generated spectra's relative difference from the converged ones
    (G_WM's relative to sqrt(G_WW G_MM)):
    the kernel truncation of the direct generator (which does not depend on the rate,
    so it is evaluated at a rate just above twice the highest frequency asked), or the
    N-strip quadrature of the field.  For reports such as ``model --json``, at the
    eigenfrequencies; a frequency at or above the stream's Nyquist frequency (which the
    stream does not hold) gets None.
    """
    asked = np.atleast_1d(np.asarray(frequencies_hz, float))
    # a stream at ``rate`` holds nothing at or above its Nyquist frequency: no error there
    n = asked[asked < rate / 2]
    # 8 Gauss points a panel, checked against 6: on the reference building 1e-11 from
    # a rule of 16, the estimate about 1e-9, in 40 % of the time of 12 against 8
    converged, quadrature = integrate_load_spectra(params, n if len(n) else asked[:1],
                                                   points=8, coarse=6)
    if params.include_quadratic and params.heights > FACTOR_MAX_HEIGHTS:
        calibration = calibrate(params, rate / 2.0, load_spectra)
        generated = chain_loads(params, n, calibration.at(n))
        out: dict = {"generator": "chain", "description": (
            f"the field over {params.heights} strips of {params.strip:.4g} m (their "
            f"averages) by an AR(1) chain along the height calibrated to the converged "
            f"loads, needed by the quadratic term; W and M_W by the sum over the strips")}
    elif params.include_quadratic:
        generated = force_spectra(params, n)
        out = {"generator": "field", "description": (
            f"the field over {params.heights} strips of {params.strip:.4g} m (their "
            f"averages, with the strip-averaged coherence), needed by the quadratic term; "
            f"W and M_W by the sum over the strips")}
    else:
        highest = float(n.max()) if len(n) else 0.0
        low = DirectWindLoad(params, min(rate, max(1.0, 4.0 * highest)),
                             np.random.default_rng(0))
        generated = low.realised_spectra(n)
        kernel_s = kernel_length(params.load_kernel_duration, rate) / rate
        out = {"generator": "direct", "kernel_s": kernel_s, "description": (
            "W and M_W directly from their converged 2 x 2 spectra (FIR kernel of "
            f"{kernel_s:.6g} s)")}
    error = _errors(generated, converged[:len(n)])

    out["converged_spectra_error"] = float(quadrature.max())
    rows: list[dict] = [
        {"frequency_hz": float(f), "error_ww": float(e[0]), "error_mm": float(e[1]),
         "error_wm": float(e[2])} for f, e in zip(n, error)]
    rows += [{"frequency_hz": float(f), "error_ww": None, "error_mm": None,
              "error_wm": None} for f in asked[asked >= rate / 2]]
    out["at_frequencies"] = rows
    return out
