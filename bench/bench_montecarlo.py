"""Benchmark: a Monte-Carlo study of the 50 kg preset (goal: 10,000 samples, 6 keys, <= 10 s wall; docs/studies.md).

    .venv/bin/python bench/bench_montecarlo.py [--n 10000] [--workers 1 2] [--scalar 100] [--seed 1]

Input distribution (6 keys, each truncated to its documented range): uav.mass normal(50, 2) kg,
receiver.charge_pressure_gauge normal(0.70, 0.014) MPa, trolley.roller_friction uniform(0.02, 0.05),
cylinder.piston_gap triangular(0, 0, 0.3) mm, environment.temperature normal(288, 10) K,
launcher.elevation_deg uniform(0, 5) deg. Every launch runs to settling (braking distance and
settle time are summarised), in chunks of sampling.CHUNK_SIZE.

Printed: wall time of the drawing (validation of every sample) and of the runs, serial and on N
worker processes (``--workers``), launches/s, and beside them the baseline measured in the same
run: a loop of scalar ``simulate()`` over the first ``--scalar`` samples, extrapolated to n.
On the compiled offline kernel (docs/model.md §12) a 10,000-sample serial run took 9.7 s wall against
56.2 s for the scalar loop (docs/studies.md, Speed).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import fields
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from catapult_twin.model import config, simulate
from catapult_twin.model.batch import BatchResult
from catapult_twin.studies import montecarlo, sampling
from catapult_twin.studies.runners import ProcessRunner, SerialRunner

VARY = (
    "uav.mass=normal:50:2",
    "receiver.charge_pressure_gauge=normal:0.70e6:0.014e6",
    "trolley.roller_friction=uniform:0.02:0.05",
    "cylinder.piston_gap=triangular:0:0:0.3e-3",
    "environment.temperature=normal:288:10",
    "launcher.elevation_deg=uniform:0:5",
)
#: The goal, s of wall time for 10,000 samples (docs/studies.md, Speed).
GOAL_S = 10.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--scalar", type=int, default=100, help="samples of the scalar-loop baseline")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    base = config.load(config.config_dir() / "paper_50kg.yaml")
    varies = [sampling.parse_vary(v) for v in VARY]
    print(f"Monte-Carlo of the 50 kg preset, {args.n} samples, 6 keys varied ({', '.join(v.split('=')[0] for v in VARY)}), to settling")

    t0 = time.perf_counter()
    samples = sampling.draw(base, varies, args.n, args.seed)
    draw_s = time.perf_counter() - t0
    print(f"  drawing and validating the samples: {draw_s:.2f} s ({sum(samples.redrawn.values())} values redrawn, {samples.rejected} samples)")

    k = min(args.scalar, args.n)
    t0 = time.perf_counter()
    for p in samples.params[:k]:
        simulate(p, series=False)
    scalar_s = time.perf_counter() - t0
    print(f"  baseline, scalar simulate() loop: {k} launches in {scalar_s:.2f} s = {k / scalar_s:.0f} launches/s "
          f"-> {args.n / (k / scalar_s):.1f} s for {args.n}")  # fmt: skip

    first = None
    for workers in args.workers:
        runner = SerialRunner() if workers == 1 else ProcessRunner(workers)
        t0 = time.perf_counter()
        study = montecarlo.run_montecarlo(base, varies, args.n, args.seed, runner)
        wall = time.perf_counter() - t0
        if first is None:
            first = study
        same = all(
            np.array_equal(getattr(study.result, f.name), getattr(first.result, f.name), equal_nan=getattr(first.result, f.name).dtype.kind == "f")
            for f in fields(BatchResult)
        )
        ok = "meets" if wall * 10_000 / args.n <= GOAL_S else "misses"
        print(f"  {runner.name}: {wall:.1f} s wall ({study.elapsed:.1f} s running the chunks) = {args.n / wall:.0f} launches/s; "
              f"{wall * 10_000 / args.n:.1f} s per 10,000 ({ok} the {GOAL_S:g} s goal); bit for bit the first run: {same}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
