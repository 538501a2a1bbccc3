"""``catapult-twin scenario FILE.yaml [FILE ...] [--start | --attach NODE] [--junit OUT.xml]``.

Runs YAML scenario files (docs/testing.md) against a twin: by default (``--start``) a twin of
its own per scenario, on a private ROS domain with DDS on localhost; ``--attach /catapult`` drives
a node already running on this ROS_DOMAIN_ID (``--mavlink URL``: the ground-station side of its
MAVLink link, for ``mavlink`` steps). Exit 0 when every expectation held, 1 when one failed
(the step, what was expected and what came are printed) or a twin failed, 2 for a malformed
file (one line: ``FILE:LINE: what``) or bad arguments.
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE.yaml", help="scenario files (one scenario each)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--start", action="store_true", help="start a twin for each scenario (the default)")
    mode.add_argument("--attach", metavar="NODE", help="drive the running node NODE (e.g. /catapult) instead")
    parser.add_argument(
        "--mavlink", metavar="URL", help="with --attach: the ground station's MAVLink URL (e.g. udpin:127.0.0.1:14550)"
    )
    parser.add_argument("--junit", metavar="OUT.xml", help="write JUnit XML, one testcase per scenario")
    parser.add_argument("--time-scale", type=float, metavar="X", help="with --start: override the scenarios' time_scale")
    parser.add_argument("--log-dir", metavar="DIR", help="with --start: record MCAP launch logs into DIR")
    parser.add_argument("--quiet", action="store_true", help="print only one line per scenario")


def run(args: argparse.Namespace) -> int:
    from ..client.scenario import run_scenario
    from ..client.scenario_file import ScenarioFileError, load
    from .app import UsageError

    if args.attach is None and args.mavlink:
        raise UsageError("catapult-twin scenario: --mavlink goes with --attach (--start links the twin itself)")
    if args.time_scale is not None and not 0.01 <= args.time_scale <= 100.0:
        raise UsageError(f"catapult-twin scenario: --time-scale {args.time_scale:g}: must be in [0.01, 100]")
    try:
        scenarios = [load(path) for path in args.files]
    except ScenarioFileError as exc:
        raise UsageError(f"catapult-twin scenario: {exc}") from None
    say = (lambda _: None) if args.quiet else (lambda line: print(line, flush=True))
    outcomes = []
    for sc in scenarios:
        if not args.quiet:
            print(f"scenario {sc.name} ({sc.path})", flush=True)
        o = run_scenario(sc, attach=args.attach, gcs_url=args.mavlink, time_scale=args.time_scale, log_dir=args.log_dir, say=say)
        outcomes.append(o)
        word = {"passed": "PASS", "failed": "FAIL", "error": "ERROR"}[o.status]
        print(f"{word} {sc.name} ({o.duration:.1f} s){': ' + o.message if o.message else ''}", flush=True)
        if o.status == "error" and o.detail and not args.quiet:
            print(o.detail[-3000:], file=sys.stderr)
    if args.junit:
        from ..client.junit import write_junit

        print(f"wrote {write_junit(outcomes, args.junit)}")
    passed = sum(o.passed for o in outcomes)
    print(f"{passed} of {len(outcomes)} scenarios passed")
    return 0 if passed == len(outcomes) else 1
