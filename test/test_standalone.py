"""The MAVLink-only twin (``catapult-twin sim --no-ros``) as a ground-station team runs it.

A child process with rclpy made unimportable (``sys.modules['rclpy'] = None``: any import of it
fails), configured with the node's own params file; the kit's ground station (pymavlink) on 127.0.0.1
arms and launches it. LAUNCH_SPD must be, as float32, the launch speed of the fixed-step
stepper the node runs (``LaunchStepper`` at ``physics_dt``, computed here in-process), the
launch log's ``~/launch_speed`` that speed to 1e-9, and the log must open in ``report``.
Bad keys: one line, exit 2; SIGINT and SIGTERM: exit 0.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import free_udp_port
from pymavlink.dialects.v20 import common as mav2
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64

from catapult_twin.client.gcs import GroundStation
from catapult_twin.log.reader import read
from catapult_twin.model import LaunchStepper, config

pytestmark = [pytest.mark.slow, pytest.mark.process, pytest.mark.timeout(120)]

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "config" / "catapult.params.yaml"
#: rclpy made unimportable before the command line runs (an ``import rclpy`` raises ImportError).
NO_RCLPY = "import sys; sys.modules['rclpy'] = None; from catapult_twin.cli.app import main; sys.exit(main(sys.argv[1:]))"


def _start(*args: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen(
        [sys.executable, "-c", NO_RCLPY, "sim", "--no-ros", *args],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
    )


def _wait(gcs: GroundStation, proc: subprocess.Popen, until, what: str, timeout: float = 30.0) -> None:
    """Until ``until()`` (the ground station receives on its own thread), failing at once if the twin exits."""
    deadline = time.monotonic() + timeout
    while not until():
        if proc.poll() is not None:
            raise AssertionError(f"the twin exited ({proc.returncode}) while waiting for {what}: {proc.stderr.read()[-2000:]}")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}; last messages {[a.type for a in gcs.arrivals()][-8:]}")
        time.sleep(0.01)


def _stop(proc: subprocess.Popen, sig: int = signal.SIGINT) -> tuple[int, str]:
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        raise AssertionError(f"the twin did not stop within 20 s of signal {sig}: {err[-2000:]}") from None
    return proc.returncode, err


def test_a_ground_station_launches_the_no_ros_twin(tmp_path):
    port = free_udp_port()
    logs = tmp_path / "launches"
    gcs = GroundStation(f"udpin:127.0.0.1:{port}")  # the kit's
    proc = None
    try:
        proc = _start(
            "--params-file", str(PARAMS),
            "-p", f"mavlink.url:=udpout:127.0.0.1:{port}",
            "-p", "charge.instant:=true",
            "-p", "time_scale:=4.0",
            "-p", f"log.directory:={logs}",
        )
        _wait(gcs, proc, lambda: gcs.messages("HEARTBEAT"), "the first HEARTBEAT")
        gcs.send_command(mav2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0], target=(1, 1))
        _wait(gcs, proc, lambda: gcs.messages("COMMAND_ACK"), "ARM ack")
        assert gcs.messages("COMMAND_ACK")[-1].result == mav2.MAV_RESULT_ACCEPTED, gcs.messages("STATUSTEXT")
        _wait(gcs, proc, lambda: any(r.custom_mode == 2 for r in gcs.messages("HEARTBEAT")), "an ARMED heartbeat")
        gcs.send_command(mav2.MAV_CMD_NAV_TAKEOFF, target=(1, 1))
        _wait(gcs, proc, lambda: len(gcs.messages("COMMAND_ACK")) >= 2, "TAKEOFF ack")
        assert gcs.messages("COMMAND_ACK")[-1].result == mav2.MAV_RESULT_ACCEPTED
        _wait(gcs, proc, lambda: gcs.messages("NAMED_VALUE_FLOAT"), "LAUNCH_SPD")
        _wait(gcs, proc, lambda: any(r.custom_mode == 5 for r in gcs.messages("HEARTBEAT")), "a LAUNCHED heartbeat", timeout=60.0)
        _wait(gcs, proc, lambda: list(logs.glob("*.mcap")), "the launch file closed")
        status, err = _stop(proc)
        proc = None
    finally:
        gcs.close()
        if proc is not None:
            proc.kill()
            proc.communicate()
    assert status == 0, err[-2000:]
    assert "Traceback" not in err, err[-3000:]

    # the node's physics for the same parameters (paper_50kg.yaml holds catapult.params.yaml's
    # values: test_params_file.py), the fixed-step stepper at physics_dt (1 ms)
    stepper = LaunchStepper(config.load(REPO / "config" / "paper_50kg.yaml"), 0.001)
    while stepper.separation is None and stepper.t < 10.0:
        stepper.step()
    expected = stepper.separation.v
    launch_spd = gcs.messages("NAMED_VALUE_FLOAT")[0]
    assert launch_spd.name == "LAUNCH_SPD"
    assert np.float32(launch_spd.value) == np.float32(expected)

    (path,) = logs.glob("*.mcap")
    log = read(path)
    cid = log.by_topic()["/catapult/launch_speed"].id
    logged = [deserialize_message(data, Float64).data for _, _, c, data in log.messages if c == cid]
    assert len(logged) == 1
    assert abs(logged[0] - expected) <= 1e-9 * expected
    assert {"/catapult/state", "/catapult/joint_states", "/catapult/launch_report", "/catapult/mavlink"} <= set(log.by_topic())
    report = subprocess.run(
        [sys.executable, "-m", "catapult_twin", "report", str(path), "--out", str(tmp_path / "report")],
        capture_output=True, text=True, timeout=60, cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert report.returncode == 0, report.stderr
    # its MAVLink stream replays to a ground station as a node's does (replay --mavlink, ROS-free)
    from catapult_twin.log import mavlink_channel

    mavlink = log.by_topic()["/catapult/mavlink"].id
    sent = [d for _, _, c, d in log.messages if c == mavlink and mavlink_channel.decode(d)[2] == mavlink_channel.SENT]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.5)
        replay = subprocess.Popen(
            [sys.executable, "-c", NO_RCLPY, "replay", str(path), "--mavlink", f"udpout:127.0.0.1:{sock.getsockname()[1]}", "--rate", "50"],
            env={**os.environ, "PYTHONPATH": str(REPO)}, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        got = []
        deadline = time.monotonic() + 60
        while len(got) < len(sent) and time.monotonic() < deadline:
            try:
                got.append(sock.recv(65536))
            except TimeoutError:
                if replay.poll() is not None and replay.returncode != 0:
                    break
        _, replay_err = replay.communicate(timeout=60)
    assert replay.returncode == 0, replay_err
    assert len(got) == len(sent) > 0, f"{len(got)} of {len(sent)} recorded frames arrived"
    (summary,) = (tmp_path / "report").glob("*.md")
    row = next(line for line in summary.read_text().splitlines() if line.startswith("| launch_speed |"))
    assert abs(float(row.split("|")[2]) - expected) < 1e-4, row  # the report shows 4 decimals
    assert list((tmp_path / "report").glob("*.png")), "no figure"


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (["-p", "uav.mas:=3.0"], "sim: error: uav.mas = 3.0: unknown key; did you mean uav.mass?"),
        (["-p", "uav.mass:=-1.0"], "sim: error: uav.mass = -1.0: out of range, allowed (0, 10000] kg"),
        (["-p", "use_sim_time:=true"], "sim: error: use_sim_time = True: needs ROS (/clock)"),
        (["--params-file", "/nonexistent.yaml"], "sim: error: --params-file = '/nonexistent.yaml': cannot be read"),
    ],
    ids=["unknown", "range", "sim_time", "no_file"],
)
def test_bad_configuration_is_one_line_and_exit_2(args, line):
    proc = _start(*args)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(line), err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_it_cleanly(sig, tmp_path):
    proc = _start("-p", "mavlink.enabled:=false", "-p", f"log.directory:={tmp_path}")
    deadline = time.monotonic() + 30
    line = ""
    while "ready (no ROS)" not in line:
        assert time.monotonic() < deadline and proc.poll() is None, f"no ready line: {line}"
        line = proc.stderr.readline()
    status, err = _stop(proc, sig)
    assert status == 0, err
    assert "Traceback" not in err
