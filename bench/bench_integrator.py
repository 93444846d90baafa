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
Benchmark the integrators (run by hand; not part of the test suite).

Times the block integrator and the streaming stepper on a 1-hour record at 200 Hz of
the reference building under random wind force and moment, and - when openseespy is
installed (``pip install '.[bench]'``; without Debian's libblas3 the wheel's own BLAS
and LAPACK are loaded, see load_opensees) -
OpenSeesPy's transient analysis (Newmark average acceleration, linear algorithm) of
the same 6-DOF system built from rigid links and zero-length springs/dashpots, in the
same run.  Prints steps per second, the ratio and the largest difference between the
two responses.

With ``--cli-minutes M`` (10 by default; 0 skips it) it also times the offline
commands end to end as a user runs them, each in a fresh interpreter, best of
``--repeats``: ``building-vibration simulate --input in.csv --output out.csv`` on an
M-minute record at ``--rate`` against OpenSeesPy's transient analysis alone of the same
record (``analyze``, not its model building or output), and ``building-vibration model
--json`` (run it from the repository root: ``-m building_vibration.cli`` then imports
this tree).

    python bench/bench_integrator.py [--duration 3600] [--rate 200] [--cli-minutes 10]
        [--baseline DIR]
"""

from __future__ import annotations

import argparse
import ctypes
import importlib.util
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from building_vibration.config import load_config
from building_vibration.integrate import Stepper, discretise, simulate
from building_vibration.parameters import resolve
from building_vibration.records import write_csv
from building_vibration.structure import INPUT_NAMES, assemble


def random_wind(n: int, dt: float, rng: np.random.Generator) -> np.ndarray:
    """Band-limited random W [N] and M_W [N m]: white noise smoothed over 0.5 s."""
    kernel = np.hanning(max(int(0.5 / dt), 3))
    kernel /= kernel.sum()
    u = np.zeros((n, 6))
    u[:, 4] = 5e6 * np.convolve(rng.normal(size=n), kernel, mode="same") * 10
    u[:, 5] = 2e8 * np.convolve(rng.normal(size=n), kernel, mode="same") * 10
    return u


def load_opensees():
    """
    openseespy.opensees, or None with the reason printed.

    The openseespylinux wheel carries its BLAS, LAPACK and Fortran run-time in
    openseespylinux/lib but does not put that folder on the loader's path; on a machine
    without Debian's libblas3 the import fails.  Then the wheel's own libraries are
    loaded first (by absolute path, globally), and the import is tried again.
    """
    try:
        import openseespy.opensees as ops
        return ops
    except (ImportError, RuntimeError) as first:
        spec = importlib.util.find_spec("openseespylinux")
        if spec is None or not spec.submodule_search_locations:
            print(f"OpenSeesPy not available ({first}); install '.[bench]' to compare")
            return None
        libs = Path(list(spec.submodule_search_locations)[0]) / "lib"
        pending = sorted(libs.glob("lib*.so*"))
        while pending:  # in dependency order: retry what failed until nothing loads
            failed = []
            for lib in pending:
                try:
                    ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
                except OSError:
                    failed.append(lib)
            if len(failed) == len(pending):
                break
            pending = failed
        try:
            import openseespy.opensees as ops
            print(f"OpenSeesPy: loaded with the wheel's own libraries from {libs}")
            return ops
        except (ImportError, RuntimeError) as exc:
            print(f"OpenSeesPy not available ({exc}); install '.[bench]' to compare")
            return None


def best_wall_time(command: list[str], repeats: int, source: str | None = None,
                   vary: list[list[str]] | None = None, env_extra: dict | None = None
                   ) -> float:
    """
    The shortest wall time [s] of ``repeats`` runs of a command (each must succeed).

    ``source``: a source tree whose package is imported instead (a baseline checkout);
    ``vary``: arguments appended to the command, one list per repeat (e.g. a new
    configuration each time); ``env_extra``: variables set for it.
    """
    env = dict(os.environ, **(env_extra or {}))
    if source is not None:
        env["PYTHONPATH"] = os.pathsep.join([source] + [p for p in env.get(
            "PYTHONPATH", "").split(os.pathsep) if p])
    times = []
    for k in range(repeats):
        start = time.perf_counter()
        subprocess.run(command + (vary[k] if vary else []), check=True,
                       stdout=subprocess.DEVNULL, env=env, cwd=source or os.getcwd())
        times.append(time.perf_counter() - start)
    return min(times)


def compare_cli(p, ops, minutes: float, rate: float, repeats: int,
                baseline: str | None = None) -> None:
    """The offline commands end to end, and OpenSeesPy's analysis of the same record."""
    dt = 1.0 / rate
    n = int(round(minutes * 60 * rate)) + 1
    u = random_wind(n, dt, np.random.default_rng(2))
    cli = [sys.executable, "-m", "building_vibration.cli"]
    with tempfile.TemporaryDirectory() as tmp:
        source, target = os.path.join(tmp, "in.csv"), os.path.join(tmp, "out.csv")
        write_csv(source, ("t",) + INPUT_NAMES, np.column_stack([np.arange(n) * dt, u]))
        print(f"\noffline commands, {minutes:g} min at {rate:g} Hz ({n} rows), best of "
              f"{repeats}, each a fresh interpreter:")
        trees = [("this tree", None)] + ([("baseline", baseline)] if baseline else [])
        took: dict[str, float] = {}
        for name, tree in trees:
            took[name] = best_wall_time(cli + ["simulate", "--input", source, "--output",
                                               target], repeats, tree)
            print(f"  simulate --input in.csv --output out.csv: {took[name]:.2f} s end to end "
                  f"({name})")
            # a cache of its own, its wind's spectra integrated once beforehand: every
            # repeat a configuration not seen before (its output not kept), then one
            # repeated (the output kept by building_vibration.quick)
            # (python -m building_vibration: the entry point that prints kept outputs)
            cache = {"BUILDING_VIBRATION_CACHE": os.path.join(tmp, f"cache-{name}")}
            model_cmd = [sys.executable, "-m", "building_vibration", "model", "--json"]
            best_wall_time(model_cmd, 1, tree, env_extra=cache)
            fresh = best_wall_time(model_cmd, repeats, tree, env_extra=cache,
                                   vary=[["--set", f"soil.v_S={400 + k}"]
                                         for k in range(repeats)])
            kept = best_wall_time(model_cmd, repeats, tree, env_extra=cache)
            print(f"  model --json, a new configuration:        {fresh:.2f} s end to end "
                  f"({name}); repeated: {kept:.2f} s")
        for what, code in (("pass", "pass"), ("import numpy", "import numpy")):
            floor = best_wall_time([sys.executable, "-c", code], repeats)
            print(f"  (python -c '{what}': {floor:.2f} s, best of {repeats})")
    sim = took["this tree"]
    if ops is None:
        return
    elapsed = min(opensees_response(p, u, dt)[1] for _ in range(repeats))
    print(f"  OpenSeesPy transient analysis alone:      {elapsed:.2f} s (best of {repeats})")
    print(f"  OpenSeesPy analysis / simulate end to end: {elapsed / sim:.2f}x (goal >= 2x)")


def opensees_response(p, u: np.ndarray, dt: float) -> tuple[np.ndarray, float]:
    """Response [q] of the same model by OpenSeesPy, and the analysis wall time [s]."""
    ops = load_opensees()
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    # OpenSees x = our y (horizontal), OpenSees y = our z (up); its rotation theta is
    # counter-clockwise, ours phi tilts the top towards +y: phi = -theta.
    ops.node(1, 0.0, 0.0)                   # ground
    ops.node(2, 0.0, 0.0)                   # s1
    ops.node(3, 0.0, p.c / 2)               # s2
    ops.node(4, -p.b / 2, 0.0)              # E (on body 1)
    ops.node(5, p.b / 2, 0.0)               # F
    ops.node(6, -p.b / 2, 0.0)              # C (on body 2, c/2 below s2)
    ops.node(7, p.b / 2, 0.0)               # D
    ops.fix(1, 1, 1, 1)
    ops.mass(2, p.m1, p.m1, p.J1)
    ops.mass(3, p.m2, p.m2, p.J2)
    for master, slave in ((2, 4), (2, 5), (3, 6), (3, 7)):
        ops.rigidLink("beam", master, slave)
    ops.uniaxialMaterial("Elastic", 1, p.k_EH, p.r_EH)
    ops.uniaxialMaterial("Elastic", 2, p.k_EV, p.r_EV)
    ops.uniaxialMaterial("Elastic", 3, p.k_EK, p.r_EK)
    ops.uniaxialMaterial("Elastic", 4, p.k_H, p.r_H)
    ops.uniaxialMaterial("Elastic", 5, p.k_V, p.r_V)
    ops.element("zeroLength", 1, 1, 2, "-mat", 1, 2, 3, "-dir", 1, 2, 3)
    ops.element("zeroLength", 2, 4, 6, "-mat", 4, 5, "-dir", 1, 2)
    ops.element("zeroLength", 3, 5, 7, "-mat", 4, 5, "-dir", 1, 2)
    ops.timeSeries("Path", 1, "-dt", dt, "-values", *u[:, 4].tolist())
    ops.timeSeries("Path", 2, "-dt", dt, "-values", *(-u[:, 5]).tolist())
    ops.pattern("Plain", 1, 1)
    ops.load(3, 1.0, 0.0, 0.0)
    ops.pattern("Plain", 2, 2)
    ops.load(3, 0.0, 0.0, 1.0)
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "disp.out")
        ops.recorder("Node", "-file", out, "-node", 2, 3, "-dof", 1, 2, 3, "disp")
        ops.constraints("Transformation")
        ops.numberer("Plain")
        ops.system("BandGeneral")
        ops.test("NormDispIncr", 1e-12, 10)
        ops.algorithm("Linear")
        ops.integrator("Newmark", 0.5, 0.25)
        ops.analysis("Transient")
        start = time.perf_counter()
        status = ops.analyze(len(u) - 1, dt)
        elapsed = time.perf_counter() - start
        ops.wipe()
        if status != 0:
            raise RuntimeError(f"OpenSees analysis failed with status {status}")
        rec = np.loadtxt(out)
    # columns: node 2 (x, y, theta), node 3 (x, y, theta) -> z1, y1, phi1, z2, y2, phi2
    q = np.column_stack([rec[:, 1], rec[:, 0], -rec[:, 2], rec[:, 4], rec[:, 3], -rec[:, 5]])
    return np.vstack([np.zeros(6), q])[: len(u)], elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=3600.0, help="record length [s]")
    parser.add_argument("--rate", type=float, default=200.0, help="sample rate [Hz]")
    parser.add_argument("--stepper-steps", type=int, default=200_000,
                        help="steps timed for the streaming stepper")
    parser.add_argument("--cli-minutes", type=float, default=10.0,
                        help="record length [min] of the end-to-end simulate comparison "
                        "(0: skip it)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="runs of each end-to-end case; the best is reported")
    parser.add_argument("--baseline", metavar="DIR",
                        help="also time the offline commands of this source tree (e.g. "
                        "git worktree add /tmp/old <commit>)")
    args = parser.parse_args()
    dt = 1.0 / args.rate
    n = int(round(args.duration * args.rate))
    p = resolve(load_config())
    model = assemble(p)
    disc = discretise(model, dt)
    u = random_wind(n, dt, np.random.default_rng(1))
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, numpy {np.__version__}")
    print(f"record: {args.duration:g} s at {args.rate:g} Hz = {n} steps")

    start = time.perf_counter()
    ours = simulate(disc, u)
    block = time.perf_counter() - start
    print(f"block integrator:     {n / block:14,.0f} steps/s ({block:.2f} s)")

    stepper = Stepper(disc)
    m = min(args.stepper_steps, n)
    start = time.perf_counter()
    for k in range(m):
        stepper.step(u[k])
    per_step = (time.perf_counter() - start) / m
    print(f"streaming stepper:    {1 / per_step:14,.0f} steps/s ({per_step * 1e6:.2f} us/step)")

    ops = load_opensees()
    if args.cli_minutes > 0:
        compare_cli(p, ops, args.cli_minutes, args.rate, args.repeats, args.baseline)
    if ops is None:
        return
    q_ops, elapsed = opensees_response(p, u, dt)
    print(f"OpenSeesPy transient: {n / elapsed:14,.0f} steps/s ({elapsed:.2f} s)")
    print(f"block / OpenSeesPy steps per second: {elapsed / block:.1f}x")
    diff = np.abs(ours[:, :6] - q_ops)
    scale = np.abs(ours[:, :6]).max(axis=0)
    for name, d, s in zip(("z1", "y1", "phi1", "z2", "y2", "phi2"), diff.max(axis=0), scale):
        print(f"  max |ours - OpenSees| {name:>5}: {d:.3e} (peak response {s:.3e}, "
              f"{d / s:.2e} relative)")


if __name__ == "__main__":
    main()
