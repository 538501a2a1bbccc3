"""Subcommands of ``catapult-twin``; shared argument helpers."""

from __future__ import annotations

import argparse
from typing import Any


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """``[CONFIG.yaml] [--set key=value ...]``, the common configuration arguments."""
    parser.add_argument("config", nargs="?", help="YAML preset (default: config/paper_50kg.yaml)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="override one dotted key")


def load_params(args: argparse.Namespace, extra: dict[str, Any] | None = None):
    """Validated parameters from the preset and ``--set`` overrides (ConfigError on bad input)."""
    from ..model.config import load, parse_assignment

    overrides = dict(parse_assignment(item) for item in args.overrides)
    overrides.update(extra or {})
    return load(args.config, overrides)
