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
Running power spectral density estimation (Welch) and what is read off it.

:class:`RunningWelch` accepts samples in blocks of any size and keeps a Welch average
of the one-sided PSD per Hz of several channels: a window (Hann by default), a segment
length and an overlap; cumulative averaging (all segments weighted equally) or
exponential forgetting (each new segment weighted ``1 - forgetting``).  It also gives
the estimate's equivalent degrees of freedom, used by :func:`fidelity` to count the
bins inside the chi-square band around an exact PSD (docs/verification.md).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["RunningWelch", "identify_peaks", "fidelity", "AVERAGING"]

AVERAGING = ("cumulative", "exponential")


def _window(spec: str, length: int) -> NDArray[np.float64]:
    """A scipy.signal window from "name" or "name,parameter,..." (e.g. "kaiser,8.6")."""
    import scipy.signal  # (imports here, not at start-up: 0.3 s)
    name, *given = [part.strip() for part in str(spec).split(",")]
    try:
        params = [float(v) for v in given]
    except ValueError:
        raise ValueError(f"window {spec!r}: the parameters after the name must be numbers "
                         f"(e.g. kaiser,8.6)") from None
    try:
        return np.asarray(scipy.signal.get_window((name, *params) if params else name,
                                                  length), dtype=np.float64)
    except (ValueError, TypeError) as exc:
        if "must have parameters" in str(exc) or "needs one or more parameters" in str(exc):
            raise ValueError(f"window {name!r} needs a parameter: give it as "
                             f"'{name},<value>' (e.g. kaiser,8.6)") from None
        raise ValueError(f"window {spec!r} is not a scipy.signal window (a name such as "
                         f"hann, hamming, boxcar, or name,parameter such as kaiser,8.6)"
                         ) from None


class RunningWelch:
    """
    Welch PSD of several channels, updated as samples arrive.

    Parameters
    ----------
    rate : float
        Sample rate [Hz].
    channels : int
        Number of channels.
    segment_length : int
        Samples per segment (>= 8).
    overlap : float
        Fraction of a segment shared with the next, in [0, 1).
    window : str
        A ``scipy.signal.get_window`` name ("hann", "hamming", "boxcar", ...), or a name
        and its parameters separated by commas ("kaiser,8.6", "tukey,0.25").
    averaging : str
        "cumulative" or "exponential".
    forgetting : float
        Weight kept by the old average at each new segment (exponential), in (0, 1).

    Raises
    ------
    ValueError
        For a parameter outside its range, with its name and the allowed values.
    """

    def __init__(self, rate: float, channels: int, *, segment_length: int = 1024,
                 overlap: float = 0.5, window: str = "hann", averaging: str = "cumulative",
                 forgetting: float = 0.98) -> None:
        if int(segment_length) != segment_length or segment_length < 8:
            raise ValueError(f"segment_length must be an integer >= 8, got {segment_length}")
        if not 0 <= overlap < 1:
            raise ValueError(f"overlap must be in [0, 1), got {overlap}")
        if averaging not in AVERAGING:
            raise ValueError(f"averaging must be one of {', '.join(AVERAGING)}, got "
                             f"{averaging!r}")
        if not 0 < forgetting < 1:
            raise ValueError(f"forgetting must be in (0, 1), got {forgetting}")
        self._window = _window(window, int(segment_length))
        self.rate, self.channels = float(rate), int(channels)
        self.segment_length = int(segment_length)
        self.step = max(1, int(round(self.segment_length * (1 - overlap))))
        self.averaging, self.forgetting = averaging, float(forgetting)
        self._scale = 2.0 / (self.rate * np.sum(self._window ** 2))
        self._pending = np.zeros((0, self.channels))
        self._sum = np.zeros((self.segment_length // 2 + 1, self.channels))
        self._segments = 0
        self._weight = 0.0  # sum of segment weights (exponential) or count (cumulative)
        self._weight_sq = 0.0

    @property
    def frequency_hz(self) -> NDArray[np.float64]:
        """Frequency axis of the estimate [Hz]."""
        return np.fft.rfftfreq(self.segment_length, 1.0 / self.rate).astype(np.float64)

    @property
    def segments(self) -> int:
        """Number of segments averaged so far."""
        return self._segments

    def add(self, samples: NDArray[np.float64]) -> int:
        """Add samples (n, channels); returns the number of segments completed."""
        samples = np.asarray(samples, float).reshape(-1, self.channels)
        data = np.concatenate([self._pending, samples])
        done = 0
        start = 0
        while start + self.segment_length <= len(data):
            seg = data[start:start + self.segment_length]
            seg = seg - seg.mean(axis=0)
            spec = np.abs(np.fft.rfft(seg * self._window[:, None], axis=0)) ** 2 * self._scale
            spec[0] /= 2.0
            if self.segment_length % 2 == 0:
                spec[-1] /= 2.0
            if self.averaging == "cumulative":
                self._sum += spec
                self._weight += 1.0
                self._weight_sq += 1.0
            else:
                lam = self.forgetting
                self._sum = lam * self._sum + (1 - lam) * spec
                self._weight = lam * self._weight + (1 - lam)
                self._weight_sq = lam ** 2 * self._weight_sq + (1 - lam) ** 2
            self._segments += 1
            done += 1
            start += self.step
        self._pending = data[start:]
        return done

    def restart(self) -> None:
        """
        Drop the samples of the segment in progress (a gap in the stream).

        The next segment starts with the next sample, so no segment spans a gap.
        """
        self._pending = np.zeros((0, self.channels))

    def estimate(self) -> NDArray[np.float64]:
        """Current PSD estimate, shape (bins, channels) [unit^2/Hz] (zeros before any)."""
        if self._weight == 0:
            return np.zeros_like(self._sum)
        return self._sum / self._weight

    def expected(self, exact: Callable[[NDArray[np.float64]], NDArray[np.float64]],
                 oversampling: int = 32) -> NDArray[np.float64]:
        """
        What this estimator returns on average for a process of known PSD.

        The Welch estimate is the true PSD smoothed by the window's spectral kernel
        K(f) = |sum_n w_n exp(-2 pi i f n / fs)|^2 / (fs sum w^2) (integral 1 over a
        period), leakage included:
        E[G_hat(f)] = 2 int S(nu) K(f - nu) d nu with S the two-sided PSD, here as a
        circular convolution on a grid ``oversampling`` times finer than the bins.
        A steep spectrum (a displacement response) is leakage-dominated at high
        frequency, so this, not the raw PSD, is what estimates should be compared with.

        Parameters
        ----------
        exact : callable
            exact(f) -> (len(f), channels) one-sided PSD per Hz on [0, fs/2].
        oversampling : int
            Fine-grid points per bin.

        Returns
        -------
        (bins, channels) ndarray
        """
        m = self.segment_length * oversampling
        fine = np.fft.rfftfreq(m, 1.0 / self.rate).astype(np.float64)
        one_sided = np.asarray(exact(fine), dtype=np.float64).reshape(len(fine), -1)
        two_sided = np.concatenate([one_sided, one_sided[1:m - len(fine) + 1][::-1]]) / 2.0
        kernel = np.abs(np.fft.fft(self._window, m)) ** 2 / (self.rate * np.sum(self._window ** 2))
        d_nu = self.rate / m
        conv = np.fft.ifft(np.fft.fft(two_sided, axis=0)
                           * np.fft.fft(kernel)[:, None], axis=0).real * d_nu
        return 2.0 * conv[: m // 2 + 1: oversampling][: self.segment_length // 2 + 1]

    @property
    def degrees_of_freedom(self) -> float:
        """
        Equivalent chi-square degrees of freedom of each bin of the estimate.

        Cumulative Hann, 50 % overlap: 36 K^2 / (19 K - 1) (Percival & Walden 1993);
        other cases: 2 K_eff, with K_eff = (sum w)^2 / sum w^2 the effective number of
        segments (exponential forgetting), reduced by the overlap correlation factor
        of the Hann case when the overlap is 50 %.
        """
        if self._segments == 0:
            return 0.0
        k_eff = self._weight ** 2 / self._weight_sq
        half = abs(self.step - self.segment_length / 2) < 1
        if half and self.averaging == "cumulative":
            return 36.0 * k_eff ** 2 / (19.0 * k_eff - 1.0) if k_eff > 1 else 2.0
        return 2.0 * k_eff * (36.0 / 38.0 if half else 1.0)


def identify_peaks(frequency_hz: NDArray[np.float64], psd: NDArray[np.float64], *,
                   count: int = 3, f_min: float = 0.0) -> NDArray[np.float64]:
    """
    Frequencies of the ``count`` most prominent local maxima of a PSD [Hz].

    Prominence is measured on the log PSD, so a weak peak on a steep background still
    counts.  Fewer are returned when fewer peaks exist above ``f_min``.
    """
    f = np.asarray(frequency_hz, float)
    g = np.asarray(psd, float)
    sel = f >= f_min
    if np.count_nonzero(g[sel] > 0) < 3:
        return np.zeros(0)
    logg = np.log(np.maximum(g, np.max(g) * 1e-300 + 1e-300))
    import scipy.signal
    idx, props = scipy.signal.find_peaks(logg[sel], prominence=0.0)
    if idx.size == 0:
        return np.zeros(0)
    order = np.argsort(props["prominences"])[::-1][:count]
    return np.sort(f[sel][idx[order]])


def fidelity(estimate: NDArray[np.float64], exact: NDArray[np.float64], dof: float, *,
             alpha: float = 0.01) -> float:
    """
    Fraction of bins where the estimate lies in the (1 - alpha) chi-square band.

    Bins where the exact PSD is zero (DC of a drift-free process, say) are skipped;
    NaN when there is nothing to compare.
    """
    exact = np.asarray(exact, float)
    estimate = np.asarray(estimate, float)
    ok = exact > 0
    if dof <= 0 or not ok.any():
        return math.nan
    import scipy.stats
    lo, hi = scipy.stats.chi2.ppf([alpha / 2, 1 - alpha / 2], dof) / dof
    ratio = estimate[ok] / exact[ok]
    return float(np.mean((ratio >= lo) & (ratio <= hi)))
