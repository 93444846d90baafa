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
Configuration files: YAML loading, command-line overrides and validation.

A configuration is a YAML mapping of sections (``building``, ``foundation``, ``soil``,
``connection``, ...) to mappings of keys.  Every key is declared in :data:`SCHEMA` with
its dimension and the values it allows; a value is a number in SI or a string
``"<number> <unit>"`` (see :mod:`building_vibration.units`).  Anything else - an
unknown section or key, a value outside its range, NaN, a unit of the wrong
dimension - is refused with a :class:`ConfigError` that names the key, the value and
what is allowed.  Nothing is clamped or silently fixed.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import yaml

from building_vibration.errors import BuildingVibrationError
from building_vibration.ground import ENVELOPES, SOIL_PRESETS
from building_vibration.ground import MODELS as GROUND_MODELS
from building_vibration.units import UNITS, UnitError, si_unit, to_si
from building_vibration.wind import SPECTRA as WIND_SPECTRA

__all__ = ["ConfigError", "Field", "SCHEMA", "load_config", "parse_override",
           "default_config_path", "validate", "read_yaml", "Config", "with_values",
           "config_yaml"]

Config = dict[str, dict[str, Any]]


class ConfigError(BuildingVibrationError, ValueError):
    """A configuration that cannot be used; the message says which key and why."""


def _positive(x: float) -> str | None:
    return None if x > 0 else "must be > 0"


def _nonnegative(x: float) -> str | None:
    return None if x >= 0 else "must be >= 0"


def _poisson(x: float) -> str | None:
    return None if 0 <= x < 0.5 else "must be in [0, 0.5)"


def _damping_ratio(x: float) -> str | None:
    return None if 0 <= x < 1 else "must be in [0, 1)"


def _above_one(x: float) -> str | None:
    return None if x > 1 else "must be > 1"


def _fraction(x: float) -> str | None:
    return None if 0 < x <= 1 else "must be in (0, 1]"


def _at_least_two(x: float) -> str | None:
    return None if x >= 2 else "must be >= 2"


def _text(x: object) -> str | None:
    return None if isinstance(x, str) and x.strip() else "must be a non-empty text"


@dataclass(frozen=True)
class Field:
    """
    One configuration key.

    Attributes
    ----------
    dimension : str
        A dimension of :data:`building_vibration.units.UNITS`, or ``"choice"``,
        ``"integer"`` or ``"boolean"``.
    description : str
        What the value means (units are added from ``dimension``).
    check : callable
        Returns an error text for a disallowed SI value, or None.
    choices : tuple of str
        The allowed names when ``dimension == "choice"``.
    required : bool
        Whether the key must be present.
    default : object
        The value used when an optional key is absent (None: not given).
    """

    dimension: str
    description: str
    check: Callable[[float], str | None] = _positive
    choices: tuple[str, ...] = ()
    required: bool = True
    default: Any = None

    def describe_allowed(self) -> str:
        """Return a short text of what values the field accepts."""
        if self.dimension == "choice":
            return "one of " + ", ".join(self.choices)
        if self.dimension == "boolean":
            return "true or false"
        if self.dimension == "text":
            return "a text (file path)"
        probe = {_positive: "> 0", _nonnegative: ">= 0", _poisson: "in [0, 0.5)",
                 _damping_ratio: "in [0, 1)", _above_one: "> 1", _fraction: "in (0, 1]",
                 _at_least_two: ">= 2"}.get(
                     self.check, "see the documentation")
        unit = si_unit(self.dimension) if self.dimension in UNITS else ""
        return f"{probe}{' ' + unit if unit else ''}"


def _optional(dimension: str, description: str, check=_positive, default=None) -> Field:
    return Field(dimension, description, check, required=False, default=default)


def _choice(description: str, choices: Iterable[str], default: str) -> Field:
    return Field("choice", description, choices=tuple(choices), required=False,
                 default=default)


def _flag(description: str, default: bool) -> Field:
    return Field("boolean", description, required=False, default=default)


SOIL_MODELS = ("richart_circular", "direct")
GROUND_SOILS = tuple(SOIL_PRESETS)
COMPONENTS = ("horizontal", "vertical")
CONNECTION_MODELS = ("sway_target", "direct")

#: Every section and key a configuration may hold.
SCHEMA: dict[str, dict[str, Field]] = {
    "building": {
        "a": Field("length", "tower plan width across the wind (out of plane)"),
        "b": Field("length", "tower plan depth along the wind (in the rocking plane)"),
        "c": Field("length", "tower height"),
        "density_ratio": _optional("dimensionless", "tower density / foundation density "
                                   "(paper assumption 9: 0.1)", _fraction, 0.1),
    },
    "foundation": {
        "a_F": Field("length", "foundation plan width across the wind"),
        "e": Field("length", "foundation plan length along the wind (y)"),
        "d": Field("length", "foundation block thickness"),
        "rho_1": Field("density", "foundation density"),
    },
    "soil": {
        "unit_weight": Field("specific_weight", "soil specific weight gamma_S"),
        "E_d": Field("stress", "soil dynamic modulus of elasticity"),
        "v_S": Field("velocity", "soil compression-wave velocity (paper r_b = E_d / v_S)"),
        "poisson": _optional("dimensionless", "soil Poisson ratio (for the half-space "
                             "impedances)", _poisson, 0.35),
        "model": _choice("soil spring/dashpot model: richart_circular (Richart, Hall & "
                         "Woods 1970, equivalent circular footing) or direct (k_E*, r_E* "
                         "given)", SOIL_MODELS, "richart_circular"),
        "k_EV": _optional("stiffness", "vertical soil spring (model: direct)"),
        "k_EH": _optional("stiffness", "horizontal soil spring (model: direct)"),
        "k_EK": _optional("rotational_stiffness", "rocking soil spring (model: direct)"),
        "r_EV": _optional("damping", "vertical soil dashpot (model: direct)", _nonnegative),
        "r_EH": _optional("damping", "horizontal soil dashpot (model: direct)", _nonnegative),
        "r_EK": _optional("rotational_damping", "rocking soil dashpot (model: direct)",
                          _nonnegative),
    },
    "connection": {
        "model": _choice("building-foundation connection: sway_target (derived from a "
                         "fixed-base sway frequency and damping ratio) or direct",
                         CONNECTION_MODELS, "sway_target"),
        "sway_frequency": _optional("frequency", "target fixed-base fundamental sway "
                                    "frequency (model: sway_target)"),
        "sway_damping_ratio": _optional("dimensionless", "target damping ratio of the "
                                        "fixed-base sway mode (model: sway_target)",
                                        _damping_ratio),
        "shear_frequency_ratio": _optional("dimensionless", "uncoupled base-shear "
                                           "frequency sqrt(2 k_H / m2) over the sway "
                                           "frequency (model: sway_target)",
                                           _above_one, 4.0),
        "k_V": _optional("stiffness", "vertical connection spring per point (model: direct)"),
        "k_H": _optional("stiffness", "horizontal connection spring per point "
                         "(model: direct)"),
        "r_V": _optional("damping", "vertical connection dashpot per point (model: direct)",
                         _nonnegative),
        "r_H": _optional("damping", "horizontal connection dashpot per point "
                         "(model: direct)", _nonnegative),
    },
    "excitation": {
        "wind": _flag("stream the turbulent wind force W and moment M_W", True),
        "earthquake": _flag("stream the earthquake ground motion Uz, Uy", False),
        "rate": _optional("frequency", "sample rate of the excitation stream", default=200.0),
    },
    "wind": {
        "mean_speed": _optional("velocity", "mean wind speed U(H) at the top, H = c",
                                default=30.0),
        "alpha": _optional("dimensionless", "power-law profile exponent (0.16 open "
                           "country, 0.28 suburbs, 0.40 city centre)", _positive, 0.16),
        "spectrum": _choice("turbulence spectrum: davenport (height-independent, paper "
                            "assumption 12) or kaimal", WIND_SPECTRA, "davenport"),
        "surface_drag": _optional("dimensionless", "Davenport surface drag coefficient "
                                  "kappa (0.005 open country, 0.015-0.02 suburbs)",
                                  _positive, 0.005),
        "roughness_length": _optional("length", "terrain roughness length z0 (Kaimal "
                                      "friction velocity)", default=0.05),
        "coherence_decay": _optional("dimensionless", "Davenport coherence decay C_z",
                                     _positive, 10.0),
        "heights": Field("integer", "number N of heights (strips) of the wind field",
                         _at_least_two, required=False, default=20),
        "air_density": _optional("density", "air density rho", default=1.25),
        "pressure_coefficient": _optional("dimensionless", "average load factor C_p of "
                                          "the building (paper assumption 11)",
                                          _positive, 1.3),
        "include_mean": _flag("add the static mean wind load to W and M_W", False),
        "include_quadratic": _flag("add the quadratic turbulence term C_p rho/2 U'^2",
                                   False),
        "spectrum_kernel_duration": _optional("time", "length of the turbulence-spectrum "
                                              "FIR kernels", default=600.0),
        "coherence_kernel_duration": _optional("time", "length of the coherence FIR "
                                               "kernels", default=120.0),
    },
    "ground_motion": {
        "model": _choice("ground-motion spectrum: clough_penzien or kanai_tajimi "
                         "(with a far high-pass so displacement stays finite)",
                         GROUND_MODELS, "clough_penzien"),
        "soil": _choice("filter preset: firm (15 rad/s, 0.6), medium (10, 0.4) or soft "
                        "(5, 0.2)", GROUND_SOILS, "medium"),
        "omega_g": _optional("angular_frequency", "ground filter frequency (overrides "
                             "the preset)"),
        "zeta_g": _optional("dimensionless", "ground filter damping (overrides the "
                            "preset)", _damping_ratio),
        "omega_f": _optional("angular_frequency", "Clough-Penzien high-pass frequency "
                             "(overrides the preset)"),
        "zeta_f": _optional("dimensionless", "Clough-Penzien high-pass damping "
                            "(overrides the preset)", _damping_ratio),
        "pga": _optional("acceleration", "target peak horizontal ground acceleration "
                         "= peak_factor x RMS of the stationary acceleration",
                         default=1.0),
        "s0": _optional("psd_acceleration", "two-sided white-noise intensity S0 of the "
                        "horizontal motion (instead of pga)"),
        "peak_factor": _optional("dimensionless", "peak / RMS ratio used with pga",
                                 _positive, 3.0),
        "vertical_ratio": _optional("dimensionless", "vertical / horizontal amplitude "
                                    "ratio", _nonnegative, 2.0 / 3.0),
        "envelope": _choice("modulating function: stationary, jennings_housner_tsai or "
                            "saragoni_hart", ENVELOPES, "stationary"),
        "start": _optional("time", "onset of the shaking", _nonnegative, 0.0),
        "rise": _optional("time", "Jennings-Housner-Tsai rise time t1", default=2.0),
        "plateau_end": _optional("time", "Jennings-Housner-Tsai end of strong motion t2",
                                 default=12.0),
        "decay": _optional("frequency", "Jennings-Housner-Tsai decay rate c [1/s]",
                           default=0.3),
        "sh_b": _optional("dimensionless", "Saragoni-Hart exponent b", _positive, 2.0),
        "sh_c": _optional("frequency", "Saragoni-Hart decay rate c [1/s]", default=0.25),
        "record": Field("text", "recorded accelerogram (.AT2 in g, or .csv of time [s], "
                        "acceleration [m/s^2]) used instead of the stochastic model",
                        _text, required=False),
        "record_component": _choice("direction the record drives", COMPONENTS,
                                    "horizontal"),
        "record_scale": _optional("dimensionless", "factor on the record", _positive, 1.0),
    },
}


def _validate_value(section: str, key: str, field: Field, value: Any) -> Any:
    where = f"{section}.{key}"
    if field.dimension == "choice":
        if not isinstance(value, str) or value not in field.choices:
            raise ConfigError(f"{where} = {value!r}: {field.describe_allowed()}")
        return value
    if field.dimension == "boolean":
        if not isinstance(value, bool):
            raise ConfigError(f"{where} = {value!r}: must be true or false")
        return value
    if field.dimension == "text":
        problem = field.check(value)
        if problem:
            raise ConfigError(f"{where} = {value!r}: {problem}")
        return value
    if field.dimension == "integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} = {value!r}: must be an integer "
                              f"({field.describe_allowed()})")
        problem = field.check(value)
        if problem:
            raise ConfigError(f"{where} = {value!r}: {problem}")
        return value
    try:
        si = to_si(value, field.dimension)
    except UnitError as exc:
        raise ConfigError(f"{where} = {value!r}: {exc}") from None
    problem = field.check(si)
    if problem:
        unit = si_unit(field.dimension)
        raise ConfigError(f"{where} = {value!r}: {problem}{' ' + unit if unit else ''}"
                          f" ({field.description})")
    return si


def validate(raw: Mapping[str, Any], schema: Mapping[str, Mapping[str, Field]] = SCHEMA
             ) -> Config:
    """
    Check a raw configuration mapping against the schema and convert it to SI.

    Parameters
    ----------
    raw : mapping
        Sections to mappings of keys to raw values (numbers or ``"<number> <unit>"``).
    schema : mapping, optional
        The schema to check against; :data:`SCHEMA` by default.

    Returns
    -------
    dict
        Every section of the schema with every key, values in SI; absent optional keys
        hold their default (None when there is none).

    Raises
    ------
    ConfigError
        For an unknown section or key, a missing required key or a disallowed value.
    """
    if not isinstance(raw, Mapping):
        raise ConfigError(f"a configuration must be a mapping of sections, got "
                          f"{type(raw).__name__}")
    for section in raw:
        if section not in schema:
            raise ConfigError(f"unknown section {section!r} (allowed: "
                              f"{', '.join(schema)})")
    resolved: Config = {}
    for section, fields in schema.items():
        given = raw.get(section) or {}
        if not isinstance(given, Mapping):
            raise ConfigError(f"section {section!r} must be a mapping of keys, got "
                              f"{given!r}")
        for key in given:
            if key not in fields:
                raise ConfigError(f"unknown key {section}.{key} (allowed: "
                                  f"{', '.join(fields)})")
        values: dict[str, Any] = {}
        for key, field in fields.items():
            if key in given and given[key] is not None:
                values[key] = _validate_value(section, key, field, given[key])
            elif field.required:
                raise ConfigError(f"missing key {section}.{key}: {field.description} "
                                  f"({field.describe_allowed()})")
            else:
                values[key] = field.default
        resolved[section] = values
    return resolved


def parse_override(text: str) -> tuple[str, str, Any]:
    """
    Parse one ``--set section.key=value`` override.

    The value is read as YAML, so ``200``, ``2.5e7``, ``"30.6e6 kp/m^2"``, ``true`` and
    names all work.

    Raises
    ------
    ConfigError
        If the text is not of the form ``section.key=value``.
    """
    path, sep, value_text = text.partition("=")
    section, dot, key = path.strip().partition(".")
    if not sep or not dot or not section or not key or "." in key:
        raise ConfigError(f"--set {text!r}: expected section.key=value, e.g. "
                          f"building.c=200")
    try:
        value = yaml.safe_load(value_text)
    except yaml.YAMLError:
        value = value_text
    return section, key.strip(), value


def default_config_path() -> Path:
    """
    Return the reference building configuration shipped with the package.

    Looked up in the install's share directory (pip or colcon layout) and then in the
    source tree, so the CLI works both installed and from a checkout.
    """
    candidates = []
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in [*prefixes, sys.prefix]:
        candidates.append(Path(prefix) / "share" / "building_vibration" / "config"
                          / "building.yaml")
    candidates.append(Path(__file__).resolve().parent.parent / "config" / "building.yaml")
    for path in candidates:
        if path.is_file():
            return path
    raise ConfigError("the reference configuration config/building.yaml was not found; "
                      "give one with --config")


def read_yaml(path: str | os.PathLike) -> dict:
    """
    Read a YAML configuration file into a raw mapping.

    Raises
    ------
    ConfigError
        If the file is missing, unreadable or not valid YAML.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read configuration {path}: {exc.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"configuration {path} is not valid YAML: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"configuration {path} must be a mapping of sections")
    return data


def load_config(path: str | os.PathLike | None = None, overrides: Iterable[str] = (),
                schema: Mapping[str, Mapping[str, Field]] = SCHEMA) -> Config:
    """
    Load, override and validate a configuration.

    Parameters
    ----------
    path : path-like, optional
        The YAML file; the reference building (:func:`default_config_path`) if None.
    overrides : iterable of str
        ``section.key=value`` strings applied on top of the file, in order.
    schema : mapping, optional
        The schema to validate against.

    Returns
    -------
    dict
        The validated configuration in SI (see :func:`validate`).

    Raises
    ------
    ConfigError
        For any problem with the file, the overrides or the values.
    """
    source = Path(default_config_path() if path is None else path)
    raw = read_yaml(source)
    # A record named in a file is found relative to that file (a scenario shipped in
    # config/scenarios/ names ../records/...); one given by --set, relative to the
    # working directory.
    motion = raw.get("ground_motion")
    if isinstance(motion, dict) and isinstance(motion.get("record"), str) and \
            motion["record"].strip() and not Path(motion["record"]).is_absolute():
        motion["record"] = str((source.parent / motion["record"]).resolve())
    for text in overrides:
        section, key, value = parse_override(text)
        current = raw.get(section)
        if current is None:
            current = raw[section] = {}
        elif not isinstance(current, dict):
            raise ConfigError(f"section {section!r} must be a mapping of keys")
        current[key] = value
    return validate(raw, schema)


def with_values(config: Config, values: Mapping[str, Any],
                schema: Mapping[str, Mapping[str, Field]] = SCHEMA) -> Config:
    """
    A copy of a validated configuration with some values replaced.

    ``values`` maps ``"section.key"`` to a value given the way a file gives it (SI
    number, ``"<number> <unit>"``, name, boolean); each is checked exactly as on load.
    This is how a node applies its ROS parameters without reading any file again.

    Raises
    ------
    ConfigError
        For an unknown key or a disallowed value.
    """
    out = {section: dict(keys) for section, keys in config.items()}
    for path, value in values.items():
        section, _, key = path.partition(".")
        field = schema.get(section, {}).get(key)
        if field is None:
            raise ConfigError(f"unknown key {path}")
        if value is None:
            if field.required:
                raise ConfigError(f"missing key {path}: {field.description}")
            out[section][key] = field.default
        else:
            out[section][key] = _validate_value(section, key, field, value)
    return out


def config_yaml(config: Config, comment: str = "") -> str:
    """
    A validated configuration as YAML (SI values) that loads back to the same values.

    A record path is written absolute, so the file may be read from anywhere.
    """
    data = {section: dict(keys) for section, keys in config.items()}
    record = data.get("ground_motion", {}).get("record")
    if record:
        data["ground_motion"]["record"] = str(Path(record).resolve())
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + yaml.safe_dump(data, sort_keys=False)
