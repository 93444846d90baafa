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
The 6-DOF equations of motion M q'' + R q' + K q = B u (paper eq. 12, docs/model.md).

Coordinates ``q = [z1, y1, phi1, z2, y2, phi2]`` [m, m, rad, m, m, rad]; inputs
``u = [Uz, Uz', Uy, Uy', W, M_W]`` [m, m/s, m, m/s, N, N m].  The ground enters through
the soil springs and dashpots as displacement and velocity (not as an inertial load).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from building_vibration.parameters import PhysicalParameters

__all__ = ["DOF_NAMES", "DOF_UNITS", "INPUT_NAMES", "EFFORT_NAMES",
           "EFFORT_UNITS", "StructuralModel", "ReactionModel", "assemble", "coupling_matrix",
           "reaction_model"]

DOF_NAMES = ("z1", "y1", "phi1", "z2", "y2", "phi2")
DOF_UNITS = ("m", "m", "rad", "m", "m", "rad")
INPUT_NAMES = ("Uz", "dUz", "Uy", "dUy", "W", "Mw")
#: what ``state``'s effort holds per DOF: the soil's reactions on the foundation and the
#: connection's forces on the tower (docs/model.md, "Forces in the springs")
EFFORT_NAMES = ("soil vertical force on the foundation",
                "soil horizontal force on the foundation",
                "soil moment on the foundation",
                "connection vertical force on the tower",
                "base shear (connection horizontal force) on the tower",
                "connection moment on the tower about s2")
EFFORT_UNITS = ("N", "N", "N m", "N", "N", "N m")


@dataclass(frozen=True)
class StructuralModel:
    """
    Mass, damping, stiffness and input matrices of the model.

    Attributes
    ----------
    M, R, K : (6, 6) ndarray
        Mass [kg, kg m^2], damping [N s/m ...] and stiffness [N/m ...] matrices.
    B : (6, 6) ndarray
        Input matrix: generalised forces F = B u.
    """

    M: NDArray[np.float64]
    R: NDArray[np.float64]
    K: NDArray[np.float64]
    B: NDArray[np.float64]

    def dynamics(self, t: float, x: NDArray[np.float64], u: NDArray[np.float64]
                 ) -> NDArray[np.float64]:
        """
        State derivative of x = [q, q'] for input u, shaped for ``solve_ivp``.

        Parameters
        ----------
        t : float
            Time [s] (unused: the model is time-invariant).
        x : (12,) ndarray
            State [q, q'].
        u : (6,) ndarray
            Input vector.
        """
        q, v = x[:6], x[6:]
        acc = np.linalg.solve(self.M, self.B @ u - self.R @ v - self.K @ q)
        return np.concatenate([v, acc])

    def state_space(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return (A, Bc) of x' = A x + Bc u with x = [q, q'] (12 states)."""
        minv = np.linalg.inv(self.M)
        a = np.zeros((12, 12))
        a[:6, 6:] = np.eye(6)
        a[6:, :6] = -minv @ self.K
        a[6:, 6:] = -minv @ self.R
        bc = np.zeros((12, 6))
        bc[6:] = minv @ self.B
        return a, bc


def coupling_matrix(*, vertical: float, horizontal: float, rocking: float,
                    soil_vertical: float, soil_horizontal: float, b: float, c: float
                    ) -> NDArray[np.float64]:
    """
    The common pattern of K and R (docs/model.md, eq. 12).

    Parameters
    ----------
    vertical, horizontal : float
        Connection spring (or dashpot) per point, k_V and k_H (or r_V, r_H).
    rocking, soil_vertical, soil_horizontal : float
        Soil values k_EK, k_EV, k_EH (or r_EK, r_EV, r_EH).
    b, c : float
        Tower depth along the wind and height [m].
    """
    kv, kh = vertical, horizontal
    m = np.zeros((6, 6))
    m[0, 0] = soil_vertical + 2 * kv
    m[0, 3] = m[3, 0] = -2 * kv
    m[1, 1] = soil_horizontal + 2 * kh
    m[1, 4] = m[4, 1] = -2 * kh
    m[1, 5] = m[5, 1] = c * kh
    m[2, 2] = rocking + 0.5 * b ** 2 * kv
    m[2, 5] = m[5, 2] = -0.5 * b ** 2 * kv
    m[3, 3] = 2 * kv
    m[4, 4] = 2 * kh
    m[4, 5] = m[5, 4] = -c * kh
    m[5, 5] = 0.5 * c ** 2 * kh + 0.5 * b ** 2 * kv
    return m


def assemble(p: PhysicalParameters) -> StructuralModel:
    """
    Build M, R, K and B from resolved parameters (paper eq. 12).

    Parameters
    ----------
    p : PhysicalParameters

    Returns
    -------
    StructuralModel
    """
    mass = np.diag([p.m1, p.m1, p.J1, p.m2, p.m2, p.J2])
    stiffness = coupling_matrix(vertical=p.k_V, horizontal=p.k_H, rocking=p.k_EK,
                                soil_vertical=p.k_EV, soil_horizontal=p.k_EH, b=p.b, c=p.c)
    damping = coupling_matrix(vertical=p.r_V, horizontal=p.r_H, rocking=p.r_EK,
                              soil_vertical=p.r_EV, soil_horizontal=p.r_EH, b=p.b, c=p.c)
    inputs = np.zeros((6, 6))
    inputs[0, 0], inputs[0, 1] = p.k_EV, p.r_EV
    inputs[1, 2], inputs[1, 3] = p.k_EH, p.r_EH
    inputs[4, 4] = 1.0
    inputs[5, 5] = 1.0
    return StructuralModel(M=mass, R=damping, K=stiffness, B=inputs)


@dataclass(frozen=True)
class ReactionModel:
    """
    The spring and dashpot forces that act on each body: F = -(Ke q + Re q') + Be u.

    Rows z1, y1, phi1 hold the soil's springs and dashpots alone (the soil reactions,
    driven by the ground motion); rows z2, y2, phi2 the connection's (the only springs
    on the tower: vertical force, base shear and moment about s2).  Newton per body:
    m2 z2'' = F_z2, m2 y2'' = F_y2 + W, J2 phi2'' = F_phi2 + M_W; the foundation
    carries its soil reaction and the opposite of the connection's forces.
    """

    Ke: NDArray[np.float64]
    Re: NDArray[np.float64]
    Be: NDArray[np.float64]

    def forces(self, q: NDArray[np.float64], v: NDArray[np.float64],
               u: NDArray[np.float64]) -> NDArray[np.float64]:
        """F (..., 6) [N, N, N m, N, N, N m] for q, v (..., 6) and inputs u (..., 6)."""
        return -(q @ self.Ke.T + v @ self.Re.T) + u @ self.Be.T


def reaction_model(p: PhysicalParameters) -> ReactionModel:
    """The soil reactions and connection forces of :class:`ReactionModel`."""
    full = assemble(p)
    soil_k = np.diag([p.k_EV, p.k_EH, p.k_EK, 0.0, 0.0, 0.0])
    soil_r = np.diag([p.r_EV, p.r_EH, p.r_EK, 0.0, 0.0, 0.0])
    ke, re = full.K.copy(), full.R.copy()
    ke[:3], re[:3] = soil_k[:3], soil_r[:3]
    be = full.B.copy()
    be[4:] = 0.0  # the wind is an applied load, not a spring force
    return ReactionModel(Ke=ke, Re=re, Be=be)
