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
Streaming FIR filters of white noise: the seam-free generators of the wind.

A stationary Gaussian process of a given (cross-)spectrum is white noise convolved
with a kernel whose response is a square root of the spectrum.  :func:`causal_kernel`
turns a zero-phase response into a causal, tapered kernel (a delay of half its
length) and :class:`OverlapSave` convolves a stream with it block by block, exactly:
consecutive blocks join without a seam and the output never repeats.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["kernel_length", "causal_kernel", "OverlapSave", "FFT_WORKERS", "fft_workers",
           "take_rows", "rfft", "irfft", "next_fast_length", "NUMPY_COLUMNS"]


class _Workers:
    value = -1   # all cores: one live stream generates its bursts faster


#: threads of the generators' FFTs (scipy.fft ``workers``; -1: all cores)
FFT_WORKERS = _Workers()


@contextlib.contextmanager
def fft_workers(count: int) -> Iterator[None]:
    """
    Run the generators' FFTs on ``count`` threads inside the block.

    An ensemble parallelises over realisations, so each realisation takes one thread.
    """
    previous, FFT_WORKERS.value = FFT_WORKERS.value, int(count)
    try:
        yield
    finally:
        FFT_WORKERS.value = previous


#: transforms of at most this many columns are numpy's (the same pocketfft, the same
#: bits - tested - and no threads to gain); wider ones are scipy.fft's on FFT_WORKERS
#: threads (twice as fast for 40 columns on 2 cores), imported at the first one: its
#: import costs 0.3-0.6 s, more than a model report's whole computation
NUMPY_COLUMNS = 4


def _narrow(x: NDArray[Any], axis: int) -> bool:
    return x.ndim == 0 or x.size <= NUMPY_COLUMNS * max(x.shape[axis], 1) or \
        FFT_WORKERS.value == 1


def rfft(x: NDArray[np.float64], n: int | None = None, axis: int = 0
         ) -> NDArray[np.complex128]:
    """The real FFT along ``axis`` (numpy's or scipy.fft's, see NUMPY_COLUMNS)."""
    if _narrow(np.asarray(x), axis):
        return np.fft.rfft(x, n=n, axis=axis)
    import scipy.fft
    return scipy.fft.rfft(x, n=n, axis=axis, workers=FFT_WORKERS.value)


def irfft(x: NDArray[Any], n: int, axis: int = 0) -> NDArray[np.float64]:
    """The inverse real FFT along ``axis`` (numpy's or scipy.fft's, see NUMPY_COLUMNS)."""
    if _narrow(np.asarray(x), axis):
        return np.fft.irfft(x, n=n, axis=axis)
    import scipy.fft
    return scipy.fft.irfft(x, n=n, axis=axis, workers=FFT_WORKERS.value)


def next_fast_length(target: int) -> int:
    """
    The smallest 2^a 3^b 5^c >= target: scipy.fft.next_fast_len(target, real=True).

    Here (a few loops) so that building a configuration does not import scipy.fft.
    """
    target = int(target)
    if target <= 6:
        return max(target, 1)
    best = 1 << (target - 1).bit_length()  # the next power of two
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            # the least power of two taking p35 to the target or above
            quotient = -(-target // p35)
            candidate = p35 << (quotient - 1).bit_length()
            best = min(best, candidate)
            p35 *= 3
        p5 *= 5
    return best


def kernel_length(duration: float, rate: float) -> int:
    """
    Taps of a kernel covering ``duration`` seconds at ``rate`` Hz (at least 64).

    Any length with fast FFTs, not a power of two: a kernel, and so its low-frequency
    error, is the same length in seconds at every rate (to 1 %).
    """
    return next_fast_length(max(64, int(math.ceil(duration * rate))))


def _taper(length: int) -> NDArray[np.float64]:
    """
    The Tukey (tapered cosine) window with 20 % taper, as scipy.signal.windows.tukey.

    In numpy: importing scipy.signal costs 0.3 s at every start of the CLI and nodes.
    """
    alpha = 0.2
    n = np.arange(length, dtype=np.float64)
    width = int(math.floor(alpha * (length - 1) / 2.0))
    w = np.ones(length)
    ramp = n[:width + 1]
    w[:width + 1] = 0.5 * (1 + np.cos(np.pi * (-1 + 2.0 * ramp / alpha / (length - 1))))
    tail = n[length - width - 1:]
    w[length - width - 1:] = 0.5 * (1 + np.cos(np.pi * (-2.0 / alpha + 1
                                                        + 2.0 * tail / alpha / (length - 1))))
    return w


def causal_kernel(response: NDArray[np.float64], length: int) -> NDArray[np.float64]:
    """
    Causal FIR kernel of ``length`` taps from a zero-phase amplitude response.

    ``response`` holds the response on the rfft grid of ``length`` points along axis 0.
    The zero-phase kernel is centred (a delay of length/2 samples) and tapered.
    """
    h = irfft(response, n=length, axis=0)
    h = np.roll(h, length // 2, axis=0)
    return h * _taper(length).reshape((-1,) + (1,) * (h.ndim - 1))


class OverlapSave:
    """
    Stream y = h * x for a causal kernel of at most ``block`` + 1 taps.

    ``apply(X, columns)`` multiplies the rfft (size 2 * block) of the input columns by
    the kernel's rfft.  With ``per_column`` the columns are transformed one at a time,
    which bounds the temporaries of a long diagonal kernel to one column; with
    ``group`` (for ``apply`` that treats every column alike) ``group`` columns at a
    time, which bounds those of a field of many columns.
    """

    def __init__(self, block: int, apply, history: NDArray[np.float64],
                 per_column: bool = False, group: int | None = None) -> None:
        self.block = block
        self._apply = apply
        self._history = history
        self._per_column = per_column
        self._group = group

    def process(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        seg = np.concatenate([self._history, x], axis=0)
        self._history = x
        n = 2 * self.block
        if self._group is not None and seg.shape[1] > self._group:
            out = np.empty_like(x)
            for lo in range(0, seg.shape[1], self._group):
                part = slice(lo, lo + self._group)
                out[:, part] = irfft(self._apply(rfft(seg[:, part], axis=0), part), n=n,
                                     axis=0)[self.block:]
            return out
        if not self._per_column:
            spec = rfft(seg, axis=0)
            return irfft(self._apply(spec, slice(None)), n=n, axis=0)[self.block:]
        out = np.empty_like(x)
        for j in range(seg.shape[1]):
            spec = rfft(seg[:, j])
            out[:, j] = irfft(self._apply(spec[:, None], slice(j, j + 1))[:, 0],
                              n=n)[self.block:]
        return out


def take_rows(buffer: NDArray[np.float64], n: int, produce: Callable[[], NDArray[np.float64]]
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    The first n rows of buffer + produce() + produce() ... and the rows left over.

    How a stream of fixed-size blocks serves requests of any size.
    """
    parts, held = [buffer], len(buffer)
    while held < n:  # the blocks joined once: a long request costs no repeated copies
        parts.append(produce())
        held += len(parts[-1])
    joined = np.concatenate(parts, axis=0) if len(parts) > 1 else buffer
    return joined[:n], joined[n:]
