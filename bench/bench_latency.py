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
Latency and jitter of the real-time pipeline (run by hand; not part of the test suite).

Starts the simulator, monitor and excitation nodes as processes on a private domain
(loopback only), subscribes to ``excitation`` and ``state`` from a probe process, and
reports, for 200 Hz and 1 kHz in real time and 200 Hz at 20x and 50x, with each of the
executors the simulator and the excitation node can spin (``executor`` parameter:
rclpy's SingleThreadedExecutor, the default, and rclpy.experimental.EventsExecutor),
side by side in the same run:

- excitation-to-state latency p50 / p99 / max: arrival of a sample's state minus arrival of
  the same sample's excitation, both in the probe (so it is the simulator's receive,
  step and publish time plus one DDS hop), and, measured inside the simulator, from the
  sample's time stamp (its scheduled publication) to its state being published;
- period jitter p99: |interval between excitation arrivals - 1/rate|;
- lost samples (state stamps missing) and the excitation node's overruns;
- CPU per node: user + system time over the run / wall time, from /proc/<pid>/stat,
  with its child processes (the monitor's identification worker; since 2026-12-17);
- each link in turn (``--links``): one message per sample everywhere, and the batched
  links of building_vibration.link as ``building-vibration run`` sets them;
- the machine's share: CPU time the hypervisor took from this virtual machine (steal,
  /proc/stat) and the CPU of every other process, over each case;
- with ``--floor``, after each real-time case, the peer without ROS: the same pacer
  (building_vibration.streaming.Pacer, fine timer slack, SCHED_FIFO as the case) in a
  process of its own, whose per-sample work is a busy loop of the pipeline's median
  wake-up-to-state time (``--floor-work-ms``, 0.45 ms measured).  Its due-to-done p99 is
  what this machine allows a thread with that work to reach at that moment: a pipeline
  cannot do better than its floor measured beside it.

The monitor records every default topic into a temporary directory (``--no-record``:
not).  The probe takes raw payloads (no Python message conversion), so it competes
less with the nodes for the two cores.

    python bench/bench_latency.py [--seconds 30] [--executors single events] [--links 1 auto]
        [--processes 3 2 1] [--no-record] [--no-probe] [--baseline DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from sensor_msgs.msg import JointState

from building_vibration.cdr import decode_stamp
from building_vibration.link import link_parameters
from building_vibration.node_parameters import EXECUTORS
from building_vibration.nodes.testing import NodeProcess, Probe
from building_vibration.nodes.testing import wait_until as wait_for
from building_vibration.runner import PIPELINE, pipeline_parameters
from building_vibration.streaming import STREAM_STARTED

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def _stat_fields(pid: int | str) -> list[str] | None:
    """The fields of /proc/<pid>/stat after the command's name (None: gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


def cpu_seconds(pid: int, children: bool = False) -> float:
    """
    CPU time [s] of a process (0 once it is gone).

    With ``children`` also that of its live descendants (the monitor's identification
    worker, a niced process of its own) and of those they have waited for.
    """
    total = 0
    for member in family(pid) if children else {pid}:
        fields = _stat_fields(member)
        if fields is not None:
            total += sum(int(v) for v in fields[11:15 if children else 13])
    return total / CLOCK_TICKS


def steal_seconds() -> float:
    """CPU seconds the hypervisor has taken from this machine's processors, all together."""
    return int(Path("/proc/stat").read_text().split("\n", 1)[0].split()[8]) / CLOCK_TICKS


def process_times() -> dict[int, float]:
    """
    CPU seconds of every process now, by pid.

    Per process, not the machine's counters of /proc/stat: those are sampled at the
    timer tick, and a thread woken every millisecond is seen at the same phase every
    time (a 1 kHz loop busy 45 % of the time read as 10 % or 107 %); a process's
    times are its exact run time (split by the samples).
    """
    out = {}
    for entry in Path("/proc").glob("[0-9]*"):
        fields = _stat_fields(entry.name)
        if fields is not None:  # not gone meanwhile
            out[int(entry.name)] = (int(fields[11]) + int(fields[12])) / CLOCK_TICKS
    return out


def family(pid: int) -> set[int]:
    """A process and its live descendants."""
    out = {pid}
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids = (task / "children").read_text().split()
        except OSError:
            continue
        for kid in kids:
            out |= family(int(kid))
    return out


def others_since(before: dict[int, float], exclude: set[int]) -> float:
    """CPU seconds since ``before`` of the processes alive then and now, less ``exclude``."""
    now = process_times()
    return sum(now[pid] - t for pid, t in before.items() if pid in now and pid not in exclude)


def floor_child(rate: float, seconds: float, work_s: float, fifo: int,
                spin: bool = False) -> dict:
    """
    The pacer without ROS: due-to-done and wake-up lateness of each sample [s].

    Runs in the process of its own that :func:`floor` starts.  ``work_s`` of busy loop
    per sample stands for the pipeline's publish-step-publish.  ``spin``: wait for each
    sample by reading the clock instead of sleeping (a whole core busy; the processor
    never idles, so a virtual machine's host never has to wake it).
    """
    from building_vibration.streaming import Pacer, fine_timer_slack, use_fifo
    fine_timer_slack()
    if fifo:
        done, line = use_fifo(fifo)
        if not done:
            print(line, file=sys.stderr)
    total = int(round(seconds * rate))
    period = 1.0 / rate
    woke = np.empty(total)
    finished = np.empty(total)
    start = time.monotonic() + 0.2

    def emit(k: int, _row=None) -> None:
        now = time.monotonic()
        woke[k] = now
        end = now + work_s
        while time.monotonic() < end:
            pass
        finished[k] = time.monotonic()

    if spin:
        for k in range(total):
            due = start + k * period
            while time.monotonic() < due:
                pass
            emit(k)
    else:
        class Zeros:
            def block(self, n: int):
                return np.zeros((n, 1))

        Pacer(period, max(1, int(rate / 100))).run(Zeros(), emit, threading.Event(), total,
                                                  start=start)
    due = start + np.arange(total) * period
    return {"done": (finished - due).tolist(), "woke": (woke - due).tolist()}


def floor(rate: float, seconds: float, work_s: float, fifo: int, spin: bool = False
          ) -> dict:
    """:func:`floor_child` in a fresh interpreter: p50 / p99 / max of due-to-done [ms]."""
    before, steal0 = process_times(), steal_seconds()
    proc = subprocess.run([sys.executable, __file__, "--floor-child",
                           json.dumps([rate, seconds, work_s, fifo, spin])],
                          capture_output=True, text=True, timeout=seconds + 120, check=True)
    others, steal = others_since(before, {os.getpid()}), steal_seconds() - steal0
    got = json.loads(proc.stdout)
    done, woke = np.array(got["done"]) * 1e3, np.array(got["woke"]) * 1e3
    return {"p50": np.percentile(done, 50), "p99": np.percentile(done, 99),
            "max": done.max(), "late": int((done > 1.0).sum()),
            "woke_p99": np.percentile(woke, 99), "steal": steal / seconds,
            "others": others / seconds, "warning": proc.stderr.strip()}


def _burn(seconds: float, duty: float) -> None:
    """Busy ``duty`` of every 10 ms (sleeping the rest) for ``seconds``."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        busy_until = time.monotonic() + duty * 0.01
        while time.monotonic() < busy_until:
            pass
        if duty < 1.0:
            time.sleep((1.0 - duty) * 0.01)


def duty_steal(seconds: float = 8.0) -> None:
    """
    The steal under loads that sleep and wake against loads that never sleep.

    One or two processes busy 30-100 % of every 10 ms; the hypervisor's steal over each
    (a virtual processor that idles has to be woken by its host, one that spins does not).
    """
    import multiprocessing
    for count, duty in [(1, 0.3), (1, 0.6), (1, 1.0), (2, 0.5), (2, 1.0)]:
        steal0, start = steal_seconds(), time.monotonic()
        workers = [multiprocessing.Process(target=_burn, args=(seconds, duty))
                   for _ in range(count)]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        steal = (steal_seconds() - steal0) / (time.monotonic() - start)
        print(f"  {count} process{'es' if count > 1 else ''} busy {duty:.0%} of every 10 ms "
              f"({count * duty:.1f} cores): steal {steal:.2f} cores", flush=True)


def wait_idle(nodes, timeout: float, step: float = 0.5) -> float:
    """
    Wait until the nodes use under 10 % of a core; the time [monotonic s] they last worked.

    (The one-process pipeline idles at about 6 % of a core: its three executors' timers.)
    """
    end = time.monotonic() + timeout
    last = {n.name: cpu_seconds(n.proc.pid) for n in nodes}
    while time.monotonic() < end:
        time.sleep(step)
        now = {n.name: cpu_seconds(n.proc.pid) for n in nodes}
        if sum(now.values()) - sum(last.values()) < 0.1 * step:
            return time.monotonic() - step
        last = now
    return time.monotonic()


def summary_of(path: Path) -> dict:
    """A node's summary; a node that wrote none (it failed) reads as counts of -1."""
    if path.exists():
        return json.loads(path.read_text())
    return {key: -1 for key in ("samples_received", "samples_missing", "gap_samples_filled",
                                "steps", "overruns", "stream_latency_p50_ms",
                                "stream_latency_p99_ms")}


def run(rate: float, seconds: float, tmp: Path, executor: str = "single",
        factor: float = 1.0, depth: int = 200, batch: int | None = 1, record: bool = True,
        code: str | None = None, fifo: int = 0, one_process: bool | str = False,
        input_thread: bool | None = None, reader: bool = True, busy_wait: bool = False
        ) -> dict:
    """
    One pipeline run streaming ``seconds`` of simulated time.

    In real time a probe takes excitation and state (latency, lost states); off real
    time it takes nothing (it would compete for the cores at thousands of messages per
    second) and the counts come from the nodes' summaries.  The run ends when the
    simulator and the monitor fall idle after the stream: ``drain_s`` is how long they
    worked on after the last sample was published (a pipeline that keeps up: ~0).
    ``code``: run the nodes of that source tree (PYTHONPATH) instead of this one;
    ``fifo``: the SCHED_FIFO priority of the pacer and the stepping (0: off);
    ``batch``: the links as ``run --link-batch`` sets them (None: as ``run`` does by
    default, building_vibration.link.link_parameters); ``one_process``: the three nodes
    in one process (the pipeline executable, as ``run --one-process``); ``input_thread``:
    the simulator's ``input_thread`` parameter (its one-sample input taken on a thread of
    its own; None: the node's default); ``reader``: in real time the probe takes the
    per-sample topics (False: nothing reads them in another process, and the latency is
    the simulator's stamp-to-state alone); ``busy_wait``: the excitation node's
    ``busy_wait`` (its pacer waits by reading the clock instead of sleeping).
    """
    link = link_parameters(factor, batch)
    tag = (f"{executor}{rate:g}x{factor:g}d{depth}k{batch or 'auto'}{'b' if code else ''}f{fifo}"
           f"{'p' if one_process else ''}{input_thread}{'w' if busy_wait else ''}"
           f"-{time.monotonic_ns()}")  # a case given twice gets its own files
    env = {"PYTHONPATH": code} if code else None
    real_time = factor == 1.0
    probe = Probe("latency_probe")
    reads = real_time and reader
    if reads:
        exc_box = probe.collect_raw(JointState, "excitation")
        state_box = probe.collect_raw(JointState, "state")
    sim_time = [("use_sim_time", True)] if factor != 1.0 else []
    per_node = {
        "simulator": [*sim_time, ("summary_file", tmp / f"sim{tag}.json"), ("executor", executor),
                      ("fifo_priority", fifo), *link["simulator"].items(),
                      *([] if code or input_thread is None else
                        [("input_thread", input_thread)])],
        "monitor": [*sim_time, ("record", record), ("record_directory", tmp), ("record_name", tag),
                    *link["monitor"].items(), ("subscription_depth", depth),
                    ("summary_file", tmp / f"mon{tag}.json")],
        "excitation": [("real_time_factor", factor), ("duration", seconds),
                       ("wait_for_subscribers", 3 if reads else 2),
                       ("executor", executor), *link["excitation"].items(),
                       ("fifo_priority", fifo), ("summary_file", tmp / f"exc{tag}.json"),
                       *([("busy_wait", True)] if busy_wait else [])]}
    if one_process:  # True: the three nodes; "two": the monitor in its own process
        inside = ["excitation", "simulator"] if one_process == "two" else list(per_node)
        params = tmp / f"pipeline{tag}.yaml"
        params.write_text(pipeline_parameters(
            {name: {k: (str(v) if isinstance(v, Path) else v) for k, v in values}
             for name, values in per_node.items() if name in inside}))
        processes = []
        if one_process == "two":
            processes.append(NodeProcess("monitor", [("rate", rate)] + per_node["monitor"],
                                         tmp, env=env))
            probe.wait_for_publisher("psd")
        exc = NodeProcess(PIPELINE, [("rate", rate)], tmp, env=env,
                          ros_args=["--params-file", str(params)],
                          before=["--nodes", ",".join(inside)])
        processes.insert(0, exc)
    else:
        sim = NodeProcess("simulator", [("rate", rate)] + per_node["simulator"], tmp, env=env)
        mon = NodeProcess("monitor", [("rate", rate)] + per_node["monitor"], tmp, env=env)
        probe.wait_for_publisher("state")
        exc = NodeProcess("excitation", [("rate", rate)] + per_node["excitation"], tmp,
                          env=env)
        processes = [exc, sim, mon]
    wait_for(lambda: STREAM_STARTED in exc.log(), 120)
    start = time.monotonic()
    cpu0 = {n.name: cpu_seconds(n.proc.pid, True) for n in processes}
    before, steal0 = process_times(), steal_seconds()
    wait_for(lambda: (tmp / f"exc{tag}.json").exists(), seconds / factor + 60)
    streamed = time.monotonic()
    done = wait_idle(processes[-2:], 600)  # the simulator and the monitor
    wall = done - start
    cpu = {n.name: (cpu_seconds(n.proc.pid, True) - cpu0[n.name]) / wall for n in processes}
    steal = steal_seconds() - steal0
    ours = {os.getpid()}.union(*(family(n.proc.pid) for n in processes))
    others = others_since(before, ours) / wall
    codes = {n.name: n.stop() for n in processes}
    for n in processes:
        if codes[n.name] != 0:
            print(f"{n.name} exited with {codes[n.name]} (None: killed 20 s after SIGINT); "
                  f"the end of its log:\n{n.log()[-3000:]}", flush=True)
    summary, sim_summary, mon_summary = (summary_of(tmp / f"{n}{tag}.json")
                                         for n in ("exc", "sim", "mon"))
    probe.close()
    expected = int(round(seconds * rate))
    recorded = (mon_summary.get("recording") or {}).get("topics", {})
    out = {"rate": rate, "factor": factor, "executor": executor, "depth": depth,
           "batch": batch, "expected": expected, "drain_s": max(0.0, done - streamed),
           # the real-time factor the pacer reached (a pipeline that keeps up: ``factor``)
           "achieved_factor": seconds / max(streamed - start, 1e-9),
           "monitor_received": mon_summary["samples_received"],
           "monitor_missing": mon_summary["samples_missing"],
           "recorded_states": recorded.get("/state"),
           "simulator_filled": sim_summary["gap_samples_filled"],
           "simulator_steps": sim_summary["steps"],
           "overruns": summary["overruns"], "cpu": cpu,
           "steal": steal / wall, "others": max(0.0, others),
           "stream_p50_ms": sim_summary["stream_latency_p50_ms"],
           "stream_p99_ms": sim_summary["stream_latency_p99_ms"]}
    if reads:
        exc_t = {decode_stamp(m): t for t, m in exc_box}
        state_t = {decode_stamp(m): t for t, m in state_box}
        common_stamps = sorted(set(exc_t) & set(state_t))
        latency = np.array([state_t[s] - exc_t[s] for s in common_stamps])
        jitter = np.abs(np.diff([t for t, _ in exc_box]) - 1.0 / rate)
        out.update({"latency_p50_ms": 1e3 * np.percentile(latency, 50),
                    "latency_p99_ms": 1e3 * np.percentile(latency, 99),
                    "latency_max_ms": 1e3 * latency.max(),
                    "jitter_p99_ms": 1e3 * np.percentile(jitter, 99),
                    "lost": expected - len(state_t)})
    return out


def print_floors(args: argparse.Namespace, rate: float, factor: float, fifo: int) -> None:
    """The floors (--floor, --floor-spin) of a real-time case, a line each."""
    floors = [] if factor != 1.0 or not (args.floor or args.floor_only) else (
        [False, True] if args.floor_spin else [False])
    for spin in floors:  # a spinning floor under the normal scheduler only
        f = floor(rate, args.seconds, args.floor_work_ms * 1e-3, 0 if spin else fifo, spin)
        print(f"{'':>6}    floor ({'spinning, ' if spin else ''}the pacer alone, no ROS, "
              f"{args.floor_work_ms:g} ms of work a sample"
              f"{', fifo ' + str(fifo) if fifo and not spin else ''}): due to done p50 "
              f"{f['p50']:.3f} / p99 {f['p99']:.3f} / max {f['max']:.1f} ms, {f['late']} "
              f"later than 1 ms; wake-up p99 {f['woke_p99']:.3f} ms; other processes "
              f"{100 * f['others']:.0f} %, steal {100 * f['steal']:.1f} % of a core"
              + (f"; {f['warning']}" if f["warning"] else ""), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0,
                        help="streamed seconds of simulated time per case")
    parser.add_argument("--executors", nargs="+", default=list(EXECUTORS),
                        choices=EXECUTORS, help="executors compared (default: all)")
    parser.add_argument("--depths", nargs="+", type=int, default=[200],
                        help="monitor subscription depths compared (default: 200)")
    parser.add_argument("--cases", nargs="+", default=["200x1", "1000x1", "200x20", "200x50"],
                        help="RATExFACTOR cases (default: 200x1 1000x1 200x20 200x50)")
    parser.add_argument("--links", nargs="+", default=["1", "auto"],
                        help="the links compared, as run --link-batch K sets them (auto: as "
                        "run does by default; in real time the monitor batched, the "
                        "simulator one sample a message; off real time batches of 10); "
                        "default: 1 auto")
    parser.add_argument("--no-record", action="store_true", help="the monitor does not "
                        "record")
    parser.add_argument("--no-probe", action="store_true", help="in real time nothing in "
                        "another process reads the per-sample topics (the latency is then "
                        "the simulator's stamp-to-state alone; lost samples from the "
                        "simulator's and the monitor's counts)")
    parser.add_argument("--fifo", nargs="+", type=int, default=[0], metavar="P",
                        help="SCHED_FIFO priorities of the pacer and the stepping compared "
                        "(default: 0, off; e.g. 0 10)")
    parser.add_argument("--processes", nargs="+", type=int, default=[3], choices=[1, 2, 3],
                        help="the nodes as 3 processes (run's default), 2 (the excitation "
                        "and the simulator in one, run --processes 2) and/or 1 process "
                        "(run --one-process); default: 3")
    parser.add_argument("--input-thread", nargs="+", default=["auto"],
                        choices=["auto", "true", "false"], help="the simulator's "
                        "input_thread parameter compared (auto: the node's default, the "
                        "default; true: one-sample input on a thread of its own; false: "
                        "through the executor; batches always go through the executor)")
    parser.add_argument("--baseline", metavar="DIR", help="also run every case with the "
                        "nodes of this source tree (e.g. a checkout of an older commit: "
                        "git worktree add /tmp/old <commit>), on each of the --links and "
                        "--processes")
    parser.add_argument("--busy-wait", nargs="+", default=["off"], choices=["off", "on"],
                        help="the excitation node's busy_wait compared in real time (on: "
                        "its pacer reads the clock instead of sleeping; default: off)")
    parser.add_argument("--floor", action="store_true", help="after each real-time case "
                        "the pacer alone, without ROS, with --floor-work-ms of busy work a "
                        "sample (this machine's floor for the stamp-to-state latency)")
    parser.add_argument("--floor-work-ms", type=float, default=0.45, help="work per sample "
                        "of the floor [ms] (default 0.45: the pipeline's median wake-up to "
                        "state at 1 kHz)")
    parser.add_argument("--floor-only", action="store_true", help="the floors of the "
                        "real-time cases alone, without running the pipeline")
    parser.add_argument("--floor-spin", action="store_true", help="with --floor, also the "
                        "floor of a pacer that waits by reading the clock instead of "
                        "sleeping (a whole core busy; the normal scheduler)")
    parser.add_argument("--duty-steal", action="store_true", help="only measure the "
                        "steal under loads that sleep and wake and loads that never sleep "
                        "(no pipeline)")
    if len(sys.argv) == 3 and sys.argv[1] == "--floor-child":
        print(json.dumps(floor_child(*json.loads(sys.argv[2]))))
        return
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")
    if args.duty_steal:
        duty_steal()
        return
    cases = [tuple(float(v) for v in c.split("x")) for c in args.cases]
    with tempfile.TemporaryDirectory() as tmp:
        for rate, factor in cases:
            links = [None if k == "auto" else int(k) for k in args.links]
            variants = [(e, d, k, None, f, n, t, w) for e in args.executors
                        for d in args.depths for k in links for f in args.fifo
                        for n in args.processes
                        for t in [{"auto": None, "true": True, "false": False}[v]
                                  for v in args.input_thread]
                        for w in [v == "on" for v in args.busy_wait]]
            if args.baseline:  # the older nodes on the same links and process layouts
                variants += [(EXECUTORS[0], args.depths[0], k, args.baseline, 0, n, None, False)
                             for k in links for n in args.processes]
            for executor, depth, batch, code, fifo, n, thread, wait in variants:
                if args.floor_only:  # the machine alone, no pipeline
                    print(f"{rate:6.0f} Hz{' fifo ' + str(fifo) if fifo else ''}:", flush=True)
                    print_floors(args, rate, factor, fifo)
                    continue
                # side by side, case by case
                r = run(rate, args.seconds * (factor if factor > 1 else 1.0), Path(tmp),
                        executor, factor, depth, batch, not args.no_record, code, fifo,
                        {1: True, 2: "two", 3: False}[n], thread, not args.no_probe,
                        wait and factor == 1.0)
                cpu = ", ".join(f"{k} {100 * v:.0f} %" for k, v in r["cpu"].items())
                head = (f"{rate:6.0f} Hz x{factor:g} {executor:<7} depth {depth:<5} link "
                        f"{batch or 'auto':<4}{' fifo ' + str(fifo) if fifo else ''}"
                        f"{' one process' if n == 1 else ' two processes' if n == 2 else ''}"
                        f"{'' if thread is None else ' input_thread ' + str(thread)}"
                        f"{' busy wait' if wait and factor == 1.0 else ''}"
                        f"{' baseline ' + code if code else ''}:")
                counts = (f"simulator filled {r['simulator_filled']} of {r['expected']}; "
                          f"monitor received {r['monitor_received']}, missed "
                          f"{r['monitor_missing']}, recorded states {r['recorded_states']}; "
                          f"drain {r['drain_s']:.1f} s; overruns {r['overruns']}; "
                          f"real-time factor reached {r['achieved_factor']:.1f}; CPU {cpu}; "
                          f"other processes {100 * r['others']:.0f} %, steal "
                          f"{100 * r['steal']:.1f} % of a core")
                if factor == 1.0 and args.no_probe:
                    print(f"{head} no probe; in the simulator, sample time to state "
                          f"published: p50 {r['stream_p50_ms']:.3f} ms, p99 "
                          f"{r['stream_p99_ms']:.3f} ms; {counts}", flush=True)
                elif factor == 1.0:
                    print(f"{head} probe latency p50 {r['latency_p50_ms']:.3f} / p99 "
                          f"{r['latency_p99_ms']:.3f} / max {r['latency_max_ms']:.1f} ms; "
                          f"jitter p99 {r['jitter_p99_ms']:.3f} ms; probe lost {r['lost']}; "
                          f"in the simulator, sample time to state published: p50 "
                          f"{r['stream_p50_ms']:.3f} ms, p99 {r['stream_p99_ms']:.3f} ms; "
                          f"{counts}", flush=True)
                else:
                    print(f"{head} {counts}", flush=True)
                print_floors(args, rate, factor, fifo)


if __name__ == "__main__":
    main()
