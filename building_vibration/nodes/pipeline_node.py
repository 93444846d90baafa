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
from typing import Sequence

from building_vibration.link import InProcessLink
from building_vibration.nodes.common import run_nodes
from building_vibration.nodes.excitation_node import ExcitationNode
from building_vibration.nodes.monitor_node import MonitorNode
from building_vibration.nodes.simulator_node import SimulatorNode

#: the nodes of the process, in the order they are built (the pacer last) and, reversed,
#: stopped: the excitation first, the monitor last (it then has every state to record)
NODES = (MonitorNode, SimulatorNode, ExcitationNode)
#: the names ``--nodes`` takes, of :data:`NODES`
NODE_NAMES = {"monitor": MonitorNode, "simulator": SimulatorNode, "excitation": ExcitationNode}


def chosen_nodes(argv: Sequence[str]) -> tuple[list[type], list[str]]:
    """
    (the node classes, the remaining arguments) of a command line with ``--nodes a,b``.

    ``--nodes`` (before ``--ros-args``) names the nodes this process runs, any of
    :data:`NODE_NAMES` (default all three), e.g. ``--nodes excitation,simulator`` with
    the monitor in a process of its own.  Raises ValueError with one line for a bad list.
    """
    args = list(argv)
    end = args.index("--ros-args") if "--ros-args" in args else len(args)
    if "--nodes" not in args[:end]:
        return list(NODES), args
    at = args.index("--nodes")
    if at + 1 >= end:
        raise ValueError("--nodes: expected a comma-separated list of "
                         f"{', '.join(NODE_NAMES)}")
    names = [n.strip() for n in args[at + 1].split(",")]
    unknown = [n for n in names if n not in NODE_NAMES]
    if unknown or len(set(names)) != len(names):  # ("" is unknown: an empty list too)
        raise ValueError(f"--nodes {args[at + 1]!r}: expected distinct names among "
                         f"{', '.join(NODE_NAMES)}, comma-separated")
    return [c for c in NODES if any(NODE_NAMES[n] is c for n in names)], \
        args[:at] + args[at + 2:]


def main(args=None) -> None:
    """Entry point of ``ros2 run building_vibration pipeline [--nodes a,b]``."""
    try:
        nodes, rest = chosen_nodes(sys.argv if args is None else args)
    except ValueError as exc:
        print(f"building_vibration pipeline: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    # As in the excitation node: the pacing thread gets the interpreter lock promptly.
    sys.setswitchinterval(2e-4)
    link = InProcessLink()
    raise SystemExit(run_nodes([functools.partial(node, link=link) for node in nodes], rest))


if __name__ == "__main__":
    main()
