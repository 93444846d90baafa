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
Live recording and replay with the real node processes (private domain, loopback).

A live run's log is read by independent readers (rosbags, mcap_ros2), its counts equal
what the nodes published, its payloads are the bytes our offline encoder makes, and it
survives SIGKILL (recover) and a write fault (the simulation goes on).
"""

import json
import resource
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

pytest.importorskip("rclpy", reason="rclpy is not importable: ROS 2 tests skipped "
                    "(pip install '.[ros]' or source a ROS 2 install)")

# isort: split

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from building_vibration import cdr
from building_vibration.bag import read_bag, recover
from building_vibration.config import load_config
from building_vibration.integrate import discretise, simulate
from building_vibration.msgdefs import parse_qos_yaml, type_hash
from building_vibration.nodes.common import stamp_ns
from building_vibration.nodes.testing import NodeProcess, Probe, node_environment
from building_vibration.nodes.testing import wait_until as wait_for
from building_vibration.parameters import resolve
from building_vibration.runlog import read_run
from building_vibration.sensors import body_accelerations
from building_vibration.streaming import STREAM_STARTED
from building_vibration.structure import assemble, reaction_model
from building_vibration.topics import STATE_NAMES

from helpers import ROSBAG2_FILES, channel_scale

# every test here streams through nodes and counts what was recorded: run one at a time
pytestmark = pytest.mark.timed

RATE = 200.0


def stop_all(*nodes, sig=signal.SIGINT):
    codes = {}
    for n in nodes:
        if n.proc.poll() is None:
            n.proc.send_signal(sig)
    for n in nodes:
        codes[n.name] = n.wait()
        assert codes[n.name] == 0, f"{n.name} exited with {codes[n.name]}:\n{n.log()[-3000:]}"
    return codes


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    """An 8 s real-time run at 200 Hz, recorded with every default topic."""
    d = tmp_path_factory.mktemp("live")
    sim = NodeProcess("simulator", [("rate", RATE), ("summary_file", d / "sim.json")], d)
    mon = NodeProcess("monitor", [("rate", RATE), ("record_directory", d),
                                  ("record_name", "live"), ("publish_period", 1.0),
                                  ("summary_file", d / "mon.json")], d)
    try:
        time.sleep(3.0)  # discovery of the simulator and the monitor
        exc = NodeProcess("excitation", [("rate", RATE), ("duration", 8.0), ("seed", 11),
                                         ("wait_for_subscribers", 2),
                                         ("summary_file", d / "exc.json")], d)
        assert wait_for(lambda: (d / "exc.json").exists(), 90), exc.log()
        time.sleep(1.0)
        stop_all(exc, sim, mon)
    finally:
        for n in (sim, mon):
            if n.proc.poll() is None:
                n.stop()
    summaries = {k: json.loads((d / f"{k}.json").read_text()) for k in ("exc", "sim", "mon")}
    return d / "live", summaries


def test_a_live_recording_holds_everything_published_and_independent_readers_agree(
        live_run):
    path, s = live_run
    published = s["exc"]["samples_published"]
    assert published == int(8.0 * RATE)
    assert s["sim"]["steps"] == published
    contents = read_bag(path)
    counts = {t: i.message_count for t, i in contents.topics.items()}
    assert counts["/excitation"] == published
    assert counts["/state"] == counts["/roof/imu"] == counts["/foundation/imu"] == published
    assert counts["/diagnostics"] > 3 and counts["/psd"] >= 3
    # modal: the transient-local sample, and again on each new subscriber match
    assert counts["/modal"] >= 1 and len({m.data for m in contents.by_topic("/modal")}) == 1
    assert "/clock" not in counts  # real time: nobody publishes /clock
    assert s["mon"]["recording"]["error"] is None
    for source in (path, path / "live_0.mcap"):
        with AnyReader([source]) as reader:
            assert {c.topic: c.msgcount for c in reader.connections} == counts
            n = sum(1 for c, _, raw in reader.messages() if reader.deserialize(raw, c.msgtype))
        assert n == sum(counts.values())
    with open(path / "live_0.mcap", "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert reader.get_summary().statistics.message_count == sum(counts.values())
        decoded = [(m, d) for _, _, m, d in reader.iter_decoded_messages(topics=["/state"])]
    first_state = decoded[0][1]
    assert list(first_state.name) == ["z1", "y1", "phi1", "z2", "y2", "phi2"]
    # log_time is the receive time, publish_time the send time (wall clock, ns).
    for m, _ in decoded[:50]:
        assert 0 <= m.log_time - m.publish_time < 1e9
        assert abs(m.log_time - time.time_ns()) < 3600e9


def test_metadata_record_and_yaml_agree_with_the_file(live_run):
    path, _ = live_run
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    contents = read_bag(path)
    assert contents.metadata == info  # the rosbag2 record written at close
    assert info["relative_file_paths"] == ["live_0.mcap"] and info["ros_distro"] == "jazzy"
    by_topic = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    for name, topic in contents.topics.items():
        meta = by_topic[name]
        assert meta["message_count"] == topic.message_count
        assert meta["topic_metadata"]["type"] == topic.type
        assert meta["topic_metadata"]["type_description_hash"] == type_hash(topic.type) == \
            topic.type_description_hash
        assert meta["topic_metadata"]["offered_qos_profiles"] == topic.offered_qos_profiles
    times = [m.log_time for m in contents.messages]
    assert info["starting_time"]["nanoseconds_since_epoch"] == min(times)
    assert info["duration"]["nanoseconds"] == max(times) - min(times)
    qos = {name: parse_qos_yaml(t.offered_qos_profiles)[0] for name, t in
           contents.topics.items()}
    assert (qos["/excitation"].reliability, qos["/excitation"].depth) == ("reliable", 2000)
    assert (qos["/state"].reliability, qos["/state"].depth) == ("reliable", 200)
    assert qos["/modal"].durability == "transient_local"
    # Every array layout obeys the stride rule (dim[0].stride = size0 x size1 = len(data),
    # dim[1].stride = size1), and a PSD row is plottable against the frequency row.
    for name in ("/psd", "/psd_exact", "/statistics"):
        dims, data = cdr.decode_float64_multi_array(contents.by_topic(name)[-1].data)
        (label0, size0, stride0), (label1, size1, stride1) = dims
        assert stride0 == size0 * size1 == len(data) and stride1 == size1, name
        assert size0 == len(label0.split("|"))
    dims, data = cdr.decode_float64_multi_array(contents.by_topic("/psd")[-1].data)
    table = data.reshape(dims[0][1], dims[1][1])
    assert dims[1][0] == "bin" and table[0, 0] == 0.0 and np.all(np.diff(table[0]) > 0)
    for name in ("/state", "/roof/imu", "/diagnostics"):
        schema = contents.schemas[contents.topics[name].type]
        assert "MSG: std_msgs/Header" in schema and "MSG: builtin_interfaces/Time" in schema


def test_live_payloads_are_the_offline_encoders_bytes_and_states_the_simulation(live_run):
    path, _ = live_run
    contents = read_bag(path)
    state = [m.data for m in contents.by_topic("/state")]
    run = read_run(path)
    stamps = [cdr.decode_joint_state(d).stamp_ns for d in state]
    again = cdr.JointStateBatch(STATE_NAMES, (6, 6, 6)).encode(
        stamps, run.state[:, :6], run.state[:, 6:12], run.effort)
    assert again == state  # exact wire bytes, zero padding
    tower = [m.data for m in contents.by_topic("/tower/accel")]
    linear, angular = body_accelerations(run.state, "tower")
    assert cdr.VectorPairBatch("building_tower_cg").encode(
        [cdr.decode_stamp(d) for d in tower], linear, angular) == tower
    roof = [m.data for m in contents.by_topic("/roof/imu")]
    r = run.imu["roof"]
    assert cdr.ImuBatch("building_roof").encode(
        [cdr.decode_stamp(d) for d in roof], r["orientation"], r["angular_velocity"],
        r["linear_acceleration"]) == roof
    exc = [m.data for m in contents.by_topic("/excitation")]
    exc_stamps = [cdr.decode_stamp(d) for d in exc]
    assert cdr.JointStateBatch(run.excitation_names, (8, 0, 0)).encode(
        exc_stamps, run.excitation) == exc
    modal = contents.by_topic("/modal")[0].data
    assert cdr.encode_string(cdr.decode_string(modal)) == modal  # padded to 4 bytes too
    offline = simulate(discretise(assemble(resolve(load_config())), 1 / RATE),
                       run.excitation[:, :6])
    scale = channel_scale(offline)
    np.testing.assert_allclose(run.state / scale, offline / scale, rtol=0, atol=1e-9)
    params = resolve(load_config())
    effort = reaction_model(params).forces(offline[:, :6], offline[:, 6:12],
                                           run.excitation[:, :6])
    force_scale = channel_scale(effort)
    np.testing.assert_allclose(run.effort / force_scale, effort / force_scale, rtol=0,
                               atol=1e-9)


def test_replay_drives_a_fresh_simulator_to_the_recorded_states(live_run, tmp_path):
    path, _ = live_run
    run = read_run(path)
    probe = Probe()
    box = probe.collect(JointState, "state")
    sim = NodeProcess("simulator", [("rate", RATE)], tmp_path)
    play = None
    try:
        assert probe.wait_for_publisher("state"), sim.log()
        play = NodeProcess("replay", [("file", path), ("topics", "['/excitation']"),
                                      ("rate", 2.0), ("wait_for_subscribers", 1),
                                      ("summary_file", tmp_path / "replay.json")], tmp_path)
        assert wait_for(lambda: len(box) >= len(run.state), 60), play.log()
        code = play.proc.wait(timeout=30)  # it exits when the log is played
        assert code == 0, play.log()
        stop_all(sim)
    finally:
        for n in (sim, play):
            if n is not None and n.proc.poll() is None:
                n.stop()
        probe.close()
    replayed = np.array([list(m.position) + list(m.velocity) + list(m.effort)
                         for _, m in box])
    assert [stamp_ns(m) for _, m in box] == [cdr.decode_stamp(m.data) for m in
                                             read_bag(path).by_topic("/state")]
    recorded = np.hstack([run.state[:, :12], run.effort])
    scale = channel_scale(recorded)
    np.testing.assert_allclose(replayed / scale, recorded / scale, rtol=0, atol=1e-9)
    summary = json.loads((tmp_path / "replay.json").read_text())
    assert summary["published"] == len(run.state) and summary["finished"]


def record_with_runner(tmp_path, name, *args):
    out = tmp_path / name
    proc = subprocess.run([sys.executable, "-m", "building_vibration", "run", "--duration",
                           "20", "--real-time-factor", "8", "--seed", "5", "--record-dir",
                           str(out), "--no-report", *args], env=node_environment(),
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (run_dir,) = out.iterdir()
    return read_bag(run_dir), proc.stdout


def test_two_seeded_faster_than_real_time_runs_record_identical_payloads(tmp_path):
    # The second run has the three nodes in one process (run --one-process): the same
    # nodes, so the same payloads, bit for bit.
    first, _ = record_with_runner(tmp_path, "a")
    second, out = record_with_runner(tmp_path, "b", "--one-process")
    assert "started pipeline" in out and "pipeline exited with status 0" in out, out
    assert "started simulator" not in out
    for topic in ("/excitation", "/state", "/roof/imu"):
        a = [m.data for m in first.by_topic(topic)]
        b = [m.data for m in second.by_topic(topic)]
        assert len(a) == 4000 and a == b, topic
    assert first.topics["/clock"].message_count > 0  # sim time: /clock is recorded
    assert cdr.decode_stamp(first.by_topic("/state")[0].data) == 0
    # The offline CLI with the same seed and configuration writes the same excitation
    # and, integrated by the block integrator, the same states to 1e-9.
    cli = [sys.executable, "-m", "building_vibration"]
    for cmd in (["excite", "--duration", "20", "--seed", "5", "--output",
                 str(tmp_path / "exc.mcap")],
                ["simulate", "--input", str(tmp_path / "exc.mcap"), "--output",
                 str(tmp_path / "run.mcap")]):
        proc = subprocess.run(cli + cmd, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
    offline = read_bag(tmp_path / "run.mcap")
    live_exc = [m.data for m in first.by_topic("/excitation")]
    assert [m.data for m in offline.by_topic("/excitation")][:4000] == live_exc
    live = np.array([np.concatenate(cdr.decode_joint_state(m.data)[3:])
                     for m in first.by_topic("/state")])
    off = np.array([np.concatenate(cdr.decode_joint_state(m.data)[3:])
                    for m in offline.by_topic("/state")])[:4000]
    scale = channel_scale(off)
    np.testing.assert_allclose(live / scale, off / scale, rtol=0, atol=1e-9)


def test_sigkill_loses_at_most_the_flush_interval_and_sigterm_finalises(tmp_path):
    flush = 0.5
    common = [("rate", RATE), ("record_directory", tmp_path), ("record_flush_interval", flush),
              ("record_chunk_size", 64 << 20)]  # only the flush interval closes chunks
    sim = NodeProcess("simulator", [("rate", RATE)], tmp_path)
    killed = NodeProcess("monitor", common + [("record_name", "killed")], tmp_path)
    termed = NodeProcess("monitor", common + [("record_name", "termed")], tmp_path)
    exc = None
    try:
        time.sleep(3.0)
        exc = NodeProcess("excitation", [("rate", RATE), ("duration", 60.0),
                                         ("wait_for_subscribers", 3)], tmp_path)
        # the wind's start-up takes seconds on a slow machine: 7 s from the first sample
        assert wait_for(lambda: STREAM_STARTED in exc.log(), 120), exc.log()
        time.sleep(7.0)
        killed.proc.send_signal(signal.SIGKILL)
        kill_ns = time.time_ns()
        assert killed.proc.wait(10) == -signal.SIGKILL
        termed.proc.send_signal(signal.SIGTERM)
        assert termed.proc.wait(20) == 0, termed.log()
        stop_all(exc, sim)
    finally:
        for n in (sim, killed, termed, exc):
            if n is not None and n.proc.poll() is None:
                n.stop()
    # SIGTERM: a complete file with its summary and metadata.yaml.
    with open(tmp_path / "termed" / "termed_0.mcap", "rb") as fh:
        assert make_reader(fh).get_summary() is not None
    assert (tmp_path / "termed" / "metadata.yaml").exists()
    # SIGKILL: no summary; recover keeps everything up to the last flush.
    source = tmp_path / "killed" / "killed_0.mcap"
    before = source.read_bytes()
    recover(source, tmp_path / "recovered")
    assert source.read_bytes() == before
    states = read_bag(tmp_path / "recovered").by_topic("/state")
    stamps = np.array([cdr.decode_stamp(m.data) for m in states])
    assert len(stamps) > 5 * RATE
    assert np.all(np.diff(stamps) == round(1e9 / RATE))  # nothing missing before the loss
    lost_s = (kill_ns - states[-1].log_time) / 1e9
    assert lost_s <= flush + 0.25, f"{lost_s:.3f} s lost"


def limit_file_size():
    limit = 1_500_000  # bytes: a write fault a few seconds into the recording
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))


def test_a_write_fault_stops_recording_reports_it_and_the_simulation_goes_on(tmp_path):
    probe = Probe()
    diag = probe.collect(DiagnosticArray, "/diagnostics", QoSProfile(depth=100))
    state = probe.collect(JointState, "state")
    sim = NodeProcess("simulator", [("rate", RATE), ("summary_file", tmp_path / "sim.json")],
                      tmp_path)
    mon = NodeProcess("monitor", [("rate", RATE), ("record_directory", tmp_path),
                                  ("record_name", "full"), ("publish_period", 0.5),
                                  ("record_chunk_size", 16384), ("record_compression", "none"),
                                  ("summary_file", tmp_path / "mon.json")], tmp_path,
                      preexec_fn=limit_file_size)
    exc = None
    try:
        time.sleep(3.0)
        exc = NodeProcess("excitation", [("rate", RATE), ("duration", 12.0),
                                         ("wait_for_subscribers", 2),
                                         ("summary_file", tmp_path / "exc.json")], tmp_path)

        def monitor_error():
            return [s for _, d in diag for s in d.status
                    if s.name.endswith("/monitor") and s.message.startswith("recording stopped")]

        assert wait_for(lambda: monitor_error(), 60), mon.log()
        at_fault = len(state)
        assert wait_for(lambda: (tmp_path / "exc.json").exists(), 60), exc.log()
        time.sleep(1.0)
        stop_all(exc, sim, mon)
    finally:
        for n in (sim, mon, exc):
            if n is not None and n.proc.poll() is None:
                n.stop()
        probe.close()
    status = monitor_error()[0]
    assert status.level == b"\x02"  # ERROR
    assert "File too large" in status.message
    assert len(state) > at_fault + RATE  # the simulation went on after the fault
    sim_summary = json.loads((tmp_path / "sim.json").read_text())
    assert sim_summary["steps"] == int(12.0 * RATE)
    mon_summary = json.loads((tmp_path / "mon.json").read_text())
    assert mon_summary["samples_received"] == int(12.0 * RATE)  # monitoring went on
    assert "File too large" in mon_summary["recording"]["error"]
    assert "Traceback" not in mon.log()
    saved = recover(tmp_path / "full", tmp_path / "saved")  # what was written is readable
    assert saved.topics["/state"].message_count > RATE


def test_an_unwritable_directory_is_reported_and_monitoring_goes_on(tmp_path):
    probe = Probe()
    diag = probe.collect(DiagnosticArray, "/diagnostics", QoSProfile(depth=100))
    mon = NodeProcess("monitor", [("rate", RATE), ("record_directory", "/proc/forbidden"),
                                  ("publish_period", 0.3)], tmp_path)
    try:
        assert wait_for(lambda: any(s.name.endswith("/monitor") for _, d in diag
                                    for s in d.status), 30), mon.log()
        assert mon.proc.poll() is None  # still running
        stop_all(mon)
    finally:
        if mon.proc.poll() is None:
            mon.stop()
        probe.close()
    status = next(s for _, d in diag for s in d.status if s.name.endswith("/monitor"))
    assert status.level == b"\x02"
    assert status.message.startswith("recording not started: cannot create /proc/forbidden")
    assert "recording not started" in mon.log() and "Traceback" not in mon.log()


def test_replay_skips_unknown_types_publishes_clock_and_refuses_nothing_to_play(tmp_path):
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    from building_vibration.bag import BagWriter
    path = tmp_path / "mixed"
    writer = BagWriter(path)
    writer.add_topic("/text", "std_msgs/msg/String", [])
    writer.add_topic("/thing", "my_pkg/msg/Thing", [], "", "int32 x\n")
    t0 = 1_700_000_000_000_000_000
    for k in range(50):
        writer.write("/text", cdr.encode_string(f"m{k}"), t0 + k * 20_000_000)
        writer.write("/thing", b"\x00\x01\x00\x00" + k.to_bytes(4, "little"),
                     t0 + k * 20_000_000)
    writer.close()
    only_unknown = tmp_path / "unknown"
    w2 = BagWriter(only_unknown)
    w2.add_topic("/thing", "my_pkg/msg/Thing", [], "", "int32 x\n")
    w2.write("/thing", b"\x00\x01\x00\x00\x01\x00\x00\x00", t0)
    w2.close()
    probe = Probe()
    texts = probe.collect(String, "/renamed", QoSProfile(depth=100))
    clocks = probe.collect(Clock, "/clock")
    play = NodeProcess("replay", [("file", path), ("remap", "['/text:=/renamed']"),
                                  ("clock", 100.0), ("wait_for_subscribers", 1)], tmp_path)
    try:
        assert play.proc.wait(timeout=60) == 0, play.log()
        time.sleep(0.3)
        refused = NodeProcess("replay", [("file", only_unknown)], tmp_path)
        assert refused.proc.wait(timeout=60) == 2
    finally:
        play.stop()
        probe.close()
    assert [m.data for _, m in texts] == [f"m{k}" for k in range(50)]
    assert "skipping /thing: message type 'my_pkg/msg/Thing' is not installed" in play.log()
    stamps = [c.clock.sec * 10 ** 9 + c.clock.nanosec for _, c in clocks]
    assert stamps and all(t0 <= s <= t0 + 49 * 20_000_000 for s in stamps)
    assert "no topic of" in refused.log() and "Traceback" not in refused.log()


@pytest.mark.skipif(not ROSBAG2_FILES.is_dir(), reason="rosbag2 test files not present")
@pytest.mark.parametrize("name, topics, msg_types", [
    ("talker", ["/topic"], ["std_msgs.msg:String"]),
    ("cdr_test", ["/test_topic", "/array_topic"], ["test_msgs.msg:BasicTypes",
                                                   "test_msgs.msg:Arrays"]),
])
def test_files_recorded_by_rosbag2_replay_with_their_recorded_content(tmp_path, name, topics,
                                                                      msg_types):
    import importlib
    recorded = read_bag(ROSBAG2_FILES / name)
    probe = Probe()
    boxes = {}
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    for topic, spec in zip(topics, msg_types):
        module, cls = spec.split(":")
        msg_type = getattr(importlib.import_module(module), cls)
        boxes[topic] = []
        probe.node.create_subscription(msg_type, topic, boxes[topic].append, qos, raw=True)
    play = NodeProcess("replay", [("file", ROSBAG2_FILES / name), ("rate", 4.0),
                                  ("topics", "[" + ",".join(f"'{t}'" for t in topics) + "]"),
                                  ("wait_for_subscribers", len(topics))], tmp_path)
    try:
        code = play.proc.wait(timeout=60)
    finally:
        play.stop()
        time.sleep(0.5)
        probe.close()
    assert code == 0, play.log()
    for topic in topics:
        expected = [m.data for m in recorded.by_topic(topic)]
        # Fast DDS may pad to 4 bytes: compare the CDR content.
        got = [bytes(b)[:len(e)] for b, e in zip(boxes[topic], expected)]
        assert len(boxes[topic]) == len(expected) and got == expected, (
            topic, len(boxes[topic]), len(expected),
            [k for k, (g, e) in enumerate(zip(got, expected)) if g != e][:5], play.log()[-1500:])
