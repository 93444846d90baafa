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
What the nodes share: parameters, QoS, diagnostics, main.

Node code leaves the DDS environment (ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_DOMAIN_ID) to
the user; the Makefile, the runner, the benchmarks and the tests set the loopback
default these machines need.

The QoS profiles are built from the ROS-free descriptions of
:mod:`building_vibration.topics` (one source, also written into recorded files):

- ``excitation``: RELIABLE, VOLATILE, KEEP_LAST 2000 (:data:`STREAM_QOS`).  The
  simulator must integrate every sample, so it subscribes reliably.
- output streams (``state``, IMUs) and the clock: BEST_EFFORT, VOLATILE, KEEP_LAST 200
  (:data:`SENSOR_QOS`): a slow reader loses samples (the monitor counts them) but can
  never hold up the simulator.  Seen here: a reliable state publisher stalled the
  simulator when a reader fell behind.
- static information (``modal``): RELIABLE, TRANSIENT_LOCAL, depth 1, for late joiners.
"""

from __future__ import annotations

import _thread
import faulthandler
import importlib
import json
import math
import os
import signal
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import rclpy
import rclpy.exceptions
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.guard_condition import GuardCondition
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from building_vibration import topics
from building_vibration.config import Config, load_config, with_values
from building_vibration.errors import BuildingVibrationError
from building_vibration.excitation import build_scenario
from building_vibration.msgdefs import QosProfile
from building_vibration.node_parameters import BUILDING, EXECUTORS, Parameter
from building_vibration.parameters import resolve

__all__ = ["TolerantExecutor", "InputThread", "STREAM_QOS", "SENSOR_QOS", "STATIC_QOS",
           "OUTPUT_QOS",
           "NodeStartError",
           "rclpy_qos", "qos_description", "message_class",
           "declare", "declare_all", "load_model_config", "build_model", "to_time", "stamp_ns",
           "diagnostic_array", "run_node", "run_nodes", "write_summary", "RateMeter", "OK", "WARN",
           "ERROR", "LEVELS", "SetParametersResult", "wait_for_readers"]

_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}
_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE,
                "best_effort": ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {"volatile": DurabilityPolicy.VOLATILE,
               "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}


def rclpy_qos(profile: QosProfile) -> QoSProfile:
    """
    The rclpy QoS of a recorded/catalogued profile.

    Policies a file may hold but a
    publisher cannot offer (unknown, system default; depth 0 from the graph) become
    keep_last 10, reliable, volatile - what rosbag2 plays with.
    """
    return QoSProfile(history=_HISTORY.get(profile.history, HistoryPolicy.KEEP_LAST),
                      depth=profile.depth if profile.depth > 0 else 10,
                      reliability=_RELIABILITY.get(profile.reliability,
                                                   ReliabilityPolicy.RELIABLE),
                      durability=_DURABILITY.get(profile.durability,
                                                 DurabilityPolicy.VOLATILE))


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type`` (rosidl_runtime_py is not needed)."""
    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def qos_description(qos) -> QosProfile:
    """A publisher's rclpy QoS (e.g. from the graph API) as a recorded profile."""
    def name(policy, default):
        text = getattr(policy, "name", str(policy)).lower()
        return text if text else default

    return QosProfile(history=name(qos.history, "keep_last"), depth=int(qos.depth),
                      reliability=name(qos.reliability, "reliable"),
                      durability=name(qos.durability, "volatile"))


STREAM_QOS = rclpy_qos(topics.STREAM)
SENSOR_QOS = rclpy_qos(topics.SENSOR)
STATIC_QOS = rclpy_qos(topics.STATIC)
OUTPUT_QOS = rclpy_qos(topics.OUTPUT)
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
#: the diagnostic level of the core's severities 0, 1, 2
LEVELS = (OK, WARN, ERROR)


class NodeStartError(BuildingVibrationError):
    """A node cannot start; the message is logged as one line and the node exits 2."""


def _describe(default) -> str:
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, float):
        return "double (an integer is accepted)"
    if isinstance(default, int):
        return "integer"
    if isinstance(default, str):
        return "string"
    if isinstance(default, list) and default and isinstance(default[0], float):
        return "list of doubles"
    return "list of strings"


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _checked(name: str, value, default, low, high):
    """
    The value of a parameter converted to its default's type, or an error message.

    Doubles accept integers (``-p rate:=100``, launch's ``rate:=100``): every parameter
    is declared with dynamic typing and checked here, so the value a user gives is in
    the message.
    """
    allowed = f" (allowed: {low} to {high})" if low is not None else ""
    wrong = (f"parameter {name}: wrong type ({type(value).__name__} {value!r}); expected "
             f"{_describe(default)}{allowed}")
    if isinstance(default, bool):
        if not isinstance(value, bool):
            return None, wrong
    elif isinstance(default, float):
        if not _number(value):
            return None, wrong
        value = float(value)
        if not math.isfinite(value):
            return None, f"parameter {name} = {value}: not a finite number{allowed}"
    elif isinstance(default, int):
        if not isinstance(value, int) or isinstance(value, bool):
            return None, wrong
    elif isinstance(default, str):
        if not isinstance(value, str):
            return None, wrong
    elif isinstance(default, list):
        floats = bool(default) and isinstance(default[0], float)
        items = list(value) if isinstance(value, (list, tuple)) else None
        if items is None or not all(_number(v) if floats else isinstance(v, str)
                                    for v in items):
            return None, wrong
        value = [float(v) for v in items] if floats else items
    if low is not None and not (low <= value <= high):
        return None, f"parameter {name} = {value}: out of range{allowed}"
    return value, None


_SPECS = "_building_vibration_parameter_specs"


def declare(node: Node, name: str, default, description: str, *, read_only: bool = False,
            low: float | None = None, high: float | None = None):
    """
    Declare a parameter with a descriptor (description with units and range, read_only).

    Returns the value, converted to the default's type (an integer for a double is
    accepted).  Raises :class:`NodeStartError` naming the parameter, the value given and
    what is allowed.  A parameter that may change at run time is checked the same way
    when it is set (the set is refused with that reason).
    """
    allowed = f" (allowed: {low} to {high})" if low is not None else ""
    descriptor = ParameterDescriptor(description=description + allowed, read_only=read_only,
                                     dynamic_typing=True)
    value = node.declare_parameter(name, default, descriptor).value
    checked, error = _checked(name, value, default, low, high)
    if error:
        raise NodeStartError(error)
    if not read_only:
        specs = getattr(node, _SPECS, None)
        if specs is None:
            specs = {}
            setattr(node, _SPECS, specs)
            node.add_on_set_parameters_callback(lambda params: _check_sets(specs, params))
        specs[name] = (default, low, high)
    return checked


def _check_sets(specs: dict, params) -> SetParametersResult:
    for p in params:
        if p.name in specs:
            _, error = _checked(p.name, p.value, *specs[p.name])
            if error:
                return SetParametersResult(successful=False, reason=error)
    return SetParametersResult(successful=True)


_CLOCK_FIXED = "_building_vibration_clock_fixed"


def _refuse_clock_change(params) -> SetParametersResult:
    """use_sim_time is chosen at start: a live switch would silently stop the timers."""
    for p in params:
        if p.name == "use_sim_time":
            return SetParametersResult(
                successful=False, reason="use_sim_time is fixed when the node starts (its "
                "timers, stamps and diagnostics follow that clock); restart the node with "
                "-p use_sim_time:=true or false")
    return SetParametersResult(successful=True)


def declare_all(node: Node, table: Sequence[Parameter],
                config: Config | None = None) -> dict[str, Any]:
    """
    Declare a node's parameter table (building_vibration.node_parameters); the values.

    A parameter whose default is a type takes it from ``config`` (its ``config_key``).
    Raises :class:`NodeStartError` for a value of the wrong type or out of range.  The
    node's ``use_sim_time`` is fixed from then on (a live change is refused).
    """
    if not getattr(node, _CLOCK_FIXED, False):
        setattr(node, _CLOCK_FIXED, True)
        node.add_on_set_parameters_callback(_refuse_clock_change)
    values: dict[str, Any] = {}
    for p in table:
        default = p.default
        if isinstance(default, type):
            if config is None or p.config_key is None:
                raise TypeError(f"parameter {p.name}: its default comes from the "
                                f"configuration")
            section, key = p.config_key.split(".")
            default = default(config[section][key])
        values[p.name] = declare(node, p.name, default, p.description,
                                 read_only=p.read_only, low=p.low, high=p.high)
    return values


def load_model_config(node: Node) -> Config:
    """
    Declare ``building_config`` and ``overrides`` and load the building YAML, once.

    Returns the validated configuration (SI); the node applies its own ROS parameters
    with :func:`building_vibration.config.with_values` and builds the model with
    :func:`build_model`.  Raises :class:`NodeStartError` with the configuration's own
    message.
    """
    given = declare_all(node, BUILDING)
    try:
        return load_config(given["building_config"] or None,
                           [o for o in given["overrides"] if o])
    except BuildingVibrationError as exc:
        raise NodeStartError(str(exc)) from None


def build_model(config: Config, values: dict | None = None):
    """
    The node's configuration with its ROS parameters applied, and what follows from it.

    ``values`` maps ``section.key`` to a parameter's value (see
    :func:`building_vibration.config.with_values`).  Returns (config, physical
    parameters, excitation scenario); raises :class:`NodeStartError`.
    """
    try:
        config = with_values(config, values or {})
        params = resolve(config)
        return config, params, build_scenario(config, params)
    except (BuildingVibrationError, ValueError) as exc:
        raise NodeStartError(str(exc)) from None


def diagnostic_array(node: Node, level: bytes, message: str, values: dict) -> DiagnosticArray:
    """One DiagnosticStatus named after the node, with its key-value pairs."""
    status = DiagnosticStatus(level=level, name=f"building_vibration/{node.get_name()}",
                              message=message, hardware_id="building_vibration")
    values = {**values, "take_failures": TolerantExecutor.take_failures}
    status.values = [KeyValue(key=k, value=(f"{v:.6g}" if isinstance(v, float) else str(v)))
                     for k, v in values.items()]
    array = DiagnosticArray(status=[status])
    array.header.stamp = node.get_clock().now().to_msg()
    return array


def to_time(ns: int) -> Time:
    """builtin_interfaces/Time of an integer number of nanoseconds."""
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def stamp_ns(msg) -> int:
    """A stamped message's header time as integer nanoseconds."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def write_summary(path: str, summary: Mapping[str, Any]) -> None:
    """Write a node's end-of-run summary as JSON (for the runner); '' writes nothing."""
    if path:
        summary = {**summary, "take_failures": TolerantExecutor.take_failures}
        tmp = Path(path + ".tmp")
        tmp.write_text(json.dumps(summary, indent=1))
        tmp.replace(path)


def wait_for_readers(count: Callable[[], int], wanted: int, timeout: float,
                     stop: threading.Event, settle: float = 0.2) -> int:
    """
    Wait until ``count()`` reaches ``wanted``, ``timeout`` [s] passes or ``stop`` is set.

    Then sleep ``settle`` [s] (matched subscriptions take a moment to start receiving)
    and return the count.
    """
    deadline = time.monotonic() + timeout
    while count() < wanted and time.monotonic() < deadline and not stop.is_set():
        time.sleep(0.05)
    if settle > 0:
        time.sleep(settle)
    return count()


class RateMeter:
    """Measures the achieved rate of events over a sliding window of wall time."""

    def __init__(self, window: float = 2.0) -> None:
        self.window = window
        self._times: list[float] = []

    def tick(self, count: int = 1) -> None:
        """Count ``count`` events now."""
        now = time.monotonic()
        self._times.extend([now] * count)
        cut = now - self.window
        if self._times[0] < cut:
            i = 0
            while i < len(self._times) and self._times[i] < cut:
                i += 1
            del self._times[:i]

    @property
    def rate(self) -> float:
        """Events per second over the window [Hz] (0 until two instants are known)."""
        times = self._times
        if len(times) < 2:
            return 0.0
        span = times[-1] - times[0]  # one burst of events so far: no span yet
        return (len(times) - 1) / span if span > 0 else 0.0


class TolerantExecutor(SingleThreadedExecutor):
    """
    A single-threaded executor that survives a failed message conversion.

    rclpy 7.1.6 from the PyPI wheels was seen (here, at about 10^4 messages/s) to fail
    now and then converting a received message to Python ("RuntimeError: Unable to
    convert call argument '0' to Python object" from take_message), which ends spin()
    and the node.  This executor drops that one message instead and counts it in
    :attr:`take_failures` (reported on /diagnostics); the stream's own gap detection
    then sees the missing sample.

    It is the package's only use of a private rclpy API (``Executor._take_subscription``,
    the executor's hook that takes one message); ``test_layout.py`` fails when that hook
    disappears or changes its signature in a new rclpy.
    """

    take_failures = 0

    def _take_subscription(self, sub):
        try:
            return super()._take_subscription(sub)
        except RuntimeError:
            TolerantExecutor.take_failures += 1
            return None

    def drain(self, subscriptions: Sequence, limit: int = 1000) -> int:
        """
        Take and run the messages already waiting on ``subscriptions``; how many.

        rclpy's executor waits once per message on a wait set rebuilt over every entity
        of the node (about 150 us of CPU per message here); after one wait, taking every
        ready message costs a fraction of that.  ``run_node`` calls this after each
        ``spin_once`` for the node's raw subscriptions, at most ``limit`` messages at a
        time so timers and services still get their turn.  It takes through the same
        hook as the executor (``_take_subscription``, whose handler it runs at once), so
        nothing else of rclpy's is relied on; the callbacks must be plain functions.
        """
        taken = 0
        for sub in subscriptions:
            while taken < limit:
                handler = self._take_subscription(sub)
                if handler is None:
                    break
                run = handler()
                try:
                    run.send(None)
                except StopIteration:
                    pass
                else:
                    run.close()
                    raise RuntimeError(f"{sub.topic_name}: an asynchronous callback "
                                       f"cannot be drained")
                taken += 1
        return taken


class InputThread:
    """
    One raw subscription served by a thread of its own, from a persistent wait set.

    rclpy's executors rebuild a wait set over every entity of the node (services, timers,
    QoS events: about 20 for the simulator) for each wait, and were woken about three
    times per message (measured: at 200 Hz the simulator took 58 % of a core reading
    through its executor, 23 % through this thread; docs/realtime.md).  This thread waits
    on a wait set made once, holding only the subscription and a guard condition (to be
    woken at :meth:`close`), and takes every message that is ready after each wait,
    calling ``callback(data)`` with the raw bytes, in order.  The node's executor keeps
    its timers, services and parameters and never sees the subscription.

    It relies on rclpy's private API, all of it here: ``_rclpy.WaitSet`` (the class the
    executors wait on), ``Subscription.handle.take_message`` (how they take a message)
    and ``Node._subscriptions`` (the list the executors read the subscriptions from,
    which the subscription leaves while this thread serves it and re-joins at
    :meth:`close`, so ``destroy_node`` destroys it).  ``test_layout.py`` fails when any
    of these changes; :meth:`start` returns False (and the subscription stays with the
    executor, drained by :func:`run_nodes`) when they are missing at run time.
    A message that cannot be converted is dropped and counted as
    :class:`TolerantExecutor` does; a callback that raises ends the thread and stops
    :func:`run_nodes`, which prints the traceback and exits 1 (as an executor would).
    """

    #: what the callbacks of every input thread of the process raised
    failures: list[BaseException] = []

    def __init__(self, node: Node, subscription, callback: Callable[[bytes], None]) -> None:
        self.node, self.sub, self.callback = node, subscription, callback
        self.taken = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._guard: Any = None

    def start(self) -> bool:
        """Serve the subscription from the thread; False: rclpy lacks what it needs."""
        try:
            from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
            subscriptions = self.node._subscriptions
            context = self.node.context
            # not the node's: the executor never waits on it (the EventsExecutor cannot)
            self._guard = GuardCondition(None, None, context=context)
            with context.handle:  # type: ignore[union-attr]
                wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, context.handle)
            subscriptions.remove(self.sub)
        except (ImportError, AttributeError, TypeError, ValueError):
            if self._guard is not None:
                self._guard.destroy()
                self._guard = None
            return False
        # Its QoS event handlers too: they share the subscription's condition in Fast DDS,
        # so each message woke the executor (about 3 empty waits a message, measured).
        for handler in self.sub.event_handlers:
            self.node.remove_waitable(handler)
        self._thread = threading.Thread(target=self._serve, args=(wait_set,), daemon=True,
                                        name=f"input {self.sub.topic_name}")
        self._thread.start()
        return True

    def _serve(self, wait_set) -> None:
        handle, msg_type, guard = self.sub.handle, self.sub.msg_type, self._guard.handle
        while not self._stop.is_set():
            with handle, guard:
                wait_set.clear_entities()
                wait_set.add_subscription(handle)
                wait_set.add_guard_condition(guard)
                wait_set.wait(100_000_000)  # [ns]: the stop flag is looked at 10 times a s
            while not self._stop.is_set():
                try:
                    with handle:
                        taken = handle.take_message(msg_type, True)
                except RuntimeError:  # the conversion failure TolerantExecutor counts
                    TolerantExecutor.take_failures += 1
                    continue
                if taken is None:
                    break
                try:
                    self.callback(taken[0])
                except BaseException as exc:  # a bug: end the process as a spin would
                    InputThread.failures.append(exc)
                    _thread.interrupt_main()
                    return
                self.taken += 1

    def close(self) -> None:
        """Stop the thread and give the subscription back to the node (to be destroyed)."""
        if self._thread is None:
            return
        self._stop.set()
        self._guard.trigger()
        self._thread.join()
        self._thread = None
        self._guard.destroy()
        for handler in self.sub.event_handlers:
            self.node.add_waitable(handler)
        self.node._subscriptions.append(self.sub)


def in_process_reader(callback: Callable[[Any, Any], None]) -> Callable[[Any, Any], None]:
    """
    ``callback`` as a reader of an :class:`~building_vibration.link.InProcessLink`.

    It runs on the publishing node's thread; what it raises is a bug of the reader, so,
    as with :class:`InputThread`, it is kept in ``InputThread.failures`` and the main
    thread is interrupted: :func:`run_nodes` prints it and exits 1 (the publisher's
    thread ends with it).
    """
    def read(data: Any, info: Any) -> None:
        try:
            callback(data, info)
        except BaseException as exc:
            InputThread.failures.append(exc)
            _thread.interrupt_main()
            raise
    return read


def _executor(node: Node):
    """
    The executor the node's ``executor`` parameter names (single when it has none).

    Both are spun by ``run_node``'s ``spin_once`` loop, which is what keeps SIGINT and
    SIGTERM working with the EventsExecutor (its own ``spin()`` does not return on them).
    """
    name = node.get_parameter("executor").value if node.has_parameter("executor") else \
        EXECUTORS[0]
    if name == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    if name != "single":
        raise NodeStartError(f"parameter executor = {name!r}: allowed "
                             f"{', '.join(EXECUTORS)}")
    return TolerantExecutor()


def _rcl_reason(exc: BaseException) -> str:
    """Rcl's error text without its prefix and source locations (one line)."""
    text = " ".join(str(exc).split()).removeprefix("failed to initialize rcl: ")
    return text.split(", at /")[0]


#: after this long stopping (SIGINT/SIGTERM) a node prints every thread's stack [s] ...
SHUTDOWN_TIMEOUT = 10.0
#: ... and after this long it exits with status 1 instead of hanging (a long recording
#: may take seconds to finalise, so this is well beyond any normal stop) [s]
SHUTDOWN_LIMIT = 60.0


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None,
             until: Callable[[Node], bool] | None = None) -> int:
    """
    Run a node: initialise rclpy, build it, spin, stop and shut down.

    Spins until SIGINT/SIGTERM (or ``until(node)``), then stops the node's threads
    (the node's ``destroy_node``) while the context is still valid, and shuts down.

    rclpy's own signal handlers are not installed: they would invalidate the context
    (and every publisher a worker thread is still using) before the node could stop its
    threads.  SIGINT and SIGTERM set a flag the spin loop checks every 0.1 s.

    Returns 0 after a clean shutdown, 2 when the node could not start (one log line).
    A shutdown still running after :data:`SHUTDOWN_TIMEOUT` prints every thread's stack;
    one still running after :data:`SHUTDOWN_LIMIT` exits with status 1 (never a hang).
    """
    return run_nodes([factory], args,
                     None if until is None else (lambda nodes: until(nodes[0])))


def _spin(node: Node, executor, stop: threading.Event,
          until: Callable[[], bool] | None = None) -> None:
    """Spin ``node`` until ``stop`` is set, rclpy shuts down or ``until()``; drain raw reads."""
    # The raw subscriptions (the streams) are drained after each wait (TolerantExecutor)
    drained = ([sub for sub in node.subscriptions if sub.raw]
               if isinstance(executor, TolerantExecutor) else [])
    while not stop.is_set() and rclpy.ok() and not (until is not None and until()):
        executor.spin_once(timeout_sec=0.1)
        if drained:
            executor.drain(drained)


def run_nodes(factories: Sequence[Callable[[], Node]], args: Sequence[str] | None = None,
              until: Callable[[list[Node]], bool] | None = None) -> int:
    """
    Run several nodes in one process (:func:`run_node` is this with one node).

    The nodes are built in the order given; each has its own executor (its ``executor``
    parameter), and every node after the first is spun by a thread of its own, so that a
    node's long callback (the monitor's spectra) does not delay another's (the
    simulator's stepping).  SIGINT/SIGTERM, ``until(nodes)`` or a failure in any spin
    thread stops them all: they are destroyed in the reverse order of their building.
    Exit status as :func:`run_node`; 1 when a spin thread raised (its traceback printed).
    """
    try:
        rclpy.init(args=None if args is None else list(args),
                   signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:  # rcl refuses the arguments: params file, remap, log level
        print(f"building_vibration: cannot start: {_rcl_reason(exc)}", file=sys.stderr)
        return 2
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    nodes: list[Node] = []
    threads: list[threading.Thread] = []
    failures: list[BaseException] = []

    def spin_thread(node: Node, executor) -> None:
        try:
            _spin(node, executor, stop)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except BaseException as exc:  # reported by the main thread, which then stops all
            failures.append(exc)
            stop.set()

    try:
        try:
            for factory in factories:
                nodes.append(factory())
        except rclpy.exceptions.ParameterException as exc:  # e.g. use_sim_time:=maybe
            raise NodeStartError(f"parameter: {exc}") from None
        executors = [_executor(node) for node in nodes]
        for node, executor in zip(nodes, executors):
            executor.add_node(node)
        for node, executor in zip(nodes[1:], executors[1:]):
            threads.append(threading.Thread(target=spin_thread, args=(node, executor),
                                            name=f"spin {node.get_name()}", daemon=True))
            threads[-1].start()
        _spin(nodes[0], executors[0], stop,
              None if until is None else (lambda: until(nodes)))
    except BuildingVibrationError as exc:  # NodeStartError, or a core refusal at start
        rclpy.logging.get_logger("building_vibration").error(str(exc))
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        stop.set()
        watchdogs = [threading.Timer(SHUTDOWN_TIMEOUT, _shutdown_slow),
                     threading.Timer(SHUTDOWN_LIMIT, _shutdown_stuck)]
        for watchdog in watchdogs:
            watchdog.daemon = True
            watchdog.start()
        for thread in threads:
            thread.join()
        for node in reversed(nodes):
            node.destroy_node()  # each node stops its threads there first
        rclpy.try_shutdown()
        for watchdog in watchdogs:
            watchdog.cancel()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    failures += InputThread.failures
    if failures:
        traceback.print_exception(failures[0])
        return 1
    return 0


def _shutdown_slow() -> None:
    """A shutdown still running: say so with every thread's stack (and go on waiting)."""
    print(f"building_vibration: shutdown not finished after {SHUTDOWN_TIMEOUT:g} s "
          f"(exit status 1 after {SHUTDOWN_LIMIT:g} s); the threads' stacks follow",
          file=sys.stderr, flush=True)
    faulthandler.dump_traceback(file=sys.stderr, all_threads=True)


def _shutdown_stuck() -> None:
    """A shutdown that did not finish: exit 1 rather than hang."""
    print(f"building_vibration: shutdown did not finish within {SHUTDOWN_LIMIT:g} s; exit "
          f"status 1", file=sys.stderr, flush=True)
    faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
    os._exit(1)
