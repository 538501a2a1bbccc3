"""Benchmark of the soak and the MAVLink flood: prints a table, asserts nothing.

- the soak: ``--launches`` (default 1 000: a season of launches) launches back to back on the
  250 kg preset at ``--time-scale`` (default 20) with the MCAP launch log on: launches per
  minute, resident memory (psutil RSS of the node PID) at launch 50 and at the end, open
  file descriptors, and whether every ~/launch_report equals the offline ``simulate()``;
- physics-step lateness p99 (the node's /diagnostics "loop" status) over ``--loop-launches``
  launches at time_scale 1 with the node's MAVLink port flooded by garbage datagrams (a
  separate sender process on 127.0.0.1, for the launches' duration only) vs quiet. The
  node's lateness window is its last 10 000 steps, so each condition runs enough launches
  (1 815 steps each) to fill it with that condition alone. Beside it, the host's own
  sleep jitter, so a loaded host shows as such.

    .venv/bin/python bench/bench_soak.py [--domain 96] [--launches 1000] [--loop-launches 6]

DDS stays on this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, private domain).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import random
import socket
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "test"), str(REPO)]

from conftest import free_udp_port  # noqa: E402
from fault_node import client_logs, node, offline, values, wait_status  # noqa: E402
from soak import soak  # noqa: E402

from catapult_twin.client.ros_probe import RosProbe  # noqa: E402
from catapult_twin.log import files as log_files  # noqa: E402

WARMUP = 50


def _flood(port: int, stop, seed: int) -> None:  # runs in the sender process
    sys.path[:0] = [str(REPO / "test"), str(REPO)]
    from test_hardening import mavlink_garbage

    frames = mavlink_garbage(random.Random(seed), 10_000)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    while not stop.is_set():
        for frame in frames:
            sock.sendto(frame, ("127.0.0.1", port))  # loopback only
    sock.close()


def sleep_jitter_p99(n: int = 2000) -> float:
    """p99 of how late a 1 ms sleep wakes on this host now, ms."""
    late = []
    for _ in range(n):
        t = time.perf_counter()
        time.sleep(0.001)
        late.append(time.perf_counter() - t - 0.001)
    late.sort()
    return late[int(0.99 * (n - 1))] * 1e3


def run_soak(domain: int, count: int, time_scale: float) -> dict:
    expected = offline().to_dict()
    with tempfile.TemporaryDirectory(prefix="bench_soak_") as tmp:
        tmp = Path(tmp)
        log_dir = tmp / "launches"
        args = ["-p", "log.enabled:=true", "-p", f"log.directory:={log_dir}"]
        with node(domain, tmp, *args, time_scale=time_scale) as proc, RosProbe(domain) as ros:
            logs = client_logs(ros)
            t0 = time.monotonic()

            def progress(r):
                if r.number % 100 == 0:
                    print(f"  launch {r.number}: {r.number / (r.wall_s - t0) * 60:.0f}/min, RSS {r.rss_bytes / 2**20:.1f} MiB, fds {r.fds}", flush=True)

            records = soak(ros, logs, proc.pid, count, progress=progress)
            ros.wait_for(lambda: len(log_files.finished_files(log_dir)) == count, 60.0, f"{count} launch files")
            files = len(log_files.finished_files(log_dir))
        minutes = (records[-1].wall_s - t0) / 60.0

    def same(a, b):
        b = math.nan if b is None else b
        return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 1e-9 * max(1.0, abs(b))

    equal = sum(all(same(r.report.get(k, math.inf), v) for k, v in expected.items()) for r in records)
    warm = records[min(WARMUP, count) - 1]
    return {
        "launches": count,
        "per_min": count / minutes,
        "rss50": warm.rss_bytes / 2**20,
        "rss_end": records[-1].rss_bytes / 2**20,
        "fds50": warm.fds,
        "fds_end": records[-1].fds,
        "files": files,
        "equal": equal,
    }


def run_loop(domain: int, launches: int) -> dict[str, dict]:
    port = free_udp_port()
    out = {}
    with tempfile.TemporaryDirectory(prefix="bench_flood_") as tmp:
        args = ["-p", "mavlink.enabled:=true", "-p", f"mavlink.url:=udpin:127.0.0.1:{port}"]
        with node(domain, Path(tmp), *args, time_scale=1.0) as proc, RosProbe(domain) as ros:
            client_logs(ros)
            ctx = mp.get_context("spawn")
            for condition in ("off", "on", "off again"):
                stop = ctx.Event()
                sender = ctx.Process(target=_flood, args=(port, stop, 1), daemon=True) if condition == "on" else None
                if sender:
                    sender.start()
                jitter = sleep_jitter_p99(500)
                try:
                    for _ in range(launches):
                        assert ros.trigger("/catapult/arm").success
                        ros.wait_for_state("/catapult/state", "ARMED", 30)
                        assert ros.trigger("/catapult/release").success
                        ros.wait_for_state("/catapult/state", "LAUNCHED", 60)
                        st = values(wait_status(ros, ": loop", lambda s: True, 5.0, "loop status", time.monotonic()))
                        assert ros.trigger("/catapult/reset").success
                        ros.wait_for_state("/catapult/state", "SAFE", 30)
                finally:
                    if sender:
                        stop.set()
                        sender.join(5)
                        if sender.is_alive():
                            sender.terminate()
                link = next(s for s in ros.messages["/diagnostics"][-1][1].status if s.message.startswith("udpin:"))
                out[condition] = {
                    **{k: st[k] for k in ("lateness_p50_ms", "lateness_p99_ms", "lateness_max_ms", "overruns", "lost_steps")},
                    "jitter_p99_ms": jitter,
                    "bad_data": values(link)["bad_data"],
                }
            assert proc.alive()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domain", type=int, default=96)
    ap.add_argument("--launches", type=int, default=1000)
    ap.add_argument("--time-scale", type=float, default=20.0)
    ap.add_argument("--loop-launches", type=int, default=6)
    a = ap.parse_args()
    print(f"soak: {a.launches} launches, 250 kg preset, time_scale {a.time_scale:g}, MCAP log on", flush=True)
    s = run_soak(a.domain, a.launches, a.time_scale)
    print()
    print("| soak | launches | launches/min | RSS @50 MiB | RSS @end MiB | growth | fds @50 | fds @end | MCAP files | reports == simulate() |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    print(
        f"| 250 kg, x{a.time_scale:g} | {s['launches']} | {s['per_min']:.0f} | {s['rss50']:.1f} | {s['rss_end']:.1f} | "
        f"{(s['rss_end'] / s['rss50'] - 1) * 100:+.2f} % | {s['fds50']} | {s['fds_end']} | {s['files']} | {s['equal']}/{s['launches']} |"
    )
    print(f"\nloop lateness, {a.loop_launches} launches per condition at time_scale 1 (cumulative overruns/lost steps):", flush=True)
    loop = run_loop(a.domain + 1, a.loop_launches)
    print()
    print("| MAVLink flood | lateness p50 ms | p99 ms | max ms | overruns | lost steps | host sleep jitter p99 ms | link bad_data |")
    print("|---|---|---|---|---|---|---|---|")
    for condition, r in loop.items():
        print(
            f"| {condition} | {float(r['lateness_p50_ms']):.3f} | {float(r['lateness_p99_ms']):.3f} | {float(r['lateness_max_ms']):.2f} | "
            f"{r['overruns']} | {r['lost_steps']} | {r['jitter_p99_ms']:.3f} | {r['bad_data']} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
