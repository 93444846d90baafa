"""
Virtual sensors on the two rigid bodies, computed from the model state.

Accelerometers follow REP 145: ``linear_acceleration`` is the specific force, the
point's acceleration minus gravity, expressed in the body's own axes (x across the
wind, y along the wind, z up when at rest), so a sensor at rest reads +g on z.  For
the small rotations of the model (linearised): a_y - g phi, g + a_z.  Gyros read the
rocking rate about x.

Sensor points: the roof centre, c/2 above the tower's centre of gravity s2
(y_roof = y2 + c/2 phi2), and the foundation's centre of gravity s1.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from building_vibration.units import STANDARD_GRAVITY

__all__ = ["SENSORS", "sensor_readings", "sensor_records", "orientation_quaternion"]

#: name -> (body index 0/1 for foundation/tower, height of the point above its
#: centre of gravity in units of c: 0 for s1, 1/2 for the roof)
SENSORS = {"foundation": (0, 0.0), "roof": (1, 0.5)}


def sensor_readings(y: NDArray[np.float64], c: float, sensor: str
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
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
        Specific force [m/s^2] in the body axes (x, y, z).
    angular_velocity : (3,) ndarray
        [rad/s] in the body axes.
    angle : float
        Rocking angle about x [rad] (for the orientation).
    """
    accel, gyro, angle = sensor_records(np.asarray(y, dtype=float)[None, :], c, sensor)
    return accel[0], gyro[0], float(angle[0])


def sensor_records(y: NDArray[np.float64], c: float, sensor: str
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """
    :func:`sensor_readings` of a whole record y (N, 18): accelerations (N, 3) [m/s^2],
    rates (N, 3) [rad/s] and rocking angles (N,) [rad].
    """
    body, lever = SENSORS[sensor]
    z, ydof, phi = 3 * body, 3 * body + 1, 3 * body + 2
    arm = lever * c
    n = len(y)
    angle = y[:, phi]
    accel = np.zeros((n, 3))
    accel[:, 1] = y[:, 12 + ydof] + arm * y[:, 12 + phi] - STANDARD_GRAVITY * angle
    accel[:, 2] = STANDARD_GRAVITY + y[:, 12 + z]
    gyro = np.zeros((n, 3))
    gyro[:, 0] = y[:, 6 + phi]
    return accel, gyro, angle


def orientation_quaternion(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Quaternions [x, y, z, w] (N, 4) of rotations by ``angle`` (N,) [rad] about x."""
    q = np.zeros((len(angle), 4))
    q[:, 0] = np.sin(np.asarray(angle) / 2)
    q[:, 3] = np.cos(np.asarray(angle) / 2)
    return q
