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
The small dense linear-algebra operations the offline commands need, in numpy.

``simulate`` and ``model`` need a matrix exponential (the exact discretisation), a
Lyapunov solve (the ground filter's stationary covariance), the
generalised symmetric eigenproblem K chi = omega^2 M chi (the modal analysis) and a
small assignment (matching complex modes to real ones), and a cubic spline (the
converged wind-load spectra between their grid points).  scipy.linalg, scipy.optimize
and scipy.interpolate have them, but importing them costs about 1 s of every command's
start on the 2-core machine (measured with ``python -X importtime``; docs/architecture.md),
longer than the 10-minute simulation itself.  These versions work on the matrices of
this model (at most 24 x 24) and are checked against scipy in test/test_linalg.py;
scipy is still used where it is imported anyway (identification, ensembles).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["expm", "solve_lyapunov", "generalized_eigh", "assign", "CubicSpline"]

# Higham (2005), "The scaling and squaring method for the matrix exponential revisited":
# the [13/13] Pade approximant is accurate to double precision for ||A||_1 <= THETA_13.
_THETA_13 = 5.371920351148152
_PADE_13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
            1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
            33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0)


def expm(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """
    The matrix exponential of a real square matrix (scaling and squaring, Pade 13).

    The matrix is scaled by 2^-s so that its 1-norm is at most THETA_13, the [13/13]
    Pade approximant is evaluated, and the result squared s times.
    """
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"expm needs a square matrix, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError("expm needs a finite matrix")
    norm = float(np.abs(a).sum(axis=0).max()) if a.size else 0.0
    s = max(0, math.ceil(math.log2(norm / _THETA_13))) if norm > _THETA_13 else 0
    a = a / 2.0 ** s
    b = _PADE_13
    eye = np.eye(len(a))
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a4 @ a2
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2)
             + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * eye)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + \
        b[2] * a2 + b[0] * eye
    r = np.linalg.solve(v - u, v + u)
    for _ in range(s):
        r = r @ r
    return np.asarray(r, dtype=np.float64)


def solve_lyapunov(a: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """
    X with A X + X A^T = Q (A n x n with no two eigenvalues summing to zero).

    By the Kronecker form (I (x) A + A (x) I) vec(X) = vec(Q): an n^2 x n^2 solve, for
    the small state matrices here (the ground filter's 4 x 4).
    """
    a, q = np.asarray(a, dtype=float), np.asarray(q, dtype=float)
    n = len(a)
    eye = np.eye(n)
    big = np.kron(eye, a) + np.kron(a, eye)
    x = np.linalg.solve(big, q.reshape(-1, order="F")).reshape(n, n, order="F")
    return np.asarray(x, dtype=np.float64)


def generalized_eigh(k: NDArray[np.float64], m: NDArray[np.float64]
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    Eigenvalues (ascending) and M-orthonormal eigenvectors of K x = w M x.

    K symmetric, M symmetric positive definite; by the Cholesky factor M = L L^T:
    L^-1 K L^-T y = w y, x = L^-T y, so that X^T M X = I (scipy.linalg.eigh(K, M)'s
    normalisation; the signs of the columns are arbitrary, as there).
    """
    low = np.linalg.cholesky(np.asarray(m, dtype=float))
    left = np.linalg.solve(low, np.asarray(k, dtype=float))      # L^-1 K
    reduced = np.linalg.solve(low, left.T).T                     # L^-1 K L^-T
    w, y = np.linalg.eigh(0.5 * (reduced + reduced.T))
    return w, np.linalg.solve(low.T, y)


#: the widest score matrix assigned by trying every permutation (8! = 40,320 rows)
_BRUTE_FORCE_COLUMNS = 8


def assign(score: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """
    (rows, cols) of the assignment maximising the total score.

    As scipy.optimize.linear_sum_assignment(-score): min(rows, columns) pairs, each
    row and column used at most once, rows ascending.  Small matrices (at most 8
    columns: every case of the modal analysis without overdamped modes) by trying every
    permutation; larger ones by scipy.
    """
    score = np.asarray(score, dtype=float)
    if not np.isfinite(score).all():
        raise ValueError("assign needs a finite score matrix")
    rows, cols = score.shape
    if rows > cols:  # every column gets a row: the transposed problem, in row order
        c, r = assign(score.T)
        order = np.argsort(r)
        return r[order], c[order]
    if cols > _BRUTE_FORCE_COLUMNS:
        import scipy.optimize  # only here: see the module docstring
        r, c = scipy.optimize.linear_sum_assignment(-score)
        return r.astype(np.intp), c.astype(np.intp)
    if rows == 0:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    choices = np.array(list(itertools.permutations(range(cols), rows)), dtype=np.intp)
    totals = score[np.arange(rows), choices].sum(axis=1)
    return np.arange(rows, dtype=np.intp), choices[int(np.argmax(totals))]


class CubicSpline:
    """
    The not-a-knot cubic spline through (x, y): scipy.interpolate.CubicSpline(x, y).

    ``y`` may hold several curves as columns (n, k); calling returns (len(x), k) or
    (len(x),) for one curve.  Outside [x[0], x[-1]] the end pieces are extended.  Needs
    at least 4 strictly increasing points.
    """

    def __init__(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> None:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        self._one = y.ndim == 1
        y = y.reshape(len(x), -1)
        n = len(x)
        if n < 4 or not (np.diff(x) > 0).all():
            raise ValueError("CubicSpline needs at least 4 strictly increasing points")
        h = np.diff(x)
        delta = np.diff(y, axis=0) / h[:, None]
        # slopes m: continuity of the second derivative at the inner points, and of
        # the third at the second and the last-but-one (not-a-knot)
        a = np.zeros((n, n))
        rhs = np.empty((n, y.shape[1]))
        i = np.arange(1, n - 1)
        a[i, i - 1], a[i, i], a[i, i + 1] = h[1:], 2.0 * (h[:-1] + h[1:]), h[:-1]
        rhs[1:-1] = 3.0 * (h[1:, None] * delta[:-1] + h[:-1, None] * delta[1:])
        a[0, 0], a[0, 1] = h[1], h[0] + h[1]
        rhs[0] = ((h[0] + 2.0 * (h[0] + h[1])) * h[1] * delta[0]
                  + h[0] ** 2 * delta[1]) / (h[0] + h[1])
        a[-1, -2], a[-1, -1] = h[-1] + h[-2], h[-2]
        rhs[-1] = (h[-1] ** 2 * delta[-2] + (2.0 * (h[-2] + h[-1]) + h[-1]) * h[-2]
                   * delta[-1]) / (h[-2] + h[-1])
        m = np.linalg.solve(a, rhs)
        self._x, self._y, self._m, self._h, self._delta = x, y, m, h, delta

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        x = np.asarray(x, dtype=float)
        k = np.clip(np.searchsorted(self._x, x, side="right") - 1, 0, len(self._x) - 2)
        t = (x - self._x[k])[:, None]
        h, m0, m1, d = self._h[k][:, None], self._m[k], self._m[k + 1], self._delta[k]
        c2 = (3.0 * d - 2.0 * m0 - m1) / h
        c3 = (m0 + m1 - 2.0 * d) / h ** 2
        out = self._y[k] + t * (m0 + t * (c2 + t * c3))
        return out[:, 0] if self._one else out
