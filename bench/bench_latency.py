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
reports, for 200 Hz and 1 kHz in real time:

- excitation-to-state latency p50 / p99: arrival of a sample's state minus arrival of
  the same sample's excitation, both in the probe (so it is the simulator's receive,
  step and publish time plus one DDS hop), and, measured inside the simulator, from the
  sample's time stamp (its scheduled publication) to its state being published;
- period jitter p99: |interval between excitation arrivals - 1/rate|;
- lost samples (state stamps missing) and the excitation node's overruns;
- CPU per node: user + system time over the run / wall time, from /proc/<pid>/stat.

    python bench/bench_latency.py [--seconds 30]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from sensor_msgs.msg import JointState

from building_vibration.nodes.common import stamp_ns
from building_vibration.nodes.testing import NodeProcess, Probe
from building_vibration.nodes.testing import wait_until as wait_for

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def run(rate: float, seconds: float, tmp: Path) -> dict:
    probe = Probe("latency_probe")
    exc_box = probe.collect(JointState, "excitation")
    state_box = probe.collect(JointState, "state")
    common = [("rate", rate)]
    sim = NodeProcess("simulator", common + [("summary_file", tmp / f"sim{rate:g}.json")], tmp)
    mon = NodeProcess("monitor", common, tmp)
    probe.wait_for_publisher("state")
    exc = NodeProcess("excitation", common + [("duration", seconds), ("wait_for_subscribers", 3),
                                              ("summary_file", tmp / f"exc{rate:g}.json")], tmp)
    wait_for(lambda: len(exc_box) > 0, 60)
    start = time.monotonic()
    cpu0 = {n.name: cpu_seconds(n.proc.pid) for n in (exc, sim, mon)}
    wait_for(lambda: (tmp / f"exc{rate:g}.json").exists(), seconds + 60)
    wall = time.monotonic() - start
    cpu = {n.name: (cpu_seconds(n.proc.pid) - cpu0[n.name]) / wall for n in (exc, sim, mon)}
    time.sleep(0.5)
    for n in (exc, sim, mon):
        n.stop()
    summary = json.loads((tmp / f"exc{rate:g}.json").read_text())
    sim_summary = json.loads((tmp / f"sim{rate:g}.json").read_text())
    probe.close()
    exc_t = {stamp_ns(m): t for t, m in exc_box}
    state_t = {stamp_ns(m): t for t, m in state_box}
    common_stamps = sorted(set(exc_t) & set(state_t))
    latency = np.array([state_t[s] - exc_t[s] for s in common_stamps])
    arrivals = np.array([t for t, _ in exc_box])
    jitter = np.abs(np.diff(arrivals) - 1.0 / rate)
    expected = int(round(seconds * rate))
    return {"rate": rate, "latency_p50_ms": 1e3 * np.percentile(latency, 50),
            "latency_p99_ms": 1e3 * np.percentile(latency, 99),
            "jitter_p99_ms": 1e3 * np.percentile(jitter, 99),
            "states_received": len(state_box), "expected": expected,
            "lost": expected - len(state_t), "overruns": summary["overruns"], "cpu": cpu,
            "stream_p50_ms": sim_summary["stream_latency_p50_ms"],
            "stream_p99_ms": sim_summary["stream_latency_p99_ms"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="streamed seconds per rate")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")
    with tempfile.TemporaryDirectory() as tmp:
        for rate in (200.0, 1000.0):
            r = run(rate, args.seconds, Path(tmp))
            cpu = ", ".join(f"{k} {100 * v:.0f} %" for k, v in r["cpu"].items())
            print(f"{rate:6.0f} Hz: latency p50 {r['latency_p50_ms']:.3f} ms, p99 "
                  f"{r['latency_p99_ms']:.3f} ms; period jitter p99 {r['jitter_p99_ms']:.3f} "
                  f"ms; lost {r['lost']} of {r['expected']}; overruns {r['overruns']}; "
                  f"CPU {cpu}")
            print(f"{'':9}in the simulator, sample time to state published: p50 "
                  f"{r['stream_p50_ms']:.3f} ms, p99 {r['stream_p99_ms']:.3f} ms")


if __name__ == "__main__":
    main()
