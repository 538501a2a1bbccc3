"""``replay FILE``: a launch log played again — into ROS 2, to a ground station over MAVLink, or both.

    catapult-twin replay FILE.mcap [ROS replay options]                 (log/replay.py: ROS 2 only)
    catapult-twin replay FILE.mcap --mavlink URL [--rate R] [--loop] [--start-offset S]
        [--signing-key FILE] [--wait-for-gcs S] [--ros [ROS replay options]]

With ``--mavlink URL`` the recorded MAVLink stream (the frames the twin *sent*, from the
log-only channel ``<node>/mavlink``, msg_docs/log_format.md) goes to a ground station at
the recorded intervals divided by ``--rate``, so a ground station can be regression-tested
against a recorded launch. Each frame is decoded with pymavlink and packed afresh from one
sender: new sequence numbers (0, 1, 2, ...), the recorded system/component ids, and a new
signature when ``--signing-key`` is given (unsigned otherwise), so a ground station that
checks sequence gaps or signing timestamps accepts the stream as live. ``URL`` is any of the
link's connection strings (udpout, udpin, tcp, tcpin, serial); for the kinds where the ground
station must come first (udpin, tcpin, tcp) the replay waits up to ``--wait-for-gcs`` s.

Without ``--ros`` this never imports rclpy (a ground-station CI needs no ROS); with ``--ros``
the node's topics are republished too (every option of ``log/replay.py``), on the same timeline.
Bad files or arguments: one line on stderr, exit status 2; no ground station in time: exit 1.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time

from ..log import mavlink_channel
from ..log.reader import BadLogFileError, LaunchLogFile, read
from ..log.replay import OneLineParser, ReplayError, sleep_until

EXIT_USAGE = 2
EXIT_NO_GCS = 1
#: Default wait for a ground station on the kinds where it must connect first, s.
DEFAULT_WAIT_FOR_GCS = 10.0
#: Connection kinds where the replay can send only after the ground station showed up.
WAIT_KINDS = ("udpin", "udp", "tcpin", "tcp")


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


def mavlink_channel_id(log: LaunchLogFile) -> int:
    """The id of the MAVLink record channel; ReplayError if the log has none."""
    ids = [c.id for c in log.channels.values() if c.type_name == mavlink_channel.TYPE_NAME]
    if not ids:
        raise ReplayError(f"{log.path}: no MAVLink record (channel of type {mavlink_channel.TYPE_NAME}; logs before the record have none)")
    return ids[0]


def sent_frames(log: LaunchLogFile, start_offset: float = 0.0) -> list[tuple[int, bytes]]:
    """(log time ns, raw frame) of every frame the twin sent, from ``start_offset`` s after the log's start."""
    cid = mavlink_channel_id(log)
    if not log.messages:
        return []
    start = min(t for t, *_ in log.messages) + round(start_offset * 1e9)
    out = []
    for t, _pub, c, data in log.messages:
        if c == cid and t >= start:
            _stamp, _frame_id, direction, _msgid, frame = mavlink_channel.decode(data)
            if direction == mavlink_channel.SENT:
                out.append((t, frame))
    return out


class Resender:
    """Decodes recorded frames and packs them afresh (new sequence numbers and signatures) onto a transport."""

    def __init__(self, transport, key: bytes | None):
        from pymavlink.dialects.v20 import common as mav2

        from ..mavlink.signing import enable_signing

        self.transport = transport
        self._decoder = mav2.MAVLink(None)
        self._decoder.robust_parsing = True
        # Recorded frames may carry the twin's signature: accept them unchecked (the key is not in the log).
        self._decoder.signing.allow_unsigned_callback = lambda _mav, _msg_id: True
        self._mav = mav2.MAVLink(self, srcSystem=1, srcComponent=1)
        self._key = key
        if key is not None:
            enable_signing(self._mav, key)
        self.sent = 0
        self.undecodable = 0

    def write(self, buf: bytes) -> None:  # the encoder's file
        self.transport.write(bytes(buf))

    def send_frame(self, frame: bytes) -> None:
        """One recorded frame, re-packed and sent (undecodable ones are counted and skipped)."""
        from ..mavlink.signing import follow_wall_clock

        self._decoder.buf, self._decoder.buf_index = bytearray(), 0  # every record is one whole frame
        msgs = self._decoder.parse_buffer(frame) or []
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                self.undecodable += 1
                continue
            self._mav.srcSystem, self._mav.srcComponent = msg.get_srcSystem(), msg.get_srcComponent()
            if self._key is not None:
                follow_wall_clock(self._mav)
            self._mav.send(msg)
            self.sent += 1
        self.transport.service()

    def publish(self, data: bytes) -> None:
        """A sink of the ROS replay's timeline: one MavlinkFrame record (CDR); received frames are skipped."""
        _stamp, _frame_id, direction, _msgid, frame = mavlink_channel.decode(data)
        if direction == mavlink_channel.SENT:
            self.send_frame(frame)


def play(frames: list[tuple[int, bytes]], resender: Resender, rate: float, stop) -> int:
    """Send the frames at their recorded intervals divided by ``rate``; returns how many went out."""
    if not frames:
        return 0
    t_first = frames[0][0]
    wall0 = time.perf_counter()
    before = resender.sent
    for t, frame in frames:
        if stop():
            break
        sleep_until(wall0 + (t - t_first) / rate * 1e-9)
        resender.send_frame(frame)
    return resender.sent - before


def open_link(url: str, wait_s: float, key: bytes | None):
    """The transport to the ground station, waited for where the ground station comes first."""
    from ..mavlink.transport import open_transport, parse_url

    endpoint = parse_url(url)
    transport = open_transport(endpoint, 1, 1)
    if endpoint.kind in WAIT_KINDS:
        deadline = time.monotonic() + wait_s
        while True:
            transport.service()
            transport.read()  # udpin learns the ground station's address from what it sends
            if transport.connected:
                break
            if time.monotonic() >= deadline:
                transport.close()
                raise TimeoutError(f"no ground station on {url} within {wait_s:g} s (--wait-for-gcs)")
            time.sleep(0.01)
    return Resender(transport, key)


def main(argv: list[str] | None = None) -> int:
    """Entry point (``catapult-twin replay``, ``ros2 run catapult_twin replay``); returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not wants_mavlink(argv):
        from ..log import replay as ros_replay

        return ros_replay.main(argv)
    own, rest = _split(argv)
    try:
        args = parser().parse_args(own)
        if not args.rate > 0:
            raise ReplayError(f"--rate = {args.rate}: must be > 0")
        if args.start_offset < 0:
            raise ReplayError(f"--start-offset = {args.start_offset}: must be >= 0")
        if not args.wait_for_gcs >= 0:
            raise ReplayError(f"--wait-for-gcs = {args.wait_for_gcs}: must be >= 0")
        from ..mavlink.signing import signing_key_from_file
        from ..mavlink.transport import parse_url

        try:
            parse_url(args.mavlink)
            key = signing_key_from_file(args.signing_key) if args.signing_key else None
        except ValueError as exc:
            raise ReplayError(str(exc).replace("mavlink.url", "--mavlink").replace("mavlink.signing_key_file", "--signing-key")) from None
        log = None if args.ros else read(args.file)
        frames = sent_frames(log, args.start_offset) if log is not None else []
    except (ReplayError, BadLogFileError) as exc:
        text = str(exc)
        print(text if text.startswith("replay") else f"replay: error: {text}", file=sys.stderr)
        return EXIT_USAGE
    try:
        resender = open_link(args.mavlink, args.wait_for_gcs, key)
    except (OSError, TimeoutError) as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return EXIT_NO_GCS
    try:
        if args.ros:
            from ..log import replay as ros_replay

            return ros_replay.main(rest, extra=lambda lg: {mavlink_channel_id(lg): resender})
        return _run_mavlink(args, frames, resender)
    finally:
        resender.transport.close()


def _run_mavlink(args, frames, resender: Resender) -> int:
    stopping = False

    def on_term(signum, frame):
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGTERM, on_term)
    try:
        while not stopping:
            sent = play(frames, resender, args.rate, lambda: stopping)
            print(f"replay: sent {sent} MAVLink frames from {args.file} to {args.mavlink}", file=sys.stderr)
            if not args.loop or not frames:
                break
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
