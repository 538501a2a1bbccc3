"""``catapult-twin montecarlo [PRESET] --vary KEY=DIST ... --n N --seed S --out DIR``: dispersion of launches."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", nargs="?", metavar="PRESET", help="YAML preset (default: config/paper_50kg.yaml)")
    parser.add_argument(
        "--vary", action="append", default=[], metavar="KEY=DIST", required=True,
        help="a varied dotted key: normal:MEAN:STD | uniform:LO:HI | triangular:LO:MODE:HI (truncated to the key's range)",
    )  # fmt: skip
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override one dotted key; also the limits uav.min_launch_speed, uav.max_accel_g, uav.min_speed_margin",
    )  # fmt: skip
    parser.add_argument("--n", type=int, default=1000, help="number of samples (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0): same seed, same samples and results")
    parser.add_argument("--out", default="montecarlo", metavar="DIR", help="output directory (default ./montecarlo)")
    parser.add_argument("--workers", type=int, metavar="N", help="run the chunks on N local processes (0 = every core)")
    parser.add_argument("--dask", metavar="ADDRESS", help="run the chunks on a Dask cluster, e.g. tcp://HOST:8786 (needs catapult_twin[studies])")
    parser.add_argument(
        "--sobol", type=int, nargs="?", const=256, metavar="N_BASE",
        help="also Sobol indices through SALib, N_BASE * (keys + 2) extra runs (default N_BASE 256, a power of two)",
    )  # fmt: skip
    parser.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    parser.add_argument("--no-plot", action="store_true", help="no PNGs")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _bar(args, total: int, what: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=what, unit="launch", file=sys.stderr, leave=False, disable=args.quiet or not sys.stderr.isatty())


def run(args: argparse.Namespace) -> int:
    from ..model.config import load, parse_assignment
    from ..studies import montecarlo as mc_mod
    from ..studies import montecarlo_output as output
    from ..studies import sensitivity
    from ..studies.runners import make_runner
    from ..studies.sampling import parse_vary

    varies = [parse_vary(text) for text in args.vary]
    overrides = dict(parse_assignment(item) for item in args.overrides)
    physics, limits = mc_mod.split_limits(overrides)
    base = load(args.config, physics)
    if args.sobol is not None:
        sensitivity.check_sobol_base(args.sobol)
        try:
            import SALib  # noqa: F401
        except ImportError:
            from ..studies.runners import INSTALL_HINT
            from .app import UsageError

            raise UsageError(f"catapult-twin montecarlo: --sobol needs SALib, which is not installed: {INSTALL_HINT}") from None
    out = Path(args.out)
    runner = make_runner(args.workers, args.dask)
    try:
        with _bar(args, args.n, "montecarlo") as bar:
            study = mc_mod.run_montecarlo(base, varies, args.n, args.seed, runner, limits, progress=bar.update)
        sens = {"spearman": sensitivity.spearman(study), "sobol": None}
        if args.sobol is not None:
            n_runs = args.sobol * (len(varies) + 2)
            with _bar(args, n_runs, "sobol") as bar:
                sens["sobol"] = sensitivity.sobol(base, varies, args.sobol, args.seed, runner, progress=bar.update)
    finally:
        runner.close()
    out.mkdir(parents=True, exist_ok=True)
    files = {"csv": output.write_csv(study, out / "samples.csv").name}
    parquet = output.write_parquet(study, out / "samples.parquet")
    if parquet is not None:
        files["parquet"] = parquet.name
    pngs = {}
    if not args.no_plot:
        from ..studies import montecarlo_plot as plot

        pngs["histograms"] = plot.histograms(study, out / "histograms.png").name
        pngs["sensitivity"] = plot.sensitivity_chart(study, sens, out / "sensitivity.png").name
    files.update(pngs)
    files.update(summary_md="summary.md", summary_json="summary.json")
    meta = {"preset": args.config or "config/paper_50kg.yaml", "set": overrides, "varies": varies, "files": files}
    summary = output.summary(study, meta, sens)
    text = output.to_json(summary)
    (out / "summary.json").write_text(text + "\n", encoding="utf-8")
    (out / "summary.md").write_text(output.markdown(summary, pngs), encoding="utf-8")
    if args.json:
        print(text)
    else:
        for name in files.values():
            print(out / name)
    redrawn = sum(study.samples.redrawn.values())
    print(
        f"montecarlo: {len(study)} launches in {study.elapsed:.1f} s on {study.runner} "
        f"({redrawn} values redrawn into range, {study.samples.rejected} samples redrawn for the cross-checks)",
        file=sys.stderr,
    )
    return 0
