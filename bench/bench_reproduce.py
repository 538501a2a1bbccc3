"""Benchmark: ``reproduce`` wall time and sweep throughput on a 100 x 100 grid.

    .venv/bin/python bench/bench_reproduce.py [--n 100] [--skip-reproduce] [--skip-design]

Goals (docs/performance.md): the whole ``reproduce`` in < 60 s; the 10,000-point sweep in < 20 s on one
core. The sweep grid is UAV mass 50-250 kg (wing scaled with mass) x charge pressure
0.5-3.0 MPa on the paper's 250 kg preset, run through ``sweep.run_sweep`` (grid building
and validation included), to settling and to separation only; the design sweep solves each
point of a mass x elevation grid for 17.5 m/s.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from catapult_twin.model import config
from catapult_twin.studies.reproduce import reproduce
from catapult_twin.studies.sweep import parse_axis, run_sweep, write_csv


def timed(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="points per axis (default 100: a 10,000-point grid)")
    ap.add_argument("--skip-reproduce", action="store_true")
    ap.add_argument("--skip-design", action="store_true")
    args = ap.parse_args()
    rows = []
    if not args.skip_reproduce:
        with tempfile.TemporaryDirectory() as tmp:
            done, wall, cpu = timed(lambda: reproduce(tmp))
            parts = ", ".join(f"{k} {v:.1f} s" for k, v in done.study.timings.items())
            rows.append(("reproduce (7 PNG + claims.md)", len(done.figures), wall, cpu, f"goal < 60 s; {parts}"))

    base = config.load(config.config_dir() / "paper_250kg.yaml", {"uav.wing_area": 0.0})
    n = args.n
    axes = [parse_axis(f"uav.mass=50:250:{n}"), parse_axis(f"receiver.charge_pressure_gauge=0.5e6:3.0e6:{n}")]
    for until in ("separation", "settled"):
        sweep, wall, cpu = timed(lambda until=until: run_sweep(base, axes, until=until))
        settled = int(sweep.result.settled.sum())
        note = "goal < 20 s" if until == "settled" else "launch fields only"
        if until == "settled":
            note += f"; settled {settled}/{n * n}, mean settle_time {np.nanmean(sweep.result.settle_time):.2f} s"
        rows.append((f"sweep {n}x{n} mass x pressure, to {until}", n * n, wall, cpu, note))
    with tempfile.TemporaryDirectory() as tmp:
        _, wall, cpu = timed(lambda: write_csv(sweep, Path(tmp) / "sweep.csv"))
        rows.append((f"  write_csv of the {n * n} rows", n * n, wall, cpu, ""))
    if not args.skip_design:
        m = max(2, n // 2)
        d_axes = [parse_axis(f"uav.mass=50:150:{m}"), parse_axis(f"launcher.elevation_deg=0:20:{m}")]
        design_base = config.load(None, {"uav.wing_area": 0.0})
        _, wall, cpu = timed(lambda: run_sweep(design_base, d_axes, target_speed=17.5, until="separation"))
        rows.append((f"sweep {m}x{m} --target-speed 17.5, to separation", m * m, wall, cpu, "inverse design at every point"))

    print("bench_reproduce (one process, numpy on one core; launches/s over wall time)")
    print(f"{'run':<48} {'items':>7} {'wall s':>8} {'CPU s':>8} {'items/s':>9}  note")
    for name, count, wall, cpu, note in rows:
        print(f"{name:<48} {count:>7} {wall:>8.2f} {cpu:>8.2f} {count / wall:>9.0f}  {note}")


if __name__ == "__main__":
    main()
