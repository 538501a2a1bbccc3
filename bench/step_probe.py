"""Baseline for the node's step lateness: a fixed-step loop that does no work (prints JSON).

It keeps the node's schedule (steps of ``dt`` due at ``t0 + k dt`` on the monotonic clock,
a wake-up every ``period`` that runs the steps due by then, never one early) and records
each step's lateness exactly as ``StepSchedule.ran`` does. Run beside the node during a
launch, it shows what this host does to any such loop at that moment: the node's
lateness above it is the node's own.

    python bench/step_probe.py SECONDS [--dt 0.001] [--period 0.002]
"""

from __future__ import annotations

import argparse
import json
import math
import threading
import time

import numpy as np


def probe(seconds: float, dt: float, period: float) -> dict[str, float]:
    """Lateness of ``seconds / dt`` empty steps, ms: p50, p99, max, and the count."""
    event = threading.Event()
    mono = time.monotonic
    batch = max(1, round(period / dt))
    t0 = mono()
    n_end = math.floor(seconds / dt)
    k = 0
    late = []
    while k < n_end:
        now = mono()
        due = min(n_end, math.floor((now - t0) / dt))
        while k < due:
            k += 1
            late.append(now - (t0 + k * dt))
        wait = t0 + (k + batch) * dt - mono()
        if wait > 0.0:
            event.wait(min(period, wait))
    p50, p99 = np.percentile(np.asarray(late) * 1e3, [50.0, 99.0])
    return {"steps": float(len(late)), "p50_ms": float(p50), "p99_ms": float(p99), "max_ms": float(max(late) * 1e3)}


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
