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
The command line's entry point, and ``model``'s answers kept for the next identical call.

``building-vibration model`` prints what is computed from the configuration: importing
numpy and the model alone takes 0.4-0.6 s here, most of the command's time.  Its
output is therefore kept in the cache directory (``$BUILDING_VIBRATION_CACHE``, as the
wind-load spectra) under a digest of everything it depends on - the arguments, the
working directory, ``AMENT_PREFIX_PATH`` (where the reference building is looked up),
this package's source files, the numpy and Python versions - together with the size and
modification time of every file the configuration read (the building YAML and any file
it names).  A later call with the same digest whose files are unchanged prints the kept
output without importing numpy (this module uses the standard library only); anything
else - another argument, an edited file, an unreadable or garbled entry, the cache off
- computes it as before.  Only successful outputs are kept.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import sys
from importlib.util import find_spec
from pathlib import Path
from typing import Iterable, Sequence

__all__ = ["main", "cache_dir", "CACHE_VARIABLE", "kept_output", "keep_output"]

#: the environment variable naming the cache directory ("off" or empty: no cache)
CACHE_VARIABLE = "BUILDING_VIBRATION_CACHE"
#: the commands whose output is kept
KEPT_COMMANDS = ("model",)
_PACKAGE = Path(__file__).resolve().parent


def cache_dir() -> Path | None:
    """
    The package's cache directory (None: none).

    ``$BUILDING_VIBRATION_CACHE``, else ``$XDG_CACHE_HOME/building_vibration`` or
    ``~/.cache/building_vibration``; None when the variable is ``off`` or empty.
    """
    value = os.environ.get(CACHE_VARIABLE)
    if value is not None:
        return None if value.strip().lower() in ("", "off", "0", "no") else Path(value)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                            ".cache")
    return Path(base) / "building_vibration"


@functools.lru_cache(maxsize=4)
def _digest(argv: tuple[str, ...]) -> str:
    """
    The digest of a command line and everything its output depends on but files.

    Kept for the process: a call that finds nothing kept needs it for the lookup and
    again to keep its output, and the package's sources are hashed once.
    """
    h = hashlib.sha256()
    numpy = find_spec("numpy")
    numpy_dir = Path(numpy.origin).parent if numpy and numpy.origin else None
    for part in (json.dumps(list(argv)), os.getcwd(), os.environ.get("AMENT_PREFIX_PATH", ""),
                 sys.version, str(numpy_dir)):
        h.update(part.encode() + b"\0")
    if numpy_dir is not None and (numpy_dir / "version.py").is_file():
        h.update((numpy_dir / "version.py").read_bytes())
    for path in sorted(_PACKAGE.rglob("*")):
        if path.suffix in (".py", ".json") and "__pycache__" not in path.parts:
            h.update(str(path.relative_to(_PACKAGE)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def _entry(argv: Sequence[str]) -> Path | None:
    folder = cache_dir()
    if folder is None or not argv or argv[0] not in KEPT_COMMANDS:
        return None
    return folder / "outputs" / f"{_digest(tuple(argv))}.json"


def _stamp(path: str) -> list:
    info = os.stat(path)
    return [path, info.st_size, info.st_mtime_ns]


def kept_output(argv: Sequence[str]) -> str | None:
    """The output kept for this command line, when every file it read is unchanged."""
    try:
        entry = _entry(argv)
        if entry is None or not entry.is_file():
            return None
        kept = json.loads(entry.read_text(encoding="utf-8"))
        files, output = kept["files"], kept["output"]
        if not isinstance(output, str) or not isinstance(files, list) or any(
                _stamp(str(f[0])) != list(f) for f in files):
            return None
        return output
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return None  # anything unreadable: computed afresh


def keep_output(argv: Sequence[str], output: str, files: Iterable[str | os.PathLike]
                ) -> None:
    """Keep ``output`` for this command line, with the files it read (never raises)."""
    try:
        entry = _entry(argv)
        if entry is None:
            return
        record = {"files": [_stamp(os.path.abspath(f)) for f in files], "output": output}
        entry.parent.mkdir(parents=True, exist_ok=True)
        partial = entry.with_name(f"{entry.name}.{os.getpid()}.partial")
        partial.write_text(json.dumps(record), encoding="utf-8")
        os.replace(partial, entry)  # a reader never sees half an entry
    except (OSError, ValueError):
        pass  # a cache that cannot be written is passed over


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``building-vibration``: a kept answer, else the command line."""
    args = list(sys.argv[1:] if argv is None else argv)
    output = kept_output(args)
    if output is not None:
        try:
            sys.stdout.write(output)
            sys.stdout.flush()
        except BrokenPipeError:  # as the command line does: quiet, status 1
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 1
        return 0
    from building_vibration.cli import main as command_line
    return command_line(args)
