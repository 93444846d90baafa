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
Write the project's synthetic test accelerogram config/records/synthetic_pulse.AT2.

The record is made here, not downloaded: a windowed sine displacement

    d(t) = D sin^4(pi t / T) sin(2 pi f0 t),  D = 0.05 m, T = 20 s, f0 = 1 Hz,

whose displacement, velocity and acceleration all vanish at both ends, so integrating
its acceleration must give d(t) back.  The acceleration d''(t) is written in g in the
PEER NGA AT2 layout (4 header lines, NPTS and DT on the 4th, 5 values per line).

    python test/data/make_synthetic_record.py
"""

from pathlib import Path

import sympy as sp

D, T, F0, DT = 0.05, 20.0, 1.0, 0.01
G = 9.80665


def displacement_expression():
    t = sp.symbols("t")
    return t, D * sp.sin(sp.pi * t / T) ** 4 * sp.sin(2 * sp.pi * F0 * t)


def main() -> None:
    t, d = displacement_expression()
    acc = sp.lambdify(t, sp.diff(d, t, 2), "math")
    n = int(round(T / DT)) + 1
    values = [acc(k * DT) / G for k in range(n)]
    lines = [
        "PEER NGA STRONG MOTION DATABASE RECORD (format only; synthetic, made by "
        "building_vibration)",
        "SYNTHETIC PULSE: d(t) = 0.05 sin^4(pi t/20) sin(2 pi t) m, see "
        "test/data/make_synthetic_record.py",
        "ACCELERATION TIME SERIES IN UNITS OF G",
        f"NPTS= {n:6d}, DT= {DT:.4f} SEC",
    ]
    for i in range(0, n, 5):
        lines.append("".join(f"{v:16.8E}" for v in values[i:i + 5]))
    out = Path(__file__).resolve().parents[2] / "config" / "records" / "synthetic_pulse.AT2"
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out} ({n} samples)")


if __name__ == "__main__":
    main()
