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

"""Shared test helpers: paths the tests read (statistics helpers are in statchecks)."""

import os
import time
from pathlib import Path

import numpy as np

__all__ = ["REPO", "SHIPPED_RECORD", "ROSBAG2_FILES", "channel_scale"]

#: the repository (the source tree under test)
REPO = Path(__file__).resolve().parents[1]
#: the accelerogram shipped in config/records
SHIPPED_RECORD = REPO / "config" / "records" / "synthetic_pulse.AT2"


def _rosbag2_files() -> Path:
    """rosbag2's own test files: $BUILDING_VIBRATION_ROSBAG2_FILES, ../shared, /work/shared."""
    candidates = [os.environ.get("BUILDING_VIBRATION_ROSBAG2_FILES", ""),
                  Path(__file__).resolve().parents[2] / "shared" / "rosbag2_files",
                  "/work/shared/rosbag2_files"]
    for c in candidates:
        if c and Path(c).is_dir():
            return Path(c)
    return Path("/nonexistent/rosbag2_files")


#: MCAP files written by rosbag2 itself (tests using them skip when absent)
ROSBAG2_FILES = _rosbag2_files()


def channel_scale(reference):
    """
    Per-channel peak, for comparisons to 1e-9 of each channel.

    Channels the input does not drive (z1, z2 under wind) carry only the integrators'
    rounding, a few eps of their group's peak; they are scaled by 1e-5 of their group's
    peak (displacements, velocities, accelerations), so that 1e-9 of that (45 eps) is
    above the rounding.
    """
    scale = np.abs(reference).max(axis=0)
    for start in range(0, reference.shape[1], 6):
        group = slice(start, start + 6)
        scale[group] = np.maximum(scale[group], 1e-5 * scale[group].max())
    return scale


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process [s], from /proc (Linux); 0 once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:  # ended: idle for this purpose, the test's assertions say the rest
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def wait_until_idle(pids, timeout: float = 60.0, window: float = 1.0,
                    busy: float = 0.05) -> bool:
    """
    Wait until every process in ``pids`` is idle (a node done with its backlog).

    Idle: less than ``busy`` of a core over ``window`` seconds.  False after ``timeout``.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        before = [_cpu_seconds(p) for p in pids]
        time.sleep(window)
        if all(_cpu_seconds(p) - b < busy * window for p, b in zip(pids, before)):
            return True
    return False
