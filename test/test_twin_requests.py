"""Requests to a stalled twin thread: an answer says what happened to the request. Requests the
thread did not take are withdrawn and never run; one it took is answered with its outcome.

Real node processes on the 250 kg preset (``fault_node``).
"""

from __future__ import annotations

import time

import pytest
from fault_node import NODE, client_logs, node

from catapult_twin.client.ros_probe import RosProbe

ros = pytest.mark.ros

def stalled_node(domain: int, directory, stall: str):
    """The node with the test-only stall of its twin thread (twin/injected_stall.py)."""
    proc = node(domain, directory)
    proc.env["CATAPULT_TWIN_TEST_STALL"] = stall
    return proc


@ros
def test_requests_the_twin_thread_did_not_take_are_withdrawn_and_never_run(ros_domain, tmp_path):
    """The twin thread sleeps 2 s before each of its first two jobs; the executor waits 0.5 s.
    The arm and the parameter set are answered "not done" and must never happen: before the fix
    the arm ran 2 s later (ARMED) and the set left arm refused "parameters are being set"."""
    with stalled_node(ros_domain, tmp_path, "answer_timeout=0.5,before=2,jobs=2") as proc, RosProbe(ros_domain) as ros:
        logs = client_logs(ros)
        r = ros.trigger(f"{NODE}/arm")
        assert not r.success and "withdrawn" in r.message and "try again" in r.message, r.message
        (res,) = ros.set_parameters(NODE, {"publish_rate": 123.0})
        assert not res.successful and "withdrawn" in res.reason, res.reason
        # a request the twin thread answers itself comes only after it has passed the first two
        def answered():
            r = ros.trigger(f"{NODE}/reset")
            return r if "not done" not in r.message else None

        r = ros.wait_for(answered, 20.0, "a reset answered by the twin thread")
        assert not r.success and "reset is accepted only in LAUNCHED" in r.message, r.message
        ros.spin_for(0.3)
        assert [m.data for _, m in logs["state"]] == ["SAFE"], "a withdrawn arm ran"
        assert ros.get_parameters(NODE, ["publish_rate"]) == {"publish_rate": 200.0}
        r = ros.trigger(f"{NODE}/arm")
        assert r.success, r.message  # not "parameters are being set"
        ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
        assert "withdrawn" in proc.stderr(), proc.stderr()  # and the log says so


@ros
def test_a_request_the_twin_thread_took_is_answered_with_its_outcome(ros_domain, tmp_path):
    """The twin thread takes the arm at once but runs it 2 s later; the executor waits 0.5 s:
    the answer waits for the outcome (before the fix: "try again", and the twin armed)."""
    with stalled_node(ros_domain, tmp_path, "answer_timeout=0.5,during=2,jobs=1") as proc, RosProbe(ros_domain) as ros:
        client_logs(ros)
        t0 = time.monotonic()
        r = ros.trigger(f"{NODE}/arm", timeout=20.0)
        assert r.success and "SAFE -> CHARGING" in r.message, r.message
        assert time.monotonic() - t0 >= 2.0  # it was answered after the job ran, not at the 0.5 s timeout
        ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
        assert proc.alive(), proc.stderr()
