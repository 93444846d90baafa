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
Physical quantities and the one place where non-SI units are converted.

The paper states its soil data in technical units (kp, kp/m^2, kp/m^3 ...).  A
configuration value is either a plain number, taken as SI, or a string
``"<number> <unit>"``; the unit must belong to the quantity's dimension and is
converted here, once, to SI.  Nothing else in the package knows about kp.
"""

from __future__ import annotations

import math

from building_vibration.errors import BuildingVibrationError

__all__ = ["STANDARD_GRAVITY", "KILOPOND", "UNITS", "UnitError", "to_si", "si_unit"]

STANDARD_GRAVITY = 9.80665  # m/s^2, by definition (CGPM 1901)
KILOPOND = STANDARD_GRAVITY  # N: the weight of 1 kg under standard gravity

#: For each dimension: the SI unit first, then every accepted unit with its factor to SI.
UNITS: dict[str, dict[str, float]] = {
    "dimensionless": {"": 1.0, "-": 1.0},
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "km": 1e3},
    "mass": {"kg": 1.0, "t": 1e3, "kp s^2/m": KILOPOND},
    "density": {"kg/m^3": 1.0, "t/m^3": 1e3, "kp s^2/m^4": KILOPOND},
    "specific_weight": {"N/m^3": 1.0, "kN/m^3": 1e3, "kp/m^3": KILOPOND,
                        "Mp/m^3": 1e3 * KILOPOND},
    "stress": {"Pa": 1.0, "N/m^2": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9,
               "kp/m^2": KILOPOND, "kp/cm^2": 1e4 * KILOPOND},
    "velocity": {"m/s": 1.0, "km/h": 1.0 / 3.6},
    "acceleration": {"m/s^2": 1.0, "g": STANDARD_GRAVITY},
    "frequency": {"Hz": 1.0},
    "angular_frequency": {"rad/s": 1.0},
    "time": {"s": 1.0, "min": 60.0, "h": 3600.0},
    "stiffness": {"N/m": 1.0, "kN/m": 1e3, "MN/m": 1e6, "kp/m": KILOPOND},
    "damping": {"N s/m": 1.0, "kN s/m": 1e3, "MN s/m": 1e6, "kp s/m": KILOPOND},
    "rotational_stiffness": {"N m/rad": 1.0, "kN m/rad": 1e3, "MN m/rad": 1e6,
                             "kp m/rad": KILOPOND},
    "rotational_damping": {"N m s/rad": 1.0, "kN m s/rad": 1e3, "MN m s/rad": 1e6,
                           "kp m s/rad": KILOPOND},
    "psd_acceleration": {"m^2/s^3": 1.0},
}


class UnitError(BuildingVibrationError, ValueError):
    """A value whose unit is unknown or of the wrong dimension, or which is not a number."""


def si_unit(dimension: str) -> str:
    """
    Return the SI unit symbol of a dimension (the first unit listed for it).

    Parameters
    ----------
    dimension : str
        A key of :data:`UNITS`.
    """
    return next(iter(UNITS[dimension]))


def to_si(value: object, dimension: str) -> float:
    """
    Convert a configuration value to a float in SI.

    Parameters
    ----------
    value : float | int | str
        A number (already SI) or a string ``"<number> <unit>"`` such as ``"1200 kp/m^3"``.
    dimension : str
        The quantity's dimension, a key of :data:`UNITS`.

    Returns
    -------
    float
        The value in the SI unit of ``dimension``.

    Raises
    ------
    UnitError
        If the value is not a number, is NaN or infinite, or carries a unit that is not
        one of the dimension's units.
    """
    units = UNITS[dimension]
    if isinstance(value, bool):
        raise UnitError(f"expected a number in {si_unit(dimension) or 'no unit'}, got {value!r}")
    if isinstance(value, (int, float)):
        number, factor = float(value), 1.0
    elif isinstance(value, str):
        text = value.strip()
        head, _, unit = text.partition(" ")
        unit = " ".join(unit.split())
        try:
            number = float(head)
        except ValueError:
            raise UnitError(f"expected '<number> <unit>', got {value!r}") from None
        if not math.isfinite(number):
            raise UnitError(f"expected a finite number, got {value!r}")
        if not unit:
            unit = si_unit(dimension)  # a bare number is SI, as an unquoted YAML number
        if unit not in units:
            allowed = ", ".join(repr(u) for u in units if u)
            raise UnitError(f"unit {unit!r} is not a unit of {dimension.replace('_', ' ')}"
                            f" (allowed: {allowed or 'none, the value is dimensionless'})")
        factor = units[unit]
    else:
        raise UnitError(f"expected a number in {si_unit(dimension) or 'no unit'}, "
                        f"got {type(value).__name__} {value!r}")
    if not math.isfinite(number):
        raise UnitError(f"expected a finite number, got {value!r}")
    return number * factor
