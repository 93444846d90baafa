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

"""Running Welch PSD, peak identification, fidelity; the sample synchroniser; sensors."""

import numpy as np
import pytest
import scipy.signal

from building_vibration.integrate import discretise, simulate
from building_vibration.psd import RunningWelch, fidelity, identify_peaks
from building_vibration.sensors import sensor_readings, sensor_records
from building_vibration.synchronise import REASONS, Rejected, Synchroniser
from building_vibration.units import STANDARD_GRAVITY


def test_running_welch_equals_scipy_whatever_the_block_sizes(rng):
    x = rng.normal(size=(50000, 3))
    rw = RunningWelch(100.0, 3, segment_length=512)
    for chunk in np.array_split(x, 37):
        rw.add(chunk)
    f, g = scipy.signal.welch(x, fs=100.0, nperseg=512, axis=0)
    np.testing.assert_allclose(rw.frequency_hz, f)
    np.testing.assert_allclose(rw.estimate(), g, rtol=1e-12)
    k = (50000 - 512) // 256 + 1
    assert rw.segments == k
    assert rw.degrees_of_freedom == pytest.approx(36 * k ** 2 / (19 * k - 1))


def test_exponential_forgetting_tracks_a_change(rng):
    rw = RunningWelch(10.0, 1, segment_length=64, averaging="exponential", forgetting=0.9)
    rw.add(rng.normal(size=(64 * 200, 1)))
    rw.add(3.0 * rng.normal(size=(64 * 200, 1)))
    level = np.median(rw.estimate()[2:-1, 0])  # white noise of variance 9: G = 2 * 9 / fs
    assert level == pytest.approx(1.8, rel=0.25)
    assert 10 < rw.degrees_of_freedom < 60  # about 2 (1 + lam) / (1 - lam) = 38, less overlap


def test_expected_estimate_and_fidelity_of_an_ar1_process(rng):
    a, fs = 0.95, 50.0

    def exact(f):
        z = np.exp(-2j * np.pi * f / fs)
        return (2 / fs / np.abs(1 - a * z) ** 2)[:, None]

    x = scipy.signal.lfilter([1], [1, -a], rng.normal(size=2 ** 19))
    rw = RunningWelch(fs, 1, segment_length=256)
    rw.add(x[:, None])
    expected = rw.expected(exact)[:, 0]
    white = rw.expected(lambda f: np.full((len(f), 1), 3.0))
    np.testing.assert_allclose(white, 3.0, rtol=1e-10)
    share = fidelity(rw.estimate()[3:-1, 0], expected[3:-1], rw.degrees_of_freedom)
    assert share > 0.97  # 99 % band: about 99 % of the bins inside
    assert fidelity(1.3 * rw.estimate()[3:-1, 0], expected[3:-1], rw.degrees_of_freedom) < 0.5


def test_identify_peaks_finds_resonances():
    f = np.linspace(0, 10, 2001)

    def mode(fn, zeta):
        r = f / fn
        return 1 / ((1 - r ** 2) ** 2 + (2 * zeta * r) ** 2)

    g = mode(1.0, 0.02) + 0.1 * mode(3.0, 0.05) + 1e-3
    peaks = identify_peaks(f, g, count=2, f_min=0.05)
    np.testing.assert_allclose(peaks, [1.0, 3.0], atol=0.01)


@pytest.mark.parametrize("kwargs, message", [
    (dict(segment_length=4), "segment_length must be an integer >= 8"),
    (dict(overlap=1.0), "overlap must be in [0, 1)"),
    (dict(averaging="median"), "averaging must be one of cumulative, exponential"),
    (dict(window="triangle-ish"), "window 'triangle-ish' is not a scipy.signal window"),
    (dict(forgetting=1.5), "forgetting must be in (0, 1)"),
])
def test_bad_welch_settings_are_refused(kwargs, message):
    with pytest.raises(ValueError) as info:
        RunningWelch(100.0, 1, **kwargs)
    assert message in str(info.value)


def test_synchroniser_fills_gaps_and_rejects_bad_samples():
    sync = Synchroniser(dt_ns=5_000_000, width=2)
    assert sync.accept(0, [0.0, 0.0]) == [(0, pytest.approx([0.0, 0.0]))]
    out = sync.accept(15_000_000, [3.0, 6.0])  # samples 1 and 2 are missing
    assert [s for s, _ in out] == [5_000_000, 10_000_000, 15_000_000]
    np.testing.assert_allclose([v for _, v in out], [[1, 2], [2, 4], [3, 6]])
    assert (sync.gaps, sync.filled, sync.accepted) == (1, 2, 2)
    for stamp, values, message in [
        (20_000_000, [np.nan, 0], "NaN or infinite"),
        (20_000_000, [1, 2, 3], "expected 2 values, got 3"),
        (15_000_000, [1, 2], "does not advance"),
        (10_000_000, [1, 2], "does not advance"),
    ]:
        with pytest.raises(Rejected, match=message):
            sync.accept(stamp, values)
    assert sync.rejected == 4 and sync.accepted == 2
    assert sync.reasons == {"non_finite": 1, "length": 1, "stamp": 2}
    with pytest.raises(Rejected, match="names") as refused:
        sync.refuse("names ['x'] with 1 value")
    assert refused.value.kind == "layout" and sync.reasons["layout"] == 1
    assert set(sync.reasons) <= set(REASONS) and sync.rejected == 5
    assert sync.accept(20_000_000, [4.0, 8.0])[0][0] == 20_000_000  # stream continues


def rotation(quat):
    """R (sensor -> world) of a quaternion [x, y, z, w], from first principles."""
    x, y, z, w = quat
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@pytest.mark.parametrize("sensor, phi_index, lever", [("roof", 5, 75.0),
                                                      ("foundation", 2, 0.0)])
def test_a_static_tilt_reads_the_specific_force_in_the_tilted_sensor_frame(sensor, phi_index,
                                                                          lever):
    y = np.zeros(18)
    accel, gyro, quat = sensor_readings(y, 150.0, sensor)
    np.testing.assert_allclose(accel, [0, 0, STANDARD_GRAVITY])  # at rest: +g on z
    np.testing.assert_allclose(quat, [0, 0, 0, 1])
    y[phi_index] = 0.05  # the top tipped towards +y
    accel, gyro, quat = sensor_readings(y, 150.0, sensor)
    r = rotation(quat)
    # The body's z axis turns towards +y: a negative rotation about x (right-handed).
    assert r[1, 2] > 0 and quat[0] < 0
    np.testing.assert_allclose(accel, r.T @ [0, 0, STANDARD_GRAVITY], atol=1e-12)
    assert accel[1] < 0  # gravity's reaction seen along the tipped-down y axis
    np.testing.assert_array_equal(gyro, 0)
    # Moving: the specific force of the point's acceleration, projected the same way.
    y[phi_index + 12], y[phi_index + 11], y[phi_index + 10] = 0.01, 0.1, 0.05  # ddphi, ddy, ddz
    accel, _, quat = sensor_readings(y, 150.0, sensor)
    a = np.array([0.0, 0.1 + lever * 0.01, 0.05])
    np.testing.assert_allclose(accel, rotation(quat).T @ (a + [0, 0, STANDARD_GRAVITY]),
                               atol=1e-12)


def test_the_gyro_is_the_derivative_of_the_published_orientation(model):
    rate = 200.0
    x0 = np.zeros(12)
    x0[5], x0[4] = 2e-3, 0.05
    y = simulate(discretise(model, 1 / rate), np.zeros((2000, 6)), x0)
    for sensor in ("roof", "foundation"):
        _, gyro, quat = sensor_records(y, 150.0, sensor)
        # rotation angle about x from the quaternion, then its central difference
        theta = 2 * np.arctan2(quat[:, 0], quat[:, 3])
        rate_x = (theta[2:] - theta[:-2]) * rate / 2
        scale = np.abs(gyro[:, 0]).max()
        assert scale > 0
        # central-difference error dt^2/6 times the third derivative at the 4.4 Hz mode:
        # about 0.3 % of the rate's scale; a sign or factor error would be 100 % or more
        np.testing.assert_allclose(rate_x, gyro[1:-1, 0], atol=1e-2 * scale)
        np.testing.assert_array_equal(gyro[:, 1:], 0)


def test_windows_with_parameters_are_given_by_name_and_value():
    import scipy.signal
    welch = RunningWelch(100.0, 1, segment_length=256, window="kaiser,8.6")
    np.testing.assert_array_equal(welch._window, scipy.signal.get_window(("kaiser", 8.6), 256))
    with pytest.raises(ValueError, match="'kaiser' needs a parameter: give it as "
                                         "'kaiser,<value>'"):
        RunningWelch(100.0, 1, segment_length=256, window="kaiser")
    with pytest.raises(ValueError, match="must be numbers"):
        RunningWelch(100.0, 1, segment_length=256, window="kaiser,wide")
    with pytest.raises(ValueError, match="is not a scipy.signal window"):
        RunningWelch(100.0, 1, segment_length=256, window="nonsense")
