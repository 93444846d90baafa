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
Configuration fields: what one key of a configuration holds, and its check.

A :class:`Field` declares a key's dimension (a unit dimension of
:mod:`building_vibration.units`, or choice, integer, boolean, text), its description,
its allowed values and its default.  Each module that owns a section of the
configuration declares its fields here-style (``wind.WIND_FIELDS``,
``ground.GROUND_MOTION_FIELDS``, ...) and :mod:`building_vibration.config` composes
them into the schema: a default lives in exactly one place, beside its meaning.
"""

from __future__ import annotations

import dataclasses
import math
import reprlib
from dataclasses import dataclass
from typing import Any, Callable, ClassVar, Iterable, Iterator, Mapping

from building_vibration.errors import BuildingVibrationError
from building_vibration.units import UNITS, UnitError, si_unit, to_si

__all__ = ["Config", "Section", "ConfigError", "Check", "Field", "between", "optional", "choice",
           "flag", "bounded", "positive", "nonnegative", "poisson", "damping_ratio", "above_one",
           "fraction", "at_least_two", "zero_or_at_least_two", "text", "validate_value", "show"]


#: a validated configuration: section -> key -> value (SI); at run time a frozen
#: ``config.Configuration`` of frozen sections (typed attributes, read-only mapping)
Config = Mapping[str, Mapping[str, Any]]


class Section(Mapping[str, Any]):
    """
    A frozen dataclass that reads also as a mapping (``section["key"]``).

    The typed sections of a validated configuration derive from it; their fields are
    exactly the keys of their schema section, in order (a test checks it).
    """

    __dataclass_fields__: ClassVar[dict[str, Any]]

    def __getitem__(self, key: str) -> Any:
        if key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(self.__dataclass_fields__)

    def __len__(self) -> int:
        return len(self.__dataclass_fields__)


class ConfigError(BuildingVibrationError, ValueError):
    """A configuration that cannot be used; the message says which key and why."""


@dataclass(frozen=True)
class Check:
    """
    An allowed range: ``check(x)`` is None for an allowed SI value, else why not.

    ``allowed`` is the range as users read it ("> 0", "in [1, 5000]"); ``low`` and
    ``high`` add a physically sensible bound (:meth:`within`), so that a value the
    model cannot represent (1e-300 m, 1e308 m) is refused where it enters.
    """

    allowed: str
    ok: Callable[[Any], bool]
    low: float | None = None
    high: float | None = None

    def within(self, low: float | None = None, high: float | None = None) -> Check:
        """The same check with a sensible least and greatest value."""
        return dataclasses.replace(self, low=low, high=high)

    def __call__(self, x: Any) -> str | None:
        try:
            if not self.ok(x):
                return f"must be {self.allowed}"
            if self.low is not None and x < self.low:
                return f"must be at least {self.low:g}"
            if self.high is not None and x > self.high:
                return f"must be at most {self.high:g}"
        except TypeError:
            return f"must be {self.allowed}"
        return None

    def describe(self) -> str:
        """The range with its sensible bounds, as users read it."""
        bounds = [f"at least {self.low:g}" if self.low is not None else "",
                  f"at most {self.high:g}" if self.high is not None else ""]
        extra = ", ".join(b for b in bounds if b)
        return f"{self.allowed}{', ' + extra if extra else ''}"


def between(low: float, high: float) -> Check:
    """Allowed: ``low <= x <= high`` (a physically sensible range)."""
    return Check(f"in [{low:g}, {high:g}]", lambda x: low <= x <= high)


positive = Check("> 0", lambda x: x > 0)
nonnegative = Check(">= 0", lambda x: x >= 0)
poisson = Check("in [0, 0.5)", lambda x: 0 <= x < 0.5)
damping_ratio = Check("in [0, 1)", lambda x: 0 <= x < 1)
above_one = Check("> 1", lambda x: x > 1)
fraction = Check("in (0, 1]", lambda x: 0 < x <= 1)
at_least_two = Check(">= 2", lambda x: x >= 2)
zero_or_at_least_two = Check("0 (automatic) or >= 2", lambda x: x == 0 or x >= 2)
text = Check("a non-empty text", lambda x: isinstance(x, str) and bool(x.strip()))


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
    check : Check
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
    check: Check = positive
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
        probe = self.check.describe()
        unit = si_unit(self.dimension) if self.dimension in UNITS else ""
        return f"{probe}{' ' + unit if unit else ''}"


def optional(dimension: str, description: str, check: Check = positive,
             default: Any = None) -> Field:
    """An optional key (``default`` when absent; None: not given)."""
    return Field(dimension, description, check, required=False, default=default)


def bounded(fields: dict[str, Field],
            bounds: Mapping[str, tuple[float | None, float | None]]) -> dict[str, Field]:
    """
    The fields with physically sensible (least, greatest) SI values added to their checks.

    A value outside is refused where it enters, with the bound in the message: the model
    cannot represent a 1e-300 m building or a 1e308 N/m spring.
    """
    unknown = set(bounds) - set(fields)
    if unknown:
        raise KeyError(f"bounds for unknown keys {sorted(unknown)}")
    return {key: dataclasses.replace(field, check=field.check.within(*bounds[key]))
            if key in bounds else field for key, field in fields.items()}


def choice(description: str, choices: Iterable[str], default: str) -> Field:
    """A key naming one of ``choices``."""
    return Field("choice", description, choices=tuple(choices), required=False,
                 default=default)


def flag(description: str, default: bool) -> Field:
    """A true/false key."""
    return Field("boolean", description, required=False, default=default)


_SHOW = reprlib.Repr()
_SHOW.maxstring, _SHOW.maxother, _SHOW.maxlist, _SHOW.maxdict, _SHOW.maxlevel = 50, 50, 4, 4, 2


def show(value: Any, limit: int = 60) -> str:
    """A value as a message shows it: a short repr (never the whole of a huge value)."""
    text = _SHOW.repr(value)
    return text if len(text) <= limit else text[:limit - 4] + " ..."


def validate_value(section: str, key: str, field: Field, value: Any) -> Any:
    """
    Check one value of ``section.key`` and return it in SI.

    Raises :class:`ConfigError` naming the key, the value and what is allowed.
    """
    where = f"{section}.{key}"
    if field.dimension == "choice":
        if not isinstance(value, str) or value not in field.choices:
            raise ConfigError(f"{where} = {show(value)}: {field.describe_allowed()}")
        return value
    if field.dimension == "boolean":
        if not isinstance(value, bool):
            raise ConfigError(f"{where} = {show(value)}: must be true or false")
        return value
    if field.dimension == "text":
        problem = field.check(value)
        if problem:
            raise ConfigError(f"{where} = {show(value)}: {problem}")
        return value
    if field.dimension == "integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} = {show(value)}: must be an integer "
                              f"({field.describe_allowed()})")
        problem = field.check(value)
        if problem:
            raise ConfigError(f"{where} = {show(value)}: {problem}")
        return value
    try:
        si = to_si(value, field.dimension)
    except UnitError as exc:
        raise ConfigError(f"{where} = {show(value)}: {exc}") from None
    unit = si_unit(field.dimension)
    if not math.isfinite(si):  # e.g. "1e308 km": finite as given, not in SI
        raise ConfigError(f"{where} = {show(value)}: is {si} {unit} in SI, not a finite "
                          f"number ({field.describe_allowed()})")
    problem = field.check(si)
    if problem:
        bound = "a physically sensible bound; " if problem.startswith("must be at ") else ""
        raise ConfigError(f"{where} = {show(value)}: {problem}{' ' + unit if unit else ''}"
                          f" ({bound}{field.description})")
    return si
