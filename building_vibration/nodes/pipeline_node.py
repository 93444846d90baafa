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
thread (:func:`building_vibration.nodes.common.run_nodes`).

Between themselves the three hand their messages over directly
(:class:`building_vibration.link.InProcessLink`), not through the middleware, which
costs rclpy 100-200 us of CPU for every message it delivers: the excitation node calls
the simulator's input callback on its pacing thread (so a sample's state is published
a step's computation after the sample), and the simulator's ``state/batch`` and the
excitation's ``excitation/batch`` are queued for the monitor, which takes them on its
own executor thread.  Every topic is still published for readers in other processes
whenever it has one (a probe, ``ros2 topic echo``, a recorder).  The monitor takes the
batches in process when it reads them (``input_batches``, what ``building-vibration
run`` sets); reading the per-sample topics it subscribes through the middleware as
before.  Measured on a 2-core machine: README, Benchmarks.

Parameters: a params file whose sections are named after the nodes (``/**/excitation:``,
``/**/simulator:``, ``/**/monitor:`` - any namespace - each with ``ros__parameters:``)
gives each node its own; ``-p name:=value`` and ``/**:`` sections apply to all three.
``building-vibration run --one-process`` writes such a file from config/<node>.yaml and
its options.
"""

from __future__ import annotations

import functools
import sys

from building_vibration.link import InProcessLink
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
    link = InProcessLink()
    raise SystemExit(run_nodes([functools.partial(node, link=link) for node in NODES], args))


if __name__ == "__main__":
    main()
