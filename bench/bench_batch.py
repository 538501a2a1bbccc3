"""Benchmark: the batch API on configurations drawn across the documented ranges, beside LSODA.

    .venv/bin/python bench/bench_batch.py [--n 1000 10000] [--lsoda 20] [--seed 1] [--workers 1 2]

Configurations: ``studies.random_set.wide_set`` (the wide set, printed below as
"distribution"), every figure with its n. Launches/s per core are over CPU time: of this
process with one worker; with N workers the wall time is shown (the figure that scales).
The baseline in the same run: scipy's solve_ivp LSODA (rtol 1e-8) on the same derivative, one
launch at a time, on the first ``--lsoda`` configurations (separation as a terminal event;
to settling it is given the batch's end time of each run, which it cannot find itself).

A run ends when the trolley settles (docs/model.md §9), rolls back onto its start buffer (the rear
stop), or at ``solver.t_max``: the outcome counts are printed. Results with N workers are
checked equal to the serial ones, bit for bit.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_physics import scipy_launch

from catapult_twin.model.batch import simulate_batch
from catapult_twin.studies.random_set import WIDE_SET, wide_set


def timed(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def same(a, b) -> bool:
    return all(getattr(a, k).tobytes() == getattr(b, k).tobytes() for k in a.__dataclass_fields__)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[1000, 10_000])
    ap.add_argument("--lsoda", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    print(f"bench_batch: dt = adaptive (Dormand-Prince 5(4)), seed {args.seed}")
    print(f"distribution: {WIDE_SET}")
    simulate_batch(wide_set(2, 99), workers=1)  # the compiled kernel loaded before timing
    for n in args.n:
        params = wide_set(n, args.seed)
        print(f"\n## n = {n}")
        results = {}
        print(f"{'run (wide set)':<30} {'n':>7} {'workers':>8} {'wall s':>8} {'CPU s':>8} {'launches/s':>11}")
        for until in ("separation", "settled"):
            for w in args.workers:
                res, wall, cpu = timed(lambda w=w, until=until, params=params: simulate_batch(params, until=until, workers=w))
                results[(until, w)] = res
                rate = n / cpu if w == 1 else n / wall
                what = "per core (CPU)" if w == 1 else "(wall)"
                print(f"{'batch to ' + until:<30} {n:>7} {w:>8} {wall:>8.2f} {cpu:>8.2f} {rate:>11.0f} {what}")
        full = results[("settled", args.workers[0])]
        for (until, w), res in results.items():
            if w != args.workers[0]:
                ok = same(res, results[(until, args.workers[0])])
                print(f"{until}: {w} workers equal to {args.workers[0]} bit for bit: {ok}")
        ends, counts = np.unique(full.outcome, return_counts=True)
        print(f"outcomes (n = {n}): " + ", ".join(f"{e} {c}" for e, c in zip(ends, counts, strict=True)))
        print(f"settle_time median {np.nanmedian(full.settle_time):.2f} s, separation_time median {np.nanmedian(full.separation_time):.3f} s (n = {n})")

    k = min(args.lsoda, args.n[0])
    params = wide_set(args.n[0], args.seed)[:k]
    full = simulate_batch(params, workers=1)
    launched = [i for i in range(k) if full.launch_speed[i] > 0]
    # where each batch run ended: the close of the settling window, the rear stop, or t_max
    t_end = full.separation_time + full.settle_time + 0.1
    t_end = np.where(np.isnan(t_end), full.rear_stop_time, t_end)
    t_end = np.where(np.isnan(t_end), [p.solver.t_max for p in params], t_end)
    _, _, c_sep = timed(lambda: [scipy_launch(params[i], "LSODA", 1e-8, None) for i in launched])
    got, _, c_full = timed(lambda: [scipy_launch(params[i], "LSODA", 1e-8, float(t_end[i])) for i in launched])
    m = len(launched)
    print(f"\n## baseline: solve_ivp LSODA rtol 1e-8, one at a time, n = {m} (the first {k} of the wide set that launch)")
    print(f"LSODA to separation: {m / c_sep:.0f} launches/s per core; to settling: {m / c_full:.1f} launches/s per core")
    speed = np.array([g[0] for g in got])
    print(f"max |batch / LSODA - 1| launch speed over those: {np.max(np.abs(full.launch_speed[launched] / speed - 1)):.1e}")


if __name__ == "__main__":
    main()
