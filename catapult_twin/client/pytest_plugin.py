"""pytest plug-in of the test kit: the ``catapult_twin`` factory fixture.

Registered through the ``pytest11`` entry point ``catapult_twin`` (setup.py), so pytest loads it
wherever the package is installed; ``-p no:catapult_twin`` switches it off. Importing it loads
no rclpy: that happens when a test first starts a twin.

Usage (docs/testing.md)::

    def test_launch(catapult_twin, tmp_path):
        twin = catapult_twin(params={"uav.mass": 80.0}, time_scale=10.0, charge="instant", log_dir=tmp_path)
        assert twin.arm().success
        twin.wait_for_state("ARMED", timeout=5.0)
        assert twin.release().success
        assert 15.0 < twin.launch_speed(timeout=5.0) < 20.0

Each call starts ``python -m catapult_twin sim`` on a ROS domain of its own (claimed with a lock
file, DDS on localhost), waits for SAFE and returns a ``TwinClient`` (``twin.process`` is its
``TwinProcess``). Teardown closes the clients and stops every twin (SIGINT, then SIGKILL after
10 s). A twin that exited during the test or printed a traceback fails the test; one that
exits non-zero, hangs or prints a traceback when stopped is an error at teardown.
"""

from __future__ import annotations

from typing import Any

import pytest

#: The twins a test started (TwinProcess), read by the report hook.
_TWINS = pytest.StashKey[list]()
#: Longest wait for a twin to be up in SAFE, s (node start + discovery on a loaded machine).
START_TIMEOUT = 30.0


def _problems(processes: list) -> list[str]:
    """What went wrong with the twins not reported yet (each is reported once: at start, in the
    test's call report, or at teardown)."""
    found = []
    for proc in processes:
        if not getattr(proc, "reported", False):
            mine = proc.problems()
            proc.reported = bool(mine)
            found += mine
    return found


@pytest.fixture
def catapult_twin(request, tmp_path_factory):
    """Factory: ``catapult_twin(params=None, *, node="catapult", namespace="", params_files=(), mavlink_url=None, time_scale=1.0,
    charge="real", log_dir=None, start_timeout=30.0)`` -> a TwinClient of a fresh twin in SAFE.

    ``params``: dotted ROS parameters set at start; ``mavlink_url``: the twin's ``mavlink.url``
    (None: MAVLink off); ``charge="instant"``: ARMED right after arm (``charge.instant``);
    ``log_dir``: record MCAP launch logs there (None: off). Several twins per test are fine.
    """
    from .process import TwinProcess, TwinStartError

    processes: list = []
    clients: list = []
    request.node.stash[_TWINS] = processes

    def start(params: dict[str, Any] | None = None, *, start_timeout: float = START_TIMEOUT, **kw: Any):
        proc = TwinProcess(params, work_dir=tmp_path_factory.mktemp("catapult_twin"), **kw)
        processes.append(proc)
        proc.start()
        try:
            client = proc.connect(start_timeout)
        except TwinStartError as exc:
            proc.reported = True  # reported here, not again at teardown
            proc.stop()
            pytest.fail(str(exc), pytrace=False)
        clients.append(client)
        return client

    yield start
    for client in clients:
        client.close()
    for proc in processes:
        proc.stop()
    found = _problems(processes)
    if found:
        pytest.fail("\n".join(found), pytrace=False)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """A test whose twin died or printed a traceback while it ran has failed, whatever it asserted."""
    outcome = yield
    report = outcome.get_result()
    processes = item.stash.get(_TWINS, None)
    if call.when != "call" or not processes or not report.passed:
        return
    found = _problems(processes)
    if found:
        report.outcome = "failed"
        report.longrepr = "\n".join(found)
