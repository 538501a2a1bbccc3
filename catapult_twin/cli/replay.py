"""``replay FILE``: a launch log played again — into ROS 2, to a ground station over MAVLink, or both.

    catapult-twin replay FILE.mcap [ROS replay options]                 (log/replay.py: ROS 2 only)
    catapult-twin replay FILE.mcap --mavlink URL [--rate R] [--loop] [--start-offset S]
        [--signing-key FILE] [--wait-for-gcs S] [--ros [ROS replay options]]

With ``--mavlink URL`` the recorded MAVLink stream (the frames the twin *sent*, from the
log-only channel ``<node>/mavlink``, msg_docs/log_format.md) goes to a ground station at
the recorded intervals divided by ``--rate``, so a ground station can be regression-tested
against a recorded launch. Each frame is packed afresh (``mavlink/resend.py``: new sequence
numbers, the recorded ids, a new signature with ``--signing-key``) and paced by the log
replay's own loop (``log/replay.play``). This module parses and calls. ``URL`` is any of the
link's connection strings (udpout, udpin, tcp, tcpin, serial); for the kinds where the ground
station must come first (udpin, tcpin, tcp) the replay waits up to ``--wait-for-gcs`` s.

Without ``--ros`` this never imports rclpy (a ground-station CI needs no ROS); with ``--ros``
the node's topics are republished too (every option of ``log/replay.py``), on the same timeline.
Bad files or arguments: one line on stderr, exit status 2; no ground station in time: exit 1.
"""

from __future__ import annotations

import argparse
import sys

from ..log import mavlink_channel
from ..log.reader import BadLogFileError, read
from ..log.replay import OneLineParser, ReplayError, check_timeline, mavlink_channel_id, play_to_sinks, schedule

EXIT_USAGE = 2
EXIT_NO_GCS = 1
#: Default wait for a ground station on the kinds where it must connect first, s.
DEFAULT_WAIT_FOR_GCS = 10.0


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="replay", description="Send a launch log's recorded MAVLink stream to a ground station.")
    p.add_argument("file", help="launch log, FILE.mcap")
    p.add_argument("--mavlink", required=True, metavar="URL", help="ground station connection string, e.g. udpout:127.0.0.1:14550")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (> 0), default 1")
    p.add_argument("--loop", action="store_true", help="start over at the end, until interrupted")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S", help="skip the first S seconds of the log (>= 0)")
    p.add_argument("--signing-key", metavar="FILE", help="sign the frames afresh with this passphrase file (as mavlink.signing_key_file)")
    p.add_argument(
        "--wait-for-gcs", type=float, default=DEFAULT_WAIT_FOR_GCS, metavar="S", help="udpin/tcpin/tcp: wait up to S s for the ground station"
    )
    p.add_argument("--ros", action="store_true", help="also republish the node's topics into ROS 2 (options of the ROS replay follow)")
    return p


def _split(argv: list[str]) -> tuple[list[str], list[str]]:
    """(this module's arguments, the rest for the ROS replay): FILE goes to both."""
    own_flags = {"--mavlink": 1, "--signing-key": 1, "--wait-for-gcs": 1, "--ros": 0, "--rate": 1, "--start-offset": 1, "--loop": 0}
    shared = {"--rate", "--start-offset", "--loop"}
    own, rest, i, have_file = [], [], 0, False
    while i < len(argv):
        arg = argv[i]
        name = arg.split("=", 1)[0]
        if name in own_flags:
            n = 0 if "=" in arg else own_flags[name]
            chunk = argv[i : i + 1 + n]
            own += chunk
            if name in shared:
                rest += chunk
            i += 1 + n
            continue
        if arg == "--ros-args":  # ROS arguments run to the end (or to a lone --)
            rest += argv[i:]
            break
        if not arg.startswith("-") and not have_file:
            own.append(arg)  # FILE
            have_file = True
        rest.append(arg)
        i += 1
    return own, rest


def wants_mavlink(argv: list[str]) -> bool:
    """True when the command line asks for the MAVLink replay (before any --ros-args)."""
    head = argv[: argv.index("--ros-args")] if "--ros-args" in argv else argv
    return any(a == "--mavlink" or a.startswith("--mavlink=") for a in head)


def main(argv: list[str] | None = None) -> int:
    """Entry point (``catapult-twin replay``, ``ros2 run catapult_twin replay``); returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not wants_mavlink(argv):
        from ..log import replay as ros_replay

        return ros_replay.main(argv)
    own, rest = _split(argv)
    try:
        args = parser().parse_args(own)
        check_timeline(args.rate, args.start_offset)
        if not args.wait_for_gcs >= 0:
            raise ReplayError(f"--wait-for-gcs = {args.wait_for_gcs}: must be >= 0")
        from ..mavlink.endpoint import parse_url
        from ..mavlink.signing import signing_key_from_file

        try:
            parse_url(args.mavlink)
            key = signing_key_from_file(args.signing_key) if args.signing_key else None
        except ValueError as exc:
            raise ReplayError(str(exc).replace("mavlink.url", "--mavlink").replace("mavlink.signing_key_file", "--signing-key")) from None
        log = None if args.ros else read(args.file)
        record = mavlink_channel_id(log) if log is not None else None
    except (ReplayError, BadLogFileError) as exc:
        text = str(exc)
        print(text if text.startswith("replay") else f"replay: error: {text}", file=sys.stderr)
        return EXIT_USAGE
    from ..mavlink.resend import open_link

    try:
        resender = open_link(args.mavlink, args.wait_for_gcs, key)
    except (OSError, TimeoutError) as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return EXIT_NO_GCS
    sink = mavlink_channel.SentFrames(resender.send_frame)
    try:
        if args.ros:
            from ..log import replay as ros_replay

            return ros_replay.main(rest, extra=lambda lg: {mavlink_channel_id(lg): sink})
        events = schedule(log, {record}, args.start_offset, None)
        counted = [0]

        def report(_records: int) -> None:  # per round: the frames sent (the record's received ones are not)
            print(f"replay: sent {resender.sent - counted[0]} MAVLink frames from {args.file} to {args.mavlink}", file=sys.stderr)
            counted[0] = resender.sent

        return play_to_sinks(events, {record: sink}, args.rate, args.loop, report)
    finally:
        resender.close()


if __name__ == "__main__":
    sys.exit(main())
