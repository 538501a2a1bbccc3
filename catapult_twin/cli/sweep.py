"""``catapult-twin sweep KEY=START:STOP:N [KEY=...] [CONFIG] [--set ...] [--out DIR] [--target-speed V]``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

#: Grids of at least this many points show a progress bar.
PROGRESS_FROM = 200


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--workers = {text!r}: a whole number >= 1") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"--workers = {n}: out of range, allowed >= 1")
    return n


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "items",
        nargs="+",
        metavar="KEY=START:STOP:N | CONFIG",
        help="one or two swept dotted keys (N evenly spaced values, ends included), and optionally a YAML preset",
    )
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="override one dotted key")
    parser.add_argument("--out", default="sweep", metavar="DIR", help="output directory for sweep.csv and sweep.png (default ./sweep)")
    parser.add_argument("--target-speed", type=float, metavar="M_PER_S", help="solve each point's charge pressure for this launch speed")
    parser.add_argument(
        "--until", choices=("settled", "separation"), default="settled",
        help="run each launch to settling (every field) or only to separation (launch fields; much faster)",
    )  # fmt: skip
    parser.add_argument("--dask", metavar="ADDRESS", help="run the grid in chunks on a Dask cluster, e.g. tcp://HOST:8786 (needs catapult_twin[studies])")
    parser.add_argument(
        "--workers", type=_workers, default=None, metavar="N",
        help="worker processes for the launches (default: every core; the results do not depend on it)",
    )  # fmt: skip
    parser.add_argument("--no-plot", action="store_true", help="write only the CSV")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..model.config import load, parse_assignment
    from ..studies.sweep import parse_axis, run_sweep, write_csv
    from .app import UsageError

    specs = [item for item in args.items if "=" in item]
    configs = [item for item in args.items if "=" not in item]
    if len(configs) > 1:
        raise UsageError(f"catapult-twin sweep: one CONFIG at most, got {' '.join(configs)}")
    if not specs:
        raise UsageError("catapult-twin sweep: give at least one KEY=START:STOP:N")
    axes = [parse_axis(s) for s in specs]
    base = load(configs[0] if configs else None, dict(parse_assignment(item) for item in args.overrides))
    total = 1
    for a in axes:
        total *= len(a.values)

    bars = {}

    def progress(stage: str, done: int, n: int) -> None:
        from tqdm import tqdm

        bar = bars.get(stage)
        if bar is None:
            bar = bars[stage] = tqdm(total=n, desc=stage, unit="launch", file=sys.stderr, leave=False)
        bar.update(done - bar.n)

    show = not args.quiet and total >= PROGRESS_FROM
    runner = None
    if args.dask:
        from ..studies.runners import DaskRunner

        runner = DaskRunner(args.dask)
    start = time.perf_counter()
    try:
        sweep = run_sweep(
            base, axes, args.target_speed, until=args.until, progress=progress if show else None, runner=runner, workers=args.workers
        )
    finally:
        for bar in bars.values():
            bar.close()
        if runner is not None:
            runner.close()
    elapsed = time.perf_counter() - start
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = write_csv(sweep, out / "sweep.csv")
    print(csv_path)
    if not args.no_plot:
        from ..studies.sweep_plot import plot_sweep

        print(plot_sweep(sweep, out / "sweep.png"))
    print(f"sweep: {total} points in {elapsed:.1f} s ({total / elapsed:.0f} launches/s)", file=sys.stderr)
    return 0
