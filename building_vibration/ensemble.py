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
Ensembles: peak-response statistics over seeds, configuration grids and random parameters.

An :class:`EnsembleSpec` expands into :class:`Realisation` s - a grid over configuration
keys (``vary``), random parameters drawn by Latin hypercube, Sobol or plain sampling
from named distributions (``sample``), recorded motions (``records``) and one seed per
realisation from ``numpy.random.SeedSequence(seed).spawn`` - each small (its
configuration values and its spawn key, never an array).  :func:`run_batch` runs a
batch with the batch core (excitation and exact integration, no ROS) and keeps each
realisation's statistics, not its record (:func:`statistics`).  :func:`run_ensemble`
runs the batches serially, on local worker processes (the default) or on a Dask
cluster (``dask.distributed``: a LocalCluster of ``workers`` processes or an existing
scheduler), streams the rows back as they finish into a resumable partial file, and
returns the table sorted by realisation: identical whatever the engine.
:func:`summarise` gives means, standard deviations, quantiles, a Gumbel fit of each
peak and exceedance probabilities with Wilson intervals.  See docs/ensembles.md.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from building_vibration.config import Config, with_values
from building_vibration.errors import BuildingVibrationError
from building_vibration.structure import DOF_NAMES, DOF_UNITS

__all__ = ["EnsembleError", "Distribution", "EnsembleSpec", "Realisation", "parse_vary",
           "parse_sample", "statistics", "run_realisation", "run_batch", "run_ensemble",
           "summarise", "STATISTICS", "realisation_rng", "gaussian_peak_factor"]


class EnsembleError(BuildingVibrationError):
    """An ensemble that cannot be set up or run (the message says what and why)."""


#: the statistics kept per realisation (column name -> what it is)
STATISTICS: dict[str, str] = {
    **{f"{d}_peak_{u}": f"largest |{d}| [{u}]" for d, u in zip(DOF_NAMES, DOF_UNITS)},
    **{f"{d}_rms_{u}": f"RMS of {d} [{u}]" for d, u in zip(DOF_NAMES, DOF_UNITS)},
    **{f"{d}_peak_factor": f"max |{d} - mean| / std [-]" for d in DOF_NAMES},
    "roof_accel_peak_m_s2": "largest |along-wind roof acceleration| y2'' + c/2 phi2'' "
                            "[m/s^2]",
    "roof_accel_rms_m_s2": "RMS of the along-wind roof acceleration [m/s^2]",
    "roof_accel_peak_milli_g": "largest |roof acceleration| [milli-g]",
    "base_shear_peak_N": "largest |connection horizontal force on the tower| [N]",
    "soil_moment_peak_N_m": "largest |soil moment on the foundation| (overturning moment "
                            "the soil resists) [N m]",
}

_DISTRIBUTIONS = {"uniform": 2, "normal": 2, "lognormal": 2, "triangular": 3}
SAMPLING = ("lhs", "sobol", "random")


@dataclass(frozen=True)
class Distribution:
    """
    A named distribution of one configuration value (SI).

    ``uniform(low, high)``, ``normal(mean, std)``, ``lognormal(median, cov)`` (cov the
    coefficient of variation), ``triangular(low, mode, high)``.
    """

    name: str
    args: tuple[float, ...]

    def ppf(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """Quantiles of probabilities p in (0, 1)."""
        import scipy.stats
        a = self.args
        if self.name == "uniform":
            return a[0] + p * (a[1] - a[0])
        if self.name == "normal":
            return scipy.stats.norm.ppf(p, a[0], a[1])
        if self.name == "lognormal":
            sigma = math.sqrt(math.log1p(a[1] ** 2))
            return a[0] * np.exp(sigma * scipy.stats.norm.ppf(p))
        lo, mode, hi = a
        return scipy.stats.triang.ppf(p, (mode - lo) / (hi - lo), lo, hi - lo)


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise EnsembleError(f"{what}: {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise EnsembleError(f"{what}: {text.strip()} is not finite")
    return value


def parse_sample(text: str) -> tuple[str, Distribution]:
    """``KEY=DIST(a, b[, c])`` -> (key, Distribution), checked."""
    key, sep, rest = text.partition("=")
    m = re.fullmatch(r"\s*([a-z]+)\s*\(([^()]*)\)\s*", rest)
    if not sep or not m:
        allowed = ", ".join(f"{n}({k} numbers)" for n, k in _DISTRIBUTIONS.items())
        raise EnsembleError(f"--sample {text}: expected KEY=DIST(a, b), DIST one of {allowed}")
    name = m.group(1)
    if name not in _DISTRIBUTIONS:
        raise EnsembleError(f"--sample {text}: unknown distribution {name!r} (allowed: "
                            f"{', '.join(_DISTRIBUTIONS)})")
    args = tuple(_number(a, f"--sample {text}") for a in m.group(2).split(",") if a.strip())
    if len(args) != _DISTRIBUTIONS[name]:
        raise EnsembleError(f"--sample {text}: {name} takes {_DISTRIBUTIONS[name]} numbers, "
                            f"got {len(args)}")
    bad = {"uniform": args[0] >= args[-1], "normal": args[-1] <= 0,
           "lognormal": args[0] <= 0 or args[-1] <= 0,
           "triangular": not args[0] <= args[1] <= args[-1] or args[0] == args[-1]}[name]
    if bad:
        rule = {"uniform": "low < high", "normal": "std > 0", "lognormal":
                "median > 0 and cov > 0", "triangular": "low <= mode <= high, low < high"}
        raise EnsembleError(f"--sample {text}: needs {rule[name]}")
    return key.strip(), Distribution(name, args)


def parse_vary(text: str) -> tuple[str, list[Any]]:
    """``KEY=V1,V2,...`` -> (key, values) (numbers where they parse, else strings)."""
    key, sep, rest = text.partition("=")
    values = [v.strip() for v in rest.split(",")]
    if not sep or not key.strip() or not all(values):
        raise EnsembleError(f"--vary {text}: expected KEY=V1,V2,... (e.g. "
                            f"wind.mean_speed=20,30,40)")

    def value(v: str) -> Any:
        try:
            number = float(v)
        except ValueError:
            return {"true": True, "false": False}.get(v.lower(), v)
        return number if math.isfinite(number) else v
    return key.strip(), [value(v) for v in values]


@dataclass(frozen=True)
class Realisation:
    """One realisation: its id, the configuration values it sets and its spawn key."""

    id: int
    values: tuple[tuple[str, Any], ...]


@dataclass(frozen=True)
class EnsembleSpec:
    """
    What an ensemble runs (everything a worker needs; small and picklable).

    Attributes
    ----------
    config : Config
        The base configuration (validated).
    samples : int
        Realisations per grid point (each with its own seed and sampled parameters).
    seed : int
        Root of the SeedSequence every realisation's generator is spawned from.
    duration : float
        Simulated seconds per realisation [s].
    rate : float
        Sample rate [Hz] (default: the configuration's excitation.rate).
    vary : tuple of (key, values)
        Grid over configuration keys (all combinations).
    sample : tuple of (key, Distribution)
        Random parameters, the same draws at every grid point.
    sampling : str
        lhs, sobol or random (scipy.stats.qmc for the first two).
    records : tuple of str
        Recorded ground motions (a grid over ground_motion.record).
    """

    config: Config
    samples: int
    seed: int = 0
    duration: float = 600.0
    rate: float | None = None
    vary: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    sample: tuple[tuple[str, Distribution], ...] = ()
    sampling: str = "lhs"
    records: tuple[str, ...] = ()
    thresholds: tuple[tuple[str, float], ...] = field(default=())

    def check(self) -> None:
        """Refuse what cannot run: counts, keys and every grid value, by the schema."""
        if not 1 <= self.samples <= 10_000_000:
            raise EnsembleError(f"--samples {self.samples}: allowed 1 to 10000000")
        if not (math.isfinite(self.duration) and 1.0 <= self.duration <= 86400.0):
            raise EnsembleError(f"--duration {self.duration}: allowed 1 to 86400 s")
        if self.sampling not in SAMPLING:
            raise EnsembleError(f"sampling {self.sampling!r}: allowed {', '.join(SAMPLING)}")
        if self.count > 10_000_000:
            raise EnsembleError(f"{self.count} realisations: at most 10000000")
        for name, _ in self.thresholds:
            if name not in STATISTICS:
                raise EnsembleError(f"--threshold {name}: not a statistic (allowed: "
                                    f"{', '.join(STATISTICS)})")
        for key, values in self.vary:
            for v in values:
                self._try({key: v}, f"--vary {key}={v}")
        for key, dist in self.sample:
            for p in (1e-6, 0.5, 1 - 1e-6):
                self._try({key: float(dist.ppf(np.array([p]))[0])},
                          f"--sample {key}={dist.name}{dist.args}")
        for record in self.records:
            self._try({"ground_motion.record": record, "excitation.earthquake": True},
                      f"--records {record}")

    def _try(self, values: dict[str, Any], what: str) -> None:
        try:
            config = with_values(self.config, values)
        except BuildingVibrationError as exc:
            raise EnsembleError(f"{what}: {exc}") from None
        from building_vibration.parameters import resolve
        try:
            resolve(config)
        except BuildingVibrationError as exc:
            raise EnsembleError(f"{what}: {exc}") from None

    @property
    def grid(self) -> list[dict[str, Any]]:
        """Every grid point (values by key)."""
        axes = [[(k, v) for v in values] for k, values in self.vary]
        if self.records:
            axes.append([("ground_motion.record", r) for r in self.records])
        return [dict(point) for point in itertools.product(*axes)]

    @property
    def count(self) -> int:
        """Number of realisations."""
        n = self.samples
        for _, values in self.vary:
            n *= len(values)
        return n * max(1, len(self.records))

    def draws(self) -> list[dict[str, float]]:
        """The sampled parameter values, one dict per sample index (same at every point)."""
        if not self.sample:
            return [{} for _ in range(self.samples)]
        import scipy.stats.qmc as qmc
        d = len(self.sample)
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(2 ** 31,)))
        if self.sampling == "lhs":
            u = qmc.LatinHypercube(d=d, rng=rng).random(self.samples)
        elif self.sampling == "sobol":
            u = qmc.Sobol(d=d, scramble=True, rng=rng).random(self.samples)
        else:
            u = rng.random((self.samples, d))
        u = np.clip(u, 1e-12, 1 - 1e-12)
        cols = [dist.ppf(u[:, j]) for j, (_, dist) in enumerate(self.sample)]
        return [{key: float(cols[j][i]) for j, (key, _) in enumerate(self.sample)}
                for i in range(self.samples)]

    def realisations(self) -> list[Realisation]:
        """All realisations, in id order: grid point major, sample index minor."""
        draws = self.draws()
        out: list[Realisation] = []
        for point in self.grid:
            for draw in draws:
                values = {**point, **draw}
                if "ground_motion.record" in values:
                    values["excitation.earthquake"] = True
                out.append(Realisation(len(out), tuple(values.items())))
        return out

    def fingerprint(self) -> str:
        """A text that changes whenever the table would (for resuming)."""
        from building_vibration.config import config_yaml
        return json.dumps({"config": config_yaml(self.config), "samples": self.samples,
                           "seed": self.seed, "duration": self.duration, "rate": self.rate,
                           "vary": [[k, list(v)] for k, v in self.vary],
                           "sample": [[k, asdict(d)] for k, d in self.sample],
                           "sampling": self.sampling, "records": list(self.records)},
                          sort_keys=True, default=str)


def realisation_rng(spec: EnsembleSpec, realisation: Realisation) -> np.random.Generator:
    """The realisation's generator: child ``id`` of SeedSequence(seed) (as spawn gives)."""
    return np.random.default_rng(np.random.SeedSequence(spec.seed,
                                                        spawn_key=(realisation.id,)))


class _Running:
    """The statistics of a record added in blocks (:data:`STATISTICS`, exact)."""

    def __init__(self, c: float) -> None:
        self.c = c
        self.n = 0
        self.total = np.zeros(6)
        self.sum_sq = np.zeros(6)
        self.high = np.full(6, -np.inf)
        self.low = np.full(6, np.inf)
        self.roof_peak = self.roof_sq = self.shear = self.moment = 0.0

    def add(self, q: NDArray[np.float64], acc: NDArray[np.float64],
            effort: NDArray[np.float64]) -> None:
        self.n += len(q)
        self.total += q.sum(axis=0)
        self.sum_sq += np.einsum("ij,ij->j", q, q)
        self.high = np.maximum(self.high, q.max(axis=0))
        self.low = np.minimum(self.low, q.min(axis=0))
        roof = acc[:, 4] + 0.5 * self.c * acc[:, 5]
        self.roof_peak = max(self.roof_peak, float(np.abs(roof).max()))
        self.roof_sq += float(roof @ roof)
        self.shear = max(self.shear, float(np.abs(effort[:, 4]).max()))
        self.moment = max(self.moment, float(np.abs(effort[:, 2]).max()))

    def result(self) -> dict[str, float]:
        from building_vibration.units import STANDARD_GRAVITY
        mean = self.total / self.n
        var = np.maximum(self.sum_sq / self.n - mean ** 2, 0.0)
        std = np.sqrt(var)
        peak = np.maximum(np.abs(self.high), np.abs(self.low))
        dev = np.maximum(self.high - mean, mean - self.low)
        out: dict[str, float] = {}
        for i, (d, u) in enumerate(zip(DOF_NAMES, DOF_UNITS)):
            out[f"{d}_peak_{u}"] = float(peak[i])
            out[f"{d}_rms_{u}"] = float(np.sqrt(self.sum_sq[i] / self.n))
            # a DOF the excitation does not move (std at rounding level) has none
            out[f"{d}_peak_factor"] = (float(dev[i] / std[i])
                                       if std[i] > 1e-9 * max(peak[i], 1e-300) else math.nan)
        out["roof_accel_peak_m_s2"] = self.roof_peak
        out["roof_accel_rms_m_s2"] = math.sqrt(self.roof_sq / self.n)
        out["roof_accel_peak_milli_g"] = 1e3 * self.roof_peak / STANDARD_GRAVITY
        out["base_shear_peak_N"] = self.shear
        out["soil_moment_peak_N_m"] = self.moment
        return out


def statistics(q: NDArray[np.float64], acc: NDArray[np.float64], effort: NDArray[np.float64],
               c: float) -> dict[str, float]:
    """
    The kept statistics (:data:`STATISTICS`) of one response record.

    q, acc : (N, 6) displacements and accelerations; effort : (N, 6) soil reactions
    and connection forces (:func:`building_vibration.structure.reaction_model`); c the
    tower height [m].
    """
    running = _Running(c)
    running.add(q, acc, effort)
    return running.result()


#: samples per block of a streamed realisation (a few MB: it stays in cache, and two
#: workers do not fight over memory bandwidth)
BLOCK = 16384


def _record(spec: EnsembleSpec, realisation: Realisation):
    """(rate, u, y, params) of one realisation: the batch core, no ROS."""
    from building_vibration.excitation import Excitation, build_scenario
    from building_vibration.integrate import discretise, simulate
    from building_vibration.parameters import resolve
    from building_vibration.structure import assemble
    config = with_values(spec.config, dict(realisation.values))
    params = resolve(config)
    scenario = build_scenario(config, params)
    if spec.rate is not None:
        scenario = replace(scenario, rate=spec.rate)
    rate = scenario.rate
    n = int(round(spec.duration * rate))
    u = Excitation(scenario, realisation_rng(spec, realisation)).next_block(n)
    y = simulate(discretise(assemble(params), 1.0 / rate), u)
    return rate, u, y, params


def run_realisation(spec: EnsembleSpec, realisation: Realisation) -> dict[str, Any]:
    """
    One row: the realisation's id, its values and its statistics.

    The record is generated and integrated in blocks of :data:`BLOCK` samples (the
    excitation stream does not depend on the block size; each block starts from the
    state at the previous block's last sample) and only the statistics are kept.
    """
    from building_vibration.excitation import Excitation, build_scenario
    from building_vibration.integrate import discretise, simulate
    from building_vibration.parameters import resolve
    from building_vibration.structure import assemble, reaction_model
    config = with_values(spec.config, dict(realisation.values))
    params = resolve(config)
    scenario = build_scenario(config, params)
    if spec.rate is not None:
        scenario = replace(scenario, rate=spec.rate)
    n = int(round(spec.duration * scenario.rate))
    excitation = Excitation(scenario, realisation_rng(spec, realisation))
    disc = discretise(assemble(params), 1.0 / scenario.rate)
    reactions = reaction_model(params)
    running = _Running(params.c)
    last_u: NDArray[np.float64] | None = None
    last_x = np.zeros(12)
    for start in range(0, n, BLOCK):
        u = excitation.next_block(min(BLOCK, n - start))
        if last_u is None:
            y = simulate(disc, u)
        else:
            y = simulate(disc, np.vstack([last_u, u]), last_x)[1:]
        last_u, last_x = u[-1:], y[-1, :12]
        running.add(y[:, :6], y[:, 12:18],
                    reactions.forces(y[:, :6], y[:, 6:12], u[:, :6]))
    return {"id": realisation.id, **dict(realisation.values), **running.result()}


def run_batch(spec: EnsembleSpec, batch: Sequence[Realisation]) -> list[dict[str, Any]]:
    """Rows of a batch of realisations (a task of the engines), one FFT thread each."""
    from building_vibration.fir import fft_workers
    with fft_workers(1):
        return [run_realisation(spec, r) for r in batch]


def _batches(items: Sequence[Realisation], size: int) -> Iterator[list[Realisation]]:
    for k in range(0, len(items), size):
        yield list(items[k:k + size])


def run_ensemble(spec: EnsembleSpec, *, engine: str = "processes", workers: int | None = None,
                 scheduler: str | None = None, batch_size: int | None = None,
                 partial: str | os.PathLike | None = None,
                 progress: Callable[[int], None] | None = None) -> list[dict[str, Any]]:
    """
    Run every realisation and return the rows sorted by id.

    Parameters
    ----------
    spec : EnsembleSpec
    engine : str
        ``serial``, ``processes`` (local worker processes) or ``dask`` (a dask
        LocalCluster of ``workers`` processes, or the cluster at ``scheduler``).
    workers : int, optional
        Worker processes (default: the cores).
    batch_size : int, optional
        Realisations per task (default: enough for about 4 tasks per worker, at most 50).
    partial : path, optional
        A JSON-lines file the rows are appended to as they finish; rows already in it
        (of the same spec) are not run again: an interrupted run resumes.
    progress : callable, optional
        Called with the number of realisations finished by each batch.
    """
    todo = spec.realisations()
    rows: dict[int, dict[str, Any]] = {}
    if partial is not None:
        rows = _read_partial(Path(partial), spec)
        todo = [r for r in todo if r.id not in rows]
        if progress and rows:
            progress(len(rows))
    workers = workers or os.cpu_count() or 1
    size = batch_size or max(1, min(50, math.ceil(len(todo) / (4 * workers))))
    sink = _Sink(Path(partial), spec) if partial is not None else None

    def take(batch_rows: list[dict[str, Any]]) -> None:
        for row in batch_rows:
            rows[row["id"]] = row
        if sink is not None:
            sink.write(batch_rows)
        if progress:
            progress(len(batch_rows))

    try:
        if engine == "serial" or not todo:
            for batch in _batches(todo, size):
                take(run_batch(spec, batch))
        elif engine == "processes":
            from concurrent.futures import ProcessPoolExecutor, as_completed
            from concurrent.futures.process import BrokenProcessPool
            from multiprocessing import get_context
            # workers ignore SIGINT: an interrupted run stops here, once, and resumes;
            # one BLAS thread each (as dask's nannies set): the workers are the threads.
            # The spawned workers read the environment when they start; ours is restored.
            saved = dict(os.environ)
            for name in _BLAS_THREADS:
                os.environ.setdefault(name, "1")
            try:
                pool = ProcessPoolExecutor(workers, mp_context=get_context("spawn"),
                                           initializer=_ignore_interrupts)
                futures = [pool.submit(run_batch, spec, b) for b in _batches(todo, size)]
            finally:
                os.environ.clear()
                os.environ.update(saved)
            try:
                for f in as_completed(futures):
                    take(f.result())
            except KeyboardInterrupt:
                # stop now: the rows finished so far are in the partial file, and the
                # workers' current realisations would be thrown away anyway
                _terminate_workers(pool)
                raise
            except BrokenProcessPool:
                kept = ("in the partial file: the same command resumes" if partial else
                        "(the dask engine, --workers, retries a lost worker's tasks)")
                raise EnsembleError(f"a worker process died (killed, or out of memory) "
                                    f"after {len(rows)} of {spec.count} realisations; the "
                                    f"finished ones are kept {kept}") from None
            finally:
                pool.shutdown(wait=False, cancel_futures=True)
        elif engine == "dask":
            _run_dask(spec, todo, size, workers, scheduler, take)
        else:
            raise EnsembleError(f"engine {engine!r}: allowed serial, processes, dask")
    finally:
        if sink is not None:
            sink.close()
    return [rows[k] for k in sorted(rows)]


#: the thread-count variables of the BLAS libraries numpy may use
_BLAS_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _terminate_workers(pool) -> None:
    """End a process pool's workers at once (Python 3.14's terminate_workers, or by pid)."""
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:
        terminate()
        return
    for process in list(getattr(pool, "_processes", {}).values()):
        process.terminate()


def _ignore_interrupts() -> None:
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_dask(spec: EnsembleSpec, todo: list[Realisation], size: int, workers: int,
              scheduler: str | None, take: Callable[[list[dict[str, Any]]], None]) -> None:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise EnsembleError("the dask engine needs dask.distributed: pip install "
                            "'building_vibration[ensemble]'") from None
    import dask
    cluster = None
    # dask's nannies set their workers' environment in this process's os.environ and
    # leave it there; put it back afterwards (worker processes started later inherit it)
    saved = dict(os.environ)
    # dask trims freed memory back to the system (MALLOC_TRIM_THRESHOLD_=65536), which
    # also makes glibc map and unmap every large array: a realisation's block buffers
    # then cost 1.8x the time (measured); large arrays stay in the heap instead.
    environ = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}),
               "MALLOC_MMAP_THRESHOLD_": 1 << 28}
    try:
        if scheduler is None:
            with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                       processes=True, dashboard_address=None)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout="5s")
            except (OSError, TimeoutError) as exc:
                raise EnsembleError(f"--scheduler {scheduler}: cannot connect ({exc})"
                                    ) from None
        with client:
            remote = client.scatter(spec, broadcast=True)
            futures = [client.submit(run_batch, remote, b, retries=3, pure=False)
                       for b in _batches(todo, size)]
            try:
                for f in as_completed(futures):
                    take(f.result())
            except BaseException:
                client.cancel(futures)
                raise
    finally:
        if cluster is not None:
            cluster.close()
        os.environ.clear()
        os.environ.update(saved)


class _Sink:
    """Appends finished rows to the partial file (JSON lines, first line the spec)."""

    def __init__(self, path: Path, spec: EnsembleSpec) -> None:
        new = not path.exists()
        cut = not new and path.stat().st_size > 0 and not path.read_bytes().endswith(b"\n")
        self.fh = path.open("a", encoding="utf-8")
        if cut:
            self.fh.write("\n")   # a row cut by the interruption stays alone on its line
        if new:
            self.fh.write(json.dumps({"fingerprint": spec.fingerprint()}) + "\n")
            self.fh.flush()

    def write(self, rows: Iterable[dict[str, Any]]) -> None:
        for row in rows:
            self.fh.write(json.dumps(row, allow_nan=True) + "\n")
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


def _read_partial(path: Path, spec: EnsembleSpec) -> dict[int, dict[str, Any]]:
    if not path.exists():
        return {}
    lines = path.read_text(encoding="utf-8").splitlines()
    try:
        head = json.loads(lines[0])["fingerprint"] if lines else None
    except (ValueError, KeyError, TypeError):
        head = None
    if head != spec.fingerprint():
        raise EnsembleError(f"{path}: a partial result of another ensemble (other inputs); "
                            f"use another --output or remove it")
    rows = {}
    for line in lines[1:]:
        try:
            row = json.loads(line)
        except ValueError:
            continue  # a line cut by the interruption: that realisation runs again
        rows[int(row["id"])] = row
    return rows


def summarise(rows: list[dict[str, Any]], thresholds: Iterable[tuple[str, float]] = (),
              quantiles: Sequence[float] = (0.05, 0.5, 0.95)) -> dict[str, Any]:
    """
    Summarise the rows: each statistic and each threshold.

    Mean, standard deviation, standard error, quantiles and a Gumbel fit of each
    statistic; the exceedance probability of each threshold with its 95 % Wilson
    interval.
    """
    import scipy.stats
    out: dict[str, Any] = {"realisations": len(rows), "statistics": {}, "exceedance": []}
    for name in STATISTICS:
        x = np.array([r[name] for r in rows], dtype=float)
        x = x[np.isfinite(x)]
        if not len(x):
            out["statistics"][name] = None
            continue
        entry: dict[str, Any] = {
            "mean": float(x.mean()), "std": float(x.std(ddof=1)) if len(x) > 1 else 0.0,
            "standard_error": float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1
            else None,
            "quantiles": {f"{q:g}": float(np.quantile(x, q)) for q in quantiles}}
        if len(x) >= 3 and x.std() > 0:
            loc, scale = scipy.stats.gumbel_r.fit(x)
            entry["gumbel"] = {"location": float(loc), "scale": float(scale)}
        out["statistics"][name] = entry
    for name, limit in thresholds:
        x = np.array([r[name] for r in rows], dtype=float)
        k, n = int(np.sum(x > limit)), len(x)
        ci = scipy.stats.binomtest(k, n).proportion_ci(0.95, method="wilson") if n else None
        out["exceedance"].append({"statistic": name, "threshold": limit, "exceeded": k,
                                  "of": n, "probability": k / n if n else None,
                                  "ci95": [float(ci.low), float(ci.high)] if ci else None})
    return out


def gaussian_peak_factor(m0: float, m1: float, m2: float, duration: float,
                         method: str = "vanmarcke") -> float:
    """
    Expected largest |x - mean| / sigma of a stationary Gaussian process over a duration.

    Parameters
    ----------
    m0, m1, m2 : float
        Spectral moments int f^k G(f) df of its one-sided PSD G (k = 0, 1, 2).
    duration : float
        T [s].
    method : str
        ``davenport`` (1964): sqrt(2 ln(2 nu T)) + 0.5772 / sqrt(2 ln(2 nu T)), with the
        zero-crossing rate nu = sqrt(m2 / m0) counted on both signs; ``vanmarcke``
        (1975): the same crossings qualified by the bandwidth delta =
        sqrt(1 - m1^2 / (m0 m2)) (clumped crossings of a narrow-band process), its
        expected maximum integrated numerically.
    """
    nu = 2.0 * math.sqrt(m2 / m0)   # crossings of +a and -a
    if method == "davenport":
        x = math.sqrt(2.0 * math.log(nu * duration))
        return x + 0.5772156649 / x
    if method != "vanmarcke":
        raise ValueError(f"method {method!r}: allowed davenport, vanmarcke")
    delta_e = (1.0 - m1 ** 2 / (m0 * m2)) ** 0.6      # delta ** 1.2
    r = np.linspace(1e-3, 10.0, 40001)
    tail = np.exp(-r ** 2 / 2)
    rate = nu * tail * (1 - np.exp(-math.sqrt(math.pi / 2) * delta_e * r)) / (1 - tail)
    cdf = (1 - tail) * np.exp(-rate * duration)
    # E[R] = int (1 - F(r)) dr for R >= 0
    return float(np.trapezoid(1.0 - cdf, r))
