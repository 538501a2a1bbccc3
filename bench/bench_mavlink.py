"""Benchmark: separation instant (node clock) -> LAUNCH_SPD packet at a ground station.

Goal (docs/performance.md): < 5 ms median, < 20 ms p99 over 50 launches at time_scale 1.

Arrival = the kernel's receive stamp of the datagram at the ground station's socket
(SO_TIMESTAMPNS; CLOCK_REALTIME like the node clock at time_scale 1), so the figure does
not include the listener process's own scheduling; the time it had parsed the packet is
shown too. The ground station is the test kit's ``GroundStation`` (catapult_twin/client/gcs.py: a
receiver thread that stamps each datagram with the kernel's receive time).

Mode ``observer``: the MAVLink link driven by a real-time stepper loop in this
process, as the node drives it — a 1 ms tick that runs every physics step due on the
wall clock (CLOCK_REALTIME, which is the node clock at time_scale 1), stamps samples at
release + t and calls ``on_separation`` with the separation instant located inside its
step; ``poll()`` every 10 ms. Latency is split into detection (the step holding the
separation runs after that step's end: up to one tick, plus scheduling) and send -> arrival.

Mode ``node``: the real node process (``python -m catapult_twin sim`` at time_scale 1)
with its MAVLink link to the ground-station process; each launch is commanded over
MAVLink (ARM_DISARM 1, NAV_TAKEOFF) and reset over the ROS service. The separation
instant (ns) is the header stamp of ``~/launch_report`` (= separation time on the node
clock, which at time_scale 1 is CLOCK_REALTIME like the GCS's arrival stamps). To keep
50 launches short, ``solver.t_max`` is 1 s (the launch ends 1 s after release instead of
at settling) and the compressor is fast; neither changes the path to separation.

Default: both modes (node mode only where ``catapult_twin.node`` exists).

    .venv/bin/python bench/bench_mavlink.py [--launches 50] [--mode observer|node|both] [--node-arg K:=V]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [ROOT, os.path.join(ROOT, "test")]

from conftest import free_udp_port  # noqa: E402

from catapult_twin.client.gcs import GroundStation  # noqa: E402
from catapult_twin.mavlink import link as mavlink_link  # noqa: E402
from catapult_twin.model import CatapultParams, LaunchStepper  # noqa: E402
from catapult_twin.model.constants import GRAVITY  # noqa: E402
from catapult_twin.plugin_api.events import CommandAnswer  # noqa: E402
from catapult_twin.plugin_api.observers import ObserverContext  # noqa: E402

TICK_S = 0.001  #: the node's physics timer period
POLL_S = 0.01  #: the node's observer poll period


class _Log:
    def info(self, _):
        pass

    warn = error = info


def _pump(link, gcs, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        link.poll(time.time_ns())
        time.sleep(0.005)


def run_observer(launches: int) -> dict[str, np.ndarray]:
    port = free_udp_port()
    gcs = GroundStation(f"udpin:127.0.0.1:{port}", heartbeat=False)
    boot = time.time_ns()
    ctx = ObserverContext("bench", "/", boot, time.time_ns, lambda c, s: CommandAnswer(False, "bench"), _Log())
    link = mavlink_link.create({"mavlink.url": f"udpout:127.0.0.1:{port}"}, ctx)
    params = CatapultParams()
    sep_stamps, send_stamps = {}, {}
    cpu = {"s": 0.0, "calls": 0}  # thread CPU time spent inside the link's hooks
    tcpu = time.thread_time

    def timed(fn, *a):
        t0 = tcpu()
        fn(*a)
        cpu["s"] += tcpu() - t0
        cpu["calls"] += 1

    launch_wall = 0.0  # wall s spent in the launches' stepping loops
    try:
        _pump(link, gcs, 0.3)
        for n in range(launches):
            stepper = LaunchStepper(params)
            link.on_state("LAUNCHING", "ARMED", "release", time.time_ns())
            release = time.time_ns()
            link.on_release(release)
            steps, peak, next_poll = 0, 0.0, release
            loop_start = time.monotonic()
            while stepper.separation is None or stepper.t < stepper.separation.t + 0.05:
                now = time.time_ns()
                due = int((now - release) * 1e-9 / stepper.dt) - steps
                for _ in range(due):  # catch up every step due, as the node's StepSchedule
                    sample = stepper.step()
                    steps += 1
                    stamp = release + round(sample.t * 1e9)
                    if sample.attached:
                        peak = max(peak, sample.d.a)
                    timed(link.on_sample, sample, stamp)
                    if stepper.separation is not None and n not in sep_stamps:
                        sep = stepper.separation
                        sep_stamps[n] = release + round(sep.t * 1e9)
                        send_stamps[n] = time.time_ns()
                        link.on_separation(sep, peak / GRAVITY, sep_stamps[n])
                if now >= next_poll:
                    timed(link.poll, now)
                    next_poll = now + int(POLL_S * 1e9)
                # sleep to the next 1 ms tick
                time.sleep(max(0.0, TICK_S - (time.time_ns() - now) * 1e-9))
            link.on_state("SAFE", "BRAKING", "bench", time.time_ns())
            launch_wall += time.monotonic() - loop_start
            _pump(link, gcs, 0.05)
        _pump(link, gcs, 0.3)
    finally:
        link.close()
        gcs.close()
    arrivals, parsed = {}, {}
    by_boot = {(s - boot) // 1_000_000: n for n, s in sep_stamps.items()}
    for a in gcs.arrivals("NAMED_VALUE_FLOAT"):
        n = by_boot.get(a.message.time_boot_ms)
        if n is not None and n not in arrivals:
            arrivals[n], parsed[n] = a.kernel_ns, a.wall_ns
    got = sorted(arrivals)
    if len(got) != launches:
        print(f"warning: {launches - len(got)} LAUNCH_SPD packets missing", file=sys.stderr)
    return {
        "total": np.array([(arrivals[n] - sep_stamps[n]) * 1e-6 for n in got]),
        "detection": np.array([(send_stamps[n] - sep_stamps[n]) * 1e-6 for n in got]),
        "transport": np.array([(arrivals[n] - send_stamps[n]) * 1e-6 for n in got]),
        "parsed": np.array([(parsed[n] - sep_stamps[n]) * 1e-6 for n in got]),
        "link_cpu": f"{100.0 * cpu['s'] / launch_wall:.2f} % of one core during the launches "
        f"({cpu['calls']} on_sample/poll calls, {1e6 * cpu['s'] / max(1, cpu['calls']):.1f} us each)",
    }


def run_node(launches: int, root: str, extra_args: list[str]) -> dict[str, np.ndarray]:
    import signal
    import subprocess
    import tempfile

    from conftest import ros_environment

    domain = int(os.environ.get("CATAPULT_TEST_DOMAIN", "42")) + 9
    env = ros_environment(domain)
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", "AMENT_PREFIX_PATH")})
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from pymavlink.dialects.v20 import common as mav2
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_srvs.srv import Trigger

    port = free_udp_port()
    gcs = GroundStation(f"udpin:127.0.0.1:{port}")
    logs = tempfile.TemporaryDirectory(prefix="bench_mavlink_logs_")  # the MCAP launch logs go here, not to ~/.ros
    argv = [sys.executable, "-m", "catapult_twin", "sim", "--ros-args", "-p", f"mavlink.url:=udpout:127.0.0.1:{port}",
            "-p", "compressor.free_air_flow:=10.0", "-p", "solver.t_max:=1.0", "-p", "time_scale:=1.0",
            "-p", f"log.directory:={logs.name}", *extra_args]
    proc = subprocess.Popen(argv, cwd=root, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node("bench_mavlink")
    reports: list[int] = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(
        DiagnosticArray, "/catapult/launch_report",
        lambda m: reports.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec), qos,
    )
    reset = node.create_client(Trigger, "/catapult/reset")
    loop_status: dict[str, str] = {}

    def on_diag(msg):
        for st in msg.status:
            if st.name.endswith(": loop"):
                loop_status.clear()
                loop_status.update({kv.key: kv.value for kv in st.values})

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)

    def wait(until, what, timeout=30.0):
        deadline = time.monotonic() + timeout
        while not until():
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError(f"node bench: no {what} (node exit status {proc.poll()})")
            time.sleep(0.01)  # the kit's receiver thread takes the datagrams; the bench must not steal the node's CPU
            rclpy.spin_once(node, timeout_sec=0.0)

    sep_ns, arrive_ns, parsed_ns = [], [], []
    try:
        wait(lambda: gcs.heartbeats(), "heartbeat", 60.0)
        wait(lambda: reset.service_is_ready(), "reset service", 60.0)
        for _ in range(launches):
            n_nvf, n_rep, n_ack = len(gcs.messages("NAMED_VALUE_FLOAT")), len(reports), len(gcs.messages("COMMAND_ACK"))
            gcs.send_command(mav2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0], target=(1, 1))
            wait(lambda n=n_ack: len(gcs.messages("COMMAND_ACK")) > n, "ARM ack")
            hb = len(gcs.heartbeats())
            wait(lambda h=hb: any(m.custom_mode == 2 for m in gcs.heartbeats()[h - 1:]), "ARMED")
            gcs.send_command(mav2.MAV_CMD_NAV_TAKEOFF, target=(1, 1))
            wait(lambda n=n_nvf: len(gcs.messages("NAMED_VALUE_FLOAT")) > n, "LAUNCH_SPD")
            wait(lambda n=n_rep: len(reports) > n, "launch report")
            last = gcs.arrivals("NAMED_VALUE_FLOAT")[-1]
            arrive_ns.append(last.kernel_ns)
            parsed_ns.append(last.wall_ns)
            sep_ns.append(reports[-1])
            future = reset.call_async(Trigger.Request())
            wait(lambda f=future: f.done(), "reset")
        n_diag = dict(loop_status)
        wait(lambda: loop_status and loop_status != n_diag, "a last /diagnostics", 5.0)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        gcs.close()
        logs.cleanup()
    sep = np.array(sep_ns)
    return {
        "total": (np.array(arrive_ns) - sep) * 1e-6,
        "detection": np.array([]),
        "transport": np.array([]),
        "parsed": (np.array(parsed_ns) - sep) * 1e-6,
        "node_loop": {k: v for k, v in loop_status.items() if k.startswith("lateness") or k in ("overruns", "lost_steps")},
    }


def table(results: dict[str, np.ndarray], title: str) -> str:
    lines = [title, f"{'latency (ms)':<42} {'n':>4} {'median':>8} {'p99':>8} {'max':>8}"]
    names = {
        "total": "separation -> LAUNCH_SPD at GCS socket",
        "detection": "  separation -> on_separation (step)",
        "transport": "  on_separation -> at GCS socket",
        "parsed": "separation -> parsed by the ground station",
    }
    for key, label in names.items():
        a = results.get(key, np.array([]))
        if a.size:
            lines.append(f"{label:<42} {a.size:>4} {np.median(a):>8.3f} {np.percentile(a, 99):>8.3f} {a.max():>8.3f}")
    if results.get("link_cpu"):
        lines.append(f"link CPU (on_sample at 1 kHz + poll at 100 Hz, thread time): {results['link_cpu']}")
    if results.get("node_loop"):
        lines.append("node's own physics-step lateness over the run (/diagnostics loop): "
                     + ", ".join(f"{k} {v}" for k, v in results["node_loop"].items()))
    lines.append("goal: median < 5 ms, p99 < 20 ms (first row). 'At GCS socket' = kernel receive stamp (SO_TIMESTAMPNS)")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--launches", type=int, default=50)
    ap.add_argument("--mode", choices=("observer", "node", "both"), default="both")
    ap.add_argument("--root", default=ROOT, help="package tree the node process runs from (default: this worktree)")
    ap.add_argument("--node-arg", action="append", default=[], help="extra node parameter, e.g. --node-arg log.enabled:=false")
    args = ap.parse_args(argv)
    if args.mode in ("observer", "both"):
        res = run_observer(args.launches)
        print(table(res, f"MAVLink takeoff-event latency, link driven by a real-time 1 kHz stepper loop (no node), {args.launches} launches, time_scale 1"))
    if args.mode in ("node", "both"):
        try:
            import catapult_twin.node  # noqa: F401
        except ImportError:
            print("node mode skipped: catapult_twin.node is not on this branch")
            return 0
        extra = [x for a in args.node_arg for x in ("-p", a)]
        res = run_node(args.launches, args.root, extra)
        note = f" ({', '.join(args.node_arg)})" if args.node_arg else ""
        print(table(res, f"MAVLink takeoff-event latency, real node process over UDP loopback{note}, {args.launches} launches, time_scale 1"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
