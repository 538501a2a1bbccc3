"""``catapult-twin calibrate LOG.mcap [LOG.mcap ...] --fit KEY[,KEY...] [--from PRESET] --out DIR``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("logs", nargs="+", metavar="LOG.mcap", help="launch logs (MCAP; the topics of docs/studies.md)")
    parser.add_argument("--fit", action="append", required=True, metavar="KEY[,KEY...]", help="the dotted keys to fit (real-valued)")
    parser.add_argument("--from", dest="config", metavar="PRESET", help="YAML preset the fit starts from and that holds every other key (default: config/paper_50kg.yaml)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="override one dotted key of the preset")
    parser.add_argument(
        "--per-log", default=",".join(_per_log_default()), metavar="KEY[,KEY...]",
        help="fitted keys that get one value per log, e.g. the charge pressure of each launch (default: %(default)s; '' = none)",
    )  # fmt: skip
    parser.add_argument("--noise", action="append", default=[], metavar="CHANNEL=SIGMA",
                        help="fix a channel's noise (1 sigma, SI): position, speed, pressure, launch_speed (default: estimated)")  # fmt: skip
    parser.add_argument("--out", default="calibration", metavar="DIR", help="output directory (default ./calibration)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    parser.add_argument("--no-plot", action="store_true", help="no residual PNGs")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _per_log_default() -> tuple[str, ...]:
    from ..studies.calibrate import PER_LOG_DEFAULT

    return PER_LOG_DEFAULT


def _noise(items: list[str]) -> dict[str, float]:
    from ..model.config import ConfigError

    out = {}
    for item in items:
        channel, sep, text = item.partition("=")
        try:
            out[channel.strip()] = float(text)
        except ValueError:
            raise ConfigError("--noise", item, "expected CHANNEL=SIGMA with a number, e.g. pressure=5000") from None
        if not sep:
            raise ConfigError("--noise", item, "expected CHANNEL=SIGMA")
    return out


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..log.reader import BadLogFileError
    from ..model.config import load, parse_assignment
    from ..studies import calibration_data, calibration_output
    from ..studies.calibrate import check_keys, fit
    from .app import UsageError

    keys = check_keys([k for item in args.fit for k in item.split(",")])
    per_log = [k.strip() for k in args.per_log.split(",") if k.strip()]
    base = load(args.config, dict(parse_assignment(item) for item in args.overrides))
    noise = _noise(args.noise)
    logs = []
    for path in args.logs:
        try:
            logs.append(calibration_data.load(path))
        except BadLogFileError as exc:
            raise UsageError(f"catapult-twin calibrate: {exc}") from None
    with tqdm(desc="calibrate", unit="run", file=sys.stderr, leave=False, disable=args.quiet or not sys.stderr.isatty()) as bar:
        result = fit(logs, base, keys, per_log, noise, progress=bar.update)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pngs = []
    if not args.no_plot:
        for i, lg in enumerate(logs):
            name = f"residuals_{lg.path.name.removesuffix('.mcap')}.png"
            pngs.append(calibration_output.residual_plot(result, i, out / name).name)
    params_name = "calibrated.params.yaml"
    (out / params_name).write_text(calibration_output.params_yaml(result, [str(p) for p in args.logs]), encoding="utf-8")
    summary = calibration_output.summary(result)
    summary["params_file"] = params_name
    text = json.dumps(summary, indent=2, allow_nan=False)
    (out / "calibration.json").write_text(text + "\n", encoding="utf-8")
    (out / "calibration.md").write_text(calibration_output.markdown(summary, pngs, params_name), encoding="utf-8")
    for w in result.warnings:
        print(f"catapult-twin calibrate: warning: {w}", file=sys.stderr)
    if args.json:
        print(text)
    else:
        for x in summary["fitted"]:
            lo, hi = x["ci95"]
            print(f"{x['name']} = {x['value']:.6g} {x['unit']}  (95 %: {lo:.6g} .. {hi:.6g})")
        for name in ("calibration.md", "calibration.json", params_name, *pngs):
            print(out / name)
    return 0
