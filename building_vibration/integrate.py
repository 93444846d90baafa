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
Exact discretisation of the 6-DOF model and time stepping.

The state x = [q, q'] obeys x' = A x + Bc u.  Between samples the input is taken to
vary linearly (first-order hold).  That choice is exact for linearly interpolated
samples - which is what a sampled excitation stream is - is second-order accurate for
a smooth input, and, unlike a zero-order hold, adds no half-step delay.  With

.. math::
    \exp\left(\begin{bmatrix} A\,dt & B_c\,dt & 0 \\ 0 & 0 & I \\ 0 & 0 & 0
    \end{bmatrix}\right) = \begin{bmatrix} \Phi & \Gamma_1 & \Gamma_2 \\ 0 & I & I \\
    0 & 0 & I \end{bmatrix}

the exact update is x_{k+1} = Phi x_k + (Gamma_1 - Gamma_2) u_k + Gamma_2 u_{k+1}.  For a
causal stream the state is shifted, xi_k = x_k - Gamma_2 u_k, giving

    xi_{k+1} = Phi xi_k + (Phi Gamma_2 + Gamma_1 - Gamma_2) u_k
    y_k      = C xi_k + (C Gamma_2 + D) u_k,     y = [q, q', q'']

The update is the matrix exponential of a stable system, so it is unconditionally
stable for any dt.  Two interfaces share it: :class:`Stepper` (one sample in, one
output out) and :func:`simulate` (whole records, diagonalised, each modal
coordinate a first-order recursion evaluated by a vectorised prefix scan, no Python
loop per step).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from building_vibration.linalg import expm
from building_vibration.structure import DOF_NAMES, StructuralModel

__all__ = ["Discretisation", "discretise", "Stepper", "simulate", "OUTPUT_NAMES"]

#: Output channels: displacements, velocities, accelerations of the six DOF.
OUTPUT_NAMES = (tuple(DOF_NAMES) + tuple("d" + n for n in DOF_NAMES)
                + tuple("dd" + n for n in DOF_NAMES))

_CONDITION_LIMIT = 1e8  # above this the modal (diagonal) block route is not trusted
_CHUNK = 8192  # samples per block-integration chunk: keeps the work arrays in cache


class ModalForm(NamedTuple):
    """Eigen-decomposition of the discrete update used by the block integrator."""

    eigenvalues: NDArray[np.complex128]  # (r,) one per conjugate pair or real mode
    projector: NDArray[np.complex128]    # (r, 12) rows of V^-1: eta = P xi
    in_gain: NDArray[np.complex128]      # (r, 6) P b_d
    out_gain: NDArray[np.complex128]     # (18, r) c_d V, doubled for pairs


@dataclass(frozen=True)
class Discretisation:
    """
    The exact first-order-hold discretisation of a model at a fixed step.

    Attributes
    ----------
    dt : float
        Time step [s].
    phi, gamma1, gamma2 : ndarray
        (12, 12), (12, 6), (12, 6) blocks of the augmented exponential.
    a_d, b_d : ndarray
        (12, 12), (12, 6): update of the shifted state xi.
    c_d, d_d : ndarray
        (18, 12), (18, 6): output y = [q, q', q''] from xi and u.
    """

    dt: float
    phi: NDArray[np.float64]
    gamma1: NDArray[np.float64]
    gamma2: NDArray[np.float64]
    a_d: NDArray[np.float64]
    b_d: NDArray[np.float64]
    c_d: NDArray[np.float64]
    d_d: NDArray[np.float64]

    @functools.cached_property
    def modal_form(self) -> "ModalForm | None":
        """
        Diagonal form of the shifted-state update (None if not safely diagonalisable).

        Only one member of each complex-conjugate eigenvalue pair is kept; its output
        gain is doubled, since the pair contributes twice the real part of one member.
        """
        lam, vec = np.linalg.eig(self.a_d)
        if np.linalg.cond(vec) > _CONDITION_LIMIT:
            return None
        keep = np.nonzero(lam.imag >= 0)[0]
        weight = np.where(lam[keep].imag > 0, 2.0, 1.0)
        projector = np.linalg.inv(vec)[keep]
        return ModalForm(eigenvalues=lam[keep], projector=projector,
                         in_gain=np.asarray(projector @ self.b_d, dtype=np.complex128),
                         out_gain=(self.c_d @ vec[:, keep]) * weight[None, :])

    def shifted_state(self, x: NDArray[np.float64], u: NDArray[np.float64]
                      ) -> NDArray[np.float64]:
        """Xi = x - Gamma_2 u: the stepper's internal state for true state x and input u."""
        return x - self.gamma2 @ u


def discretise(model: StructuralModel, dt: float) -> Discretisation:
    """
    Discretise the model exactly for step ``dt`` with a first-order hold.

    Parameters
    ----------
    model : StructuralModel
    dt : float
        Time step [s], > 0.

    Raises
    ------
    ValueError
        If dt is not a positive finite number.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"time step dt must be a positive finite number of seconds, got {dt}")
    a, bc = model.state_space()
    n, m = bc.shape
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n] = a * dt
    big[:n, n:n + m] = bc * dt
    big[n:n + m, n + m:] = np.eye(m)
    e = expm(big)
    phi, g1, g2 = e[:n, :n], e[:n, n:n + m], e[:n, n + m:]
    c = np.vstack([np.eye(n), a[6:]])  # [q; q'; q''] = [I 0; 0 I; A_lower] x
    d = np.vstack([np.zeros((n, m)), bc[6:]])
    return Discretisation(dt=float(dt), phi=phi, gamma1=g1, gamma2=g2,
                          a_d=phi, b_d=phi @ g2 + g1 - g2, c_d=c, d_d=c @ g2 + d)


class Stepper:
    """
    Streaming integrator: one input sample in, one output sample out.

    Parameters
    ----------
    disc : Discretisation
    x0 : (12,) array_like, optional
        Initial state [q, q'] at the time of the first sample (rest by default).

    Notes
    -----
    The output for sample k depends on inputs 0..k only, so the stepper can run in
    real time.  One call costs one (30 x 18) matrix-vector product.
    """

    def __init__(self, disc: Discretisation, x0: ArrayLike | None = None) -> None:
        self._disc = disc
        self._gain = np.block([[disc.c_d, disc.d_d], [disc.a_d, disc.b_d]])
        self._buf = np.zeros(18)
        self.reset(x0)

    def reset(self, x0: ArrayLike | None = None) -> None:
        """Restore the initial state (rest, or ``x0``) before the next sample."""
        x0 = np.zeros(12) if x0 is None else np.asarray(x0, dtype=float).reshape(12)
        self._x0 = x0.copy()
        self._x_last = self._x0
        self._started = False

    @property
    def state(self) -> NDArray[np.float64]:
        """The true state [q, q'] at the last sample (the initial state before any)."""
        return self._x_last.copy()

    def step(self, u: ArrayLike) -> NDArray[np.float64]:
        """
        Advance by one sample.

        Parameters
        ----------
        u : (6,) array_like
            Input [Uz, Uz', Uy, Uy', W, M_W] at this sample.

        Returns
        -------
        (18,) ndarray
            [q, q', q''] at this sample.
        """
        buf = self._buf
        buf[12:] = u
        if not self._started:
            buf[:12] = self._disc.shifted_state(self._x0, buf[12:])
            self._started = True
        out = self._gain @ buf
        buf[:12] = out[18:]
        self._x_last = out[:12]  # rows q, q' of the output are the true state
        return out[:18]


def _first_order_scan(lam: NDArray[np.complex128], eta0: NDArray[np.complex128],
                      forcing: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """
    eta[:, k] = lam eta[:, k-1] + forcing[:, k-1], eta[:, 0] = eta0, for each row (mode).

    A Hillis-Steele prefix scan: log2(n) vectorised passes, each adding the partial sums
    2^p samples back weighted by lam^(2^p).  Only products of powers of lam (|lam| < 1)
    are formed, never their inverses, so it is as stable as the recursion; numpy only
    (scipy.signal.lfilter, which this replaces, costs 0.3 s of import per process).
    """
    y = np.empty((len(lam), forcing.shape[1]), dtype=np.complex128)
    y[:, 0] = eta0
    y[:, 1:] = forcing[:, :-1]
    power = lam[:, None].astype(np.complex128)
    shift = 1
    while shift < y.shape[1]:
        y[:, shift:] += power * y[:, :-shift]  # the right side is evaluated first
        power = power * power
        shift *= 2
    return y


def simulate(disc: Discretisation, u: ArrayLike, x0: ArrayLike | None = None
             ) -> NDArray[np.float64]:
    """
    Integrate a whole record at once.

    Parameters
    ----------
    disc : Discretisation
    u : (N, 6) array_like
        Input samples at t_k = k dt.
    x0 : (12,) array_like, optional
        Initial state at t_0 (rest by default).

    Returns
    -------
    (N, 18) ndarray
        [q, q', q''] at each sample; identical (to rounding) to N calls of
        :meth:`Stepper.step`.
    """
    u = np.asarray(u, dtype=float)
    if u.ndim != 2 or u.shape[1] != 6:
        raise ValueError(f"inputs must have shape (N, 6), got {u.shape}")
    x0 = np.zeros(12) if x0 is None else np.asarray(x0, dtype=float).reshape(12)
    if len(u) == 0:
        return np.zeros((0, 18))
    xi0 = disc.shifted_state(x0, u[0])
    modes = disc.modal_form
    if modes is None:
        xi = _recursion_loop(disc, u, xi0)
        return xi @ disc.c_d.T + u @ disc.d_d.T
    # Modal coordinates eta_j[k+1] = lam_j eta_j[k] + (P_j b_d) u_k: one IIR filter each,
    # run over cache-sized chunks with the filter state carried across.
    gain = np.vstack([modes.out_gain.real.T, -modes.out_gain.imag.T, disc.d_d.T])
    r = len(modes.eigenvalues)
    state = (modes.projector @ xi0)[:, None]
    out = np.empty((len(u), 18))
    stacked = np.empty((_CHUNK, 2 * r + 6))
    for start in range(0, len(u), _CHUNK):
        uc = u[start:start + _CHUNK]
        n = len(uc)
        forcing = modes.in_gain @ uc.T
        eta = _first_order_scan(modes.eigenvalues, state[:, 0], forcing)
        state[:, 0] = modes.eigenvalues * eta[:, -1] + forcing[:, -1]
        stacked[:n, :r] = eta.real.T
        stacked[:n, r:2 * r] = eta.imag.T
        stacked[:n, 2 * r:] = uc
        np.matmul(stacked[:n], gain, out=out[start:start + n])
    return out


def _recursion_loop(disc: Discretisation, u: NDArray[np.float64], xi0: NDArray[np.float64]
                    ) -> NDArray[np.float64]:
    """Plain recursion of the shifted state, for a defective (non-diagonalisable) update."""
    xi = np.empty((len(u), 12))
    xi[0] = xi0
    bu = u @ disc.b_d.T
    for k in range(1, len(u)):
        xi[k] = disc.a_d @ xi[k - 1] + bu[k - 1]
    return xi
