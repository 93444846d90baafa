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
Topic-level integration tests.

The real node executables as processes, real DDS on loopback, a private ROS_DOMAIN_ID,
a test node subscribing.
"""

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy is not importable: ROS 2 tests skipped "
                    "(pip install '.[ros]' or source a ROS 2 install)")

# isort: split

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import AccelStamped, WrenchStamped
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger

from building_vibration import cdr
from building_vibration.bag import read_bag
from building_vibration.config import load_config
from building_vibration.integrate import discretise, simulate
from building_vibration.link import link_batch, link_parameters
from building_vibration.nodes.common import STATIC_QOS, STREAM_QOS, stamp_ns
from building_vibration.nodes.testing import NodeProcess, Probe, node_environment
from building_vibration.nodes.testing import wait_until as wait_for
from building_vibration.oma import SENSOR_CHANNELS
from building_vibration.parameters import resolve
from building_vibration.runner import pipeline_parameters
from building_vibration.structure import INPUT_NAMES, assemble, reaction_model

from helpers import REPO, channel_scale, wait_until_idle


@pytest.fixture
def probe(ros_probe):
    """The plugin's test probe (building_vibration.nodes.testing)."""
    return ros_probe


@pytest.fixture
def start(ros_node):
    """The plugin's node starter: processes still running at teardown are stopped."""
    return ros_node


def stop_all(*nodes):
    codes = {n.name: n.stop() for n in nodes}
    for n in nodes:
        assert codes[n.name] == 0, f"{n.name} exited with {codes[n.name]}:\n{n.log()[-3000:]}"
    return codes


def _stamp(message):
    return cdr.decode_stamp(message) if isinstance(message, bytes) else stamp_ns(message)


def check_stream(box, rate, count, rtf):
    """Every sample once, in order, on the grid; the rate within 2 %."""
    stamps = np.array([_stamp(m) for _, m in box])
    arrivals = np.array([t for t, _ in box])
    assert len(stamps) == count, f"received {len(stamps)} of {count}"
    assert np.all(np.diff(stamps) == round(1e9 / rate)), "a sample was lost or repeated"
    achieved = (len(arrivals) - 1) / (arrivals[-1] - arrivals[0])
    assert achieved == pytest.approx(rate * rtf, rel=0.02), f"message rate {achieved:.1f} /s"


@pytest.mark.timed
@pytest.mark.parametrize("rate, rtf, duration", [(200.0, 1.0, 6.0), (100.0, 5.0, 40.0)],
                         ids=["real-time", "rtf5"])
def test_rates_no_loss_and_finite_states(probe, start, tmp_path, rate, rtf, duration):
    # rtf5 at 100 Hz (500 messages/s a stream): at 200 Hz (1,000/s) the probe, simulator
    # and excitation node, sharing two cores, fell behind on a busy machine now and then
    # (946-949 /s against 1000 +- 2 %, one run with 640 late batches in the excitation's
    # summary; reruns passed) - what the pipeline sustains is bench_latency's to measure
    # Raw payloads: the probe is one Python process following two streams and the clock;
    # off real time the per-sample messages come in bursts of a batch, which a queue of
    # 5 (sensor-data QoS) loses whenever the probe falls behind: it keeps 1,000
    qos = QoSProfile(depth=1000) if rtf != 1 else None
    exc_box = probe.collect_raw(JointState, "excitation", qos)
    state_box = probe.collect_raw(JointState, "state", qos)
    roof_box = probe.collect_raw(Imu, "roof/imu") if rtf == 1 else None
    clock_box = probe.collect(Clock, "/clock")
    # Off real time through the batched link, as the runner does (building_vibration.link):
    # excitation and state must still come one message per sample.
    batch = link_batch(rate, rtf)
    # (Not under SCHED_FIFO: its threads starve this normal-priority probe of the two
    # cores - states missed at 5x, arrivals bunched to 205.6 /s in real time, seen here;
    # test_the_nodes_run_their_threads_under_sched_fifo_where_permitted checks it.)
    sim_params = [("rate", rate), ("input_batches", batch > 1)] + (
        [("use_sim_time", "true")] if rtf != 1 else [])
    sim = start("simulator", sim_params)
    assert probe.wait_for_publisher("state"), sim.log()
    exc = start("excitation", [("rate", rate), ("duration", duration), ("batch", batch),
                                     ("real_time_factor", rtf), ("wait_for_subscribers", 2),
                                     ("summary_file", tmp_path / "exc.json")])
    n = int(duration * rate)
    assert wait_for(lambda: len(state_box) >= n, timeout=duration / rtf + 60), \
        f"{len(state_box)} of {n} states, {len(exc_box)} excitation samples\n" + exc.log()
    wait_for(lambda: (tmp_path / "exc.json").exists(), 5)
    stop_all(exc, sim)
    check_stream(exc_box, rate, n, rtf)
    check_stream(state_box, rate, n, rtf)
    if roof_box is not None:
        check_stream(roof_box, rate, n, rtf)
        assert cdr.decode_imu(roof_box[0][1]).frame_id == "building_roof"
    decoded = [cdr.decode_joint_state(m) for _, m in state_box]
    states = np.array([np.concatenate([d.position, d.velocity, d.effort]) for d in decoded])
    assert np.all(np.isfinite(states)) and np.abs(states[:, 4]).max() > 0
    assert decoded[0].names == ["z1", "y1", "phi1", "z2", "y2", "phi2"]
    if rtf != 1:
        assert len(clock_box) > 0 and _stamp(exc_box[0][1]) == 0
    else:
        assert not clock_box


@pytest.mark.timed
def test_the_nodes_run_their_threads_under_sched_fifo_where_permitted(start, tmp_path):
    """fifo_priority: the pacer and the stepping under SCHED_FIFO, or the refusal, logged."""
    sim = start("simulator", [("rate", 200.0), ("fifo_priority", 10)])
    exc = start("excitation", [("rate", 200.0), ("duration", 1.0), ("fifo_priority", 10),
                               ("wait_for_subscribers", 1),
                               ("summary_file", tmp_path / "exc.json")])
    assert wait_for(lambda: (tmp_path / "exc.json").exists(), 60), exc.log()
    stop_all(exc, sim)
    for node, thread in ((sim, "stepping"), (exc, "pacer")):
        assert re.search(f"{thread}: (running under SCHED_FIFO priority 10|SCHED_FIFO "
                         f"priority 10 not permitted here)", node.log()), node.log()
    summary = json.loads((tmp_path / "exc.json").read_text())
    assert summary["samples_published"] == 200


@pytest.mark.timed
def test_a_busy_waiting_excitation_node_streams_every_sample_and_says_how_it_waits(
        start, tmp_path):
    exc = start("excitation", [("rate", 200.0), ("duration", 1.0), ("busy_wait", True),
                               ("wait_for_subscribers", 0),
                               ("summary_file", tmp_path / "exc.json")])
    assert wait_for(lambda: (tmp_path / "exc.json").exists(), 60), exc.log()
    stop_all(exc)
    assert "pacer: waiting for each sample by reading the clock (busy_wait" in exc.log()
    summary = json.loads((tmp_path / "exc.json").read_text())
    assert summary["samples_published"] == 200
    # never at a real-time priority: the pacer sleeps there, and says so (or the refusal)
    exc = start("excitation", [("rate", 200.0), ("duration", 0.5), ("busy_wait", True),
                               ("fifo_priority", 10), ("wait_for_subscribers", 0),
                               ("summary_file", tmp_path / "fifo.json")])
    assert wait_for(lambda: (tmp_path / "fifo.json").exists(), 60), exc.log()
    stop_all(exc)
    log = exc.log()
    assert ("busy_wait is for real time under the normal scheduler (here: SCHED_FIFO)"
            in log) == ("running under SCHED_FIFO priority 10" in log), log
    assert json.loads((tmp_path / "fifo.json").read_text())["samples_published"] == 100


def test_zero_excitation_keeps_the_state_exactly_at_rest(building_pipeline):
    # Through the package's own pytest fixture (building_vibration.nodes.testing).
    run = building_pipeline(params={"excitation": {"wind": False, "earthquake": False,
                                                   "duration": 3.0}})
    states = run.wait_for_states(600)
    codes = run.stop()
    assert codes == {"simulator": 0, "excitation": 0}, (codes, {
        name: run.log(name)[-4000:] for name, code in codes.items() if code != 0})
    for m in states:
        assert list(m.position) == [0.0] * 6 and list(m.velocity) == [0.0] * 6
        assert list(m.effort) == [0.0] * 6


@pytest.mark.timed
@pytest.mark.parametrize("batch", [1, 10, "one process"],
                         ids=["per-sample link", "batched link", "one process"])
def test_streamed_states_equal_offline_simulation(probe, start, tmp_path, rng, batch):
    # batch 10: the internal excitation/batch link (building_vibration.link); every
    # output topic must still carry one message per sample, equal to the offline values.
    # "one process": the pipeline executable, its nodes linked in process (the simulator
    # stepped by the excitation's pacer, the monitor fed batches) with the links run sets
    # in real time; the probe, in another process, must get every message all the same
    rate, n = 200.0, 1000
    t = np.arange(n) / rate
    u = np.zeros((n, 6))
    u[:, 2] = 0.01 * np.sin(2 * np.pi * 0.7 * t) * np.sin(np.pi * t / t[-1]) ** 2
    u[:, 3] = np.gradient(u[:, 2], 1 / rate)
    u[:, 4] = 1e7 * np.convolve(rng.normal(size=n), np.ones(20) / 20, mode="same")
    u[:, 5] = 1e8 * np.sin(2 * np.pi * 1.3 * t)
    path = tmp_path / "in.csv"
    np.savetxt(path, np.column_stack([t, u]), delimiter=",", comments="",
               header="t," + ",".join(INPUT_NAMES), fmt="%.17g")
    # Batched, the per-sample messages come in bursts of `batch`: a reader's queue must
    # hold a burst (sensor-data QoS keeps 5), so the probe keeps 1,000, reliably.
    qos = QoSProfile(depth=1000)
    state_box = probe.collect(JointState, "state", qos)
    accel_box = {body: probe.collect(AccelStamped, f"{body}/accel", qos)
                 for body in ("foundation", "tower")}
    load_box = probe.collect(WrenchStamped, "wind/load", qos)
    # the stream starts once the probe is matched too (its excitation subscription: it is
    # discovered with the probe's wind/load one), or the first loads go to nobody - 258
    # of 1,000 did on a slow machine when only the simulator was waited for
    probe.collect_raw(JointState, "excitation", qos)
    if batch == "one process":
        summary = tmp_path / "monitor.json"
        params = tmp_path / "pipeline.yaml"
        params.write_text(pipeline_parameters({
            "excitation": {"rate": rate, "input_csv": str(path), "wait_for_subscribers": 3,
                           **link_parameters(1.0)["excitation"]},
            "simulator": {"rate": rate, **link_parameters(1.0)["simulator"]},
            "monitor": {"rate": rate, "record": False, "summary_file": str(summary),
                        **link_parameters(1.0)["monitor"]}}))
        exc = sim = start("pipeline", ros_args=["--params-file", str(params)])
    else:
        sim = start("simulator", [("rate", rate), ("input_batches", batch > 1)])
        assert probe.wait_for_publisher("state"), sim.log()
        exc = start("excitation", [("rate", rate), ("input_csv", path), ("batch", batch),
                                   ("wait_for_subscribers", 2)])
    assert wait_for(lambda: len(state_box) >= n and len(load_box) >= n
                    and all(len(b) >= n for b in accel_box.values()), timeout=60), (
        f"{len(state_box)} states, {len(load_box)} loads of {n}\n{exc.log()}\n{sim.log()}")
    stop_all(*dict.fromkeys([exc, sim]))
    assert len(state_box) == len(load_box) == n
    if batch == "one process":  # the monitor took every step through the link
        done = json.loads(summary.read_text())
        assert (done["samples_received"], done["samples_missing"]) == (n, 0), done
        assert done["batches_dropped"] == 0, done
        assert "(3 subscribers)" in exc.log()  # two of them in process
    assert [stamp_ns(m) for _, m in state_box] == [stamp_ns(m) for _, m in load_box]
    streamed = np.array([list(m.position) + list(m.velocity) for _, m in state_box])
    params = resolve(load_config())
    offline = simulate(discretise(assemble(params), 1 / rate), u)
    scale = channel_scale(offline[:, :12])
    np.testing.assert_allclose(streamed / scale, offline[:, :12] / scale, rtol=0, atol=1e-9)
    # effort: soil reactions and connection forces [N, N m]
    effort = np.array([list(m.effort) for _, m in state_box])
    expected = reaction_model(params).forces(offline[:, :6], offline[:, 6:12], u)
    force_scale = channel_scale(expected)
    np.testing.assert_allclose(effort / force_scale, expected / force_scale, rtol=0,
                               atol=1e-9)
    # each body's acceleration at its centre of gravity, right-handed rotation about x
    for body, k in (("foundation", 0), ("tower", 3)):
        got = np.array([[m.accel.linear.z, m.accel.linear.y, -m.accel.angular.x]
                        for _, m in accel_box[body]])
        ref = offline[:, 12 + k:15 + k]
        np.testing.assert_allclose(got / channel_scale(ref), ref / channel_scale(ref),
                                   rtol=0, atol=1e-9)
        assert accel_box[body][0][1].header.frame_id == f"building_{body}_cg"
    # the wind load as a wrench about s2: force.y = W, torque.x = -M_W
    load = np.array([[m.wrench.force.y, -m.wrench.torque.x] for _, m in load_box])
    np.testing.assert_array_equal(load, u[:, 4:6])


@pytest.mark.timed
def test_monitor_identifies_the_eigenfrequencies(probe, start, tmp_path):
    rate, duration, rtf = 50.0, 1200.0, 40.0
    modal_box = probe.collect(String, "modal", STATIC_QOS)
    stats_box = probe.collect(Float64MultiArray, "statistics")
    modes_box = probe.collect(String, "modes/identified")
    state_box = probe.collect_raw(JointState, "state")
    common = [("rate", rate), ("overrides", "['excitation.earthquake=true']")]
    sim = start("simulator", common + [("use_sim_time", "true"), ("input_batches", True)])
    # 2,000 samples/s through the batched topics, as the runner does off real time
    # (building_vibration.link): the monitor records excitation and state rebuilt from them.
    mon = start("monitor", common + [("use_sim_time", "true"), ("segment_length", 512),
                                     ("input_batches", True),
                                     ("publish_period", 20.0), ("record_name", "eigen"),
                                     ("identification_period", 300.0),
                                     ("record_topics", "['excitation', 'state']"),
                                     ("summary_file", tmp_path / "mon.json")])
    assert probe.wait_for_publisher("statistics"), mon.log()
    # The monitor's state subscription is known to the graph before the stream starts.
    assert wait_for(lambda: probe.node.count_subscribers("state") >= 1, 30), mon.log()
    time.sleep(0.5)
    exc = start("excitation", common + [("duration", duration), ("seed", 3), ("batch", 10),
                                        ("real_time_factor", rtf), ("wait_for_subscribers", 2),
                                        ("summary_file", tmp_path / "exc.json")])
    assert wait_for(lambda: (tmp_path / "exc.json").exists(), duration / rtf + 90), exc.log()
    wait_for(lambda: len(stats_box) > 0, 30)
    # the simulator and the monitor may still hold a backlog of the last seconds (one
    # run on a slow machine stopped the monitor 5,950 samples short): wait until both idle
    wait_until_idle([sim.pid, mon.pid], busy=0.2)
    stop_all(exc, sim, mon)
    summary = json.loads((tmp_path / "mon.json").read_text())
    assert summary["samples_received"] == int(duration * rate)
    assert summary["samples_missing"] == 0
    assert summary["recording"]["topics"] == {"/excitation": int(duration * rate),
                                              "/state": int(duration * rate)}
    # what it recorded is what the simulator published, sample by sample
    recorded = {cdr.decode_stamp(m.data): m.data
                for m in read_bag(tmp_path / "eigen").by_topic("/state")}
    # the probe, one Python process taking 2,000 messages/s, may miss many itself on a
    # slow machine (27,399 of 60,000 on one): at least a fifth are compared
    assert len(state_box) > 0.2 * duration * rate
    for _, data in state_box:
        ours, theirs = cdr.decode_joint_state(recorded[cdr.decode_stamp(data)]), \
            cdr.decode_joint_state(data)
        assert ours.names == theirs.names and ours.stamp_ns == theirs.stamp_ns
        for field in ("position", "velocity", "effort"):
            assert np.array_equal(getattr(ours, field), getattr(theirs, field))
    modal = json.loads(modal_box[0][1].data)
    bin_hz = summary["bin_hz"]
    assert bin_hz == pytest.approx(rate / 512)
    # The roof's PSD peaks include the lightly damped fundamental within one bin.
    assert min(abs(p - modal["frequencies_hz"][0])
               for p in summary["identified_hz"]["y2"]) <= bin_hz, summary["identified_hz"]
    # The live identification from the two IMUs: 1200 s is shorter than the 50 decay
    # times the fundamental needs, and the summary says so instead of a number; a mode
    # it identifies is the exact one within 4 reported standard deviations.
    ident = summary["identification"]
    assert ident["record_s"] == pytest.approx(duration) and ident["samples"] == duration * rate
    first = ident["modes"][0]
    assert not first["identified"] and first["frequency_hz"] is None
    assert first["reason"].startswith(f"record too short: {duration:.0f} s, needs "), first
    for m in ident["modes"]:
        assert m["identified"] or m["reason"], m
        if m["identified"]:
            assert abs(m["frequency_hz"] - m["exact_frequency_hz"]) < 4 * m[
                "frequency_std_hz"] and m["mac"] > 0.9, m
    assert modes_box, mon.log()
    published = json.loads(modes_box[-1][1].data)
    assert published["channels"] == list(SENSOR_CHANNELS) and len(published["modes"]) == 6
    # The monitor's statistics message describes itself.
    msg = stats_box[-1][1]
    rows = msg.layout.dim[0].label.split("|")
    cols = msg.layout.dim[1].label.split("|")
    table = np.array(msg.data).reshape(len(rows), len(cols))
    assert rows[:4] == ["rms", "rms_exact", "peak", "fidelity"]
    y2 = cols.index("y2")
    assert table[rows.index("fidelity"), y2] > 0.8
    assert table[0, y2] == pytest.approx(table[1, y2], rel=0.35)


def _sender(pub, dt_ns):
    """Publish excitation sample k (stamp 1 s + k dt) with the given values and names."""
    def send(k, values, names=INPUT_NAMES):
        m = JointState(name=list(names), position=[float(v) for v in values])
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(10 ** 9 + k * dt_ns, 10 ** 9)
        pub.publish(m)
        time.sleep(0.002)
    return send


@pytest.mark.timed
def test_bad_samples_are_rejected_counted_and_not_absorbed(probe, start, tmp_path, rng):
    rate = 200.0
    dt_ns = round(1e9 / rate)
    state_box = probe.collect(JointState, "state")
    diag_box = probe.collect(DiagnosticArray, "/diagnostics", 10)
    pub = probe.node.create_publisher(JointState, "excitation", STREAM_QOS)
    sim = NodeProcess("simulator", [("rate", rate), ("diagnostics_period", 0.2),
                                    ("summary_file", tmp_path / "sim.json")])
    assert wait_for(lambda: pub.get_subscription_count() >= 1, 30), sim.log()
    time.sleep(0.5)
    good = rng.normal(size=(200, 6)) * [1e-3, 1e-3, 1e-3, 1e-3, 1e6, 1e7]
    send = _sender(pub, dt_ns)

    for k in range(100):
        send(k, good[k])
    send(100, [np.nan, 0, 0, 0, 0, 0])             # NaN
    send(100, good[100][:5], INPUT_NAMES[:5])       # wrong length
    send(50, good[50])                              # stamp going backwards
    send(100, [0, 0, 0, 0, np.inf, 0])              # inf
    for k in range(100, 200):
        send(k, good[k])
    assert wait_for(lambda: len(state_box) >= 200, 30)
    wait_for(lambda: any(kv.key == "messages_rejected" and kv.value == "4"
                         for _, d in diag_box for s in d.status for kv in s.values), 10)
    stop_all(sim)
    summary = json.loads((tmp_path / "sim.json").read_text())
    assert summary["rejected"] == 4 and summary["gap_samples_filled"] == 0
    assert summary["steps"] == 200
    values = {kv.key: kv.value for _, d in diag_box for s in d.status for kv in s.values}
    assert values["messages_rejected"] == "4"
    streamed = np.array([list(m.position) for _, m in state_box])
    offline = simulate(discretise(assemble(resolve(load_config())), 1 / rate), good)
    np.testing.assert_allclose(streamed, offline[:, :6], rtol=1e-9,
                               atol=1e-12 * np.abs(offline[:, :6]).max())


def test_a_far_stamp_and_an_absurd_sample_neither_block_nor_poison_the_simulator(
        probe, start, tmp_path):
    rate = 200.0
    dt_ns = round(1e9 / rate)
    state_box = probe.collect(JointState, "state")
    diag_box = probe.collect(DiagnosticArray, "/diagnostics", 10)
    pub = probe.node.create_publisher(JointState, "excitation", STREAM_QOS)
    sim = start("simulator", [("rate", rate), ("diagnostics_period", 0.2),
                              ("summary_file", tmp_path / "sim.json")])
    assert wait_for(lambda: pub.get_subscription_count() >= 1, 30), sim.log()
    time.sleep(0.5)
    send = _sender(pub, dt_ns)

    wind = [0.0, 0.0, 0.0, 0.0, 1e6, 1e8]
    for k in range(20):
        send(k, wind)
    assert wait_for(lambda: len(state_box) >= 20, 20)
    far = 10 ** 7  # 14 hours of samples ahead (a switch from simulated to wall time)
    sent = time.monotonic()
    send(far, wind)
    assert wait_for(lambda: len(state_box) >= 21, 5)
    assert state_box[20][0] - sent < 1.0  # answered at once: nothing was filled
    send(far + 1, [0.0, 0.0, 0.0, 0.0, 1e308, 0.0])  # finite but absurd: refused
    for k in range(far + 2, far + 22):
        send(k, wind)
    assert wait_for(lambda: len(state_box) >= 42, 20)
    wait_for(lambda: any(kv.key == "stream_restarts" and kv.value == "1"
                         for _, d in diag_box for s in d.status for kv in s.values), 10)
    stop_all(sim)
    summary = json.loads((tmp_path / "sim.json").read_text())
    assert summary["stream_restarts"] == 1 and summary["gap_samples_filled"] == 1
    assert summary["rejected_by_reason"] == {"range": 1} and summary["diverged"] == 0
    # 20 + the far sample + the refused one filled from its neighbours + 20
    assert len(state_box) == 42
    states = np.array([list(m.position) + list(m.velocity) for _, m in state_box])
    assert np.all(np.isfinite(states)) and np.abs(states).max() < 1.0
    warned = [s for _, d in diag_box for s in d.status
              if any(kv.key == "stream_restarts" and kv.value == "1" for kv in s.values)]
    assert warned and warned[-1].level == DiagnosticStatus.WARN


def test_live_parameters_and_earthquake_trigger(probe, start):
    exc_box = probe.collect(JointState, "excitation")
    sim = start("simulator", [])
    exc = start("excitation", [("earthquake", "false")])
    assert wait_for(lambda: len(exc_box) > 200, 60), exc.log()
    client = probe.node.create_client(SetParameters, "/excitation/set_parameters")
    assert client.wait_for_service(timeout_sec=10)

    def set_param(name, kind, **value):
        req = SetParameters.Request(parameters=[ParameterMsg(
            name=name, value=ParameterValue(type=kind, **value))])
        fut = client.call_async(req)
        assert wait_for(fut.done, 10)
        return fut.result().results[0]

    too_fast = set_param("mean_wind_speed", ParameterType.PARAMETER_DOUBLE, double_value=500.0)
    assert not too_fast.successful and too_fast.reason
    read_only = set_param("rate", ParameterType.PARAMETER_DOUBLE, double_value=100.0)
    assert not read_only.successful
    wrong_type = set_param("earthquake", ParameterType.PARAMETER_STRING, string_value="yes")
    assert not wrong_type.successful
    faster = set_param("mean_wind_speed", ParameterType.PARAMETER_DOUBLE, double_value=40.0)
    assert faster.successful  # accepted: a new field is built and cross-faded in
    assert all(m.position[0] == 0.0 and m.position[2] == 0.0 for _, m in exc_box)
    trigger = probe.node.create_client(SetBool, "/excitation/set_earthquake")
    assert trigger.wait_for_service(timeout_sec=10)
    fut = trigger.call_async(SetBool.Request(data=True))
    assert wait_for(fut.done, 10) and fut.result().success
    before = len(exc_box)
    assert wait_for(lambda: len(exc_box) > before + 400, 30)
    assert np.abs([m.position[2] for _, m in exc_box[before:]]).max() > 0  # Uy moves
    assert exc.proc.poll() is None  # still running after the refused sets
    clock = probe.node.create_client(SetParameters, "/simulator/set_parameters")
    assert clock.wait_for_service(timeout_sec=10)
    fut = clock.call_async(SetParameters.Request(parameters=[ParameterMsg(
        name="use_sim_time", value=ParameterValue(type=ParameterType.PARAMETER_BOOL,
                                                  bool_value=True))]))
    assert wait_for(fut.done, 10)
    refused = fut.result().results[0]
    assert not refused.successful and "use_sim_time is fixed when the node starts" in \
        refused.reason
    stop_all(exc, sim)


@pytest.mark.parametrize("name, params, message", [
    ("simulator", [("rate", -5.0)], "parameter rate = -5.0: out of range (allowed: 1.0 to "
     "5000.0)"),
    ("simulator", [("rate", "fast")], "parameter rate: wrong type"),
    ("monitor", [("averaging", "median")], "parameter averaging = 'median': allowed "
     "cumulative, exponential"),
    ("excitation", [("overrides", "['building.c=-1']")], "building.c = -1: must be > 0 m"),
    ("simulator", [("initial_state", "[1.0, 2.0]")], "parameter initial_state: expected 12 "
     "finite numbers"),
    ("monitor", [("record_compression", "bzip2")], "record_compression = 'bzip2': allowed "
     "zstd, lz4, none"),
    ("monitor", [("record_topics", "['state', 'nonsense']")], "parameter record_topics: "
     "unknown topic 'nonsense'"),
    ("simulator", [("overrides", "['building.c=1e308']")], "building.c = '1e308': must be "
     "at most 1000 m"),
    ("simulator", [("use_sim_time", "maybe")], "parameter: Trying to set parameter "
     "'use_sim_time' to 'maybe'"),
    ("monitor", [("window", "kaiser")], "window 'kaiser' needs a parameter: give it as "
     "'kaiser,<value>'"),
    ("excitation", [("input_csv", "/proc/self/status")], "parameter input_csv: "),
    ("simulator", [("building_config", "/nonexistent/b.yaml")], "cannot read "
     "configuration /nonexistent/b.yaml"),
    ("excitation", [("executor", "fast")], "parameter executor = 'fast': allowed single, "
     "events"),
    ("excitation", [("rate", 5000.0), ("overrides", "['wind.load_kernel_duration=3600']")],
     "wind.load_kernel_duration = 3600 s at 5000 Hz needs about 8.1 GB"),
])
def test_bad_parameters_at_start_exit_2_with_one_line(start, name, params, message):
    node = start(name, params)
    code = node.proc.wait(timeout=60)
    log = node.log()
    node.stop()
    assert code == 2, log
    assert message in log
    assert "Traceback" not in log


@pytest.mark.parametrize("ros_args, message", [
    (["--params-file", "/nonexistent.yaml"], "cannot start: Couldn't parse params file"),
    (["--log-level", "nonsense"], "cannot start: Couldn't parse log level"),
    (["-r", "badremap"], "cannot start: Couldn't parse remap rule"),
], ids=["params-file", "log-level", "remap"])
def test_bad_ros_arguments_end_the_node_with_exit_2_and_no_traceback(start, ros_args,
                                                                     message):
    node = start("simulator", ros_args=ros_args)
    code = node.proc.wait(timeout=60)
    log = node.log()
    assert code == 2 and message in log and "Traceback" not in log, log


def test_shipped_parameter_files_apply_under_a_namespace_and_integers_are_doubles(probe,
                                                                                    start):
    # monitor.yaml sets segment_length 2048 (the code's default is 1024); under a
    # namespace a file keyed "monitor:" would be ignored, "/**:" applies.
    mon = start("monitor", [("rate", 100), ("record", "false")],
                ros_args=["--params-file", str(REPO / "config" / "monitor.yaml"), "-r",
                          "__ns:=/bldg"])
    sim = start("simulator", [("rate", 100), ("diagnostics_period", 1)],
                ros_args=["-r", "__ns:=/bldg"])
    assert probe.wait_for_publisher("/bldg/statistics"), mon.log()
    assert probe.wait_for_publisher("/bldg/state"), sim.log()
    stop_all(mon, sim)
    assert "monitoring at 100 Hz, segments of 2048 samples" in mon.log()
    assert "simulating at 100 Hz" in sim.log()  # -p rate:=100, an integer, is 100.0 Hz


def test_sigint_during_free_vibration_and_before_any_subscriber_is_clean(start):
    sim = start("simulator", [("free_vibration", "true"), ("initial_state",
                                                           str([0.0] * 4 + [0.01] + [0.0] * 7))])
    exc = start("excitation", [("wait_for_subscribers", 5), ("wait_timeout", 60.0)])
    time.sleep(4.0)
    stop_all(sim, exc)
    for node in (sim, exc):
        log = node.log()
        assert "Traceback" not in log and "context is invalid" not in log, log


def test_a_shutdown_that_hangs_ends_with_every_threads_stack_and_status_1(tmp_path):
    # A node must never hang: a stop still running after SHUTDOWN_TIMEOUT prints where
    # each thread is, and after SHUTDOWN_LIMIT it exits 1 (a stand-in node whose
    # destroy_node never returns).
    script = tmp_path / "stuck.py"
    script.write_text(
        "import time\n"
        "from rclpy.node import Node\n"
        "import building_vibration.nodes.common as common\n"
        "common.SHUTDOWN_TIMEOUT, common.SHUTDOWN_LIMIT = 1.0, 3.0\n"
        "class Stuck(Node):\n"
        "    def __init__(self):\n"
        "        super().__init__('stuck')\n"
        "    def destroy_node(self):\n"
        "        time.sleep(60)\n"
        "raise SystemExit(common.run_node(Stuck, [], until=lambda node: True))\n")
    started = time.monotonic()
    proc = subprocess.run([sys.executable, str(script)], env=node_environment(),
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 1 and time.monotonic() - started < 20, proc.stderr
    slow, stuck = ("building_vibration: shutdown not finished after 1 s (exit status 1 "
                   "after 3 s); the threads' stacks follow", "building_vibration: shutdown "
                   "did not finish within 3 s; exit status 1")
    assert slow in proc.stderr and stuck in proc.stderr
    assert proc.stderr.index(slow) < proc.stderr.index(stuck)
    assert "in destroy_node" in proc.stderr  # the stuck thread's stack


@pytest.mark.timed
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_the_events_executor_streams_every_sample_and_stops_on_signals(probe, start, sig):
    """The simulator and the excitation spun by rclpy's EventsExecutor (spin_once loop)."""
    state_box = probe.collect(JointState, "state")
    sim = start("simulator", [("rate", 200.0), ("executor", "events")])
    assert probe.wait_for_publisher("state"), sim.log()
    exc = start("excitation", [("rate", 200.0), ("executor", "events"), ("duration", 3.0),
                               ("wait_for_subscribers", 1)])
    assert wait_for(lambda: len(state_box) >= 600, 60), sim.log() + exc.log()
    stamps = np.array([stamp_ns(m) for _, m in state_box])
    assert len(stamps) == 600 and np.all(np.diff(stamps) == 5_000_000)  # none lost
    for node in (exc, sim):
        node.proc.send_signal(sig)
        assert node.proc.wait(timeout=15) == 0, node.log()
        assert "Traceback" not in node.log(), node.log()


@pytest.mark.timed
def test_a_default_qos_subscriber_receives_every_topic(probe, start, tmp_path):
    from rclpy.qos import QoSProfile
    default = QoSProfile(depth=10)  # what create_subscription(T, name, cb, 10) gets
    boxes = {name: probe.collect(kind, name, default) for name, kind in [
        ("state", JointState), ("roof/imu", Imu), ("foundation/imu", Imu),
        ("excitation", JointState), ("modal", String), ("psd", Float64MultiArray),
        ("statistics", Float64MultiArray), ("/diagnostics", DiagnosticArray)]}
    sim = start("simulator", [("rate", 100.0)])
    mon = start("monitor", [("rate", 100.0), ("publish_period", 0.5), ("record", "false")])
    assert probe.wait_for_publisher("state") and probe.wait_for_publisher("statistics")
    exc = start("excitation", [("rate", 100.0), ("duration", 4.0), ("wait_for_subscribers", 3),
                               ("summary_file", tmp_path / "exc.json")])
    assert wait_for(lambda: (tmp_path / "exc.json").exists(), 60), exc.log()
    time.sleep(1.0)
    stop_all(exc, sim, mon)
    empty = [name for name, box in boxes.items() if not box]
    assert not empty, f"a default subscriber received nothing on {empty}"
    # reliable, but a keep-last-10 reader in a busy process may drop its oldest samples
    assert len(boxes["state"]) >= 360 and len(boxes["roof/imu"]) >= 360


@pytest.mark.timed
def test_a_slow_reliable_reader_costs_the_simulator_no_sample_and_no_rate(start, tmp_path):
    from rclpy.qos import QoSProfile
    slow, fast = Probe("slow"), Probe("fast")
    try:
        slow.node.create_subscription(JointState, "state", lambda m: time.sleep(0.05),
                                      QoSProfile(depth=10))  # reliable, 20 messages/s
        box = fast.collect(JointState, "state")  # best effort: the achieved rate
        sim = start("simulator", [("rate", 200.0), ("summary_file", tmp_path / "sim.json")])
        assert fast.wait_for_publisher("state"), sim.log()
        exc = start("excitation", [("rate", 200.0), ("duration", 8.0), ("wait_for_subscribers",
                                                                         1),
                                   ("summary_file", tmp_path / "exc.json")])
        assert wait_for(lambda: (tmp_path / "exc.json").exists(), 60), exc.log()
        time.sleep(1.0)
        stop_all(exc, sim)
    finally:
        slow.close()
        fast.close()
    summary = json.loads((tmp_path / "sim.json").read_text())
    assert summary["steps"] == 1600 and summary["gap_samples_filled"] == 0
    check_stream(box, 200.0, 1600, 1.0)


def test_publisher_qos_is_overridable_by_parameter(probe, start):
    from rclpy.qos import ReliabilityPolicy
    sim = start("simulator", [("qos_overrides./state.publisher.reliability", "best_effort"),
                              ("qos_overrides./state.publisher.depth", 50)])
    assert probe.wait_for_publisher("state"), sim.log()
    (info,) = probe.node.get_publishers_info_by_topic("/state")
    assert info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    (imu,) = probe.node.get_publishers_info_by_topic("/roof/imu")
    assert imu.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    stop_all(sim)


@pytest.mark.timed
def test_free_vibration_and_reset(probe, start):
    rate = 200.0
    x0 = [0.0] * 12
    x0[4], x0[5] = 0.02, 1e-4  # y2 [m], phi2 [rad]
    state_box = probe.collect(JointState, "state")
    sim = start("simulator", [("free_vibration", "true"), ("initial_state", str(x0)),
                              ("rate", rate)])
    assert wait_for(lambda: len(state_box) >= 400, 60), sim.log()
    reset = probe.node.create_client(Trigger, "/simulator/reset")
    assert reset.wait_for_service(timeout_sec=10)
    mark = len(state_box)
    fut = reset.call_async(Trigger.Request())
    assert wait_for(fut.done, 10) and fut.result().success
    assert wait_for(lambda: len(state_box) >= mark + 400, 30)
    stop_all(sim)
    offline = simulate(discretise(assemble(resolve(load_config())), 1 / rate),
                       np.zeros((6000, 6)), x0)[:, :6]
    scale = channel_scale(offline)
    first = np.array([m.position for _, m in state_box[:300]])
    stamps = np.array([stamp_ns(m) for _, m in state_box])
    # Free vibration from the initial state, exactly.  The probe's subscription may
    # match after the first samples, so align on the first received state: a decaying
    # free vibration passes through each state once.
    k0 = int(np.argmin(np.abs((offline[:-300] - first[0]) / scale).sum(axis=1)))
    np.testing.assert_allclose(first / scale, offline[k0:k0 + 300] / scale, atol=1e-9)
    assert np.all(np.diff(stamps) > 0)
    # After the reset the motion starts again from the initial state.
    after = np.array([m.position for _, m in state_box[mark:]])
    restart = int(np.argmin(np.abs(after - np.array(x0[:6])).sum(axis=1)))
    np.testing.assert_allclose(after[restart], x0[:6], atol=1e-12)
    np.testing.assert_allclose(after[restart:restart + 200] / scale, offline[:200] / scale,
                               atol=1e-9)


@pytest.mark.timed
def test_runner_brings_up_the_pipeline_and_summarises(tmp_path):
    import os
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "building_vibration", "run", "--duration",
                           "20", "--real-time-factor", "4", "--log-dir", str(tmp_path),
                           "--record-dir", str(tmp_path / "runs")],
                          env=node_environment(), capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    for name in ("excitation", "simulator", "monitor"):
        assert f"{name} exited with status 0" in out
    assert "samples streamed: 4000" in out and "samples simulated: 4000" in out  # 800 /s
    assert "dropped: 0" in out and "mode 1:" in out
    assert os.path.exists(tmp_path / "monitor.log")
    # The run was recorded and reported, and the summary says where.
    (run_dir,) = (tmp_path / "runs").iterdir()
    assert f"recording: {tmp_path / 'runs' / run_dir.name}" in out
    assert (run_dir / "metadata.yaml").exists()
    for png in ("time_histories.png", "psd.png", "peaks.png", "summary.json"):
        assert (run_dir / "report" / png).exists()
    assert "ISO 6897" in out
    # wind only: z1 and z2 do not move; the report says so, never NaN
    report = json.loads((run_dir / "report" / "summary.json").read_text(),
                        parse_constant=lambda c: pytest.fail(f"{c} in summary.json"))
    assert report["dof"]["z1"]["peak_factor"] is None
    assert "nan" not in out.lower()


def _runner(tmp_path, *args):
    import subprocess
    import sys
    env = dict(node_environment(), TMPDIR=str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir(exist_ok=True)
    return subprocess.Popen([sys.executable, "-m", "building_vibration", "run", *args],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_to_the_runner_stops_every_node_reports_and_leaves_nothing(tmp_path, sig):
    # SIGINT with the nodes in two processes (run --processes 2: the excitation and the
    # simulator in one), SIGTERM with the three in one process (run --one-process)
    import re
    one = sig == signal.SIGTERM
    proc = _runner(tmp_path, "--duration", "60", "--no-record",
                   *(["--one-process"] if one else ["--processes", "2"]))
    time.sleep(12.0)  # the nodes are up and streaming
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 128 + sig, out + err
    assert "Traceback" not in err and f"interrupted by {sig.name}" in err
    assert "samples streamed:" in out  # the summary of the run so far
    pids = [int(p) for p in re.findall(r"\(pid (\d+)\)", out)]
    assert len(pids) == (1 if one else 2)
    for name in (["pipeline"] if one else ["monitor", "pipeline"]):
        assert f"{name} exited with status 0" in out, out + err
    for pid in pids:  # every node it started has exited
        assert not Path(f"/proc/{pid}").exists() or \
            Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z"
    assert list((tmp_path / "tmp").iterdir()) == []


@pytest.mark.timed
def test_an_overloaded_or_empty_run_fails_with_an_honest_summary(tmp_path):
    proc = _runner(tmp_path, "--duration", "1e-3", "--no-record")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and "nothing was streamed" in err, out + err
    # 20,000 samples/s one message per sample overloads two cores (the batched link the
    # runner uses by default kept up with it here: 40,000 of 40,000 in 20 s, none filled)
    # (5 s: 16-26 % of 10,000 samples were filled here; 20 s took 42 s to run)
    proc = _runner(tmp_path, "--duration", "5", "--rate", "2000", "--real-time-factor",
                   "10", "--link-batch", "1", "--no-record")
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 1, out + err
    assert "missing and filled by interpolation (more than 1%)" in err, err
    assert "received," in out and "missing and filled" in out
    assert "RMS and identified modes withheld" in out and "identified" not in out.split(
        "withheld")[1]
    assert list((tmp_path / "tmp").iterdir()) == []


def test_a_killed_simulator_is_reported_stale_by_the_monitor(probe, start, tmp_path):
    diag_box = probe.collect(DiagnosticArray, "/diagnostics", 50)
    state_box = probe.collect(JointState, "state")
    sim = start("simulator", [])
    mon = start("monitor", [("record", False), ("publish_period", 0.5)])
    time.sleep(2.0)
    exc = start("excitation", [("wait_for_subscribers", 2)])
    assert wait_for(lambda: len(state_box) > 200, 60), exc.log()
    sim.proc.kill()  # kill -9: no goodbye
    killed = time.monotonic()

    def stale():
        return [s for _, d in diag_box for s in d.status if s.name.endswith("/monitor")
                and "state: no message for" in s.message]

    assert wait_for(lambda: bool(stale()), 10), [s.message for _, d in diag_box
                                                 for s in d.status][-5:]
    assert time.monotonic() - killed < 6.0  # within 2 s of silence plus a publish period
    assert stale()[-1].level == DiagnosticStatus.WARN
    stop_all(exc, mon)


def test_two_simulators_and_a_rate_mismatch_are_named_on_diagnostics(probe, start):
    diag_box = probe.collect(DiagnosticArray, "/diagnostics", 50)
    first = start("simulator", [("rate", 200.0), ("diagnostics_period", 0.5)])
    second = start("simulator", [("rate", 200.0), ("diagnostics_period", 0.5)],
                   ros_args=["-r", "__node:=simulator_two"])
    exc = start("excitation", [("rate", 100.0), ("wait_for_subscribers", 2)])

    def messages():
        return [s.message for _, d in diag_box for s in d.status
                if s.name.endswith("/simulator")]

    assert wait_for(lambda: any("excitation arrives at 100 Hz but the simulator runs at "
                                "200 Hz" in m for m in messages()), 40), messages()[-3:]
    assert any("state: 2 publishers on this domain" in m for m in messages()), \
        messages()[-3:]
    stop_all(exc, first, second)


def test_the_monitor_subscribes_the_streams_best_effort_with_the_depth_asked():
    from building_vibration import topics
    from building_vibration.nodes.raw_topics import subscription_qos
    assert subscription_qos(topics.OUTPUT) == topics.SENSOR
    deep = subscription_qos(topics.OUTPUT, 5000)
    assert deep.depth == 5000 and deep.reliability == "best_effort"
    assert subscription_qos(topics.STREAM, 200).depth == 2000  # never below the catalogue
    assert subscription_qos(topics.STREAM, 5000).depth == 5000
    assert subscription_qos(topics.STATIC, 5000) == topics.STATIC
    assert subscription_qos(topics.DEFAULT, 5000) == topics.DEFAULT
