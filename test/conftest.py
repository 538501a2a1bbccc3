"""Shared test fixtures.

DDS never leaves this host: every ROS test runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
and its own ROS_DOMAIN_ID. The domain base comes from CATAPULT_TEST_DOMAIN (default 42) so
that test runs started side by side on one machine do not cross.
"""

from __future__ import annotations

import atexit
import itertools
import os
import shutil
import socket
import sys
import tempfile

import pytest

_DOMAIN_BASE = int(os.environ.get("CATAPULT_TEST_DOMAIN", "42"))
_domains = itertools.count(0)
#: ROS_HOME of the test processes: the node's launch logs (log.directory defaults under
#: ~/.ros, which follows ROS_HOME) and rcl logs stay out of the user's home; removed at exit.
_ROS_HOME = tempfile.mkdtemp(prefix="catapult_test_ros_home_")
atexit.register(shutil.rmtree, _ROS_HOME, True)


def next_domain_id() -> int:
    """A ROS_DOMAIN_ID not used by an earlier test of this run (wraps inside 1..101)."""
    return 1 + (_DOMAIN_BASE - 1 + next(_domains)) % 101


def ros_environment(domain_id: int) -> dict[str, str]:
    """Environment for a ROS process of the tests: localhost-only discovery, private domain."""
    env = dict(os.environ)
    env.pop("ROS_LOCALHOST_ONLY", None)  # it would override the discovery range
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["AMENT_PREFIX_PATH"] = sys.prefix
    env["PYTHONUNBUFFERED"] = "1"
    env["ROS_HOME"] = _ROS_HOME
    return env


@pytest.fixture
def ros_domain(monkeypatch) -> int:
    """A private ROS domain for this test, applied to this process's environment too."""
    domain = next_domain_id()
    for key, value in ros_environment(domain).items():
        monkeypatch.setenv(key, value)
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    return domain


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
