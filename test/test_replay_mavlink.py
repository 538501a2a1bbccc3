"""``replay FILE --mavlink URL``: a recorded MAVLink stream sent again to a pymavlink listener on 127.0.0.1.

The log is recorded by the real link and launch log wired as the node wires them, the link
talking to a UDP socket that captures every datagram (the independent account of what was
sent) while a ground station also sends it heartbeats (received frames, which a replay must
not send). The replay runs as a subprocess; the listener (the kit's ``GroundStation``) parses
what arrives with its own pymavlink codec and stamps each frame on arrival (the kernel's time). Expected: the captured sequence (message
ids and payloads), fresh consecutive sequence numbers, the recorded intervals (median
error under 5 ms at rate 1, judged against the host's own wake-up stalls in the same run).
"""

from __future__ import annotations

import logging
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import free_udp_port
from host_probe import HostStallProbe
from pymavlink.dialects.v20 import common as mav2

from catapult_twin.client.gcs import GroundStation
from catapult_twin.log import launch_log
from catapult_twin.mavlink import link as mavlink_link
from catapult_twin.model import CatapultParams, LaunchStepper, simulate
from catapult_twin.plugin_api.events import CommandResult
from catapult_twin.plugin_api.observers import ObserverContext

ROOT = Path(__file__).resolve().parents[1]
#: Median timing error allowed at rate 1, ms (the goal docs/testing.md states for the MAVLink replay).
MEDIAN_MS = 5.0
TIMING_ATTEMPTS = 3
#: The host counts as quiet during an attempt when none of its own 1 ms sleeps overshot by more than this, ms.
QUIET_HOST_MAX_MS = 10.0


def _payload(frame: bytes) -> tuple[int, bytes, int, int]:
    """(msgid, payload, sysid, compid) of one whole MAVLink 2 frame, read from the header by hand."""
    assert frame[0] == 0xFD
    length = frame[1]
    return frame[7] | frame[8] << 8 | frame[9] << 16, frame[10 : 10 + length], frame[5], frame[6]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A launch recorded with its MAVLink stream: (file, [(wall ns sent, frame)] as the GCS captured them)."""
    directory = tmp_path_factory.mktemp("mavlink_replay")
    port = free_udp_port()
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", port))
    gcs.setblocking(False)
    holder: dict = {}
    ctx = ObserverContext(
        "catapult",
        "/",
        time.time_ns(),
        time.time_ns,
        lambda command, source: CommandResult(False, "refused in test"),
        logging.getLogger("test_replay_mavlink"),
        mavlink_frame=lambda d, data, ns: holder["log"].on_mavlink_frame(d, data, ns),
    )
    log = launch_log.create({"log.directory": str(directory)}, ctx)
    holder["log"] = log
    link = mavlink_link.create({"mavlink.url": f"udpout:127.0.0.1:{port}", "mavlink.vfr_hud_rate": 25.0}, ctx)
    params = CatapultParams()
    gcs_mav = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    captured: list[bytes] = []
    gcs_sent = 0

    def pump():
        nonlocal gcs_sent
        while True:
            try:
                data, addr = gcs.recvfrom(4096)
            except BlockingIOError:
                return
            captured.append(data)
            if gcs_sent < 5:
                gcs.sendto(gcs_mav.heartbeat_encode(mav2.MAV_TYPE_GCS, mav2.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3).pack(gcs_mav), addr)
                gcs_sent += 1

    from rclpy.qos import QoSProfile
    from std_msgs.msg import String

    from catapult_twin.log.cdr import serialize_exact

    log.on_advertise("/catapult/state", "std_msgs/msg/String", QoSProfile(depth=10))
    log.on_arm(params, None, 1, time.time_ns())
    log.on_publish("/catapult/state", serialize_exact(String(data="ARMED")), time.time_ns())
    link.on_arm(params, simulate(params, series=False).result, 1, time.time_ns())
    link.poll(time.time_ns())
    rng = np.random.default_rng(16)
    # 0.4 s on the ground: STATUSTEXTs at irregular intervals (3..40 ms), then the launch in real time
    t_end = time.perf_counter() + 0.4
    while time.perf_counter() < t_end:
        link.statustext(mav2.MAV_SEVERITY_INFO, f"ground {len(captured)}")
        time.sleep(float(rng.uniform(0.003, 0.040)))
        link.poll(time.time_ns())
        pump()
    release_ns = time.time_ns()
    log.on_publish("/catapult/state", serialize_exact(String(data="LAUNCHING")), release_ns)
    link.on_release(release_ns)
    stepper = LaunchStepper(params)
    wall0 = time.perf_counter()
    separated = False
    while not stepper.settled and stepper.t < 1.2:
        sample = stepper.step()
        while time.perf_counter() - wall0 < sample.t:
            time.sleep(0.0005)
        now = time.time_ns()
        link.on_sample(sample, now)
        if stepper.separation is not None and not separated:
            separated = True
            link.on_separation(stepper.separation, 5.0, now)
        if round(sample.t * 1000) % 10 == 0:
            link.poll(now)
            pump()
    link.on_settled(stepper.result(), time.time_ns())
    time.sleep(0.05)
    link.poll(time.time_ns())
    pump()
    log.on_launch_end("settled", None, time.time_ns())
    link.close()
    log.close()
    gcs.close()
    assert gcs_sent >= 1 and link.counts["received"] >= 1, "no received frames recorded: the test would not check they are left out"
    (path,) = directory.glob("*.mcap")
    return path, captured


def listener(key: bytes | None = None) -> GroundStation:
    """The kit's ground station, listening on a free port of 127.0.0.1 and sending nothing (no heartbeat):
    it parses what arrives with its own pymavlink codec and stamps every frame on arrival (kernel time)."""
    return GroundStation("udpin:127.0.0.1:0", key=key, heartbeat=False)


def arrived(gcs: GroundStation, count: int, timeout: float = 5.0) -> list:
    """The arrivals once ``count`` frames are in, or what came within ``timeout`` s (the caller asserts the count)."""
    deadline = time.monotonic() + timeout
    while len(gcs.arrivals()) < count and time.monotonic() < deadline:
        time.sleep(0.01)
    return gcs.arrivals()


def run_replay(path: Path, *extra: str, timeout: float = 60) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "catapult_twin", "replay", str(path), *extra]
    env = {k: v for k, v in os.environ.items() if k != "ROS_LOCALHOST_ONLY"}
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.mark.process
def test_replay_sends_the_recorded_sequence_with_its_timing(recorded):
    path, captured = recorded
    # the log's record of a sent frame is stamped after the write; the capture is the reference
    # for content, the log's stamps for timing (what the replay reproduces)
    from catapult_twin.cli.replay import sent_frames
    from catapult_twin.log.reader import read

    log_frames = sent_frames(read(path))
    assert [f for _t, f in log_frames][: len(captured)] == captured
    want = [_payload(f) for f in captured]
    results = []
    for _ in range(TIMING_ATTEMPTS):
        gcs = listener()
        try:
            with HostStallProbe() as probe:
                done = run_replay(path, "--mavlink", f"udpout:127.0.0.1:{gcs.address[1]}", "--rate", "1")
                got = arrived(gcs, len(log_frames))
            host_max = probe.max_stall() * 1e3  # ms
        finally:
            gcs.close()
        assert done.returncode == 0, done.stderr
        assert gcs.bad_data == 0, f"{gcs.bad_data} frames did not parse"
        assert len(got) == len(log_frames), f"{len(got)} frames arrived, {len(log_frames)} recorded; {done.stderr}"
        have = [_payload(bytes(a.message.get_msgbuf())) for a in got]
        assert have[: len(want)] == want  # ids, payloads and the recorded system/component ids
        assert [a.message.get_seq() for a in got] == [i % 256 for i in range(len(got))]  # made afresh
        assert not any(a.message.get_signed() for a in got)
        log_s = (np.array([t for t, _f in log_frames]) - log_frames[0][0]) / 1e9
        recv_s = (np.array([a.kernel_ns for a in got]) - got[0].kernel_ns) / 1e9  # the kernel's arrival stamps
        err = recv_s - log_s
        err_ms = np.abs(err - np.median(err)) * 1e3
        r = {"p50": round(float(np.median(err_ms)), 3), "p90": round(float(np.percentile(err_ms, 90)), 3), "host_sleep_max": round(host_max, 3)}
        results.append(r)
        if r["p50"] < MEDIAN_MS:
            print(f"MAVLink replay timing error at rate 1, ms ({len(got)} frames over {log_s[-1]:.2f} s): {results}")
            return
    quiet_misses = [r for r in results if r["host_sleep_max"] <= QUIET_HOST_MAX_MS]
    assert not quiet_misses, f"MAVLink replay timing error on a quiet host: {quiet_misses} ms"
    pytest.skip(f"host too loaded to time the replay (every attempt saw a host stall > {QUIET_HOST_MAX_MS} ms): {results}")


@pytest.mark.process
def test_rate_scales_the_intervals(recorded):
    path, _captured = recorded
    from catapult_twin.cli.replay import sent_frames
    from catapult_twin.log.reader import read

    log_frames = sent_frames(read(path))
    gcs = listener()
    try:
        done = run_replay(path, "--mavlink", f"udpout:127.0.0.1:{gcs.address[1]}", "--rate", "4")
        got = arrived(gcs, len(log_frames))
    finally:
        gcs.close()
    assert done.returncode == 0, done.stderr
    assert len(got) == len(log_frames), f"{len(got)} frames arrived, {len(log_frames)} recorded"
    span_log = (log_frames[-1][0] - log_frames[0][0]) / 1e9
    span_got = (got[-1].kernel_ns - got[0].kernel_ns) / 1e9
    # a quarter of the recorded span (host stalls only lengthen it; 50 ms allows for one)
    assert span_log / 4 - 0.005 <= span_got <= span_log / 4 + 0.05, (span_log, span_got)


@pytest.mark.process
def test_replay_without_ros_never_imports_rclpy(recorded):
    path, _captured = recorded
    gcs = listener()
    code = (
        "import sys; from catapult_twin.cli import app; "
        f"rc = app.main(['replay', {str(path)!r}, '--mavlink', 'udpout:127.0.0.1:{gcs.address[1]}', '--rate', '50']); "
        "print('rclpy' in sys.modules); sys.exit(rc)"
    )
    try:
        done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
        got = arrived(gcs, 1)
    finally:
        gcs.close()
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"
    assert got, "nothing was replayed"


@pytest.mark.process
def test_signing_key_signs_afresh(recorded, tmp_path):
    path, _captured = recorded
    key_file = tmp_path / "key.txt"
    key_file.write_text("replay passphrase\n")
    import hashlib

    key = hashlib.sha256(b"replay passphrase").digest()
    from catapult_twin.cli.replay import sent_frames
    from catapult_twin.log.reader import read

    count = len(sent_frames(read(path)))
    gcs = listener(key)  # checks every signature with the key, drops unsigned frames
    try:
        done = run_replay(path, "--mavlink", f"udpout:127.0.0.1:{gcs.address[1]}", "--rate", "50", "--signing-key", str(key_file))
        got = arrived(gcs, count)
    finally:
        gcs.close()
    assert done.returncode == 0, done.stderr
    assert len(got) == count and all(a.message.get_signed() for a in got), f"{len(got)} of {count} frames arrived signed"
    assert gcs.bad_data == 0 and gcs.signature_rejected == 0 and gcs.mav.signing.badsig_count == 0


@pytest.mark.process
@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--mavlink", "bogus:1"], "--mavlink"),
        (["--mavlink", "udpout:127.0.0.1:9", "--rate", "0"], "--rate"),
        (["--mavlink", "udpout:127.0.0.1:9", "--signing-key", "/nonexistent/key"], "--signing-key"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(recorded, extra, needle):
    path, _captured = recorded
    done = run_replay(path, *extra)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], done.stderr


@pytest.mark.process
def test_a_log_with_an_empty_record_sends_nothing(tmp_path):
    from launch_driver import context, drive

    log = launch_log.create({"log.directory": str(tmp_path)}, context())
    drive(log, max_steps=50)
    log.close()
    (path,) = tmp_path.glob("*.mcap")
    # the record channel exists but holds nothing (no MAVLink link): zero frames, exit 0
    done = run_replay(path, "--mavlink", "udpout:127.0.0.1:9")
    assert done.returncode == 0, done.stderr
    assert "sent 0 MAVLink frames" in done.stderr


@pytest.mark.ros
def test_with_ros_the_topics_and_the_mavlink_stream_play_together(recorded, ros_domain):
    from conftest import ros_environment
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from test_replay import Subscriber

    path, captured = recorded
    gcs = listener()
    sub = Subscriber([("/catapult/state", "std_msgs/msg/String", QoSProfile(depth=100, durability=DurabilityPolicy.VOLATILE))])
    cmd = [sys.executable, "-m", "catapult_twin", "replay", str(path), "--mavlink", f"udpout:127.0.0.1:{gcs.address[1]}", "--ros"]
    cmd += ["--topics", "/catapult/state", "--wait-for-subscribers", "15", "--rate", "4"]
    try:
        done = subprocess.run(cmd, cwd=ROOT, env=ros_environment(ros_domain), capture_output=True, text=True, timeout=60)
        frames = arrived(gcs, len(captured))
        got = sub.wait_for(lambda r: len(r) >= 2, 10, "the two replayed /catapult/state messages")
    finally:
        gcs.close()
        sub.close()
    assert done.returncode == 0, done.stderr
    assert [m.data for _t, m, _ns in got] == ["ARMED", "LAUNCHING"]
    have = [_payload(bytes(a.message.get_msgbuf())) for a in frames]
    assert have[: len(captured)] == [_payload(f) for f in captured]
