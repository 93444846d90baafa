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
The ROS parameters of the nodes: name, default, meaning with units, allowed range.

Plain data (no ROS import), one table per node, the only home of the nodes' parameter
defaults: ``nodes.common.declare_all`` declares a table on a node and checks every
value (an integer is accepted for a double).  A parameter whose default is a type
(``float``, ``bool``) takes its default from the configuration key ``config_key``, so
one building YAML sets the scenario for all nodes.  README's parameter lists follow
these tables.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from building_vibration.excitation import SEED_MAX
from building_vibration.link import EXECUTORS, MAX_BATCH
from building_vibration.recorder import RecorderSettings
from building_vibration.topics import TOPICS

__all__ = ["Parameter", "BUILDING", "SIMULATOR", "EXCITATION", "MONITOR", "RECORDING",
           "REPLAY", "TABLES", "EXECUTORS"]


@dataclass(frozen=True)
class Parameter:
    """One ROS parameter of a node."""

    name: str
    default: Any  # a value, or a type whose value comes from ``config_key``
    description: str  # meaning, with the unit in brackets
    low: float | None = None
    high: float | None = None
    read_only: bool = True
    config_key: str | None = None  # "section.key" of the configuration giving the default


#: every node: the building YAML and its overrides (loaded once, nodes.common)
BUILDING = (
    Parameter("building_config", "", "building YAML file (the same file as the CLI's "
              "--config); empty: the reference building shipped with the package"),
    Parameter("overrides", [""], "section.key=value overrides of the building YAML, as the "
              "CLI's --set (e.g. ['building.c=200'])"),
)

_SUMMARY = Parameter("summary_file", "", "write a JSON summary here at the end (used by "
                     "the runner)")
_DIAGNOSTICS = Parameter("diagnostics_period", 1.0, "period of /diagnostics [s]", 0.05, 60.0)
_EXECUTOR = Parameter("executor", EXECUTORS[0], "the executor that runs the node: single "
                      "(rclpy's SingleThreadedExecutor; survives a failed message "
                      "conversion) or events (rclpy.experimental.EventsExecutor: less CPU "
                      "per message, see the README's latency figures; not the monitor's, "
                      "whose raw subscriptions it cannot take in rclpy 7.1.6)")
_FIFO = Parameter("fifo_priority", 0, "SCHED_FIFO priority of the node's pacing or "
                  "stepping thread (1-99; 0: the normal scheduler); where the OS does not "
                  "permit it, a warning and the normal scheduler", 0, 99)
_WAIT_TIMEOUT = Parameter("wait_timeout", 30.0, "longest wait for subscribers [s]", 0.0,
                          3600.0)

SIMULATOR = (
    Parameter("rate", float, "sample rate of the excitation stream [Hz]", 1.0, 5000.0,
              config_key="excitation.rate"),
    Parameter("free_vibration", False, "integrate free vibration from initial_state at "
              "rate, without excitation"),
    Parameter("initial_state", [0.0] * 12, "initial [z1, y1, phi1, z2, y2, phi2, and their "
              "velocities] [m, rad, m/s, rad/s]"),
    Parameter("duration", 0.0, "free vibration length [s]; 0: until stopped", 0.0, 1e9),
    Parameter("max_gap", 1.0, "longest gap in the excitation stamps filled by interpolation "
              "[s]; a larger jump restarts the stream (counted, reported)", 0.0, 60.0),
    Parameter("input_batches", False, "read the excitation from the internal topic "
              "excitation/batch (several samples per message, the runner's choice faster "
              "than real time; docs/realtime.md) instead of excitation, and answer on "
              "state/batch"),
    Parameter("output_batch", 0, "also publish state/batch for a monitor with "
              "input_batches while reading excitation one sample a message: at most this "
              "many steps a message, sent when full or 50 ms after its first step came "
              "(1 s after the last step at the stream's end; 0: off; the runner's choice in "
              "real time)", 0, MAX_BATCH),
    Parameter("input_thread", True, "take the one-sample input stream on a thread of its "
              "own from a persistent wait set instead of through the executor (whose wait "
              "over every entity of the node costs most of the simulator's CPU; "
              "docs/realtime.md); false: through the executor.  With input_batches the "
              "executor always reads the batches (its drain loop takes a burst at once)"),
    _SUMMARY, _DIAGNOSTICS, _EXECUTOR, _FIFO,
)

EXCITATION = (
    Parameter("rate", float, "sample rate of the stream [Hz]", 1.0, 5000.0,
              config_key="excitation.rate"),
    Parameter("real_time_factor", 1.0, "simulated seconds per wall-clock second; not 1: "
              "publish /clock, run the others with use_sim_time", 0.01, 1000.0),
    Parameter("seed", 0, "seed of the random generator [-]", 0, SEED_MAX),
    Parameter("duration", 0.0, "simulated time to stream [s]; 0: until stopped", 0.0, 1e9),
    Parameter("input_csv", "", "replay this input CSV (columns t,Uz,dUz,Uy,dUy,W,Mw, SI) "
              "instead of the stochastic model"),
    Parameter("wind", bool, "stream the wind force and moment", config_key="excitation.wind"),
    Parameter("earthquake", bool, "earthquake ground motion on (live: true starts the "
              "shaking now)", read_only=False, config_key="excitation.earthquake"),
    Parameter("wait_for_subscribers", 1, "wait until this many subscribers of excitation "
              "are matched before streaming", 0, 100),
    _WAIT_TIMEOUT,
    Parameter("batch", 1, "samples per message on the internal topic excitation/batch, "
              "read by a simulator or a monitor with input_batches (1: not published; 0: "
              "automatic, 10 to 200 samples: in real time those of 50 ms, off it those of "
              "10 ms of wall time at rate x real_time_factor); excitation and wind/load stay one "
              "message per sample, paced one by one in real time and a batch at a time "
              "otherwise", 0, MAX_BATCH),
    Parameter("prefetch", 10.0, "wind generated ahead, in wall time [s] (covers the wind "
              "generators' block bursts at any real_time_factor; at most 600 s of "
              "simulated wind)", 1.0, 600.0),
    _SUMMARY, _DIAGNOSTICS, _EXECUTOR, _FIFO,
    Parameter("busy_wait", False, "in real time wait for each sample by reading the clock "
              "instead of sleeping: a whole core busy, for a virtual machine whose host is "
              "slow to wake an idle processor (docs/realtime.md); not under SCHED_FIFO "
              "(fifo_priority), where the pacer sleeps and says so"),
    Parameter("mean_wind_speed", float, "mean wind speed U(H) at the top [m/s] (live: "
              "cross-faded in after the prefetch horizon)", 0.1, 100.0, read_only=False,
              config_key="wind.mean_speed"),
)

MONITOR = (
    Parameter("rate", float, "sample rate of the state stream [Hz]", 1.0, 5000.0,
              config_key="excitation.rate"),
    Parameter("wind", bool, "the excitation includes wind (for the exact PSD)",
              config_key="excitation.wind"),
    Parameter("earthquake", bool, "the excitation includes the stationary earthquake (for "
              "the exact PSD)", config_key="excitation.earthquake"),
    Parameter("segment_length", 1024, "Welch segment length [samples]", 16, 2 ** 22),
    Parameter("overlap", 0.5, "Welch segment overlap [fraction]", 0.0, 0.95),
    Parameter("window", "hann", "Welch window (a scipy.signal window name)"),
    Parameter("averaging", "cumulative", "cumulative or exponential (forgetting) averaging "
              "of the segments"),
    Parameter("forgetting", 0.98, "weight kept by the old average per segment (exponential "
              "averaging) [-]", 0.5, 0.9999),
    Parameter("publish_period", 2.0, "period of the outputs [s] (node clock: simulated "
              "time with use_sim_time)", 0.05, 3600.0),
    Parameter("peak_count", 3, "identified peak frequencies per channel", 1, 20),
    Parameter("identification_period", 30.0, "period of the live modal identification "
              "(SSI-cov on the two IMUs, published on modes/identified) [s] (node clock; "
              "0: off, and the IMUs are not subscribed unless recorded)", 0.0, 86400.0),
    Parameter("input_batches", False, "read the internal batched topics excitation/batch "
              "and state/batch instead of excitation, state and the IMUs (the runner's "
              "choice faster than real time; the per-sample topics are recorded as rebuilt "
              "from the batches; docs/realtime.md)"),
    Parameter("subscription_depth", 200, "queue depth of the monitor's stream "
              "subscriptions [messages] (excitation at least 2000): a burst longer than "
              "this is lost, counted as missing samples", 10, 100_000),
    _SUMMARY,
)

_RECORDER = RecorderSettings()
#: the monitor's recording (defaults: building_vibration.recorder.RecorderSettings)
RECORDING = (
    Parameter("record", True, "record the run to a rosbag2 MCAP directory"),
    Parameter("record_directory", _RECORDER.directory, "parent directory of the run "
              "directories"),
    Parameter("record_name", _RECORDER.name, "run directory name ('': "
              "building_vibration_<date>-<time>)"),
    Parameter("record_topics", list(_RECORDER.topics), "topics to record (default: all but "
              f"wind/load; allowed: {', '.join(TOPICS)})"),
    Parameter("record_compression", _RECORDER.compression, "chunk compression: zstd, lz4 or "
              "none"),
    Parameter("record_chunk_size", _RECORDER.chunk_size, "largest chunk [bytes]", 1024,
              1 << 30),
    Parameter("record_flush_interval", _RECORDER.flush_interval, "longest time between "
              "flushes to disk [s]: what a kill may lose", 0.01, 3600.0),
    Parameter("record_split_size_mb", _RECORDER.split_size / 1e6, "new file after this many "
              "MB [MB] (0: never)", 0.0, 1e6),
    Parameter("record_split_duration", _RECORDER.split_duration, "new file after this many "
              "seconds [s] (0: never)", 0.0, 1e7),
)

REPLAY = (
    Parameter("file", "", "MCAP file or run directory to play"),
    Parameter("rate", 1.0, "playback speed factor [-]", 0.01, 1000.0),
    Parameter("loop", False, "play again from the start"),
    Parameter("topics", [""], "topics to play (absolute names; empty: all)"),
    Parameter("remap", [""], "FROM:=TO remappings of recorded topics"),
    Parameter("clock", 0.0, "publish /clock from the log time at this rate [Hz] (0: not)",
              0.0, 10000.0),
    Parameter("wait_for_subscribers", 0, "wait until this many subscriptions are matched "
              "(over all topics) before playing", 0, 1000),
    _WAIT_TIMEOUT,
    Parameter("summary_file", "", "write a JSON summary here at the end"),
)

#: node name -> its parameters (the building parameters apart from replay's)
TABLES = {"simulator": BUILDING + SIMULATOR, "excitation": BUILDING + EXCITATION,
          "monitor": BUILDING + MONITOR + RECORDING, "replay": REPLAY}
