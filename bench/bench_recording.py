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
Recording benchmarks (run by hand; not part of the test suite).

1. Recorder throughput without ROS: :class:`building_vibration.bag.BagWriter` writing
   the payload mix of a live run (excitation, state, two IMUs: 172, 244, 332, 332 bytes)
   with zstd, lz4 and no compression, flushing every second: messages/s and MB/s of
   payload, file size.
2. Offline MCAP end to end: ``building-vibration excite`` then ``simulate --output
   run.mcap`` for 1 h at 200 Hz (2.88 million messages of excitation, state and IMUs)
   - wall time of each command (imports included) and the file sizes - beside today's
   CSV path (``simulate --output run.csv``) in the same run.
3. Live recording: ``building-vibration run`` at 200 Hz and 1 kHz in real time with
   every default topic recorded: messages recorded per topic against samples published.

    python bench/bench_recording.py [--live-seconds 20] [--skip-live]
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from building_vibration import cdr  # noqa: E402
from building_vibration.bag import BagWriter, scan_bag  # noqa: E402
from building_vibration.topics import EXCITATION_CHANNELS, STATE_NAMES, TOPICS  # noqa: E402


def recorder_throughput(tmp: Path, samples: int = 100_000) -> None:
    rng = np.random.default_rng(1)
    stamps = np.arange(samples) * 5_000_000
    streams = [
        ("/excitation", cdr.JointStateBatch(EXCITATION_CHANNELS, (8, 0, 0)).encode(
            stamps, rng.normal(size=(samples, 8)))),
        ("/state", cdr.JointStateBatch(STATE_NAMES, (6, 6, 6)).encode(
            stamps, *rng.normal(size=(3, samples, 6)))),
        ("/roof/imu", cdr.ImuBatch("building_roof").encode(
            stamps, rng.normal(size=(samples, 4)), *rng.normal(size=(2, samples, 3)))),
        ("/foundation/imu", cdr.ImuBatch("building_foundation").encode(
            stamps, rng.normal(size=(samples, 4)), *rng.normal(size=(2, samples, 3)))),
    ]
    payload = sum(len(p) for _, ps in streams for p in ps)
    print(f"1. recorder throughput: {4 * samples} messages, {payload / 1e6:.1f} MB payload "
          f"(random doubles: the worst case for compression)")
    for compression in ("zstd", "lz4", "none"):
        writer = BagWriter(tmp / f"rec_{compression}", compression=compression)
        for topic, _ in streams:
            writer.add_topic(topic, TOPICS[topic.lstrip("/")].type,
                             [TOPICS[topic.lstrip("/")].qos])
        t0 = time.perf_counter()
        for k in range(samples):
            t = 1_700_000_000_000_000_000 + int(stamps[k])
            for topic, payloads in streams:
                writer.write(topic, payloads[k], t, t)
        writer.close()
        wall = time.perf_counter() - t0
        size = sum(p.stat().st_size for p in writer.paths)
        print(f"   {compression:<5} {4 * samples / wall:10,.0f} messages/s "
              f"{payload / wall / 1e6:7.1f} MB/s payload, file {size / 1e6:6.1f} MB")


def timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode:
        raise SystemExit(proc.stderr)
    return time.perf_counter() - t0


def offline(tmp: Path) -> None:
    cli = [sys.executable, "-m", "building_vibration"]
    print("2. offline, 1 h at 200 Hz (720,001 samples), wall time with imports:")
    t_exc = timed(cli + ["excite", "--duration", "3600", "--output", str(tmp / "exc.mcap")])
    t_csv_exc = timed(cli + ["excite", "--duration", "3600", "--output", str(tmp / "exc.csv")])
    t_mcap = timed(cli + ["simulate", "--input", str(tmp / "exc.mcap"), "--output",
                          str(tmp / "run.mcap")])
    t_csv = timed(cli + ["simulate", "--input", str(tmp / "exc.csv"), "--output",
                         str(tmp / "run.csv")])
    counts = {t: i.message_count for t, i in scan_bag(tmp / "run.mcap").topics.items()}
    mb = {p: (tmp / p).stat().st_size / 1e6 for p in ("exc.mcap", "exc.csv", "run.mcap",
                                                      "run.csv")}
    print(f"   excite -> exc.mcap   {t_exc:6.2f} s  {mb['exc.mcap']:7.1f} MB")
    print(f"   excite -> exc.csv    {t_csv_exc:6.2f} s  {mb['exc.csv']:7.1f} MB")
    print(f"   simulate exc.mcap -> run.mcap {t_mcap:6.2f} s  {mb['run.mcap']:7.1f} MB, "
          f"{sum(counts.values()):,} messages {counts}")
    print(f"   simulate exc.csv -> run.csv   {t_csv:6.2f} s  {mb['run.csv']:7.1f} MB "
          f"(today's CSV path, same run)")


def live(tmp: Path, seconds: float) -> None:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", str(90 + os.getpid() % 9))
    print(f"3. live recording, {seconds:g} s real time, every default topic:")
    for rate in (200, 1000):
        out = tmp / f"live_{rate}"
        proc = subprocess.run([sys.executable, "-m", "building_vibration", "run", "--duration",
                               str(seconds), "--rate", str(rate), "--record-dir", str(out),
                               "--no-report"], env=env, capture_output=True, text=True)
        if proc.returncode:
            print(proc.stdout, proc.stderr)
            continue
        (run_dir,) = out.iterdir()
        counts = {t: i.message_count for t, i in scan_bag(run_dir).topics.items()}
        published = int(seconds * rate)
        short = {t: published - c for t, c in counts.items()
                 if t in ("/excitation", "/state", "/roof/imu", "/foundation/imu")}
        print(f"   {rate:>5} Hz: published {published} samples; missing in the file per "
              f"topic {short}; other topics "
              f"{({t: c for t, c in counts.items() if t not in short})}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--live-seconds", type=float, default=20.0)
    parser.add_argument("--skip-live", action="store_true")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        recorder_throughput(tmp)
        offline(tmp)
        if not args.skip_live:
            live(tmp, args.live_seconds)


if __name__ == "__main__":
    main()
