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
The batched excitation link and the pre-serialised per-sample messages.

No ROS, but for the comparisons with rclpy's own serialisation (skipped without it).
"""

import threading
import time

import numpy as np
import pytest

from building_vibration.cdr import CdrError, encode_joint_state
from building_vibration.config import load_config
from building_vibration.link import (
    AUTO_BATCH_MAX,
    MAX_BATCH,
    STEP_COLUMNS,
    BatchCollector,
    ExcitationPayloads,
    InProcessLink,
    InputReader,
    QueuedReader,
    StepPayloads,
    decode_batch,
    encode_batch,
    encode_batches,
    excitation_batch,
    link_batch,
    link_parameters,
)
from building_vibration.parameters import resolve
from building_vibration.simulation import LiveSimulation
from building_vibration.streaming import Pacer
from building_vibration.structure import INPUT_NAMES
from building_vibration.topics import (
    ACCEL_FRAMES,
    EXCITATION_CHANNELS,
    IMU_FRAMES,
    STATE_NAMES,
    TOPICS,
)

RATE = 200.0
DT_NS = 5_000_000


def excitation_rows(n, seed=0):
    rng = np.random.default_rng(seed)
    rows = np.zeros((n, len(EXCITATION_CHANNELS)))
    rows[:, 0:4] = 1e-3 * rng.normal(size=(n, 4))
    rows[:, 4] = 1e6 * rng.normal(size=n)
    rows[:, 5] = 1e8 * rng.normal(size=n)
    rows[:, 6:] = rng.normal(size=(n, 2))
    return rows


def test_a_batch_round_trips_exactly_and_the_defaults_follow_the_real_time_factor():
    stamps = 1_797_000_000_123_456_789 + np.arange(10, dtype=np.int64) * DT_NS
    rows = excitation_rows(10)
    got_stamps, names, got = decode_batch(encode_batch(stamps, EXCITATION_CHANNELS, rows))
    assert got_stamps.tolist() == stamps.tolist()  # wall-clock stamps to the nanosecond
    assert names == list(EXCITATION_CHANNELS)
    assert np.array_equal(got, rows)
    # off real time a batch is 10 ms of wall time (rate x factor / 100), 10 to 1000
    assert [link_batch(200.0, rtf) for rtf in (1.0, 0.5, 5.0, 5.5, 20.0, 50.0, 75.0)] == \
        [1, 10, 10, 11, 40, 100, 150]
    # at most the 200 messages the per-sample publishers keep; given, up to MAX_BATCH
    assert (link_batch(1000.0, 1000.0), link_batch(200.0, 20.0, 1), link_batch(1e3, 1.0, 7),
            link_batch(200.0, 50.0, MAX_BATCH)) == (AUTO_BATCH_MAX, 1, 7, MAX_BATCH)
    assert AUTO_BATCH_MAX == TOPICS["state"].qos.depth
    # the excitation node's batch 0: in real time the samples of 50 ms (for the monitor),
    # else the link's
    assert [excitation_batch(200.0, rtf) for rtf in (1.0, 0.5, 50.0)] == [10, 10, 100]
    assert [excitation_batch(rate, 1.0) for rate in (50.0, 1000.0, 5000.0)] == [10, 50, 200]


@pytest.mark.parametrize("payload, words", [
    (encode_joint_state(0, ["a", "b"], [1.0, 2.0, 3.0, 4.0]), "offsets"),  # no offsets
    (encode_joint_state(0, ["a", "b"], [1.0, 2.0, 3.0], (), [0.0, 1.0]), "positions"),
    (encode_joint_state(0, ["a"], [1.0, 2.0], [1.0], [0.0, 1.0]), "velocities"),
    (encode_joint_state(0, [], [], (), [0.0]), "0 names"),
    (encode_joint_state(0, ["a"], [1.0, 2.0], (), [0.0, 0.5]), "whole, increasing"),
    (encode_joint_state(0, ["a"], [1.0, 2.0], (), [0.0, 0.0]), "whole, increasing"),
    (encode_joint_state(0, ["a"], [1.0, 2.0], (), [1.0, 2.0]), "from 0"),
    (encode_joint_state(0, ["a"], [1.0, 2.0], (), [0.0, np.nan]), "whole, increasing"),
    (encode_joint_state(0, ["a"], [1.0, 2.0], (), [0.0, 1e300]), "whole, increasing"),
    (encode_joint_state(0, ["a"], [1.0] * (MAX_BATCH + 1), (),
                        np.arange(MAX_BATCH + 1.0)), "1 to 1000"),
    (b"\x00\x01\x00\x00garbage", "JointState"),
])
def test_what_is_not_a_batch_is_refused_with_its_reason(payload, words):
    with pytest.raises(CdrError, match=words):
        decode_batch(payload)


def test_a_batch_of_too_many_samples_or_of_stamps_that_do_not_increase_is_not_encoded():
    with pytest.raises(CdrError, match="1 to 1000"):
        encode_batch(np.arange(MAX_BATCH + 1), ["a"], np.zeros((MAX_BATCH + 1, 1)))
    with pytest.raises(CdrError, match="increasing"):
        encode_batch([5, 5], ["a"], np.zeros((2, 1)))
    with pytest.raises(CdrError, match="1 to 1000 samples"):
        encode_batch([], ["a"], np.zeros((0, 1)))


def step_rows(steps):
    """The per-sample path's StepOutputs as rows of STEP_COLUMNS (what its messages carry)."""
    rows = []
    for s in steps:
        row = [*s.y[:12], *s.effort]
        for body in ACCEL_FRAMES:
            linear, angular = s.accel[body]
            row += [linear[1], linear[2], angular[0]]
        for name in IMU_FRAMES:
            force, gyro, quat = s.imu[name]
            row += [*force, gyro[0], quat[0], quat[3]]
        rows.append(row)
    return np.array([s.stamp_ns for s in steps], dtype=np.int64), np.array(rows)


def simulation():
    return LiveSimulation(resolve(load_config()), RATE, np.zeros(12), max_gap=1.0)


@pytest.mark.parametrize("size", [7, 1])
def test_batches_give_the_states_of_the_per_sample_link_exactly(size):
    # Including what the synchroniser does inside a batch: a gap filled (sample 23 and
    # 24 missing), a non-finite sample refused, a stamp that does not advance refused.
    # Size 1: one sample a message, whose one step takes the simulator's one-step path
    # (LiveSimulation._one_step) unless it fills a gap (three steps at once).
    n = 200
    stamps = np.arange(n, dtype=np.int64) * DT_NS + 10 ** 9
    rows = excitation_rows(n, seed=4)
    keep = np.ones(n, dtype=bool)
    keep[[23, 24]] = False
    rows[57, 4] = np.nan
    rows[131, 5] = 2e15  # beyond the physical bound of M_W (checked for a batch at once)
    stamps, rows = stamps[keep], rows[keep]
    stamps[98] = stamps[97]  # the first of a batch (a batch itself must increase)
    single, batched = simulation(), simulation()
    expected, refused = [], 0
    for stamp, row in zip(stamps, rows):
        try:
            expected += single.accept(int(stamp), EXCITATION_CHANNELS, row)
        except Exception:
            refused += 1
    got, tables, reasons = [], [], []
    for i in range(0, len(stamps), size):  # batches of 7 straddle every event above
        steps, table, no = batched.accept_batch(*decode_batch(encode_batch(
            stamps[i:i + size], EXCITATION_CHANNELS, rows[i:i + size])))
        got += steps.tolist()
        tables.append(table)
        reasons += no
    # 23, 24 missing, 57 refused (NaN), 100 refused (its stamp repeats 99's), 131 refused
    # (range): all five filled by interpolation, so every slot is integrated once
    assert refused == len(reasons) == 3 and single.sync.filled == batched.sync.filled == 5
    assert [r.kind for r in reasons] == ["non_finite", "stamp", "range"]
    assert got == [s.stamp_ns for s in expected]
    assert got == (10 ** 9 + np.arange(n) * DT_NS).tolist()
    table, (_, reference) = np.vstack(tables), step_rows(expected)
    assert table.shape == (n, len(STEP_COLUMNS))
    assert np.array_equal(table[:, :12], reference[:, :12])  # the states: bit for bit
    # the outputs computed for the whole batch at once: to rounding
    scale = np.maximum(np.max(np.abs(reference), axis=0), 1e-300)  # a column may be all 0
    assert np.max(np.abs(table - reference) / scale) <= 1e-12
    assert batched.summary()["rejected_by_reason"] == single.summary()["rejected_by_reason"]


def test_the_one_step_outputs_equal_the_table_of_many_steps_at_large_angles_too():
    # _one_step (and _many_steps) take the linear columns from a matrix and rotate the IMUs:
    # against step_table at random states with rocking angles up to 1 rad, where the
    # rotation's nonlinearity is large, and at rest (+g on z, quaternion w = 1).
    sim, rng = simulation(), np.random.default_rng(12)
    y = rng.normal(size=(40, 18)) * np.r_[[1e-2] * 6, [1e-1] * 6, [1.0] * 6]
    y[:, [2, 5]] = rng.uniform(-1.0, 1.0, size=(40, 2))
    u = rng.normal(size=(40, 6)) * [1e-2, 1e-1, 1e-2, 1e-1, 1e6, 1e8]
    y[0], u[0] = 0.0, 0.0
    table = sim.step_table(y, u)
    one = np.array([sim._one_step(y[i], u[i]) for i in range(len(y))])
    scale = np.maximum(np.max(np.abs(table), axis=0), 1e-300)
    assert np.max(np.abs(one - table) / scale) <= 1e-13
    # and the same for many steps at once (a batch: LiveSimulation._many_steps)
    assert np.max(np.abs(sim._many_steps(y, u) - table) / scale) <= 1e-13
    rest = dict(zip(STEP_COLUMNS, one[0]))
    assert rest["roof_force_z"] == pytest.approx(9.80665) and rest["roof_quat_w"] == 1.0
    assert not np.allclose(table[1:, STEP_COLUMNS.index("roof_force_z")], 9.80665,
                           atol=0.1)  # the angles are large enough to matter


def test_an_unreadable_batch_is_counted_as_a_rejected_layout():
    sim = simulation()
    exc = sim.refuse_message("not a batch")
    assert exc.kind == "layout" and sim.sync.rejected == 1


class Rows:
    """A SampleSource stand-in: numbered rows in blocks."""

    channels = list(EXCITATION_CHANNELS)

    def __init__(self):
        self.k = 0

    def block(self, n):
        out = np.arange(self.k, self.k + n, dtype=float)[:, None] * np.ones(8)
        self.k += n
        return out


@pytest.mark.parametrize("batch", [1, 3, 10])
def test_the_pacer_hands_every_sample_once_in_order_in_groups(batch):
    got, groups = [], []

    def emit(k, rows):
        rows = np.atleast_2d(rows)
        groups.append(len(rows))
        assert rows[0, 0] == k
        got.extend(rows[:, 0])

    pacer = Pacer(0.0, chunk=2)
    assert pacer.run(Rows(), emit, threading.Event(), 95, batch)
    assert got == list(range(95)) and pacer.published == 95
    assert max(groups) == batch and sum(groups) == 95
    assert all(g == batch for g in groups[:-1])


def test_a_busy_waiting_pacer_never_sleeps_and_hands_each_sample_when_due(monkeypatch):
    """busy_wait: the clock read (yielding between readings), no sleep; nothing early."""
    import building_vibration.streaming as streaming

    def no_sleep(_):
        raise AssertionError("slept")

    yields = []
    monkeypatch.setattr(streaming.time, "sleep", no_sleep)
    monkeypatch.setattr(streaming, "_yield", lambda: yields.append(1))
    period, start, got = 0.002, time.monotonic() + 0.01, []

    def emit(k, row):
        got.append((k, row[0], time.monotonic() - (start + k * period)))

    pacer = Pacer(period, chunk=4)
    assert pacer.run(Rows(), emit, threading.Event(), 50, start=start, busy_wait=True)
    assert [k for k, _, _ in got] == list(range(50)) == [int(v) for _, v, _ in got]
    assert min(late for _, _, late in got) >= 0.0  # none handed over before it is due
    assert len(yields) > 50  # it waited by reading the clock, many times a period
    with pytest.raises(AssertionError, match="slept"):  # the default sleeps
        Pacer(period, chunk=4).run(Rows(), emit, threading.Event(), 3,
                                   start=time.monotonic() + 0.01)


# -- the pre-serialised messages against rclpy's own serialisation --------------------------
def _rclpy():
    pytest.importorskip("rclpy", reason="rclpy is not importable")
    from rclpy.serialization import deserialize_message, serialize_message
    return serialize_message, deserialize_message


def _same_message(ours, theirs, kind):
    # The same fields.  Not the same bytes: rclpy leaves its alignment padding
    # uninitialised and its serialiser's buffer may run past the payload (Fast DDS sends
    # what cdr.py writes, tested against live recordings in test_recording).
    _, deserialize = _rclpy()
    assert deserialize(ours, kind) == deserialize(theirs, kind)


def documented_messages(step):
    """The messages of one step as the README's topic table describes them (rclpy)."""
    from geometry_msgs.msg import AccelStamped
    from sensor_msgs.msg import Imu, JointState

    from building_vibration.nodes.common import to_time
    stamp = to_time(step.stamp_ns)
    state = JointState(name=list(STATE_NAMES), position=step.y[:6].tolist(),
                       velocity=step.y[6:12].tolist(), effort=step.effort.tolist())
    state.header.stamp = stamp
    out = {"state": state}
    for body, frame in ACCEL_FRAMES.items():
        msg = AccelStamped()
        msg.header.stamp, msg.header.frame_id = stamp, frame
        linear, angular = step.accel[body]
        msg.accel.linear.y, msg.accel.linear.z = float(linear[1]), float(linear[2])
        msg.accel.angular.x = float(angular[0])
        out[f"{body}/accel"] = msg
    for name, frame in IMU_FRAMES.items():
        msg = Imu()
        msg.header.stamp, msg.header.frame_id = stamp, frame
        force, gyro, quat = step.imu[name]
        msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = \
            (float(v) for v in force)
        msg.angular_velocity.x = float(gyro[0])
        msg.orientation.x, msg.orientation.w = float(quat[0]), float(quat[3])
        out[f"{name}/imu"] = msg
    return out


def test_the_step_payloads_are_the_documented_messages_and_go_only_to_topics_read():
    serialize, deserialize = _rclpy()
    from building_vibration.nodes.step_messages import StepPublishers

    sim = simulation()
    rows = excitation_rows(30, seed=8)
    steps = []
    for k, row in enumerate(rows):
        steps += sim.accept(10 ** 9 + k * DT_NS, EXCITATION_CHANNELS, row)
    reference = step_rows(steps)[1]
    scale = np.maximum(np.max(np.abs(reference), axis=0), 1e-300)
    table = sim.step_table(np.array([s.y for s in steps]), rows[:, :6])
    assert np.max(np.abs(table - reference) / scale) <= 1e-12
    payloads = StepPayloads().encode(*step_rows(steps))
    assert set(payloads) == {"state", "roof/imu", "foundation/imu", "foundation/accel",
                             "tower/accel"}
    for k, step in enumerate(steps):
        for topic, msg in documented_messages(step).items():
            _same_message(payloads[topic][k], serialize(msg), type(msg))

    class Node:  # stands in for the simulator node: two of the topics have a reader
        sent: dict = {}

        def create_publisher(self, kind, topic, qos, qos_overriding_options=None):
            sent = self.sent.setdefault(topic, [])

            class Pub:
                def get_subscription_count(self):
                    return int(topic in ("state", "roof/imu"))

                def publish(self, data):
                    sent.append(data)
            return Pub()

    node = Node()
    StepPublishers(node).publish_rows(*step_rows(steps), StepPayloads())
    assert {t: len(v) for t, v in node.sent.items()} == {
        "state": 30, "roof/imu": 30, "foundation/imu": 0, "foundation/accel": 0,
        "tower/accel": 0}
    assert node.sent["state"] == payloads["state"]


def test_the_excitation_payloads_are_the_excitation_nodes_messages_field_for_field():
    serialize, deserialize = _rclpy()
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    from building_vibration.nodes.common import to_time
    from building_vibration.topics import WIND_LOAD_FRAME

    rows = excitation_rows(12, seed=2)
    stamps = 1_797_000_000_000_000_000 + np.arange(12, dtype=np.int64) * DT_NS
    excitation, load = ExcitationPayloads(EXCITATION_CHANNELS).encode(stamps, rows)
    for k, (row, stamp) in enumerate(zip(rows, stamps)):
        msg = JointState(name=list(EXCITATION_CHANNELS))
        msg.header.stamp = to_time(int(stamp))
        msg.position = row.tolist()
        _same_message(excitation[k], serialize(msg), JointState)
        wrench = WrenchStamped()
        wrench.header.stamp, wrench.header.frame_id = to_time(int(stamp)), WIND_LOAD_FRAME
        wrench.wrench.force.y, wrench.wrench.torque.x = row[4], -row[5]
        _same_message(load[k], serialize(wrench), WrenchStamped)
        assert deserialize(load[k], WrenchStamped).wrench.torque.x == -row[5]
    batch = deserialize(encode_batch(stamps, EXCITATION_CHANNELS, rows), JointState)
    assert list(batch.name) == list(EXCITATION_CHANNELS)
    assert list(batch.position) == rows.ravel().tolist()
    assert list(batch.effort) == (stamps - stamps[0]).astype(float).tolist()
    assert INPUT_NAMES == EXCITATION_CHANNELS[:6]


def test_the_joint_state_decoder_equals_the_full_decoder_whatever_the_stream_does():
    from building_vibration.cdr import JointStateDecoder, decode_joint_state
    payloads = [encode_joint_state(k, ["a", "b"], [k, 2.0 * k], [1.0], [], "f")
                for k in range(3)]
    payloads += [encode_joint_state(9, ["a", "c"], [1.0, 2.0]),       # other names
                 encode_joint_state(10, ["a", "c"], [3.0, 4.0], (), [5.0], "g"),  # frame
                 encode_joint_state(11, ["a", "c", "d"], [1.0]),      # one more name
                 encode_joint_state(12, ["a", "c", "d"], np.arange(50.0))]
    decode = JointStateDecoder()
    for payload in payloads:
        ours, full = decode(payload), decode_joint_state(payload)
        assert (ours.stamp_ns, ours.frame_id, ours.names) == \
            (full.stamp_ns, full.frame_id, full.names)
        for field in ("position", "velocity", "effort"):
            assert np.array_equal(getattr(ours, field), getattr(full, field))
    for bad in (payloads[-1][:-8], payloads[-1] + b"\x01" * 8, b"\x00\x01\x00\x00"):
        with pytest.raises(CdrError):
            decode(bad)
        with pytest.raises(CdrError):
            decode_joint_state(bad)


def test_one_sample_is_encoded_as_a_batch_of_many_would_encode_it():
    # the struct path for a single sample (the per-sample link) against the numpy path
    sim = simulation()
    rows = excitation_rows(5, seed=3)
    stamps, table, _ = sim.accept_batch(10 ** 9 + np.arange(5) * DT_NS, EXCITATION_CHANNELS,
                                        rows)
    many = StepPayloads().encode(stamps, table)
    for k in range(5):
        one = StepPayloads().encode(stamps[k:k + 1], table[k:k + 1])
        assert {t: p[0] for t, p in one.items()} == {t: p[k] for t, p in many.items()}
    exc_many = ExcitationPayloads(EXCITATION_CHANNELS).encode(stamps, rows)
    exc_one = ExcitationPayloads(EXCITATION_CHANNELS).encode(stamps[2:3], rows[2:3])
    assert (exc_one[0][0], exc_one[1][0]) == (exc_many[0][2], exc_many[1][2])
    with pytest.raises(CdrError, match="outside builtin_interfaces/Time"):
        StepPayloads().encode([2 ** 31 * 10 ** 9], table[:1])


def test_an_input_reader_reads_one_sample_or_a_batch_and_refuses_what_it_cannot_read():
    rows = excitation_rows(5, seed=6)
    stamps = 10 ** 9 + np.arange(5, dtype=np.int64) * DT_NS
    batched = InputReader(batched=True)
    got_stamps, names, got = batched(encode_batch(stamps, EXCITATION_CHANNELS, rows))
    assert got_stamps.tolist() == stamps.tolist() and names == list(EXCITATION_CHANNELS)
    assert np.array_equal(got, rows)
    single = InputReader(batched=False)
    got_stamps, names, got = single(encode_joint_state(int(stamps[2]), EXCITATION_CHANNELS,
                                                       rows[2]))
    assert got_stamps.tolist() == [stamps[2]] and got.shape == (1, 8)
    assert np.array_equal(got[0], rows[2])
    # one sample is not a batch (no stamp offsets), and garbage is neither
    with pytest.raises(CdrError, match="not a batch"):
        batched(encode_joint_state(int(stamps[0]), EXCITATION_CHANNELS, rows[0]))
    with pytest.raises(CdrError):
        single(b"\x00\x01\x00\x00garbage")


def test_samples_too_far_apart_for_one_batch_go_one_per_batch():
    rows = excitation_rows(3, seed=7)
    near = np.array([0, DT_NS, 2 * DT_NS], dtype=np.int64)
    assert len(encode_batches(near, EXCITATION_CHANNELS, rows)) == 1
    far = np.array([0, DT_NS, 2 ** 53 + DT_NS], dtype=np.int64)  # after a 104-day jump
    payloads = encode_batches(far, EXCITATION_CHANNELS, rows)
    assert len(payloads) == 3
    decoded = [decode_batch(p) for p in payloads]
    assert [int(s[0]) for s, _, _ in decoded] == far.tolist()
    assert np.array_equal(np.vstack([r for _, _, r in decoded]), rows)


def test_a_collector_holds_samples_into_full_batches_and_flushes_the_rest():
    now = [100.0]
    held = BatchCollector(4, EXCITATION_CHANNELS, clock=lambda: now[0])
    rows = excitation_rows(11, seed=9)
    stamps = 10 ** 9 + np.arange(11, dtype=np.int64) * DT_NS
    assert held.age() == 0.0 and held.flush() == []
    out = held.add(stamps[:3], rows[:3])
    assert out == [] and held.held == 3
    now[0] = 100.25
    assert held.age() == 0.25   # since the oldest held sample came
    out += held.add(stamps[3:9], rows[3:9])  # fills one batch of 4, then one more
    assert len(out) == 2 and held.held == 1 and held.age() == 0.0
    out += held.flush()
    got = [decode_batch(p) for p in out]
    assert [len(s) for s, _, _ in got] == [4, 4, 1]
    assert np.concatenate([s for s, _, _ in got]).tolist() == stamps[:9].tolist()
    assert np.array_equal(np.vstack([r for _, _, r in got]), rows[:9])
    # a stamp that does not advance (a restarted stream) is not put in the same batch
    held.add(stamps[9:11], rows[9:11])
    restarted = held.add(stamps[:1], rows[:1])
    assert [decode_batch(p)[0].tolist() for p in restarted] == [stamps[9:11].tolist()]
    assert held.held == 1


@pytest.mark.parametrize("rtf, requested", [(1.0, None), (20.0, None), (1.0, 1),
                                            (20.0, 1), (1.0, 5), (3.0, 25)])
def test_the_link_parameters_batch_the_monitor_and_off_real_time_the_simulator(rtf,
                                                                               requested):
    link = link_parameters(rtf, requested)
    k = link["excitation"]["batch"]
    if requested == 1:  # one message a sample everywhere: nobody reads a batch
        assert link == {"excitation": {"batch": 1},
                        "simulator": {"input_batches": False, "output_batch": 0},
                        "monitor": {"input_batches": False}}
    elif rtf == 1.0 and requested is None:  # real time: the simulator's input per sample
        assert k == 0 and link["monitor"]["input_batches"]  # automatic: 50 ms of samples
        # the simulator's state/batch: sent 50 ms after its first step, up to 200 steps
        assert link["simulator"] == {"input_batches": False, "output_batch": AUTO_BATCH_MAX}
    else:
        assert k == (requested or 0)  # 0: the node's excitation_batch
        assert link["simulator"] == {"input_batches": True, "output_batch": 0}
        assert link["monitor"] == {"input_batches": True}


@pytest.mark.parametrize("offsets", [[0.0, 1.5], [0.0, np.nan], [0.0, np.inf], [0.0, 2.0, 1.0],
                                     [0.0, 2.0, 2.0], [1.0, 2.0], [-1.0, 0.0],
                                     [0.0, 2.0 ** 53], [0.0, -np.inf]])
def test_a_batch_with_bad_stamp_offsets_is_refused(offsets):
    rows = excitation_rows(len(offsets), seed=8)
    payload = encode_joint_state(10 ** 9, EXCITATION_CHANNELS, rows, (), offsets)
    with pytest.raises(CdrError, match="stamp offsets are not whole, increasing"):
        decode_batch(payload)
    good = [0.0, 1.0, 2.0 ** 53 - 1.0][:len(offsets)]
    stamps, _, got = decode_batch(encode_joint_state(10 ** 9, EXCITATION_CHANNELS, rows, (),
                                                     good))
    assert stamps.tolist() == [10 ** 9 + int(g) for g in good] and np.array_equal(got, rows)


@pytest.mark.parametrize("stamps", [[], [5, 5], [5, 4], [0, 2 ** 53], list(range(0, 1001))])
def test_encode_batch_refuses_what_one_batch_cannot_carry(stamps):
    rows = np.zeros((len(stamps), len(EXCITATION_CHANNELS)))
    if len(stamps) > 1000:
        assert MAX_BATCH < len(stamps)
    with pytest.raises(CdrError, match="a batch carries 1 to"):
        encode_batch(np.array(stamps, dtype=np.int64), EXCITATION_CHANNELS, rows)


# -- the one-process pipeline's in-process link ----------------------------------------------


def test_in_process_link_hands_each_message_to_every_reader_of_its_topic_in_order():
    link = InProcessLink()
    got = []
    link.subscribe("/ns/excitation", lambda data, info: got.append(("a", data, info)))
    link.subscribe("/ns/excitation", lambda data, info: got.append(("b", data, info)))
    link.subscribe("/other/excitation", lambda data, info: got.append(("c", data, info)))
    assert link.readers("/ns/excitation") == 2 and link.readers("/ns/state") == 0
    before = time.time_ns()
    link.deliver("/ns/excitation", b"1")
    link.deliver("/ns/excitation", b"2")
    link.deliver("/ns/state", b"nobody")  # a topic without readers: nothing happens
    assert [(who, data) for who, data, _ in got] == [("a", b"1"), ("b", b"1"), ("a", b"2"),
                                                   ("b", b"2")]
    for _, _, info in got:  # the stamps a recorder logs the message with [ns]
        assert before <= info["received_timestamp"] == info["source_timestamp"] \
            <= time.time_ns()


def test_queued_reader_keeps_order_wakes_and_keeps_only_the_newest_depth_messages():
    taken, wakes = [], []
    queue = QueuedReader(lambda data, info: taken.append((data, info)), depth=3,
                         wake=lambda: wakes.append(1))
    for k in range(2):
        queue.put(bytes([k]), {"k": k})
    assert taken == [] and len(wakes) == 2  # nothing runs on the publisher's thread
    assert queue.drain() == 2 and taken == [(b"\x00", {"k": 0}), (b"\x01", {"k": 1})]
    assert queue.drain() == 0 and queue.dropped == 0
    taken.clear()
    for k in range(5):  # two more than it holds: the two oldest go, counted
        queue.put(bytes([k]), {})
    assert queue.drain() == 3 and [d for d, _ in taken] == [b"\x02", b"\x03", b"\x04"]
    assert queue.dropped == 2


def test_queued_reader_from_another_thread_loses_nothing_it_has_room_for():
    n = 20_000
    taken = []
    queue = QueuedReader(lambda data, info: taken.append(data), depth=n)

    def publish():
        for k in range(n):
            queue.put(k.to_bytes(4, "little"), {})

    thread = threading.Thread(target=publish)
    thread.start()
    while thread.is_alive():
        queue.drain()
    queue.drain()
    assert [int.from_bytes(d, "little") for d in taken] == list(range(n))
    assert queue.dropped == 0


def test_queued_reader_refuses_a_depth_below_one():
    with pytest.raises(ValueError, match="at least 1 message, got 0"):
        QueuedReader(lambda data, info: None, depth=0)
