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
Helpers for topic-level tests: real node processes on a private domain, a test node.

Every process gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the test's own
ROS_DOMAIN_ID, so nothing leaves loopback and parallel runs do not hear each other.
Processes are stopped with SIGINT by their pid and their exit status is returned.
"""

import os
import random
import signal
import subprocess
import threading
import time
from pathlib import Path

DOMAIN_ID = random.Random(os.getpid()).randint(1, 100)
os.environ["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

import pytest  # noqa: E402

# Topic-level tests need rclpy (the ROS 2 wheels, or a ROS install); on a plain Python
# install every module importing this one is skipped, with this reason.
rclpy = pytest.importorskip("rclpy", reason="rclpy is not importable: ROS 2 tests skipped "
                            "(pip install '.[ros]' or source a ROS 2 install)")
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from building_vibration.nodes.testing import wait_until  # noqa: E402
from building_vibration.runner import node_command  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def env():
    e = dict(os.environ)
    e["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
    e["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    e["PYTHONPATH"] = os.pathsep.join([str(REPO), e.get("PYTHONPATH", "")])
    return e


class NodeProcess:
    """One node executable started as a process."""

    def __init__(self, name, params=(), log_dir=None, preexec_fn=None, ros_args=()):
        self.name = name
        args = ["--ros-args", *ros_args]
        for key, value in params:
            args += ["-p", f"{key}:={value}"]
        self.log_path = Path(log_dir or "/tmp") / f"{name}-{DOMAIN_ID}-{time.monotonic_ns()}.log"
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(node_command(name) + args, env=env(), stdout=self._log,
                                     stderr=subprocess.STDOUT, preexec_fn=preexec_fn)

    def stop(self, timeout=20.0):
        """SIGINT by pid; return the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            return None
        finally:
            self._log.close()

    def log(self):
        return self.log_path.read_text()


class Probe:
    """A test-side node in its own rclpy Context, spinning in a thread."""

    def __init__(self, name="probe"):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=DOMAIN_ID)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # shutting down
                break

    def collect(self, msg_type, topic, qos=None):
        """
        Subscribe (best effort by default).

        Returns a list that fills with (arrival time [s], message).
        """
        from building_vibration.nodes.common import SENSOR_QOS
        box = []
        self.node.create_subscription(msg_type, topic,
                                      lambda m: box.append((time.monotonic(), m)),
                                      qos or SENSOR_QOS)
        return box

    def collect_raw(self, msg_type, topic, qos=None):
        """
        Like :meth:`collect`, but the payloads stay CDR bytes.

        They are decoded by the test with building_vibration.cdr: no Python message
        conversion, so a busy test process keeps up with faster streams.
        """
        from building_vibration.nodes.common import SENSOR_QOS
        box = []
        self.node.create_subscription(msg_type, topic,
                                      lambda m: box.append((time.monotonic(), m)),
                                      qos or SENSOR_QOS, raw=True)
        return box

    def wait_for_publisher(self, topic, count=1, timeout=30.0):
        """Wait until ``count`` publishers of ``topic`` are discovered, then settle."""
        ok = wait_for(lambda: self.node.count_publishers(topic) >= count, timeout)
        time.sleep(0.5)
        return ok

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=2)


def wait_for(predicate, timeout, step=0.05):
    """Poll until predicate() is true; return whether it became true."""
    return wait_until(predicate, timeout, step)


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
