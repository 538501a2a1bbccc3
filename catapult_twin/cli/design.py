"""``catapult-twin design``: the charge pressure for a target launch speed."""

from __future__ import annotations

import argparse
import json

from .common import add_config_arguments, load_params


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--target-speed", type=float, required=True, metavar="M_PER_S", help="launch speed to reach, m/s")
    add_config_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print JSON")


def run(args: argparse.Namespace) -> int:
    from ..model.design import design_pressure

    # one design: the interpreted kernel (5-7 runs to separation, ~15 ms) beats importing numba (~1 s)
    design = design_pressure(load_params(args), args.target_speed, compiled=False)
    if args.json:
        print(json.dumps({"charge_pressure_gauge": design.charge_pressure_gauge, "launch_speed": design.launch_speed}, allow_nan=False))
    else:
        print(f"charge_pressure_gauge  {design.charge_pressure_gauge:12.0f} Pa  ({design.charge_pressure_gauge / 1e6:.4f} MPa)")
        print(f"launch_speed           {design.launch_speed:12.4f} m/s")
    return 0
