"""Private ROS domains and free ports on one machine, and the DDS environment that keeps a twin on localhost.

A ROS_DOMAIN_ID is claimed with an exclusive lock file under the temp dir
(``catapult_twin_test_domains/<id>.lock``, ``fcntl.flock``), so test runs, benchmarks and
scenario runs started side by side on one machine never share one; the lock lasts as long as
the claiming process holds the file open (a crashed run leaves nothing locked). The search
starts at ``CATAPULT_TEST_DOMAIN`` (default 42) and covers 1..101: Fast DDS's ports for
domains 0..232 fit, but 102..214 clash with Linux's ephemeral port range.

DDS stays on this host: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and no ``ROS_LOCALHOST_ONLY``
(it would override the discovery range). ``free_udp_port``/``free_tcp_port``: a loopback port
nothing listens on, for a twin's MAVLink link or a test's ground station. Standard library only.
"""

from __future__ import annotations

import fcntl
import itertools
import os
import socket
import sys
import tempfile

#: Environment variable with the first domain to try.
BASE_VARIABLE = "CATAPULT_TEST_DOMAIN"
DEFAULT_BASE = 42
#: Domains handed out: 1..DOMAIN_RANGE.
DOMAIN_RANGE = 101
LOCK_DIR = os.path.join(tempfile.gettempdir(), "catapult_twin_test_domains")

_base = int(os.environ.get(BASE_VARIABLE, str(DEFAULT_BASE)))
_next = itertools.count(0)
#: domain -> open lock file of this process (the lock lasts as long as the descriptor).
_claimed: dict[int, int] = {}


def claim_domain() -> int:
    """A ROS_DOMAIN_ID that no other process on this machine holds, locked until ``release_domain``.

    The search goes on from where the last one stopped, so a domain this process released is
    taken again only after all the others (no traffic from a test's leftovers reaches the next).
    RuntimeError when all of 1..101 are locked.
    """
    os.makedirs(LOCK_DIR, exist_ok=True)
    for _ in range(2 * DOMAIN_RANGE):
        domain = 1 + (_base - 1 + next(_next)) % DOMAIN_RANGE
        if domain in _claimed:
            continue
        fd = os.open(os.path.join(LOCK_DIR, f"{domain}.lock"), os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)  # another process holds it
            continue
        _claimed[domain] = fd
        return domain
    raise RuntimeError(f"no free ROS_DOMAIN_ID in 1..{DOMAIN_RANGE}: every one is locked under {LOCK_DIR}")


def release_domain(domain: int) -> None:
    """Give a claimed domain back (its lock file stays, unlocked). No-op if not claimed here."""
    fd = _claimed.pop(domain, None)
    if fd is not None:
        os.close(fd)


def localhost_environment(env: dict[str, str]) -> dict[str, str]:
    """``env`` with DDS discovery kept on this host (changed in place and returned)."""
    env.pop("ROS_LOCALHOST_ONLY", None)  # it would override the discovery range
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def ros_environment(domain: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for a ROS process on ``domain``, localhost-only (a copy of ``base`` or os.environ).

    ``AMENT_PREFIX_PATH`` gains this interpreter's prefix when missing (rclpy from PyPI wheels
    finds its type support there); ``PYTHONUNBUFFERED`` so a child's output is never lost.
    """
    env = localhost_environment(dict(os.environ if base is None else base))
    env["ROS_DOMAIN_ID"] = str(domain)
    prefixes = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        env["AMENT_PREFIX_PATH"] = os.pathsep.join([sys.prefix, *prefixes])
    env["PYTHONUNBUFFERED"] = "1"
    return env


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
