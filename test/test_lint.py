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

"""Lint: ruff with the rules of ament_flake8 and ament_pep257 (ruff.toml), and headers."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SOURCES = ["building_vibration", "test", "bench", "launch", "setup.py"]


def ruff():
    path = shutil.which("ruff") or str(Path(sys.executable).parent / "ruff")
    if not Path(path).exists():
        pytest.skip("ruff is not installed (pip install '.[test]')")
    return path


def test_ruff_finds_no_flake8_import_order_or_pep257_problem():
    proc = subprocess.run([ruff(), "check", "--output-format", "concise", *SOURCES],
                          cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_lint_configuration_checks_what_the_ament_linters_check(tmp_path):
    """A file breaking each family of rules is flagged with the repository's ruff.toml."""
    bad = tmp_path / "bad.py"
    bad.write_text('import sys\nimport os\n\n\ndef f():\n    """\n    Two lines of\n'
                   '    summary.\n    """\n    return os.sep + sys.platform  \n')
    proc = subprocess.run([ruff(), "check", "--config", str(REPO / "ruff.toml"),
                           "--output-format", "concise", str(bad)],
                          capture_output=True, text=True)
    codes = {word for line in proc.stdout.splitlines() for word in line.split()
             if word[:1] in "EWFID" and word[1:].isdigit()}
    assert {"I001", "D205", "W291"} <= codes, proc.stdout


def test_every_source_file_carries_the_license_header():
    missing = []
    for folder in ("building_vibration", "test", "bench", "launch"):
        for path in sorted((REPO / folder).rglob("*.py")):
            head = path.read_text(encoding="utf-8")[:400]
            if "Licensed under the Apache License, Version 2.0" not in head or \
                    "Copyright" not in head:
                missing.append(str(path.relative_to(REPO)))
    assert not missing, f"no Apache-2.0 header: {missing}"
    assert "Apache License" in (REPO / "LICENSE").read_text()[:200]


def test_mypy_finds_no_type_error_in_the_package():
    """The package ships py.typed: its annotations hold (setup.cfg [mypy], default mode)."""
    mypy = shutil.which("mypy") or str(Path(sys.executable).parent / "mypy")
    if not Path(mypy).exists():
        pytest.skip("mypy is not installed (pip install '.[test]')")
    # mypy's incremental cache outside the tree (it re-checks whatever changed, by
    # content hash): 30 s cold, under 1 s warm, also from a fresh clone
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / \
        "building_vibration" / "mypy"
    proc = subprocess.run([mypy, "--config-file", str(REPO / "setup.cfg"), "--cache-dir",
                           str(cache)], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "Success: no issues found" in proc.stdout
