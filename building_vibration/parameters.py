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
Physical parameters of the building-foundation-soil model, all in SI.

:func:`resolve` turns a validated configuration (:mod:`building_vibration.config`)
into :class:`PhysicalParameters`: the given dimensions and material values plus every
derived quantity of the paper's appendix (foundation and co-vibrating soil masses and
inertias, tower mass and inertia), the soil springs and dashpots
(:mod:`building_vibration.soil`) and the building-foundation connection.

Connection rule (``connection.model: sway_target``)
-------------------------------------------------------
With the foundation held fixed, the tower's horizontal and rocking coordinates
(y2, phi2) form a 2-DOF system with stiffness
``[[2 k_H, -c k_H], [-c k_H, c^2/2 k_H + b^2/2 k_V]]`` and mass ``diag(m2, J2)``.
k_H is set from the uncoupled base-shear frequency,
``2 k_H / m2 = (ratio * omega_s)^2``, and k_V is then solved in closed form so that the
lower eigenvalue of that 2-DOF system is exactly ``omega_s^2`` (the target fixed-base
sway frequency).  Dashpots are stiffness-proportional, ``r = (2 zeta / omega_s) k``, which
gives the fixed-base sway mode exactly the damping ratio zeta.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from building_vibration.fields import (
    Config,
    ConfigError,
    Field,
    Section,
    above_one,
    bounded,
    choice,
    damping_ratio,
    fraction,
    nonnegative,
    optional,
    poisson,
)
from building_vibration.soil import SoilImpedance, richart_circular
from building_vibration.units import STANDARD_GRAVITY

__all__ = ["PhysicalParameters", "resolve", "LORENZ_SOIL_MASS_COEFFICIENT",
           "sway_target_connection", "BUILDING_FIELDS", "FOUNDATION_FIELDS",
           "SOIL_FIELDS", "CONNECTION_FIELDS", "BuildingSection", "FoundationSection",
           "SoilSection", "ConnectionSection"]

#: Lorenz (1955): co-vibrating soil weight W_S = 0.835 A_F^(4/3) tonne-force, A_F in m^2,
#: i.e. a mass of 835 A_F^(4/3) kg.
LORENZ_SOIL_MASS_COEFFICIENT = 835.0  # kg / m^(8/3)

SOIL_MODELS = ("richart_circular", "direct")
CONNECTION_MODELS = ("sway_target", "direct")

#: the ``building`` section of a configuration
BUILDING_FIELDS: dict[str, Field] = {
    "a": Field("length", "tower plan width across the wind (out of plane)"),
    "b": Field("length", "tower plan depth along the wind (in the rocking plane)"),
    "c": Field("length", "tower height"),
    "density_ratio": optional("dimensionless", "tower density / foundation density "
                              "(paper assumption 9: 0.1)", fraction, 0.1),
}
# physically sensible (least, greatest) SI values of the building keys
BUILDING_FIELDS = bounded(BUILDING_FIELDS, {
    "a": (1.0, 500.0), "b": (1.0, 500.0), "c": (5.0, 1000.0), "density_ratio": (0.001, None)
})


@dataclass(frozen=True)
class BuildingSection(Section):
    """The validated ``building`` section (SI; keys and meanings: ``BUILDING_FIELDS``)."""

    a: float
    b: float
    c: float
    density_ratio: float

#: the ``foundation`` section of a configuration
FOUNDATION_FIELDS: dict[str, Field] = {
    "a_F": Field("length", "foundation plan width across the wind"),
    "e": Field("length", "foundation plan length along the wind (y)"),
    "d": Field("length", "foundation block thickness"),
    "rho_1": Field("density", "foundation density"),
}
# physically sensible (least, greatest) SI values of the foundation keys
FOUNDATION_FIELDS = bounded(FOUNDATION_FIELDS, {
    "a_F": (1.0, 1000.0), "e": (1.0, 1000.0), "d": (0.1, 100.0), "rho_1": (100.0, 20000.0)
})


@dataclass(frozen=True)
class FoundationSection(Section):
    """The validated ``foundation`` section (SI; keys: ``FOUNDATION_FIELDS``)."""

    a_F: float
    e: float
    d: float
    rho_1: float

#: the ``soil`` section of a configuration
SOIL_FIELDS: dict[str, Field] = {
    "unit_weight": Field("specific_weight", "soil specific weight gamma_S"),
    "E_d": Field("stress", "soil dynamic modulus of elasticity"),
    "v_S": Field("velocity", "soil compression-wave velocity (paper r_b = E_d / v_S)"),
    "poisson": optional("dimensionless", "soil Poisson ratio (for the half-space "
                        "impedances)", poisson, 0.35),
    "model": choice("soil spring/dashpot model: richart_circular (Richart, Hall & "
                    "Woods 1970, equivalent circular footing) or direct (k_E*, r_E* "
                    "given)", SOIL_MODELS, "richart_circular"),
    "k_EV": optional("stiffness", "vertical soil spring (model: direct)"),
    "k_EH": optional("stiffness", "horizontal soil spring (model: direct)"),
    "k_EK": optional("rotational_stiffness", "rocking soil spring (model: direct)"),
    "r_EV": optional("damping", "vertical soil dashpot (model: direct)", nonnegative),
    "r_EH": optional("damping", "horizontal soil dashpot (model: direct)", nonnegative),
    "r_EK": optional("rotational_damping", "rocking soil dashpot (model: direct)",
                     nonnegative),
}
# physically sensible (least, greatest) SI values of the soil keys
SOIL_FIELDS = bounded(SOIL_FIELDS, {
    "unit_weight": (1000.0, 50000.0), "E_d": (100000.0, 1000000000000.0),
    "v_S": (10.0, 10000.0), "k_EV": (1000.0, 100000000000000.0),
    "k_EH": (1000.0, 100000000000000.0), "k_EK": (1000.0, 1e+18),
    "r_EV": (None, 100000000000000.0), "r_EH": (None, 100000000000000.0),
    "r_EK": (None, 1e+18)
})


@dataclass(frozen=True)
class SoilSection(Section):
    """The validated ``soil`` section (SI; keys and meanings: ``SOIL_FIELDS``)."""

    unit_weight: float
    E_d: float
    v_S: float
    poisson: float
    model: str
    k_EV: float | None
    k_EH: float | None
    k_EK: float | None
    r_EV: float | None
    r_EH: float | None
    r_EK: float | None

#: the ``connection`` section of a configuration
CONNECTION_FIELDS: dict[str, Field] = {
    "model": choice("building-foundation connection: sway_target (derived from a "
                    "fixed-base sway frequency and damping ratio) or direct",
                    CONNECTION_MODELS, "sway_target"),
    "sway_frequency": optional("frequency", "target fixed-base fundamental sway "
                               "frequency (model: sway_target)"),
    "sway_damping_ratio": optional("dimensionless", "target damping ratio of the "
                                  "fixed-base sway mode (model: sway_target)",
                                  damping_ratio),
    "shear_frequency_ratio": optional("dimensionless", "uncoupled base-shear "
                                      "frequency sqrt(2 k_H / m2) over the sway "
                                      "frequency (model: sway_target)",
                                      above_one, 4.0),
    "k_V": optional("stiffness", "vertical connection spring per point (model: direct)"),
    "k_H": optional("stiffness", "horizontal connection spring per point "
                    "(model: direct)"),
    "r_V": optional("damping", "vertical connection dashpot per point (model: direct)",
                    nonnegative),
    "r_H": optional("damping", "horizontal connection dashpot per point "
                    "(model: direct)", nonnegative),
}
# physically sensible (least, greatest) SI values of the connection keys
CONNECTION_FIELDS = bounded(CONNECTION_FIELDS, {
    "sway_frequency": (0.01, 50.0), "shear_frequency_ratio": (None, 100.0),
    "k_V": (1000.0, 100000000000000.0), "k_H": (1000.0, 100000000000000.0),
    "r_V": (None, 100000000000000.0), "r_H": (None, 100000000000000.0)
})


@dataclass(frozen=True)
class ConnectionSection(Section):
    """The validated ``connection`` section (SI; keys: ``CONNECTION_FIELDS``)."""

    model: str
    sway_frequency: float | None
    sway_damping_ratio: float | None
    shear_frequency_ratio: float
    k_V: float | None
    k_H: float | None
    r_V: float | None
    r_H: float | None



@dataclass(frozen=True)
class PhysicalParameters:
    """
    Every resolved physical parameter of the model [SI].

    Geometry [m]: a, b, c (tower), a_F, e, d (foundation), h (co-vibrating soil layer
    thickness), l_F, l_S (distances of the block's and the soil's centroids from the
    combined centroid).  Densities [kg/m^3]: rho_1, rho_2, rho_S.  Masses [kg]: m_F,
    m_S, m1, m2; inertias about the x axis through each centroid [kg m^2]: J_F, J_S,
    J1, J2.  Soil: unit_weight [N/m^3], E_d, G_S [Pa], v_S [m/s], poisson [-],
    r_b [N s/m^3] (paper's radiation damping constant per unit area).  Springs [N/m,
    N m/rad] and dashpots [N s/m, N m s/rad]: k_EV, k_EH, k_EK, r_EV, r_EH, r_EK (soil),
    k_V, k_H, r_V, r_H (connection, per point C/D).
    """

    a: float
    b: float
    c: float
    a_F: float
    e: float
    d: float
    rho_1: float
    rho_2: float
    m_F: float
    J_F: float
    m_S: float
    h: float
    J_S: float
    l_F: float
    l_S: float
    m1: float
    J1: float
    m2: float
    J2: float
    unit_weight: float
    rho_S: float
    E_d: float
    G_S: float
    v_S: float
    poisson: float
    r_b: float
    k_EV: float
    k_EH: float
    k_EK: float
    r_EV: float
    r_EH: float
    r_EK: float
    k_V: float
    k_H: float
    r_V: float
    r_H: float

    def as_dict(self) -> dict[str, float]:
        """Return the parameters as a plain mapping (for JSON reports)."""
        return dataclasses.asdict(self)

    def replace(self, **changes: float) -> "PhysicalParameters":
        """Return a copy with some fields changed (no re-derivation)."""
        return dataclasses.replace(self, **changes)


def sway_target_connection(*, m2: float, J2: float, b: float, c: float,
                           sway_frequency: float, damping_ratio: float,
                           shear_frequency_ratio: float) -> tuple[float, float, float, float]:
    """
    Connection springs and dashpots giving a target fixed-base sway mode.

    Parameters
    ----------
    m2, J2 : float
        Tower mass [kg] and centroidal inertia [kg m^2].
    b, c : float
        Tower depth along the wind and height [m].
    sway_frequency : float
        Target fixed-base fundamental frequency [Hz].
    damping_ratio : float
        Target damping ratio of that mode [-].
    shear_frequency_ratio : float
        sqrt(2 k_H / m2) / omega_s [-], > 1.

    Returns
    -------
    tuple of float
        (k_V, k_H, r_V, r_H) per connection point [N/m, N/m, N s/m, N s/m].
    """
    w2 = (2.0 * math.pi * sway_frequency) ** 2
    k_h = 0.5 * m2 * shear_frequency_ratio ** 2 * w2
    # det([[2kH - w2 m2, -c kH], [-c kH, c^2/2 kH + b^2/2 kV - w2 J2]]) = 0, solved for kV;
    # 2kH > w2 m2 makes w2 the lower root and kV > 0.
    k_v = 2.0 / b ** 2 * (c ** 2 * k_h ** 2 / (2.0 * k_h - w2 * m2) + w2 * J2
                          - 0.5 * c ** 2 * k_h)
    beta = 2.0 * damping_ratio / math.sqrt(w2)
    return k_v, k_h, beta * k_v, beta * k_h


def _soil(config: Config, *, rho_s: float, g_s: float, a_f: float, e: float,
          rocking_inertia: float) -> SoilImpedance:
    soil = config["soil"]
    keys = ("k_EV", "k_EH", "k_EK", "r_EV", "r_EH", "r_EK")
    if soil["model"] == "direct":
        missing = [k for k in keys if soil[k] is None]
        if missing:
            raise ConfigError(f"soil.model = 'direct' needs soil.{', soil.'.join(missing)}")
        return SoilImpedance(**{k: soil[k] for k in keys})
    given = [k for k in keys if soil[k] is not None]
    if given:
        raise ConfigError(f"soil.{given[0]} is given but soil.model = {soil['model']!r} "
                          f"derives it; set soil.model: direct to give springs directly")
    return richart_circular(length_y=e, width_x=a_f, shear_modulus=g_s,
                            poisson=soil["poisson"], density=rho_s,
                            rocking_inertia=rocking_inertia)


def _connection(config: Config, *, m2: float, J2: float, b: float, c: float
                ) -> tuple[float, float, float, float]:
    conn = config["connection"]
    direct = ("k_V", "k_H", "r_V", "r_H")
    target = ("sway_frequency", "sway_damping_ratio")
    if conn["model"] == "direct":
        missing = [k for k in direct if conn[k] is None]
        if missing:
            raise ConfigError(f"connection.model = 'direct' needs connection."
                              f"{', connection.'.join(missing)}")
        return conn["k_V"], conn["k_H"], conn["r_V"], conn["r_H"]
    missing = [k for k in target if conn[k] is None]
    if missing:
        raise ConfigError(f"connection.model = 'sway_target' needs connection."
                          f"{', connection.'.join(missing)}")
    given = [k for k in direct if conn[k] is not None]
    if given:
        raise ConfigError(f"connection.{given[0]} is given but connection.model = "
                          f"'sway_target' derives it; set connection.model: direct")
    return sway_target_connection(m2=m2, J2=J2, b=b, c=c,
                                  sway_frequency=conn["sway_frequency"],
                                  damping_ratio=conn["sway_damping_ratio"],
                                  shear_frequency_ratio=conn["shear_frequency_ratio"])


def resolve(config: Config) -> PhysicalParameters:
    """
    Derive every physical parameter from a validated configuration (paper, appendix).

    Parameters
    ----------
    config : dict
        Output of :func:`building_vibration.config.load_config`.

    Returns
    -------
    PhysicalParameters

    Raises
    ------
    ConfigError
        If a model choice lacks the values it needs or is given values it derives.
    """
    bld, fnd, soil = config["building"], config["foundation"], config["soil"]
    a, b, c = bld["a"], bld["b"], bld["c"]
    a_f, e, d, rho_1 = fnd["a_F"], fnd["e"], fnd["d"], fnd["rho_1"]

    m_f = rho_1 * a_f * e * d
    j_f = m_f * (d ** 2 + e ** 2) / 12.0
    area = a_f * e
    m_s = LORENZ_SOIL_MASS_COEFFICIENT * area ** (4.0 / 3.0)
    h = m_s * STANDARD_GRAVITY / (area * soil["unit_weight"])
    j_s = m_s * (h ** 2 + e ** 2) / 12.0
    ratio = m_s / m_f
    l_f = ratio * 0.5 * (d + h) / (1.0 + ratio)
    l_s = 0.5 * (d + h) - l_f
    m1 = m_f + m_s
    j1 = j_f + m_f * l_f ** 2 + j_s + m_s * l_s ** 2

    rho_2 = bld["density_ratio"] * rho_1
    m2 = rho_2 * a * b * c
    j2 = m2 * (b ** 2 + c ** 2) / 12.0

    rho_s = soil["unit_weight"] / STANDARD_GRAVITY
    g_s = soil["E_d"] / (2.0 * (1.0 + soil["poisson"]))
    imp = _soil(config, rho_s=rho_s, g_s=g_s, a_f=a_f, e=e, rocking_inertia=j1)
    k_v, k_h, r_v, r_h = _connection(config, m2=m2, J2=j2, b=b, c=c)

    return PhysicalParameters(
        a=a, b=b, c=c, a_F=a_f, e=e, d=d, rho_1=rho_1, rho_2=rho_2,
        m_F=m_f, J_F=j_f, m_S=m_s, h=h, J_S=j_s, l_F=l_f, l_S=l_s, m1=m1, J1=j1,
        m2=m2, J2=j2, unit_weight=soil["unit_weight"], rho_S=rho_s, E_d=soil["E_d"],
        G_S=g_s, v_S=soil["v_S"], poisson=soil["poisson"], r_b=soil["E_d"] / soil["v_S"],
        k_EV=imp.k_EV, k_EH=imp.k_EH, k_EK=imp.k_EK,
        r_EV=imp.r_EV, r_EH=imp.r_EH, r_EK=imp.r_EK,
        k_V=k_v, k_H=k_h, r_V=r_v, r_H=r_h,
    )
