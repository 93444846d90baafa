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
The simulator, the monitor and the excitation node in one process.

``ros2 run building_vibration pipeline --ros-args --params-file pipeline.yaml``: the
same three nodes, with the same names, topics and parameters as when each is its own
process, built in the order of :data:`NODES` and each spun by its own executor and
thread (:func:`building_vibration.nodes.common.run_nodes`).  Their messages still go
through the middleware (rclpy has no intra-process path) and the three share one
interpreter lock.  Measured on a 2-core machine (README, Benchmarks): at 200 Hz in real
time it takes a little less CPU than three processes (0.52 against 0.59 cores) with a
longer latency tail; at 1 kHz and far above real time the interpreter lock makes it
fall behind where three processes keep up better.  One process to start, watch and
stop is its use.

Parameters: a params file whose sections are named after the nodes (``/**/excitation:``,
``/**/simulator:``, ``/**/monitor:`` - any namespace - each with ``ros__parameters:``)
gives each node its own; ``-p name:=value`` and ``/**:`` sections apply to all three.
``building-vibration run --one-process`` writes such a file from config/<node>.yaml and
its options.
"""

from __future__ import annotations

import sys

from building_vibration.nodes.common import run_nodes
from building_vibration.nodes.excitation_node import ExcitationNode
from building_vibration.nodes.monitor_node import MonitorNode
from building_vibration.nodes.simulator_node import SimulatorNode

#: the nodes of the process, in the order they are built (the pacer last) and, reversed,
#: stopped: the excitation first, the monitor last (it then has every state to record)
NODES = (MonitorNode, SimulatorNode, ExcitationNode)


def main(args=None) -> None:
    """Entry point of ``ros2 run building_vibration pipeline``."""
    # As in the excitation node: the pacing thread gets the interpreter lock promptly.
    sys.setswitchinterval(2e-4)
    raise SystemExit(run_nodes(NODES, args))


if __name__ == "__main__":
    main()
