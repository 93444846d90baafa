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
from types import MappingProxyType
from typing import Any, Iterable, Mapping

import yaml

from building_vibration.excitation import EXCITATION_FIELDS, ExcitationSection
from building_vibration.fields import Config, ConfigError, Field, Section, show, validate_value
from building_vibration.ground import GROUND_MOTION_FIELDS, GroundMotionSection
from building_vibration.parameters import (
    BUILDING_FIELDS,
    CONNECTION_FIELDS,
    FOUNDATION_FIELDS,
    SOIL_FIELDS,
    BuildingSection,
    ConnectionSection,
    FoundationSection,
    SoilSection,
)
from building_vibration.wind import WIND_FIELDS, WindSection

__all__ = ["ConfigError", "Field", "SCHEMA", "load_config", "parse_override",
           "default_config_path", "validate", "read_yaml", "Config", "with_values",
           "config_yaml", "Configuration", "SECTIONS", "parse_yaml",
           "MAX_CONFIG_BYTES"]

#: Every section and key a configuration may hold: the sections of the modules that own
#: them (their defaults, units and ranges live there, once).
SCHEMA: dict[str, dict[str, Field]] = {
    "building": BUILDING_FIELDS,
    "foundation": FOUNDATION_FIELDS,
    "soil": SOIL_FIELDS,
    "connection": CONNECTION_FIELDS,
    "excitation": EXCITATION_FIELDS,
    "wind": WIND_FIELDS,
    "ground_motion": GROUND_MOTION_FIELDS,
}


@dataclass(frozen=True)
class Configuration(Section):
    """
    A validated configuration: one frozen, typed section per schema section (SI).

    Read ``config.wind.mean_speed`` or ``config["wind"]["mean_speed"]``; change it only
    through :func:`with_values` (a new configuration, each value checked).
    """

    building: BuildingSection
    foundation: FoundationSection
    soil: SoilSection
    connection: ConnectionSection
    excitation: ExcitationSection
    wind: WindSection
    ground_motion: GroundMotionSection


#: the typed section of each schema section
SECTIONS: dict[str, type[Section]] = {
    "building": BuildingSection, "foundation": FoundationSection, "soil": SoilSection,
    "connection": ConnectionSection, "excitation": ExcitationSection, "wind": WindSection,
    "ground_motion": GroundMotionSection}


def _frozen(values: Mapping[str, Mapping[str, Any]],
            schema: Mapping[str, Mapping[str, Field]]) -> Config:
    """The values as a :class:`Configuration` (a read-only mapping for another schema)."""
    if schema is SCHEMA:
        return Configuration(
            building=BuildingSection(**values["building"]),
            foundation=FoundationSection(**values["foundation"]),
            soil=SoilSection(**values["soil"]),
            connection=ConnectionSection(**values["connection"]),
            excitation=ExcitationSection(**values["excitation"]),
            wind=WindSection(**values["wind"]),
            ground_motion=GroundMotionSection(**values["ground_motion"]))
    return MappingProxyType({s: MappingProxyType(dict(v)) for s, v in values.items()})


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
    resolved: dict[str, dict[str, Any]] = {}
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
                values[key] = validate_value(section, key, field, given[key])
            elif field.required:
                raise ConfigError(f"missing key {section}.{key}: {field.description} "
                                  f"({field.describe_allowed()})")
            else:
                values[key] = field.default
        resolved[section] = values
    return _frozen(resolved, schema)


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
        raise ConfigError(f"--set {show(text)}: expected section.key=value, e.g. "
                          f"building.c=200")
    if len(value_text) > 1000:
        raise ConfigError(f"--set {section}.{key.strip()}: a value of {len(value_text)} "
                          f"characters; a value is a number, a name or a path")
    try:
        value = parse_yaml(value_text, f"--set {section}.{key.strip()}")
    except ConfigError:
        value = value_text
    if value is None:
        raise ConfigError(f"--set {show(text)}: no value after '='; give one, or leave "
                          f"the key out for its default")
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


#: the largest configuration file read [bytes] (a building is a few kB)
MAX_CONFIG_BYTES = 1 << 20


class _StrictLoader(yaml.SafeLoader):
    """YAML without aliases and without repeated keys: a configuration needs neither."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise ConfigError(f"line {event.start_mark.line + 1}: a YAML alias "
                              f"(*{show(event.anchor)}) - aliases are not allowed in a "
                              f"configuration; write the value out")
        return super().compose_node(parent, index)

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        seen: set = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                repeated = key in seen
            except TypeError:
                raise ConfigError(f"line {key_node.start_mark.line + 1}: a key must be a "
                                  f"name, got {show(key)}") from None
            if repeated:
                raise ConfigError(f"line {key_node.start_mark.line + 1}: {show(key)} is "
                                  f"given twice (once per section and key is allowed)")
            seen.add(key)
        return super().construct_mapping(node, deep)


def parse_yaml(text: str, where: str) -> Any:
    """
    Parse YAML text strictly (no aliases, no repeated keys, bounded nesting).

    Raises :class:`ConfigError` naming ``where`` and the line.
    """
    try:
        return yaml.load(text, Loader=_StrictLoader)  # a SafeLoader subclass
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{where}: nested too deeply to be a configuration (sections "
                          f"of keys and values)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or " ".join(str(exc).split())
        at = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        raise ConfigError(f"{where} is not valid YAML: {at}{problem[:120]}") from None


def read_yaml(path: str | os.PathLike) -> dict:
    """
    Read a YAML configuration file into a raw mapping.

    Raises
    ------
    ConfigError
        If the file is missing, unreadable, larger than :data:`MAX_CONFIG_BYTES`, not
        UTF-8 text, not valid YAML, uses aliases or repeats a key.
    """
    where = f"configuration {path}"
    try:
        size = Path(path).stat().st_size
        if size > MAX_CONFIG_BYTES:
            raise ConfigError(f"{where}: {size} bytes; a configuration file is at most "
                              f"{MAX_CONFIG_BYTES} bytes")
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read configuration {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{where}: not a text file (UTF-8 YAML expected)") from None
    data = parse_yaml(text, where)
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a mapping of sections")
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
            out[section][key] = validate_value(section, key, field, value)
    return _frozen(out, schema)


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
