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
random unless ``BUILDING_VIBRATION_TEST_DOMAIN`` is set) with discovery on loopback,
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
from typing import Callable, Sequence

import pytest

__all__ = ["Pipeline", "building_pipeline", "session_domain_id", "wait_until"]

_DOMAIN: int | None = None


def session_domain_id() -> int:
    """The private ROS_DOMAIN_ID of this test session."""
    global _DOMAIN
    if _DOMAIN is None:
        given = os.environ.get("BUILDING_VIBRATION_TEST_DOMAIN")
        _DOMAIN = int(given) if given else random.Random(os.getpid()).randint(1, 100)
    return _DOMAIN


def _environment(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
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


@dataclass
class Pipeline:
    """
    A running pipeline: its processes, topic names and a subscribed test node.

    ``states`` fills with (arrival time [s], sensor_msgs/JointState) of ``state``;
    ``diagnostics_log`` with the DiagnosticStatus messages on /diagnostics.
    """

    directory: Path
    domain_id: int
    processes: dict[str, subprocess.Popen] = field(default_factory=dict)
    topics: dict[str, str] = field(default_factory=dict)
    states: list = field(default_factory=list)
    diagnostics_log: list = field(default_factory=list)
    node: object = None
    _context: object = None
    _executor: object = None
    _thread: threading.Thread | None = None

    def log(self, name: str) -> str:
        """The output of one node process."""
        path = self.directory / f"{name}.log"
        return path.read_text() if path.exists() else ""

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
        codes: dict[str, int | None] = {}
        for proc in self.processes.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for name, proc in self.processes.items():
            try:
                codes[name] = proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                codes[name] = proc.wait()
        return codes

    def close(self) -> None:
        """Stop the processes and the test node; remove the temporary directory."""
        self.stop()
        if self.node is not None:
            import rclpy
            self.node.destroy_node()
            rclpy.try_shutdown(context=self._context)
            if self._thread is not None:
                self._thread.join(timeout=2)
        shutil.rmtree(self.directory, ignore_errors=True)


def _start(pipeline: Pipeline, name: str, params: dict) -> None:
    from building_vibration.runner import node_command
    args = ["--ros-args"]
    for key, value in params.items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        args += ["-p", f"{key}:={text}"]
    log = open(pipeline.directory / f"{name}.log", "w")
    try:
        pipeline.processes[name] = subprocess.Popen(
            node_command(name) + args, env=_environment(pipeline.domain_id), stdout=log,
            stderr=subprocess.STDOUT)
    finally:
        log.close()


def _probe(pipeline: Pipeline) -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from building_vibration.nodes.common import SENSOR_QOS
    context = Context()
    rclpy.init(context=context, domain_id=pipeline.domain_id)
    node = rclpy.create_node("building_pipeline_test", context=context)
    node.create_subscription(JointState, pipeline.topics["state"],
                             lambda m: pipeline.states.append((time.monotonic(), m)),
                             SENSOR_QOS)
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: pipeline.diagnostics_log.extend(m.status), 50)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin():
        while context.ok():
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception:  # shutting down
                break

    pipeline.node, pipeline._context, pipeline._executor = node, context, executor
    pipeline._thread = threading.Thread(target=spin, daemon=True)
    pipeline._thread.start()


@pytest.fixture
def building_pipeline():
    """
    Start a pipeline: a factory fixture, removed after the test.

    ``building_pipeline(nodes=..., rate=..., seed=..., ...)`` starts a pipeline and
    returns a :class:`Pipeline`; everything is stopped and removed after the test.

    Arguments: ``nodes`` (default simulator and excitation; add "monitor", or give
    "replay" with ``replay=path``), ``rate`` [Hz], ``seed``, ``real_time_factor``,
    ``duration`` (simulated s; 0: until stopped), ``config`` (building YAML),
    ``overrides`` (section.key=value), ``replay`` (a log to play instead of the
    excitation node), ``params`` ({node: {name: value}} extra ROS parameters),
    ``wait`` (wait for the first state, default True).
    """
    pytest.importorskip("rclpy", reason="rclpy is not importable: the pipeline fixture "
                        "needs ROS 2")
    started: list[Pipeline] = []

    def factory(nodes: Sequence[str] = ("simulator", "excitation"), *, rate: float = 200.0,
                seed: int = 0, real_time_factor: float = 1.0, duration: float = 0.0,
                config: str | None = None, overrides: Sequence[str] = (),
                replay: str | None = None, params: dict | None = None,
                wait: bool = True) -> Pipeline:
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
            _start(pipeline, name, p)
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
