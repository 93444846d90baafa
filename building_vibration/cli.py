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
The offline command line, ``building-vibration`` (also ``python -m building_vibration``).

Every sub-command loads the same building YAML the ROS nodes use, applies ``--set``
overrides and reports in SI.  Bad input ends with one ``error:`` line on stderr and exit
status 2; nothing is half-written.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import shutil
import signal
import sys
from pathlib import Path
from typing import Iterator, Mapping, Sequence

import numpy as np

from building_vibration.config import (
    Config,
    ConfigError,
    config_yaml,
    default_config_path,
    load_config,
    with_values,
)
from building_vibration.errors import BuildingVibrationError
from building_vibration.excitation import SEED_MAX, Excitation, build_scenario, input_spectra
from building_vibration.integrate import OUTPUT_NAMES, discretise, simulate
from building_vibration.link import (
    AUTO_BATCH_MAX,
    EXECUTORS,
    MAX_BATCH,
    OFF_REAL_TIME_BATCH,
    OFF_REAL_TIME_BATCH_S,
    link_batch,
)
from building_vibration.modal import modal_analysis
from building_vibration.parameters import resolve
from building_vibration.quick import keep_output
from building_vibration.records import (
    ACCELERATION_COLUMNS,
    INPUT_COLUMNS,
    read_input_csv,
    read_output_csv,
    write_csv,
)
from building_vibration.spectra import frequency_grid, frf, frf_modal, mean_square, response_psd
from building_vibration.structure import (
    DOF_NAMES,
    DOF_UNITS,
    INPUT_NAMES,
    assemble,
    reaction_model,
)
from building_vibration.wind_loads import check_memory as check_wind_memory
from building_vibration.wind_loads import discretisation

__all__ = ["main", "build_parser"]

EXIT_BAD_INPUT = 2
RECORD_TAIL_S = 30.0  # s of free decay after a recorded motion (excite's default duration)


def sustained_samples_per_s(batch: int, recording: bool) -> int:
    """
    Samples/s the three nodes kept up with on a 2-core machine (bench_latency.py, README).

    One message per sample: 2,000 without recording (200 Hz x 10; x 20 lost samples),
    1,000 recorded (1 kHz; 2,000 lost).  The batched link (``batch`` > 1, 10 ms of wall
    time a message): 15,000 with the recording (200 Hz x75: none filled, missed or
    unrecorded, the monitor done 0.5 s after the stream; at x100 it was 4 s behind).
    """
    if batch > 1:
        return 15_000
    return 1_000 if recording else 2_000


class CliError(BuildingVibrationError):
    """An error to report on one line and exit with status 2."""


def _add_config_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE", help="building YAML (default: the "
                        "reference building config/building.yaml shipped with the package)")
    parser.add_argument("--set", metavar="SECTION.KEY=VALUE", action="append", default=[],
                        dest="overrides",
                        help="override one configuration value, e.g. --set building.c=200 "
                        "or --set 'soil.E_d=30.6e6 kp/m^2'; numbers are SI unless a unit "
                        "is written; repeatable")


def _add_compression(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd",
                        help="MCAP chunk compression of an MCAP output (default zstd)")


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``building-vibration`` command."""
    parser = argparse.ArgumentParser(
        prog="building-vibration",
        description="Offline tools of building_vibration: the 6-DOF model of a tall "
        "building and its foundation on soil (DOF z1, y1, phi1 of the foundation and z2, "
        "y2, phi2 of the tower; m and rad), excited by wind and ground motion. All "
        "values are SI.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    model = sub.add_parser("model", help="print the matrices, modes and resolved parameters",
                           description="Resolve the building configuration and print M, R, "
                           "K, B (DOF order z1, y1, phi1, z2, y2, phi2; inputs Uz, Uz', Uy, "
                           "Uy', W, M_W), natural frequencies [Hz], modal damping ratios, "
                           "mass-normalised mode shapes and every physical parameter (SI).")
    _add_config_options(model)
    model.add_argument("--json", action="store_true", help="print one JSON object instead "
                       "of a table")

    cfg = sub.add_parser("config", help="print the fully resolved configuration as YAML",
                         description="Load the building YAML (or the reference building), "
                         "apply --set, validate, and print every section and key with its "
                         "value in SI units (null: not given, the model derives it). The "
                         "output loads back (--config) to the same model.")
    _add_config_options(cfg)

    sim = sub.add_parser("simulate", help="integrate the model for an input record",
                         description="Integrate the model exactly (first-order hold) for an "
                         "input CSV with columns t,Uz,dUz,Uy,dUy,W,Mw (s, m, m/s, m, m/s, N, "
                         "N m; uniform time step; a missing column is zero), or for the "
                         "/excitation topic of an MCAP log (a file or a run directory). "
                         "Writes t, z1..phi2, dz1..dphi2, ddz1..ddphi2 (SI), starting from "
                         "rest, as CSV; or, for an output ending in .mcap or a directory "
                         "name without a suffix, the topics a live run records (/excitation, "
                         "/state, /roof/imu, /foundation/imu, /modal) as rosbag2 MCAP.")
    _add_config_options(sim)
    sim.add_argument("--input", required=True, metavar="IN", help="input record: .csv, "
                     ".mcap or a run directory")
    sim.add_argument("--output", required=True, metavar="OUT", help="file to write: "
                     "OUT.csv, OUT.mcap, or a new run directory")
    _add_compression(sim)
    exc = sub.add_parser("excite", help="generate an excitation record (CSV for simulate)",
                         description="Generate the stochastic wind force/moment and ground "
                         "motion of the configuration (excitation.wind / excitation.earthquake,"
                         " also --set) and write t,Uz,dUz,Uy,dUy,W,Mw,ddUz,ddUy (s, m, m/s, m, "
                         "m/s, N, N m, m/s^2, m/s^2) - the columns simulate --input reads "
                         "(it ignores the accelerations) - as CSV, or the /excitation topic "
                         "of a live run as rosbag2 MCAP.")
    _add_config_options(exc)
    exc.add_argument("--duration", type=float, metavar="S",
                     help="record length [s] (required, except with a recorded ground "
                     f"motion: then the record's length plus a {RECORD_TAIL_S:g} s tail, "
                     "for the response to decay)")
    exc.add_argument("--rate", type=float, metavar="HZ",
                     help="sample rate [Hz] (default: excitation.rate of the config)")
    exc.add_argument("--seed", type=int, default=0, metavar="N",
                     help="seed of the random generator (same seed, same record)")
    exc.add_argument("--output", required=True, metavar="EXC", help="file to write: "
                     "EXC.csv, EXC.mcap (the /excitation topic as a live run records it, "
                     "with the ground accelerations ddUz, ddUy) or a new run directory")
    _add_compression(exc)

    rec = sub.add_parser("recover", help="rewrite a killed or damaged MCAP log into a "
                         "complete one", description="Read every record of an MCAP file (or "
                         "run directory) up to the first damaged or missing byte - a "
                         "recording killed by SIGKILL or a power loss has no summary - and "
                         "write a new, complete and indexed run directory with its rosbag2 "
                         "metadata. The input is only read.")
    rec.add_argument("input", metavar="IN", help="the damaged .mcap file or run directory")
    rec.add_argument("output", nargs="?", metavar="OUT", help="new run directory (default: "
                     "IN without .mcap, plus _recovered)")
    _add_compression(rec)

    rep = sub.add_parser("report", help="plots and a response summary of a recorded run",
                         description="Read a run (run directory or .mcap) and write PNG "
                         "plots - time histories of the roof and foundation and of the "
                         "excitation, each DOF's Welch PSD against the exact PSD with its "
                         "99 %% chi-square band, identified peaks against the "
                         "eigenfrequencies - and summary.json; print RMS, peak and peak "
                         "factor per DOF and the roof's acceleration in milli-g against the "
                         "ISO 6897:1984 comfort curve (5-year return period).")
    _add_config_options(rep)
    rep.add_argument("input", metavar="RUN", help="run directory or .mcap file")
    rep.add_argument("--output", metavar="DIR", help="directory for the plots and "
                     "summary.json (default: RUN/report, or RUN without .mcap + _report)")
    rep.add_argument("--segment-length", type=int, default=None, metavar="N",
                     help="Welch segment length [samples] (default: about 1/16 of the "
                     "record, a power of two, at most 4096)")

    ident = sub.add_parser("identify", help="identify the modes from a run's IMUs (SSI-cov)",
                           description="Operational modal analysis of a recorded run or a "
                           "simulate output, as the monitor does live: covariance-driven "
                           "stochastic subspace identification (SSI-cov) of the roof and "
                           "foundation IMUs' along-wind and vertical specific force and "
                           "rocking rate, with a stabilisation criterion over model orders "
                           "and jackknife standard deviations; each exact complex mode of "
                           "the configured building is printed against its identified pole "
                           "or as 'not identified (reason)'. The configuration (--config, "
                           "--set) gives the model and the excitation the exact modes and "
                           "their excitation are computed for. Writes the result as JSON.")
    _add_config_options(ident)
    ident.add_argument("input", metavar="RUN", help="run directory or .mcap file (with "
                       "/roof/imu and /foundation/imu), or a simulate output .csv")
    ident.add_argument("--output", metavar="FILE.json", help="JSON to write (default: "
                       "RUN/identification.json, or RUN without its suffix + "
                       "_identification.json)")

    ens = sub.add_parser("ensemble", help="Monte Carlo peak statistics over seeds, grids "
                         "and random parameters", description="Run many realisations of the "
                         "batch core (excitation and exact integration, no ROS) and keep "
                         "each one's statistics, not its record: peak, RMS and peak factor "
                         "of every DOF [m, rad], the roof's peak and RMS acceleration "
                         "[m/s^2, milli-g], the base shear [N] and the soil's overturning "
                         "moment [N m]. Writes DIR/table.parquet and table.csv (a row per "
                         "realisation with its inputs), summary.json (mean, std, quantiles, "
                         "Gumbel fit, exceedance probabilities with 95 %% Wilson intervals) "
                         "and histograms.png, exceedance.png. Runs on local worker "
                         "processes (default), a dask LocalCluster (--workers) or a Dask "
                         "cluster (--scheduler); the table is the same on every engine. An "
                         "interrupted run leaves DIR/partial.jsonl, and the same command "
                         "resumes it.")
    _add_config_options(ens)
    ens.add_argument("--samples", type=int, required=True, metavar="N",
                     help="realisations per grid point (each its own seed and draws)")
    ens.add_argument("--seed", type=int, default=0, metavar="S", help="root seed: realisation "
                     "i uses numpy SeedSequence(S).spawn child i (default 0)")
    ens.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2,...",
                     help="grid over a configuration key (SI values), e.g. "
                     "wind.mean_speed=20,30,40; repeatable (all combinations)")
    ens.add_argument("--sample", action="append", default=[], metavar="KEY=DIST(...)",
                     help="random configuration value (SI): uniform(low, high), "
                     "normal(mean, std), lognormal(median, cov), triangular(low, mode, "
                     "high); repeatable")
    ens.add_argument("--sampling", choices=("lhs", "sobol", "random"), default="lhs",
                     help="how --sample values are drawn (scipy.stats.qmc Latin hypercube, "
                     "scrambled Sobol, or plain random; default lhs)")
    ens.add_argument("--records", metavar="GLOB", help="recorded ground motions (.AT2 or "
                     ".csv, ground_motion.record) as one more grid axis; scale them with "
                     "--vary ground_motion.record_scale=...")
    ens.add_argument("--duration", type=float, default=600.0, metavar="S",
                     help="simulated seconds per realisation (default 600)")
    ens.add_argument("--rate", type=float, default=None, metavar="HZ", help="sample rate "
                     "[Hz] (default: excitation.rate of the config)")
    ens.add_argument("--threshold", action="append", default=[], metavar="STAT=VALUE",
                     help="report P(STAT > VALUE), e.g. roof_accel_peak_milli_g=5; "
                     "repeatable")
    where = ens.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="K", help="run on a dask LocalCluster "
                       "of K worker processes")
    where.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask cluster at "
                       "ADDRESS (e.g. tcp://host:8786)")
    where.add_argument("--serial", action="store_true", help="run in this process")
    ens.add_argument("--processes", type=int, metavar="K", help="local worker processes of "
                     "the default engine (default: the cores)")
    ens.add_argument("--batch-size", type=int, metavar="B", help="realisations per task "
                     "(default: about 4 tasks per worker, at most 50)")
    ens.add_argument("--output", required=True, metavar="DIR", help="new directory for the "
                     "results (or the directory of an interrupted run, to resume it)")
    ens.add_argument("--only", type=int, metavar="ID", help="re-run realisation ID alone "
                     "and write its full record (DIR/realisation_ID.mcap) and its row")

    play = sub.add_parser("replay", help="publish a recorded MCAP onto its topics (ROS 2)",
                          description="Publish the messages of an MCAP log (this package's, "
                          "ros2 bag record's, or any writer with ros2msg schemas) on their "
                          "original topics with the recorded QoS and timing (log_time), "
                          "like ros2 bag play. Runs the replay node.")
    play.add_argument("input", metavar="BAG", help="run directory or .mcap file")
    play.add_argument("--rate", type=float, default=1.0, metavar="X", help="playback speed "
                      "factor (default 1)")
    play.add_argument("--loop", action="store_true", help="play again from the start")
    play.add_argument("--topics", nargs="+", metavar="TOPIC", default=[],
                      help="only these topics (absolute names)")
    play.add_argument("--remap", action="append", default=[], metavar="FROM:=TO",
                      help="publish a topic under another name; repeatable")
    play.add_argument("--clock", type=float, default=0.0, metavar="HZ", help="publish "
                      "/clock at this rate [Hz] from the log time (0: not)")

    spec = sub.add_parser("spectra", help="exact input and response PSDs and RMS",
                          description="One-sided PSDs per Hz of the six inputs (and the "
                          "W-M_W co-spectrum) and of the responses z1..phi2, exact (coupled "
                          "FRF) and by the paper's modal-decoupled approximation, plus the "
                          "RMS of each response (SI). Stationary parts only: an envelope is "
                          "ignored, a recorded motion contributes nothing.")
    _add_config_options(spec)
    spec.add_argument("--output", metavar="SPECTRA.csv", help="CSV file to write "
                      "(frequency_hz, G_<input>..., C_W_Mw, exact_<dof>..., modal_<dof>...)")
    spec.add_argument("--json", action="store_true", help="print one JSON object")
    spec.add_argument("--f-max", type=float, default=None, metavar="HZ",
                      help="highest frequency [Hz] (default: min(rate/2, 50))")
    run = sub.add_parser("run", help="run the three ROS 2 nodes and summarise (the demo)",
                         description="Start the excitation, simulator and monitor node "
                         "executables as separate processes (or in two or one: "
                         "--processes; DDS on loopback unless "
                         "ROS_AUTOMATIC_DISCOVERY_RANGE is set; the environment's "
                         "ROS_DOMAIN_ID), stream for --duration simulated seconds, stop "
                         "them with SIGINT and print samples streamed and simulated, dropped "
                         "samples, the RMS of each DOF against its analytic value and the "
                         "modes identified from the IMUs against the exact complex modes "
                         "(or why a mode is not identified).")
    run.add_argument("--config", metavar="FILE", help="building YAML (default: the "
                     "reference building)")
    run.add_argument("--set", metavar="SECTION.KEY=VALUE", action="append", default=[],
                     dest="overrides", help="override a building YAML value; repeatable")
    run.add_argument("--duration", type=float, default=60.0, metavar="S",
                     help="simulated seconds to stream (default 60)")
    run.add_argument("--real-time-factor", type=float, default=1.0, metavar="X",
                     help="simulated seconds per wall second (default 1; e.g. 10 runs "
                     "faster than real time with /clock and use_sim_time)")
    run.add_argument("--rate", type=float, metavar="HZ", help="sample rate [Hz] (default: "
                     "excitation.rate of the config)")
    run.add_argument("--seed", type=int, default=0, help="random seed")
    run.add_argument("--executor", choices=EXECUTORS, default=EXECUTORS[0],
                     help="executor of the simulator and the excitation node: single "
                     "(default) or events (rclpy's EventsExecutor: less CPU per message; "
                     "see the README's latency table)")
    run.add_argument("--link-batch", type=int, metavar="K", help="excitation samples per "
                     "message on the internal excitation -> simulator link (1 to "
                     f"{MAX_BATCH}; default 1 in real time, else the samples of "
                     f"{1e3 * OFF_REAL_TIME_BATCH_S:g} ms of wall time at rate x real-time "
                     f"factor, {OFF_REAL_TIME_BATCH} to {AUTO_BATCH_MAX}: 100 at 200 Hz x50; "
                     "every other topic stays one message per sample)")
    run.add_argument("--fifo-priority", type=int, default=0, metavar="P", help="run the "
                     "excitation's pacer and the simulator's stepping under SCHED_FIFO at "
                     "priority P (1-99) where the OS permits it (root, CAP_SYS_NICE or "
                     "'ulimit -r'), else a warning from the node and the normal scheduler; "
                     "default 0: off")
    run.add_argument("--busy-wait", action="store_true", help="in real time the pacer "
                     "waits for each sample by reading the clock instead of sleeping: a "
                     "whole core busy, for a virtual machine whose host is slow to wake an "
                     "idle processor (stamp-to-state p99 1.7 -> 0.7 ms at 1 kHz measured "
                     "on one; README Benchmarks)")
    run.add_argument("--processes", type=int, choices=(1, 2, 3), default=None, metavar="N",
                     help="how many processes the three nodes run in: 3 (default) one each; "
                     "2 the excitation and the simulator in one (the pipeline executable "
                     "with --nodes excitation,simulator: samples handed over in process) "
                     "and the monitor in its own; 1 all three in one (same nodes, names "
                     "and topics).  Measured on 2 cores (docs/realtime.md): at 1 kHz with "
                     "recording 2 kept every sample with the shortest latency; 1 uses the "
                     "least CPU in real time, but one interpreter lock")
    run.add_argument("--one-process", action="store_true", help="the same as --processes 1")
    run.add_argument("--earthquake", action="store_true", help="add the stationary "
                     "earthquake ground motion to the wind")
    run.add_argument("--log-dir", metavar="DIR", help="keep the node logs and summaries here")
    run.add_argument("--record-dir", metavar="DIR", default="runs", help="the monitor "
                     "records the run (rosbag2 MCAP) into a new timestamped directory here "
                     "(default: runs)")
    run.add_argument("--no-record", action="store_true", help="do not record the run")
    run.add_argument("--no-report", action="store_true", help="do not write the report "
                     "(plots, summary.json) of the recorded run")
    return parser


def _with_rate(config: Config, rate: float | None) -> Config:
    """The configuration with ``--rate`` applied, checked by the schema (one place)."""
    if rate is None:
        return config
    try:
        return with_values(config, {"excitation.rate": rate})
    except ConfigError as exc:  # named as the user gave it
        raise CliError(f"--rate {rate:g}: {str(exc).split(': ', 1)[1]}") from None


def _load(args: argparse.Namespace):
    """Configuration, physical parameters and excitation scenario of the arguments."""
    config = load_config(args.config, args.overrides)
    params = resolve(config)
    return config, params, build_scenario(config, params)


def _model_report(args: argparse.Namespace) -> tuple[Config, dict]:
    """(the configuration, the report of ``model``)."""
    config, params, scenario = _load(args)
    model = assemble(params)
    modal = modal_analysis(model)
    return config, {
        **modal.summary(),  # the same keys as the modal topic
        "dof_units": list(DOF_UNITS),
        "inputs": list(INPUT_NAMES),
        "M": model.M.tolist(), "R": model.R.tolist(), "K": model.K.tolist(),
        "B": model.B.tolist(),
        "parameters": params.as_dict(),
        "excitation": scenario.as_dict(),
        # the load spectra's error at the eigenfrequencies (generated against converged)
        "wind_load": None if scenario.wind is None else discretisation(
            scenario.wind, scenario.rate, modal.frequencies_hz),
    }


def _print_model_table(report: dict) -> None:
    print("building_vibration model (SI units)\n")
    print("mode  f [Hz]    damping [-]  f damped-complex [Hz]  damping complex [-]")
    for n, (f, z, fc, zc, over) in enumerate(zip(
            report["frequencies_hz"], report["damping_ratios"],
            report["complex_frequencies_hz"], report["complex_damping_ratios"],
            report["complex_overdamped"]), 1):
        print(f"{n:>4}  {f:8.4f}  {z:11.4f}  {fc:21.4f}  {zc:19.4f}"
              + ("  overdamped (two real eigenvalues)" if over else ""))
    print(f"\ndamping non-proportionality ||offdiag||/||diag|| of chi^T R chi: "
          f"{report['damping_nonproportionality']:.3f}")
    print("\nmode shapes (columns, mass-normalised):")
    print("      " + "".join(f"{'mode ' + str(n):>12}" for n in range(1, 7)))
    for name, unit, row in zip(report["dof"], report["dof_units"], report["mode_shapes"]):
        print(f"{name:>5} " + "".join(f"{v:12.3e}" for v in row) + f"   [{unit}/sqrt(kg)]")
    print("\nparameters:")
    for key, value in report["parameters"].items():
        print(f"  {key:<12} {value:.6g}")
    wind = report["wind_load"]
    if wind is not None:
        print(f"\nwind load: {wind['description']}; error of its spectra against the "
              f"converged integrals (estimated error {wind['converged_spectra_error']:.1e}):")
        for row in wind["at_frequencies"]:
            if row["error_ww"] is None:
                print(f"  {row['frequency_hz']:8.4f} Hz  above the stream's Nyquist "
                      f"frequency (not generated)")
                continue
            print(f"  {row['frequency_hz']:8.4f} Hz  G_WW {row['error_ww']:+.2e}  "
                  f"G_MM {row['error_mm']:+.2e}  G_WM {row['error_wm']:+.2e}")


def _cmd_config(args: argparse.Namespace) -> None:
    config = load_config(args.config, args.overrides)
    sys.stdout.write(config_yaml(config, "building_vibration configuration, resolved (SI "
                                 "units)" + (f" from {args.config}" if args.config else "")
                                 + (f" with {' '.join(args.overrides)}" if args.overrides
                                    else "")))


def _cmd_model(args: argparse.Namespace) -> None:
    config, report = _model_report(args)
    if args.json:
        text = json.dumps(report) + "\n"
    else:
        table = io.StringIO()
        with contextlib.redirect_stdout(table):
            _print_model_table(report)
        text = table.getvalue()
    sys.stdout.write(text)
    # for the next identical call (building_vibration.quick), with the files it read
    keep_output(args.argv, text, _files_read(args, config))


def _files_read(args: argparse.Namespace, config: Config) -> list[str]:
    """The configuration file and every file its values name (a record)."""
    files = [str(args.config) if args.config else str(default_config_path())]

    def walk(value) -> None:
        if isinstance(value, Mapping):
            for item in value.values():
                walk(item)
        elif isinstance(value, str) and os.path.isfile(os.path.expanduser(value)):
            files.append(os.path.expanduser(value))  # as the scenario opens it
    walk(config)
    return files


def _is_mcap(path: str) -> bool:
    """An MCAP output: a .mcap file or a run directory (a name without a suffix)."""
    return path.endswith(".mcap") or not Path(path).suffix


def _same_file(a: Path, b: Path) -> bool:
    """Whether two paths name one file (also through symbolic or hard links)."""
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and
                                              os.path.samefile(a, b))
    except OSError:
        return False


@contextlib.contextmanager
def _atomic_output(path: str, inputs: Sequence[str | None] = ()) -> Iterator[str]:
    """
    Yield a temporary sibling of ``path``, moved into place on success.

    It replaces ``path`` only when the block ends without an error (never a
    half-written output); an output that is one of the inputs (the input record, the
    configuration, an accelerogram it names) is refused.
    """
    target = Path(path)
    for given in inputs:
        if given and _same_file(target, Path(given)):
            raise CliError(f"--output {path}: is an input ({given}); choose another name")
    if _is_mcap(path) and target.exists():
        raise CliError(f"--output {path}: exists already; MCAP outputs are never "
                       f"overwritten")
    if not target.parent.is_dir():
        raise CliError(f"--output {path}: directory {target.parent} does not exist")
    tmp = target.with_name(f".{target.stem}.partial-{os.getpid()}{target.suffix}")
    try:
        yield str(tmp)
        os.replace(tmp, target)
    except OSError as exc:  # a full disk, a lost directory: the old output stays whole
        reason = exc.strerror or str(exc)
        kept = " (the previous file is unchanged)" if target.exists() else ""
        raise CliError(f"--output {path}: not written: {reason}{kept}") from None
    finally:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        elif tmp.exists():
            tmp.unlink()


def _progress(total: int, what: str):
    """A tqdm progress bar on stderr for long work (silent when stderr is not a terminal)."""
    from tqdm import tqdm
    return tqdm(total=total, unit=" msg", desc=what, disable=None, leave=False)


def _read_input(path: str):
    """(t, u, recorded excitation payloads or None) of a CSV or MCAP input."""
    if path.endswith(".mcap") or Path(path).is_dir():
        from building_vibration.runlog import read_excitation
        return read_excitation(path)
    t, u = read_input_csv(path)
    return t, u, None


def _cmd_simulate(args: argparse.Namespace) -> None:
    params = resolve(load_config(args.config, args.overrides))
    model = assemble(params)
    t, u, payloads = _read_input(args.input)
    dt = (t[-1] - t[0]) / (len(t) - 1)
    y = simulate(discretise(model, dt), u)
    with _atomic_output(args.output, [args.input, args.config]) as tmp:
        if not _is_mcap(args.output):
            write_csv(tmp, ("t",) + OUTPUT_NAMES, np.column_stack([t, y]))
            return
        from building_vibration.runlog import write_run
        with _progress(7 * len(t), "writing MCAP") as bar:
            effort = reaction_model(params).forces(y[:, :6], y[:, 6:12], u)
            write_run(tmp, 1.0 / dt, excitation=u if payloads is None else None,
                      excitation_payloads=payloads, response=y, effort=effort,
                      tower_height=params.c,
                      modal=modal_analysis(model), compression=args.compression,
                      progress=bar.update, file_name=Path(args.output).name
                      if args.output.endswith(".mcap") else None)


#: memory an offline excitation record needs per sample [bytes], with a margin: the peak
#: RSS of `excite --output x.csv` grew by 347 B per sample from 10 min to 1 h at 200 Hz
#: (measured 2026-12-15 on the 2-core CI machine)
EXCITE_BYTES_PER_SAMPLE = 512


def memory_limit() -> int:
    """The most memory one offline request may take [bytes]: half the physical memory."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")) // 2
    except (ValueError, OSError, AttributeError):
        return 4 << 30


def _check_memory(request: str, samples: float, per_sample: int, alternative: str) -> None:
    """Refuse a request whose memory estimate exceeds :func:`memory_limit`, before allocating."""
    need, limit = samples * per_sample, memory_limit()
    if need > limit:
        raise CliError(f"{request}: {samples:.3g} samples need about {need / 1e9:.3g} GB, "
                       f"more than the {limit / 1e9:.3g} GB allowed (half the memory); use "
                       f"{alternative}")


def _check_seed(seed: int) -> None:
    if not 0 <= seed <= SEED_MAX:
        raise CliError(f"--seed {seed}: allowed 0 to {SEED_MAX}")


def _cmd_excite(args: argparse.Namespace) -> None:
    _check_seed(args.seed)
    config = _with_rate(load_config(args.config, args.overrides), args.rate)
    scenario = build_scenario(config, resolve(config))
    rate = scenario.rate
    if args.duration is None:
        if scenario.record is None:
            raise CliError("--duration S is required (a record length in seconds), except "
                           "with a recorded ground motion")
        from building_vibration.accelerogram import read_record
        rec = read_record(scenario.record)
        args.duration = scenario.envelope.start + rec.dt * (len(rec.acceleration) - 1) + \
            RECORD_TAIL_S
    if not (np.isfinite(args.duration) and args.duration > 0):
        raise CliError(f"--duration {args.duration}: must be a positive number of seconds")
    samples = args.duration * rate + 1.0  # checked as a float: 1e308 s overflows an int
    _check_memory(f"excite --duration {args.duration:g} at {rate:g} Hz", samples,
                  EXCITE_BYTES_PER_SAMPLE, "a shorter --duration, or the live excitation "
                  "node (building-vibration run), which streams without holding the record")
    n = int(round(args.duration * rate)) + 1
    excitation = Excitation(scenario, np.random.default_rng(args.seed))
    u = excitation.next_block(n)
    with _atomic_output(args.output, [args.config, scenario.record]) as tmp:
        if not _is_mcap(args.output):
            write_csv(tmp, INPUT_COLUMNS + ACCELERATION_COLUMNS,
                      np.column_stack([np.arange(n) / rate, u,
                                       excitation.last_ground_acceleration]))
            return
        from building_vibration.runlog import write_run
        channels = np.column_stack([u, excitation.last_ground_acceleration])
        with _progress(n, "writing MCAP") as bar:
            write_run(tmp, rate, excitation=channels, compression=args.compression,
                      progress=bar.update, file_name=Path(args.output).name
                      if args.output.endswith(".mcap") else None,
                      custom_data={"seed": str(args.seed)})


def _cmd_recover(args: argparse.Namespace) -> None:
    from building_vibration.bag import recover
    source = args.input.rstrip("/")
    output = args.output or (source[:-5] if source.endswith(".mcap") else source) + \
        "_recovered"
    contents = recover(source, output, compression=args.compression)
    total = sum(t.message_count for t in contents.topics.values())
    print(f"recovered {total} messages on {len(contents.topics)} topics into {output}"
          + (f"; {contents.skipped} records skipped" if contents.skipped else ""))
    for problem in contents.problems:
        print(f"  {problem}")


def _cmd_report(args: argparse.Namespace) -> None:
    from building_vibration.report import write_report
    config = load_config(args.config, args.overrides)
    source = args.input.rstrip("/")
    if args.output:
        out = args.output
    elif Path(source).is_dir():
        out = os.path.join(source, "report")
    else:
        out = (source[:-5] if source.endswith(".mcap") else source) + "_report"
    if args.segment_length is not None and not 16 <= args.segment_length <= 2 ** 22:
        raise CliError(f"--segment-length {args.segment_length}: allowed 16 to 4194304")
    print(write_report(source, out, config, segment_length=args.segment_length))


def _cmd_identify(args: argparse.Namespace) -> None:
    from building_vibration.oma import channels_from_outputs, identify_record
    from building_vibration.runner import identification_lines
    config = load_config(args.config, args.overrides)
    params = resolve(config)
    source = args.input.rstrip("/")
    if args.output:
        out = args.output
    elif Path(source).is_dir():
        out = os.path.join(source, "identification.json")
    else:
        out = str(Path(source).with_suffix("")) + "_identification.json"
    if not out.endswith(".json"):
        raise CliError(f"--output {out}: must end in .json")
    if source.endswith(".csv"):
        t, y = read_output_csv(source, OUTPUT_NAMES)
        stamps = np.round(t * 1e9).astype(np.int64)
        channels = channels_from_outputs(y, params.c)
    else:
        from building_vibration.bag import scan_bag
        from building_vibration.runlog import imu_channels, read_run
        total = sum(t.message_count for t in scan_bag(source).topics.values())
        with _progress(total, "reading log") as bar:
            stamps, channels = imu_channels(read_run(source, progress=bar.update))
    try:
        result = identify_record(stamps, channels, assemble(params), params.c,
                                 build_scenario(config, params))
    except ValueError as exc:
        raise CliError(f"{source}: {exc}") from None
    with _atomic_output(out, [args.input, args.config]) as tmp:
        Path(tmp).write_text(json.dumps(result, indent=1, allow_nan=False) + "\n")
    print("\n".join(identification_lines(result) + [f"written: {out}"]))


def _ensemble_spec(args: argparse.Namespace):
    from building_vibration.ensemble import EnsembleSpec, parse_sample, parse_vary
    config = load_config(args.config, args.overrides)
    records: tuple[str, ...] = ()
    if args.records:
        import glob
        records = tuple(sorted(glob.glob(args.records)))
        if not records:
            raise CliError(f"--records {args.records}: matches no file")
    thresholds = []
    for text in args.threshold:
        name, sep, value = text.partition("=")
        try:
            limit = float(value)
        except ValueError:
            limit = math.nan
        if not sep or not math.isfinite(limit):
            raise CliError(f"--threshold {text}: expected STAT=NUMBER, e.g. "
                           "roof_accel_peak_milli_g=5")
        thresholds.append((name.strip(), limit))
    if args.rate is not None and not (math.isfinite(args.rate) and 1 <= args.rate <= 5000):
        raise CliError(f"--rate {args.rate}: must be in [1, 5000] Hz")
    if not 0 <= args.seed <= SEED_MAX:
        raise CliError(f"--seed {args.seed}: allowed 0 to {SEED_MAX}")
    for name, value, top in (("--workers", args.workers, 4096),
                             ("--processes", args.processes, 4096),
                             ("--batch-size", args.batch_size, 100_000)):
        if value is not None and not 1 <= value <= top:
            raise CliError(f"{name} {value}: allowed 1 to {top}")
    spec = EnsembleSpec(config, samples=args.samples, seed=args.seed,
                        duration=args.duration, rate=args.rate,
                        vary=tuple((k, tuple(v)) for k, v in map(parse_vary, args.vary)),
                        sample=tuple(parse_sample(t) for t in args.sample),
                        sampling=args.sampling, records=records,
                        thresholds=tuple(thresholds))
    spec.check()
    # Memory: a realisation streams in blocks, so only the wind kernel grows (with the
    # rate); --only keeps one whole record.
    params = resolve(config)
    scenario = build_scenario(config, params)
    rate = spec.rate or scenario.rate
    if scenario.wind is not None:
        check_wind_memory(scenario.wind, rate)
    if args.only is not None and rate * spec.duration * EXCITE_BYTES_PER_SAMPLE > \
            memory_limit():
        raise CliError(f"--only with --duration {spec.duration:g}: the record needs about "
                       f"{rate * spec.duration * EXCITE_BYTES_PER_SAMPLE / 2 ** 30:.1f} GiB, "
                       "more than half the memory")
    return spec


def _cmd_ensemble(args: argparse.Namespace) -> int:
    from building_vibration.ensemble import run_ensemble, summarise
    from building_vibration.ensemble_files import format_summary, write_outputs
    spec = _ensemble_spec(args)
    out = Path(args.output)
    partial = out / "partial.jsonl"
    if args.only is not None:
        return _ensemble_only(spec, args.only, out)
    if out.exists() and not partial.exists():
        raise CliError(f"--output {out}: exists already (and holds no interrupted run to "
                       "resume); results are never overwritten")
    if not out.parent.is_dir():
        raise CliError(f"--output {out}: directory {out.parent} does not exist")
    out.mkdir(exist_ok=True)
    engine = "serial" if args.serial else "dask" if (args.workers or args.scheduler) \
        else "processes"
    workers = args.workers or args.processes
    previous = signal.signal(signal.SIGTERM, _interrupt)
    from tqdm import tqdm
    try:
        with tqdm(total=spec.count, unit=" realisations", desc="ensemble", disable=None,
                  leave=False) as bar:
            rows = run_ensemble(spec, engine=engine, workers=workers,
                                scheduler=args.scheduler, batch_size=args.batch_size,
                                partial=partial, progress=bar.update)
    except KeyboardInterrupt:
        done = max(0, sum(1 for _ in partial.open()) - 1) if partial.exists() else 0
        print(f"building-vibration: interrupted: {done} of {spec.count} realisations are in "
              f"{partial}; the same command resumes", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    summary = summarise(rows, spec.thresholds)
    files = write_outputs(rows, summary, out)
    partial.unlink()
    print(format_summary(summary))
    print(f"written in {out}: {', '.join(files)}")
    return 0


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def _ensemble_only(spec, only: int, out: Path) -> int:
    """One realisation again: its row and its full record as MCAP."""
    from building_vibration.ensemble import _record, run_realisation
    from building_vibration.runlog import write_run
    from building_vibration.structure import reaction_model
    realisations = spec.realisations()
    if not 0 <= only < len(realisations):
        raise CliError(f"--only {only}: allowed 0 to {len(realisations) - 1}")
    r = realisations[only]
    row = run_realisation(spec, r)
    rate, u, y, params = _record(spec, r)
    out.mkdir(parents=True, exist_ok=True)
    target = out / f"realisation_{only}.mcap"
    with _atomic_output(str(target)) as tmp:
        effort = reaction_model(params).forces(y[:, :6], y[:, 6:12], u[:, :6])
        write_run(tmp, rate, excitation=u, response=y, effort=effort, tower_height=params.c,
                  modal=modal_analysis(assemble(params)), file_name=target.name)
    print(json.dumps(row, indent=1))
    print(f"written: {target}")
    return 0


def _require_ros(command: str) -> None:
    """Refuse a command that needs ROS 2 where rclpy is not installed (plain Python)."""
    import importlib.util
    try:
        found = importlib.util.find_spec("rclpy") is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        raise CliError(f"{command} runs ROS 2 nodes and needs rclpy, which is not "
                       "importable: pip install 'building_vibration[ros]' (the ROS 2 "
                       "wheels) or source a ROS 2 Jazzy install") from None


def _cmd_replay(args: argparse.Namespace) -> int:
    # As the runner: DDS on loopback unless the user chose otherwise (node code itself
    # leaves the setting alone).
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not (np.isfinite(args.rate) and 0.01 <= args.rate <= 1000):
        raise CliError(f"--rate {args.rate}: allowed 0.01 to 1000")
    _require_ros("replay")
    try:
        from building_vibration.nodes.replay_node import main as replay_main
    except ImportError as exc:  # rclpy installed but broken (a missing library)
        raise CliError(f"replay needs ROS 2, which does not load: {exc}") from None
    ros = ["building-vibration-replay", "--ros-args", "-p", f"file:={args.input}",
           "-p", f"rate:={float(args.rate)}",
           "-p", f"loop:={str(args.loop).lower()}", "-p", f"clock:={float(args.clock)}"]
    if args.topics:
        ros += ["-p", "topics:=[" + ",".join(json.dumps(t) for t in args.topics) + "]"]
    if args.remap:
        ros += ["-p", "remap:=[" + ",".join(json.dumps(r) for r in args.remap) + "]"]
    return replay_main(ros, exit=False)


def _spectra_report(args: argparse.Namespace) -> dict:
    _, params, scenario = _load(args)
    model = assemble(params)
    modal = modal_analysis(model)
    f_max = min(scenario.rate / 2, 50.0) if args.f_max is None else args.f_max
    if not (np.isfinite(f_max) and f_max > 0):
        raise CliError(f"--f-max {f_max}: must be a positive number of Hz")
    lowest = 2.0 * float(modal.frequencies_hz[0])
    if not lowest <= f_max <= 1e4:
        raise CliError(f"--f-max {f_max:g}: allowed {lowest:.3g} Hz (twice the fundamental "
                       f"frequency, so that its peak shows) to 10000 Hz")
    f = frequency_grid(modal, f_max=f_max)
    g_uu = input_spectra(scenario, f)
    exact = np.einsum("kii->ki", response_psd(frf(model, f), g_uu)).real
    approx = np.einsum("kii->ki", response_psd(frf_modal(model, modal, f), g_uu)).real
    inputs = {name: g_uu[:, i, i].real.tolist() for i, name in enumerate(INPUT_NAMES)}
    inputs["W_Mw"] = g_uu[:, 4, 5].real.tolist()
    return {
        "frequency_hz": f.tolist(),
        "inputs": inputs,
        "responses_exact": {d: exact[:, i].tolist() for i, d in enumerate(DOF_NAMES)},
        "responses_modal": {d: approx[:, i].tolist() for i, d in enumerate(DOF_NAMES)},
        "rms_exact": dict(zip(DOF_NAMES, np.sqrt(mean_square(f, exact)).tolist())),
        "rms_modal": dict(zip(DOF_NAMES, np.sqrt(mean_square(f, approx)).tolist())),
    }


def _cmd_spectra(args: argparse.Namespace) -> None:
    report = _spectra_report(args)
    if args.output:
        columns = (["frequency_hz"] + [f"G_{n}" for n in INPUT_NAMES] + ["C_W_Mw"]
                   + [f"exact_{d}" for d in DOF_NAMES] + [f"modal_{d}" for d in DOF_NAMES])
        data = np.column_stack(
            [report["frequency_hz"]] + [report["inputs"][n] for n in INPUT_NAMES]
            + [report["inputs"]["W_Mw"]]
            + [report["responses_exact"][d] for d in DOF_NAMES]
            + [report["responses_modal"][d] for d in DOF_NAMES])
        with _atomic_output(args.output, [args.config]) as tmp:
            write_csv(tmp, columns, data)
    if args.json:
        json.dump(report, sys.stdout)
        sys.stdout.write("\n")
    else:
        print("RMS response (SI)     exact          modal-decoupled")
        for d, unit in zip(DOF_NAMES, DOF_UNITS):
            print(f"  {d:<5} [{unit:>3}]  {report['rms_exact'][d]:14.6e} "
                  f"{report['rms_modal'][d]:14.6e}")


def _cmd_run(args: argparse.Namespace) -> int:
    _check_seed(args.seed)
    from building_vibration.runner import RunOptions, format_summary, run_pipeline, run_problems
    if not (np.isfinite(args.duration) and args.duration > 0):
        raise CliError(f"--duration {args.duration}: must be a positive number of seconds")
    if not (np.isfinite(args.real_time_factor) and 0.01 <= args.real_time_factor <= 1000):
        raise CliError(f"--real-time-factor {args.real_time_factor}: allowed 0.01 to 1000")
    if not 0 <= args.fifo_priority <= 99:
        raise CliError(f"--fifo-priority {args.fifo_priority}: allowed 0 (off) to 99")
    if args.link_batch is not None and not 1 <= args.link_batch <= MAX_BATCH:
        raise CliError(f"--link-batch {args.link_batch}: allowed 1 to {MAX_BATCH} samples")
    if args.one_process and args.processes not in (None, 1):
        raise CliError(f"--one-process with --processes {args.processes}: give one of them")
    processes = 1 if args.one_process else (args.processes or 3)
    # The configuration is loaded once, here, and handed to every node as one resolved
    # file: a bad one is refused before any process starts.
    config = load_config(args.config, [*args.overrides, *(
        ["excitation.earthquake=true"] if args.earthquake else [])])
    config = _with_rate(config, args.rate)
    scenario = build_scenario(config, resolve(config))
    if scenario.wind is not None:
        check_wind_memory(scenario.wind, scenario.rate)  # before any node starts
    _require_ros("run")
    throughput = config["excitation"]["rate"] * args.real_time_factor
    limit = sustained_samples_per_s(link_batch(config["excitation"]["rate"],
                                               args.real_time_factor, args.link_batch),
                                    not args.no_record)
    if throughput > limit:
        print(f"building-vibration: warning: {throughput:g} samples/s (rate x real-time "
              f"factor) is more than the {limit:,} /s the three nodes kept up with on a "
              f"2-core machine on this link{' with recording' if not args.no_record else ''}"
              f"; samples may be lost (the summary counts them)", file=sys.stderr)
    record_dir = None if args.no_record else args.record_dir
    record_name = ""
    if record_dir is not None:
        from building_vibration.runlog import default_run_dir
        Path(record_dir).mkdir(parents=True, exist_ok=True)
        record_name = Path(default_run_dir(record_dir)).name
        if (Path(record_dir) / record_name).exists():
            raise CliError(f"{Path(record_dir) / record_name} exists already")
    opts = RunOptions(duration=args.duration, real_time_factor=args.real_time_factor,
                      seed=args.seed, config=config, log_dir=args.log_dir,
                      record_dir=record_dir, record_name=record_name,
                      executor=args.executor, link_batch=args.link_batch,
                      fifo_priority=args.fifo_priority, busy_wait=args.busy_wait,
                      processes=processes)
    codes, summaries = run_pipeline(opts)
    print(format_summary(summaries))
    signum = codes.pop("interrupted", None)
    if record_dir is not None:
        run_dir = Path(record_dir) / record_name
        print(f"recording: {run_dir}  (ros2 bag info {run_dir}; building-vibration replay "
              f"{run_dir})")
        if not args.no_report and (run_dir / "metadata.yaml").exists():
            from building_vibration.bag import BagError
            from building_vibration.report import write_report
            try:
                print(write_report(run_dir, run_dir / "report", config))
            except BagError as exc:
                print(f"building-vibration: report not written: {exc}", file=sys.stderr)
    if signum is not None:
        print(f"building-vibration: interrupted by {signal.Signals(signum).name}; the "
              f"summary above is of the run so far", file=sys.stderr)
        return 128 + signum
    failed = {n: c for n, c in codes.items() if c != 0}
    if failed or any(s is None for s in summaries.values()):
        print(f"building-vibration: error: node exit statuses {codes}; see the logs"
              + (f" in {args.log_dir}" if args.log_dir else " named above"),
              file=sys.stderr)
        return 1
    problems = run_problems(summaries)
    if problems:
        print(f"building-vibration: error: {'; '.join(problems)}", file=sys.stderr)
        return 1
    return 0


COMMANDS = {"config": _cmd_config, "model": _cmd_model, "simulate": _cmd_simulate,
            "excite": _cmd_excite,
            "spectra": _cmd_spectra, "run": _cmd_run, "recover": _cmd_recover,
            "report": _cmd_report, "identify": _cmd_identify, "ensemble": _cmd_ensemble,
            "replay": _cmd_replay}


def main(argv: Sequence[str] | None = None) -> int:
    """
    Run the command line.

    Returns
    -------
    int
        0 on success, 2 on bad input (configuration, record or arguments).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    try:
        code = COMMANDS[args.command](args)
    except BuildingVibrationError as exc:
        print(f"building-vibration: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        # the reader of stdout went away (e.g. `model --json | head`): not an error of
        # the input; stop quietly, as the Python documentation advises for pipes
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except OSError as exc:
        print(f"building-vibration: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return code or 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
