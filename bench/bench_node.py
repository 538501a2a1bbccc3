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

import tempfile  # noqa: E402

import psutil  # noqa: E402
from conftest import free_udp_port  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from node_process import NodeProcess, RosClient  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402

QUIET = ["-p", "log.enabled:=false", "-p", "mavlink.enabled:=false"]  # the node without its plug-ins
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


def bench_realtime(domain: int, extra: list[str]) -> dict[str, float]:
    """One 50 kg launch at time_scale 1, 200 Hz publishing: lateness, overruns, CPU."""
    with NodeProcess(domain, ["-p", FAST_FLOW, *extra]) as twin, RosClient(domain) as ros:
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
    with NodeProcess(domain, ["-p", FAST_FLOW, *HEAVY, *QUIET]), RosClient(domain) as ros:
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


def bench_time_scale(domain: int, scales: list[float], extra: list[str]) -> list[tuple[float, dict[str, str], float]]:
    """A whole 50 kg launch at each time_scale: the loop status after it, and the wall time."""
    rows = []
    for scale in scales:
        with NodeProcess(domain, ["-p", FAST_FLOW, "-p", f"time_scale:={scale}", *extra]), RosClient(domain) as ros:
            connect(ros)
            arm(ros)
            t0 = time.monotonic()
            assert ros.trigger("/catapult/release").success
            ros.wait_for_state("/catapult/state", "LAUNCHED", 120.0)
            wall = time.monotonic() - t0
            rows.append((scale, loop_status(ros, after=time.monotonic(), timeout=3.0), wall))
    return rows


def host_baseline(seconds: float = 3.0) -> tuple[float, float, float]:
    """Overshoot of a bare 1 ms Event.wait loop in this process, ms (p50, p99, max): what the
    host does to any sleeper; compare the node's lateness with it."""
    import threading

    import numpy as np

    event, over = threading.Event(), []
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        t = time.perf_counter()
        event.wait(0.001)
        over.append((time.perf_counter() - t - 0.001) * 1e3)
    p50, p99 = np.percentile(over, [50.0, 99.0])
    return float(p50), float(p99), float(max(over))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", type=int, default=int(os.environ.get("CATAPULT_TEST_DOMAIN", "42")))
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--scales", default="10,20,40,60,80,100")
    parser.add_argument("--rt-priority", type=int, default=0, help="add a column with realtime_priority at this value")
    args = parser.parse_args()
    scales = [float(s) for s in args.scales.split(",")]
    logs = tempfile.TemporaryDirectory(prefix="bench_node_logs_")
    variants = [
        ("node alone (plug-ins off)", QUIET),
        ("MAVLink + MCAP log on", ["-p", f"log.directory:={logs.name}", "-p", f"mavlink.url:=udpout:127.0.0.1:{free_udp_port()}"]),
    ]
    if args.rt_priority > 0:
        variants.append((f"alone, SCHED_FIFO {args.rt_priority}", [*QUIET, "-p", f"realtime_priority:={args.rt_priority}"]))

    cols = {}
    for name, extra in variants:
        rt = bench_realtime(args.domain, extra)
        ts = bench_time_scale(args.domain, scales, extra)
        held = [s for s, loop, _ in ts if loop["overruns"] == "0" and loop["lost_steps"] == "0"]
        cols[name] = (rt, ts, max(held) if held else float("nan"))
    req, resp = bench_release_latency(args.domain, args.trials)
    base = host_baseline()

    names = list(cols)
    print(f"bench_node: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}, physics_dt 1 ms, publish_rate 200 Hz, domain {args.domain}")
    print()
    print("| figure | " + " | ".join(names) + " | goal |")
    print("|---|" + "---|" * len(names) + "---|")

    def row(label, fmt, goal=""):
        print(f"| {label} | " + " | ".join(fmt(cols[n]) for n in names) + f" | {goal} |")

    row("physics steps in the 50 kg launch", lambda c: f"{c[0]['steps']:.0f}")
    row("step lateness p50 (1 kHz)", lambda c: f"{c[0]['p50']:.3f} ms")
    row("step lateness p99 (1 kHz)", lambda c: f"{c[0]['p99']:.3f} ms", "< 2 ms")
    row("step lateness max (1 kHz)", lambda c: f"{c[0]['max']:.3f} ms")
    row("overruns / lost steps (1 kHz)", lambda c: f"{c[0]['overruns']:.0f} / {c[0]['lost']:.0f}", "0 lost")
    row("node CPU during a launch (200 Hz publishing)", lambda c: f"{c[0]['launch_cpu']:.1f} % of one core", "< 15 %")
    row("node CPU idle (SAFE, 200 Hz publishing)", lambda c: f"{c[0]['idle_cpu']:.1f} %")
    row(f"largest time_scale, no overrun/lost step (of {args.scales})", lambda c: f"{c[2]:g}", ">= 20")
    blank = " |" * (len(names) - 1)
    print(f"| release response -> first motion, median (min..max, n={len(resp)}) | {statistics.median(resp):.2f} ms ({min(resp):.2f}..{max(resp):.2f}) |{blank} < 5 ms |")
    print(f"| release request -> first motion, median | {statistics.median(req):.2f} ms |{blank} |")
    print(f"| host baseline: bare 1 ms sleep overshoot p50 / p99 / max | {base[0]:.3f} / {base[1]:.3f} / {base[2]:.2f} ms |{blank} |")
    print()
    print("| time_scale | " + " | ".join(f"{n}: wall s / overruns / lost / p99 ms" for n in names) + " |")
    print("|---|" + "---|" * len(names))
    for i, scale in enumerate(scales):
        cells = []
        for n in names:
            _, loop, wall = cols[n][1][i]
            cells.append(f"{wall:.2f} / {loop['overruns']} / {loop['lost_steps']} / {float(loop['lateness_p99_ms']):.2f}")
        print(f"| {scale:g} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
