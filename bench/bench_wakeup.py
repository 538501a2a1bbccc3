"""What a wake-up from sleep costs on this host, and how often the host freezes (docs/performance.md,
"What a wake-up costs"). Prints each figure beside its baseline from the same run;
asserts nothing.

- one physics step (``LaunchStepper.step``: the 50 kg preset, 1 ms, steps from release on
  through braking, restarted when settled) right after a 2 ms sleep, against the same steps
  in a tight loop; and after the same sleep with the node's PM QoS request held
  (``cpu_latency_limit_us`` 0, ``/dev/cpu_dma_latency``; needs write access);
- one middleware publish (a ``sensor_msgs/JointState`` as CDR bytes, as the node sends it, with
  one subscriber matched in another process, private domain, localhost only) right after a
  2 ms sleep, against back-to-back publishes; and with the request held;
- a busy loop reading the monotonic clock for ``--busy`` seconds: the gaps over 2 ms (the
  host froze this vCPU or gave it away), their count, total and longest.

Each timing is the median of ``--n`` samples, the modes interleaved in blocks of 50 so a change
of load hits all of them alike.

    .venv/bin/python bench/bench_wakeup.py [--n 2000] [--busy 10] [--domain 42]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "test"), str(REPO)]

from conftest import claim_domain, release_domain, ros_environment  # noqa: E402

from catapult_twin.model import LaunchStepper, config  # noqa: E402
from catapult_twin.twin.cpu_latency import DEVICE, CpuLatencyRequest  # noqa: E402

SLEEP = 0.002  # s: the node's default loop_period
BLOCK = 50  # samples per mode before switching to the next
GAP = 0.002  # s: a busy-loop gap longer than this is a stall
TOPIC = "/bench_wakeup/joint_states"
SUBSCRIBER = f"""
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node("bench_wakeup_sub")
node.create_subscription(JointState, "{TOPIC}", lambda m: None, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
try:
    rclpy.spin(node)
except BaseException:  # SIGTERM from the bench: rclpy shuts down under spin
    pass
"""


def interleaved(modes: dict, n: int, request: CpuLatencyRequest) -> dict[str, float]:
    """Median µs of ``n`` samples of each mode's ``sample()`` (one timing each), in blocks of
    BLOCK; a mode named "...+request" runs its blocks with the request held (as the node holds
    it through a launch)."""
    out: dict[str, list[float]] = {name: [] for name in modes}
    while min(len(v) for v in out.values()) < n:
        for name, sample in modes.items():
            if name.endswith("+request"):
                request.hold()
            out[name] += [sample() for _ in range(BLOCK)]
            request.drop()
    return {name: statistics.median(v[:n]) for name, v in out.items()}


class Steps:
    """A 50 kg launch stepped for ever (a new one once settled): the time of one step, µs."""

    def __init__(self):
        self.params = config.load()
        self.stepper = LaunchStepper(self.params)

    def one(self) -> float:
        if self.stepper.settled:
            self.stepper = LaunchStepper(self.params)
        t = time.perf_counter_ns()
        self.stepper.step()
        return (time.perf_counter_ns() - t) * 1e-3


def after_sleep(fn):
    """``fn()`` timed right after a 2 ms sleep."""

    def sample() -> float:
        time.sleep(SLEEP)
        return fn()

    return sample


def run_delay() -> float:
    """This thread's time waiting on a run queue (other runnable work held the CPU), s (schedstat)."""
    try:
        return int(Path(f"/proc/self/task/{threading.get_native_id()}/schedstat").read_text().split()[1]) * 1e-9
    except (OSError, IndexError, ValueError):
        return float("nan")


def steal() -> float:
    """CPU time the hypervisor took from this VM's vCPUs (all of them), s (/proc/stat, USER_HZ)."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def busy_gaps(seconds: float) -> dict[str, float]:
    """Gaps over GAP in a loop reading the monotonic clock: count, total and longest (s), and what
    explains them: this thread's run-queue wait (other processes on the CPU) and the VM's steal
    time meanwhile (the host froze or took the vCPUs)."""
    mono = time.monotonic
    gaps = []
    wait0, steal0 = run_delay(), steal()
    last = start = mono()
    while last - start < seconds:
        now = mono()
        if now - last > GAP:
            gaps.append(now - last)
        last = now
    return {
        "count": len(gaps), "total": sum(gaps), "longest": max(gaps, default=0.0),
        "run_queue": run_delay() - wait0, "steal": steal() - steal0,
    }  # fmt: skip


def publisher(domain: int):
    """An rclpy publisher of JointState CDR bytes with one subscriber matched in another process."""
    for key, value in ros_environment(domain).items():
        os.environ[key] = value
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("bench_wakeup_pub")
    pub = node.create_publisher(JointState, TOPIC, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    msg = JointState(name=["trolley", "piston"], position=[1.0, 0.5], velocity=[10.0, 5.0], effort=[600.0, 3000.0])
    data = serialize_message(msg)
    sub = subprocess.Popen([sys.executable, "-c", SUBSCRIBER], env=ros_environment(domain))
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            raise RuntimeError("the subscriber process never matched")
        time.sleep(0.05)

    def one() -> float:
        t = time.perf_counter_ns()
        pub.publish(data)
        return (time.perf_counter_ns() - t) * 1e-3

    def close() -> None:
        sub.terminate()
        sub.wait(timeout=10)
        node.destroy_node()
        rclpy.shutdown()

    return one, close


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000, help="samples per mode")
    parser.add_argument("--busy", type=float, default=10.0, help="seconds of the busy loop")
    parser.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: one claimed like the tests')")
    args = parser.parse_args()

    request = CpuLatencyRequest(0)
    held = request.available
    why = "" if held else f" ({request.status})"

    steps = Steps()
    modes = {"tight": steps.one, "sleep": after_sleep(steps.one)}
    if held:
        modes["sleep+request"] = after_sleep(steps.one)
    step = interleaved(modes, args.n, request)

    domain = args.domain if args.domain is not None else claim_domain()
    try:
        one, close = publisher(domain)
        try:
            modes = {"tight": one, "sleep": after_sleep(one)}
            if held:
                modes["sleep+request"] = after_sleep(one)
            pub = interleaved(modes, args.n, request)
        finally:
            close()
    finally:
        if args.domain is None:
            release_domain(domain)
    request.close()

    load = os.getloadavg()[0]
    gaps = busy_gaps(args.busy)

    na = f"n/a{why}"
    rows = [
        ("physics step right after a 2 ms sleep, µs", f"{step['sleep']:.0f}", f"{step['tight']:.0f} in a tight loop"),
        ("... with the CPU latency request held (0 µs), µs", f"{step['sleep+request']:.0f}" if held else na, f"{step['sleep']:.0f} without it"),
        ("first publish right after a 2 ms sleep, µs", f"{pub['sleep']:.0f}", f"{pub['tight']:.0f} back to back"),
        ("... with the CPU latency request held, µs", f"{pub['sleep+request']:.0f}" if held else na, f"{pub['sleep']:.0f} without it"),
        (
            f"busy loop of {args.busy:g} s: gaps over 2 ms",
            f"{gaps['count']} (total {gaps['total'] * 1e3:.0f} ms, longest {gaps['longest'] * 1e3:.0f} ms)",
            f"0 on a quiet host that never freezes; meanwhile {gaps['run_queue'] * 1e3:.0f} ms waiting for the CPU "
            f"behind other processes, {gaps['steal'] * 1e3:.0f} ms VM steal time (all vCPUs)",
        ),
    ]
    print(
        f"bench_wakeup: {args.n} samples per mode (medians), 50 kg preset steps at 1 ms, JointState CDR with 1 subscriber; "
        f"{DEVICE}: {request.status if not held else 'written'}; load average {load:.2f} on {os.cpu_count()} CPUs"
    )
    width = max(len(r[0]) for r in rows)
    print(f"{'figure'.ljust(width)}  {'measured':>40}  baseline (same run)")
    for name, value, base in rows:
        print(f"{name.ljust(width)}  {value:>40}  {base}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
