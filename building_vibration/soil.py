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
Soil springs and dashpots of a rigid foundation on an elastic half-space.

The paper gives no formula for its equivalent soil springs k_EV, k_EH, k_EK; it only
gives the radiation damping constant per unit area r_b = E_d / v_S.  This project uses
the frequency-independent lumped impedances of a rigid circular footing on an elastic
half-space (Richart, Hall & Woods 1970, *Vibrations of Soils and Foundations*, ch. 7),
with the footing replaced by circles of equal area (vertical, horizontal) and of equal
second moment of area (rocking).  They are chosen because they are the classic,
widely tabulated closed forms, need only G, nu and rho, and give a dashpot for each
motion.  The rocking dashpot carries the inertia ratio B_phi, which reduces it for a
heavy foundation: a constant dashpot still overstates rocking radiation damping at the
low dimensionless frequencies of a tall building, so ``model: direct`` is there for a
user with better values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["SoilImpedance", "richart_circular"]


@dataclass(frozen=True)
class SoilImpedance:
    """
    Soil springs and dashpots acting at the foundation's centre of gravity s1.

    Attributes
    ----------
    k_EV, k_EH : float
        Vertical and horizontal springs [N/m].
    k_EK : float
        Rocking spring [N m/rad].
    r_EV, r_EH : float
        Vertical and horizontal dashpots [N s/m].
    r_EK : float
        Rocking dashpot [N m s/rad].
    """

    k_EV: float
    k_EH: float
    k_EK: float
    r_EV: float
    r_EH: float
    r_EK: float


def richart_circular(*, length_y: float, width_x: float, shear_modulus: float,
                     poisson: float, density: float, rocking_inertia: float
                     ) -> SoilImpedance:
    r"""
    Richart-Hall-Woods impedances of a rigid rectangular footing via equivalent circles.

    Parameters
    ----------
    length_y : float
        Footing length in the rocking plane (along y) [m].
    width_x : float
        Footing width out of the plane [m].
    shear_modulus : float
        Soil shear modulus G [Pa].
    poisson : float
        Soil Poisson ratio nu [-].
    density : float
        Soil mass density rho_s [kg/m^3].
    rocking_inertia : float
        Mass moment of inertia of the rocking body about its rocking axis [kg m^2]
        (enters the inertia ratio B_phi).

    Returns
    -------
    SoilImpedance

    Notes
    -----
    .. math::
        R_z = R_y = \sqrt{b e / \pi}, \quad R_\phi = (b^3 e / 3\pi)^{1/4} \\
        k_z = \frac{4 G R}{1-\nu}, \quad c_z = \frac{3.4 R^2 \sqrt{\rho G}}{1-\nu} \\
        k_y = \frac{32 (1-\nu) G R}{7 - 8\nu}, \quad
        c_y = \frac{18.4 (1-\nu) R^2 \sqrt{\rho G}}{7 - 8\nu} \\
        k_\phi = \frac{8 G R_\phi^3}{3 (1-\nu)}, \quad
        c_\phi = \frac{0.8 R_\phi^4 \sqrt{\rho G}}{(1-\nu)(1 + B_\phi)}, \quad
        B_\phi = \frac{3 (1-\nu) I_\phi}{8 \rho R_\phi^5}
    """
    g, nu, rho = shear_modulus, poisson, density
    r_area = math.sqrt(length_y * width_x / math.pi)
    r_rock = (length_y ** 3 * width_x / (3.0 * math.pi)) ** 0.25
    sqrt_rho_g = math.sqrt(rho * g)
    b_phi = 3.0 * (1.0 - nu) * rocking_inertia / (8.0 * rho * r_rock ** 5)
    return SoilImpedance(
        k_EV=4.0 * g * r_area / (1.0 - nu),
        k_EH=32.0 * (1.0 - nu) * g * r_area / (7.0 - 8.0 * nu),
        k_EK=8.0 * g * r_rock ** 3 / (3.0 * (1.0 - nu)),
        r_EV=3.4 * r_area ** 2 * sqrt_rho_g / (1.0 - nu),
        r_EH=18.4 * (1.0 - nu) * r_area ** 2 * sqrt_rho_g / (7.0 - 8.0 * nu),
        r_EK=0.8 * r_rock ** 4 * sqrt_rho_g / ((1.0 - nu) * (1.0 + b_phi)),
    )
