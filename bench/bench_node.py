"""Benchmark of the real-time node: prints a table, asserts nothing.

- physics-step lateness p50/p99/max and overruns/lost steps at 1 kHz (the node's own
  /diagnostics "loop" status over a whole 50 kg launch: ~7 200 steps);
- latency from the ``release`` response (and request) to the first moving ``joint_states``
  sample, over several launches (250 kg preset: short braking);
- CPU of the node (psutil on its PID) during a 50 kg launch at 200 Hz publishing, and idle;
- the largest ``time_scale`` that runs a whole launch with no overrun and no lost step.

Baselines in the same run: columns with ``cpu_latency_limit_us`` -1 (no PM QoS request:
idle CPUs halt between wake-ups, as before it became the default) and with ``loop_period``
1 ms (a wake-up per step, as before 2 ms became the default), and beside every launch an empty fixed-step loop
on the same schedule (``step_probe.py``): what this host does to any such loop at that
moment, in lateness and in the CPU that waking this often costs before any work (a virtual machine here freezes both vCPUs for up to ~100 ms several times a
minute; no process inside can step through that on time).

Goals (docs/performance.md): p99 < 2 ms with zero lost steps, release -> motion < 5 ms median,
< 15 % of one core, time_scale >= 20.

    .venv/bin/python bench/bench_node.py [--domain 11] [--trials 3] [--scales 10,20,40,60,80,100]
    .venv/bin/python bench/bench_node.py --only-plugin-launches [--plugin-launches 10]
    .venv/bin/python bench/bench_node.py --baseline-tree /tmp/before --skip-scales --plugin-launches 0   # before / after a change

The last table (the plug-ins must not cost the launch its timing): pairs of launches, one alone and one with MAVLink + MCAP
on, each in a fresh node with the empty loop beside it; every launch's p99 with the plug-ins
on beside the alone launch run just before it, and how many are within 0.5 ms of it.

DDS stays on this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, private domain).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "test"), str(REPO)]

import tempfile  # noqa: E402

import psutil  # noqa: E402
from conftest import free_udp_port  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from catapult_twin.client.process import RawTwinProcess  # noqa: E402
from catapult_twin.client.ros_probe import RosProbe  # noqa: E402
from catapult_twin.twin.step_schedule import WORK_PARTS  # noqa: E402  (the loop status's longest_<part>_ms)

QUIET = ["-p", "log.enabled:=false", "-p", "mavlink.enabled:=false"]  # the node without its plug-ins
FAST_FLOW = "compressor.free_air_flow:=5.0"  # charge in well under a second (not what is measured)
HEAVY = [  # the paper's 250 kg case (config/paper_250kg.yaml): settles 1.3 s after separation
    "-p", "uav.mass:=250.0", "-p", "uav.wing_area:=19.0", "-p", "receiver.charge_pressure_gauge:=2920000.0",
]


def connect(ros: RosProbe) -> None:
    ros.subscribe_latched("/catapult/state", String)
    ros.subscribe("/diagnostics", DiagnosticArray)
    ros.subscribe("/catapult/joint_states", JointState)
    ros.wait_for_service("/catapult/arm", 30.0)
    ros.wait_for_state("/catapult/state", "SAFE", 30.0)


def arm(ros: RosProbe) -> None:
    r = ros.trigger("/catapult/arm")
    assert r.success, r.message
    ros.wait_for_state("/catapult/state", "ARMED", 30.0)


PROBE = REPO / "bench" / "step_probe.py"


def node_argv(tree: str | None, ros_args: list[str]) -> list[str] | None:
    """The node's command line from another source tree (``--baseline-tree``: an older checkout,
    imported first), or None for this one."""
    if tree is None:
        return None
    boot = f"import sys; sys.path.insert(0, {tree!r}); from catapult_twin.node.main import main; sys.exit(main())"
    return [sys.executable, "-c", boot, "--ros-args", *ros_args]


def bench_realtime(domain: int, extra: list[str], loop_period: float, tree: str | None = None) -> dict[str, float]:
    """One 50 kg launch at time_scale 1, 200 Hz publishing: lateness, overruns, CPU; and the
    lateness of an empty fixed-step loop (``step_probe.py``, same schedule) run beside it.
    ``tree``: run the node of that source tree instead (a baseline from before a change)."""
    ros_args = ["-p", FAST_FLOW, "-p", f"loop_period:={loop_period}", *extra]
    with RawTwinProcess(domain, ros_args, argv=node_argv(tree, ros_args)) as twin, RosProbe(domain) as ros:
        connect(ros)
        proc = psutil.Process(twin.pid)
        proc.cpu_percent()
        ros.spin_for(3.0)
        idle = proc.cpu_percent()
        arm(ros)
        probe = subprocess.Popen(
            [sys.executable, str(PROBE), "7.0", "--period", str(loop_period)], stdout=subprocess.PIPE, text=True
        )
        proc.cpu_percent()
        t0 = time.monotonic()
        assert ros.trigger("/catapult/release").success
        ros.wait_for_state("/catapult/state", "LAUNCHED", 60.0)
        cpu = proc.cpu_percent()
        wall = time.monotonic() - t0
        loop = ros.loop_status(time.monotonic(), timeout=3.0)
        base = json.loads(probe.communicate(timeout=30.0)[0])
    return {
        "idle_cpu": idle,
        "launch_cpu": cpu,
        "launch_wall": wall,
        "steps": float(loop["steps"]),
        "p50": float(loop["lateness_p50_ms"]),
        "p99": float(loop["lateness_p99_ms"]),
        "max": float(loop["lateness_max_ms"]),
        "own_p99": float(loop["own_lateness_p99_ms"]),
        "stalls": float(loop["wake_stalls"]),
        "sleep_cpu": float(loop["sleep_cpu_ms"]) * 1e-3 / wall * 100.0,  # % of one core over the launch
        "overruns": float(loop["overruns"]),
        "lost": float(loop["lost_steps"]),
        "probe_p50": base["p50_ms"],
        "probe_p99": base["p99_ms"],
        "probe_max": base["max_ms"],
        "probe_cpu": base["cpu_pct"],
        **{f"longest_{part}": float(loop[f"longest_{part}_ms"]) for part in WORK_PARTS},
    }


def bench_release_latency(domain: int, trials: int) -> tuple[list[float], list[float]]:
    """release request / response -> first moving joint_states received, ms, per launch."""
    from_request, from_response = [], []
    with RawTwinProcess(domain, ["-p", FAST_FLOW, *HEAVY, *QUIET]), RosProbe(domain) as ros:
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


def bench_time_scale(domain: int, scales: list[float], extra: list[str], tries: int = 3) -> list[tuple[float, dict[str, float], float]]:
    """Whole 50 kg launches at each time_scale, up to ``tries`` in one node until one runs with
    no overrun and no lost step (a single host freeze of > 20 ms wall is an overrun): per scale
    the (overruns, lost steps, lateness p99 ms, tries) of the last launch run, and its wall time."""
    rows = []
    for scale in scales:
        with RawTwinProcess(domain, ["-p", FAST_FLOW, "-p", f"time_scale:={scale}", *extra]), RosProbe(domain) as ros:
            connect(ros)
            before = {"overruns": 0.0, "lost_steps": 0.0}
            for attempt in range(1, tries + 1):
                arm(ros)
                t0 = time.monotonic()
                assert ros.trigger("/catapult/release").success
                ros.wait_for_state("/catapult/state", "LAUNCHED", 120.0)
                wall = time.monotonic() - t0
                loop = ros.loop_status(time.monotonic(), timeout=3.0)
                after = {k: float(loop[k]) for k in before}
                cell = {
                    "overruns": after["overruns"] - before["overruns"],
                    "lost": after["lost_steps"] - before["lost_steps"],
                    "p99": float(loop["lateness_p99_ms"]),
                    "tries": float(attempt),
                }
                if (cell["overruns"] == 0 and cell["lost"] == 0) or attempt == tries:
                    break
                before = after
                assert ros.trigger("/catapult/reset").success
                ros.wait_for_state("/catapult/state", "SAFE", 10.0)
            rows.append((scale, cell, wall))
    return rows


def bench_plugin_launches(domain: int, launches: int, plugins_on: list[str]) -> list[tuple[dict[str, float], dict[str, float]]]:
    """``launches`` pairs of 50 kg launches, each in a fresh node: one alone,
    then one with MAVLink + MCAP on, defaults otherwise (2 ms loop_period, CPU latency request),
    each with the empty fixed-step loop beside it. Interleaved, so a noisy minute hits both."""
    pairs = []
    for i in range(launches):
        alone = bench_realtime(domain, QUIET, 0.002)
        plugins = bench_realtime(domain, plugins_on, 0.002)
        pairs.append((alone, plugins))
        print(
            f"plug-in launch {i + 1}/{launches}: p99 alone {alone['p99']:.2f} ms, plug-ins on {plugins['p99']:.2f} ms",
            file=sys.stderr,
        )
    return pairs


def print_plugin_launches(pairs: list[tuple[dict[str, float], dict[str, float]]]) -> None:
    """Every launch's p99 with the plug-ins on beside the alone launch run just before it."""
    alone_median = statistics.median(a["p99"] for a, _ in pairs)
    print(
        f"Step lateness per launch, 50 kg at time_scale 1 (~7,200 steps each), loop_period 2 ms, fresh node per launch; "
        f"load average {os.getloadavg()[0]:.2f} at the end. Alone column median p99: {alone_median:.2f} ms."
    )
    print()
    print(
        "| launch | alone: p99 / max ms / overruns | MAVLink + MCAP on: p99 / max ms / overruns | on - alone p99, ms "
        "| on - alone median p99, ms | empty loop beside p99, ms (alone / on) | wake-ups stalled > 2 ms (alone / on) |"
    )
    print("|---|---|---|---|---|---|---|")
    for i, (a, p) in enumerate(pairs, 1):
        print(
            f"| {i} | {a['p99']:.2f} / {a['max']:.1f} / {a['overruns']:.0f} | {p['p99']:.2f} / {p['max']:.1f} / {p['overruns']:.0f} "
            f"| {p['p99'] - a['p99']:+.2f} | {p['p99'] - alone_median:+.2f} | {a['probe_p99']:.2f} / {p['probe_p99']:.2f} "
            f"| {a['stalls']:.0f} / {p['stalls']:.0f} |"
        )
    print()
    print(
        "The twin thread's own timings (loop status longest_<part>_ms): the longest single run of each part "
        "in a launch, median over the launches / worst, ms; a host freeze that lands in a part counts there."
    )
    print()
    print("| part | alone: median / worst | MAVLink + MCAP on: median / worst |")
    print("|---|---|---|")
    for part in WORK_PARTS:
        a = [x[f"longest_{part}"] for x, _ in pairs]
        p = [x[f"longest_{part}"] for _, x in pairs]
        print(f"| {part} | {statistics.median(a):.2f} / {max(a):.2f} | {statistics.median(p):.2f} / {max(p):.2f} |")
    within = sum(1 for a, p in pairs if p["p99"] - a["p99"] <= 0.5)
    overruns = sum(p["overruns"] for _, p in pairs)
    print()
    print(
        f"Plug-ins on: {within} of {len(pairs)} launches within 0.5 ms of the alone launch beside them; "
        f"{overruns:.0f} overruns in all (alone: {sum(a['overruns'] for a, _ in pairs):.0f})."
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", type=int, default=int(os.environ.get("CATAPULT_TEST_DOMAIN", "42")))
    parser.add_argument("--trials", type=int, default=3, help="launches per variant (fresh node each), and release latency launches")
    parser.add_argument("--scales", default="10,20,40,60,80,100")
    parser.add_argument("--rt-priority", type=int, default=0, help="add a column with realtime_priority at this value")
    parser.add_argument("--plugin-launches", type=int, default=10, help="pairs of launches alone / with the plug-ins on (0: none)")
    parser.add_argument("--only-plugin-launches", action="store_true", help="run only the alone / plug-ins-on launch pairs")
    parser.add_argument(
        "--baseline-tree", metavar="DIR",
        help="also the default columns with the node of this source tree (e.g. a git worktree of the commit before a change), interleaved",
    )
    parser.add_argument("--skip-scales", action="store_true", help="leave out the time_scale search (its table then shows nan)")
    args = parser.parse_args()
    scales = [float(s) for s in args.scales.split(",")]
    logs = tempfile.TemporaryDirectory(prefix="bench_node_logs_")
    plugins_on = ["-p", f"log.directory:={logs.name}", "-p", f"mavlink.url:=udpout:127.0.0.1:{free_udp_port()}"]
    if args.only_plugin_launches:
        print_plugin_launches(bench_plugin_launches(args.domain, args.plugin_launches, plugins_on))
        return 0
    no_qos = ["-p", "cpu_latency_limit_us:=-1"]
    variants = [  # (column, ROS arguments, loop_period s); the baselines: no CPU latency request, and 1 ms
        ("alone, 2 ms, no CPU latency request", [*QUIET, *no_qos], 0.002),
        ("alone, 2 ms (default)", QUIET, 0.002),
        ("alone, loop_period 1 ms", QUIET, 0.001),
        ("MAVLink + MCAP on, 2 ms, no CPU latency request", [*plugins_on, *no_qos], 0.002),
        ("MAVLink + MCAP on, 2 ms (default)", plugins_on, 0.002),
    ]
    if args.rt_priority > 0:
        variants.append((f"alone, SCHED_FIFO {args.rt_priority}", [*QUIET, "-p", f"realtime_priority:={args.rt_priority}"], 0.002))
    trees = {name: None for name, _, _ in variants}
    if args.baseline_tree:
        for name, extra, period in [("BEFORE: alone, 2 ms (default)", QUIET, 0.002), ("BEFORE: MAVLink + MCAP on (default)", plugins_on, 0.002)]:
            variants.append((name, extra, period))
            trees[name] = args.baseline_tree

    runs: dict[str, list[dict[str, float]]] = {name: [] for name, _, _ in variants}
    for trial in range(args.trials):  # interleaved: a noisy minute hits every column alike
        for name, extra, period in variants:
            runs[name].append(bench_realtime(args.domain, extra, period, trees[name]))
            print(f"trial {trial + 1}/{args.trials} {name}: CPU {runs[name][-1]['launch_cpu']:.1f} %", file=sys.stderr)
    scale_rows = {}
    for name, extra, period in variants:
        if args.skip_scales or trees[name] is not None:
            scale_rows[name] = ([], float("nan"))
            continue
        ts = bench_time_scale(args.domain, scales, [*extra, "-p", f"loop_period:={period}"])
        held = [s for s, cell, _ in ts if cell["overruns"] == 0 and cell["lost"] == 0]
        scale_rows[name] = (ts, max(held) if held else float("nan"))
    req, resp = bench_release_latency(args.domain, args.trials)

    names = [name for name, _, _ in variants]
    print(
        f"bench_node: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}, physics_dt 1 ms, publish_rate 200 Hz, "
        f"domain {args.domain}; median (min..max) of {args.trials} launches per column"
    )
    print()
    print("| figure | " + " | ".join(names) + " | goal |")
    print("|---|" + "---|" * len(names) + "---|")

    def row(label: str, key: str, unit: str, goal: str = "", digits: int = 2) -> None:
        cells = []
        for n in names:
            v = [r[key] for r in runs[n]]
            cells.append(f"{statistics.median(v):.{digits}f} ({min(v):.{digits}f}..{max(v):.{digits}f}){unit}")
        print(f"| {label} | " + " | ".join(cells) + f" | {goal} |")

    row("physics steps in the 50 kg launch", "steps", "", digits=0)
    row("step lateness p50", "p50", " ms", digits=3)
    row("step lateness p99", "p99", " ms", "< 2 ms")
    row("step lateness max", "max", " ms", digits=1)
    row("wake-ups stalled > 2 ms (host freeze, other load)", "stalls", "", digits=0)
    row("own step lateness p99 (without the steps a stall delayed)", "own_p99", " ms", "< 2 ms")
    row("empty fixed-step loop beside it (host baseline): p50", "probe_p50", " ms", digits=3)
    row("empty fixed-step loop beside it (host baseline): p99", "probe_p99", " ms")
    row("empty fixed-step loop beside it (host baseline): max", "probe_max", " ms", digits=1)
    row("overruns", "overruns", "", digits=0)
    row("lost steps", "lost", "", "0", digits=0)
    row("node CPU during a launch (200 Hz publishing), % of one core", "launch_cpu", " %", "< 15 %", digits=1)
    row("... of it billed inside the twin thread's sleeps (wake-up path, host freezes)", "sleep_cpu", " %", digits=1)
    row("empty fixed-step loop beside it (host baseline): CPU, % of one core", "probe_cpu", " %", digits=1)
    row("node CPU idle (SAFE, 200 Hz publishing), % of one core", "idle_cpu", " %", digits=1)
    print(
        f"| largest time_scale with a launch of no overrun/lost step (of {args.scales}; up to 3 tries) | "
        + " | ".join(f"{scale_rows[n][1]:g}" for n in names)
        + " | >= 20 |"
    )
    blank = " |" * (len(names) - 1)
    print(
        f"| release response -> first motion, median (min..max, n={len(resp)}), 250 kg, 2 ms | "
        f"{statistics.median(resp):.2f} ms ({min(resp):.2f}..{max(resp):.2f}) |{blank} < 5 ms |"
    )
    print(f"| release request -> first motion, median | {statistics.median(req):.2f} ms |{blank} |")
    print()
    print("| time_scale | " + " | ".join(f"{n}: wall s / overruns / lost / p99 ms / tries" for n in names) + " |")
    print("|---|" + "---|" * len(names))
    for i, scale in enumerate(scales):
        cells = []
        for n in names:
            if not scale_rows[n][0]:
                cells.append("-")
                continue
            _, c, wall = scale_rows[n][0][i]
            cells.append(f"{wall:.2f} / {c['overruns']:.0f} / {c['lost']:.0f} / {c['p99']:.2f} / {c['tries']:.0f}")
        print(f"| {scale:g} | " + " | ".join(cells) + " |")
    if args.plugin_launches > 0:
        print()
        print_plugin_launches(bench_plugin_launches(args.domain, args.plugin_launches, plugins_on))
    return 0


if __name__ == "__main__":
    sys.exit(main())
