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
CSV records of inputs and responses, with the checks that make a file usable.

Input files hold a header and the columns ``t,Uz,dUz,Uy,dUy,W,Mw`` (SI: s, m, m/s, m,
m/s, N, N m); ``t`` is required, a missing input column means zero, and the time step
must be uniform.  Output files hold ``t``, the six displacements, their velocities
``dz1..dphi2`` and accelerations ``ddz1..ddphi2``.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from building_vibration.errors import BuildingVibrationError
from building_vibration.structure import INPUT_NAMES

__all__ = ["RecordError", "read_input_csv", "read_output_csv", "write_csv", "read_text",
           "uniform_step", "INPUT_COLUMNS", "ACCELERATION_COLUMNS"]

INPUT_COLUMNS = ("t",) + INPUT_NAMES
#: columns ``excite`` also writes: the ground accelerations [m/s^2] (read and ignored)
ACCELERATION_COLUMNS = ("ddUz", "ddUy")
_UNIFORM_TOLERANCE = 1e-6  # relative deviation of a time step from the mean step
#: the time steps a record may have [s]: 1 MHz to one sample per 100 s
STEP_RANGE = (1e-6, 100.0)
_ROWS_PER_THREAD = 20_000  # the fewest rows worth a writer thread of their own


class RecordError(BuildingVibrationError, ValueError):
    """A record file that cannot be used; the message names the line."""


def read_text(path: str | os.PathLike, error: type[RecordError] = RecordError) -> str:
    """The text of a record file; ``error`` (a RecordError) for a missing or binary file."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"cannot read {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a text file (a UTF-8 CSV is expected)") from None


def uniform_step(path: str | os.PathLike, t: NDArray[np.float64], lines: Sequence[int],
                 error: type[RecordError] = RecordError) -> float:
    """
    The time step of sample times ``t`` that must increase uniformly [s].

    ``lines[k]`` is the file line of sample k (for the message).  Raises ``error`` at
    the first time that does not increase or whose step differs from the first step by
    more than 1e-6 of it.
    """
    steps = np.diff(t)
    if (steps <= 0).any():
        k = int(np.argmax(steps <= 0))
        raise error(f"{path}:{lines[k + 1]}: time {float(t[k + 1]):g} s does not increase "
                    f"(previous {float(t[k]):g} s)")
    dt = float(steps[0])
    if not STEP_RANGE[0] <= dt <= STEP_RANGE[1]:
        raise error(f"{path}:{lines[1]}: time step {dt:g} s; allowed {STEP_RANGE[0]:g} to "
                    f"{STEP_RANGE[1]:g} s")
    off = np.abs(steps - dt) > _UNIFORM_TOLERANCE * dt
    if off.any():
        k = int(np.argmax(off))
        raise error(f"{path}:{lines[k + 1]}: time step {float(steps[k]):.9g} s differs from "
                    f"the first step {dt:.9g} s; the time step must be uniform")
    return dt


def _bad_line(path: Path, lines: list[str], n_columns: int) -> str:
    """Find the first line whose cells are not all finite numbers."""
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = next(csv.reader([line]))
        if len(cells) != n_columns:
            return f"{path}:{number}: expected {n_columns} cells, found {len(cells)}"
        for name_index, cell in enumerate(cells):
            try:
                value = float(cell)
            except ValueError:
                return f"{path}:{number}: cell {name_index + 1} {cell.strip()!r} is not a number"
            if not math.isfinite(value):
                return f"{path}:{number}: cell {name_index + 1} is {cell.strip()}, not finite"
    return f"{path}: cannot be read as numbers"


def read_input_csv(path: str | os.PathLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    Read an input record.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    t : (N,) ndarray
        Sample times [s], uniformly spaced.
    u : (N, 6) ndarray
        Inputs [Uz, Uz', Uy, Uy', W, M_W] in SI.

    Raises
    ------
    RecordError
        For a missing or unknown column, a non-numeric or non-finite cell, fewer than two
        rows, or a time column that decreases or is not uniform (the message gives the
        line).
    """
    path = Path(path)
    text = read_text(path)
    lines = text.splitlines()
    if not lines:
        raise RecordError(f"{path}: empty file; expected a header line "
                          f"{','.join(INPUT_COLUMNS)}")
    header = [h.strip() for h in next(csv.reader([lines[0]]))]
    unknown = [h for h in header if h not in INPUT_COLUMNS + ACCELERATION_COLUMNS]
    if unknown:
        raise RecordError(f"{path}:1: unknown column {unknown[0]!r} (allowed: "
                          f"{', '.join(INPUT_COLUMNS + ACCELERATION_COLUMNS)})")
    if not any(line.strip() for line in lines[1:]):
        raise RecordError(f"{path}: needs at least 2 rows of samples, found 0 (only a "
                          f"header)")
    if "t" not in header:
        raise RecordError(f"{path}:1: the time column 't' is missing")
    if len(set(header)) != len(header):
        raise RecordError(f"{path}:1: a column name appears twice")
    data = _numbers(path, text, lines, header)
    t = data[:, header.index("t")]
    u = np.zeros((len(t), 6))
    for j, name in enumerate(INPUT_NAMES):
        if name in header:
            u[:, j] = data[:, header.index(name)]
    return t, u


def _numbers(path: Path, text: str, lines: list[str], header: list[str]
             ) -> NDArray[np.float64]:
    """The finite numbers of a CSV table below its header, uniformly stepped in 't'."""
    data = _parse_fast(text, len(header))
    if data is None:  # not installed, or not a plain table: numpy, which names the line
        try:
            data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
        except ValueError:
            raise RecordError(_bad_line(path, lines, len(header))) from None
    if data.shape[1] != len(header):
        raise RecordError(_bad_line(path, lines, len(header)))
    finite = np.isfinite(data)
    if not finite.all():
        row, col = np.argwhere(~finite)[0]
        raise RecordError(f"{path}:{row + 2}: cell {col + 1} ({header[col]}) is "
                          f"{data[row, col]}, not finite")
    if len(data) < 2:
        raise RecordError(f"{path}: needs at least 2 rows of samples, found {len(data)}")
    uniform_step(path, data[:, header.index("t")], range(2, len(data) + 2))
    return data


def _parse_fast(text: str, columns: int) -> NDArray[np.float64] | None:
    """
    The rows below the header by pyarrow's CSV reader, or None to leave it to numpy.

    Only a plain table comes back - every cell a number (no quotes, no comments, no
    empty cell), ``columns`` a row; anything else is None, and numpy.loadtxt, which
    reads a 10-minute 200 Hz record (120,000 rows) about 5 times slower, reads it or
    names the bad line.  Both round to the same doubles (tested).
    """
    try:
        import pyarrow as pa
        import pyarrow.csv as pa_csv
    except ImportError:
        return None
    names = [str(k) for k in range(columns)]
    try:
        table = pa_csv.read_csv(
            pa.py_buffer(text.encode("utf-8")),
            read_options=pa_csv.ReadOptions(skip_rows=1, column_names=names),
            parse_options=pa_csv.ParseOptions(quote_char=False),
            convert_options=pa_csv.ConvertOptions(
                column_types={n: pa.float64() for n in names}, null_values=[],
                strings_can_be_null=False, quoted_strings_can_be_null=False))
    except (pa.ArrowException, ValueError):
        return None
    if table.num_rows == 0 or any(table.column(n).null_count for n in names):
        return None
    return np.column_stack([table.column(n).to_numpy() for n in names])


def read_output_csv(path: str | os.PathLike, columns: Sequence[str]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    Read a response record written by ``simulate``: t (N,) [s] and the columns (N, k).

    Raises
    ------
    RecordError
        When the header is not exactly t and ``columns``, or for any of
        :func:`read_input_csv`'s reasons.
    """
    path = Path(path)
    text = read_text(path)
    lines = text.splitlines()
    header = [h.strip() for h in next(csv.reader(lines[:1]), [])]
    if header != ["t", *columns]:
        raise RecordError(f"{path}:1: not a simulate output: the header must be t,"
                          f"{','.join(columns[:3])},...,{columns[-1]} ({len(columns) + 1} "
                          f"columns)")
    data = _numbers(path, text, lines, header)
    return data[:, 0], data[:, 1:]


def write_csv(path: str | os.PathLike, columns: list[str] | tuple[str, ...],
              data: NDArray[np.float64]) -> None:
    """
    Write a header and rows of numbers (full double precision) to a CSV file.

    Every value reads back to the same double (signed zeros, subnormals, ``nan``,
    ``inf`` and ``-inf`` included).  With pyarrow installed (the ``ensemble`` and
    ``test`` extras) the rows are formatted by its CSV writer - the shortest text that
    reads back exactly, about six times faster than numpy.savetxt's ``%.17g``, which is
    the fallback.

    Parameters
    ----------
    path : path-like
    columns : sequence of str
        Header names, one per column of ``data``.
    data : (N, len(columns)) ndarray
    """
    data = np.asarray(data, dtype=float)
    if data.ndim != 2 or data.shape[1] != len(columns):
        raise ValueError(f"data shape {data.shape} does not match {len(columns)} columns")
    # Written beside the target and moved into place: never a half-written file.
    target = Path(path)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write((",".join(columns) + "\n").encode("utf-8"))
            _write_rows(fh, data)
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def _write_rows(fh, data: NDArray[np.float64]) -> None:
    """The rows of ``data`` as CSV text: pyarrow's writer where installed, else savetxt."""
    try:
        import pyarrow as pa
        import pyarrow.csv as pa_csv
    except ImportError:
        np.savetxt(fh, data, delimiter=",", fmt="%.17g")
        return
    if len(data) == 0:
        return

    def text(rows: NDArray[np.float64]) -> bytes:
        out = io.BytesIO()
        table = pa.table({str(k): rows[:, k] for k in range(rows.shape[1])})
        pa_csv.write_csv(table, out, pa_csv.WriteOptions(include_header=False))
        return out.getvalue()

    # The writer formats on one thread and releases the interpreter lock: row blocks on
    # every core, joined in order (the same bytes; 0.51 s instead of 0.87 s for 120,001
    # x 19 values on 2 cores)
    parts = min(os.cpu_count() or 1, 4, max(1, len(data) // _ROWS_PER_THREAD))
    if parts == 1:
        fh.write(text(data))
        return
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(parts) as pool:
        for block in pool.map(text, np.array_split(data, parts)):
            fh.write(block)
