"""``catapult-twin`` (also ``python -m catapult_twin``): the command line.

Each subcommand lives in ``catapult_twin/cli/<name>.py`` with ``add_arguments(parser)``
and ``run(args) -> int``; it is imported only when used, so ``simulate`` never loads ROS.
Bad arguments or configuration: one line on stderr, exit status 2, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .. import __version__

#: subcommand -> (module, one-line help)
SUBCOMMANDS = {
    "simulate": ("catapult_twin.cli.simulate", "run one launch offline and print its LaunchResult"),
    "design": ("catapult_twin.cli.design", "find the charge pressure for a target launch speed"),
    "reproduce": ("catapult_twin.cli.reproduce", "reproduce the paper's Figures 6-12 (PNG) and its claims table"),
    "sweep": ("catapult_twin.cli.sweep", "grid over one or two parameters: CSV of every LaunchResult field and a PNG"),
    "montecarlo": ("catapult_twin.cli.montecarlo", "Monte-Carlo dispersion: launch speed, peak g, unsafe-launch probabilities, sensitivity"),
    "calibrate": ("catapult_twin.cli.calibrate", "fit model parameters to recorded launches (MCAP): values, intervals, a params file"),
    "sim": ("catapult_twin.node.main", "start the ROS 2 node (same as `ros2 run catapult_twin sim`); with --no-ros the MAVLink-only twin"),
    "replay": (
        "catapult_twin.cli.replay",
        "republish a launch log (MCAP) into ROS 2, or (--mavlink URL) its MAVLink stream to a ground station (same as `ros2 run catapult_twin replay`)",
    ),
    "report": ("catapult_twin.cli.report", "figure and summary of a launch log, or a table of a directory of them"),
    "scenario": ("catapult_twin.cli.scenario", "run YAML scenario files against a twin (exit 0/1/2; --junit OUT.xml)"),
    "salvage": ("catapult_twin.cli.salvage", "complete the launch logs a crash left unfinished (.mcap.part), a file or a directory"),
}

#: Subcommands that take their own argv (ROS arguments pass through untouched).
PASSTHROUGH = {"sim", "replay"}

EXIT_USAGE = 2


class UsageError(Exception):
    """A user error: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2, no usage dump
        raise UsageError(f"{self.prog}: {message}")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="catapult-twin", description="Digital twin of a pneumatic UAV catapult.")
    parser.add_argument("--version", action="version", version=f"catapult_twin {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name not in PASSTHROUGH:
            importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["sim"] and "--no-ros" in argv[1:]:  # the MAVLink-only twin: never imports rclpy
        return importlib.import_module("catapult_twin.standalone.main").main(argv[1:])
    if argv and argv[0] in PASSTHROUGH:
        return importlib.import_module(SUBCOMMANDS[argv[0]][0]).main(argv[1:]) or 0
    from ..model.config import ConfigError
    from ..model.design import DesignError

    try:
        args = _parser().parse_args(argv)
        if args.command is None:
            _parser().print_help()
            return EXIT_USAGE
        return importlib.import_module(SUBCOMMANDS[args.command][0]).run(args)
    except (UsageError, ConfigError, DesignError) as exc:
        print(f"catapult-twin: error: {exc}" if not str(exc).startswith("catapult-twin") else f"{exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
