"""Shared test fixtures.

DDS never leaves this host: every ROS test runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
and its own ROS_DOMAIN_ID. A domain is claimed with an exclusive lock file under the temp dir
(``catapult_twin_test_domains/<id>.lock``), so test runs and benchmarks started side by side on
one machine can never share one; the search starts at CATAPULT_TEST_DOMAIN (default 42).
"""

from __future__ import annotations

import atexit
import fcntl
import itertools
import os
import shutil
import socket
import sys
import tempfile
from collections.abc import Iterator

import pytest

_DOMAIN_BASE = int(os.environ.get("CATAPULT_TEST_DOMAIN", "42"))
#: ROS_DOMAIN_IDs the tests may use: 1..101 (Fast DDS's ports for 0..232 fit, 102..214 clash with
#: the ephemeral port range on Linux).
_DOMAIN_RANGE = 101
_domains = itertools.count(0)
_LOCK_DIR = os.path.join(tempfile.gettempdir(), "catapult_twin_test_domains")
#: domain -> open lock file of this process (the lock lasts as long as the descriptor).
_claimed: dict[int, int] = {}
#: ROS_HOME of the test processes: the node's launch logs (log.directory defaults under
#: ~/.ros, which follows ROS_HOME) and rcl logs stay out of the user's home; removed at exit.
_ROS_HOME = tempfile.mkdtemp(prefix="catapult_test_ros_home_")
atexit.register(shutil.rmtree, _ROS_HOME, True)


def claim_domain() -> int:
    """A ROS_DOMAIN_ID that no other process on this machine holds, locked until ``release_domain``.

    The search goes on from where the last one stopped, so a domain this run released is taken
    again only after all the others (no traffic from a test's leftovers reaches the next one).
    """
    os.makedirs(_LOCK_DIR, exist_ok=True)
    for _ in range(2 * _DOMAIN_RANGE):
        domain = 1 + (_DOMAIN_BASE - 1 + next(_domains)) % _DOMAIN_RANGE
        if domain in _claimed:
            continue
        fd = os.open(os.path.join(_LOCK_DIR, f"{domain}.lock"), os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)  # another run holds it
            continue
        _claimed[domain] = fd
        return domain
    raise RuntimeError(f"no free ROS_DOMAIN_ID in 1..{_DOMAIN_RANGE}: every one is locked under {_LOCK_DIR}")


def release_domain(domain: int) -> None:
    """Give a claimed domain back (its lock file stays, unlocked)."""
    fd = _claimed.pop(domain, None)
    if fd is not None:
        os.close(fd)


def next_domain_id() -> int:
    """A ROS_DOMAIN_ID claimed for the rest of this run (for module-scoped fixtures)."""
    return claim_domain()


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
def ros_domain(monkeypatch) -> Iterator[int]:
    """A private ROS domain for this test, applied to this process's environment too."""
    domain = claim_domain()
    for key, value in ros_environment(domain).items():
        monkeypatch.setenv(key, value)
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    yield domain
    release_domain(domain)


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
