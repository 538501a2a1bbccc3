"""Benchmark: the MAVLink-only twin (``sim --no-ros``) beside the ROS node, one run; asserts nothing.

Each trial starts a fresh twin of each kind with MAVLink and the MCAP log on (the 50 kg preset,
``charge.instant``, 1x), and a pymavlink ground station on 127.0.0.1 commands one launch: ARM,
wait for ARMED, TAKEOFF (the release), wait for LAUNCHED. Printed per kind: the process's CPU
(psutil: user + system over wall) from the release until LAUNCHED (about 7 s of the launch and
the trolley's braking), and idle (2 s at rest before the arm); LAUNCH_SPD as received (float32)
with its difference to the node's. The two kinds alternate, so the host's load falls on both.
The node runs on a private ROS domain, DDS on this host only.

    .venv/bin/python bench/bench_standalone.py [--trials 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO)]

import psutil  # noqa: E402
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mav2  # noqa: E402

from catapult_twin.client.domains import claim_domain, free_udp_port, release_domain, ros_environment  # noqa: E402

PARAMS = REPO / "config" / "catapult.params.yaml"
DEADLINE = 60.0  # s for any one wait: a deadline, not a timing


def _wait(gcs, until, what: str) -> None:
    end = time.monotonic() + DEADLINE
    while not until():
        if time.monotonic() > end:
            raise SystemExit(f"bench_standalone: no {what} within {DEADLINE:g} s")
        gcs.state["msg"] = gcs.conn.recv_match(blocking=True, timeout=0.05)
        msg = gcs.state["msg"]
        if msg is None:
            continue
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            gcs.state["mode"] = msg.custom_mode
        elif kind == "NAMED_VALUE_FLOAT" and msg.name == "LAUNCH_SPD":
            gcs.state["speed"] = msg.value
        elif kind == "COMMAND_ACK":
            gcs.state["acks"].append(msg.result)


class _Gcs:
    def __init__(self, port: int):
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, dialect="common")
        self.state = {"mode": None, "speed": None, "acks": [], "msg": None}

    def command(self, cmd: int, p1: float = 0.0) -> None:
        self.conn.mav.command_long_send(1, 1, cmd, 0, p1, 0, 0, 0, 0, 0, 0)


def one_launch(kind: str, logs: Path) -> dict[str, float]:
    port = free_udp_port()
    gcs = _Gcs(port)
    args = ["--params-file", str(PARAMS), "-p", f"mavlink.url:=udpout:127.0.0.1:{port}", "-p", "charge.instant:=true", "-p", f"log.directory:={logs}"]
    domain = None
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    if kind == "node":
        domain = claim_domain()
        env.update(ros_environment(domain))
        env["AMENT_PREFIX_PATH"] = sys.prefix
        argv = [sys.executable, "-m", "catapult_twin", "sim", "--ros-args", *args]
    else:
        argv = [sys.executable, "-m", "catapult_twin", "sim", "--no-ros", *args]
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO)
    try:
        ps = psutil.Process(proc.pid)
        _wait(gcs, lambda: gcs.state["mode"] == 0, "SAFE heartbeat")
        time.sleep(1.0)  # let the start settle before the idle window
        c0, t0 = sum(ps.cpu_times()[:2]), time.monotonic()
        end = t0 + 2.0
        _wait(gcs, lambda: time.monotonic() >= end, "the idle window")
        idle = (sum(ps.cpu_times()[:2]) - c0) / (time.monotonic() - t0)
        gcs.command(mav2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        _wait(gcs, lambda: gcs.state["mode"] == 2, "ARMED")
        c0, t0 = sum(ps.cpu_times()[:2]), time.monotonic()
        gcs.command(mav2.MAV_CMD_NAV_TAKEOFF)
        _wait(gcs, lambda: gcs.state["mode"] == 5, "LAUNCHED")
        launch = (sum(ps.cpu_times()[:2]) - c0) / (time.monotonic() - t0)
        return {"launch_cpu": 100.0 * launch, "idle_cpu": 100.0 * idle, "speed": gcs.state["speed"]}
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
        gcs.conn.close()
        if domain is not None:
            release_domain(domain)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=3)
    args = ap.parse_args()
    runs: dict[str, list[dict[str, float]]] = {"node": [], "no-ros": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.trials):
            for kind in runs:
                runs[kind].append(one_launch(kind, Path(tmp) / f"{kind}{i}"))
    load = os.getloadavg()[0]
    print(f"50 kg launch at 1x, MAVLink + MCAP on, {args.trials} launches per kind, load average {load:.1f}, {os.cpu_count()} CPUs")
    print(f"{'':34} {'ROS node':>22} {'sim --no-ros':>22}")

    def cell(kind: str, key: str) -> str:
        vals = [r[key] for r in runs[kind]]
        return f"{statistics.median(vals):.1f} ({min(vals):.1f}..{max(vals):.1f})"

    print(f"{'CPU release -> LAUNCHED, %':34} {cell('node', 'launch_cpu'):>22} {cell('no-ros', 'launch_cpu'):>22}")
    print(f"{'CPU at rest (2 s), %':34} {cell('node', 'idle_cpu'):>22} {cell('no-ros', 'idle_cpu'):>22}")
    speeds = {k: {r["speed"] for r in v} for k, v in runs.items()}
    print(f"LAUNCH_SPD (float32): node {sorted(speeds['node'])}, no-ros {sorted(speeds['no-ros'])}: "
          f"{'equal' if speeds['node'] == speeds['no-ros'] else 'DIFFERENT'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
