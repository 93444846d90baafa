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
The end-of-run summaries the nodes write (``summary_file``) and the runner reads.

One TypedDict per node, shared by the writer and the reader, so a key is spelled in
one place.  Units are in the key names (``_ms``, ``_hz``, ``_s``, ``_m_s2``); RMS values
are SI per DOF (m, rad).
"""

from __future__ import annotations

from typing import TypedDict

from building_vibration.oma import Identification

__all__ = ["ExcitationSummary", "SimulatorSummary", "ResponseSummary",
           "RecordingSummary", "MonitorSummary", "RunSummaries"]


class ExcitationSummary(TypedDict):
    """What the excitation node streamed."""

    node: str
    samples_published: int
    simulated_s: float
    rate_hz: float
    real_time_factor: float
    overruns: int
    max_lateness_ms: float
    finished: bool


class SimulatorSummary(TypedDict):
    """What the simulator integrated, and how fast."""

    node: str
    stream_latency_p50_ms: float
    stream_latency_p99_ms: float
    steps: int
    accepted: int
    gap_samples_filled: int
    gaps: int
    rejected: int
    rejected_by_reason: dict[str, int]
    stream_restarts: int  # stamp jumps beyond max_gap: restarts, nothing filled
    diverged: int  # steps whose state was not finite (reset, not published)
    step_latency_p50_ms: float
    step_latency_p99_ms: float
    final_state: list[float]


class ResponseSummary(TypedDict):
    """The monitor's statistics of the response (building_vibration.monitor)."""

    samples_received: int
    samples_missing: int
    repeated: int
    segments: int
    bin_hz: float
    rms: dict[str, float]
    rms_exact: dict[str, float]
    fidelity: dict[str, float | None]  # None: nothing to compare yet
    identified_hz: dict[str, list[float]]   # the PSD peaks of each DOF
    identification: Identification | None  # None: the monitor identifies nothing
    imu_peak_y_m_s2: dict[str, float]
    excitation_received: int
    input_rms: dict[str, float]


class RecordingSummary(TypedDict):
    """The monitor's recording: where, how many messages, what went wrong."""

    path: str | None
    error: str | None
    messages: int
    not_recorded: int
    topics: dict[str, int]


class _Recording(TypedDict, total=False):
    recording: RecordingSummary  # absent when the monitor did not record


class MonitorSummary(ResponseSummary, _Recording):
    """The monitor node's summary: the response statistics and the recording."""

    node: str
    messages_undecodable: int
    #: batches the in-process link's full queues dropped (the one-process pipeline)
    batches_dropped: int


class RunSummaries(TypedDict, total=False):
    """The summaries of one run, by node (a node that wrote none is absent or None)."""

    excitation: ExcitationSummary | None
    simulator: SimulatorSummary | None
    monitor: MonitorSummary | None
