#!/usr/bin/env python3
"""Benchmark: the climb-out after separation (docs/model.md §15), what each path costs.

- ``FlyoutStepper.step()`` (the real-time twin's, fixed RK4 at 1 ms, interpreted): the median
  over ``--repeat`` blocks of 5 000 steps, and p50 / p99 / max of single steps timed one by one;
- ``fly_out`` (the offline flight, DOP853 with events) for ``--duration`` s;
- ``arm.predict`` with the fly-out check off and on (``ArmLimits.min_flyout_height``);
- a batch of the wide set with the fly-out on, per configuration.

Run: .venv/bin/python bench/bench_flyout.py [--repeat 7] [--duration 30]. Figures are printed,
never asserted; the host's load average is printed beside them.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from catapult_twin.model import config, simulate, simulate_batch
from catapult_twin.model.arm import ArmLimits, predict
from catapult_twin.model.flyout import FlyoutStepper, fly_out
from catapult_twin.studies.random_set import wide_set

BLOCK = 5000  # steps per timed block


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--batch", type=int, default=200)
    args = ap.parse_args()
    p = config.load(None, {"flyout.duration": args.duration})
    sep = simulate(p, series=False).separation
    print(f"bench_flyout: 50 kg preset, launch {sep.v:.2f} m/s, load average {os.getloadavg()[0]:.1f}")

    blocks = []
    for _ in range(args.repeat):
        st = FlyoutStepper(p, sep, 0.001)
        t = time.perf_counter()
        for _ in range(BLOCK):
            st.step()
        blocks.append((time.perf_counter() - t) / BLOCK * 1e6)
    st, single = FlyoutStepper(p, sep, 0.001), []
    for _ in range(round(args.duration / 0.001)):
        t = time.perf_counter_ns()
        st.step()
        single.append(time.perf_counter_ns() - t)
    single.sort()
    pick = lambda q: single[min(int(q * len(single)), len(single) - 1)] / 1e3  # noqa: E731
    print(f"FlyoutStepper.step (RK4 1 ms): median {statistics.median(blocks):.2f} µs over {args.repeat} x {BLOCK} steps "
          f"({min(blocks):.2f}..{max(blocks):.2f}); single steps p50 {pick(0.5):.2f}, p99 {pick(0.99):.2f}, "
          f"max {single[-1] / 1e3:.1f} µs")  # fmt: skip

    times = []
    for _ in range(args.repeat):
        t = time.perf_counter()
        r = fly_out(p, sep)
        times.append(time.perf_counter() - t)
    print(f"fly_out {args.duration:g} s: median {statistics.median(times) * 1e3:.2f} ms (climbs to {r.final.h:.1f} m)")

    base = config.load()
    for limits in (ArmLimits(), ArmLimits(min_flyout_height=0.0)):
        predict(base, limits)
        times = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            predict(base, limits)
            times.append(time.perf_counter() - t)
        print(f"arm.predict, min_flyout_height {limits.min_flyout_height:g} m: median {statistics.median(times) * 1e3:.2f} ms")

    # the wide set flies a descent it can always hold (some of its UAVs cannot climb at 2 deg)
    ps = [replace(q, flyout=replace(q.flyout, duration=10.0, climb_angle_deg=-2.0)) for q in wide_set(args.batch, 5)]
    simulate_batch(ps[:2], workers=1)
    for label, batch in (("off", wide_set(args.batch, 5)), ("10 s fly-out", ps)):
        t = time.process_time()
        simulate_batch(batch, workers=1)
        cpu = time.process_time() - t
        print(f"simulate_batch, {args.batch} of the wide set, {label}: {cpu / args.batch * 1e3:.2f} ms CPU per configuration")


if __name__ == "__main__":
    main()
