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

"""The pytest plugin (building_vibration.nodes.testing) used from a test outside this tree."""

import json
import os
import subprocess
import sys
import textwrap
from importlib.metadata import entry_points

import pytest

pytest.importorskip("rclpy", reason="rclpy is not importable: ROS 2 tests skipped")

USER_TEST = textwrap.dedent("""
    import json, os

    def record(run):
        with open("started.jsonl", "a") as fh:
            fh.write(json.dumps({"pids": [p.pid for p in run.processes.values()],
                                 "dir": str(run.directory)}) + "\\n")

    def test_a_users_test_reads_the_real_state_topic(building_pipeline):
        run = building_pipeline(rate=100.0, seed=2)
        record(run)
        states = run.wait_for_states(150)
        stamps = [s.header.stamp.sec * 10**9 + s.header.stamp.nanosec for s in states]
        assert all(b - a == 10_000_000 for a, b in zip(stamps, stamps[1:]))
        assert run.topics["state"] == "/state"

    def test_a_failing_users_test(building_pipeline):
        run = building_pipeline(nodes=("simulator", "excitation", "monitor"), rate=50.0)
        record(run)
        run.wait_for_states(10)
        assert False, "deliberate failure"
""")


def test_the_fixture_works_outside_the_tree_and_leaves_nothing_behind(tmp_path):
    (tmp_path / "test_user.py").write_text(USER_TEST)
    registered = any(ep.value == "building_vibration.nodes.testing"
                     for ep in entry_points(group="pytest11"))
    plugin = [] if registered else ["-p", "building_vibration.nodes.testing"]
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(os.path.dirname(__file__)),
                                         env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           *plugin, "test_user.py"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 1, proc.stdout + proc.stderr  # one test fails on purpose
    assert "1 failed, 1 passed" in proc.stdout, proc.stdout
    started = [json.loads(line) for line in
               (tmp_path / "started.jsonl").read_text().splitlines()]
    assert len(started) == 2 and sum(len(s["pids"]) for s in started) == 5
    for s in started:
        for pid in s["pids"]:
            with pytest.raises(ProcessLookupError):
                os.kill(pid, 0)  # stopped, also after the failing test
        assert not os.path.exists(s["dir"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["started.jsonl", "test_user.py"]


@pytest.mark.parametrize("given", [None, "40"])
def test_every_xdist_worker_gets_its_own_domain_and_a_plain_session_one(monkeypatch, given):
    from building_vibration.nodes import testing
    if given is None:
        monkeypatch.delenv("BUILDING_VIBRATION_TEST_DOMAIN", raising=False)
    else:
        monkeypatch.setenv("BUILDING_VIBRATION_TEST_DOMAIN", given)
    monkeypatch.setenv("PYTEST_XDIST_WORKER_COUNT", "3")
    monkeypatch.setenv("PYTEST_XDIST_TESTRUNUID", "0123abcd")
    domains = []
    for k in range(3):
        monkeypatch.setenv("PYTEST_XDIST_WORKER", f"gw{k}")
        monkeypatch.setattr(testing, "_DOMAIN", None)
        domains.append(testing.session_domain_id())
        assert testing.node_environment()["ROS_DOMAIN_ID"] == str(domains[-1])
    # consecutive from one base, the same in every worker of the run, within 1-100
    assert domains == [domains[0], domains[0] + 1, domains[0] + 2]
    assert 1 <= domains[0] <= 98
    if given:
        assert domains[0] == 40
    if given is None:  # another run draws its own base
        bases = set()
        for run in ("a", "b", "c", "d", "e"):
            monkeypatch.setenv("PYTEST_XDIST_TESTRUNUID", run)
            monkeypatch.setattr(testing, "_DOMAIN", None)
            bases.add(testing.session_domain_id() - 2)
        assert len(bases) > 1
    monkeypatch.delenv("PYTEST_XDIST_WORKER")
    monkeypatch.setattr(testing, "_DOMAIN", None)
    plain = testing.session_domain_id()
    assert (plain == 40) if given else (1 <= plain <= 100)
