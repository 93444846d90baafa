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
Message definitions and QoS descriptions as rosbag2 (Jazzy) writes them into MCAP.

- :func:`schema_text`: the ``ros2msg`` schema of a type: its .msg text, then for each
  dependency (depth first, sorted, each once) a line of 80 ``=``, ``MSG: pkg/Type`` and
  that type's text - rosbag2's ``LocalMessageDefinitionSource`` format.
- :func:`type_hash`: the ``RIHS01_...`` type description hash of the installed
  ``<pkg>/msg/<Type>.json``.
- :class:`QosProfile` and :func:`qos_yaml` / :func:`parse_qos_yaml`: the
  ``offered_qos_profiles`` strings, version-9 style (string enums); the parser also
  accepts the integer enums of older rosbag2 versions.

The .msg files are looked up in the ament index (``share/<pkg>/msg``) of
``AMENT_PREFIX_PATH``, then of the running interpreter's prefix (the PyPI wheels
install there).  Where neither holds a type (a plain Python install without ROS), the
definitions shipped with the package are used: ``message_definitions.json``, a copy of
the Jazzy .msg texts and hashes of every type the package writes (from ROS 2
common_interfaces, Apache-2.0), kept equal to the installed ones by a test and
regenerated with ``python -m building_vibration.msgdefs``.  No ROS import.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import re
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import yaml

from building_vibration.errors import BuildingVibrationError

__all__ = ["MessageDefinitionError", "schema_text", "type_hash", "QosProfile", "qos_yaml",
           "parse_qos_yaml", "snapshot", "SHIPPED", "SEPARATOR", "INFINITE"]

SEPARATOR = "=" * 80
#: rosbag2's "infinite" duration (RMW_DURATION_INFINITE as sec/nsec)
INFINITE = {"sec": 9223372036, "nsec": 854775807}
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
               "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring", "time",
               "duration"}
_FIELD = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_/]*)(?:<=\d+)?(?:\[[^\]]*\])?\s+[A-Za-z]")


#: the definitions shipped with the package (used where no ROS install has the type)
SHIPPED = Path(__file__).with_name("message_definitions.json")


class MessageDefinitionError(BuildingVibrationError, LookupError):
    """A message type whose definition is not installed."""


@functools.lru_cache(maxsize=1)
def _shipped() -> dict[str, dict[str, str]]:
    try:
        return json.loads(SHIPPED.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _prefixes() -> list[Path]:
    paths = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [Path(p) for p in [*paths, sys.prefix]]


def _split_name(type_name: str) -> tuple[str, str]:
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise MessageDefinitionError(f"message type {type_name!r}: expected pkg/msg/Type")


def _find(package: str, name: str, suffix: str) -> Path:
    for prefix in _prefixes():
        path = prefix / "share" / package / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    raise MessageDefinitionError(f"message type {package}/msg/{name}: no {name}{suffix} in "
                                 f"share/{package}/msg of AMENT_PREFIX_PATH or {sys.prefix}")


def _installed_text(package: str, name: str) -> str:
    return _find(package, name, ".msg").read_text(encoding="utf-8")


def _installed_hash(package: str, name: str) -> str:
    try:
        data = json.loads(_find(package, name, ".json").read_text(encoding="utf-8"))
    except (MessageDefinitionError, ValueError):
        return ""
    full = f"{package}/msg/{name}"
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""


@functools.lru_cache(maxsize=None)
def _msg_text(package: str, name: str) -> str:
    try:
        return _installed_text(package, name)
    except MessageDefinitionError:
        shipped = _shipped().get(f"{package}/msg/{name}")
        if shipped is None:
            raise
        return shipped["msg"]


def _dependencies(package: str, text: str) -> list[str]:
    """The non-primitive field types of a .msg text as sorted 'pkg/Type' names."""
    deps = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0]
        match = _FIELD.match(line)
        if not match:  # constants ("int8 A=1") have primitive types and drop out below
            continue
        kind = match.group(1)
        if kind in _PRIMITIVES:
            continue
        if kind == "Header":
            kind = "std_msgs/Header"
        deps.add(kind if "/" in kind else f"{package}/{kind}")
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def schema_text(type_name: str) -> str:
    """
    The ros2msg schema of ``type_name`` (``pkg/msg/Type``) with its dependencies.

    Raises
    ------
    MessageDefinitionError
        When a .msg file of the type or of a dependency is not installed.
    """
    package, name = _split_name(type_name)
    seen: set[str] = set()

    def expand(pkg: str, typ: str) -> str:
        text = _msg_text(pkg, typ)
        out = text
        for dep in _dependencies(pkg, text):
            if dep in seen:
                continue
            seen.add(dep)
            dep_pkg, dep_name = dep.split("/")
            out += f"\n{SEPARATOR}\nMSG: {dep}\n" + expand(dep_pkg, dep_name)
        return out

    return expand(package, name)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 type description hash of a message type ('' if unknown)."""
    package, name = _split_name(type_name)
    installed = _installed_hash(package, name)
    if installed:
        return installed
    return _shipped().get(f"{package}/msg/{name}", {}).get("hash", "")


def snapshot(type_names) -> dict[str, dict[str, str]]:
    """
    The installed .msg text and hash of each type and of its dependencies.

    A mapping ``pkg/msg/Type`` -> {"msg": text, "hash": RIHS01 string}, sorted by name:
    the content of :data:`SHIPPED`.  Raises :class:`MessageDefinitionError` when a type
    is not installed.
    """
    out: dict[str, dict[str, str]] = {}
    todo = [_split_name(t) for t in type_names]
    while todo:
        package, name = todo.pop()
        key = f"{package}/msg/{name}"
        if key in out:
            continue
        text = _installed_text(package, name)
        out[key] = {"msg": text, "hash": _installed_hash(package, name)}
        todo += [_split_name(dep) for dep in _dependencies(package, text)]
    return dict(sorted(out.items()))


@dataclass(frozen=True)
class QosProfile:
    """
    A publisher's QoS as rosbag2 stores it.

    ``depth`` is the history depth [messages]; durations are {sec, nsec} dicts.
    """

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline: tuple[int, int] = (INFINITE["sec"], INFINITE["nsec"])
    lifespan: tuple[int, int] = (INFINITE["sec"], INFINITE["nsec"])
    liveliness: str = "automatic"
    liveliness_lease_duration: tuple[int, int] = (INFINITE["sec"], INFINITE["nsec"])
    avoid_ros_namespace_conventions: bool = False

    def as_dict(self) -> dict:
        """The rosbag2 v9 mapping (string enums, durations as {sec, nsec})."""
        d = asdict(self)
        for key in ("deadline", "lifespan", "liveliness_lease_duration"):
            sec, nsec = d[key]
            d[key] = {"sec": int(sec), "nsec": int(nsec)}
        return d


def qos_yaml(profiles: list[QosProfile]) -> str:
    """The ``offered_qos_profiles`` string: a YAML list of flow mappings."""
    if not profiles:
        return ""
    return yaml.safe_dump([p.as_dict() for p in profiles], default_flow_style=None,
                          sort_keys=False, width=10 ** 6).rstrip("\n")


_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown",
                4: "best_available"}
_DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown",
               4: "best_available"}
_LIVELINESS = {0: "system_default", 1: "automatic", 2: "manual_by_node", 3: "manual_by_topic",
               4: "unknown", 5: "best_available"}


def _enum(value, table: dict[int, str], key: str) -> str:
    if isinstance(value, bool):
        raise ValueError(f"QoS {key}: {value!r} is not a policy")
    if isinstance(value, int):
        if value not in table:
            raise ValueError(f"QoS {key}: unknown value {value}")
        return table[value]
    text = str(value).strip().lower()
    if text not in table.values():
        raise ValueError(f"QoS {key}: unknown value {value!r} (allowed: "
                         f"{', '.join(table.values())})")
    return text


def _duration(value) -> tuple[int, int]:
    if isinstance(value, dict):
        return int(value.get("sec", 0)), int(value.get("nsec", 0))
    return INFINITE["sec"], INFINITE["nsec"]


def parse_qos_yaml(text: str) -> list[QosProfile]:
    """
    Parse ``offered_qos_profiles`` (Jazzy string enums or older integer enums).

    An empty string gives an empty list.  Raises ValueError for text that is not a list
    of QoS mappings.
    """
    if not text or not text.strip():
        return []
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"offered_qos_profiles is not YAML: {exc}") from None
    if data is None:
        return []
    if not isinstance(data, list) or not all(isinstance(d, dict) for d in data):
        raise ValueError("offered_qos_profiles: expected a list of QoS mappings")
    out = []
    for d in data:
        out.append(QosProfile(
            history=_enum(d.get("history", 1), _HISTORY, "history"),
            depth=int(d.get("depth", 10)),
            reliability=_enum(d.get("reliability", 1), _RELIABILITY, "reliability"),
            durability=_enum(d.get("durability", 2), _DURABILITY, "durability"),
            deadline=_duration(d.get("deadline")), lifespan=_duration(d.get("lifespan")),
            liveliness=_enum(d.get("liveliness", 1), _LIVELINESS, "liveliness"),
            liveliness_lease_duration=_duration(d.get("liveliness_lease_duration")),
            avoid_ros_namespace_conventions=bool(d.get("avoid_ros_namespace_conventions",
                                                       False))))
    return out


def main(argv: list[str] | None = None) -> int:
    """Write :data:`SHIPPED` (or ``--output``) from the installed definitions."""
    from building_vibration.topics import TOPICS
    parser = argparse.ArgumentParser(
        prog="python -m building_vibration.msgdefs",
        description="Regenerate the message definitions shipped with the package from the "
                    "installed ROS 2 ones (every type in building_vibration.topics).")
    parser.add_argument("--output", default=str(SHIPPED), help="file to write (JSON)")
    args = parser.parse_args(argv)
    try:
        data = snapshot(sorted({t.type for t in TOPICS.values()}))
    except MessageDefinitionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    text = json.dumps(data, indent=1, sort_keys=True) + "\n"
    tmp = Path(args.output + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(args.output)
    print(f"{len(data)} message definitions written to {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
