"""``replay``: a logged launch republished to a real rclpy subscriber (private domain, localhost).

The expected sequence is what the driver published (not what the file reader returns);
timing is the subscriber's DDS reception time against the recorded stamps.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from conftest import ros_environment
from host_probe import StallProcess
from launch_driver import T0_NS, TOPICS, context, drive, plain
from mcap.writer import CompressionType, Writer
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from shared import Subscriber

from catapult_twin.log import launch_log

ROOT = Path(__file__).resolve().parents[1]
#: Start offset that skips the arm phase (arm is 2 s before release in the driver), s.
OFFSET = 1.9
STEPS = 1200

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def short_launch(tmp_path_factory):
    """An aborted 1.2 s launch: (file, what was published)."""
    directory = tmp_path_factory.mktemp("replay")
    log = launch_log.create({"log.directory": str(directory)}, context())
    pub = drive(log, max_steps=STEPS, publish_every=10)
    log.close()
    (path,) = [p for p in directory.iterdir() if p.name.endswith(".mcap")]
    return path, pub


def start_replay(path: Path, domain: int, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "catapult_twin", "replay", str(path), *extra]
    return subprocess.Popen(cmd, cwd=ROOT, env=ros_environment(domain), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def subscriber_qos(qos: QoSProfile) -> QoSProfile:
    return QoSProfile(depth=1000, reliability=qos.reliability, durability=qos.durability)


def expected_after(pub, offset_s: float):
    start = (T0_NS - 2_000_000_000) + round(offset_s * 1e9)  # the file's first log time is the arm
    return [(topic, msg, ns) for topic, _type, msg, ns in pub.messages if ns >= start]


#: Attempts of a timing measurement: the suite shares 2 cores with other work; a real timing
#: fault fails every attempt, so one attempt within the bounds passes.
TIMING_ATTEMPTS = 3
#: A host stall longer than this (a 1 ms sleep of the separate probe process ending this much
#: late), s, may have delayed a message received within ``STALL_REACH_S`` of its end: such a
#: message is left out of the timing (the bounds are 1 ms at p50 and 2 ms at p90).
STALL_BEYOND_S = 0.001
#: How long after a stall a message can still be late because of it, s: the send it delayed
#: plus DDS delivery (~0.3 ms here) and the subscriber's own wake-up.
STALL_REACH_S = 0.005
#: The least share of the messages that must be judged (outside the stalled windows) for an
#: attempt to count; fewer and the attempt neither passes nor fails (the next one is made).
MIN_JUDGED = 0.3


def replay_once(path, domain, rate, expected):
    """Replay to a fresh subscriber: (received, their recorded log times, their reception times), ns."""
    topics = [(t, ty, subscriber_qos(q)) for t, ty, q in TOPICS]
    sub = Subscriber(topics)
    proc = start_replay(path, domain, "--rate", str(rate), "--start-offset", str(OFFSET), "--wait-for-subscribers", "15", "--delay", "0.5")
    want = dict(Counter(topic for topic, _m, _ns in expected))
    reliable = {t for t, _ty, q in TOPICS if q.reliability == ReliabilityPolicy.RELIABLE}
    n_reliable = sum(n for t, n in want.items() if t in reliable)
    try:
        # every message of a reliable topic arrives; a best-effort one may be lost (DDS allows it,
        # and on 2 loaded cores it happens): those are judged by the caller
        sub.wait_for(
            lambda r: sum(t in reliable for t, _, _ in r) >= n_reliable, 30 + STEPS / 1000 / rate, f"{n_reliable} replayed messages {want}"
        )
        proc.wait(timeout=15)
        assert proc.returncode == 0, proc.stderr.read()
        got = sub.settled(0.3)  # the best-effort stragglers
    finally:
        stop(proc)
        sub.close()
    # the recorded stamp of each received message (messages are unique per topic but for repeats,
    # which then arrive in order)
    by_key: dict = {}
    for t, m, ns in expected:
        by_key.setdefault((t, repr(plain(m))), []).append(ns)
    log_ns = [by_key[(t, repr(plain(m)))].pop(0) for t, m, _ in got]
    return got, log_ns, [r for _, _, r in got]


def timing(log_ns, recv_ns, rate, probe: StallProcess):
    """(timing errors in s less the constant latency, s of reception per s of log, which
    messages no host stall can have delayed), from the probe process's stalls (after it ended)."""
    # the stalls on the reception stamps' clock (DDS stamps CLOCK_REALTIME), s
    stalls = [(a + probe.realtime_offset, b + probe.realtime_offset) for a, b in probe.stalled(STALL_BEYOND_S)]
    clear = np.array([not any(a - STALL_REACH_S < r * 1e-9 and b > r * 1e-9 - STALL_REACH_S for a, b in stalls) for r in recv_ns])
    log_s = (np.array(log_ns) - log_ns[0]) / 1e9 / rate
    recv_s = (np.array(recv_ns) - recv_ns[0]) / 1e9
    err = recv_s - log_s
    # robust slope (median of the slopes over half the record, both ends outside the stalls)
    half = len(log_s) // 2
    both = clear[:half] & clear[half : 2 * half]
    slopes = (recv_s[half : 2 * half] - recv_s[:half]) / (log_s[half : 2 * half] * rate - log_s[:half] * rate)
    slope = float(np.median(slopes[both])) if both.any() else math.nan
    return (err - np.median(err[clear]) if clear.any() else err), slope, clear


@pytest.mark.parametrize("rate", [1.0, 4.0])
def test_replay_delivers_the_same_sequence_with_recorded_timing(short_launch, ros_domain, rate):
    """The recorded timing within 1 ms at the median and 2 ms at p90, and the intervals scaled by
    exactly 1 / rate (1 %), judged on every message the host did not stall: a separate process
    measures the host's stalls over the replay and only the messages received within 5 ms after
    one are left out, so a late or slow replay fails however loaded the host is."""
    path, pub = short_launch
    expected = expected_after(pub, OFFSET)
    results = []
    for _ in range(TIMING_ATTEMPTS):
        with StallProcess() as probe:
            got, log_ns, recv_ns = replay_once(path, ros_domain, rate, expected)
        err, slope, clear = timing(log_ns, recv_ns, rate, probe)
        # per topic, the same messages in the same order (DDS orders per writer only); of a
        # best-effort topic, what arrived in order and at most 2 % lost
        for topic, _type, qos in TOPICS:
            want = [plain(m) for t, m, _ in expected if t == topic]
            have = [plain(m) for t, m, _ in got if t == topic]
            if qos.reliability == ReliabilityPolicy.RELIABLE:
                assert have == want, topic
            else:
                it = iter(want)
                assert all(any(h == w for w in it) for h in have), f"{topic}: out of order or not sent"
                assert len(have) >= 0.98 * len(want), f"{topic}: {len(want) - len(have)} of {len(want)} lost"
        r = {"judged": f"{int(clear.sum())} of {len(clear)}", "host_stalls_ms": round(sum(b - a for a, b in probe.stalled(STALL_BEYOND_S)) * 1e3, 1)}
        if clear.mean() >= MIN_JUDGED:
            a = np.abs(err[clear]) * 1e3
            r.update({k: round(float(np.percentile(a, q)), 3) for k, q in (("p50", 50), ("p90", 90), ("p99", 99))})
            # intervals scaled by 1/rate: the slope of reception time over recorded time, per recorded second
            r["slope_x_rate"] = round(slope * rate, 4)
            if r["p90"] < 2.0 and r["p50"] < 1.0 and abs(r["slope_x_rate"] - 1.0) < 0.01:
                print(f"replay timing error at rate {rate}, ms: {[*results, r]}")
                return
        results.append(r)
    # p90 and the median, not the max: the probe process does not see every delay of the replay's
    # own process; bench/bench_log.py reports the p99 next to the host's own wake-up delays.
    pytest.fail(f"replay timing at rate {rate} outside 1 ms p50 / 2 ms p90 / 1 % slope on the messages no host stall delayed, in each of {TIMING_ATTEMPTS} attempts: {results}")


def test_latched_topics_latch_after_replay(short_launch, ros_domain):
    path, pub = short_launch
    last_state = [m for t, _ty, m, _ in pub.messages if t == "/catapult/state"][-1]
    proc = start_replay(path, ros_domain, "--rate", "50", "--keep-alive", "--wait-for-subscribers", "0")  # nobody there yet
    sub = None
    try:
        # wait until the replay is over (it logs "replayed N messages"), then subscribe late
        deadline = time.monotonic() + 30
        line = ""
        os.set_blocking(proc.stderr.fileno(), False)
        while time.monotonic() < deadline and not re.search(r"replayed \d+ messages", line):
            chunk = proc.stderr.readline()
            line += chunk or ""
            if not chunk:
                assert proc.poll() is None, f"replay exited: {proc.returncode}"
                time.sleep(0.05)
        assert re.search(r"replayed \d+ messages", line), "replay did not finish"
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
        sub = Subscriber([("/catapult/state", "std_msgs/msg/String", qos)], name="late_joiner")
        got = sub.wait_for(lambda r: len(r) >= 1, 15, "the latched /catapult/state")
        assert plain(got[0][1]) == plain(last_state) == {"data": "aborted"}
    finally:
        stop(proc)
        if sub is not None:
            sub.close()


def test_topics_are_remappable_with_ros_args(short_launch, ros_domain):
    path, pub = short_launch
    last_state = [m for t, _ty, m, _ in pub.messages if t == "/catapult/state"][-1]
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    sub = Subscriber([("/pad2/state", "std_msgs/msg/String", qos)], name="remap_probe")
    proc = start_replay(path, ros_domain, "--rate", "50", "--topics", "/catapult/state", "--keep-alive", "--ros-args", "-r", "/catapult/state:=/pad2/state")
    try:
        got = sub.wait_for(lambda r: r and plain(r[-1][1]) == plain(last_state), 30, "the last state on the remapped /pad2/state")
        assert all(t == "/pad2/state" for t, _, _ in got)
    finally:
        stop(proc)
        sub.close()


def test_clock_is_published_from_the_log(short_launch, ros_domain):
    from rosgraph_msgs.msg import Clock

    path, _ = short_launch
    topics = [("/clock", "rosgraph_msgs/msg/Clock", QoSProfile(depth=1000)), ("/catapult/joint_states", "sensor_msgs/msg/JointState", QoSProfile(depth=1000))]
    sub = Subscriber(topics)
    proc = start_replay(
        path, ros_domain, "--rate", "4", "--start-offset", str(OFFSET), "--clock", "100", "--topics", "/catapult/joint_states", "--wait-for-subscribers", "15", "--delay", "0.5"
    )
    try:
        proc.wait(timeout=40)
        assert proc.returncode == 0, proc.stderr.read()
        got = sub.wait_for(lambda r: sum(t == "/clock" for t, _, _ in r) >= 100, 10, "/clock messages")
    finally:
        stop(proc)
        sub.close()
    times = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for _, m, _ in got if isinstance(m, Clock)]
    assert times == sorted(times)
    start = T0_NS - 2_000_000_000 + round(OFFSET * 1e9)
    assert times[0] == start
    assert T0_NS + STEPS * 1_000_000 - 10_000_000 <= times[-1] <= T0_NS + STEPS * 1_000_000
    # at least 100 Hz of log time (plus one tick at each message time)
    assert len(times) >= (times[-1] - start) / 1e9 * 100


def test_replay_waits_for_subscribers_by_default_and_says_so(short_launch, ros_domain):
    """``replay FILE`` as the README writes it: the first messages must not be lost to discovery."""
    path, pub = short_launch
    volatile = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)  # no history: only what is sent after matching
    topics = [("/catapult/state", "std_msgs/msg/String", volatile), ("/catapult/joint_states", "sensor_msgs/msg/JointState", QoSProfile(depth=1000))]
    sub = Subscriber(topics)  # there before the replay starts, as a ground station would be
    try:
        proc = start_replay(path, ros_domain, "--rate", "4")
        try:
            proc.wait(timeout=60)
            err = proc.stderr.read()
            assert proc.returncode == 0, err
        finally:
            stop(proc)
        want = [plain(m) for t, _ty, m, _ns in pub.messages if t == "/catapult/state"]
        got = sub.wait_for(lambda r: sum(t == "/catapult/state" for t, _, _ in r) >= len(want), 10, f"all {len(want)} state messages, the first ones included")
        assert [plain(m) for t, m, _ in got if t == "/catapult/state"] == want
    finally:
        sub.close()
    # it says what it does: the wait, and the topics nobody listens to
    assert "waiting up to 3 s for subscribers" in err and "replaying anyway" in err, err


class _WithClock:
    """The launch log as the node drives it at ``time_scale`` != 1: the node is the clock
    source, so ``/clock`` is advertised and published (here with every other message's stamp)
    and the log records it like any topic."""

    def __init__(self, log):
        self._log = log
        self.clock_stamps: list[int] = []

    def __getattr__(self, name):
        return getattr(self._log, name)

    def on_advertise(self, topic, type_name, qos):
        self._log.on_advertise(topic, type_name, qos)
        if topic == TOPICS[0][0]:  # once, with the node's first topic
            self._log.on_advertise("/clock", "rosgraph_msgs/msg/Clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))

    def on_publish(self, topic, data, stamp_ns):
        from builtin_interfaces.msg import Time
        from rosgraph_msgs.msg import Clock

        from catapult_twin.log.cdr import serialize_exact

        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        self._log.on_publish("/clock", serialize_exact(Clock(clock=Time(sec=sec, nanosec=nanosec))), stamp_ns)
        self.clock_stamps.append(stamp_ns)
        self._log.on_publish(topic, data, stamp_ns)


@pytest.fixture(scope="module")
def clock_launch(tmp_path_factory):
    """An aborted 0.3 s launch whose log recorded the node's /clock: (file, recorded clock stamps ns)."""
    from mcap.reader import make_reader

    directory = tmp_path_factory.mktemp("replay_clock")
    log = _WithClock(launch_log.create({"log.directory": str(directory)}, context()))
    drive(log, max_steps=300, publish_every=10)
    log._log.close()
    (path,) = [p for p in directory.iterdir() if p.name.endswith(".mcap")]
    with open(path, "rb") as f:
        recorded = [ch.topic for _s, ch, _m in make_reader(f).iter_messages(topics=["/clock"])]
    assert len(recorded) > 20, "the precondition: the log has a recorded /clock"
    return path, log.clock_stamps


def recorded_channels(path: Path) -> dict[str, dict[str, str]]:
    """Topic -> channel metadata, read with the mcap library (not the replay's reader)."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return {ch.topic: dict(ch.metadata) for ch in make_reader(f).get_summary().channels.values()}


def replay_publishers(path: Path, domain: int, *extra: str) -> set[str]:
    """The topics the replay node advertises (ROS graph), it kept alive until they are seen."""
    probe = Subscriber([], name="graph_probe")
    proc = start_replay(path, domain, "--rate", "20", "--keep-alive", "--wait-for-subscribers", "0", *extra)
    try:

        def advertised():
            try:
                pubs = {t for t, _types in probe.node.get_publisher_names_and_types_by_node("catapult_replay", "/")}
            except Exception:  # not discovered yet
                return None
            pubs -= {"/rosout", "/parameter_events"}
            return pubs if pubs else None

        deadline = time.monotonic() + 30
        seen, since = None, time.monotonic()
        while time.monotonic() < deadline:  # the set, once it stopped growing for 1 s
            now = advertised()
            if now != seen:
                seen, since = now, time.monotonic()
            elif seen and time.monotonic() - since >= 1.0:
                return seen
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.05)
        raise AssertionError(f"timed out after 30 s waiting for the replay's publishers; saw {seen}")
    finally:
        stop(proc)
        probe.close()


def test_replay_sends_the_nodes_topics_and_no_clock_unless_asked(clock_launch, ros_domain):
    # msg_docs/log_format.md: replay sends the node's recorded topics, not the log-only
    # channels (physics, mavlink) and no /clock unless --clock or --topics /clock asks for it
    path, _ = clock_launch
    channels = recorded_channels(path)
    log_only = {topic for topic, meta in channels.items() if meta.get("catapult_twin_log_only") == "true"}
    assert log_only == {"/catapult/physics", "/catapult/mavlink"}, log_only
    node_topics = {t for t, _ty, _q in TOPICS}
    assert set(channels) == node_topics | log_only | {"/clock"}, sorted(channels)
    assert replay_publishers(path, ros_domain) == node_topics


def test_a_recorded_clock_is_replayed_only_by_name(clock_launch, ros_domain):
    from rosgraph_msgs.msg import Clock

    path, stamps = clock_launch
    arm_ns = T0_NS - 2_000_000_000  # the file starts at arm: what the node published before is not in it
    want = [s for s in stamps if s >= arm_ns]
    sub = Subscriber([("/clock", "rosgraph_msgs/msg/Clock", QoSProfile(depth=1000)), ("/catapult/joint_states", "sensor_msgs/msg/JointState", QoSProfile(depth=1000))])
    try:
        proc = start_replay(path, ros_domain, "--rate", "4", "--topics", "/clock", "/catapult/joint_states", "--wait-for-subscribers", "15", "--delay", "0.5")
        try:
            proc.wait(timeout=60)
            assert proc.returncode == 0, proc.stderr.read()
        finally:
            stop(proc)
        got = sub.wait_for(lambda r: sum(t == "/clock" for t, _, _ in r) >= len(want), 10, f"the {len(want)} recorded /clock messages")
    finally:
        sub.close()
    times = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for t, m, _ in got if isinstance(m, Clock)]
    assert times == want, "the recorded /clock, as recorded"


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "catapult_twin", "replay", *args], cwd=ROOT, capture_output=True, text=True, timeout=60)


def write_mcap(path: Path, profile: str = "ros2", type_name: str = "std_msgs/msg/String") -> None:
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE)
        w.start(profile=profile, library="test")
        sid = w.register_schema(type_name, "ros2msg", b"string data\n")
        cid = w.register_channel("/x", "cdr", sid, {"offered_qos_profiles": ""})
        w.add_message(cid, 1, b"\x00\x01\x00\x00\x01\x00\x00\x00\x00", 1)
        w.finish()


def test_bad_files_exit_2_with_one_line(short_launch, tmp_path):
    path, _ = short_launch
    text = tmp_path / "text.mcap"
    text.write_text("hello, not an mcap\n")
    wrong = tmp_path / "wrong.mcap"
    write_mcap(wrong, profile="ros1")
    unknown = tmp_path / "unknown.mcap"
    write_mcap(unknown, type_name="no_such_msgs/msg/Thing")
    truncated = tmp_path / "truncated.mcap"
    data = path.read_bytes()
    truncated.write_bytes(data[: len(data) * 2 // 3])
    cases = {
        text: "not an MCAP",
        wrong: "profile is 'ros1'",
        unknown: "unknown schema 'no_such_msgs/msg/Thing'",
        truncated: f"truncated MCAP (no summary/footer: a recording that did not finish; `catapult-twin salvage {truncated}` completes it)",
        tmp_path / "missing.mcap": "cannot open",
    }
    for bad, words in cases.items():
        proc = run_cli(str(bad))
        assert proc.returncode == 2, (bad, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], (bad, proc.stderr)
        assert "Traceback" not in proc.stderr
    proc = run_cli(str(path), "--topics", "/catapult/physics")
    assert proc.returncode == 2 and "log-only" in proc.stderr
    proc = run_cli(str(path), "--rate", "0")
    assert proc.returncode == 2 and "--rate" in proc.stderr


class _FakePublisher:
    """``get_subscription_count`` as a publisher sees it: 0, then 1 from ``match_at`` s on."""

    def __init__(self, start: float, match_at: float | None):
        self.start, self.match_at = start, match_at

    def get_subscription_count(self) -> int:
        return int(self.match_at is not None and time.monotonic() - self.start >= self.match_at)


class _Logger:
    def __init__(self):
        self.lines: list[str] = []

    def info(self, text: str) -> None:
        self.lines.append(text)


@pytest.mark.parametrize(
    ("matches", "explicit", "least"),
    [
        # every topic matched at 0.1 s: start then, after the grace for the subscriber's side
        ((0.1, 0.1), False, 0.1 + 0.2),
        # one of two subscribed (0.1 s), the other never: discovery quiet for 1 s, then the grace
        # from the last match: it is inside the quiet time already
        ((0.1, None), False, 0.1 + 1.0),
        # explicit: no early start, the limit (0.8 s) is the end
        ((0.1, None), True, 0.8),
    ],
)
def test_the_wait_for_subscribers_ends_as_documented(matches, explicit, least):
    import math

    from catapult_twin.log import replay

    start = time.monotonic()
    pubs = {f"/t{i}": _FakePublisher(start, m) for i, m in enumerate(matches)}
    log = _Logger()
    timeout = 0.8 if explicit else replay.DEFAULT_WAIT
    waited = replay.wait_for_subscribers(log, pubs, timeout, lambda: False, math.inf if explicit else replay.DISCOVERY_QUIET)
    assert waited >= least - 0.02, (waited, log.lines)  # the clock's and the 10 ms poll's slack
    assert waited <= timeout + 2.0, (waited, log.lines)  # never far past its limit (slack for a loaded host)
    if None in matches:
        assert "no subscriber on 1 of 2 topics (/t1): replaying anyway" in log.lines[-1], log.lines
    else:
        assert "every replayed topic has a subscriber" in log.lines[-1], log.lines


class _AckingPublisher:
    """``wait_for_all_acked`` as rclpy's: True once acknowledged, else False after the timeout."""

    def __init__(self, acked: bool):
        self.acked, self.timeouts = acked, []

    def wait_for_all_acked(self, timeout) -> bool:
        self.timeouts.append(timeout.nanoseconds * 1e-9)
        if not self.acked:
            time.sleep(self.timeouts[-1])
        return self.acked


def test_the_replay_waits_for_the_acknowledgements_within_one_budget_and_names_the_late_topics():
    from catapult_twin.log import replay

    pubs = {"/a": _AckingPublisher(True), "/b": _AckingPublisher(False), "/c": _AckingPublisher(False), "/d": object()}
    log = _Logger()
    start = time.monotonic()
    assert replay.wait_for_acks(log, pubs, 0.3, lambda: False) is False
    assert time.monotonic() - start >= 0.3 - 0.02
    # one budget for all: /b used it up, /c was given what was left (nothing); /d has no acks (a sink)
    assert pubs["/a"].timeouts[0] == pytest.approx(0.3, abs=0.05)
    assert pubs["/c"].timeouts[0] <= 0.02
    assert log.lines == ["not acknowledged within 0.3 s by every subscriber: /b, /c"]
    assert replay.wait_for_acks(_Logger(), {"/a": _AckingPublisher(True)}, 0.3, lambda: False) is True
