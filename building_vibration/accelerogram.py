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
Recorded ground motions: PEER NGA ``.AT2`` files and two-column CSV records.

A record is resampled to the simulation rate by linear interpolation (the same
first-order hold the integrator assumes), integrated to velocity and displacement with
the trapezoidal rule, and baseline-corrected by removing a linear acceleration
baseline c0 + c1 t chosen so that the final velocity and the final displacement are
both exactly zero (to rounding): the corrected displacement cannot drift, and
U, U', U'' stay exact integrals of one another.
"""

from __future__ import annotations

import csv
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from building_vibration.records import STEP_RANGE, RecordError, read_text, uniform_step
from building_vibration.units import STANDARD_GRAVITY

__all__ = ["RecordFormatError", "Accelerogram", "read_at2", "read_csv_record", "read_record",
           "integrate_record", "RecordedMotion"]


class RecordFormatError(RecordError):
    """An accelerogram file that cannot be read; the message names the line."""


@dataclass(frozen=True)
class Accelerogram:
    """
    A uniformly sampled acceleration record.

    Attributes
    ----------
    dt : float
        Sample interval [s].
    acceleration : (n,) ndarray
        Ground acceleration [m/s^2].
    source : str
        Where it came from (file name).
    """

    dt: float
    acceleration: NDArray[np.float64]
    source: str = ""


#: the most samples a record may hold (over a day at 100 Hz)
MAX_SAMPLES = 10_000_000

_NPTS = re.compile(r"NPTS\s*=\s*(\d+)", re.IGNORECASE)
_DT = re.compile(r"DT\s*=\s*([0-9.eE+-]+)", re.IGNORECASE)


def read_at2(path: str | os.PathLike) -> Accelerogram:
    """
    Read a PEER NGA ``.AT2`` file: 4 header lines, NPTS and DT on the 4th, then g values.

    The 4th line may read ``NPTS=  5000, DT=   .0100 SEC`` or ``5000  0.0100``.

    Raises
    ------
    RecordFormatError
        For a missing or malformed header, a non-numeric value, a non-finite value or a
        number of values different from NPTS (the message gives the line).
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise RecordFormatError(f"cannot read {path}: {exc.strerror}") from None
    if len(lines) < 4:
        raise RecordFormatError(f"{path}: an AT2 file has 4 header lines, found {len(lines)}")
    head = lines[3]
    m_n, m_dt = _NPTS.search(head), _DT.search(head)
    try:
        if m_n and m_dt:
            npts, dt = int(m_n.group(1)), float(m_dt.group(1))
        else:
            fields = head.replace(",", " ").split()
            npts, dt = int(fields[0]), float(fields[1])
    except (ValueError, IndexError):
        raise RecordFormatError(f"{path}:4: expected 'NPTS= <n>, DT= <s>' on the 4th line, "
                                f"got {head.strip()!r}") from None
    if npts < 2 or not (math.isfinite(dt) and dt > 0):
        raise RecordFormatError(f"{path}:4: NPTS must be >= 2 and DT > 0 s, got "
                                f"NPTS={npts}, DT={dt}")
    if not STEP_RANGE[0] <= dt <= STEP_RANGE[1] or npts > MAX_SAMPLES:
        raise RecordFormatError(f"{path}:4: DT = {dt:g} s and NPTS = {npts}; allowed DT "
                                f"{STEP_RANGE[0]:g} to {STEP_RANGE[1]:g} s and at most "
                                f"{MAX_SAMPLES} points")
    values: list[float] = []
    for number, line in enumerate(lines[4:], start=5):
        for cell in line.replace(",", " ").split():
            try:
                v = float(cell)
            except ValueError:
                raise RecordFormatError(f"{path}:{number}: {cell!r} is not a number") from None
            if not math.isfinite(v):
                raise RecordFormatError(f"{path}:{number}: value {cell} is not finite")
            values.append(v)
    if len(values) != npts:
        raise RecordFormatError(f"{path}: header says NPTS={npts} but {len(values)} values "
                                f"follow")
    return Accelerogram(dt, np.asarray(values) * STANDARD_GRAVITY, str(path))


def read_csv_record(path: str | os.PathLike) -> Accelerogram:
    """
    Read a two-column CSV record: time [s], acceleration [m/s^2]; an optional header.

    Raises
    ------
    RecordFormatError
        For a line without two numbers, a non-finite value, or a time that does not
        increase uniformly.
    """
    path = Path(path)
    text = read_text(path, RecordFormatError)
    t: list[float] = []
    a: list[float] = []
    rows: list[int] = []
    for number, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip():
            continue
        if len(row) != 2:
            raise RecordFormatError(f"{path}:{number}: expected 2 columns (time [s], "
                                    f"acceleration [m/s^2]), found {len(row)}")
        try:
            tv, av = float(row[0]), float(row[1])
        except ValueError:
            if number == 1 and not t:
                continue  # a header line
            raise RecordFormatError(f"{path}:{number}: {','.join(row)!r} is not two "
                                    f"numbers") from None
        if not (math.isfinite(tv) and math.isfinite(av)):
            raise RecordFormatError(f"{path}:{number}: values must be finite")
        t.append(tv)
        a.append(av)
        rows.append(number)
    if len(t) < 2:
        raise RecordFormatError(f"{path}: needs at least 2 samples, found {len(t)}")
    dt = uniform_step(path, np.asarray(t), rows, RecordFormatError)
    return Accelerogram(dt, np.asarray(a), str(path))


def read_record(path: str | os.PathLike) -> Accelerogram:
    """Read an ``.AT2`` or ``.csv`` record, chosen by the file extension."""
    suffix = Path(path).suffix.lower()
    if suffix == ".at2":
        return read_at2(path)
    if suffix == ".csv":
        return read_csv_record(path)
    raise RecordFormatError(f"{path}: unknown record format {suffix!r} (allowed: .AT2, .csv)")


def integrate_record(record: Accelerogram, rate: float) -> NDArray[np.float64]:
    """
    Resample and integrate a record to baseline-corrected [U, U', U''].

    Parameters
    ----------
    record : Accelerogram
    rate : float
        Output sample rate [Hz].

    Returns
    -------
    (m, 3) ndarray
        Displacement [m], velocity [m/s], acceleration [m/s^2] at t = k / rate, covering
        the record; final velocity and displacement are zero.
    """
    duration = record.dt * (len(record.acceleration) - 1)
    t = np.arange(int(math.floor(duration * rate + 1e-9)) + 1) / rate
    a = np.interp(t, np.arange(len(record.acceleration)) * record.dt, record.acceleration)

    def cumulative(x: NDArray[np.float64]) -> NDArray[np.float64]:
        # the trapezoidal rule from t = 0 (as scipy.integrate.cumulative_trapezoid with
        # initial=0, without importing scipy.integrate at start-up)
        out = np.zeros_like(x)
        np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(t), out=out[1:])
        return out

    def integrate(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        v = cumulative(x)
        return v, cumulative(v)

    v, d = integrate(a)
    # Baseline c0 + c1 t with zero final velocity and displacement after removal.
    v0, d0 = integrate(np.ones_like(t))
    v1, d1 = integrate(t)
    c0, c1 = np.linalg.solve([[v0[-1], v1[-1]], [d0[-1], d1[-1]]], [v[-1], d[-1]])
    return np.column_stack([d - c0 * d0 - c1 * d1, v - c0 * v0 - c1 * v1, a - c0 - c1 * t])


class RecordedMotion:
    """
    Stream of a recorded motion [U, U', U''] at a fixed rate, zero after the record ends.

    Parameters
    ----------
    record : Accelerogram
    rate : float
        Sample rate [Hz].
    start : float
        Time of the record's first sample in the stream [s].
    scale : float
        Factor on the record [-].
    """

    def __init__(self, record: Accelerogram, rate: float, start: float = 0.0,
                 scale: float = 1.0) -> None:
        motion = scale * integrate_record(record, rate)
        lead = int(round(start * rate))
        self._samples = np.vstack([np.zeros((lead, 3)), motion])
        self._k = 0

    def trigger(self) -> None:
        """Start the record again from its beginning (after the start delay)."""
        self._k = 0

    def silence(self, *, at_rest: bool = False) -> None:
        """Stop at once: zeros from the next sample (``at_rest`` changes nothing here)."""
        self._k = len(self._samples)

    def next_block(self, n: int) -> NDArray[np.float64]:
        """Return the next n samples of [U, U', U''], shape (n, 3)."""
        n = int(n)
        out = np.zeros((n, 3))
        chunk = self._samples[self._k:self._k + n]
        out[:len(chunk)] = chunk
        self._k += n
        return out
