"""Shared test fixtures.

DDS never leaves this host: every ROS test runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
and its own ROS_DOMAIN_ID. A domain is claimed with an exclusive lock file under the temp dir
(``catapult_twin_test_domains/<id>.lock``), so test runs and benchmarks started side by side on
one machine can never share one; the search starts at CATAPULT_TEST_DOMAIN (default 42). The
claim lives in the package (``catapult_twin.client.domains``, also used by the pytest fixture
``catapult_twin``): one copy, one counter per process.
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator

import pytest

from catapult_twin.client import domains
from catapult_twin.client.domains import claim_domain, free_tcp_port, free_udp_port, release_domain

__all__ = ["claim_domain", "free_tcp_port", "free_udp_port", "next_domain_id", "release_domain", "ros_environment"]

#: ROS_HOME of the test processes: the node's launch logs (log.directory defaults under
#: ~/.ros, which follows ROS_HOME) and rcl logs stay out of the user's home; removed at exit.
_ROS_HOME = tempfile.mkdtemp(prefix="catapult_test_ros_home_")
atexit.register(shutil.rmtree, _ROS_HOME, True)
# set for this process, so every child the tests start (the kit's RawTwinProcess, TwinProcess,
# a CLI run) inherits it through catapult_twin.client.domains.ros_environment
os.environ["ROS_HOME"] = _ROS_HOME


#: ``make check`` sets it: the fast tier, where no test may start a process (``process`` marker).
FAST_TIER = os.environ.get("CATAPULT_TWIN_FAST_TIER") == "1"


@pytest.fixture(autouse=True)
def _no_process_in_the_fast_tier(request, monkeypatch):
    """In the fast tier a test that starts a process fails, naming the marker it lacks: the tier
    stays what ``make check`` promises (no process, no DDS), whoever adds a test."""
    if not FAST_TIER:
        return

    def refuse(*args, **kwargs):
        raise RuntimeError(f"{request.node.nodeid} starts a process: mark it `process` (pytest.ini) or keep it in-process")

    monkeypatch.setattr(subprocess.Popen, "__init__", refuse)
    monkeypatch.setattr(multiprocessing.Process, "start", refuse)


#: The tests that judge wall-clock timing (lateness, replay intervals, stalls, rates, a
#: shutdown noticed in time, a wall-clock wait of their own): ``make test`` runs them alone,
#: after the rest ran on both cores, so no other test's load is billed to them. Marked
#: ``serial`` here, by file or by ``file::test`` (a parametrised test: all its cases). A new
#: timing test goes into one of these files or onto this list.
SERIAL = {
    "test_cpu_latency.py", "test_doc_figures.py", "test_markers.py", "test_realtime_path.py", "test_replay.py",
    "test_replay_mavlink.py", "test_sim_clock.py", "test_node_name.py",
    "test_node.py::test_full_launch_through_services", "test_node.py::test_time_scale_runs_faster_and_publishes_clock",
    "test_node.py::test_use_sim_time_steps_follow_clock", "test_node.py::test_a_stalled_process_catches_up_and_reports_the_stall",
    "test_node.py::test_cpu_latency_request_is_held_while_the_physics_runs_only",
    "test_node.py::test_a_new_subscriber_gets_telemetry_within_a_round_of_subscribing",
    "test_node.py::test_a_stall_past_the_backlog_loses_counted_steps_and_keeps_the_physics_exact",
    "test_hardening.py::test_mavlink_garbage_and_a_flood_do_not_break_the_loop",
}  # fmt: skip


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = getattr(item, "originalname", None) or item.name
        if item.path.name in SERIAL or f"{item.path.name}::{name}" in SERIAL:
            item.add_marker(pytest.mark.serial)


def next_domain_id() -> int:
    """A ROS_DOMAIN_ID claimed for the rest of this run (for module-scoped fixtures)."""
    return claim_domain()


def ros_environment(domain_id: int) -> dict[str, str]:
    """Environment for a ROS process of the tests: localhost-only discovery, private domain."""
    env = domains.ros_environment(domain_id)
    env["AMENT_PREFIX_PATH"] = sys.prefix
    env["ROS_HOME"] = _ROS_HOME
    return env


@pytest.fixture
def ros_domain(monkeypatch) -> Iterator[int]:
    """A private ROS domain for this test, applied to this process's environment too."""
    domain = claim_domain()
    for key, value in ros_environment(domain).items():
        monkeypatch.setenv(key, value)
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    yield domain
    release_domain(domain)


