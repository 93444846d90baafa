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
Benchmark the excitation generators (run by hand; not part of the test suite).

Samples per second of the wind field (N = 20 and N = 50 heights) and of the
ground-motion filter, as multiples of real time at 200 Hz and 1 kHz.  The first block
of the wind field includes filling both FIR stages; steady-state throughput is timed
over whole internal blocks after that, and the set-up time is reported separately.

    python bench/bench_excitation.py [--minutes 30]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import resource
import time

import numpy as np

from building_vibration.config import load_config
from building_vibration.excitation import build_scenario
from building_vibration.ground import GroundMotionFilter
from building_vibration.parameters import resolve
from building_vibration.wind import WindField


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=30.0,
                        help="simulated minutes timed per case")
    args = parser.parse_args()
    cfg = load_config(overrides=["excitation.earthquake=true"])
    scenario = build_scenario(cfg, resolve(cfg))
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, numpy {np.__version__}")
    print(f"{'generator':<28}{'rate':>7}{'set-up [s]':>12}{'samples/s':>14}"
          f"{'x real time':>13}")
    for heights in (20, 50):
        wind = dataclasses.replace(scenario.wind, heights=heights)
        for rate in (200.0, 1000.0):
            start = time.perf_counter()
            field = WindField(wind, rate, np.random.default_rng(0))
            field.next_block(1)
            setup = time.perf_counter() - start
            n = int(args.minutes * 60 * rate)
            start = time.perf_counter()
            field.next_block(n)
            per = (time.perf_counter() - start) / n
            print(f"{'wind field N=' + str(heights):<28}{rate:>7.0f}{setup:>12.2f}"
                  f"{1 / per:>14,.0f}{1 / (per * rate):>13,.0f}")
    for rate in (200.0, 1000.0):
        gen = GroundMotionFilter(scenario.horizontal, scenario.envelope, rate,
                                 np.random.default_rng(0))
        n = int(args.minutes * 60 * rate)
        start = time.perf_counter()
        gen.next_block(n)
        per = (time.perf_counter() - start) / n
        print(f"{'ground motion (1 component)':<28}{rate:>7.0f}{0.0:>12.2f}"
              f"{1 / per:>14,.0f}{1 / (per * rate):>13,.0f}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory: {peak:.0f} MB")


if __name__ == "__main__":
    main()
