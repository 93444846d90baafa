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
Bring-up without ``ros2 launch``: start the three node executables as processes.

(With ``RunOptions.processes`` 1: the ``pipeline`` executable, the three nodes in one
process, their parameters in one params file with a section per node; with 2: the
excitation and the simulator in one ``pipeline --nodes excitation,simulator`` process,
the monitor in its own.)

The same bring-up as ``launch/bringup.launch.py``: each node with its config file
(config/<node>.yaml) and the building YAML, DDS kept on loopback
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set), the environment's ROS_DOMAIN_ID.
The runner waits for the stream to finish, stops every node with SIGINT, reports each
exit status and prints a summary of what the nodes wrote.  It never imports rclpy.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from building_vibration.config import Config, config_yaml, default_config_path, load_config
from building_vibration.link import TAIL_S, link_parameters
from building_vibration.node_parameters import EXECUTORS
from building_vibration.oma import Identification
from building_vibration.streaming import STREAM_STARTED
from building_vibration.summaries import RunSummaries

__all__ = ["NODES", "LAYOUTS", "node_command", "RunOptions", "run_pipeline", "format_summary",
           "identification_lines",
           "run_problems", "LOSS_LIMIT"]

NODES = ("simulator", "monitor", "excitation")  # start order: the pacer last
#: the executable that runs several of the nodes in one process (RunOptions.processes)
PIPELINE = "pipeline"
#: the layouts of RunOptions.processes: {processes: {process: its nodes}}, in start order
#: (the readers first, the pacer last)
LAYOUTS: dict[int, dict[str, tuple[str, ...]]] = {
    3: {name: (name,) for name in NODES},
    2: {"monitor": ("monitor",), PIPELINE: ("simulator", "excitation")},
    1: {PIPELINE: NODES},
}
#: the longest the nodes may take to start streaming [s]
SETUP_LIMIT = 180.0

PACKAGE = "building_vibration"


def node_command(name: str) -> list[str]:
    """
    The command that starts a node executable.

    Looked up as ``ros2 run`` would find it (<prefix>/lib/building_vibration/<name>,
    colcon layout), then beside the Python interpreter (pip layout), then as a module.
    """
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in [*prefixes, sys.prefix]:
        exe = Path(prefix) / "lib" / PACKAGE / name
        if exe.is_file() and os.access(exe, os.X_OK):
            return [str(exe)]
    beside = Path(sys.executable).parent / name
    if beside.is_file() and os.access(beside, os.X_OK):
        return [str(beside)]
    return [sys.executable, "-m", f"{PACKAGE}.nodes.{name}_node"]


def config_file(name: str) -> Path:
    """config/<name>.yaml of the package (installed share directory or source tree)."""
    return default_config_path().parent / f"{name}.yaml"


@dataclass
class RunOptions:
    """
    What the demo runs.

    ``config`` is the resolved configuration (:func:`building_vibration.config.load_config`;
    None: the reference building): the runner writes it to one file that every node
    loads, so the three nodes and the command line work from the same values.
    """

    duration: float = 60.0  # simulated s
    real_time_factor: float = 1.0
    seed: int = 0
    config: Config | None = None
    log_dir: str | None = None
    record_dir: str | None = None  # parent of the run directory; None: no recording
    record_name: str = ""
    grace: float = 30.0  # s beyond the expected wall time before giving up
    executor: str = EXECUTORS[0]  # of the simulator and the excitation node
    link_batch: int | None = None  # samples per link message; None: link.link_batch
    fifo_priority: int = 0  # SCHED_FIFO of the pacer and the stepping (0: off)
    busy_wait: bool = False  # the pacer reads the clock instead of sleeping (real time)
    processes: int = 3  # 3: one per node; 2: excitation + simulator, monitor; 1: all


def _ros(value) -> str:
    """A parameter value as a -p argument writes it."""
    return str(value).lower() if isinstance(value, bool) else str(value)


def _parameters(name: str, opts: RunOptions, summary: Path, building: Path) -> dict[str, Any]:
    """The parameters the runner gives node ``name`` beyond config/<name>.yaml."""
    values: dict[str, Any] = {"summary_file": str(summary), "building_config": str(building),
                              **link_parameters(opts.real_time_factor,
                                                opts.link_batch).get(name, {})}
    if name in ("excitation", "simulator"):
        values.update(executor=opts.executor, fifo_priority=int(opts.fifo_priority))
    if name == "excitation":
        values.update(duration=float(opts.duration),
                      real_time_factor=float(opts.real_time_factor), seed=int(opts.seed),
                      wait_for_subscribers=2)
        if opts.busy_wait:
            values["busy_wait"] = True
    elif opts.real_time_factor != 1.0:
        values["use_sim_time"] = True
    if name == "monitor":
        if opts.record_dir is None:
            values["record"] = False
        else:
            values.update(record_directory=str(Path(opts.record_dir).resolve()),
                          record_name=opts.record_name)
    return values


def _arguments(name: str, opts: RunOptions, summary: Path, building: Path) -> list[str]:
    args = ["--ros-args", "--params-file", str(config_file(name))]
    for key, value in _parameters(name, opts, summary, building).items():
        args += ["-p", f"{key}:={_ros(value)}"]
    return args


def node_parameters_file(name: str) -> dict[str, Any]:
    """The parameters config/<name>.yaml sets (its ``/**`` section)."""
    data = yaml.safe_load(config_file(name).read_text(encoding="utf-8")) or {}
    return dict(data.get("/**", {}).get("ros__parameters", {}))


def pipeline_parameters(parameters: dict[str, dict[str, Any]]) -> str:
    """
    A params file for the one-process pipeline: a section per node ({node: parameters}).

    Each section starts from config/<node>.yaml and takes ``parameters[node]`` over it,
    so each of the three nodes in the process gets what it would get as its own process
    (``/**/<node>``: the node of that name in any namespace).
    """
    sections = {f"/**/{name}": {"ros__parameters": {**node_parameters_file(name), **values}}
                for name, values in parameters.items()}
    return ("# parameters of the one-process pipeline (building_vibration.runner), a "
            "section per node\n" + yaml.safe_dump(sections, sort_keys=False))


def run_pipeline(opts: RunOptions, out=sys.stdout) -> tuple[dict[str, int | None], RunSummaries]:
    """
    Run the three nodes until the stream ends; return (exit codes, summaries).

    SIGINT and SIGTERM to the runner end the run early: they are forwarded to the nodes
    (by pid), which finish and write their summaries; what does not stop is killed.  The
    temporary directory the runner made is removed, except that without ``log_dir`` the
    logs are kept (and named) when a node failed.  ``interrupted`` in the returned codes
    names the signal that ended the run early, if any.
    """
    if opts.processes not in LAYOUTS:  # before anything is made or changed
        raise ValueError(f"processes {opts.processes!r}: allowed {sorted(LAYOUTS)}")
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    workdir = Path(tempfile.mkdtemp(prefix="building_vibration_run_"))
    logs = Path(opts.log_dir) if opts.log_dir else workdir
    logs.mkdir(parents=True, exist_ok=True)
    procs: dict[str, subprocess.Popen] = {}
    summaries = {name: workdir / f"{name}.json" for name in NODES}
    building = workdir / "building.yaml"
    building.write_text(config_yaml(load_config() if opts.config is None else opts.config,
                                    "the resolved configuration of this run (SI units)"),
                        encoding="utf-8")
    interrupted: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, _: interrupted.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    commands: dict[str, list[str]] = {}
    for process, inside in LAYOUTS[opts.processes].items():
        if process != PIPELINE:
            commands[process] = node_command(process) + _arguments(
                process, opts, summaries[process], building)
            continue
        params = workdir / "pipeline.yaml"
        params.write_text(pipeline_parameters(
            {name: _parameters(name, opts, summaries[name], building) for name in inside}),
            encoding="utf-8")
        chosen = ["--nodes", ",".join(inside)] if len(inside) < len(NODES) else []
        commands[process] = node_command(PIPELINE) + chosen + ["--ros-args",
                                                               "--params-file", str(params)]
    pacer = next(p for p, inside in LAYOUTS[opts.processes].items() if "excitation" in inside)
    stream_log = logs / f"{pacer}.log"
    try:
        for name, cmd in commands.items():
            if interrupted:
                break
            with open(logs / f"{name}.log", "w") as log:  # the child keeps its own handle
                procs[name] = subprocess.Popen(cmd, env=env, stdout=log,
                                               stderr=subprocess.STDOUT)
            print(f"started {name} (pid {procs[name].pid})", file=out)
        # The deadline follows the run: the set-up (imports, discovery, the wind field
        # generated ahead) may take up to SETUP_LIMIT; the stream then takes its
        # expected wall time plus the grace.
        expected = opts.duration / opts.real_time_factor
        deadline = time.monotonic() + SETUP_LIMIT
        streaming = False
        while time.monotonic() < deadline and not interrupted:
            if summaries["excitation"].exists():
                break
            if not streaming and STREAM_STARTED in _text(stream_log):
                streaming = True
                deadline = time.monotonic() + expected + opts.grace
            if any(p.poll() is not None for p in procs.values()):
                break
            time.sleep(0.2)
        if not interrupted:
            # let the last samples reach the simulator and the monitor, and a simulator
            # collecting state/batch send its last steps (within link.TAIL_S)
            time.sleep(TAIL_S + 0.5)
    finally:
        codes: dict[str, int | None] = dict(_stop(procs, out))
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    result: RunSummaries = {"excitation": _read(summaries["excitation"]),
                            "simulator": _read(summaries["simulator"]),
                            "monitor": _read(summaries["monitor"])}
    failed = any(c != 0 for c in codes.values()) or len(procs) < len(commands)
    if interrupted:
        codes["interrupted"] = interrupted[0]
    if opts.log_dir or not failed or interrupted:
        shutil.rmtree(workdir, ignore_errors=True)
    else:
        for path in [*summaries.values(), building, workdir / "pipeline.yaml"]:
            path.unlink(missing_ok=True)
        print(f"node logs kept in {workdir}", file=out)
    return codes, result


def _text(path: Path) -> str:
    try:
        return path.read_text(errors="replace")
    except OSError:
        return ""


def _read(path: Path) -> Any:
    """A node's summary file as written (None when it wrote none)."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _stop(procs: dict[str, subprocess.Popen], out) -> dict[str, int | None]:
    """SIGINT every node we started (by pid), wait, and report the exit statuses."""
    for proc in procs.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    codes: dict[str, int | None] = {}
    for name, proc in procs.items():
        try:
            codes[name] = proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            codes[name] = proc.wait()
        print(f"{name} exited with status {codes[name]}", file=out)
    return codes


#: the largest share of samples a run may miss (filled by interpolation) and still pass
LOSS_LIMIT = 0.01


def run_problems(summaries: RunSummaries) -> list[str]:
    """Why a run's results cannot be trusted (empty: they can)."""
    exc, sim = summaries.get("excitation"), summaries.get("simulator")
    if not exc or exc["samples_published"] == 0:
        return ["nothing was streamed"]
    if not sim or sim["accepted"] == 0:
        return ["the simulator received no sample"]
    invented = _invented(sim)
    return [] if invented is None else [invented]


def _invented(sim) -> str | None:
    """Why the simulated response is not the response to the stream (None: it is)."""
    missing = sim["gap_samples_filled"]
    if missing <= LOSS_LIMIT * sim["steps"]:
        return None
    return (f"{missing} of {sim['steps']} simulated samples were missing and filled by "
            f"interpolation (more than {LOSS_LIMIT:.0%}): the machine did not keep up; "
            f"lower --rate or --real-time-factor")


def format_summary(summaries: RunSummaries) -> str:
    """The demo's closing report."""
    lines = []
    exc, sim, mon = (summaries.get("excitation"), summaries.get("simulator"),
                     summaries.get("monitor"))
    if exc:
        lines.append(f"samples streamed: {exc['samples_published']} ({exc['simulated_s']:g} s "
                     f"at {exc['rate_hz']:g} Hz, real-time factor {exc['real_time_factor']:g}"
                     f", {exc['overruns']} overruns)")
    if sim:
        lines.append(f"samples simulated: {sim['steps']} ({sim['accepted']} received, "
                     f"{sim['gap_samples_filled']} missing and filled by interpolation, "
                     f"{sim['rejected']} rejected, {sim.get('stream_restarts', 0)} stream "
                     f"restarts; step latency p50 {sim['step_latency_p50_ms']:.3f} ms, p99 "
                     f"{sim['step_latency_p99_ms']:.3f} ms)")
    if mon:
        lines.append(f"samples monitored: {mon['samples_received']} (dropped: "
                     f"{mon['samples_missing']}), {mon['segments']} Welch segments, bin "
                     f"{mon['bin_hz']:.4g} Hz")
        invented = _invented(sim) if sim else None
        if invented is not None:
            # Statistics of a response to invented input would look like results.
            lines.append(f"RMS and identified modes withheld: {invented}")
            return "\n".join(lines)
        lines.append("RMS of each DOF, simulated vs analytic (SI):")
        for dof, value in mon["rms"].items():
            exact = mon["rms_exact"][dof]
            ratio = f"{value / exact:6.3f}" if exact > 0 else "   -  "
            lines.append(f"  {dof:<5} {value:12.4e}  {exact:12.4e}  ratio {ratio}")
        lines += identification_lines(mon.get("identification"))
    return "\n".join(lines)


def identification_lines(ident: Identification | None) -> list[str]:
    """The identified modes against the exact complex modes, one line per mode."""
    if ident is None:
        return ["modal identification: off"]
    lines = [f"modes identified from the IMUs ({ident['record_s']:.0f} s, SSI-cov at "
             f"{1 / ident['step_s']:g} Hz) against the exact complex modes:"]
    for m in ident["modes"]:
        exact = (f"  mode {m['mode']}: {m['exact_frequency_hz']:7.4f} Hz, damping "
                 f"{m['exact_damping_ratio']:.4f}")
        f, z = m["frequency_hz"], m["damping_ratio"]
        if not m["identified"] or f is None or z is None:
            lines.append(f"{exact}  not identified ({m['reason']})")
            continue
        sf, sz = m["frequency_std_hz"] or 0.0, m["damping_std"] or 0.0
        lines.append(f"{exact}  identified {f:7.4f} +- {sf:.4f} Hz "
                     f"({(f / m['exact_frequency_hz'] - 1) * 100:+.2f} %), damping "
                     f"{z:.4f} +- {sz:.4f} ({(z / m['exact_damping_ratio'] - 1) * 100:+.1f} "
                     f"%), MAC {m['mac']:.3f}")
    return lines
