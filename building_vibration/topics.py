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
The topics of a run: names, message types, offered QoS and channel layouts.

One source for the nodes (which build their rclpy QoS from these descriptions), the
recorder, the offline MCAP writer and the replay.  Names are relative to the nodes'
namespace (an absolute ``/`` name is global); a recorded file holds absolute names.

QoS (see the README's topic table):

- ``excitation``: RELIABLE, VOLATILE, KEEP_LAST 2000 (:data:`STREAM`): the simulator
  integrates every sample; so do the internal ``excitation/batch`` and ``state/batch``
  (several samples per message, :mod:`building_vibration.link`).
- ``state``, the IMUs, the bodies' accelerations and the wind load: RELIABLE,
  VOLATILE, KEEP_LAST 200 (:data:`OUTPUT`): what a default (reliable) subscriber matches
  (REP 2003: sensor publishers offer reliable, consumers choose); a reader may subscribe
  best-effort (sensor-data QoS).  With keep-last history a slow reliable reader loses
  the oldest samples it has not taken and never holds up the simulator (tested).
- /clock: BEST_EFFORT, VOLATILE, KEEP_LAST 200 (:data:`SENSOR`).
- ``modal``: RELIABLE, TRANSIENT_LOCAL, depth 1 (:data:`STATIC`), for late joiners.
- the monitor's outputs and /diagnostics: RELIABLE, VOLATILE, depth 10 (:data:`DEFAULT`).
"""

from __future__ import annotations

from typing import NamedTuple

from building_vibration.msgdefs import QosProfile
from building_vibration.structure import DOF_NAMES, INPUT_NAMES

__all__ = ["STREAM", "SENSOR", "OUTPUT", "STATIC", "DEFAULT", "Topic", "TOPICS",
           "EXCITATION_CHANNELS", "IMU_FRAMES", "ACCEL_FRAMES", "WIND_LOAD_FRAME",
           "RECORDED_BY_DEFAULT", "BATCHED", "absolute", "STATE_NAMES"]

STREAM = QosProfile(depth=2000, reliability="reliable", durability="volatile")
SENSOR = QosProfile(depth=200, reliability="best_effort", durability="volatile")
OUTPUT = QosProfile(depth=200, reliability="reliable", durability="volatile")
STATIC = QosProfile(depth=1, reliability="reliable", durability="transient_local")
DEFAULT = QosProfile(depth=10, reliability="reliable", durability="volatile")

#: the excitation stream's joint names: the six inputs [m, m/s, m, m/s, N, N m] and the
#: ground accelerations [m/s^2]
EXCITATION_CHANNELS = (*INPUT_NAMES, "ddUz", "ddUy")
#: the state's joint names (position [m, rad], velocity [m/s, rad/s], effort = the
#: springs' and dashpots' force on each DOF [N, N m], structure.EFFORT_NAMES)
STATE_NAMES = tuple(DOF_NAMES)
#: virtual IMU name -> frame id (axes x across the wind, y along it, z up at rest)
IMU_FRAMES = {"roof": "building_roof", "foundation": "building_foundation"}
#: body -> frame id of its ``<body>/accel`` (AccelStamped of the centre of gravity):
#: origin at the body's centre of gravity at rest, axes of the ground (not rotating)
ACCEL_FRAMES = {"foundation": "building_foundation_cg", "tower": "building_tower_cg"}
#: frame of ``wind/load`` (WrenchStamped): the wind force and moment about the tower's
#: centre of gravity s2, ground axes
WIND_LOAD_FRAME = ACCEL_FRAMES["tower"]


class Topic(NamedTuple):
    """A topic of the pipeline: name, ``pkg/msg/Type`` and the QoS it is offered with."""

    name: str
    type: str
    qos: QosProfile


TOPICS = {t.name: t for t in [
    Topic("excitation", "sensor_msgs/msg/JointState", STREAM),
    Topic("excitation/batch", "sensor_msgs/msg/JointState", STREAM),
    Topic("state", "sensor_msgs/msg/JointState", OUTPUT),
    Topic("state/batch", "sensor_msgs/msg/JointState", STREAM),
    Topic("roof/imu", "sensor_msgs/msg/Imu", OUTPUT),
    Topic("foundation/imu", "sensor_msgs/msg/Imu", OUTPUT),
    Topic("foundation/accel", "geometry_msgs/msg/AccelStamped", OUTPUT),
    Topic("tower/accel", "geometry_msgs/msg/AccelStamped", OUTPUT),
    Topic("wind/load", "geometry_msgs/msg/WrenchStamped", OUTPUT),
    Topic("modal", "std_msgs/msg/String", STATIC),
    Topic("psd", "std_msgs/msg/Float64MultiArray", DEFAULT),
    Topic("psd_exact", "std_msgs/msg/Float64MultiArray", DEFAULT),
    Topic("statistics", "std_msgs/msg/Float64MultiArray", DEFAULT),
    Topic("modes/identified", "std_msgs/msg/String", DEFAULT),
    Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", DEFAULT),
    Topic("/clock", "rosgraph_msgs/msg/Clock", SENSOR),
]}

#: the internal batched topics (building_vibration.link): they repeat per-sample topics
BATCHED = ("excitation/batch", "state/batch")
#: everything but ``wind/load``, which repeats the excitation's W and M_W, and the
#: batched topics
RECORDED_BY_DEFAULT = tuple(name for name in TOPICS
                            if name not in ("wind/load", *BATCHED))


def absolute(name: str, namespace: str = "/") -> str:
    """The absolute name of a topic in a namespace ('/' + name when relative)."""
    if name.startswith("/"):
        return name
    ns = namespace.rstrip("/")
    return f"{ns}/{name}"
