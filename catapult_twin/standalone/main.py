"""``catapult-twin sim --no-ros [--params-file FILE] [-p KEY:=VALUE ...]``: the MAVLink-only twin.

For ground-station teams without ROS: the twin's core in real time (or at ``time_scale``) with
the MAVLink link and the MCAP launch log, configured with the node's parameter names and YAML
files (the node's params files work as they are), validated the same way: a bad key or value
is one line naming it and the allowed range, exit status 2. SIGINT (Ctrl-C) or SIGTERM stops it
cleanly (the launch log closed), exit status 0; a second one ends it at once. It never imports
rclpy. A ground station connects to it exactly as to the node (msg_docs/mavlink.md).
"""

from __future__ import annotations

import argparse
import sys

USAGE = "sim --no-ros [--params-file FILE] [-p KEY:=VALUE ...] [--name NAME]"
EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2
        print(f"sim: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def parser() -> argparse.ArgumentParser:
    """The arguments of the MAVLink-only twin."""
    p = _Parser(prog="catapult-twin sim --no-ros", usage=USAGE, description=__doc__.splitlines()[0])
    p.add_argument("--no-ros", action="store_true", required=True, help="run without ROS (the MAVLink link and the launch log)")
    p.add_argument("--params-file", action="append", default=[], metavar="FILE", help="a ROS 2 parameters file (the node's)")
    p.add_argument("-p", dest="sets", action="append", default=[], metavar="KEY:=VALUE", help="one parameter, as ros2 run's -p")
    p.add_argument("--name", default="catapult", help="the twin's name (the node's name: topic names in the log, status names)")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run until SIGINT / SIGTERM; returns the exit status."""
    args = parser().parse_args(sys.argv[1:] if argv is None else argv)
    from ..model.config import ConfigError
    from ..plugin_api import observers as plugins
    from ..twin.faults import FaultError
    from ..twin.signals import StopSignals
    from .params_file import configuration
    from .runner import StandaloneTwin

    try:
        specs = {spec.name: spec for module in plugins.load_plugins() for spec in module.PARAMETERS}
        values = configuration(args.params_file, args.sets, specs, args.name)
        stop = StopSignals()
        twin = StandaloneTwin(values, specs, node_name=args.name)
    except (ConfigError, FaultError) as exc:
        print(f"sim: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    crashed = False
    try:
        twin.start()
        twin.wait(lambda: stop.requested is not None)
    except BaseException:
        crashed = True
        raise
    finally:
        twin.stop("crashed" if crashed else "shutdown")
    return 0


if __name__ == "__main__":
    sys.exit(main())
