"""Where the node meets time and other processes: /clock, a stalled twin thread,
a clashing name, a full disk, the transitions topic.

Real node processes on the 250 kg preset (``fault_node``). Expected values come from the
issue, the documents (msg_docs/) and the offline model, never from the node's own code paths.
"""

from __future__ import annotations

import re
import time
from typing import ClassVar

import pytest
from builtin_interfaces.msg import Time
from fault_node import NODE, client_logs, node, offline, status, values
from node_process import RosClient
from rosgraph_msgs.msg import Clock

ros = pytest.mark.ros

WARN, ERROR = b"\x01", b"\x02"
SIM_START_NS = 100_000_000_000  # the test's sim clock starts at 100 s


class SimClock:
    """The test's /clock: a client timer advancing ``step_ns`` every 5 ms of wall time (about
    real time) while ``running``; ``publish`` sends any stamp at once."""

    def __init__(self, ros: RosClient, step_ns: int = 5_000_000):
        self.ros, self.step_ns, self.ns, self.running = ros, step_ns, SIM_START_NS, True
        self.pub = ros.node.create_publisher(Clock, "/clock", 10)
        self.timer = ros.node.create_timer(0.005, self._tick)

    def _tick(self) -> None:
        if self.running:
            self.ns += self.step_ns
            self.publish(self.ns // 10**9, self.ns % 10**9)

    def publish(self, sec: int, nanosec: int) -> None:
        self.pub.publish(Clock(clock=Time(sec=sec, nanosec=nanosec)))


def clock_status(ros: RosClient, predicate, timeout: float, what: str, after: float = 0.0):
    """The first ': clock' status on /diagnostics received after ``after`` with ``predicate``."""
    log = ros.messages["/diagnostics"]

    def find():
        for t, m in log:
            st = status(m, ": clock")
            if t >= after and st is not None and predicate(st):
                return st
        return None

    return ros.wait_for(find, timeout, what)


def sim_node(domain: int, directory, *args: str):
    return node(domain, directory, "-p", "use_sim_time:=true", *args, time_scale=1.0)


# --- 1, 2: a /clock the node cannot use ------------------------------------------------------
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
    with sim_node(ros_domain, tmp_path) as proc, RosClient(ros_domain) as ros:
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
        assert logs["launch_speed"][-1][1].data == pytest.approx(offline().launch_speed, rel=0.005)


# --- 4: a clock that never came, stopped or went back -------------------------------------------
@ros
def test_sim_clock_missing_stopped_or_back_is_reported_and_arm_needs_it_running(ros_domain, tmp_path):
    with sim_node(ros_domain, tmp_path) as proc, RosClient(ros_domain) as ros:
        sim = SimClock(ros)
        sim.running = False
        client_logs(ros)
        # no /clock at all: arm is refused (it would charge for ever at stamp 0), and WARN says so
        r = ros.trigger(f"{NODE}/arm")
        assert not r.success and "/clock" in r.message and "try again" in r.message, r.message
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
        # in SAFE the switch is taken
        assert ros.trigger(f"{NODE}/abort").success
        ros.wait_for_state(f"{NODE}/state", "SAFE", 10.0)
        (res,) = ros.set_parameters(NODE, {"use_sim_time": False})
        assert res.successful, res.reason
        t3 = time.monotonic()
        st = clock_status(ros, lambda s: s.level == b"\x00", 5.0, "clock OK on the system clock", after=t3)
        assert values(st)["source"] == "system clock", values(st)
        assert proc.alive(), proc.stderr()


# --- 3: an answer says what happened to the request -----------------------------------------------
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
    with stalled_node(ros_domain, tmp_path, "answer_timeout=0.5,before=2,jobs=2") as proc, RosClient(ros_domain) as ros:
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
    with stalled_node(ros_domain, tmp_path, "answer_timeout=0.5,during=2,jobs=1") as proc, RosClient(ros_domain) as ros:
        client_logs(ros)
        t0 = time.monotonic()
        r = ros.trigger(f"{NODE}/arm", timeout=20.0)
        assert r.success and "SAFE -> CHARGING" in r.message, r.message
        assert time.monotonic() - t0 >= 2.0  # it was answered after the job ran, not at the 0.5 s timeout
        ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
        assert proc.alive(), proc.stderr()


# --- 5: two nodes with one name -----------------------------------------------------------------
def name_status(ros: RosClient, predicate, timeout: float, what: str, after: float = 0.0):
    log = ros.messages["/diagnostics"]

    def find():
        for t, m in log:
            st = status(m, ": name")
            if t >= after and st is not None and predicate(st):
                return st
        return None

    return ros.wait_for(find, timeout, what)


@ros
def test_a_taken_name_refuses_to_start_and_a_later_clash_is_an_error(ros_domain, tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    with node(ros_domain, tmp_path / "a") as first, RosClient(ros_domain) as ros:
        client_logs(ros)
        name_status(ros, lambda s: s.level == b"\x00" and values(s)["start_check"] == "done", 20.0, "the first twin's start check done")
        # a second twin under the same name: exit 2, one line naming the clash and the fix
        second = node(ros_domain, tmp_path / "b").start()
        try:
            code = second.wait(timeout=60.0)
        finally:
            second.stop()
        err = second.stderr()
        assert code == 2, err
        assert "Traceback" not in err, err
        assert "sim: error:" in err and "/catapult" in err and "-r __node:=NAME" in err, err
        assert first.alive(), first.stderr()
        ros.spin_for(0.5)  # what the second one published before it left (both name their status "/catapult: name")
        done = lambda s: values(s)["start_check"] == "done"  # noqa: E731  (the first twin's: the second never got there)
        # a node of that name appearing later (here: a plain rclpy node): ERROR while it is there
        imposter = ros.rclpy.create_node("catapult", context=ros.context)
        try:
            t0 = time.monotonic()
            st = name_status(ros, lambda s: s.level == ERROR and done(s), 20.0, "name ERROR with the imposter on the graph", t0)
            assert "name clash" in st.message and "/catapult" in st.message, st.message
            assert values(st)["nodes_with_this_name"] == "2" and int(values(st)["clashes_seen"]) >= 1, values(st)
        finally:
            imposter.destroy_node()
        t1 = time.monotonic()
        st = name_status(ros, lambda s: s.level == b"\x00" and done(s), 20.0, "name OK once the imposter left", t1)
        assert int(values(st)["clashes_seen"]) >= 1, values(st)
        assert first.alive(), first.stderr()


# --- 9: a sensor reads what a sensor can show ---------------------------------------------------
def test_a_noisy_pressure_sensor_reads_within_its_range():
    from statistics import NormalDist

    from catapult_twin.twin.faults import PressureSensor

    ambient, max_gauge = 101325.0, 3.0e6
    full_scale = 1.5 * (ambient + max_gauge)  # msg_docs/faults.md: 1.5 x the rated maximum, absolute
    sensor = PressureSensor("noisy", 1.0e7, seed=3)
    got = [sensor.read(ambient, full_scale) for _ in range(4000)]
    assert min(got) == 0.0 and max(got) == full_scale
    # clamped, not redrawn: the share at each end is the normal's tail beyond it
    tail = NormalDist(ambient, 1.0e7)
    assert got.count(0.0) / len(got) == pytest.approx(tail.cdf(0.0), abs=0.03)
    assert got.count(full_scale) / len(got) == pytest.approx(1.0 - tail.cdf(full_scale), abs=0.03)
    stuck = PressureSensor("stuck")
    assert stuck.read(2.0e6, 1.0e6) == 1.0e6  # a stuck transducer too shows no more than its span


@ros
def test_the_live_noisy_sensor_publishes_no_negative_or_off_scale_pressure(ros_domain, tmp_path):
    from fault_node import preset_flat

    flat = preset_flat()
    full_scale = 1.5 * (flat["environment.ambient_pressure"] + flat["receiver.max_pressure_gauge"])
    with node(ros_domain, tmp_path) as proc, RosClient(ros_domain) as ros:
        logs = client_logs(ros)
        results = ros.set_parameters(NODE, {"fault.pressure_sensor": "noisy", "fault.pressure_noise_std": 1.0e7})
        assert all(r.successful for r in results), [r.reason for r in results]
        t0 = time.monotonic() + 0.1
        got = ros.wait_for(
            lambda: (v := [m.fluid_pressure for t, m in logs["pressure"] if t >= t0]) and len(v) >= 300 and v, 20.0, "300 noisy pressures"
        )
        assert min(got) >= 0.0 and max(got) <= full_scale, (min(got), max(got))
        assert min(got) == 0.0, "std 1e7 at ambient: about half the readings are at the bottom of the scale"
        assert proc.alive(), proc.stderr()


# --- 10: no transition lost ---------------------------------------------------------------------
#: (from, to) -> what caused it, written out from msg_docs/state_machine.md's diagram.
CAUSES = {
    ("SAFE", "CHARGING"): "arm", ("CHARGING", "ARMED"): "charged", ("ARMED", "LAUNCHING"): "release",
    ("LAUNCHING", "BRAKING"): "separated", ("BRAKING", "LAUNCHED"): "settled", ("LAUNCHED", "SAFE"): "reset",
    ("CHARGING", "SAFE"): "abort", ("ARMED", "SAFE"): "abort", ("FAULT", "SAFE"): "clear_fault",
}


def transition_values(msgs) -> list[dict[str, str]]:
    out = []
    for m in msgs:
        (st,) = m.status
        out.append({kv.key: kv.value for kv in st.values})
    return out


@ros
def test_transitions_topic_carries_every_change_also_to_a_late_subscriber(ros_domain, tmp_path):
    """Three launches and an abort at time_scale 10 (short CHARGING and ARMED): every change is on
    ~/transitions, in order, each one's from = the previous one's to; a subscriber joining
    afterwards with the documented QoS gets them all."""
    # msg_docs/topics.md: ~/transitions (every change, reliable, transient_local, depth 100)
    from diagnostic_msgs.msg import DiagnosticArray
    from fault_node import launch
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    log_dir = tmp_path / "launches"
    logged = ["-p", "log.enabled:=true", "-p", f"log.directory:={log_dir}"]
    with node(ros_domain, tmp_path, *logged) as proc, RosClient(ros_domain) as ros:
        logs = client_logs(ros)
        early = ros.subscribe(f"{NODE}/transitions", DiagnosticArray, qos)
        for _ in range(3):
            launch(ros)
            assert ros.trigger(f"{NODE}/reset").success
            ros.wait_for_state(f"{NODE}/state", "SAFE", 10.0)
        assert ros.trigger(f"{NODE}/arm").success
        assert ros.trigger(f"{NODE}/abort").success
        # the abort lands in CHARGING or, a charge being 12 ms of wall time here, in ARMED
        ros.wait_for(lambda: early and transition_values([early[-1][1]])[0]["command"] == "abort", 10.0, "the abort's transition")
        ros.spin_for(0.2)
        got = transition_values([m for _, m in early])
        expected = len(got)
        assert expected in (3 * 6 + 2, 3 * 6 + 3), got
        assert [int(v["sequence"]) for v in got] == list(range(1, expected + 1))
        previous = "SAFE"
        for v in got:
            assert v["from"] == previous, got
            assert CAUSES[(v["from"], v["to"])] == v["command"], v
            previous = v["to"]
        assert previous == "SAFE"
        assert [v["to"] for v in got[:6]] == ["CHARGING", "ARMED", "LAUNCHING", "BRAKING", "LAUNCHED", "SAFE"]
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in early]
        assert stamps == sorted(stamps)
        late: list = []
        ros.node.create_subscription(DiagnosticArray, f"{NODE}/transitions", late.append, qos)
        ros.wait_for(lambda: len(late) >= expected, 10.0, "the late subscriber's history")
        assert transition_values(late) == got
        assert [m.data for _, m in logs["state"]][-1] == "SAFE"
        assert proc.alive(), proc.stderr()
    # the launch log records the topic like any other: each launch file holds its launch's changes
    files = sorted(log_dir.glob("*.mcap"))
    assert len(files) == 4, files
    launch = ["CHARGING", "ARMED", "LAUNCHING", "BRAKING", "LAUNCHED"]
    assert logged_transitions(files[0]) == launch
    # a transient_local topic's history published since the last launch is re-logged at the start of
    # each file (the reset to SAFE), the earlier launch's changes are not (msg_docs/log_format.md: a
    # file holds its own launch's values only)
    assert logged_transitions(files[1]) == ["SAFE", *launch]


def logged_transitions(path) -> list[str]:
    """The ``to`` of every ~/transitions message in a launch file."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from catapult_twin.log.reader import read

    log = read(path)
    (channel,) = [c for c in log.channels.values() if c.topic == "/catapult/transitions"]
    assert channel.type_name == "diagnostic_msgs/msg/DiagnosticArray"
    decoded = [deserialize_message(data, DiagnosticArray) for _, _, cid, data in log.messages if cid == channel.id]
    return [transition_values([m])[0]["to"] for m in decoded]


# --- 6, 7, 8: the log directory, a full disk, salvaged and crashed files -----------------------------
class Lines:
    """A logger that keeps what it was told, by severity."""

    def __init__(self):
        self.lines: list[tuple[str, str]] = []

    def info(self, text):
        self.lines.append(("info", text))

    def warning(self, text):
        self.lines.append(("warning", text))

    def error(self, text):
        self.lines.append(("error", text))

    def said(self, level: str, fragment: str) -> list[str]:
        return [t for lv, t in self.lines if lv == level and fragment in t]


def launch_file(directory, max_steps: int | None = None):
    """A complete launch file of the plug-in driven as the node drives it (launch_driver)."""
    from launch_driver import context, drive

    from catapult_twin.log import launch_log

    directory.mkdir(parents=True, exist_ok=True)
    log = launch_log.create({"log.directory": str(directory)}, context())
    drive(log, max_steps=max_steps)
    assert log.flush()
    log.close()
    (path,) = sorted(directory.glob("*.mcap"))
    return path


def as_part(path, counter: int, fraction: float = 1.0):
    """``path``'s first ``fraction`` of bytes as the ``.part`` of launch ``counter`` (a killed recording)."""
    from catapult_twin.log import files as log_files

    data = path.read_bytes()
    part = path.with_name(log_files.parse_name(path.name)[0] + f"_{counter:05d}_20260101T000000Z.mcap.part")
    part.write_bytes(data[: int(len(data) * fraction)])
    return part


def catapult_meta(path) -> dict[str, str]:
    from catapult_twin.log.reader import read

    return read(path, with_messages=False).latest_metadata("catapult_twin")


FULL_DISK_SCRIPT = """
import json, resource, signal, sys
from pathlib import Path
sys.path[:0] = [{root!r}, {test!r}]
from catapult_twin.log.salvager import RETRY_S, Salvager
from test_boundaries import Lines
directory, part = Path(sys.argv[1]), Path(sys.argv[2])
wall = [0.0]
lines = Lines()
s = Salvager(directory, "catapult", lines, wall=lambda: wall[0])
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG), as on a full disk
soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
resource.setrlimit(resource.RLIMIT_FSIZE, (2000, hard))
out = {{"full": s.run(), "listing_full": sorted(p.name for p in directory.iterdir())}}
out["again"] = s.run()
out["due_at_once"] = s.retry_due()
resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))  # space returns
wall[0] += RETRY_S
out["due"] = s.retry_due()
out["back"] = s.run()
out["listing_back"] = sorted(p.name for p in directory.iterdir())
out["lines"] = lines.lines
out["due_after"] = s.retry_due() or (wall.__setitem__(0, wall[0] + RETRY_S) or s.retry_due())
print(json.dumps(out))
"""


@pytest.mark.process
def test_a_salvage_that_fails_on_a_full_disk_leaves_no_litter_logs_and_succeeds_when_space_returns(tmp_path):
    import json
    import subprocess
    import sys

    from node_process import REPO

    part = as_part(launch_file(tmp_path / "src"), 7, fraction=0.6)
    directory = tmp_path / "launches"
    directory.mkdir()
    part = part.rename(directory / part.name)
    size = part.stat().st_size
    script = FULL_DISK_SCRIPT.format(root=str(REPO), test=str(REPO / "test"))
    proc = subprocess.run([sys.executable, "-c", script, str(directory), str(part)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    level, message = out["full"]
    assert level == 2 and part.name in message, message
    assert out["listing_full"] == [part.name], "a failed salvage left litter"  # no .mcap, no .part.salvage
    errors = [t for lv, t in out["lines"] if lv == "error"]
    assert len(errors) == 1 and part.name in errors[0] and "File too large" in errors[0], out["lines"]  # logged once
    assert not out["due_at_once"] and out["due"]  # retried after RETRY_S
    assert out["back"][0] == 0 and "salvaged 1" in out["back"][1], out["back"]
    final = part.name.removesuffix(".part")
    assert out["listing_back"] == [final]
    assert any(lv == "info" and final in t for lv, t in out["lines"]), out["lines"]
    assert not out["due_after"], "nothing left to retry"
    assert (directory / final).stat().st_size > size // 2
    assert catapult_meta(directory / final)["end_reason"] == "salvaged"


LITTER_SCRIPT = """
import resource, signal, sys
from pathlib import Path
sys.path[:0] = [{root!r}]
from catapult_twin.log.salvage import salvage_directory
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (2000, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
try:
    print("salvaged", salvage_directory(Path(sys.argv[1]), "catapult"))
except OSError as exc:
    print("raised", exc)
"""


@pytest.mark.process
def test_a_salvage_failing_on_a_full_disk_leaves_only_the_part(tmp_path):
    """Before: a .mcap.part.salvage of what fitted stayed beside the .part."""
    import subprocess
    import sys

    from node_process import REPO

    part = as_part(launch_file(tmp_path / "src"), 7, fraction=0.6)
    directory = tmp_path / "launches"
    directory.mkdir()
    part = part.rename(directory / part.name)
    script = LITTER_SCRIPT.format(root=str(REPO))
    proc = subprocess.run([sys.executable, "-c", script, str(directory)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in directory.iterdir()) == [part.name], proc.stdout


def test_leftovers_that_hold_no_data_are_removed_and_others_kept(tmp_path):
    import fcntl
    import os

    from launch_driver import context

    from catapult_twin.log import launch_log

    old = 1_700_000_000  # mtime: long ago
    good = as_part(launch_file(tmp_path / "src"), 3, fraction=0.5)
    d = tmp_path / "launches"
    d.mkdir()
    good = good.rename(d / good.name)
    empty = d / "catapult_00001_20260101T000000Z.mcap.part"
    empty.write_bytes(b"")
    garbage = d / "catapult_00002_20260101T000000Z.mcap.part"
    garbage.write_bytes(b"\x89MCA")  # died inside the magic: no header, nothing after it
    new = d / "catapult_00004_20260101T000000Z.mcap.part.new"
    new.write_bytes(b"")
    os.utime(new, (old, old))
    dead_salvage = good.with_name(good.name + ".salvage")  # of a salvager that died: replaced by the salvage
    dead_salvage.write_bytes(b"half a file")
    orphan = d / "catapult_00008_20260101T000000Z.mcap.part.salvage"  # its .part gone: empty, removed
    orphan.write_bytes(b"")
    other_node = d / "pad2_00005_20260101T000000Z.mcap.part"
    other_node.write_bytes(b"")
    live = d / "catapult_00006_20260101T000000Z.mcap.part"
    live.write_bytes(b"")
    held = os.open(live, os.O_RDONLY)
    fcntl.flock(held, fcntl.LOCK_EX)  # a writer at work
    try:
        ctx = context()
        lines = Lines()
        ctx = ctx.__class__(**{**ctx.__dict__, "logger": lines})
        log = launch_log.create({"log.directory": str(d)}, ctx)
        assert log.flush()
        log.close()
    finally:
        os.close(held)
    left = sorted(p.name for p in d.iterdir())
    assert left == sorted([good.name.removesuffix(".part"), other_node.name, live.name]), left
    (removed,) = lines.said("info", "removed 4 leftover file(s)")
    for path in (empty, garbage, new, orphan):
        assert path.name in removed, removed
    assert catapult_meta(d / good.name.removesuffix(".part"))["end_reason"] == "salvaged"


def test_a_file_whose_finishing_began_says_salvaged_and_keeps_its_own_reason(tmp_path):
    """Killed between writing the closing records and the rename: the .part holds the launch's
    own catapult_twin record (end_reason settled); the salvaged file says salvaged."""
    from catapult_twin.log.salvage import salvage

    path = launch_file(tmp_path)
    assert catapult_meta(path)["end_reason"] == "settled"
    part = as_part(path, 9)
    done = salvage(part)
    meta = catapult_meta(done)
    assert meta["end_reason"] == "salvaged" and meta["end_reason_recorded"] == "settled", meta


def test_the_log_directory_is_checked_at_start_with_the_reason(tmp_path):
    from launch_driver import context

    from catapult_twin.log import launch_log

    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    lines = Lines()
    ctx = context()
    ctx = ctx.__class__(**{**ctx.__dict__, "logger": lines})
    log = launch_log.create({"log.directory": str(blocker / "launches")}, ctx)
    assert log.flush()
    (d,) = log.diagnostics()
    assert d.level == 1 and "cannot be created" in d.message and "Not a directory" in d.message, d
    assert "launching is still allowed" in d.message, d.message
    assert lines.said("warning", str(blocker / "launches")), lines.lines
    log.close()
    writable = launch_log.create({"log.directory": str(tmp_path / "fine")}, context())
    assert writable.flush()
    assert writable.diagnostics()[0].level == 0 and (tmp_path / "fine").is_dir()
    assert list((tmp_path / "fine").iterdir()) == [], "the probe file stayed"
    writable.close()


class _CrashingNode:
    """Stands in for CatapultNode in main(): a real rclpy node whose start raises ``exc``."""

    closed: ClassVar[list[str]] = []

    def __init__(self, exc: BaseException):
        from rclpy.node import Node

        self._node = Node("crash_probe")
        self._exc = exc
        self.refusal = None

    def __getattr__(self, name):
        return getattr(self._node, name)

    def start(self):
        raise self._exc

    def stop(self):
        pass

    def close(self, reason: str = "shutdown"):
        _CrashingNode.closed.append(reason)

    def destroy_node(self):
        self._node.destroy_node()


@ros
@pytest.mark.parametrize(("exc", "reason"), [(RuntimeError("boom"), "crashed"), (KeyboardInterrupt(), "shutdown")], ids=["crash", "SIGINT"])
def test_a_crash_ends_the_open_launch_as_crashed_a_signal_as_shutdown(ros_domain, monkeypatch, exc, reason):
    import gc

    from catapult_twin.node import main as node_main
    from catapult_twin.node import twin_node

    _CrashingNode.closed = []
    monkeypatch.setattr(twin_node, "CatapultNode", lambda: _CrashingNode(exc))
    try:
        if reason == "crashed":
            with pytest.raises(RuntimeError, match="boom"):
                node_main.main(["--ros-args", "-r", "__node:=crash_probe"])
        else:
            assert node_main.main([]) == 0
    finally:
        gc.unfreeze()
    assert _CrashingNode.closed == [reason]
