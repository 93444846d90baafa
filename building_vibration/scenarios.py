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
The scenario files in config/scenarios/, written from the configuration schema.

Each file is the reference building (config/building.yaml) followed by every key of the
``excitation``, ``wind`` and ``ground_motion`` sections with its value, unit and the
schema's description as a comment, so a user starts from a file that shows everything
it can set.  The schema stays the one source of defaults and descriptions:
``python -m building_vibration.scenarios`` rewrites the files and a test checks that
the shipped ones are up to date.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from building_vibration.config import SCHEMA, default_config_path
from building_vibration.units import UNITS, si_unit

__all__ = ["SCENARIOS", "scenario_text", "write_scenarios"]

#: name -> (title, excitation-section values that differ from the defaults)
SCENARIOS: dict[str, tuple[str, dict[str, dict[str, Any]]]] = {
    "wind_storm": ("Wind storm: turbulent wind only, a 40 m/s mean speed at the top",
                   {"excitation": {"wind": True, "earthquake": False},
                    "wind": {"mean_speed": 40.0}}),
    "stochastic_earthquake": ("Stochastic earthquake: Clough-Penzien ground motion with "
                              "a Jennings-Housner-Tsai envelope, no wind",
                              {"excitation": {"wind": False, "earthquake": True},
                               "ground_motion": {"envelope": "jennings_housner_tsai",
                                                 "pga": 2.0}}),
    "recorded_earthquake": ("Recorded earthquake: the project's synthetic accelerogram "
                            "drives the horizontal ground motion, no wind",
                            {"excitation": {"wind": False, "earthquake": True},
                             "ground_motion": {"record": "../records/synthetic_pulse.AT2"}}),
    "wind_and_earthquake": ("Wind and a stationary stochastic earthquake together",
                            {"excitation": {"wind": True, "earthquake": True}}),
}
_SECTIONS = ("excitation", "wind", "ground_motion")


def _value(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def scenario_text(name: str) -> str:
    """The text of one scenario file."""
    title, changes = SCENARIOS[name]
    lines = [f"# Scenario: {title}.", "#",
             "# The reference building, then every excitation key with its value (SI unless a",
             "# unit is written; null = not given, derived), its unit and meaning.  Use it with",
             "# --config (CLI) or building_config:=<this file> (nodes).  Written by",
             "# `python -m building_vibration.scenarios` from the configuration schema.", ""]
    building = default_config_path().read_text(encoding="utf-8").splitlines()
    body = [line for line in building if not line.startswith("#")]
    lines += body
    for section in _SECTIONS:
        lines += ["", f"{section}:"]
        for key, field in SCHEMA[section].items():
            value = changes.get(section, {}).get(key, field.default)
            unit = si_unit(field.dimension) if field.dimension in UNITS else ""
            note = f"{unit + ', ' if unit and unit != '-' else ''}{field.description}"
            if field.dimension == "choice":
                note += f" ({', '.join(field.choices)})"
            lines.append(f"  {key + ':':<27}{_value(value):<16} # {note}")
    return "\n".join(lines).rstrip() + "\n"


def write_scenarios(directory: Path) -> list[Path]:
    """Write every scenario file into ``directory``; returns their paths."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in SCENARIOS:
        path = directory / f"{name}.yaml"
        path.write_text(scenario_text(name), encoding="utf-8")
        paths.append(path)
    return paths


if __name__ == "__main__":  # pragma: no cover
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else \
        Path(__file__).resolve().parents[1] / "config" / "scenarios"
    for p in write_scenarios(target):
        print(p)
