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
Offline MCAP from the CLI (excite, simulate), the report and playback scheduling.

Also the refusal of malformed logs by every command that reads one.
"""

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from building_vibration import cdr
from building_vibration.bag import read_bag
from building_vibration.config import load_config
from building_vibration.integrate import discretise, simulate
from building_vibration.msgdefs import parse_qos_yaml
from building_vibration.records import read_input_csv
from building_vibration.replay import Playback, ReplaySettings, parse_remaps, playback_qos
from building_vibration.report import iso6897_limit, report_figures, response_summary
from building_vibration.runlog import read_run
from building_vibration.sensors import sensor_readings
from building_vibration.topics import TOPICS

from helpers import ROSBAG2_FILES


def run_cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "building_vibration", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def offline_run(tmp_path_factory):
    """A 400 s, 50 Hz wind+earthquake record as CSV and as MCAP, and its simulation."""
    d = tmp_path_factory.mktemp("offline")
    common = ["--duration", 400, "--rate", 50, "--seed", 7, "--set",
              "excitation.earthquake=true"]
    for out in ("exc.csv", "exc.mcap"):
        proc = run_cli("excite", *common, "--output", d / out)
        assert proc.returncode == 0, proc.stderr
    proc = run_cli("simulate", "--input", d / "exc.mcap", "--output", d / "run.mcap",
                   "--compression", "lz4")
    assert proc.returncode == 0, proc.stderr
    return d


def test_offline_excitation_mcap_holds_the_csv_record_and_the_ground_accelerations(
        offline_run):
    t, u = read_input_csv(offline_run / "exc.csv")
    contents = read_bag(offline_run / "exc.mcap")
    msgs = contents.by_topic("/excitation")
    assert len(msgs) == len(t) == 20001
    info = contents.topics["/excitation"]
    assert info.type == "sensor_msgs/msg/JointState"
    assert parse_qos_yaml(info.offered_qos_profiles) == [TOPICS["excitation"].qos]
    first = cdr.decode_joint_state(msgs[0].data)
    assert first.names == ["Uz", "dUz", "Uy", "dUy", "W", "Mw", "ddUz", "ddUy"]
    values = np.array([cdr.decode_joint_state(m.data).position for m in msgs])
    np.testing.assert_array_equal(values[:, :6], u)
    # The ground accelerations are the derivative of the ground velocity.
    dudt = np.gradient(values[:, 3], 1 / 50)
    scale = np.abs(values[:, 7]).max()
    assert np.abs(dudt[5:-5] - values[5:-5, 7]).max() < 0.2 * scale
    stamps = [cdr.decode_joint_state(m.data).stamp_ns for m in msgs]
    assert stamps == [k * 20_000_000 for k in range(len(msgs))]
    log_steps = np.diff([m.log_time for m in msgs])
    assert np.all(log_steps == 20_000_000)  # replay keeps the sample timing


def test_offline_run_mcap_states_equal_the_simulation_and_imus_equal_the_sensors(
        offline_run, params, model):
    t, u = read_input_csv(offline_run / "exc.csv")
    y = simulate(discretise(model, 1 / 50), u)
    run = read_run(offline_run / "run.mcap")
    assert run.rate == pytest.approx(50.0)
    np.testing.assert_array_equal(run.state, y)  # same bytes path: exact
    assert set(run.counts) == {"/excitation", "/state", "/roof/imu", "/foundation/imu",
                               "/foundation/accel", "/tower/accel", "/modal"}
    assert not run.problems
    # effort: the connection's base shear on the tower, written out by hand
    p = params
    shear = -(2 * p.k_H * (y[:, 4] - y[:, 1] - p.c / 2 * y[:, 5])
              + 2 * p.r_H * (y[:, 10] - y[:, 7] - p.c / 2 * y[:, 11]))
    np.testing.assert_allclose(run.effort[:, 4], shear, rtol=1e-9,
                               atol=1e-9 * np.abs(shear).max())
    soil_z = -(p.k_EV * (y[:, 0] - u[:, 0]) + p.r_EV * (y[:, 6] - u[:, 1]))
    np.testing.assert_allclose(run.effort[:, 0], soil_z, rtol=1e-9,
                               atol=1e-9 * np.abs(soil_z).max())
    assert run.counts["/roof/imu"] == len(t) and run.counts["/modal"] == 1
    assert run.modal["frequencies_hz"][0] == pytest.approx(0.2863, abs=1e-4)
    k = 12345
    accel, gyro, quat = sensor_readings(y[k], params.c, "roof")
    np.testing.assert_allclose(run.imu["roof"]["linear_acceleration"][k], accel, rtol=1e-14)
    np.testing.assert_allclose(run.imu["roof"]["angular_velocity"][k], gyro, rtol=1e-14)
    np.testing.assert_array_equal(run.imu["roof"]["orientation"][k], quat)
    # The excitation payloads are copied from the input file byte for byte.
    a = [m.data for m in read_bag(offline_run / "exc.mcap").by_topic("/excitation")]
    b = [m.data for m in read_bag(offline_run / "run.mcap").by_topic("/excitation")]
    assert a == b
    with AnyReader([offline_run / "run.mcap"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        roof = next(reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                    if c.topic == "/roof/imu")
        tower = next(reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                     if c.topic == "/tower/accel")
    assert counts["/state"] == len(t) == counts["/tower/accel"]
    assert roof.header.frame_id == "building_roof"
    assert tower.header.frame_id == "building_tower_cg"
    assert tower.accel.linear.y == y[0, 16] and tower.accel.angular.x == -y[0, 17]


def test_report_plots_are_drawn_with_labelled_axes_and_the_summary_is_right(offline_run,
                                                                           tmp_path):
    config = load_config(overrides=["excitation.earthquake=true"])
    run = read_run(offline_run / "run.mcap")
    summary = response_summary(run, config, segment_length=1024)
    rms = np.sqrt(np.mean(run.state[:, :6] ** 2, axis=0))
    for i, name in enumerate(["z1", "y1", "phi1", "z2", "y2", "phi2"]):
        assert summary["dof"][name]["rms"] == pytest.approx(rms[i], rel=1e-12)
    y2 = summary["dof"]["y2"]
    assert 2.5 < y2["peak_factor"] < 6  # Gaussian peaks over ~100 cycles: about 3-4.5
    assert y2["fraction_in_99_band"] > 0.5
    assert y2["identified_hz"][0] == pytest.approx(0.2863, abs=50 / 1024)
    roof = summary["roof_acceleration"]
    assert roof["limit_rms_milli_g"] == pytest.approx(
        1e3 * np.exp(-3.65 - 0.41 * np.log(0.2863)) / 9.80665, rel=1e-3)
    assert iso6897_limit(5.0) == iso6897_limit(1.0)  # outside the curve: its end value
    figs = report_figures(run, summary)
    for name, fig in figs.items():
        for ax in fig.axes:
            if ax.has_data():
                assert ax.get_xlabel() or ax.get_ylabel(), name
        assert any(ax.get_xlabel() for ax in fig.axes), name
    proc = run_cli("report", offline_run / "run.mcap", "--output", tmp_path / "rep", "--set",
                   "excitation.earthquake=true")
    assert proc.returncode == 0, proc.stderr
    assert "ISO 6897" in proc.stdout and "milli-g" in proc.stdout
    for png in ("time_histories.png", "psd.png", "peaks.png"):
        image = matplotlib.image.imread(tmp_path / "rep" / png)
        assert image.shape[0] > 300 and image[..., :3].std() > 0.05, png  # not blank
    saved = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert saved["dof"]["y2"]["rms"] == pytest.approx(rms[4], rel=1e-12)
    # the modes from the recorded IMUs: 400 s is too short for the fundamental, said so
    assert saved["identification"]["record_s"] == pytest.approx(400.0, abs=0.1)
    assert not saved["identification"]["modes"][0]["identified"]
    assert "mode 1:  0.2863 Hz, damping 0.0201  not identified (record too short: 400 s, " \
        "needs 1385 s)" in proc.stdout  # 50 decay times 1 / (zeta omega)


def test_playback_follows_log_time_at_the_rate_factor_with_remapping(offline_run):
    settings = ReplaySettings(str(offline_run / "run.mcap"), rate=4.0,
                              topics=("/excitation", "/modal"),
                              remap=parse_remaps(["/excitation:=/input"]))
    play = Playback(settings, clock=lambda: 100.0)
    assert set(play.topics) == {"/excitation", "/modal"}
    due = []
    for d in play.messages():
        due.append(d)
        if len(due) == 101:
            break
    assert {d.topic for d in due} == {"/input", "/modal"}
    exc = [d for d in due if d.topic == "/input"]
    np.testing.assert_allclose(np.diff([d.due for d in exc]), 0.02 / 4, rtol=1e-9)
    assert playback_qos(play.topics["/modal"]).durability == "transient_local"
    with pytest.raises(ValueError, match="FROM:=TO"):
        parse_remaps(["/a=/b"])


@pytest.mark.skipif(not ROSBAG2_FILES.is_dir(), reason="rosbag2 test files not present")
def test_playback_qos_of_old_rosbag2_files_is_what_rosbag2_plays_with():
    play = Playback(ReplaySettings(str(ROSBAG2_FILES / "talker")))
    qos = playback_qos(play.topics["/topic"])
    assert (qos.reliability, qos.durability, qos.depth) == ("reliable", "volatile", 10)
    assert playback_qos(play.topics["/rosout"]).durability == "transient_local"


@pytest.mark.parametrize("command", [
    ["simulate", "--input", "{bad}", "--output", "{tmp}/out.mcap"],
    ["report", "{bad}", "--output", "{tmp}/rep"],
    ["recover", "{bad}", "{tmp}/rec"],
    ["replay", "{bad}"],
], ids=["simulate", "report", "recover", "replay"])
def test_malformed_logs_are_refused_in_one_line_and_left_unchanged(tmp_path, command):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\x07" * 300)  # the magic, then garbage
    before = sha(bad)
    args = [c.format(bad=bad, tmp=tmp_path) for c in command]
    proc = run_cli(*args, timeout=60)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    assert any("error" in line.lower() for line in lines) and len(lines) <= 2, proc.stderr
    assert sha(bad) == before
    assert not (tmp_path / "out.mcap").exists() and not (tmp_path / "rep").exists()


def test_offline_outputs_never_overwrite_and_never_remain_half_written(tmp_path, offline_run):
    existing = tmp_path / "taken.mcap"
    existing.write_bytes(b"precious")
    proc = run_cli("excite", "--duration", 10, "--output", existing)
    assert proc.returncode == 2 and "exists already" in proc.stderr
    assert existing.read_bytes() == b"precious"
    same = offline_run / "exc.csv"
    before = sha(same)
    proc = run_cli("simulate", "--input", same, "--output", same)
    assert proc.returncode == 2 and "is an input" in proc.stderr
    assert sha(same) == before
    proc = run_cli("simulate", "--input", tmp_path / "missing.mcap", "--output",
                   tmp_path / "o.mcap")
    assert proc.returncode == 2 and "no such file" in proc.stderr
    assert not list(tmp_path.glob(".*partial*")) and not (tmp_path / "o.mcap").exists()
