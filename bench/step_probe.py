"""Baseline for the node's step lateness: a fixed-step loop that does no work (prints JSON).

It runs the node's own ``StepSchedule`` (steps of ``dt`` due at ``t0 + k dt``, here on the
monotonic clock; a wake-up every ``period`` that runs the steps due by then, never one
early) with empty steps, so its lateness is counted by the same code as the node's. Run
beside the node during a launch, it shows what this host does to any such loop at that
moment: the node's lateness above it is the node's own. It also prints its own CPU: what
waking this often costs here before any work is done (the node sleeps the same way, with
``time.sleep``).

    python bench/step_probe.py SECONDS [--dt 0.001] [--period 0.002]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from catapult_twin.twin.step_schedule import StepSchedule

#: Catch-up without a cap: an empty step costs nothing, so every due step runs at once.
NO_CAP = 10**9


def probe(seconds: float, dt: float, period: float) -> dict[str, float]:
    """Lateness of ``seconds / dt`` empty steps, ms: p50, p99, max, and the count; the loop's
    CPU, % of one core, and how many times it woke."""
    now_ns, sleep = time.monotonic_ns, time.sleep
    cpu0, wall0, wakes = time.process_time(), time.monotonic(), 0
    schedule = StepSchedule(dt, max_per_tick=NO_CAP, max_backlog=NO_CAP)
    schedule.start(now_ns())
    n_end = round(seconds / dt)
    batch = max(1, round(period / dt))
    while schedule.steps < n_end:
        now = now_ns()
        for _ in range(min(schedule.due(now), n_end - schedule.steps)):
            schedule.ran(now)
        wait = (schedule.step_stamp_ns(schedule.steps + batch) - now_ns()) * 1e-9
        if wait > 0.0:
            sleep(min(period, wait))
            wakes += 1
    cpu = (time.process_time() - cpu0) / (time.monotonic() - wall0) * 100.0
    p50, p99 = schedule.lateness_percentiles()
    return {
        "steps": float(schedule.steps),
        "p50_ms": p50 * 1e3,
        "p99_ms": p99 * 1e3,
        "max_ms": schedule.max_lateness * 1e3,
        "cpu_pct": cpu,
        "wakes": float(wakes),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("seconds", type=float)
    parser.add_argument("--dt", type=float, default=0.001)
    parser.add_argument("--period", type=float, default=0.002)
    args = parser.parse_args()
    print(json.dumps(probe(args.seconds, args.dt, args.period)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
