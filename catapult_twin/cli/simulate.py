"""``catapult-twin simulate``: one launch, the LaunchResult as a table or JSON."""

from __future__ import annotations

import argparse
import json

from .common import add_config_arguments, load_params


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print the LaunchResult as JSON")


def run(args: argparse.Namespace) -> int:
    from ..model import simulate
    from .prints import result_table

    params = load_params(args)
    run_ = simulate(params, series=False, compiled=False)  # one launch: interpreted beats importing numba (~1 s)
    if args.json:
        print(json.dumps(run_.result.to_dict(), indent=2, allow_nan=False))  # strict JSON: null where undefined
    else:
        print(result_table(run_.result, run_))
    return 0
