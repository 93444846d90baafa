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
MCAP logs without ROS: CDR payloads, schemas, the rosbag2 layout, crash safety, recovery.

Every file written here is read back by independent readers (rosbags, mcap_ros2).
"""

import hashlib
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from building_vibration import cdr
from building_vibration.bag import BagError, BagWriteError, BagWriter, read_bag, recover
from building_vibration.msgdefs import (
    SEPARATOR,
    QosProfile,
    parse_qos_yaml,
    qos_yaml,
    schema_text,
    type_hash,
)
from building_vibration.recorder import Recorder, RecorderSettings

from helpers import ROSBAG2_FILES

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
NAMES = ["z1", "y1", "phi1", "z2", "y2", "phi2"]


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
stamps = st.integers(0, (2 ** 31 - 1) * 10 ** 9)


@settings(max_examples=60, deadline=None)
@given(stamp=stamps, names=st.lists(st.text(min_size=0, max_size=7),
                                                        max_size=5),
       values=st.lists(finite, max_size=5), frame=st.text(max_size=9))
def test_joint_state_payloads_are_decoded_by_rosbags_to_the_same_values(stamp, names, values,
                                                                        frame):
    data = cdr.encode_joint_state(stamp, names, values, values[::-1], [], frame)
    assert len(data) % 4 == 0 and data[:4] == cdr.ENCAPSULATION
    msg = TYPESTORE.deserialize_cdr(data, "sensor_msgs/msg/JointState")
    assert msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec == stamp
    assert list(msg.name) == names and msg.header.frame_id == frame
    np.testing.assert_array_equal(msg.position, values)
    np.testing.assert_array_equal(msg.velocity, values[::-1])
    assert len(msg.effort) == 0
    # rosbags' own serialiser gives the same bytes up to the transport's padding
    ours = cdr.decode_joint_state(TYPESTORE.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
    assert ours.names == names and ours.stamp_ns == stamp
    np.testing.assert_array_equal(ours.position, values)


@settings(max_examples=30, deadline=None)
@given(stamp=stamps, v=st.lists(finite, min_size=10, max_size=10),
       frame=st.text(max_size=20))
def test_imu_payloads_round_trip_through_rosbags(stamp, v, frame):
    data = cdr.encode_imu(stamp, frame, v[:4], v[4:7], v[7:10])
    msg = TYPESTORE.deserialize_cdr(data, "sensor_msgs/msg/Imu")
    assert msg.header.frame_id == frame
    assert [msg.orientation.x, msg.orientation.y, msg.orientation.z,
            msg.orientation.w] == v[:4]
    assert [msg.linear_acceleration.x, msg.linear_acceleration.y,
            msg.linear_acceleration.z] == v[7:10]
    decoded = cdr.decode_imu(data)
    assert decoded.stamp_ns == stamp and decoded.angular_velocity.tolist() == v[4:7]


def test_batches_give_the_bytes_of_single_encodes_and_decode_back(rng):
    n = 257
    stamps = rng.integers(0, 2 ** 60, n)
    q, dq, ddq = rng.normal(size=(3, n, 6))
    batch = cdr.JointStateBatch(NAMES, (6, 6, 6))
    payloads = batch.encode(stamps, q, dq, ddq)
    for k in (0, 100, n - 1):
        assert payloads[k] == cdr.encode_joint_state(int(stamps[k]), NAMES, q[k], dq[k],
                                                     ddq[k])
    got_stamps, arrays = batch.decode(payloads)
    np.testing.assert_array_equal(got_stamps, stamps)
    np.testing.assert_array_equal(arrays["effort"], ddq)
    imu = cdr.ImuBatch("building_roof")
    quat, gyro, acc = rng.normal(size=(n, 4)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    imus = imu.encode(stamps, quat, gyro, acc)
    assert imus[5] == cdr.encode_imu(int(stamps[5]), "building_roof", quat[5], gyro[5], acc[5])
    other = cdr.encode_joint_state(0, ["z1", "y1", "phi1", "z2", "y2", "phi3"], *q[:3])
    with pytest.raises(cdr.CdrError, match="differ from the expected layout"):
        batch.decode([payloads[0], other])


def test_truncated_and_foreign_payloads_are_refused_with_a_reason():
    good = cdr.encode_joint_state(1, NAMES, np.ones(6))
    with pytest.raises(cdr.CdrError, match="ends at byte"):
        cdr.decode_joint_state(good[:-9])
    with pytest.raises(cdr.CdrError, match="not a little-endian CDR payload"):
        cdr.decode_joint_state(b"\x00\x00\x00\x00" + good[4:])
    with pytest.raises(cdr.CdrError, match="bytes after the last field"):
        cdr.decode_string(cdr.encode_string("ab") + b"\x01\x02\x03\x04")
    assert cdr.decode_string(cdr.encode_string("abc" * 517)) == "abc" * 517
    with pytest.raises(cdr.CdrError, match="outside builtin_interfaces/Time"):
        cdr.encode_joint_state(2 ** 31 * 10 ** 9, NAMES, [])
    with pytest.raises(cdr.CdrError, match="outside builtin_interfaces/Time"):
        cdr.JointStateBatch(NAMES, (1, 0, 0)).encode([-2 ** 62], [[1.0]])


def test_schemas_carry_each_dependency_once_depth_first_and_parse():
    text = schema_text("sensor_msgs/msg/Imu")
    blocks = text.split(SEPARATOR + "\n")
    headers = [b.splitlines()[0] for b in blocks[1:]]
    assert headers == ["MSG: geometry_msgs/Quaternion", "MSG: geometry_msgs/Vector3",
                       "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    diag = schema_text("diagnostic_msgs/msg/DiagnosticArray")
    assert diag.count("MSG: std_msgs/Header") == 1 and diag.count("MSG: builtin_interfaces/"
                                                                  "Time") == 1
    assert type_hash("sensor_msgs/msg/JointState").startswith("RIHS01_")
    assert len(type_hash("sensor_msgs/msg/JointState")) == 7 + 64
    # The dependency blocks are valid message definitions (rosbags parses each).
    for block in blocks[1:]:
        name, _, body = block.partition("\n")
        pkg, typ = name[5:].split("/")
        assert f"{pkg}/msg/{typ}" in get_types_from_msg(body, f"{pkg}/msg/{typ}")


def test_qos_strings_round_trip_and_old_integer_enums_parse():
    profiles = [QosProfile(depth=7, reliability="best_effort"),
                QosProfile(depth=1, durability="transient_local")]
    text = qos_yaml(profiles)
    assert "deadline: {sec: 9223372036, nsec: 854775807}" in text
    assert parse_qos_yaml(text) == profiles
    old = ("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline:\n"
           "    sec: 0\n    nsec: 0\n  liveliness: 1\n")
    (p,) = parse_qos_yaml(old)
    assert (p.history, p.depth, p.reliability, p.durability) == ("unknown", 0, "reliable",
                                                                  "transient_local")
    assert parse_qos_yaml("") == []
    with pytest.raises(ValueError, match="reliability"):
        parse_qos_yaml("- {reliability: sometimes}")


def write_example(path, n=500, **kwargs):
    writer = BagWriter(path, **kwargs)
    writer.add_topic("/state", "sensor_msgs/msg/JointState", [QosProfile(depth=200)])
    writer.add_topic("/roof/imu", "sensor_msgs/msg/Imu", [QosProfile()])
    rng = np.random.default_rng(3)
    q = rng.normal(size=(n, 6))
    t0 = 1_700_000_000_000_000_000
    for k in range(n):
        t = t0 + k * 5_000_000
        writer.write("/state", cdr.encode_joint_state(k * 5_000_000, NAMES, q[k]), t, t - 10)
        writer.write("/roof/imu", cdr.encode_imu(k * 5_000_000, "building_roof",
                                                 [0, 0, 0, 1], [k, 0, 0], [0, 0, 9.8]), t + 1)
    return writer, q, t0


def test_a_run_directory_is_read_completely_by_rosbags_and_mcap_ros2(tmp_path):
    writer, q, t0 = write_example(tmp_path / "run", compression="lz4")
    writer.close()
    meta = yaml.safe_load((tmp_path / "run" / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == 1000 and info["relative_file_paths"] == ["run_0.mcap"]
    assert info["duration"]["nanoseconds"] == 499 * 5_000_000 + 1
    assert info["starting_time"]["nanoseconds_since_epoch"] == t0
    by_name = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert by_name["/state"]["message_count"] == 500
    assert by_name["/state"]["topic_metadata"]["type_description_hash"] == \
        type_hash("sensor_msgs/msg/JointState")
    assert parse_qos_yaml(by_name["/state"]["topic_metadata"]["offered_qos_profiles"])[0] \
        .depth == 200
    for source in (tmp_path / "run", tmp_path / "run" / "run_0.mcap"):
        with AnyReader([source]) as reader:
            assert {c.topic: c.msgcount for c in reader.connections} == {"/state": 500,
                                                                         "/roof/imu": 500}
            states = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                      if c.topic == "/state"]
        np.testing.assert_array_equal([s.position for s in states], q)
    with open(tmp_path / "run" / "run_0.mcap", "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == "ros2" and summary.statistics.message_count == 1000
        assert summary.chunk_indexes and all(c.compression == "lz4"
                                             for c in summary.chunk_indexes)
        for channel in summary.channels.values():
            assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert channel.message_encoding == "cdr"
        records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert len(records) == 2  # at open and at close; the last is complete
        last = yaml.safe_load(records[-1].metadata["serialized_metadata"])
        assert last == info
        imus = [(m.log_time, m.publish_time, d.angular_velocity.x)
                for _, _, m, d in reader.iter_decoded_messages(topics=["/roof/imu"])]
    assert imus[3] == (t0 + 3 * 5_000_000 + 1, t0 + 3 * 5_000_000 + 1, 3.0)


def test_splits_by_size_and_duration_list_every_file(tmp_path):
    writer, _, _ = write_example(tmp_path / "by_size", n=2000, split_size=60_000,
                                 chunk_size=16_384)
    writer.close()
    files = sorted(p.name for p in (tmp_path / "by_size").glob("*.mcap"))
    assert len(files) >= 3
    info = yaml.safe_load((tmp_path / "by_size" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]
    assert sorted(info["relative_file_paths"]) == files
    assert sum(f["message_count"] for f in info["files"]) == 4000
    with AnyReader([tmp_path / "by_size"]) as reader:
        assert sum(c.msgcount for c in reader.connections) == 4000
    writer, _, _ = write_example(tmp_path / "by_time", n=2000, split_duration=2.0)
    writer.close()
    info = yaml.safe_load((tmp_path / "by_time" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]
    assert [f["message_count"] for f in info["files"]] == [800, 800, 800, 800, 800]
    assert len(read_bag(tmp_path / "by_time").messages) == 4000


def test_an_existing_directory_or_file_is_never_overwritten(tmp_path):
    (tmp_path / "taken").mkdir()
    with pytest.raises(BagWriteError, match="exists already"):
        BagWriter(tmp_path / "taken")
    (tmp_path / "x.mcap").write_bytes(b"keep")
    with pytest.raises(BagWriteError, match="exists already"):
        BagWriter(tmp_path / "x.mcap")
    assert (tmp_path / "x.mcap").read_bytes() == b"keep"
    with pytest.raises(BagError, match="compression 'bzip2'"):
        BagWriter(tmp_path / "new", compression="bzip2")


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_a_killed_recording_loses_at_most_the_flush_interval_and_recovers(tmp_path):
    clock = FakeClock()
    writer = BagWriter(tmp_path / "live", flush_interval=1.0, clock=clock)
    writer.add_topic("/state", "sensor_msgs/msg/JointState", [QosProfile()])
    for k in range(1000):  # 100 messages per second of the fake clock
        clock.now = k / 100
        writer.write("/state", cdr.encode_joint_state(k, NAMES, [k] * 6), 10 ** 9 + k, k)
    # SIGKILL now: the file is what the disk holds, no summary, no final metadata.
    killed = tmp_path / "killed.mcap"
    shutil.copyfile(writer.paths[0], killed)
    before = sha(killed)
    with pytest.raises(Exception):
        with open(killed, "rb") as fh:
            make_reader(fh).get_summary().statistics  # a seeking reader fails on it
    contents = recover(killed, tmp_path / "recovered")
    assert sha(killed) == before  # the input is only read
    got = read_bag(tmp_path / "recovered")
    stamps = [cdr.decode_joint_state(m.data).stamp_ns for m in got.messages]
    assert stamps == list(range(len(stamps)))  # in order, none missing
    assert len(stamps) >= 1000 - 100 - 1  # at most one flush interval (100 messages) lost
    assert contents.problems  # it says where reading stopped
    with AnyReader([tmp_path / "recovered"]) as reader:
        assert reader.connections[0].msgcount == len(stamps)
        assert reader.connections[0].msgtype == "sensor_msgs/msg/JointState"


def test_recover_refuses_garbage_and_an_existing_output(tmp_path):
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"\x89MCAX" + bytes(range(256)) * 10)
    with pytest.raises(BagError, match="not an MCAP file"):
        recover(garbage, tmp_path / "out")
    writer, _, _ = write_example(tmp_path / "ok")
    writer.close()
    with pytest.raises(BagError, match="exists already"):
        recover(tmp_path / "ok", tmp_path / "ok")
    with pytest.raises(BagError, match="no such file"):
        recover(tmp_path / "missing.mcap", tmp_path / "out2")


def test_a_corrupt_chunk_is_skipped_with_a_reason_and_the_rest_recovered(tmp_path):
    writer, _, _ = write_example(tmp_path / "run", n=3000, chunk_size=8192, compression="none")
    writer.close()
    data = bytearray((tmp_path / "run" / "run_0.mcap").read_bytes())
    data[len(data) // 2:len(data) // 2 + 64] = b"\xff" * 64
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(bytes(data))
    contents = recover(broken, tmp_path / "fixed")
    assert contents.problems
    total = len(read_bag(tmp_path / "fixed").messages)
    assert 1000 < total < 6000


class FailingStream:
    """A file object whose writes fail with ENOSPC after a byte budget (a full disk)."""

    def __init__(self, inner, budget):
        self.inner, self.budget = inner, budget

    def write(self, data):
        self.budget -= len(data)
        if self.budget < 0:
            raise OSError(28, "No space left on device")
        return self.inner.write(data)

    def __getattr__(self, name):
        return getattr(self.inner, name)


def test_a_full_disk_stops_recording_with_a_reason_and_keeps_what_was_flushed(tmp_path):
    clock = FakeClock()
    rec = Recorder(RecorderSettings(directory=str(tmp_path), name="full", flush_interval=1.0,
                                    chunk_size=4096))
    rec.writer._clock = clock
    first = [cdr.encode_joint_state(k, NAMES, [k] * 6) for k in range(2000)]
    for k, data in enumerate(first[:300]):
        clock.now = k / 100
        assert rec.write("/state", "sensor_msgs/msg/JointState", data, k, k)
    rec.tick()
    rec.writer._stream = FailingStream(rec.writer._stream, 20_000)
    rec.writer._writer._Writer__stream = rec.writer._stream
    results = [rec.write("/state", "sensor_msgs/msg/JointState", d, k, k)
               for k, d in enumerate(first[300:], 300)]
    assert not all(results) and "No space left on device" in rec.error
    assert rec.dropped == results.count(False)
    rec.close()  # no exception: the fault is reported, not raised
    saved = recover(tmp_path / "full", tmp_path / "saved")
    assert 300 <= sum(t.message_count for t in saved.topics.values()) < 2000


@pytest.mark.skipif(not ROSBAG2_FILES.is_dir(), reason="rosbag2 test files not present")
def test_files_written_by_rosbag2_read_with_their_qos_and_types():
    talker = read_bag(ROSBAG2_FILES / "talker")
    assert talker.topics["/topic"].type == "std_msgs/msg/String"
    assert len(talker.by_topic("/topic")) == 10
    assert parse_qos_yaml(talker.topics["/topic"].offered_qos_profiles)[0].reliability == \
        "reliable"
    texts = [cdr.decode_string(m.data) for m in talker.by_topic("/topic")]
    assert texts == [f"Hello, world! {k}" for k in range(10)]
    cdr_test = read_bag(ROSBAG2_FILES / "cdr_test")
    assert {t: i.message_count for t, i in cdr_test.topics.items()} == {
        "/test_topic": 3, "/array_topic": 4}


@pytest.fixture(scope="module")
def small_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("small")
    writer, _, _ = write_example(d / "run", n=300, chunk_size=4096)
    writer.close()
    return (d / "run" / "run_0.mcap").read_bytes()


@settings(max_examples=80, deadline=None)
@given(cut=st.floats(0.0, 1.0), noise=st.binary(min_size=0, max_size=64))
def test_truncated_or_garbled_files_give_messages_or_a_reason_never_a_crash(
        small_file, tmp_path_factory, cut, noise):
    data = small_file[:max(8, int(cut * len(small_file)))] + noise
    path = tmp_path_factory.mktemp("cut") / "cut.mcap"
    path.write_bytes(data)
    try:
        contents = read_bag(path)
    except BagError as exc:
        assert str(exc)
        return
    stamps = [cdr.decode_stamp(m.data) for m in contents.by_topic("/state")]
    assert stamps == sorted(stamps) and len(stamps) <= 300
    if len(data) < len(small_file):
        assert not contents.complete or len(stamps) == 300


def _batched_run(directory, batches, many: bool):
    """A run of two topics written message by message or a batch at a time."""
    writer = BagWriter(directory, compression="zstd", chunk_size=1024, flush_interval=0.0,
                       clock=lambda: 0.0)
    writer.add_topic("/state", "sensor_msgs/msg/JointState")
    writer.add_topic("/roof/imu", "sensor_msgs/msg/Imu")
    for topic, payloads, log_time, publish_time in batches:
        if many:
            writer.write_many(topic, payloads, log_time, publish_time)
        else:
            for data in payloads:
                writer.write(topic, data, log_time, publish_time)
    writer.close()
    return (directory / f"{directory.name}_0.mcap").read_bytes()


def test_a_batch_written_at_once_is_the_same_file_as_its_messages_one_by_one(tmp_path,
                                                                            monkeypatch):
    from building_vibration import bag
    rng = np.random.default_rng(12)
    batches, t = [], 1_700_000_000_000_000_000
    for k in range(60):  # sizes 0..36 and payloads up to 900 bytes: chunks close mid-batch
        topic = ("/state", "/roof/imu")[k % 2]
        payloads = [rng.bytes(int(rng.integers(1, 900))) for _ in range(k * 7 % 37)]
        t += int(rng.integers(-2_000, 5_000_000))  # also out of order
        batches.append((topic, payloads, t, t - 1_000 * k))
    one = _batched_run(tmp_path / "a" / "run", batches, many=False)
    many = _batched_run(tmp_path / "b" / "run", batches, many=True)
    assert many == one
    # the private parts of mcap's writer it uses are there (else it falls back, below)
    probe = BagWriter(tmp_path / "c" / "run")
    assert bag._fast_writer_parts(probe._writer) is not None
    probe.close()
    monkeypatch.setattr(bag, "_fast_writer_parts", lambda writer: None)
    assert _batched_run(tmp_path / "d" / "run", batches, many=True) == one
    contents = read_bag(tmp_path / "b" / "run")
    assert [len(contents.by_topic(t)) for t in ("/state", "/roof/imu")] == [
        sum(len(b[1]) for b in batches if b[0] == t) for t in ("/state", "/roof/imu")]
    with AnyReader([tmp_path / "b" / "run"]) as reader:
        assert sum(c.msgcount for c in reader.connections) == sum(len(b[1]) for b in batches)


def test_the_recorder_writes_a_batch_at_once_and_counts_it(tmp_path):
    recorder = Recorder(RecorderSettings(directory=str(tmp_path), name="run"))
    payloads = [bytes([k]) * 40 for k in range(25)]
    assert recorder.write_many("/state", "sensor_msgs/msg/JointState", payloads, 10, 9)
    assert recorder.write_many("/state", "sensor_msgs/msg/JointState", [], 11, 11)
    assert recorder.written == 25 and recorder.dropped == 0
    recorder.writer.close()
    messages = read_bag(tmp_path / "run").by_topic("/state")
    assert [m.data for m in messages] == payloads and {m.log_time for m in messages} == {10}
    # once stopped, a batch is dropped whole and counted
    recorder.error = "disk full"
    assert not recorder.write_many("/state", "sensor_msgs/msg/JointState", payloads, 12, 12)
    assert recorder.dropped == 25


def test_interleaved_offline_writes_are_the_file_of_message_by_message_writes(tmp_path,
                                                                             monkeypatch):
    from building_vibration import bag
    rng = np.random.default_rng(13)
    n = 700
    log_times = [1_000_000_000 + 5_000_000 * k for k in range(n)]
    streams = [(topic, [rng.bytes(int(rng.integers(20, 300))) for _ in range(n)])
               for topic in ("/state", "/roof/imu")]

    def run(name, how):
        writer = BagWriter(tmp_path / name / "run", chunk_size=2048, flush_interval=0.0)
        writer.add_topic("/state", "sensor_msgs/msg/JointState")
        writer.add_topic("/roof/imu", "sensor_msgs/msg/Imu")
        if how == "one by one":
            for k, t in enumerate(log_times):
                for topic, payloads in streams:
                    writer.write(topic, payloads[k], t)
        else:
            writer.write_interleaved([(t, p[:300]) for t, p in streams], log_times[:300])
            writer.write_interleaved([(t, p[300:]) for t, p in streams], log_times[300:])
        writer.close()
        return (tmp_path / name / "run" / "run_0.mcap").read_bytes()

    one = run("a", "one by one")
    assert run("b", "interleaved") == one
    monkeypatch.setattr(bag, "_fast_writer_parts", lambda writer: None)
    assert run("c", "interleaved") == one


def _chunks(file):
    with open(file, "rb") as fh:
        for index in make_reader(fh).get_summary().chunk_indexes:
            fh.seek(index.chunk_start_offset)
            yield fh.read(index.chunk_length)


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_chunks_of_messages_are_read_at_fixed_offsets_as_mcap_reads_them(tmp_path,
                                                                         compression,
                                                                         monkeypatch):
    from mcap.records import Message

    from building_vibration import bag
    writer, _, _ = write_example(tmp_path / "run", n=3000, chunk_size=8192,
                                 compression=compression)
    writer.close()
    ours = tmp_path / "run" / "run_0.mcap"
    files = [ours] + ([ROSBAG2_FILES / "talker" / "talker.mcap",
                       ROSBAG2_FILES / "cdr_test" / "cdr_test_0.mcap"]
                      if ROSBAG2_FILES.is_dir() else [])
    for file in files:
        counts = {"fast": 0, "mcap": 0}
        for raw in _chunks(file):
            by_mcap = bag._mcap_chunk_records(raw)
            fast = bag._message_chunk(raw)
            if fast is None:
                counts["mcap"] += 1  # only a chunk that holds more than messages
                assert not all(isinstance(r, Message) for r in by_mcap), file
            else:
                counts["fast"] += 1
                assert fast == by_mcap and fast, file
        if file == ours:  # the schemas and channels are in the first chunk only
            assert counts["mcap"] == 1 and counts["fast"] > 10, counts
    # cut chunks are left to mcap's reader (which refuses them); garbled ones too, or they
    # read as mcap reads them (a chunk without a CRC: mcap cannot tell either)
    raw = list(_chunks(ours))[3]
    for bad in (raw[:-1], raw[:40], b"\x05" + raw[1:]):
        assert bag._message_chunk(bad) is None
    crc = struct.unpack_from("<I", raw, 33)[0]
    assert crc != 0  # mcap's writer stores the CRC of the uncompressed records
    for at in (len(raw) - 3, 60, 200):
        bad = raw[:at] + bytes([raw[at] ^ 0xFF]) + raw[at + 1:]
        assert bag._message_chunk(bad) is None, at
        with pytest.raises(bag._READ_ERRORS):
            bag._mcap_chunk_records(bad)
    # the whole file reads the same without the fast path
    fast = read_bag(tmp_path / "run")
    monkeypatch.setattr(bag, "_message_chunk", lambda raw: None)
    assert read_bag(tmp_path / "run").messages == fast.messages and len(fast.messages) == 6000
