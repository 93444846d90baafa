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

"""Recorded accelerograms: reading, integration with baseline correction, streaming."""


import numpy as np
import pytest

from building_vibration.accelerogram import (
    Accelerogram,
    RecordedMotion,
    RecordFormatError,
    integrate_record,
    read_at2,
    read_record,
)

from helpers import SHIPPED_RECORD

SHIPPED = SHIPPED_RECORD
D, T, F0 = 0.05, 20.0, 1.0  # see test/data/make_synthetic_record.py


def pulse(t):
    return D * np.sin(np.pi * t / T) ** 4 * np.sin(2 * np.pi * F0 * t)


def test_shipped_record_round_trip_recovers_the_displacement():
    record = read_at2(SHIPPED)
    assert record.dt == 0.01 and len(record.acceleration) == 2001
    motion = integrate_record(record, 200.0)
    t = np.arange(len(motion)) / 200.0
    # Error budget: linear interpolation of the 100 Hz acceleration at the 200 Hz
    # midpoints sags by (omega dt)^2 / 8 = 4.9e-4 at f0 = 1 Hz (the pulse's sidebands
    # reach ~1.1 Hz: 6e-4), twice integrated; the trapezoidal rule adds (omega dt)^2/12
    # at dt = 5 ms.  Bound: 1e-3 of the peak displacement.
    err = np.abs(motion[:, 0] - pulse(t)).max()
    assert err < 1e-3 * D, err
    assert motion[-1, 0] == pytest.approx(0.0, abs=1e-12)
    assert motion[-1, 1] == pytest.approx(0.0, abs=1e-12)


def test_baseline_correction_removes_drift():
    dt = 0.01
    t = np.arange(3001) * dt
    a = -D * (2 * np.pi) ** 2 * np.sin(2 * np.pi * t) * np.exp(-((t - 15) / 5) ** 2)
    drifting = Accelerogram(dt, a + 0.02 + 0.001 * t)  # an offset and a trend: drift
    raw_final = np.sum(np.cumsum(0.02 + 0.001 * t) * dt) * dt
    assert raw_final > 1.0  # uncorrected, the displacement would drift by over 1 m
    motion = integrate_record(drifting, 100.0)
    assert abs(motion[-1, 0]) < 1e-12 and abs(motion[-1, 1]) < 1e-12
    # the corrected motion is still consistent: U' is the derivative of U
    np.testing.assert_allclose(np.gradient(motion[:, 0], dt), motion[:, 1],
                               atol=2e-3 * np.abs(motion[:, 1]).max())


def test_csv_record_and_streaming(tmp_path):
    t = np.arange(1001) * 0.02
    a = np.sin(np.pi * t / 20.0) ** 2 * np.sin(2 * np.pi * 0.7 * t)
    path = tmp_path / "rec.csv"
    path.write_text("time_s,acc_m_s2\n" + "\n".join(f"{x:.6f},{y:.12e}" for x, y in zip(t, a)))
    rec = read_record(path)
    assert rec.dt == pytest.approx(0.02)
    stream = RecordedMotion(rec, 100.0, start=1.0, scale=2.0)
    first = stream.next_block(100)
    assert np.all(first == 0.0)  # 1 s of lead-in
    body = stream.next_block(2001)
    np.testing.assert_allclose(body, 2.0 * integrate_record(rec, 100.0), rtol=1e-15)
    assert np.all(stream.next_block(50) == 0.0)  # after the record


def write(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, message", [
    ("a\nb\nc\n", "an AT2 file has 4 header lines, found 3"),
    ("a\nb\nc\nNPTS is five\n1 2\n", "4: expected 'NPTS= <n>, DT= <s>' on the 4th line"),
    ("a\nb\nc\nNPTS= 3, DT= 0.01 SEC\n0.1 0.2 x\n", ":5: 'x' is not a number"),
    ("a\nb\nc\nNPTS= 3, DT= 0.01 SEC\n0.1 0.2\n", "header says NPTS=3 but 2 values follow"),
    ("a\nb\nc\nNPTS= 3, DT= 0.01 SEC\n0.1\n0.2 nan\n", ":6: value nan is not finite"),
    ("a\nb\nc\nNPTS= 3, DT= -0.01 SEC\n0.1 0.2 0.3\n", "DT > 0 s"),
])
def test_malformed_at2_is_refused_with_the_line(tmp_path, text, message):
    with pytest.raises(RecordFormatError) as info:
        read_record(write(tmp_path / "bad.AT2", text))
    assert message in str(info.value)


@pytest.mark.parametrize("text, message", [
    ("t,a\n0,1\n0.01,x\n", ":3: '0.01,x' is not two numbers"),
    ("0,1\n0.01,2,3\n", ":2: expected 2 columns"),
    ("0,1\n0.01,2\n0.01,3\n", ":3: time 0.01 s does not increase"),
    ("0,1\n0.01,2\n0.03,3\n", "must be uniform"),
])
def test_malformed_csv_record_is_refused(tmp_path, text, message):
    with pytest.raises(RecordFormatError) as info:
        read_record(write(tmp_path / "bad.csv", text))
    assert message in str(info.value)


def test_unknown_record_format(tmp_path):
    with pytest.raises(RecordFormatError, match="unknown record format '.txt'"):
        read_record(write(tmp_path / "r.txt", "1 2"))
