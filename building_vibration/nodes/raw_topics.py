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
Raw (serialised) subscriptions of the package's topics, for analysis and recording.

The monitor reads its streams as CDR bytes: a recorder writes them as they came (no
conversion to Python and back) and the analysis decodes only the fields it needs
(:mod:`building_vibration.cdr`).  :func:`subscribe_raw` creates one subscription per
topic that does both; :func:`offered_qos` gives a recorder the publishers' QoS.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Iterable, Mapping

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from building_vibration import topics
from building_vibration.cdr import CdrError, JointStateDecoder
from building_vibration.link import (
    BATCH_TOPIC,
    STATE_BATCH_TOPIC,
    ExcitationPayloads,
    InProcessLink,
    QueuedReader,
    StepPayloads,
    decode_batch,
)
from building_vibration.msgdefs import QosProfile
from building_vibration.nodes.common import (
    NodeStartError,
    message_class,
    qos_description,
    rclpy_qos,
)
from building_vibration.recorder import Recorder
from building_vibration.topics import TOPICS, absolute

__all__ = ["offered_qos", "subscribe_raw", "subscription_qos", "subscribe_batches",
           "BATCH_COVERS"]

#: how often a monitor in the one-process pipeline takes the batches queued for it [s]
DRAIN_PERIOD_S = 0.1
#: the per-sample topics each batched topic carries (building_vibration.link)
BATCH_COVERS = {BATCH_TOPIC: ("excitation", "wind/load"),
                STATE_BATCH_TOPIC: StepPayloads().topics}


def offered_qos(node: Node, topic: str) -> list[QosProfile]:
    """
    The QoS of the topic's publishers, from the graph.

    The graph reports history unknown and depth 0; for this package's own topics those
    two come from the topic catalogue.
    """
    own = TOPICS.get(topic.lstrip("/")) or TOPICS.get(topic)
    try:
        infos = node.get_publishers_info_by_topic(topic)
    except Exception:  # the graph is best effort; the catalogue's QoS is the fallback
        return []
    offered = []
    for info in infos:
        q = qos_description(info.qos_profile)
        if own is not None and q.depth == 0:
            q = dataclasses.replace(q, history=own.qos.history, depth=own.qos.depth)
        offered.append(q)
    return offered


def subscribe_raw(node: Node, names: Iterable[str],
                  handlers: Mapping[str, Callable[[bytes], None]],
                  recorder: Recorder | None, recorded: Iterable[str],
                  undecodable: Callable[[], None], depth: int | None = None) -> None:
    """
    One raw subscription per topic name: recorded (when in ``recorded``) and analysed.

    ``handlers[name]`` receives the CDR bytes; a :class:`~building_vibration.cdr.
    CdrError` it raises is counted through ``undecodable()``.  The sensor streams are
    read best-effort, which costs no acknowledgements (a consumer chooses, REP 2003): at
    1,000 samples/s with every topic recorded the reliable subscriptions lost state
    samples here.  ``depth`` deepens the streams' subscription queues (never below the
    catalogue's depth).
    """
    recorded = set(recorded) if recorder is not None else set()
    for name in dict.fromkeys(names):
        topic = TOPICS[name]
        full = absolute(node.resolve_topic_name(name) if not name.startswith("/") else name)
        try:
            msg_type = message_class(topic.type)
        except (ImportError, AttributeError):
            raise NodeStartError(f"topic {name}: message type {topic.type} is not "
                                 f"installed") from None
        qos = subscription_qos(topic.qos, depth)
        node.create_subscription(
            msg_type, name, _callback(full, topic.type, handlers.get(name),
                                      recorder if name in recorded else None, undecodable),
            rclpy_qos(qos), raw=True)


def subscription_qos(offered: QosProfile, depth: int | None = None) -> QosProfile:
    """
    The QoS the monitor subscribes a topic with.

    The sensor streams best-effort; the streams (state, IMUs, excitation) with a queue
    at least ``depth`` deep (never below the catalogue's).
    """
    qos = topics.SENSOR if offered == topics.OUTPUT else offered
    if depth is not None and qos in (topics.SENSOR, topics.STREAM):
        qos = dataclasses.replace(qos, depth=max(qos.depth, depth))
    return qos


def _callback(topic: str, type_name: str, handler: Callable[[bytes], None] | None,
              recorder: Recorder | None, undecodable: Callable[[], None]):
    def on_message(data: bytes, info: dict) -> None:
        if recorder is not None:
            recorder.write(topic, type_name, data, info["received_timestamp"],
                           info["source_timestamp"])
        if handler is not None:
            try:
                handler(data)
            except CdrError:
                undecodable()
    return on_message


def subscribe_batches(node: Node, handlers: Mapping[str, Callable[[Any, Any], None]],
                      recorder: Recorder | None, recorded: Iterable[str],
                      undecodable: Callable[[], None], depth: int | None = None,
                      link: InProcessLink | None = None) -> list[QueuedReader]:
    """
    Raw subscriptions of ``excitation/batch`` and ``state/batch``, for a monitor.

    A monitor with ``input_batches`` reads these in place of the per-sample topics they
    carry (:data:`BATCH_COVERS`).
    ``handlers[topic](stamps, rows)`` gets each batch's samples; the covered per-sample
    topics among ``recorded`` are recorded as the messages rebuilt from the batch by
    :mod:`building_vibration.link` (the bytes their publishers send), each logged at the
    batch's receive time.  An undecodable batch is counted through ``undecodable()``.

    With ``link`` (the one-process pipeline) the batches come from the nodes of this
    process instead: each topic's are queued (as deep as the subscription would be) and
    taken on the node's executor thread every :data:`DRAIN_PERIOD_S` - the recorder and
    the analysis stay on that one thread, and the executor wakes 10 times a second, not
    once a batch (woken by a guard condition for each batch, the monitor's executor took
    0.3 cores at 1 kHz; at 20 wakes a second the idle process took 2 % of a core more).  Returns
    those queues (:meth:`QueuedReader.drain` takes what is left when the node stops).
    """
    recorded = set(recorded) if recorder is not None else set()
    steps = StepPayloads()
    excitation: dict[tuple[str, ...], ExcitationPayloads] = {}

    # the per-sample topics each batch must be rebuilt into, decided once
    rebuilt = {topic: [t for t in covers if t in recorded]
               for topic, covers in BATCH_COVERS.items()}

    def rebuild(topic: str, stamps, names, rows) -> dict[str, list[bytes]]:
        wanted = rebuilt[topic]
        if not wanted:
            return {}
        if topic == STATE_BATCH_TOPIC:
            return steps.encode(stamps, rows, wanted)
        key = tuple(names)
        if key not in excitation:
            excitation[key] = ExcitationPayloads(names)
        exc, load = excitation[key].encode(stamps, rows)
        return {t: p for t, p in (("excitation", exc), ("wind/load", load)) if t in wanted}

    def callback(topic: str):
        handler, decode = handlers[topic], JointStateDecoder()
        full = {t: absolute(node.resolve_topic_name(t)) for t in BATCH_COVERS[topic]}

        def on_message(data: bytes, info: dict) -> None:
            try:
                stamps, names, rows = decode_batch(data, decode)
                payloads = rebuild(topic, stamps, names, rows)
            except CdrError:
                undecodable()
                return
            if recorder is not None:
                for name, messages in payloads.items():
                    recorder.write_many(full[name], TOPICS[name].type, messages,
                                        info["received_timestamp"], info["source_timestamp"])
            handler(stamps, rows)
        return on_message

    queues = []
    for topic in BATCH_COVERS:
        qos = subscription_qos(TOPICS[topic].qos, depth)
        if link is None:
            node.create_subscription(message_class(TOPICS[topic].type), topic,
                                     callback(topic), rclpy_qos(qos), raw=True)
            continue
        queue = QueuedReader(callback(topic), qos.depth)
        link.subscribe(node.resolve_topic_name(topic), queue.put)
        queues.append(queue)
    if queues:
        node.create_timer(DRAIN_PERIOD_S, lambda: [queue.drain() for queue in queues],
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
    return queues
