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

Samples per second as multiples of real time at 200 Hz and 1 kHz, set-up time and peak
memory, each case in its own process (so that its peak is its own): the direct
two-channel W, M_W generator of the converged spectra (wind_loads.DirectWindLoad, the
default), the wind field over N = 20, 40, 50, 100 and 200 strips (wind.WindField, used with
the quadratic term; ``--baseline`` runs it with another source tree too), the calibrated
AR(1) chain field over N = 200 and 1000 strips (wind_chain.ChainField, used above 200
strips; ``--chain`` other counts) and one ground-motion filter.  The set-up includes
filling the FIR stages (for the direct generator integrating the converged spectra, for
the chain calibrating it to them; the spectra's grid is read from the on-disk cache
when a previous run left it there); throughput
is timed over the following ``--minutes`` of simulated time, drawn 1 s at a time (the
peak memory is the generator's, not that of a long output array) - the direct generator
over at least five of its kernels (100 minutes by default: it computes a whole kernel
length of samples at once, so a shorter time would time its buffer, not its work).

    python bench/bench_excitation.py [--minutes 30] [--rates 200 1000] [--heights 20 40]
        [--chain 200 1000] [--baseline DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import resource
import subprocess
import sys
import time

import numpy as np

from building_vibration.config import load_config
from building_vibration.excitation import build_scenario
from building_vibration.ground import GroundMotionFilter
from building_vibration.parameters import resolve
from building_vibration.wind import WindField
from building_vibration.wind_chain import ChainField
from building_vibration.wind_loads import DirectWindLoad, load_spectra

CASES = [("direct W, M_W", 0), ("wind field", 20), ("wind field", 40), ("wind field", 50),
         ("wind field", 100), ("wind field", 200), ("chain field", 200),
         ("chain field", 1000), ("ground motion", 0)]


def run_case(name: str, heights: int, rate: float, minutes: float) -> dict:
    """Time one generator in this process."""
    cfg = load_config(overrides=["excitation.earthquake=true"])
    scenario = build_scenario(cfg, resolve(cfg))
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    start = time.perf_counter()
    if name == "direct W, M_W":
        gen = DirectWindLoad(scenario.wind, rate, np.random.default_rng(0))
    elif name == "wind field":
        gen = WindField(dataclasses.replace(scenario.wind, heights=heights), rate,
                        np.random.default_rng(0))
    elif name == "chain field":
        gen = ChainField(dataclasses.replace(scenario.wind, heights=heights), rate,
                         np.random.default_rng(0), load_spectra)
    else:
        gen = GroundMotionFilter(scenario.horizontal, scenario.envelope, rate,
                                 np.random.default_rng(0))
    gen.next_block(1)
    setup = time.perf_counter() - start
    if name == "direct W, M_W":
        minutes = max(minutes, 5 * scenario.wind.load_kernel_duration / 60.0)
    n, chunk = int(minutes * 60 * rate), max(1, int(rate))
    start = time.perf_counter()
    for _ in range(n // chunk):  # 1 s at a time, as a node draws: the output is not kept
        gen.next_block(chunk)
    per = (time.perf_counter() - start) / (n // chunk * chunk)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"setup_s": setup, "samples_per_s": 1 / per, "x_real_time": 1 / (per * rate),
            "peak_mb": peak, "peak_above_start_mb": peak - base}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=30.0,
                        help="simulated minutes timed per case")
    parser.add_argument("--rates", nargs="+", type=float, default=[200.0, 1000.0],
                        help="sample rates [Hz] (default: 200 1000)")
    parser.add_argument("--heights", nargs="+", type=int, default=None,
                        help="the field's strip counts (default: 20 40 50 100 200)")
    parser.add_argument("--chain", nargs="+", type=int, default=None,
                        help="the chain field's strip counts (default: 200 1000)")
    parser.add_argument("--baseline", metavar="DIR", help="also run every field case with "
                        "the code of this source tree (e.g. a checkout of an older commit), "
                        "side by side")
    parser.add_argument("--case", nargs=3, metavar=("NAME", "HEIGHTS", "RATE"),
                        help=argparse.SUPPRESS)  # one case, in a child process
    args = parser.parse_args()
    if args.case:
        print(json.dumps(run_case(args.case[0], int(args.case[1]), float(args.case[2]),
                                  args.minutes)))
        return
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, numpy {np.__version__}")
    print(f"{'generator':<24}{'rate':>7}{'set-up [s]':>12}{'samples/s':>14}"
          f"{'x real time':>13}{'peak MB':>10}")
    chosen = {"wind field": args.heights, "chain field": args.chain}
    cases = [(n, h) for n, h in CASES if chosen.get(n) is None or h in chosen[n]]
    for name, counts in chosen.items():
        cases += [(name, h) for h in (counts or []) if (name, h) not in cases]
    for name, heights in cases:
        trees = [None] + ([args.baseline] if args.baseline and name == "wind field" else [])
        for rate in args.rates:
            for tree in trees:
                env = dict(os.environ, **({"PYTHONPATH": tree} if tree else {}))
                out = subprocess.run([sys.executable, __file__, "--minutes", str(args.minutes),
                                      "--case", name, str(heights), str(rate)],
                                     capture_output=True, text=True, env=env)
                label = name + (f" N={heights}" if heights else "") + (" (baseline)" if tree
                                                                       else "")
                if out.returncode != 0:
                    print(f"{label:<24}{rate:>7.0f}  failed: "
                          f"{(out.stderr.strip().splitlines() or ['?'])[-1]}", flush=True)
                    continue
                r = json.loads(out.stdout)
                print(f"{label:<24}{rate:>7.0f}{r['setup_s']:>12.2f}"
                      f"{r['samples_per_s']:>14,.0f}{r['x_real_time']:>13,.3g}"
                      f"{r['peak_mb']:>10,.0f}", flush=True)

if __name__ == "__main__":
    main()
