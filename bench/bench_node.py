"""Benchmark of the real-time node (issue 3 "Benchmark"): prints a table, asserts nothing.

- physics-step lateness p50/p99/max and overruns/lost steps at 1 kHz (the node's own
  /diagnostics "loop" status over a whole 50 kg launch: ~7 200 steps);
- latency from the ``release`` response (and request) to the first moving ``joint_states``
  sample, over several launches (250 kg preset: short braking);
- CPU of the node (psutil on its PID) during a 50 kg launch at 200 Hz publishing, and idle;
- the largest ``time_scale`` that runs a whole launch with no overrun and no lost step.

Goals from the issue: p99 < 2 ms with zero lost steps, release -> motion < 5 ms median,
< 15 % of one core, time_scale >= 20.

    .venv/bin/python bench/bench_node.py [--domain 11] [--trials 5] [--scales 10,20,40,60,80,100]

DDS stays on this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, private domain).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "test"), str(REPO)]

import psutil  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from node_process import NodeProcess, RosClient  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402

FAST_FLOW = "compressor.free_air_flow:=5.0"  # charge in well under a second (not what is measured)
HEAVY = [  # the paper's 250 kg case (config/paper_250kg.yaml): settles 1.3 s after separation
    "-p", "uav.mass:=250.0", "-p", "uav.wing_area:=19.0", "-p", "receiver.charge_pressure_gauge:=2920000.0",
]


def loop_status(ros: RosClient, after: float, timeout: float = 5.0) -> dict[str, str]:
    """Values of the node's "<node>: loop" status from a /diagnostics received after ``after`` (monotonic)."""
    diags = ros.messages["/diagnostics"]

    def find():
        for t, m in reversed(diags):
            if t < after:
                return None
            for s in m.status:
                if s.name.endswith(": loop"):
                    return {kv.key: kv.value for kv in s.values}
        return None

    return ros.wait_for(find, timeout, "a /diagnostics loop status after the launch")


def connect(ros: RosClient) -> None:
    ros.subscribe_latched("/catapult/state", String)
    ros.subscribe("/diagnostics", DiagnosticArray)
    ros.subscribe("/catapult/joint_states", JointState)
    ros.wait_for_service("/catapult/arm", 30.0)
    ros.wait_for_state("/catapult/state", "SAFE", 30.0)


def arm(ros: RosClient) -> None:
    r = ros.trigger("/catapult/arm")
    assert r.success, r.message
    ros.wait_for_state("/catapult/state", "ARMED", 30.0)


def bench_realtime(domain: int) -> dict[str, float]:
    """One 50 kg launch at time_scale 1, 200 Hz publishing: lateness, overruns, CPU."""
    with NodeProcess(domain, ["-p", FAST_FLOW]) as twin, RosClient(domain) as ros:
        connect(ros)
        proc = psutil.Process(twin.pid)
        proc.cpu_percent()
        ros.spin_for(3.0)
        idle = proc.cpu_percent()
        arm(ros)
        proc.cpu_percent()
        t0 = time.monotonic()
        assert ros.trigger("/catapult/release").success
        ros.wait_for_state("/catapult/state", "LAUNCHED", 60.0)
        cpu = proc.cpu_percent()
        wall = time.monotonic() - t0
        loop = loop_status(ros, after=time.monotonic(), timeout=3.0)
    return {
        "idle_cpu": idle,
        "launch_cpu": cpu,
        "launch_wall": wall,
        "steps": float(loop["steps"]),
        "p50": float(loop["lateness_p50_ms"]),
        "p99": float(loop["lateness_p99_ms"]),
        "max": float(loop["lateness_max_ms"]),
        "overruns": float(loop["overruns"]),
        "lost": float(loop["lost_steps"]),
    }


def bench_release_latency(domain: int, trials: int) -> tuple[list[float], list[float]]:
    """release request / response -> first moving joint_states received, ms, per launch."""
    from_request, from_response = [], []
    with NodeProcess(domain, ["-p", FAST_FLOW, *HEAVY]), RosClient(domain) as ros:
        connect(ros)
        js = ros.messages["/catapult/joint_states"]
        for _ in range(trials):
            arm(ros)
            ros.spin_for(0.2)
            n0 = len(js)
            t_req = time.monotonic()
            r = ros.trigger("/catapult/release")
            t_resp = time.monotonic()
            assert r.success, r.message
            first = ros.wait_for(
                lambda n0=n0: next((t for t, m in js[n0:] if m.velocity[0] > 0.0), None), 5.0, "the first moving joint_states"
            )
            from_request.append((first - t_req) * 1e3)
            from_response.append((first - t_resp) * 1e3)
            ros.wait_for_state("/catapult/state", "LAUNCHED", 30.0)
            assert ros.trigger("/catapult/reset").success
            ros.wait_for_state("/catapult/state", "SAFE", 10.0)
    return from_request, from_response


def bench_time_scale(domain: int, scales: list[float]) -> list[tuple[float, dict[str, str], float]]:
    """A whole 50 kg launch at each time_scale: the loop status after it, and the wall time."""
    rows = []
    for scale in scales:
        with NodeProcess(domain, ["-p", FAST_FLOW, "-p", f"time_scale:={scale}"]), RosClient(domain) as ros:
            connect(ros)
            arm(ros)
            t0 = time.monotonic()
            assert ros.trigger("/catapult/release").success
            ros.wait_for_state("/catapult/state", "LAUNCHED", 120.0)
            wall = time.monotonic() - t0
            rows.append((scale, loop_status(ros, after=time.monotonic(), timeout=3.0), wall))
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", type=int, default=int(os.environ.get("CATAPULT_TEST_DOMAIN", "42")))
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--scales", default="10,20,40,60,80,100")
    args = parser.parse_args()
    scales = [float(s) for s in args.scales.split(",")]

    rt = bench_realtime(args.domain)
    req, resp = bench_release_latency(args.domain, args.trials)
    ts = bench_time_scale(args.domain, scales)
    held = [s for s, loop, _ in ts if loop["overruns"] == "0" and loop["lost_steps"] == "0"]
    largest = max(held) if held else float("nan")

    print(f"bench_node: {os.cpu_count()} CPUs, physics_dt 1 ms, publish_rate 200 Hz, domain {args.domain}")
    print()
    print("| figure | value | goal |")
    print("|---|---|---|")
    print(f"| physics steps in the 50 kg launch | {rt['steps']:.0f} | |")
    print(f"| step lateness p50 (1 kHz) | {rt['p50']:.3f} ms | |")
    print(f"| step lateness p99 (1 kHz) | {rt['p99']:.3f} ms | < 2 ms |")
    print(f"| step lateness max (1 kHz) | {rt['max']:.3f} ms | |")
    print(f"| overruns / lost steps (1 kHz) | {rt['overruns']:.0f} / {rt['lost']:.0f} | 0 lost |")
    print(f"| release response -> first motion, median (min..max, n={len(resp)}) | {statistics.median(resp):.2f} ms ({min(resp):.2f}..{max(resp):.2f}) | < 5 ms |")
    print(f"| release request -> first motion, median | {statistics.median(req):.2f} ms | |")
    print(f"| node CPU during a launch (200 Hz publishing, {rt['launch_wall']:.1f} s) | {rt['launch_cpu']:.1f} % of one core | < 15 % |")
    print(f"| node CPU idle (SAFE, 200 Hz publishing) | {rt['idle_cpu']:.1f} % of one core | |")
    print(f"| largest time_scale with no overrun or lost step (tried {args.scales}) | {largest:g} | >= 20 |")
    print()
    print("| time_scale | launch wall s | overruns | lost steps | lateness p99 ms (wall) |")
    print("|---|---|---|---|---|")
    for scale, loop, wall in ts:
        print(f"| {scale:g} | {wall:.2f} | {loop['overruns']} | {loop['lost_steps']} | {float(loop['lateness_p99_ms']):.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
