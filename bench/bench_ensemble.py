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
Benchmark the ensemble engines (run by hand; not part of the test suite).

Runs --realisations realisations of --duration simulated seconds of the default wind at
--rate (default 1 h at 200 Hz) serially, on 2 local worker processes and on a dask
LocalCluster of 2 workers, in the same run, and prints realisations per second, per
core, the scaling efficiency against serial, and that the tables are equal.  Then the
per-task overhead of each engine from --tiny-tasks realisations of 1 s at 20 Hz (one per
task) against their serial cost (start-up, with each worker's first-use warm-up,
measured apart), and a projection for 1,000 cores: the time of 10,000
realisations with the measured per-realisation cost, one realisation per task, and the
scheduler's per-task overhead (dask.distributed documents about 1 ms per task; the
central scheduler handles tasks one after another, so it bounds the task rate at about
1,000 tasks/s whatever the number of workers).

    python bench/bench_ensemble.py [--realisations 8] [--duration 3600] [--rate 200]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

from building_vibration.config import load_config
from building_vibration.ensemble import EnsembleSpec, run_ensemble


def timed(spec: EnsembleSpec, **kw) -> tuple[list, float]:
    t0 = time.perf_counter()
    rows = run_ensemble(spec, **kw)
    return rows, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--realisations", type=int, default=8)
    parser.add_argument("--duration", type=float, default=3600.0)
    parser.add_argument("--rate", type=float, default=200.0)
    parser.add_argument("--tiny-tasks", type=int, default=200)
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")
    config = load_config()
    spec = EnsembleSpec(config, samples=args.realisations, seed=1, duration=args.duration,
                        rate=args.rate)
    # Start-up of each engine, with each worker's first use (the converged wind-load
    # spectra and the wind kernel of this rate are built once per process): two
    # realisations of 10 s at the same rate, one per worker, minus their warm serial time.
    two = EnsembleSpec(config, samples=2, seed=3, duration=10.0, rate=args.rate)
    _, t_cold = timed(two, engine="serial")
    _, t_two = timed(two, engine="serial")
    print(f"serial: the first 2 x 10 s took {t_cold:.2f} s, again {t_two:.2f} s (the "
          f"per-process warm-up is the difference)")
    start = {"serial": 0.0,
             "processes": timed(two, engine="processes", workers=2, batch_size=1)[1] -
             t_two / 2,
             "dask": timed(two, engine="dask", workers=2, batch_size=1)[1] - t_two / 2}
    serial, t_serial = timed(spec, engine="serial")
    procs, t_procs = timed(spec, engine="processes", workers=2, batch_size=1)
    dask_rows, t_dask = timed(spec, engine="dask", workers=2, batch_size=1)
    n = args.realisations
    print(f"{n} realisations of {args.duration:g} s at {args.rate:g} Hz (default wind):")
    for name, key, t, cores in (("serial", "serial", t_serial, 1),
                                ("2 processes", "processes", t_procs, 2),
                                ("LocalCluster(2)", "dask", t_dask, 2)):
        run = t - start[key]
        print(f"  {name:<16} {t:7.2f} s  {n / t:6.3f} realisations/s  "
              f"{n / t / cores:6.3f} per core  efficiency {t_serial / t / cores:5.0%}; "
              f"start-up {start[key]:.2f} s, without it {t_serial / run / cores:5.0%}")
    print(f"  tables equal: {serial == procs == dask_rows}")
    per_realisation = t_serial / n
    tiny = EnsembleSpec(config, samples=args.tiny_tasks, seed=2, duration=1.0, rate=20.0)
    _, t0 = timed(tiny, engine="serial")
    _, t1 = timed(tiny, engine="processes", workers=2, batch_size=1)
    _, t2 = timed(tiny, engine="dask", workers=2, batch_size=1)
    m = args.tiny_tasks
    print(f"{m} tasks of one 1 s realisation at 20 Hz: serial {t0:.2f} s "
          f"({t0 / m * 1e3:.1f} ms each), 2 processes {t1:.2f} s, LocalCluster(2) {t2:.2f} "
          f"s (start-up included)")
    for name, t in (("2 processes", t1 - start["processes"]),
                    ("LocalCluster(2)", t2 - start["dask"])):
        over = (2 * t - t0) / m
        print(f"  {name}: about {over * 1e3:.1f} ms of overhead per task (2 t - t_serial, "
              f"per task, start-up removed)")
    cores, total = 1000, 10_000
    compute = total * per_realisation / cores
    for batch in (1, 10):
        rate = cores / (batch * per_realisation)   # tasks per second the workers ask for
        print(f"projection, {total} realisations on {cores} cores, {batch} per task: "
              f"compute {compute:.0f} s ({per_realisation:.2f} s per realisation per core); "
              f"the workers ask for {rate:.0f} tasks/s, the scheduler's ~1 ms per task "
              f"serves ~1000/s: {'scheduler-bound' if rate > 500 else 'compute-bound'}, "
              f"about {max(compute, total / batch * 1e-3):.0f} s plus start-up")

if __name__ == "__main__":
    main()
