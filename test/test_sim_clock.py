"""The node on a /clock it cannot use (``use_sim_time``): stamps it cannot use are named, the
monitor tells running, stopped and back, a bad clock mid-launch is refused and counted (never
fatal), a clock that never came, stopped or went back is reported and arm needs it running.

Real node processes on the 250 kg preset (``fault_node``). Expected values come from the
documents (msg_docs/) and the offline model, never from the node's own code paths.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest
from builtin_interfaces.msg import Time
from fault_node import NODE, PRESET, client_logs, node, values, wait_status
from rosgraph_msgs.msg import Clock
from shared import SPEED_RTOL_NODE, independent_run

from catapult_twin.client.ros_probe import RosProbe

ros = pytest.mark.ros

WARN = b"\x01"  # the DiagnosticStatus level byte
SIM_START_NS = 100_000_000_000  # the test's sim clock starts at 100 s


class SimClock:
    """The test's /clock: a client timer advancing ``step_ns`` every 5 ms of wall time (about
    real time) while ``running``; ``publish`` sends any stamp at once."""

    def __init__(self, ros: RosProbe, step_ns: int = 5_000_000):
        self.ros, self.step_ns, self.ns, self.running = ros, step_ns, SIM_START_NS, True
        self.pub = ros.node.create_publisher(Clock, "/clock", 10)
        self.timer = ros.node.create_timer(0.005, self._tick)

    def _tick(self) -> None:
        if self.running:
            self.ns += self.step_ns
            self.publish(self.ns // 10**9, self.ns % 10**9)

    def publish(self, sec: int, nanosec: int) -> None:
        self.pub.publish(Clock(clock=Time(sec=sec, nanosec=nanosec)))


def clock_status(ros: RosProbe, predicate, timeout: float, what: str, after: float = 0.0):
    """The first ': clock' status received after ``after`` with ``predicate``."""
    return wait_status(ros, ": clock", predicate, timeout, what, after)


def documented_clock_refusal(words: str) -> re.Pattern:
    """The arm refusal of msg_docs/services.md that contains ``words``, as a pattern: its
    numbers (the seconds) may be any."""
    page = (Path(__file__).resolve().parents[1] / "msg_docs" / "services.md").read_text()
    lines = [m for m in re.findall(r"^- `(arm refused: use_sim_time[^`]*)`", page, flags=re.M) if words in m]
    assert len(lines) == 1, f"msg_docs/services.md documents {len(lines)} arm refusals with {words!r}"
    parts = re.split(r"\d+\.\d+", lines[0])
    return re.compile(r"\d+\.\d".join(re.escape(part) for part in parts))


def sim_node(domain: int, directory, *args: str):
    return node(domain, directory, "-p", "use_sim_time:=true", *args, time_scale=1.0)


def test_clock_stamps_the_node_cannot_use_are_named():
    from catapult_twin.model import config
    from catapult_twin.node.sim_clock import MAX_CLOCK_SEC, stamp_problem

    int32_max = 2**31 - 1  # builtin_interfaces/Time.sec is int32
    longest_launch = config.SCHEMA["solver.t_max"].hi  # s after release
    assert MAX_CLOCK_SEC + longest_launch < int32_max  # every stamp of a launch from the latest clock fits
    assert stamp_problem(0, 0) is None and stamp_problem(MAX_CLOCK_SEC, 999_999_999) is None
    assert "negative" in stamp_problem(-5, 0)
    assert "nanosec = 1000000000" in stamp_problem(100, 1_000_000_000)
    assert "4000000000" in stamp_problem(2147483647, 4_000_000_000)
    assert str(MAX_CLOCK_SEC + 1) in stamp_problem(MAX_CLOCK_SEC + 1, 0)


def test_clock_monitor_tells_running_stopped_and_back():
    from catapult_twin.node.sim_clock import CLOCK_STALL_S, ClockMonitor

    wall = [50.0]
    m = ClockMonitor(lambda: wall[0])
    m.activated(True)
    wall[0] += 3.0
    assert "no advancing /clock" in m.not_running() and "3.0 s" in m.not_running()
    for k in range(1, 11):
        assert m.accept(100, k * 1_000_000)
    assert m.not_running() is None and m.status(True, 1.0)[0] == 0
    wall[0] += CLOCK_STALL_S + 0.5
    assert m.accept(100, 10_000_000)  # the same stamp again: not an advance
    assert "has not advanced for 1.5 s" in m.not_running()
    assert m.accept(98, 10_000_000)  # back 2 s
    assert m.not_running() is not None
    assert m.accept(98, 10_000_001)  # and advancing from there
    assert m.not_running() is None
    level, message, v = m.status(True, 1.0)
    assert level == 1 and "went back 2.000 s" in message and v["backwards_jumps"] == "1", message
    assert float(v["behind_highest_s"]) == pytest.approx(2.0 - 1e-9)
    assert not m.accept(-5, 0) and m.refused == 1 and "sec = -5" in m.last_refused
    assert m.status(False, 1.0)[:2] == (1, f"refused 1 /clock message(s), last: {m.last_refused}")


@ros
def test_a_bad_clock_mid_launch_is_refused_and_counted_never_fatal(ros_domain, tmp_path):
    """sec = -5 ended the node (rclpy's ValueError in the executor); sec = 2^31 - 1 with
    nanosec = 4e9 faulted the launch (a stamp past int32). Both are refused at the door, the
    launch goes on to the offline model's launch speed."""
    with sim_node(ros_domain, tmp_path) as proc, RosProbe(ros_domain) as ros:
        sim = SimClock(ros)
        logs = client_logs(ros)
        assert ros.trigger(f"{NODE}/arm").success
        ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
        assert ros.trigger(f"{NODE}/release").success
        ros.wait_for_message(f"{NODE}/state", lambda m: m.data == "LAUNCHING", 10.0)
        sim.running = False  # the launch holds at this stamp: what follows lands mid-launch
        # rclpy's /clock subscription is best effort, depth 1: spaced out, so each is taken
        for sec, nanosec, shown in ((2147483647, 4_000_000_000, "nanosec = 4000000000"), (-5, 0, "sec = -5")):
            t0 = time.monotonic()
            for _ in range(5):
                sim.publish(sec, nanosec)
                ros.spin_for(0.03)
            ros.spin_for(0.2)
            assert [m.data for _, m in logs["state"]][-1] == "LAUNCHING", [m.data for _, m in logs["state"]]
            assert proc.alive(), proc.stderr()
            st = clock_status(ros, lambda s, shown=shown: shown in values(s)["last_refused"], 5.0, f"the clock status: {shown} refused", t0)
            assert st.level == WARN and "refused" in st.message, st
        sim.running = True
        ros.wait_for_state(f"{NODE}/state", "LAUNCHED", 30.0)
        assert proc.alive(), proc.stderr()
        assert "Traceback" not in proc.stderr(), proc.stderr()
        states = [m.data for _, m in logs["state"]]
        assert "FAULT" not in states, states
        assert logs["launch_speed"][-1][1].data == pytest.approx(independent_run(str(PRESET)).launch_speed, rel=SPEED_RTOL_NODE)


@ros
def test_sim_clock_missing_stopped_or_back_is_reported_and_arm_needs_it_running(ros_domain, tmp_path):
    with sim_node(ros_domain, tmp_path) as proc, RosProbe(ros_domain) as ros:
        sim = SimClock(ros)
        sim.running = False
        client_logs(ros)
        # no /clock at all: arm is refused (it would charge for ever at stamp 0), and WARN says so
        r = ros.trigger(f"{NODE}/arm")
        assert not r.success and documented_clock_refusal("no advancing /clock").fullmatch(r.message), r.message
        st = clock_status(ros, lambda s: s.level == WARN, 5.0, "clock WARN without /clock")
        assert "no advancing /clock" in st.message, st.message
        # running: arm is taken, the status is OK
        sim.running = True
        t0 = time.monotonic()
        clock_status(ros, lambda s: s.level == b"\x00", 5.0, "clock OK while /clock runs", after=t0)
        assert ros.trigger(f"{NODE}/arm").success
        ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
        # stopped while ARMED: WARN with how long (> CLOCK_STALL_S = 1 s, msg_docs/topics.md)
        sim.running = False
        t1 = time.monotonic()
        st = clock_status(ros, lambda s: s.level == WARN and float(values(s)["stopped_for_s"]) > 1.0, 6.0, "clock WARN: stopped", after=t1)
        assert "has not advanced for" in st.message, st.message
        # use_sim_time cannot be switched outside SAFE
        (res,) = ros.set_parameters(NODE, {"use_sim_time": False})
        assert not res.successful and "SAFE" in res.reason and "ARMED" in res.reason, res.reason
        assert ros.get_parameters(NODE, ["use_sim_time"]) == {"use_sim_time": True}
        # back 2 s, then running again: WARN with the size of the jump
        sim.ns -= 2_000_000_000 + sim.step_ns  # the next tick is 2.000 s before the last stamp
        sim.running = True
        t2 = time.monotonic()
        # the node's /clock subscription is rclpy's (best effort, depth 1): on a loaded host its
        # executor may take the second stamp after the jump first, a jump of 1.995 s, not 2.000
        def went_back(s):
            return s.level == WARN and "went back" in s.message and 1.9 <= float(values(s)["last_jump_back_s"]) <= 2.0

        st = clock_status(ros, went_back, 6.0, "clock WARN: went back about 2 s", after=t2)
        assert re.search(r"went back (1\.9\d\d|2\.000) s", st.message), st.message
        assert int(values(st)["backwards_jumps"]) == 1, values(st)
        assert 0.0 < float(values(st)["behind_highest_s"]) <= 2.0, values(st)
        assert ros.trigger(f"{NODE}/abort").success
        ros.wait_for_state(f"{NODE}/state", "SAFE", 10.0)
        # stopped in SAFE: arm refused with the other wording of msg_docs/services.md
        sim.running = False
        t3 = time.monotonic()
        clock_status(ros, lambda s: s.level == WARN and float(values(s)["stopped_for_s"]) > 1.0, 6.0, "clock WARN: stopped in SAFE", after=t3)
        r = ros.trigger(f"{NODE}/arm")
        assert not r.success and documented_clock_refusal("has not advanced").fullmatch(r.message), r.message
        # in SAFE the switch is taken
        (res,) = ros.set_parameters(NODE, {"use_sim_time": False})
        assert res.successful, res.reason
        t4 = time.monotonic()
        st = clock_status(ros, lambda s: s.level == b"\x00", 5.0, "clock OK on the system clock", after=t4)
        assert values(st)["source"] == "system clock", values(st)
        assert proc.alive(), proc.stderr()
