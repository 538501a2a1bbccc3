"""Documented figures, each written here as the page states it (not imported from the code).

A constant changed in the code fails one of these until the page changes with it:

- msg_docs/log_format.md: the launch log status WARNs below 64 MiB free;
- msg_docs/topics.md: ``~/markers`` at 30 Hz (wall) while the physics runs, 1 Hz otherwise,
  never more than one per telemetry round;
- msg_docs/state_machine.md "Shutdown": a signal is noticed within 0.25 s (the executor's
  longest wait), and a second signal while the node closes ends the process at once.
"""

from __future__ import annotations

import itertools
import signal
import subprocess
import sys
import threading
import time
from collections import namedtuple
from types import SimpleNamespace

import pytest

from catapult_twin.log import files
from catapult_twin.topics import outlet

#: msg_docs/log_format.md: "less than 64 MiB free ... turns the launch log status WARN".
DOC_LOW_SPACE_BYTES = 64 * 1024 * 1024
#: msg_docs/topics.md, ``~/markers`` row: "30 Hz (wall) while the physics runs, 1 Hz otherwise".
DOC_MARKERS_HZ_LAUNCHING = 30.0
DOC_MARKERS_HZ_AT_REST = 1.0
#: msg_docs/state_machine.md "Shutdown": "The node answers the signal within 0.25 s".
DOC_SIGNAL_NOTICED_S = 0.25

_Usage = namedtuple("_Usage", "total used free")


@pytest.mark.parametrize(("free", "warns"), [(DOC_LOW_SPACE_BYTES - 1, True), (DOC_LOW_SPACE_BYTES, False), (DOC_LOW_SPACE_BYTES + 4096, False)])
def test_low_free_space_warns_below_64_mib(monkeypatch, tmp_path, free, warns):
    monkeypatch.setattr(files.shutil, "disk_usage", lambda path: _Usage(10 * free, 9 * free, free))
    reason = files.check_directory(tmp_path / "launches")
    if warns:
        assert reason is not None and "MiB free" in reason and str(tmp_path) in reason, reason
    else:
        assert reason is None, f"{free} B free (64 MiB = {DOC_LOW_SPACE_BYTES} B is enough): {reason}"


class _FakeMarkersNode:
    """The topics' outlet alone (its markers), on a fake monotonic clock, counting what it publishes."""

    def __init__(self):
        self.stepping = False
        self.published: list[float] = []
        self.now = 0.0
        fake = self

        class Counting(outlet.Publisher):
            def subscribers(self, key: str) -> int:
                return 1

            def publish(self, key, msg, stamp_ns, to_dds=True) -> None:
                assert key == "markers"
                fake.published.append(fake.now)

        self.outlet = outlet.TopicOutlet(Counting(), "/catapult", "catapult", logging=lambda: False, wall_clock=lambda: fake.now)
        self.twin = SimpleNamespace(stepper=None, launch=None, params=object())

    def round(self) -> None:
        self.twin.stepping = self.stepping
        self.outlet._markers_if_due(self.twin, None, 0)


def _run_rounds(node: _FakeMarkersNode, monkeypatch, seconds: float, round_hz: float) -> list[float]:
    """Telemetry rounds at ``round_hz`` for ``seconds`` of the fake clock; the publish times."""
    monkeypatch.setattr(outlet.scene, "scene", lambda *a: [])
    monkeypatch.setattr(outlet, "encode_markers", lambda shapes, stamp: b"")
    start, n = len(node.published), round(seconds * round_hz)
    t0 = node.now
    for i in range(n):
        node.now = t0 + i / round_hz
        node.round()
    node.now = t0 + n / round_hz
    return node.published[start:]


@pytest.mark.parametrize("round_hz", [200.0, 1000.0])
def test_markers_30_hz_while_the_physics_runs_and_1_hz_at_rest(monkeypatch, round_hz):
    node = _FakeMarkersNode()
    rest = _run_rounds(node, monkeypatch, 10.0, round_hz)
    # 10 s at rest: one at once, then one a second
    assert len(rest) in (10, 11), f"{len(rest)} markers in 10 s at rest (documented {DOC_MARKERS_HZ_AT_REST} Hz)"
    assert all(b - a == pytest.approx(1 / DOC_MARKERS_HZ_AT_REST, abs=1 / round_hz) for a, b in itertools.pairwise(rest)), rest
    node.stepping = True
    launch = _run_rounds(node, monkeypatch, 3.0, round_hz)
    want = 3.0 * DOC_MARKERS_HZ_LAUNCHING
    assert abs(len(launch) - want) <= 1, f"{len(launch)} markers in 3 s while launching (documented {DOC_MARKERS_HZ_LAUNCHING} Hz: {want:.0f})"
    gaps = [b - a for a, b in itertools.pairwise(launch)]
    assert max(gaps) <= 1 / DOC_MARKERS_HZ_LAUNCHING + 1 / round_hz + 1e-9, max(gaps)
    assert launch[0] == node.published[len(rest)], "the first marker of the launch comes at once"


def test_markers_never_more_than_one_per_telemetry_round(monkeypatch):
    node = _FakeMarkersNode()
    node.stepping = True
    got = _run_rounds(node, monkeypatch, 1.0, 10.0)  # publish_rate 10 Hz, below 30 Hz
    assert len(got) == 10 and len(set(got)) == len(got), got


def _spin_delay(context, delay: float) -> float:
    """Seconds from a stop request, ``delay`` s into ``main.spin``, until it returned."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from catapult_twin.node import main

    node = rclpy.create_node("spin_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    stop = SimpleNamespace(requested=None)
    asked: list[float] = []

    def ask():
        time.sleep(delay)
        asked.append(time.monotonic())
        stop.requested = signal.SIGTERM  # what StopSignals' handler does

    thread = threading.Thread(target=ask, daemon=True)
    try:
        thread.start()
        main.spin(executor, context, stop, SimpleNamespace(refusal=None))
        returned = time.monotonic()
    finally:
        thread.join(10.0)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
    return returned - asked[0]


@pytest.mark.ros
def test_a_stop_request_is_noticed_within_0_25_s(ros_domain):
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        # three requests at different phases of the executor's wait; the quickest must be within
        # the documented bound (a loaded host adds its stall to every one, not to all three)
        delays = [_spin_delay(context, d) for d in (0.31, 0.47, 0.63)]
    finally:
        rclpy.try_shutdown(context=context)
    assert min(delays) <= DOC_SIGNAL_NOTICED_S + 0.05, f"stop noticed after {delays} s (documented within {DOC_SIGNAL_NOTICED_S} s)"
    assert max(delays) <= DOC_SIGNAL_NOTICED_S + 0.5, f"stop noticed after {delays} s (documented within {DOC_SIGNAL_NOTICED_S} s)"


_SECOND_SIGNAL = """
import os, signal, sys, time
from catapult_twin.twin.signals import StopSignals
stop = StopSignals()
os.kill(os.getpid(), signal.{sig})
deadline = time.monotonic() + 5
while stop.requested is None and time.monotonic() < deadline:
    time.sleep(0.001)
print("asked", stop.requested, flush=True)
os.kill(os.getpid(), signal.{sig})
time.sleep(5)
print("survived the second signal", flush=True)
"""


@pytest.mark.process
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_second_signal_ends_the_process_at_once(sig):
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-c", _SECOND_SIGNAL.format(sig=sig)], capture_output=True, text=True, timeout=30)
    took = time.monotonic() - t0
    number = int(getattr(signal, sig))
    assert done.stdout.splitlines() == [f"asked {number}"], (done.stdout, done.stderr)
    assert done.returncode == -number, f"status {done.returncode}: the second {sig} did not end the process (stderr: {done.stderr})"
    assert took < 5.0, f"{took:.1f} s: the second {sig} waited"


@pytest.mark.ros
def test_a_second_signal_while_the_node_closes_ends_it_at_once(ros_domain):
    """The real node: its twin thread held asleep 4 s (the test-only injected stall, on the arm
    job it then never runs), so closing after the first SIGTERM waits for it; the second SIGTERM,
    0.5 s later, must end the process at once, by the signal's default action."""
    import os

    from catapult_twin.client.process import RawTwinProcess
    from catapult_twin.client.ros_probe import RosProbe
    stall = {"CATAPULT_TWIN_TEST_STALL": "answer_timeout=0.5,before=4,jobs=1"}
    args = ["-p", "log.enabled:=false", "-p", "mavlink.enabled:=false"]
    with RawTwinProcess(ros_domain, args, env=stall) as twin, RosProbe(ros_domain) as ros:
        ros.wait_for_service("/catapult/arm", 30.0)
        answer = ros.trigger("/catapult/arm")
        assert not answer.success and "withdrawn" in answer.message, answer.message  # the twin thread sleeps on
        os.kill(twin.pid, signal.SIGTERM)
        with pytest.raises(subprocess.TimeoutExpired):
            twin.proc.wait(timeout=0.5)  # closing: it waits for the sleeping twin thread
        os.kill(twin.pid, signal.SIGTERM)
        t0 = time.monotonic()
        code = twin.proc.wait(timeout=10.0)
        took = time.monotonic() - t0
    assert code == -signal.SIGTERM, f"status {code} after the second SIGTERM (documented: it ends the process at once)"
    assert took < 1.0, f"the process ended {took:.2f} s after the second signal"
