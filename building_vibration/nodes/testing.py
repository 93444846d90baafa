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
pytest fixtures for topic-level tests against the real pipeline (a pytest plugin).

Installed with the package and registered as the ``pytest11`` entry point
``building_vibration``, so any test can ask for the ``building_pipeline`` fixture (it
lives with the nodes because it drives ROS; the numerical core stays ROS-free)::

    def test_my_estimator_sees_the_fundamental(building_pipeline):
        run = building_pipeline(nodes=("simulator", "excitation"), rate=100.0, seed=3)
        states = run.wait_for_states(500)
        assert len(states) >= 500

Each call starts the chosen node executables (any of excitation, simulator, monitor,
replay) as processes on a private ROS_DOMAIN_ID (one per test session, 1-100 at
random unless ``BUILDING_VIBRATION_TEST_DOMAIN`` is set; one per pytest-xdist worker, see
:func:`session_domain_id`) with discovery on loopback,
waits until they stream, and returns a :class:`Pipeline` with the topic names, a test
node subscribed to them and helpers.  At the end of the test - passed, failed or
interrupted - every process it started is stopped by its pid (SIGINT, then SIGKILL
after a timeout) and its temporary directory removed.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Sequence

import pytest

__all__ = ["Pipeline", "NodeProcess", "Probe", "building_pipeline", "ros_probe", "ros_node",
           "node_environment", "session_domain_id", "wait_until"]

_DOMAIN: int | None = None


def session_domain_id() -> int:
    """
    The private ROS_DOMAIN_ID of this test session.

    ``BUILDING_VIBRATION_TEST_DOMAIN`` if set, else 1-100 at random.  Under pytest-xdist
    every worker gets its own: worker k of n (``gw<k>``) takes base + k, the base drawn
    from the run's id (the same in every worker) in 1..101 - n, or the given one.
    """
    global _DOMAIN
    if _DOMAIN is None:
        given = os.environ.get("BUILDING_VIBRATION_TEST_DOMAIN")
        worker = os.environ.get("PYTEST_XDIST_WORKER", "")
        if worker.startswith("gw") and worker[2:].isdigit():
            count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
            run = os.environ.get("PYTEST_XDIST_TESTRUNUID", "")
            base = int(given) if given else random.Random(run).randint(1, max(1, 101 - count))
            _DOMAIN = base + int(worker[2:])
        else:
            _DOMAIN = int(given) if given else random.Random(os.getpid()).randint(1, 100)
    return _DOMAIN


def node_environment(domain_id: int | None = None) -> dict[str, str]:
    """This process's environment on the private domain (default: the session's) and loopback."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(session_domain_id() if domain_id is None else domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def wait_until(predicate: Callable[[], bool], timeout: float, step: float = 0.05) -> bool:
    """Poll ``predicate`` every ``step`` s until it is true or ``timeout`` s passed."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


class NodeProcess:
    """
    One node executable started as a process on a private domain, output in a log file.

    ``params`` is a mapping or (name, value) pairs, given as ``-p name:=value`` (booleans
    as ``true``/``false``); ``ros_args`` go before them, ``before`` before ``--ros-args``
    (the executable's own options, e.g. the pipeline's ``--nodes``); ``env`` adds or replaces
    environment variables (e.g. PYTHONPATH to run another checkout's nodes).
    :meth:`stop` sends SIGINT by pid and returns the exit status (SIGKILL and ``None``
    after the timeout).
    """

    def __init__(self, name: str, params=(), log_dir: str | Path | None = None, *,
                 domain_id: int | None = None, ros_args: Sequence[str] = (),
                 preexec_fn: Callable[[], None] | None = None,
                 env: dict[str, str] | None = None, before: Sequence[str] = ()) -> None:
        from building_vibration.runner import node_command
        self.name = name
        items = params.items() if isinstance(params, dict) else params
        args = [*before, "--ros-args", *ros_args]
        for key, value in items:
            text = str(value).lower() if isinstance(value, bool) else str(value)
            args += ["-p", f"{key}:={text}"]
        domain = session_domain_id() if domain_id is None else domain_id
        self.log_path = (Path(log_dir or tempfile.gettempdir())
                         / f"{name}-{domain}-{time.monotonic_ns()}.log")
        with open(self.log_path, "w") as log:
            self.proc = subprocess.Popen(node_command(name) + args,
                                         env={**node_environment(domain), **(env or {})},
                                         stdout=log,
                                         stderr=subprocess.STDOUT, preexec_fn=preexec_fn)

    @property
    def pid(self) -> int:
        """The process id."""
        return self.proc.pid

    def interrupt(self) -> None:
        """Send SIGINT by pid (once; nothing if it has exited)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)

    def stop(self, timeout: float = 20.0) -> int | None:
        """SIGINT by pid; the exit status (``None`` if it had to be killed)."""
        self.interrupt()
        return self.wait(timeout)

    def wait(self, timeout: float = 20.0) -> int | None:
        """Wait for the exit status; SIGKILL and ``None`` after ``timeout`` s."""
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            return None

    def log(self) -> str:
        """Everything the process printed so far."""
        return self.log_path.read_text() if self.log_path.exists() else ""


class Probe:
    """
    A test-side node in its own rclpy Context on a private domain, spinning in a thread.

    :meth:`collect` and :meth:`collect_raw` subscribe (sensor-data QoS unless given) and
    return lists that fill with (arrival time [s], message); :meth:`close` shuts it down.
    """

    def __init__(self, name: str = "probe", domain_id: int | None = None) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        # The test node stays on loopback too, unless the user chose otherwise (rmw reads
        # the variable when the context is initialised).
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.context = Context()
        rclpy.init(context=self.context,
                   domain_id=session_domain_id() if domain_id is None else domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        try:  # less CPU per message than the single-threaded executor (docs/realtime.md)
            from rclpy.experimental import EventsExecutor
            self.executor = EventsExecutor(context=self.context)
        except ImportError:
            self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # shutting down
                break

    def collect(self, msg_type, topic: str, qos=None, raw: bool = False) -> list:
        """Subscribe; a list filling with (arrival time [s], message or CDR bytes)."""
        from building_vibration.nodes.common import SENSOR_QOS
        box: list = []
        self.node.create_subscription(msg_type, topic,
                                      lambda m: box.append((time.monotonic(), m)),
                                      qos or SENSOR_QOS, raw=raw)
        return box

    def collect_raw(self, msg_type, topic: str, qos=None) -> list:
        """
        Like :meth:`collect`, but the payloads stay CDR bytes.

        Decode them with :mod:`building_vibration.cdr`: no Python message conversion, so
        a busy test process keeps up with fast streams.
        """
        return self.collect(msg_type, topic, qos, raw=True)

    def wait_for_publisher(self, topic: str, count: int = 1, timeout: float = 30.0) -> bool:
        """Wait until ``count`` publishers of ``topic`` are discovered, then settle."""
        ok = wait_until(lambda: self.node.count_publishers(topic) >= count, timeout)
        time.sleep(0.5)
        return ok

    def close(self) -> None:
        """Destroy the node and shut its context down."""
        import rclpy
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=2)


@dataclass
class Pipeline:
    """
    A running pipeline: its processes, topic names and a subscribed test probe.

    ``states`` fills with (arrival time [s], sensor_msgs/JointState) of ``state``;
    ``diagnostics_log`` with the DiagnosticStatus messages on /diagnostics.
    """

    directory: Path
    domain_id: int
    processes: dict[str, NodeProcess] = field(default_factory=dict)
    topics: dict[str, str] = field(default_factory=dict)
    states: list = field(default_factory=list)
    diagnostics_log: list = field(default_factory=list)
    probe: Probe | None = None

    @property
    def node(self):
        """The test's rclpy node (publish or subscribe on it)."""
        return self.probe.node if self.probe is not None else None

    def log(self, name: str) -> str:
        """The output of one node process."""
        proc = self.processes.get(name)
        return proc.log() if proc is not None else ""

    def wait_for_states(self, count: int, timeout: float = 60.0) -> list:
        """Wait until ``count`` state messages arrived; return them (JointState)."""
        if not wait_until(lambda: len(self.states) >= count, timeout):
            raise AssertionError(f"{len(self.states)} of {count} states in {timeout} s; "
                                 f"logs in {self.directory}")
        return [m for _, m in self.states[:count]]

    def diagnostics(self, node_name: str) -> dict[str, str]:
        """The latest /diagnostics key-values of one node ({} before its first status)."""
        for status in reversed(self.diagnostics_log):
            if status.name.endswith(f"/{node_name}"):
                return {kv.key: kv.value for kv in status.values}
        return {}

    def inject(self, inputs, rate: float, start_ns: int = 1_000_000_000) -> None:
        """
        Publish an excitation sequence onto ``excitation``.

        The sequence is (N, 6) [Uz, Uz', Uy, Uy', W, M_W] (SI), at ``rate`` samples per
        second (start the pipeline without the
        excitation node to drive the simulator yourself).
        """
        from sensor_msgs.msg import JointState

        from building_vibration.nodes.common import STREAM_QOS, to_time
        from building_vibration.structure import INPUT_NAMES
        pub = self.node.create_publisher(JointState, self.topics["excitation"], STREAM_QOS)
        wait_until(lambda: pub.get_subscription_count() >= 1, 30)
        time.sleep(0.3)
        dt_ns = round(1e9 / rate)
        msg = JointState(name=list(INPUT_NAMES))
        for k, row in enumerate(inputs):
            msg.header.stamp = to_time(start_ns + k * dt_ns)
            msg.position = [float(v) for v in row]
            pub.publish(msg)
            time.sleep(1.0 / rate)

    def stop(self, timeout: float = 20.0) -> dict[str, int | None]:
        """Stop every process (SIGINT by pid, SIGKILL after ``timeout``); exit statuses."""
        for proc in self.processes.values():
            proc.interrupt()
        return {name: proc.wait(timeout) for name, proc in self.processes.items()}

    def close(self) -> None:
        """Stop the processes and the test probe; remove the temporary directory."""
        self.stop()
        if self.probe is not None:
            self.probe.close()
        shutil.rmtree(self.directory, ignore_errors=True)


def _probe(pipeline: Pipeline) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    probe = Probe("building_pipeline_test", pipeline.domain_id)
    pipeline.probe = probe
    pipeline.states = probe.collect(JointState, pipeline.topics["state"])

    def on_diagnostics(msg: DiagnosticArray) -> None:
        pipeline.diagnostics_log.extend(msg.status)

    probe.node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 50)


@pytest.fixture
def ros_probe() -> Iterator[Probe]:
    """A :class:`Probe` on the session's private domain, closed after the test."""
    pytest.importorskip("rclpy", reason="rclpy is not importable: the probe needs ROS 2")
    probe = Probe()
    yield probe
    probe.close()


@pytest.fixture
def ros_node(tmp_path: Path) -> Iterator[Callable[..., NodeProcess]]:
    """
    Start single node processes: ``ros_node(name, params, **kwargs)`` -> :class:`NodeProcess`.

    Logs go to the test's ``tmp_path`` and so do a monitor's recordings unless
    ``record_directory`` is given; every process still running after the test is
    stopped by its pid.
    """
    pytest.importorskip("rclpy", reason="rclpy is not importable: the nodes need ROS 2")
    started: list[NodeProcess] = []

    def start(name: str, params=(), **kwargs) -> NodeProcess:
        items = list(params.items() if isinstance(params, dict) else params)
        if name == "monitor" and not any(key == "record_directory" for key, _ in items):
            items.append(("record_directory", tmp_path))
        node = NodeProcess(name, items, kwargs.pop("log_dir", tmp_path), **kwargs)
        started.append(node)
        return node

    yield start
    for node in started:
        node.stop()


@pytest.fixture
def building_pipeline() -> Iterator[Callable[..., Pipeline]]:
    """
    Start a pipeline: a factory fixture, removed after the test.

    ``building_pipeline(nodes=..., rate=..., seed=..., ...)`` starts a pipeline and
    returns a :class:`Pipeline`; everything is stopped and removed after the test.

    Arguments: ``nodes`` (default simulator and excitation; add "monitor", or give
    "replay" with ``replay=path``), ``rate`` [Hz], ``seed``, ``real_time_factor``,
    ``duration`` (simulated s; 0: until stopped), ``config`` (building YAML),
    ``overrides`` (section.key=value), ``replay`` (a log to play instead of the
    excitation node), ``params`` ({node: {name: value}} extra ROS parameters),
    ``wait`` (wait for the first state, default True), ``link_batch`` (samples per
    message on the internal links; default as the runner's,
    :func:`building_vibration.link.link_parameters`).
    """
    pytest.importorskip("rclpy", reason="rclpy is not importable: the pipeline fixture "
                        "needs ROS 2")
    started: list[Pipeline] = []

    def factory(nodes: Sequence[str] = ("simulator", "excitation"), *, rate: float = 200.0,
                seed: int = 0, real_time_factor: float = 1.0, duration: float = 0.0,
                config: str | None = None, overrides: Sequence[str] = (),
                replay: str | None = None, params: dict | None = None,
                wait: bool = True, link_batch: int | None = None) -> Pipeline:
        from building_vibration.link import link_parameters
        link = (link_parameters(real_time_factor, link_batch) if "excitation" in nodes
                else {})
        pipeline = Pipeline(Path(tempfile.mkdtemp(prefix="building_pipeline_")),
                            session_domain_id())
        started.append(pipeline)
        pipeline.topics = {"excitation": "/excitation", "state": "/state",
                           "roof_imu": "/roof/imu", "foundation_imu": "/foundation/imu",
                           "modal": "/modal", "psd": "/psd", "statistics": "/statistics",
                           "diagnostics": "/diagnostics"}
        _probe(pipeline)
        extra = params or {}
        common = {"rate": float(rate), "overrides": "[" + ",".join(
            f"'{o}'" for o in overrides) + "]" if overrides else "['']"}
        if config:
            common["building_config"] = str(Path(config).resolve())
        sim_time = real_time_factor != 1.0
        order = [n for n in ("simulator", "monitor", "replay", "excitation") if n in nodes]
        for name in order:
            p = dict(common) if name != "replay" else {}
            if name in ("simulator", "monitor") and sim_time:
                p["use_sim_time"] = True
            p.update(link.get(name, {}))
            if name == "monitor":
                p.update(record=False, publish_period=1.0)
            if name == "excitation":
                p.update(seed=int(seed), real_time_factor=float(real_time_factor),
                         duration=float(duration),
                         wait_for_subscribers=sum(n in nodes for n in ("simulator",
                                                                      "monitor")))
            if name == "replay":
                if not replay:
                    raise ValueError("nodes include 'replay': give replay=<log>")
                p.update(file=str(replay), wait_for_subscribers=1)
            p.update(extra.get(name, {}))
            pipeline.processes[name] = NodeProcess(name, p, pipeline.directory,
                                                   domain_id=pipeline.domain_id)
            if name == "simulator":
                if not wait_until(lambda: pipeline.node.count_publishers(
                        pipeline.topics["state"]) >= 1, 30):
                    raise AssertionError(f"simulator did not come up:\n{pipeline.log(name)}")
        if wait and ("excitation" in nodes or "replay" in nodes):
            pipeline.wait_for_states(1, timeout=60.0)
        return pipeline

    yield factory
    for pipeline in started:
        pipeline.close()
