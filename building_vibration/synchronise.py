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
Sample-exact synchronisation of an excitation stream (used by the simulator node).

Samples arrive stamped with their time t_k = t_0 + k dt (integer nanoseconds).  Each
accepted sample is integrated exactly once.  Rules:

- a stamp more than dt/2 ahead of the expected one is a **gap**: the missing samples
  are counted and filled by linear interpolation between the last accepted sample and
  the new one (the integrator's first-order hold, stretched over the gap), so the
  state stays on the sample grid and the stream continues;
- a stamp not after the last accepted one (repeated or going backwards) is
  **rejected**, as is a sample with NaN/inf or of the wrong length; rejected samples are
  counted and change nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from building_vibration.errors import BuildingVibrationError

__all__ = ["Synchroniser", "Rejected", "REASONS"]


#: why a sample is rejected: the keys of :attr:`Synchroniser.reasons`
REASONS = ("layout", "length", "non_finite", "range", "stamp")


class Rejected(BuildingVibrationError, ValueError):
    """
    A sample that was not integrated; the message says why.

    ``kind`` is one of :data:`REASONS`.
    """

    def __init__(self, message: str, kind: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass
class Synchroniser:
    """
    Turn stamped samples into the exact sequence of samples to integrate.

    Parameters
    ----------
    dt_ns : int
        Sample interval [ns].
    width : int
        Number of values per sample.
    max_fill : int
        The longest gap filled by interpolation [samples].  A larger jump of the
        stamps (forwards or backwards, e.g. a switch between wall and simulated time) is
        a restart of the stream: nothing is filled, the sample starts afresh and the
        jump is counted in :attr:`restarts`.
    """

    dt_ns: int
    width: int
    max_fill: int = 1_000_000
    restarts: int = 0
    last_stamp: int | None = None
    last_values: NDArray[np.float64] | None = None
    accepted: int = 0
    filled: int = 0
    rejected: int = 0
    gaps: int = 0
    reasons: dict[str, int] = field(default_factory=dict)

    def reset(self) -> None:
        """Forget the last sample (after a simulator reset); counters are kept."""
        self.last_stamp = None
        self.last_values = None

    def _count(self, kind: str) -> None:
        self.rejected += 1
        self.reasons[kind] = self.reasons.get(kind, 0) + 1

    def refuse(self, reason: str, kind: str = "layout") -> None:
        """Count a sample rejected before synchronisation (its layout, its range), raise."""
        self._count(kind)
        raise Rejected(reason, kind)

    def accept(self, stamp_ns: int, values) -> list[tuple[int, NDArray[np.float64]]]:
        """
        Check one stamped sample and return the samples to integrate, in order.

        Raises
        ------
        Rejected
            For a wrong length, a non-finite value or a stamp that does not advance.
        """
        try:
            v = np.asarray(values, dtype=float)
            if v.shape != (self.width,):
                raise Rejected(f"expected {self.width} values, got {v.size}", "length")
            if not np.isfinite(v).all():
                raise Rejected("a value is NaN or infinite", "non_finite")
            jump = (self.last_stamp is not None and
                    abs(stamp_ns - self.last_stamp) > (self.max_fill + 1) * self.dt_ns)
            if self.last_stamp is not None and stamp_ns <= self.last_stamp and not jump:
                raise Rejected(f"stamp {stamp_ns} ns does not advance past "
                               f"{self.last_stamp} ns", "stamp")
        except Rejected as exc:
            self._count(exc.kind)
            raise
        out: list[tuple[int, NDArray[np.float64]]] = []
        if jump:
            self.restarts += 1  # a discontinuity: never a loop over the gap
        elif self.last_stamp is not None and self.last_values is not None:
            steps = (stamp_ns - self.last_stamp) / self.dt_ns
            missing = int(math.floor(steps + 0.5)) - 1
            if missing > 0:
                self.gaps += 1
                self.filled += missing
                for j in range(1, missing + 1):
                    w = j / (missing + 1)
                    out.append((self.last_stamp + j * self.dt_ns,
                                (1 - w) * self.last_values + w * v))
        out.append((stamp_ns, v))
        self.last_stamp, self.last_values = stamp_ns, v
        self.accepted += 1
        return out
