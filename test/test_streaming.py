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

"""The live excitation stream without ROS: what the excitation node publishes, paced."""

import threading
import time
from dataclasses import replace

import numpy as np
import pytest

from building_vibration.config import load_config
from building_vibration.excitation import Excitation, build_scenario
from building_vibration.parameters import resolve
from building_vibration.streaming import Pacer, SampleSource


def scenario(*overrides):
    config = load_config(None, ["wind.heights=4", "wind.spectrum_kernel_duration=60",
                                "wind.coherence_kernel_duration=20", *overrides])
    return build_scenario(config, resolve(config))


def collect(source, pacer, total, stop=None):
    out, times = [], []

    def emit(k, row):
        times.append(time.monotonic())
        out.append((k, row.copy()))

    done = pacer.run(source, emit, stop or threading.Event(), total)
    return done, out, np.array(times)


def test_the_stream_equals_the_excitation_whatever_the_producer_does():
    sc = scenario("excitation.earthquake=true")
    reference = Excitation(replace(sc, rate=50.0), np.random.default_rng(3))
    expected = reference.next_block(400)
    expected_acc = reference.last_ground_acceleration
    source = SampleSource(50.0, Excitation(replace(sc, rate=50.0), np.random.default_rng(3)),
                          prefetch=2.0)
    source.start()
    try:
        assert source.channels[6:] == ["ddUz", "ddUy"]
        done, out, _ = collect(source, Pacer(0.0, chunk=7), 400)
    finally:
        source.stop()
    assert done and [k for k, _ in out] == list(range(400))
    rows = np.array([r for _, r in out])
    # the same samples as one big block (to rounding: the blocks are cut differently)
    for got, want in ((rows[:, :6], expected), (rows[:, 6:], expected_acc)):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_the_pacer_hands_each_sample_over_on_time_and_a_replay_ends_the_stream():
    u = np.arange(60.0).reshape(10, 6)
    source = SampleSource(200.0, replay=u)
    assert source.channels == ["Uz", "dUz", "Uy", "dUy", "W", "Mw"] and source.ready
    pacer = Pacer(0.02, chunk=3)
    done, out, times = collect(source, pacer, None)
    assert done and pacer.published == 10
    np.testing.assert_array_equal(np.array([r for _, r in out]), u)
    lateness = times - (times[0] + 0.02 * np.arange(10))
    assert np.all(lateness > -1e-3) and np.all(lateness < 0.015), lateness
    assert pacer.overruns == 0


def test_the_pacer_keeps_the_schedule_its_stamps_start_from():
    # The stamps of a stream are origin + k dt: the pacer must hand sample k over at
    # the same instant plus k dt, not from whenever run() began (they were 0.3 ms apart
    # in the excitation node at 1 kHz, which every state's latency then carried).
    wall_ns, mono = Pacer.origin()
    assert abs((time.time_ns() - wall_ns) * 1e-9 - (time.monotonic() - mono)) < 1e-3
    start = mono + 0.05  # a schedule that begins after run() is called
    source = SampleSource(200.0, replay=np.zeros((8, 6)))
    pacer, times = Pacer(0.01, chunk=4), []
    done = pacer.run(source, lambda k, row: times.append(time.monotonic()),
                     threading.Event(), None, start=start)
    lateness = np.array(times) - (start + 0.01 * np.arange(8))
    assert done and len(times) == 8
    assert np.all(lateness > -1e-6) and np.all(lateness < 0.015), lateness


def test_fine_timer_slack_is_set_for_the_calling_thread_only():
    import ctypes
    import sys

    from building_vibration.streaming import TIMER_SLACK_NS, fine_timer_slack
    if not sys.platform.startswith("linux"):
        assert fine_timer_slack() is False
        return
    libc = ctypes.CDLL(None)
    before, seen = libc.prctl(30, 0, 0, 0, 0), {}  # PR_GET_TIMERSLACK

    def thread():
        seen["done"] = fine_timer_slack()
        seen["slack"] = libc.prctl(30, 0, 0, 0, 0)

    worker = threading.Thread(target=thread)
    worker.start()
    worker.join()
    assert seen == {"done": True, "slack": TIMER_SLACK_NS}
    assert libc.prctl(30, 0, 0, 0, 0) == before  # this thread's is untouched


def test_a_stop_ends_the_stream_early_and_says_so():
    source = SampleSource(100.0, replay=np.zeros((1000, 6)))
    stop = threading.Event()
    pacer = Pacer(0.01, chunk=5)
    threading.Timer(0.1, stop.set).start()
    done, out, _ = collect(source, pacer, None, stop)
    assert not done and 3 <= len(out) < 100


def test_a_live_earthquake_request_acts_at_the_next_block():
    sc = scenario("excitation.earthquake=true")
    source = SampleSource(50.0, Excitation(replace(sc, rate=50.0), np.random.default_rng(8),
                                           earthquake_active=False), prefetch=1.0)
    source.start()
    try:
        quiet = source.block(100)
        source.request_earthquake(True)
        shaking = source.block(200)
    finally:
        source.stop()
    assert np.all(quiet[:, :4] == 0.0) and np.all(quiet[:, 6:] == 0.0)
    assert np.std(shaking[:, 6]) > 0 and np.std(shaking[:, 7]) > 0
    with pytest.raises(ValueError, match="exactly one"):
        SampleSource(50.0)


def test_the_live_simulation_steps_as_the_offline_one_and_reads_every_output(params, rng):
    from building_vibration.integrate import discretise, simulate
    from building_vibration.sensors import body_accelerations, sensor_readings
    from building_vibration.simulation import LatencyLog, LiveSimulation
    from building_vibration.structure import INPUT_NAMES, assemble, reaction_model
    from building_vibration.synchronise import Rejected
    rate, n = 100.0, 300
    u = rng.normal(size=(n, 6)) * np.array([1e-3, 1e-2, 1e-3, 1e-2, 1e6, 1e8])
    offline = simulate(discretise(assemble(params), 1.0 / rate), u)
    sim = LiveSimulation(params, rate, np.zeros(12))
    names = [*INPUT_NAMES, "ddUz", "ddUy"]
    outputs = []
    for k in range(n):
        if k == 100:
            continue  # a lost sample: filled by interpolation, as the node does
        outputs += sim.accept(k * 10_000_000, names, [*u[k], 0.0, 0.0])
    assert len(outputs) == n and sim.steps == n and sim.sync.filled == 1
    assert [o.stamp_ns for o in outputs] == [k * 10_000_000 for k in range(n)]
    y = np.array([o.y for o in outputs])
    scale = np.abs(offline).max(axis=0) + 1e-300
    np.testing.assert_allclose(y[:100] / scale, offline[:100] / scale, atol=1e-9)
    forces = reaction_model(params).forces
    for o in outputs[::37]:
        ku = o.stamp_ns // 10_000_000
        uk = u[ku] if ku != 100 else (u[99] + u[101]) / 2
        np.testing.assert_allclose(o.effort, forces(o.y[:6], o.y[6:12], uk), rtol=1e-12)
        for body, (linear, angular) in o.accel.items():
            want = body_accelerations(o.y[None, :], body)
            np.testing.assert_array_equal(linear, want[0][0])
            np.testing.assert_array_equal(angular, want[1][0])
        for name, reading in o.imu.items():
            for got, want in zip(reading, sensor_readings(o.y, params.c, name)):
                np.testing.assert_array_equal(got, want)
    with pytest.raises(Rejected, match="layout"):
        sim.accept(n * 10_000_000, ["W", "Mw"], [1.0, 2.0])
    assert sim.sync.reasons["layout"] == 1 and sim.steps == n
    sim.reset()
    np.testing.assert_array_equal(sim.state, np.zeros(12))
    log = LatencyLog(keep=4)
    for s in (0.001, 0.002, 0.003, 0.004, 0.005):
        log.add(s)
    assert log.max == 0.005 and log.count == 5
    # the whole run: all five, though only the newest are kept as values
    assert log.count_above(0.0025) == 3
    assert log.percentile_ms(50) == pytest.approx(3.0, abs=1e-3)
    # the recent values: the oldest half went when the fifth came
    assert log.percentile_ms(50, last=10) == pytest.approx(4.0)
    assert log.percentile_ms(50, last=2) == pytest.approx(4.5)
    assert log.count_above(0.0025, last=2) == 2
    assert np.isnan(LatencyLog().percentile_ms(50, empty=np.nan))


def test_the_latency_percentiles_cover_the_whole_run_to_a_microsecond():
    """An hour at 1 kHz in a log that keeps 1000 values: numpy's percentiles within 1 us."""
    from building_vibration.simulation import LatencyLog
    values = np.random.default_rng(3).lognormal(np.log(4e-4), 0.6, 360_000)
    values[::997] = 0.2  # beyond the histogram: they count, at the maximum
    values[5] = -1e-5  # a clock step backwards: the first bin
    log = LatencyLog(keep=1000)
    for v in values:
        log.add(float(v))
    for q in (1, 50, 90, 99, 99.9):
        assert abs(log.percentile_ms(q) - 1e3 * np.percentile(values, q)) < 1e-3, q
    assert log.percentile_ms(0) == pytest.approx(5e-4)  # the first bin's centre
    assert log.percentile_ms(100) == pytest.approx(200.0) and log.max == 0.2
    for limit in (5e-4, 1e-3, 0.15):
        got, want = log.count_above(limit), int((values > limit).sum())
        # the bin holding the limit is not counted: at most its own values short
        assert 0 <= want - got <= int(((values > limit) & (values < limit + 1e-6)).sum())
    recent = values[-1000:]
    assert log.percentile_ms(99, last=500) == pytest.approx(
        1e3 * np.percentile(recent[-500:], 99))


def test_a_far_jump_restarts_the_stream_at_once_and_absurd_inputs_are_refused(params):
    from building_vibration.simulation import INPUT_BOUNDS, LiveSimulation
    from building_vibration.structure import INPUT_NAMES
    from building_vibration.synchronise import Rejected
    sim = LiveSimulation(params, 100.0, np.zeros(12), max_gap=1.0)
    names, u = list(INPUT_NAMES), [0.0, 0.0, 0.0, 0.0, 1e5, 1e7]
    assert len(sim.accept(0, names, u)) == 1
    assert len(sim.accept(50 * 10_000_000, names, u)) == 50  # a 0.49 s gap is filled
    start = time.perf_counter()
    far = sim.accept(10 ** 7 * 10_000_000, names, u)  # 1e7 samples ahead: a restart
    assert time.perf_counter() - start < 0.5 and len(far) == 1
    assert sim.sync.restarts == 1 and sim.sync.filled == 49
    back = sim.accept(0, names, u)  # back to sim time from wall time: a restart too
    assert len(back) == 1 and sim.sync.restarts == 2
    with pytest.raises(Rejected, match="does not advance"):
        sim.accept(0, names, u)  # a repeat is still refused
    for k, bound in enumerate(INPUT_BOUNDS):
        bad = list(u)
        bad[k] = 1e308
        with pytest.raises(Rejected, match=f"{INPUT_NAMES[k]} = 1e\\+308 is beyond"):
            sim.accept(10 ** 9, names, bad)
    assert sim.sync.reasons["range"] == 6 and sim.steps == 53


def test_a_step_that_is_not_finite_is_never_returned(params, monkeypatch):
    from building_vibration.simulation import LiveSimulation
    from building_vibration.structure import INPUT_NAMES
    sim = LiveSimulation(params, 100.0, np.zeros(12))
    monkeypatch.setattr(sim.stepper, "step", lambda u: np.full(18, np.nan))
    assert sim.accept(0, list(INPUT_NAMES), [0.0] * 6) == []
    assert sim.diverged == 1 and np.all(sim.state == 0.0)


def test_an_input_watch_says_when_a_stream_went_silent():
    from building_vibration.streaming import InputWatch
    now = [100.0]
    watch = InputWatch("state", timeout=2.0, clock=lambda: now[0])
    assert watch.problem() is None
    now[0] = 103.0
    assert watch.problem() == "state: no message received in 3.0 s"
    watch.seen()
    now[0] = 104.5
    assert watch.problem() is None and watch.age() == 1.5
    now[0] = 106.25
    assert watch.problem() == "state: no message for 3.2 s (stale input)"


def test_a_monitor_without_samples_summarises_without_nan(params):
    import json

    from building_vibration.config import load_config
    from building_vibration.excitation import build_scenario
    from building_vibration.monitor import ResponseMonitor
    from building_vibration.oma import OperationalModalAnalysis
    from building_vibration.psd import RunningWelch
    from building_vibration.runner import format_summary, run_problems
    from building_vibration.structure import assemble
    config = load_config()
    model, scenario = assemble(params), build_scenario(config, params)
    monitor = ResponseMonitor(model, scenario, 200.0,
                              RunningWelch(200.0, 6, segment_length=1024), identification=
                              OperationalModalAnalysis.for_scenario(model, params.c,
                                                                    scenario, 200.0))
    summary = monitor.summary()
    text = json.dumps(summary, allow_nan=False)  # raises on NaN or infinity
    assert summary["samples_received"] == 0 and "mode 1:  0.2863 Hz, damping 0.0201  not " \
        "identified (record too short: 0 s so far)" in format_summary(
            {"monitor": {"node": "monitor", "messages_undecodable": 0, **summary}})
    assert all(v is None for v in summary["fidelity"].values()) and text
    assert run_problems({"excitation": None}) == ["nothing was streamed"]
    rng = np.random.default_rng(5)
    for k in range(5000):  # with samples, the summary is plain JSON too (no numpy types)
        monitor.add_state(k * 5_000_000, rng.normal(size=6) * 1e-3)
    summary = monitor.summary()
    assert summary["samples_received"] == 5000
    json.dumps(summary, allow_nan=False)
    assert all(type(m["identified"]) is bool for m in summary["identification"]["modes"])


def test_the_live_simulation_names_a_rate_mismatch(params):
    from building_vibration.simulation import LiveSimulation
    from building_vibration.structure import INPUT_NAMES
    sim = LiveSimulation(params, 200.0, np.zeros(12))
    right = LiveSimulation(params, 200.0, np.zeros(12))
    for k in range(100):
        sim.accept(k * 10_000_000, list(INPUT_NAMES), [0.0] * 6)  # 100 Hz stamps
        right.accept(k * 5_000_000, list(INPUT_NAMES), [0.0] * 6)  # 200 Hz stamps
    assert sim.stream_rate() == pytest.approx(100.0, rel=0.02)
    assert sim.rate_problem() == ("excitation arrives at 100 Hz but the simulator runs at "
                                  "200 Hz: give both the same rate")
    assert right.rate_problem() is None and right.stream_rate() == pytest.approx(200.0,
                                                                                 rel=0.02)


def test_the_run_summary_withholds_statistics_of_invented_input(params):
    from building_vibration.monitor import ResponseMonitor
    from building_vibration.psd import RunningWelch
    from building_vibration.runner import LOSS_LIMIT, format_summary, run_problems
    from building_vibration.structure import assemble
    monitor = ResponseMonitor(assemble(params), build_scenario(load_config(), params), 200.0,
                              RunningWelch(200.0, 6, segment_length=256))
    rng = np.random.default_rng(6)
    for k in range(2000):
        monitor.add_state(k * 5_000_000, rng.normal(size=6) * 1e-3)
    mon = {"node": "monitor", "messages_undecodable": 0, **monitor.summary()}
    sim = {"steps": 2000, "accepted": 1000, "gap_samples_filled": 1000, "gaps": 3,
           "rejected": 0, "stream_restarts": 0, "step_latency_p50_ms": 0.1,
           "step_latency_p99_ms": 0.2}
    exc = {"samples_published": 2000, "simulated_s": 10.0, "rate_hz": 200.0,
           "real_time_factor": 1.0, "overruns": 0}
    text = format_summary({"excitation": exc, "simulator": sim, "monitor": mon})
    assert "RMS and identified modes withheld: 1000 of 2000" in text
    assert "ratio" not in text and "identified " not in text.split("withheld")[1]
    assert run_problems({"excitation": exc, "simulator": sim, "monitor": mon})
    # at the limit the statistics are shown and the run passes
    sim["gap_samples_filled"] = int(LOSS_LIMIT * sim["steps"])
    text = format_summary({"excitation": exc, "simulator": sim, "monitor": mon})
    assert "withheld" not in text and "ratio" in text and "modal identification" in text
    assert run_problems({"excitation": exc, "simulator": sim, "monitor": mon}) == []


def test_the_monitor_estimates_the_psd_from_received_runs_only(params):
    """A gap in the state stamps ends the Welch segment in progress: none spans it."""
    import scipy.signal

    from building_vibration.monitor import ResponseMonitor
    from building_vibration.psd import RunningWelch
    from building_vibration.structure import assemble
    monitor = ResponseMonitor(assemble(params), build_scenario(load_config(), params), 200.0,
                              RunningWelch(200.0, 6, segment_length=256))
    rng = np.random.default_rng(12)
    first, second = rng.normal(size=(700, 6)), rng.normal(size=(500, 6))
    stamps = [*range(700), *range(710, 1210)]  # 10 samples lost after the first run
    for k, row in zip(stamps, np.vstack([first, second])):
        monitor.add_state(k * 5_000_000, row)
    s = monitor.statistics()
    assert monitor.lost == 10 and monitor.received == 1200
    # runs of 700 and 500 samples hold 4 and 2 half-overlapping segments: 6, not the 8 of
    # one stream of 1200
    assert monitor.welch.segments == 6
    _, g1 = scipy.signal.welch(first, fs=200.0, nperseg=256, axis=0)
    _, g2 = scipy.signal.welch(second, fs=200.0, nperseg=256, axis=0)
    np.testing.assert_allclose(s["psd"], (4 * g1 + 2 * g2) / 6, rtol=1e-12)


def test_the_simulator_core_reports_its_health_and_summary(params):
    """The values the simulator node puts on /diagnostics and in its summary."""
    import json

    from building_vibration.simulation import LiveSimulation
    from building_vibration.structure import INPUT_NAMES
    from building_vibration.synchronise import Rejected
    sim = LiveSimulation(params, 100.0, np.zeros(12))
    for k in [0, 1, 2, 5]:  # samples 3 and 4 missing: filled
        sim.accept(k * 10_000_000, INPUT_NAMES, [0.0] * 6)
    level, values = sim.health()
    assert level == 1 and values["samples_missing"] == 2 and values["gaps"] == 1
    assert values["steps"] == 6 and np.isnan(values["excitation_rate_hz"])  # < 20 samples
    with pytest.raises(Rejected):
        sim.accept(6 * 10_000_000, INPUT_NAMES, [float("nan")] * 6)
    summary = sim.summary()
    assert summary["accepted"] == 4 and summary["gap_samples_filled"] == 2
    assert summary["rejected"] == 1 and summary["steps"] == 6
    json.dumps({k: v for k, v in summary.items() if "stream_latency" not in k},
               allow_nan=False)
    clean = LiveSimulation(params, 100.0, np.zeros(12))
    clean.accept(0, INPUT_NAMES, [0.0] * 6)
    assert clean.health()[0] == 0
    clean.diverged = 1
    assert clean.health()[0] == 2


def test_the_simulator_health_level_agrees_with_the_counts_it_is_sent_with(params):
    """A restart counted by the input thread between two reads cannot publish OK + 1."""
    from building_vibration.simulation import LiveSimulation

    class Racing:  # the synchroniser as another thread changes it: each read counts one
        filled = rejected = gaps = 0

        def __init__(self):
            self.reads = 0

        @property
        def restarts(self):
            self.reads += 1
            return self.reads - 1

    sim = LiveSimulation(params, 100.0, np.zeros(12))
    sim.sync = Racing()
    for _ in range(3):
        level, values = sim.health()
        assert level == (1 if values["stream_restarts"] else 0), (level, values)
    assert sim.sync.reads == 3  # one reading per report


def test_the_excitation_core_reports_a_lost_reader_and_duplicates_are_named():
    from building_vibration.streaming import duplicate_publishers, stream_health
    pacer = Pacer(0.01, chunk=1)

    class Source:
        prefetched_s = 3.0

    level, message, values = stream_health(pacer, Source(), False, readers=0,
                                           had_readers=True)
    assert level == 1 and message == "excitation: no subscriber left (stale output)"
    assert values["subscribers"] == 0 and values["prefetched_s"] == 3.0
    assert stream_health(pacer, Source(), True, 0, True)[:2] == (0, "finished")
    assert stream_health(pacer, Source(), False, 1, True)[:2] == (0, "streaming")
    assert duplicate_publishers("state", 1) is None
    assert duplicate_publishers("state", 2, "simulators") == (
        "state: 2 publishers on this domain (two simulators mixed? give each its own "
        "ROS_DOMAIN_ID or namespace)")


def test_the_wind_prefetch_is_sized_in_wall_time():
    """10 wall s ahead: 10 s in real time, 750 s capped to 600 s at 75x, 0.5 s at 0.05x."""
    from building_vibration.streaming import PREFETCH_MAX_S, prefetch_horizon
    assert prefetch_horizon(10.0, 1.0) == 10.0
    assert prefetch_horizon(10.0, 20.0) == 200.0
    assert prefetch_horizon(10.0, 75.0) == PREFETCH_MAX_S == 600.0
    assert prefetch_horizon(10.0, 0.05) == pytest.approx(0.5)


def test_a_live_source_is_built_or_refused_in_one_line(params, tmp_path):
    from building_vibration.streaming import SourceError, build_source
    config = load_config(None, ["wind.heights=4"])
    scenario = build_scenario(config, resolve(config))
    source = build_source(scenario, 50.0, seed=1)
    assert source.change_problem("mean_wind_speed", 20.0) is None
    assert source.change_problem("earthquake", True) == "no ground motion is configured"
    bad = tmp_path / "u.csv"
    bad.write_text("t,Uz,dUz,Uy,dUy,W,Mw\n0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n0.2,0,0,0,0,0,0\n")
    with pytest.raises(SourceError, match=r"parameter input_csv: time step 0.1 s does not "
                       r"match rate = 50.0 Hz"):
        build_source(scenario, 50.0, seed=1, input_csv=str(bad))
    replay = build_source(scenario, 10.0, seed=1, input_csv=str(bad))
    assert replay.length == 3
    assert replay.change_problem("earthquake", False) == ("replaying input_csv: the "
                                                           "excitation is fixed")
    assert replay.change_problem("mean_wind_speed", 20.0) == ("the wind is off or an "
                                                               "input_csv is replayed")
    with pytest.raises(SourceError, match="earthquake = true but the configuration has no "
                       "ground motion"):
        build_source(replace(scenario, horizontal=None, vertical=None), 50.0, seed=1,
                     earthquake=True)
    with pytest.raises(SourceError, match="parameter input_csv: "):
        build_source(scenario, 50.0, seed=1, input_csv=str(tmp_path / "missing.csv"))


def test_the_runner_passes_the_executor_to_the_simulator_and_the_excitation(tmp_path):
    from building_vibration.runner import RunOptions, _arguments
    opts = RunOptions(executor="events")
    for name in ("simulator", "excitation", "monitor"):
        args = _arguments(name, opts, tmp_path / "s.json", tmp_path / "b.yaml")
        assert ("executor:=events" in args) == (name != "monitor"), (name, args)
    assert "executor:=single" in _arguments("simulator", RunOptions(), tmp_path / "s.json",
                                            tmp_path / "b.yaml")


def test_the_runner_asks_only_the_excitation_for_a_busy_wait_and_only_when_told(tmp_path):
    from building_vibration.cli import build_parser
    from building_vibration.runner import RunOptions, _arguments
    assert build_parser().parse_args(["run", "--busy-wait"]).busy_wait is True
    assert build_parser().parse_args(["run"]).busy_wait is False
    for opts, wanted in ((RunOptions(busy_wait=True), True), (RunOptions(), False)):
        for name in ("simulator", "excitation", "monitor"):
            args = _arguments(name, opts, tmp_path / "s.json", tmp_path / "b.yaml")
            assert ("busy_wait:=true" in args) == (wanted and name == "excitation"), args


def test_the_runner_lays_the_nodes_out_in_one_two_or_three_processes(tmp_path, monkeypatch):
    import signal
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    import yaml

    from building_vibration import runner
    started: list[list[str]] = []
    real_popen = subprocess.Popen

    class Started(Exception):
        pass

    def commands(n: int) -> list[list[str]]:
        """The commands run_pipeline starts for ``processes`` n (none is run)."""
        started.clear()

        def popen(cmd, **_):
            started.append(cmd)
            if len(started) == len(runner.LAYOUTS[n]):
                raise Started
            return real_popen([sys.executable, "-c", "pass"])

        monkeypatch.setattr(subprocess, "Popen", popen)
        with pytest.raises(Started):
            runner.run_pipeline(runner.RunOptions(processes=n))
        monkeypatch.undo()
        monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
        return list(started)

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))

    def sections(cmd):
        params = yaml.safe_load(Path(cmd[cmd.index("--params-file") + 1]).read_text())
        return sorted(params)

    three = commands(3)  # each node its own executable, the pacer last
    assert [c[0].split("/")[-1] for c in three] == ["simulator", "monitor", "excitation"] \
        or [c[2] for c in three] == [f"building_vibration.nodes.{n}_node"
                                     for n in ("simulator", "monitor", "excitation")]
    two = commands(2)  # the monitor first, then the pipeline of the other two
    assert "monitor" in " ".join(two[0][:3]) and "--nodes" not in two[0]
    assert "pipeline" in " ".join(two[1][:3])
    assert two[1][two[1].index("--nodes") + 1] == "simulator,excitation"
    assert sections(two[1]) == ["/**/excitation", "/**/simulator"]
    (one,) = commands(1)
    assert "pipeline" in " ".join(one[:3]) and "--nodes" not in one
    assert sections(one) == ["/**/excitation", "/**/monitor", "/**/simulator"]
    # a layout that does not exist: refused before anything is made or changed
    refused = tmp_path / "refused"
    refused.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(refused))
    handler = signal.getsignal(signal.SIGINT)
    with pytest.raises(ValueError, match=r"processes 4: allowed \[1, 2, 3\]"):
        runner.run_pipeline(runner.RunOptions(processes=4))
    assert signal.getsignal(signal.SIGINT) is handler and list(refused.iterdir()) == []


def test_the_monitor_pairs_the_imus_by_stamp_and_restarts_the_covariances_at_a_gap(params):
    from building_vibration.config import load_config
    from building_vibration.excitation import build_scenario
    from building_vibration.monitor import ResponseMonitor
    from building_vibration.oma import OperationalModalAnalysis
    from building_vibration.psd import RunningWelch
    from building_vibration.structure import assemble
    model, scenario = assemble(params), build_scenario(load_config(), params)
    ident = OperationalModalAnalysis.for_scenario(model, params.c, scenario, 200.0)
    monitor = ResponseMonitor(model, scenario, 200.0, RunningWelch(200.0, 6, segment_length=256),
                              identification=ident)
    rng = np.random.default_rng(4)
    restarts = []
    ident.restart = lambda: restarts.append(True)  # type: ignore[method-assign]
    for k in [*range(300), *range(301, 400)]:       # stamp 300 lost: a gap
        stamp = k * 5_000_000
        for sensor in (("roof", "foundation") if k % 2 else ("foundation", "roof")):
            monitor.add_imu(sensor, stamp, rng.normal(size=3), rng.normal(size=3))
    monitor.add_imu("roof", 400 * 5_000_000, np.zeros(3), np.zeros(3))  # no partner yet
    monitor.statistics()   # a publish period absorbs the paired rows
    assert ident.acc.samples == 399 and len(restarts) == 1
    assert monitor.imu_peak["roof"] > 0


def test_fifo_is_taken_by_the_calling_thread_only_or_refused_in_one_line(monkeypatch):
    import os

    from building_vibration.streaming import use_fifo
    result = {}

    def worker():
        result["fifo"] = use_fifo(5)
        result["policy"] = os.sched_getscheduler(0)

    before = os.sched_getscheduler(0)
    t = threading.Thread(target=worker)
    t.start()
    t.join()
    done, line = result["fifo"]
    if done:  # permitted here (root or CAP_SYS_NICE): that thread only
        assert result["policy"] == os.SCHED_FIFO and line == "running under SCHED_FIFO " \
            "priority 5"
    else:
        assert result["policy"] == before and "not permitted" in line
    assert os.sched_getscheduler(0) == before  # the calling process's main thread kept

    def refuse(*args):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    done, line = use_fifo(7)
    assert not done and line == (
        "SCHED_FIFO priority 7 not permitted here (Operation not permitted; needs "
        "CAP_SYS_NICE or an RLIMIT_RTPRIO of at least 7, e.g. 'ulimit -r 7'); running "
        "with the normal scheduler")


@pytest.mark.parametrize("rate, rtf, batch", [(200.0, 20.0, 1), (200.0, 20.0, 10),
                                              (1000.0, 1.0, 1), (50.0, 40.0, 7)])
def test_clock_ticks_mark_the_groups_holding_a_multiple_of_their_period(rate, rtf, batch):
    from building_vibration.streaming import CLOCK_HZ, ClockTicks
    ticks = ClockTicks(rate, rtf)
    assert ticks.every == max(1, round(rate * rtf / CLOCK_HZ))
    n = 40 * ticks.every
    groups = [(k, min(batch, n - k)) for k in range(0, n, batch)]
    due = [k for k, size in groups if ticks.due(k, size)]
    # one tick per period where a group is shorter than the period, else one per group
    expected = [k for k, size in groups
                if any((k + i) % ticks.every == 0 for i in range(size))]
    assert due == expected and len(due) == (40 if batch <= ticks.every else len(groups))


def test_waiting_for_readers_ends_at_the_count_at_the_timeout_or_at_a_stop():
    from building_vibration.nodes.common import wait_for_readers
    stop, calls = threading.Event(), []

    def count():
        calls.append(time.monotonic())
        return len(calls) // 3   # 1 reader after the third look

    start = time.monotonic()
    assert wait_for_readers(count, 1, timeout=5.0, stop=stop, settle=0.0) >= 1
    assert time.monotonic() - start < 1.0
    start = time.monotonic()
    assert wait_for_readers(lambda: 0, 2, timeout=0.3, stop=stop, settle=0.1) == 0
    assert 0.4 <= time.monotonic() - start < 1.5
    stop.set()
    start = time.monotonic()
    assert wait_for_readers(lambda: 0, 2, timeout=30.0, stop=stop, settle=0.0) == 0
    assert time.monotonic() - start < 0.5


def test_a_state_batch_reaches_the_monitor_as_its_per_sample_messages_do(params):
    from building_vibration.cdr import decode_float64_multi_array
    from building_vibration.config import load_config
    from building_vibration.excitation import build_scenario
    from building_vibration.link import STEP_COLUMNS
    from building_vibration.monitor import ResponseMonitor, array_payload
    from building_vibration.oma import OperationalModalAnalysis
    from building_vibration.psd import RunningWelch
    from building_vibration.structure import assemble
    model, scenario = assemble(params), build_scenario(load_config(), params)

    def monitor():
        ident = OperationalModalAnalysis.for_scenario(model, params.c, scenario, 200.0)
        return ResponseMonitor(model, scenario, 200.0,
                               RunningWelch(200.0, 6, segment_length=64), identification=ident)

    rng = np.random.default_rng(8)
    rows = rng.normal(size=(300, len(STEP_COLUMNS)))
    stamps = np.arange(300, dtype=np.int64) * 5_000_000
    stamps[150:] += 5_000_000  # a lost sample
    stamps[233] = stamps[232]  # a repeated stamp
    roof = STEP_COLUMNS.index("roof_force_x")
    rows[40, roof + 1] = np.nan   # an IMU reading that is not finite: not identified from
    rows[41, roof + 2] = np.inf
    rows[77, roof + 1] = -40.0    # the peak
    batched, single = monitor(), monitor()
    edges = [0, 10, 20, 37, 60, 150, 151, 170, 230, 240, 300]  # also across the gap
    for i, j in zip(edges[:-1], edges[1:]):
        batched.add_step_rows(stamps[i:j], rows[i:j])
        batched.add_excitation_rows(rows[i:j, :8])
    for stamp, row in zip(stamps.tolist(), rows):
        single.add_state(stamp, row[:6])
        single.add_excitation(row[:8])
        for name in ("roof", "foundation"):
            col = STEP_COLUMNS.index(f"{name}_force_x")
            single.add_imu(name, stamp, row[col:col + 3], np.array([row[col + 3], 0, 0]))
    a, b = batched.statistics(), single.statistics()
    assert batched.received == single.received == 299
    assert batched.lost == single.lost == 2  # the gap, and the one the repeat leaves
    assert batched.repeated == single.repeated == 1
    assert np.array_equal(a["psd"], b["psd"]) and batched.imu_peak == single.imu_peak
    assert batched.imu_peak["roof"] == 40.0
    assert batched.excitation_received == single.excitation_received == 300
    assert np.array_equal(batched._input_sum_sq, single._input_sum_sq)
    assert batched.identification.acc.samples == single.identification.acc.samples == 297
    # the published table: the stride-rule layout and the values, through the decoder
    table = np.vstack([a["frequency_hz"], a["psd"].T])
    dims, data = decode_float64_multi_array(array_payload(["f", *"abcdef"], "bin", table))
    assert dims == [("f|a|b|c|d|e|f", 7, table.size), ("bin", table.shape[1], table.shape[1])]
    assert np.array_equal(np.asarray(data).reshape(table.shape), table)
    with pytest.raises(ValueError, match="6 row labels for 7 rows"):
        array_payload(list("abcdef"), "bin", table)


def test_a_reader_count_is_asked_of_the_publisher_at_most_once_a_period():
    from building_vibration.streaming import READER_RECHECK_S, ReaderCount

    class Publisher:
        calls = 0
        readers = 0

        def get_subscription_count(self):
            self.calls += 1
            return self.readers

    now = [100.0]
    pub = Publisher()
    count = ReaderCount(pub, clock=lambda: now[0])
    assert count.period == READER_RECHECK_S == 0.1
    assert count() == 0 and pub.calls == 1          # asked at the first call
    pub.readers = 2
    now[0] += 0.05
    assert [count() for _ in range(1000)] == [0] * 1000 and pub.calls == 1  # cached
    now[0] += 0.05
    assert count() == 2 and pub.calls == 2          # one period on: asked again
    pub.readers = 0
    now[0] += 0.1
    assert count() == 0 and pub.calls == 3
