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

r"""
Virtual IMUs on the two rigid bodies: one consistent rigid-body reading per sample.

Frames (REP 103): x across the wind, y along it, z up; the sensor frame is the body's
own frame, equal to the world frame at rest.  A rocking angle phi > 0 tips the top of a
body towards +y, which in this right-handed frame is a rotation by theta = -phi about x
(the body's z axis turns to (0, sin phi, cos phi)).  Each reading (REP 145) is then

- ``orientation``: the quaternion of R = R_x(-phi), [x, y, z, w] =
  [-sin(phi/2), 0, 0, cos(phi/2)];
- ``angular_velocity``: the body rate in the sensor frame, (-phi', 0, 0) [rad/s];
- ``linear_acceleration``: the specific force in the sensor frame,

  .. math:: f = R^T (a + g e_z), \quad
            f_y = a_y \cos\phi - (g + a_z) \sin\phi, \quad
            f_z = a_y \sin\phi + (g + a_z) \cos\phi

  with a = (0, a_y, a_z) the sensor point's acceleration in the world frame [m/s^2],
  so a sensor at rest reads +g on z and a static tilt reads -g sin(phi) on y.

The motion itself is the model's (small rotations: the roof point moves by
y2 + c/2 phi2); only the sensor's projection is exact, so the three fields agree with
each other to rounding.  Sensor points: the roof centre, c/2 above the tower's centre
of gravity s2, and the foundation's centre of gravity s1.  See docs/model.md.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from building_vibration.units import STANDARD_GRAVITY

__all__ = ["SENSORS", "BODIES", "sensor_readings", "sensor_records", "orientation_quaternion",
           "imu_point", "specific_force", "quaternion_xw",
           "body_accelerations", "wind_wrench"]

#: name -> (body index 0/1 for foundation/tower, height of the point above its
#: centre of gravity in units of c: 0 for s1, 1/2 for the roof)
SENSORS = {"foundation": (0, 0.0), "roof": (1, 0.5)}
#: body name -> index 0/1 (foundation with its co-vibrating soil, tower)
BODIES = {"foundation": 0, "tower": 1}


def sensor_readings(y: NDArray[np.float64], c: float, sensor: str
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """
    Readings of one virtual IMU for an output sample y = [q, q', q''] (18,).

    Parameters
    ----------
    y : (18,) ndarray
        Displacements, velocities and accelerations of z1..phi2 (SI).
    c : float
        Tower height [m].
    sensor : str
        "roof" or "foundation".

    Returns
    -------
    linear_acceleration : (3,) ndarray
        Specific force [m/s^2] in the sensor frame.
    angular_velocity : (3,) ndarray
        [rad/s] in the sensor frame.
    orientation : (4,) ndarray
        Quaternion [x, y, z, w] of the sensor frame in the world frame.
    """
    accel, gyro, quat = sensor_records(np.asarray(y, dtype=float)[None, :], c, sensor)
    return accel[0], gyro[0], quat[0]


def sensor_records(y: NDArray[np.float64], c: float, sensor: str
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`sensor_readings` of a whole record y (N, 18): (N, 3), (N, 3), (N, 4)."""
    phi = 3 * SENSORS[sensor][0] + 2
    n = len(y)
    a_y, up, angle = imu_point(y, c, sensor)
    accel = np.zeros((n, 3))
    accel[:, 1], accel[:, 2] = specific_force(a_y, up, angle, np.cos, np.sin)
    gyro = np.zeros((n, 3))
    gyro[:, 0] = -y[:, 6 + phi]
    return accel, gyro, orientation_quaternion(angle)


def imu_point(y, c: float, sensor: str):
    """
    (a_y, g + a_z, phi) of a sensor point from y = [q, q', q''] (18,) or (N, 18).

    ``y`` may also be a list of 18 floats (then floats are returned).

    The sensor point's world acceleration along y, its vertical acceleration plus
    gravity, and its body's rocking angle: what :func:`specific_force` rotates.
    """
    body, lever = SENSORS[sensor]
    z, ydof, phi = 3 * body, 3 * body + 1, 3 * body + 2
    # a list: one sample as floats, without numpy's per-element cost (LiveSimulation)
    at = y.__getitem__ if isinstance(y, list) else (lambda k, a=np.asarray(y): a[..., k])
    return (at(12 + ydof) + lever * c * at(12 + phi), STANDARD_GRAVITY + at(12 + z),
            at(phi))


def specific_force(a_y, up, angle, cos=math.cos, sin=math.sin):
    """
    The sensor-frame specific force (f_y, f_z) of the module's formula.

    ``a_y``, ``up`` = g + a_z [m/s^2] and the rocking angle [rad] as floats (``math``'s
    cos and sin, the default) or arrays (pass ``np.cos``, ``np.sin``).
    """
    c, s = cos(angle), sin(angle)
    return a_y * c - up * s, a_y * s + up * c


def quaternion_xw(angle, cos=math.cos, sin=math.sin):
    """The non-zero components (x, w) of the sensor frame's quaternion; as specific_force."""
    return -sin(angle / 2), cos(angle / 2)


def orientation_quaternion(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Quaternions [x, y, z, w] (N, 4) of the sensor frame for rocking angles (N,) [rad]."""
    angle = np.asarray(angle, dtype=float)
    q = np.zeros((len(angle), 4))
    q[:, 0], q[:, 3] = quaternion_xw(angle, np.cos, np.sin)
    return q


def body_accelerations(y: NDArray[np.float64], body: str
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    Acceleration of a body's centre of gravity in ground axes (``<body>/accel``).

    Parameters
    ----------
    y : (N, 18) ndarray
        [q, q', q''] per sample (SI).
    body : str
        "foundation" (s1) or "tower" (s2).

    Returns
    -------
    linear : (N, 3) ndarray
        (0, y'', z'') [m/s^2].
    angular : (N, 3) ndarray
        (-phi'', 0, 0) [rad/s^2]: right-handed about x (phi > 0 tips the top to +y).
    """
    k = 3 * BODIES[body]
    y = np.asarray(y, dtype=float)
    linear = np.zeros((len(y), 3))
    linear[:, 1] = y[:, 12 + k + 1]
    linear[:, 2] = y[:, 12 + k]
    angular = np.zeros((len(y), 3))
    angular[:, 0] = -y[:, 12 + k + 2]
    return linear, angular


def wind_wrench(force: NDArray[np.float64], moment: NDArray[np.float64]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    The wind load W [N], M_W [N m] (N,) as a wrench about s2 in ground axes (``wind/load``).

    Returns force (N, 3) = (0, W, 0) and torque (N, 3) = (-M_W, 0, 0): M_W > 0 tips the
    tower towards +y, a negative moment about x in the right-handed frame.
    """
    force = np.atleast_1d(np.asarray(force, dtype=float))
    moment = np.atleast_1d(np.asarray(moment, dtype=float))
    f = np.zeros((len(force), 3))
    f[:, 1] = force
    m = np.zeros((len(moment), 3))
    m[:, 0] = -moment
    return f, m
