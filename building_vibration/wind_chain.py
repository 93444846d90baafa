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
The wind field at many strips: an AR(1) chain along the height, calibrated to the loads.

Above :data:`~building_vibration.wind.FACTOR_MAX_HEIGHTS` strips the Cholesky factor of
the strip coherence (:class:`~building_vibration.wind.WindField`) costs too much memory
and set-up (N = 1000 at 1 kHz: about 2 GB of factor diagonals, tens of minutes).  Here
the field is generated one strip after the other, at every frequency n:

    X_1 = E_1,   X_i = rho_i X_(i-1) + sqrt(1 - rho_i^2) E_i,   U'_i = s_i X_i

E_i independent unit white noise, s_i^2 = G_U(z_i, n) D_i(n) the variance of strip i's
average (D_i the strip-averaged coherence on the diagonal, :func:`~building_vibration.
wind.strip_coherence`), and rho_i the correlation with the strip below.  Strips m apart
are then correlated by the product of the m rho's between them: a Markov coherence,
which the paper's (the mean of the two heights' speeds in its decay) is not, and the
strip averages of even a uniform wind are not Markov either; with rho_i the strips'
own neighbour correlation c_i, the loads of 1000 strips were up to 47 % too high.  So
rho_i = c_i^gamma_i with gamma_i = exp(t0 + t1 zeta_i + t2 zeta_i^2), zeta_i the
height of the pair's boundary over c minus 1/2, and the three t(n) are solved, on a
logarithmic frequency grid, so that the chain's G_WW, G_MM and G_WM equal the
converged integrals over the height (:mod:`building_vibration.wind_loads`); between
grid points t(n) is interpolated linearly in log n.  Every strip keeps the variance of
its average exactly and the loads are those of the paper; what is not the paper's is
the coherence of strips far apart, which is the chain's product (docs/excitation.md).

Streaming: blocks of B samples by overlap-save with windows of 2 B samples, the chain
run on the window's spectrum one strip after the other (O(N) per frequency, nothing
of size N x N stored), each strip's spectrum multiplied by its amplitude and a delay
of B / 2 samples.  The white noise of each (block, strip group) is drawn from its own
SeedSequence child, so the window's earlier half is drawn again instead of kept:
memory is one output block (B x N) and one group's window, not the noise history.
The zero-phase kernels are not truncated explicitly: whatever of a kernel lies
outside its B-sample span wraps around; :meth:`ChainBand.leakage` computes that share
of the loads' kernels exactly (below 1e-4 of their energy on the reference building).
"""

from __future__ import annotations

import functools
import math
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from building_vibration.fields import ConfigError
from building_vibration.fir import irfft, kernel_length, rfft, take_rows
from building_vibration.wind import (
    FACTOR_MAX_HEIGHTS,
    HIGH_BAND_KERNEL,
    LOW_BAND_RATE,
    SPLIT_RATE,
    WindField,
    WindParameters,
    _Upsampled,
    crossover_weights,
    force_weights,
    psd_at,
    strip_variance_factor,
)

__all__ = ["ChainField", "ChainBand", "Calibration", "calibrate", "chain_loads",
           "chain_coefficients", "CALIBRATION_TOLERANCE", "CHAIN_HIGH_WINDOW",
           "chain_memory"]

#: the calibrated chain's G_WW, G_MM, G_WM at the grid's frequencies are within this
#: (relative; G_WM to sqrt(G_WW G_MM)) of the converged ones, or the wind is refused
CALIBRATION_TOLERANCE = 1e-3
CALIBRATION_PER_DECADE = 8
CALIBRATION_LOWEST_HZ = 1e-4
#: the high band's block [s] (its kernels are a few seconds long above the crossover;
#: the output block, B x N samples, is most of the memory at N = 1000)
CHAIN_HIGH_WINDOW = min(20.0, HIGH_BAND_KERNEL)
#: strips transformed together (one group's window: 2 B x COLUMNS samples)
COLUMNS = 50
#: memory of a chain field per strip and sample of the high band's block (its output,
#: the low band's interpolation blocks, temporaries) [bytes]; refused above the limit
CHAIN_BYTES_PER_SAMPLE = 40
CHAIN_MEMORY_LIMIT = 4e9

Converged = Callable[[WindParameters, NDArray[np.float64]], NDArray[np.float64]]


def chain_coefficients(p: WindParameters, n: ArrayLike, theta: NDArray[np.float64],
                       lo: int = 0, hi: int | None = None
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                  NDArray[np.float64]]:
    """
    The chain at frequencies n for strips lo..hi - 1: (s, rho, sqrt(1 - rho^2)), (F, C).

    ``theta`` (F, 3) holds the calibration t0, t1, t2 at each frequency.  s is the
    standard deviation density of the strip's average (sqrt(G_U D)), rho its
    correlation with the strip below (0 for the first strip): c^gamma, c the two
    strips' own correlation, (1 - e^(-x))^2 / x^2 / sqrt(D_(i-1) D_i), x = k dz (the
    strip-averaged coherence of neighbours, :func:`~building_vibration.wind.
    strip_coherence`, in one exponential).
    """
    n = np.atleast_1d(np.asarray(n, float))[:, None]
    hi = p.heights if hi is None else hi
    first = max(lo - 1, 0)
    z = p.z[first:hi]
    u = p.mean_profile(z)
    kdz = p.coherence_decay * p.strip
    diag = strip_variance_factor(n * (kdz / u)[None])
    x = n * (kdz / (0.5 * (u[1:] + u[:-1])))[None]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(x > 0, -np.expm1(-x) / np.where(x > 0, x, 1.0), 1.0)
        log_c = np.minimum(2.0 * np.log(ratio) - 0.5 * np.log(diag[:, 1:] * diag[:, :-1]), 0.0)
    zeta = 0.5 * (z[1:] + z[:-1]) / p.height - 0.5
    gamma = np.exp(theta[:, :1] + theta[:, 1:2] * zeta[None] + theta[:, 2:3] * zeta[None] ** 2)
    log_rho = gamma * log_c
    if lo == 0:
        log_rho = np.concatenate([np.full((len(n), 1), -np.inf), log_rho], axis=1)
    else:
        diag = diag[:, 1:]
    s = np.sqrt(psd_at(p, z[None, len(z) - diag.shape[1]:], n) * diag)
    rho = np.exp(log_rho)
    return s, rho, np.sqrt(-np.expm1(2.0 * log_rho))


def chain_loads(p: WindParameters, n: ArrayLike, theta: NDArray[np.float64],
                weights: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """
    One-sided spectra of ``weights`` @ chain at frequencies n, (F, A, A).

    By the recursion F_j = rho_j (F_(j-1) + a_(j-1)) of the sums over the strips below
    (O(N) per frequency); ``weights`` (A, N) default to those of W and M_W.
    """
    n = np.atleast_1d(np.asarray(n, float))
    w = np.stack(force_weights(p)) if weights is None else np.atleast_2d(weights)
    out = np.empty((len(n), len(w), len(w)))
    for start in range(0, len(n), 2048):   # memory: (frequencies x N) a few at a time
        part = slice(start, start + 2048)
        s, rho, _ = chain_coefficients(p, n[part], theta[part])
        a = w[:, None, :] * s[None]                          # (A, F, N)
        g = np.einsum("afi,bfi->fab", a, a)
        below = np.zeros(a.shape[:2])
        for j in range(1, p.heights):
            below = rho[None, :, j] * (below + a[:, :, j - 1])
            cross = np.einsum("af,bf->fab", below, a[:, :, j])
            g += cross + cross.transpose(0, 2, 1)
        out[part] = g
    return out


def _relative_errors(g: NDArray[np.float64], target: NDArray[np.float64]
                     ) -> NDArray[np.float64]:
    scale = np.sqrt(target[:, 0, 0] * target[:, 1, 1])
    return np.stack([g[:, 0, 0] / target[:, 0, 0] - 1.0, g[:, 1, 1] / target[:, 1, 1] - 1.0,
                     (g[:, 0, 1] - target[:, 0, 1]) / scale], axis=1)


class Calibration:
    """t(n) of the chain on a logarithmic grid, and its errors there (F, 3)."""

    def __init__(self, grid: NDArray[np.float64], theta: NDArray[np.float64],
                 errors: NDArray[np.float64]) -> None:
        self.grid, self.theta, self.errors = grid, theta, errors

    def at(self, n: ArrayLike) -> NDArray[np.float64]:
        """t0, t1, t2 at frequencies n (linear in log n; the end values beyond the grid)."""
        n = np.atleast_1d(np.asarray(n, float))
        x = np.log(np.clip(n, self.grid[0], self.grid[-1]))
        lg = np.log(self.grid)
        return np.stack([np.interp(x, lg, t) for t in self.theta.T], axis=1)


def calibrate(p: WindParameters, highest: float, converged: Converged,
              iterations: int = 40) -> Calibration:
    """
    Solve t(n) so that the chain's loads are the converged ones, up to ``highest`` Hz.

    Damped Gauss-Newton per grid frequency (finite-difference Jacobian of the three
    relative errors).  Raises ConfigError when an error stays above
    :data:`CALIBRATION_TOLERANCE`.
    """
    top = max(highest, 10 * CALIBRATION_LOWEST_HZ)
    grid = np.geomspace(CALIBRATION_LOWEST_HZ, top, int(math.ceil(
        math.log10(top / CALIBRATION_LOWEST_HZ) * CALIBRATION_PER_DECADE)) + 1)
    target = converged(p, grid)
    theta = np.zeros((len(grid), 3))
    error = _relative_errors(chain_loads(p, grid, theta), target)
    step_h = 1e-5
    for _ in range(iterations):
        if np.abs(error).max() < 1e-7:
            break
        jac = np.empty((len(grid), 3, 3))
        for q in range(3):
            moved = theta.copy()
            moved[:, q] += step_h
            jac[:, :, q] = (_relative_errors(chain_loads(p, grid, moved), target) - error) / step_h
        normal = np.einsum("fkq,fkr->fqr", jac, jac) + 1e-9 * np.eye(3)
        step = np.linalg.solve(normal, -np.einsum("fkq,fk->fq", jac, error)[..., None])[..., 0]
        trial = theta + np.clip(step, -1.0, 1.0)
        trial_error = _relative_errors(chain_loads(p, grid, trial), target)
        better = np.abs(trial_error).max(axis=1) < np.abs(error).max(axis=1)
        theta[better], error[better] = trial[better], trial_error[better]
        if not better.any():
            break
    worst = float(np.abs(error).max())
    if not worst <= CALIBRATION_TOLERANCE:
        raise ConfigError(f"wind.heights = {p.heights}: the chain's loads could not be "
                          f"calibrated to the converged ones within "
                          f"{CALIBRATION_TOLERANCE:.1%} (worst {worst:.2g}); use at most "
                          f"{FACTOR_MAX_HEIGHTS} strips (the factor generator)")
    return Calibration(grid, theta, error)


@functools.lru_cache(maxsize=8)
def _calibration(p: WindParameters, highest: float, converged: Converged) -> Calibration:
    """:func:`calibrate`, once per wind and rate in a process (an ensemble's realisations)."""
    return calibrate(p, highest, converged)


def chain_memory(p: WindParameters, rate: float) -> float:
    """
    The estimated peak memory of a chain field [bytes], after checking that it fits.

    Raises ConfigError (before anything is allocated) above :data:`CHAIN_MEMORY_LIMIT`.
    """
    window = p.spectrum_kernel_duration + p.coherence_kernel_duration
    if rate < SPLIT_RATE:
        samples = kernel_length(window, rate)
    else:   # the high band's blocks, and the low band's at about LOW_BAND_RATE
        factor = int(rate // LOW_BAND_RATE)
        samples = kernel_length(CHAIN_HIGH_WINDOW, rate) + kernel_length(window, rate / factor)
    need = CHAIN_BYTES_PER_SAMPLE * p.heights * samples
    if need > CHAIN_MEMORY_LIMIT:
        raise ConfigError(f"wind.heights = {p.heights} at {rate:g} Hz: the field would "
                          f"need about {need / 1e9:.1f} GB (allowed "
                          f"{CHAIN_MEMORY_LIMIT / 1e9:.0f} GB); use fewer strips, a "
                          f"lower rate or shorter kernels")
    return need


class ChainBand:
    """
    One band of the chain field at one rate (blocks of ``window`` seconds).

    ``weight(n)`` multiplies the amplitude (the crossover); the band carries weight^2
    times the chain's cross-spectral matrix.
    """

    def __init__(self, params: WindParameters, rate: float, seed: np.random.SeedSequence,
                 window: float, calibration: Calibration,
                 weight: Callable[[ArrayLike], NDArray[np.float64]] | None = None) -> None:
        self.params, self.rate, self._seed = params, float(rate), seed
        self.block = kernel_length(window, rate)
        b = self.block
        # the window's rfft grid
        self._f = np.arange(b + 1, dtype=np.float64) * np.float64(self.rate / (2 * b))
        self._theta = calibration.at(self._f)
        gain = np.sqrt(self.rate / 2.0) * (np.ones_like(self._f) if weight is None
                                           else weight(self._f))
        # a delay of half the block (whole samples) centres the zero-phase kernels in it
        self._gain = gain * np.exp(-2j * np.pi * np.arange(b + 1) * (b // 2) / (2 * b))
        self._index = 0
        self._buffer = np.zeros((0, params.heights))

    @property
    def blocks(self) -> tuple[int, ...]:
        """The band's internal block length [samples at its rate]."""
        return (self.block,)

    def _noise(self, block: int, lo: int, hi: int) -> NDArray[np.float64]:
        child = np.random.SeedSequence(self._seed.entropy,
                                       spawn_key=self._seed.spawn_key + (block, lo))
        return np.random.Generator(np.random.PCG64(child)).standard_normal((self.block, hi - lo))

    def _produce(self) -> NDArray[np.float64]:
        b, p = self.block, self.params
        k = self._index
        self._index += 1
        out = np.empty((b, p.heights))
        carry = np.zeros(b + 1, complex)
        for lo in range(0, p.heights, COLUMNS):
            hi = min(lo + COLUMNS, p.heights)
            spec = rfft(np.concatenate([self._noise(k, lo, hi), self._noise(k + 1, lo, hi)]),
                        axis=0)
            s, rho, fresh = chain_coefficients(p, self._f, self._theta, lo, hi)
            for j in range(hi - lo):
                carry = rho[:, j] * carry + fresh[:, j] * spec[:, j]
                spec[:, j] = carry * s[:, j]
            spec *= self._gain[:, None]
            out[:, lo:hi] = irfft(spec, n=2 * b, axis=0)[b:]
        return out

    def next_block(self, n: int) -> NDArray[np.float64]:
        """The next n samples, shape (n, N)."""
        out, self._buffer = take_rows(self._buffer, int(n), self._produce)
        return out

    def realised_spectra(self, weights: NDArray[np.float64]
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(f, G) of ``weights`` @ band at its window's frequencies (what the blocks keep)."""
        f, g, _ = self.kernel_spectra(weights)
        return f, g

    def kernel_spectra(self, weights: NDArray[np.float64]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                  NDArray[np.float64]]:
        """
        The loads' spectra from the kernels' kept taps, and the share that wraps around.

        The load a @ band is sum_j g_j * E_j with g_j = sqrt(1 - rho_j^2) B_j,
        B_j = a_j s_j + rho_(j+1) B_(j+1) (the strips above j), computed on the window's
        frequencies (O(N) per frequency).  Every output sample takes at least the first
        B taps of g_j's periodic kernel exactly; what lies beyond wraps around the
        window.  Returns (f, G (F, A, A) of the first B taps, exact at the frequencies
        f = m rate / (2 B), and the wrapped share of each load's kernel energy (A,)).
        """
        b, p = self.block, self.params
        a = np.atleast_2d(weights)
        g = np.zeros((b + 1, len(a), len(a)))
        inside, total = np.zeros(len(a)), np.zeros(len(a))
        above = np.zeros((len(a), b + 1), complex)
        for hi in range(p.heights, 0, -COLUMNS):
            lo = max(hi - COLUMNS, 0)
            s, rho, fresh = chain_coefficients(p, self._f, self._theta, lo, hi)
            kernels = np.empty((len(a), b + 1, hi - lo), complex)
            for j in range(hi - lo - 1, -1, -1):
                above = a[:, lo + j, None] * s[None, :, j] + above
                kernels[:, :, j] = fresh[None, :, j] * above
                above = rho[None, :, j] * above
            h = irfft(kernels * self._gain[None, :, None], n=2 * b, axis=1)
            kept = (h[:, :b] ** 2).sum(axis=1)
            inside += kept.sum(axis=1)
            total += (h ** 2).sum(axis=(1, 2))
            v = rfft(h[:, :b], n=2 * b, axis=1)
            g += np.einsum("afc,bfc->fab", v, np.conj(v)).real * (2.0 / self.rate)
        return self._f, g, 1.0 - inside / total


class ChainField(WindField):
    """
    Continuous stream of the turbulent field over N strips by the calibrated chain [m/s].

    The interface and the two bands of :class:`~building_vibration.wind.WindField`
    (from :data:`~building_vibration.wind.SPLIT_RATE` up: a low band at about
    :data:`~building_vibration.wind.LOW_BAND_RATE` Hz with blocks of the spectrum and
    coherence kernels' lengths together, a high band at the full rate with blocks of
    :data:`CHAIN_HIGH_WINDOW`), each generated by :class:`ChainBand`.

    Parameters
    ----------
    params : WindParameters
    rate : float
        Sample rate [Hz].
    rng : numpy.random.Generator
        The only source of randomness (four integers of it seed the bands' noise).
    converged : callable
        ``converged(params, n)``: the converged [W, M_W] spectra (F, 2, 2) the chain is
        calibrated to (:func:`building_vibration.wind_loads.load_spectra`).
    """

    def __init__(self, params: WindParameters, rate: float, rng: np.random.Generator,
                 converged: Converged) -> None:
        self.params, self.rate = params, float(rate)
        chain_memory(params, self.rate)
        self.calibration = _calibration(params, self.rate / 2.0, converged)
        seed = np.random.SeedSequence([int(v) for v in rng.integers(0, 2 ** 63, size=4)])
        low_seed, high_seed = seed.spawn(2)
        window = params.spectrum_kernel_duration + params.coherence_kernel_duration
        if self.rate < SPLIT_RATE:
            self._low = None
            self._high = ChainBand(params, self.rate, high_seed, window, self.calibration)
            self._chain_bands = [self._high]
            return
        factor = int(self.rate // LOW_BAND_RATE)
        low = ChainBand(params, self.rate / factor, low_seed, window, self.calibration,
                        lambda n: crossover_weights(n)[0])
        self._low = _Upsampled(low, factor)
        self._high = ChainBand(params, self.rate, high_seed, CHAIN_HIGH_WINDOW,
                               self.calibration, lambda n: crossover_weights(n)[1])
        self._chain_bands = [self._high, low]

    def leakage(self) -> float:
        """The largest share of W's or M_W's kernel energy that wraps around (all bands)."""
        weights = np.stack(force_weights(self.params))
        return float(max(band.kernel_spectra(weights)[2].max() for band in self._chain_bands))
