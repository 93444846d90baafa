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
Benchmark the live identification against pyOMA2's SSI-cov on the same records.

For each seed: a record of the reference building (default wind, or the stochastic
earthquake, or both) of --duration simulated seconds at --rate, its six IMU channels
(building_vibration.oma.SENSOR_CHANNELS); our incremental SSI-cov (covariances added
as the stream would add them, then one identification update with its jackknife
uncertainty) and - when pyOMA2 is installed (``pip install '.[bench]'``) - pyOMA2's
``SSI(method='cov')`` on the same channels with the same block rows and highest order,
modes picked at the exact frequencies (``mpe(order_in='find_min')``).  Errors are
against the exact complex modes.  Prints, per mode identified: mean and spread of the
errors over the seeds, our mean reported sigma and how often the exact value lies in
our 95 % interval, and the wall times.

    python bench/bench_identification.py [--seeds 20] [--duration 3600] [--rate 20]
        [--excitation wind] [--no-pyoma]
    python bench/bench_identification.py --cost   # one update on 1 h at 200 Hz, and
                                                  # the per-sample cost at 200 Hz, 1 kHz
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from dataclasses import replace

import numpy as np

os.environ.setdefault("TQDM_DISABLE", "1")  # pyOMA2 draws a progress bar per run

from building_vibration import oma  # noqa: E402
from building_vibration.config import load_config, with_values  # noqa: E402
from building_vibration.excitation import Excitation, build_scenario  # noqa: E402
from building_vibration.integrate import discretise, simulate  # noqa: E402
from building_vibration.parameters import resolve  # noqa: E402
from building_vibration.structure import assemble  # noqa: E402

#: the stationary excitations identified from (an earthquake record would not be one)
EXCITATIONS = {"wind": {},
               "earthquake": {"excitation.wind": False, "excitation.earthquake": True,
                              "ground_motion.envelope": "stationary"},
               "both": {"excitation.earthquake": True, "ground_motion.envelope": "stationary"}}


def setup(excitation: str, rate: float):
    config = load_config()
    if EXCITATIONS[excitation]:
        config = with_values(config, EXCITATIONS[excitation])
    params = resolve(config)
    model = assemble(params)
    scenario = replace(build_scenario(config, params), rate=rate)
    refs = oma.OperationalModalAnalysis.for_scenario(model, params.c, scenario, rate).refs
    return params, model, scenario, refs


def record(params, model, scenario, seconds: float, seed: int) -> np.ndarray:
    rate = scenario.rate
    u = Excitation(scenario, np.random.default_rng(seed)).next_block(int(seconds * rate))
    return oma.channels_from_outputs(simulate(discretise(model, 1 / rate), u), params.c)


def ours(channels: np.ndarray, refs, rate: float) -> tuple[list, float]:
    t0 = time.perf_counter()
    ident = oma.OperationalModalAnalysis(refs, rate)
    for block in np.array_split(channels, max(1, len(channels) // 1000)):
        ident.add(block)
    result = ident.update()
    return result["modes"], time.perf_counter() - t0


def pyoma(channels: np.ndarray, refs, rate: float) -> tuple[dict[int, tuple], float]:
    import logging

    from pyoma2.algorithms import SSI
    from pyoma2.setup import SingleSetup
    logging.disable(logging.WARNING)
    t0 = time.perf_counter()
    use = oma.significant_channels(channels.std(axis=0))
    data = (channels - channels.mean(axis=0))[:, use]
    step = max(1, round(rate / 20.0))
    setup = SingleSetup(data[::step] if step > 1 else data, fs=rate / step)
    alg = SSI(name="ssicov", method="cov", br=40, ordmax=40)
    setup.add_algorithms(alg)
    setup.run_by_name("ssicov")
    out = {}
    for m, ref in enumerate(refs):
        if ref.share < oma.NOT_EXCITED:
            continue
        try:
            setup.mpe("ssicov", sel_freq=[ref.frequency_hz], order_in="find_min")
            out[m] = (float(alg.result.Fn[0]), float(alg.result.Xi[0]))
        except Exception:  # pyOMA2 raises on a frequency it finds no stable pole for
            continue
    return out, time.perf_counter() - t0


def spread(x: np.ndarray) -> float:
    """Sample standard deviation over the seeds (0 for one seed)."""
    return float(x.std(ddof=1)) if len(x) > 1 else 0.0


def cost() -> None:
    params, model, scenario, refs = setup("wind", 200.0)
    channels = record(params, model, scenario, 3600.0, 1)
    ident = oma.OperationalModalAnalysis(refs, 200.0)
    t0 = time.perf_counter()
    for block in np.array_split(channels, 3600 * 10):   # 20-sample blocks (0.1 s)
        ident.add(block)
    t_add = time.perf_counter() - t0
    t0 = time.perf_counter()
    ident.update()
    t_update = time.perf_counter() - t0
    print(f"1 h at 200 Hz: accumulation {t_add:.2f} s ({t_add / len(channels) * 1e6:.2f} us "
          f"per sample, in 0.1 s blocks), one update with uncertainty {t_update:.3f} s")
    for rate in (200.0, 1000.0):
        ident = oma.OperationalModalAnalysis(refs, rate)
        blocks = np.random.default_rng(0).normal(size=(600, int(rate / 10), 6))
        t0 = time.perf_counter()
        for b in blocks:
            ident.add(b)
        per = (time.perf_counter() - t0) / blocks.shape[0] / blocks.shape[1]
        print(f"{rate:g} Hz: {per * 1e6:.2f} us per sample in 0.1 s blocks = "
              f"{per * rate * 100:.2f} % of one core")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=3600.0, help="record [s]")
    parser.add_argument("--rate", type=float, default=20.0, help="sample rate [Hz]")
    parser.add_argument("--excitation", choices=sorted(EXCITATIONS), default="wind")
    parser.add_argument("--no-pyoma", action="store_true")
    parser.add_argument("--cost", action="store_true")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, numpy {np.__version__}")
    if args.cost:
        cost()
        return
    params, model, scenario, refs = setup(args.excitation, args.rate)
    use_pyoma = not args.no_pyoma
    if use_pyoma:
        try:
            import pyoma2  # noqa: F401
        except ImportError:
            print("pyOMA2 not installed: ours only")
            use_pyoma = False
    rows: dict[int, list] = {m: [] for m in range(6)}
    theirs: dict[int, list] = {m: [] for m in range(6)}
    times, their_times = [], []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        channels = record(params, model, scenario, args.duration, seed)
        modes, t = ours(channels, refs, args.rate)
        times.append(t)
        for m in modes:
            rows[m["mode"] - 1].append(m)
        if use_pyoma:
            found, t = pyoma(channels, refs, args.rate)
            their_times.append(t)
            for m, v in found.items():
                theirs[m].append(v)
    print(f"{args.seeds} seeds, {args.duration:g} s at {args.rate:g} Hz, {args.excitation}; "
          f"ours {np.mean(times):.2f} s per record (accumulate + update)"
          + (f", pyOMA2 {np.mean(their_times):.2f} s" if use_pyoma else ""))
    print("mode  exact f [Hz] / damping   ours: found  f err [%] mean +- spread  sigma_f [%]"
          "  in 95%   damping err [%]  sigma_z [%]  in 95%  |  pyOMA2: found  f err [%]"
          "  damping err [%]")
    for m, ref in enumerate(refs):
        ok = [r for r in rows[m] if r["identified"]]
        line = f"{m + 1:>4}  {ref.frequency_hz:7.4f} / {ref.damping_ratio:.4f}   "
        if ok:
            f = np.array([r["frequency_hz"] for r in ok])
            z = np.array([r["damping_ratio"] for r in ok])
            sf = np.array([r["frequency_std_hz"] or np.nan for r in ok])
            sz = np.array([r["damping_std"] or np.nan for r in ok])
            ef, ez = (f / ref.frequency_hz - 1) * 100, (z / ref.damping_ratio - 1) * 100
            line += (f"{len(ok):>2}/{len(rows[m])}  {ef.mean():+.3f} +- {spread(ef):.3f}"
                     f"  {np.nanmean(sf) / ref.frequency_hz * 100:.3f}"
                     f"  {np.sum(np.abs(f - ref.frequency_hz) <= 1.96 * sf)}"
                     f"  {ez.mean():+.2f} +- {spread(ez):.2f}"
                     f"  {np.nanmean(sz) / ref.damping_ratio * 100:.2f}"
                     f"  {np.sum(np.abs(z - ref.damping_ratio) <= 1.96 * sz)}")
        else:
            reasons = sorted({r["reason"] for r in rows[m]})
            line += f" 0/{len(rows[m])}  not identified: {'; '.join(reasons)}"
        if use_pyoma:
            v = np.array(theirs[m]) if theirs[m] else np.zeros((0, 2))
            if len(v):
                ef = (v[:, 0] / ref.frequency_hz - 1) * 100
                ez = (v[:, 1] / ref.damping_ratio - 1) * 100
                line += (f"  |  {len(v):>2}  {ef.mean():+.3f} +- {spread(ef):.3f}"
                         f"  {ez.mean():+.2f} +- {spread(ez):.2f}")
            else:
                line += "  |   0"
        print(line)


if __name__ == "__main__":
    main()
