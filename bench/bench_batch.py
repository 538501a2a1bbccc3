"""Benchmark: the batch API against a loop of scalar ``simulate()`` on the same configurations.

    .venv/bin/python bench/bench_batch.py [--n 10000] [--scalar 200] [--seed 1]

Configurations: UAV mass uniform in 50-250 kg (wing scaled 3.8 m^2 * M / 50 kg, spec §9),
charge pressure on the line through the paper cases' 17.5 m/s designs (0.70 MPa at 50 kg,
2.92 MPa at 250 kg), half of them with a piston gap 0-0.5 mm, the other half at 0-20 deg elevation. Launches/s are over CPU time
of this process (numpy's elementwise loops run on one core). The scalar loop runs on the
first ``--scalar`` configurations (a loop over all 10,000 would take minutes); the max abs
difference is taken over those.

To settling is far more steps than to separation: the trolley oscillates on the gas spring
after separation with only Coulomb friction to damp it (~6.7 s for 50 kg, ~1.3 s for 250 kg,
against ~0.45 s to separation), so that figure is reported separately. A run also ends on the
rear stop (the trolley back on its start buffer, s < 0): the outcome counts are printed.

This is a *narrow* set (every configuration near the paper's 17.5 m/s design): every figure is
printed with its distribution (``DISTRIBUTION``) and n.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from catapult_twin.model import config, simulate
from catapult_twin.model.batch import simulate_batch
from catapult_twin.model.design import launch_speed

#: The input distribution, printed beside every figure.
DISTRIBUTION = "narrow: M U(50, 250) kg on the 17.5 m/s design line; half gap U(0, 0.5) mm, half elevation U(0, 20) deg"

FIELDS = ("launch_speed", "braking_distance", "settle_time", "peak_piston_accel", "energy_balance_rel")


def configurations(n: int, seed: int):
    rng = np.random.default_rng(seed)
    base = config.load(config.config_dir() / "paper_50kg.yaml")
    mass = rng.uniform(50.0, 250.0, n)
    gauge = 0.70e6 + (mass - 50.0) * (2.92e6 - 0.70e6) / 200.0
    # A leaking gap on an inclined launcher drains the gas until the trolley rolls back onto its
    # start buffer (the rear stop, which ends the run): half leak, the other half are inclined.
    leaking = rng.random(n) < 0.5
    gap = np.where(leaking, rng.uniform(0.0, 0.5e-3, n), 0.0)
    elevation = np.where(leaking, 0.0, rng.uniform(0.0, 20.0, n))
    return [
        config.build(
            {
                "uav.mass": float(m),
                "uav.wing_area": float(3.8 * m / 50.0),
                "receiver.charge_pressure_gauge": float(g),
                "cylinder.piston_gap": float(d),
                "launcher.elevation_deg": float(e),
            },
            base,
        )
        for m, g, d, e in zip(mass, gauge, gap, elevation, strict=True)
    ]


def timed(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--scalar", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    params = configurations(args.n, args.seed)
    sub = params[: args.scalar]

    sep, sep_wall, sep_cpu = timed(lambda: simulate_batch(params, until="separation"))
    full, full_wall, full_cpu = timed(lambda: simulate_batch(params))
    loop_sep, ls_wall, ls_cpu = timed(lambda: [launch_speed(p) for p in sub])
    loop, l_wall, l_cpu = timed(lambda: [simulate(p, series=False).result for p in sub])

    k = len(sub)
    diff = {f: float(np.nanmax(np.abs(getattr(full, f)[:k] - np.array([getattr(r, f) for r in loop])))) for f in FIELDS}
    sep_diff = float(np.max(np.abs(np.where(sep.separated[:k], sep.launch_speed[:k], 0.0) - np.array(loop_sep))))

    print(f"bench_batch: n = {args.n} configurations, seed {args.seed}, dt = 1 ms, RK4")
    print(f"distribution: {DISTRIBUTION}")
    ends, counts = np.unique(full.outcome, return_counts=True)
    print("outcomes: " + ", ".join(f"{e} {c}" for e, c in zip(ends, counts, strict=True))
          + f"; mean settle_time {np.nanmean(full.settle_time):.2f} s, mean separation_time {np.nanmean(full.separation_time):.3f} s")  # fmt: skip
    print()
    print(f"{'run (narrow set)':<34} {'n':>8} {'wall s':>9} {'CPU s':>9} {'launches/s (CPU)':>17}")
    rows = [
        ("batch, to separation", args.n, sep_wall, sep_cpu),
        ("scalar loop, to separation", k, ls_wall, ls_cpu),
        ("batch, to settling", args.n, full_wall, full_cpu),
        ("scalar loop, to settling", k, l_wall, l_cpu),
    ]
    for name, count, wall, cpu in rows:
        print(f"{name:<34} {count:>8} {wall:>9.2f} {cpu:>9.2f} {count / cpu:>17.0f}")
    print()
    print(f"speed-up batch/scalar: to separation {(args.n / sep_cpu) / (k / ls_cpu):.1f}x, to settling {(args.n / full_cpu) / (k / l_cpu):.1f}x")
    print(f"max |batch - scalar| over the {k} scalar runs:")
    print(f"  launch_speed (to separation)   {sep_diff:.3e} m/s")
    units = {"launch_speed": "m/s", "braking_distance": "m", "settle_time": "s", "peak_piston_accel": "m/s^2", "energy_balance_rel": "-"}
    for f, v in diff.items():
        print(f"  {f:<30} {v:.3e} {units[f]}")


if __name__ == "__main__":
    main()
