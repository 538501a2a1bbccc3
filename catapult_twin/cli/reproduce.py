"""``catapult-twin reproduce``: the paper's Figures 6-12 as PNG and its claims table (claims.md)."""

from __future__ import annotations

import argparse
import sys
import time


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="reproduction", metavar="DIR", help="output directory (default: ./reproduction)")
    parser.add_argument("--dpi", type=int, default=100, help="PNG resolution, dots per inch (default 100)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    from ..studies.reproduce import reproduce

    if not 20 <= args.dpi <= 600:
        from .app import UsageError

        raise UsageError(f"catapult-twin reproduce: --dpi {args.dpi}: must be in [20, 600]")
    start = time.perf_counter()
    say = None if args.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    done = reproduce(args.out, progress=say, dpi=args.dpi)
    for path in done.figures:
        print(path)
    print(done.claims_path)
    for c in done.claims:
        print(f"claim {c.number}: {c.verdict}")
    print(f"reproduce: {time.perf_counter() - start:.1f} s", file=sys.stderr)
    return 0
