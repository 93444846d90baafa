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
How far an AR(1)-in-height (Markov) wind field is from the paper's coherence (by hand).

A field whose coherence is Markov along the height, exp(-C_z n |s(z1) - s(z2)|), can be
generated one height after the other (O(N) per frequency, no stored factor).  The
paper's Davenport coherence exp(-C_z n |z1 - z2| / U_m), U_m the mean of the two
heights' speeds, is Markov only for a uniform speed.  The closest Markov field keeps
the local decay of the coherence, s(z) = integral_0^z dz' / U(z'); this script
compares its load spectra G_WW, G_MM with the converged integrals of the paper's
coherence (building_vibration.wind_loads) on the reference building, both by the same
fine midpoint sum over M heights (the sums' own error is printed beside, against the
converged integrals), at frequencies from 0.001 Hz up.

    python bench/bench_markov_coherence.py [--heights 3000] [--set wind.alpha=0.28 ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import platform

import numpy as np

from building_vibration.config import load_config
from building_vibration.excitation import build_scenario
from building_vibration.parameters import resolve
from building_vibration.wind import coherence, force_weights, psd_at
from building_vibration.wind_loads import integrate_load_spectra

FREQUENCIES = (0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--heights", type=int, default=3000,
                        help="points M of the midpoint sums over the height (default 3000)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a configuration override, e.g. wind.alpha=0.28")
    args = parser.parse_args()
    cfg = load_config(overrides=args.set)
    p = build_scenario(cfg, resolve(cfg)).wind
    if p is None:
        raise SystemExit("bench_markov_coherence: this configuration has no wind")
    m = int(args.heights)
    fine = dataclasses.replace(p, heights=m)       # M strips: their centres and weights
    z, dz = fine.z, fine.strip
    u = p.mean_profile(z)
    weights = np.stack(force_weights(fine))
    s = np.cumsum(dz / u) - 0.5 * dz / u           # s(z) at the points (midpoint rule)
    markov_distance = np.abs(s[:, None] - s[None, :])
    exact, _ = integrate_load_spectra(p, np.array(FREQUENCIES))
    print(f"machine: {platform.machine()}, Python {platform.python_version()}; "
          f"{p.spectrum} spectrum, alpha {p.alpha:g}, U(H) {p.mean_speed:g} m/s, "
          f"C_z {p.coherence_decay:g}, H {p.height:g} m, M = {m} points")
    print("  f [Hz] | Markov / paper - 1: G_WW   G_MM | sum of the paper's coherence / "
          "converged - 1: G_WW   G_MM")
    for k, n in enumerate(FREQUENCIES):
        root = np.sqrt(psd_at(p, z, n))
        a = weights * root[None, :]
        paper = a @ coherence(p, z, n)[0] @ a.T
        markov = a @ np.exp(-p.coherence_decay * n * markov_distance) @ a.T
        print(f"  {n:6g} |        {markov[0, 0] / paper[0, 0] - 1:+8.4f} "
              f"{markov[1, 1] / paper[1, 1] - 1:+8.4f} |        "
              f"{paper[0, 0] / exact[k, 0, 0] - 1:+9.2e} {paper[1, 1] / exact[k, 1, 1] - 1:+9.2e}")


if __name__ == "__main__":
    main()
