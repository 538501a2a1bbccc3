"""``replay FILE.mcap``: republish a logged launch into ROS 2 as the live twin published it.

    ros2 run catapult_twin replay FILE.mcap [--rate R] [--loop] [--start-offset S]
        [--topics T ...] [--clock [HZ]] [--delay S] [--wait-for-subscribers S] [--keep-alive]
        [--ros-args -r /catapult/state:=/pad2/state ...]

Every recorded topic of the node gets a publisher on its original name (ROS remapping
applies) with the recorded QoS (``offered_qos_profiles``: reliability, durability, depth —
so latched topics are transient_local again), except the log-only channels (``<node>/physics``
and ``<node>/mavlink``: no ROS topic of the node) and a recorded ``/clock`` (the twin's own
clock at ``time_scale`` != 1: played into a graph that has a clock source it would make two).
The recorded CDR is published as is (raw bytes, no re-serialization) at the recorded log-time
intervals divided by ``--rate``. ``--clock`` publishes ``rosgraph_msgs/Clock`` with the log time
on ``/clock`` (at HZ of log time, default 100, and before each message), so subscribers on
``use_sim_time`` see the recorded clock; ``--topics /clock`` (without ``--clock``) replays the
recorded ``/clock`` messages instead.

Discovery takes a moment (~0.2 s here): messages published before a subscriber has matched
are lost to it. So by default the replay first waits, at most ``DEFAULT_WAIT`` s, until
every replayed topic has a subscriber, or until subscribers have been found and no new
one matched for ``DISCOVERY_QUIET`` s (discovery is over), then ``MATCH_GRACE`` s after the
last match (the subscriber's side of it); it says so on stderr, and what it found. ``--wait-for-subscribers S`` waits up to S s for a subscriber on every topic (no
early start: the caller knows who subscribes); ``--wait-for-subscribers 0`` starts at once.
At the end, the reliable publishers wait (``ACK_WAIT`` s at most) until their messages are
acknowledged, as ``ros2 bag play --wait-for-all-acked`` does.

Bad files (not MCAP, not profile ros2, truncated, unknown schema, no such topic): one
line on stderr, exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import math
import signal
import sys
import time

from . import mavlink_channel
from .reader import BadLogFileError, ChannelInfo, LaunchLogFile, read

EXIT_USAGE = 2
#: The clock topic: a recorded one is not replayed unless named in --topics.
CLOCK_TOPIC = "/clock"
#: The last part of a wait is a busy spin (time.sleep wakes up to ~0.1 ms late); short, so a
#: mostly sleeping process keeps its scheduling priority on a busy machine, s.
SPIN_WINDOW = 0.0003
DEFAULT_CLOCK_HZ = 100.0
#: Longest wait for subscribers before the replay starts (--wait-for-subscribers), s.
DEFAULT_WAIT = 3.0
#: Subscribers found and none new for this long: discovery is over, the replay starts, s.
#: 0.5 s lost a subscriber's first messages once in a full test run on 2 loaded cores: its
#: second topic matched later than that after its first.
DISCOVERY_QUIET = 1.0
#: At the end, wait at most this long for the subscribers to acknowledge what the reliable
#: publishers sent (``wait_for_acks``), s.
ACK_WAIT = 2.0
#: After the last subscriber matched, wait this much more before the first message, s: the
#: publisher counts a subscriber when it has discovered it, and the subscriber may discover
#: the publisher a moment later; what is sent between is lost to it unless the history keeps
#: it (a latched topic keeps only its last message).
MATCH_GRACE = 0.2


class ReplayError(Exception):
    """A bad file or argument: one line, exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are ReplayError (one line, exit status 2), no usage dump."""

    def error(self, message):
        raise ReplayError(f"{self.prog}: {message}")


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="replay", description="Republish a catapult_twin launch log (MCAP) into ROS 2.")
    p.add_argument("file", help="launch log, FILE.mcap")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (> 0), default 1")
    p.add_argument("--loop", action="store_true", help="start over at the end, until interrupted")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S", help="skip the first S seconds of the log (>= 0)")
    p.add_argument("--topics", nargs="+", metavar="T", help="replay only these topics (recorded names; /clock: the recorded clock, not replayed otherwise)")
    p.add_argument(
        "--clock", nargs="?", const=DEFAULT_CLOCK_HZ, type=float, metavar="HZ", help=f"publish /clock from the log time (default {DEFAULT_CLOCK_HZ:g} Hz)"
    )
    p.add_argument("--delay", type=float, default=0.0, metavar="S", help="wait S seconds after creating the publishers (discovery)")
    p.add_argument(
        "--wait-for-subscribers",
        type=float,
        default=None,
        metavar="S",
        help=(
            f"before replaying, wait up to S seconds until every replayed topic has a subscriber; by default up to "
            f"{DEFAULT_WAIT:g} s, starting early once subscribers were found and none new matched for {DISCOVERY_QUIET:g} s; "
            f"0: start at once"
        ),
    )
    p.add_argument("--keep-alive", action="store_true", help="after the end, keep the publishers (latched topics) until interrupted")
    return p


def message_class(type_name: str):
    """The rclpy message class of ``pkg/msg/Name`` (importlib; ReplayError if not installed)."""
    parts = type_name.split("/")
    if len(parts) != 3:
        raise ReplayError(f"unknown schema {type_name!r}: expected pkg/msg/Name")
    pkg, sub, name = parts
    try:
        return getattr(importlib.import_module(f"{pkg}.{sub}"), name)
    except (ImportError, AttributeError):
        raise ReplayError(f"unknown schema {type_name!r}: no Python message type {pkg}.{sub}.{name} installed") from None


def select(log: LaunchLogFile, topics: list[str] | None, clock: bool) -> list[ChannelInfo]:
    """The channels to replay, checked: cdr, ros2msg, an installed message type."""
    by_topic = log.by_topic()
    if topics:
        missing = [t for t in topics if t not in by_topic]
        if missing:
            raise ReplayError(f"{log.path}: no topic {', '.join(missing)} (recorded: {', '.join(sorted(by_topic))})")
        chosen = [by_topic[t] for t in topics]
        log_only = [c.topic for c in chosen if c.log_only]
        if log_only:
            raise ReplayError(f"{', '.join(log_only)} is a log-only channel (no ROS message type to publish it)")
    else:
        # a recorded /clock (the twin's own at time_scale != 1) would be a second clock source
        # in a graph that has one: replayed only when asked for by name
        chosen = [c for c in log.channels.values() if not c.log_only and c.topic != CLOCK_TOPIC]
    if clock:  # --clock's /clock, made from the log time, replaces a recorded one
        chosen = [c for c in chosen if c.topic != CLOCK_TOPIC]
    for c in chosen:
        if c.message_encoding != "cdr" or c.schema_encoding != "ros2msg":
            raise ReplayError(f"{log.path}: {c.topic}: encoding {c.message_encoding}/{c.schema_encoding}, expected cdr/ros2msg")
        message_class(c.type_name)
    return chosen


def schedule(log: LaunchLogFile, channel_ids: set[int], start_offset: float, clock_hz: float | None) -> list[tuple[int, int, bytes | None]]:
    """(log_time ns, channel id or -1 for /clock, data) in playback order from the offset on."""
    msgs = [(t, cid, data) for t, _pub, cid, data in log.messages if cid in channel_ids]
    if not log.messages:
        return []
    t0 = min(t for t, *_ in log.messages)
    start = t0 + round(start_offset * 1e9)
    events = [(t, cid, data) for t, cid, data in msgs if t >= start]
    if clock_hz:
        end = max((t for t, *_ in events), default=start)
        ticks = set(range(start, end + 1, round(1e9 / clock_hz))) | {t for t, *_ in events}
        events = sorted([(t, -1, None) for t in ticks] + events, key=lambda e: (e[0], e[1] != -1))  # clock first
    return events


def sleep_until(deadline: float) -> None:
    """Wait until ``time.perf_counter() >= deadline``: sleep, then spin the last SPIN_WINDOW."""
    while True:
        left = deadline - time.perf_counter()
        if left <= 0:
            return
        if left > SPIN_WINDOW:
            time.sleep(left - SPIN_WINDOW)


def play(events, publishers: dict[int, object], clock_pub, rate: float, stop, lateness: list | None = None) -> int:
    """Publish the events at their scaled times; returns how many messages went out.

    The one pacing loop of every replay: ``publishers`` are ROS publishers or any sink with
    ``publish(data)`` (``mavlink_channel.SentFrames``); without ``clock_pub`` it needs no ROS.
    ``lateness`` (benchmarks): gets, per message, how late it was published, s.
    """
    if not events:
        return 0
    t_first = events[0][0]
    wall0 = time.perf_counter()
    sent = 0
    last_clock = None
    for t, cid, data in events:
        if stop():
            break
        due = wall0 + (t - t_first) / rate * 1e-9
        sleep_until(due)
        if cid == -1:
            if clock_pub is not None and t != last_clock:
                from builtin_interfaces.msg import Time
                from rosgraph_msgs.msg import Clock

                sec, nsec = divmod(t, 1_000_000_000)
                clock_pub.publish(Clock(clock=Time(sec=sec, nanosec=nsec)))
                last_clock = t
            continue
        publishers[cid].publish(data)
        sent += 1
        if lateness is not None:
            lateness.append(time.perf_counter() - due)
    return sent


def play_rounds(events, publishers: dict[int, object], clock_pub, rate: float, loop: bool, stop, report) -> None:
    """``play`` once, or with ``loop`` again until ``stop()``; ``report(sent)`` after each round."""
    while not stop():
        report(play(events, publishers, clock_pub, rate, stop))
        if not loop or not events:
            break


def play_to_sinks(events, sinks: dict[int, object], rate: float, loop: bool, report) -> int:
    """The timeline to sinks alone, without ROS (the MAVLink replay on its own), until its end,
    SIGTERM or Ctrl-C; returns the exit status (0)."""
    stopping = False

    def on_term(signum, frame):
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGTERM, on_term)
    try:
        play_rounds(events, sinks, None, rate, loop, lambda: stopping, report)
    except KeyboardInterrupt:
        pass
    return 0


def check_timeline(rate: float, start_offset: float) -> None:
    """ReplayError unless ``--rate`` > 0 and ``--start-offset`` >= 0 (every replay's options)."""
    if not rate > 0:
        raise ReplayError(f"--rate = {rate}: must be > 0")
    if start_offset < 0:
        raise ReplayError(f"--start-offset = {start_offset}: must be >= 0")


def mavlink_channel_id(log: LaunchLogFile) -> int:
    """The id of the MAVLink record channel; ReplayError if the log has none."""
    ids = [c.id for c in log.channels.values() if c.type_name == mavlink_channel.TYPE_NAME]
    if not ids:
        raise ReplayError(f"{log.path}: no MAVLink record (channel of type {mavlink_channel.TYPE_NAME}; logs before the record have none)")
    return ids[0]


def wait_for_subscribers(logger, publishers: dict[str, object], timeout: float, stop, quiet: float = DISCOVERY_QUIET) -> float:
    """Wait until every publisher has a subscriber, or subscribers were found and none new came
    for ``quiet`` s, at most ``timeout`` s; says so through ``logger``. Returns the time waited, s."""
    logger.info(
        f"waiting up to {timeout:g} s for subscribers on the {len(publishers)} topics to replay "
        f"(discovery; --wait-for-subscribers 0 starts at once)"
    )
    start = time.monotonic()
    seen, changed = 0, start
    counts: dict[str, int] = {}
    while not stop():
        now = time.monotonic()
        counts = {topic: pub.get_subscription_count() for topic, pub in publishers.items()}
        total = sum(counts.values())
        if total != seen:
            seen, changed = total, now
        if all(counts.values()) or (total and now - changed >= quiet) or now - start >= timeout:
            break
        time.sleep(0.01)
    if seen:  # the other side of the last match (MATCH_GRACE), within the timeout
        end = min(changed + MATCH_GRACE, start + timeout)
        while not stop() and time.monotonic() < end:
            time.sleep(0.01)
    waited = time.monotonic() - start
    missing = sorted(topic for topic, n in counts.items() if n == 0)
    if not missing:
        logger.info(f"every replayed topic has a subscriber after {waited:.2f} s: replaying")
    else:
        shown = ", ".join(missing[:4]) + (f" and {len(missing) - 4} more" if len(missing) > 4 else "")
        logger.info(f"after {waited:.2f} s, no subscriber on {len(missing)} of {len(publishers)} topics ({shown}): replaying anyway")
    return waited


def wait_for_acks(logger, publishers: dict[str, object], timeout: float, stop) -> bool:
    """Before the publishers go: wait until every reliable one's messages are acknowledged by
    its subscribers, at most ``timeout`` s in all (as ``ros2 bag play --wait-for-all-acked``).
    A message lost on the way is resent only while its writer lives; on a loaded host the
    last few were lost to a replay that exited at once. True when all were acknowledged."""
    from rclpy.duration import Duration

    end = time.monotonic() + timeout
    late = []
    for topic, pub in publishers.items():
        left = end - time.monotonic()
        if stop() or not hasattr(pub, "wait_for_all_acked"):
            continue
        if not pub.wait_for_all_acked(Duration(nanoseconds=max(int(left * 1e9), 0))):
            late.append(topic)
    if late:
        logger.info(f"not acknowledged within {timeout:g} s by every subscriber: {', '.join(late)}")
    return not late


def main(argv: list[str] | None = None, extra=None) -> int:
    """Entry point (``ros2 run catapult_twin replay``); returns the exit status.

    ``extra(log) -> {channel id: sink}`` (e.g. ``cli/replay.py``'s MAVLink record to a ground station):
    more channels played on the same timeline, each message handed to ``sink.publish(data)``.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        from rclpy.utilities import remove_ros_args

        own = remove_ros_args(["replay", *argv])[1:]
        args = parser().parse_args(own)
        check_timeline(args.rate, args.start_offset)
        if args.clock is not None and not args.clock > 0:
            raise ReplayError(f"--clock = {args.clock}: must be > 0 Hz")
        log = read(args.file)
        chosen = select(log, args.topics, args.clock is not None)
        sinks = extra(log) if extra is not None else {}
        events = schedule(log, {c.id for c in chosen} | set(sinks), args.start_offset, args.clock)
    except (ReplayError, BadLogFileError) as exc:
        text = str(exc)
        print(text if text.startswith("replay") else f"replay: error: {text}", file=sys.stderr)
        return EXIT_USAGE
    return _run(argv, args, chosen, events, sinks)


def _run(argv, args, chosen: list[ChannelInfo], events, sinks=None) -> int:
    import rclpy
    from rclpy.qos import QoSProfile

    from . import qos_yaml

    stopping = False

    def stop() -> bool:
        return stopping

    def on_term(signum, frame):
        nonlocal stopping
        stopping = True

    rclpy.init(args=["replay", *argv])
    signal.signal(signal.SIGTERM, on_term)
    node = rclpy.create_node("catapult_replay")
    try:
        publishers = {}
        for c in chosen:
            try:
                qos = qos_yaml.to_rclpy(qos_yaml.parse(c.metadata.get("offered_qos_profiles", "")))
            except ValueError:
                qos = QoSProfile(depth=qos_yaml.DEFAULT_DEPTH)
            publishers[c.id] = node.create_publisher(message_class(c.type_name), c.topic, qos)
        clock_pub = None
        if args.clock is not None:
            from rosgraph_msgs.msg import Clock

            clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(depth=1))
        explicit = args.wait_for_subscribers is not None
        wait_s = args.wait_for_subscribers if explicit else DEFAULT_WAIT
        if wait_s > 0:
            waited = {c.topic: publishers[c.id] for c in chosen}
            if clock_pub is not None:
                waited[CLOCK_TOPIC] = clock_pub
            # an explicit wait is for every topic (no early start on a quiet discovery)
            wait_for_subscribers(node.get_logger(), waited, wait_s, stop, math.inf if explicit else DISCOVERY_QUIET)
        if args.delay > 0:
            time.sleep(args.delay)
        publishers.update(sinks or {})  # after the subscriber wait: a sink is no ROS publisher
        play_rounds(events, publishers, clock_pub, args.rate, args.loop, stop, lambda sent: node.get_logger().info(f"replayed {sent} messages from {args.file}"))
        if not stopping:
            wait_for_acks(node.get_logger(), {c.topic: publishers[c.id] for c in chosen}, ACK_WAIT, stop)
        while args.keep_alive and not stopping:
            time.sleep(0.05)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
