"""The MAVLink link's test rig: the link driven as the node drives it, and what hears it.

- ``FakeTwin``: a stand-in for the node's state machine that calls the hooks the way the
  node does, with a real ``LaunchStepper`` producing the samples and the separation;
- ``GroundStation`` (the kit's, catapult_twin/client/gcs.py): a pymavlink ground station whose
  thread receives while the test polls the link (``start_gcs``);
- ``Wire``: a raw UDP socket in this process, decoding what the link sends with our own
  parser (and sending hand-packed frames: ``frame``);
- ``MonoClock``: the link's wall clock moved by hand (reconnects, peers, health windows).
Shared by the test_mavlink_*.py files.
"""

from __future__ import annotations

import io
import logging
import random
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as mav2

from catapult_twin.client.domains import free_udp_port
from catapult_twin.client.gcs import GCS_COMPONENT, GCS_SYSTEM, GroundStation
from catapult_twin.log import launch_log
from catapult_twin.mavlink import link as mavlink_link
from catapult_twin.mavlink.settings import MavlinkSettings
from catapult_twin.mavlink.signing import signing_key_from_file, signing_timestamp_now
from catapult_twin.model import CatapultParams, LaunchStepper, Separation, simulate
from catapult_twin.model.constants import GRAVITY
from catapult_twin.plugin_api.events import CommandAnswer
from catapult_twin.plugin_api.observers import ObserverContext

SYS, COMP = 1, 1
DEADLINE_S = 10.0


class FakeClock:
    """Node clock: wall time, plus jumps forward when a launch is simulated faster than real time."""

    def __init__(self):
        self._base = time.time_ns()
        self._start = time.perf_counter_ns()
        self._skip = 0
        self._last = 0

    def now(self) -> int:
        t = self._base + (time.perf_counter_ns() - self._start) + self._skip
        self._last = max(self._last, t)
        return self._last

    def jump_to(self, stamp_ns: int) -> None:
        gap = stamp_ns - self.now()
        if gap > 0:
            self._skip += gap


class Logger:
    def __init__(self):
        self.lines: list[tuple[str, str]] = []

    def info(self, text):
        self.lines.append(("info", text))

    def warn(self, text):
        self.lines.append(("warn", text))

    def error(self, text):
        self.lines.append(("error", text))


class FakeTwin:
    """A stand-in for the node's state machine: SAFE -arm-> CHARGING -> ARMED -release-> LAUNCHING ..."""

    def __init__(self, clock: FakeClock, params: CatapultParams | None = None):
        self.clock = clock
        self.params = params or CatapultParams()
        self.state = "SAFE"
        self.link = None
        self.calls: list[tuple[str, str]] = []
        self.busy = False  # refuse arm "for now" (retry_later)
        self.launches = 0
        self.launch_speed: float | None = None
        self.separation_stamp: int | None = None
        self.peak_g: float | None = None

    def context(self, node_name: str = "catapult", namespace: str = "/", boot_ns: int | None = None) -> ObserverContext:
        self.boot_ns = self.clock.now() if boot_ns is None else boot_ns
        return ObserverContext(node_name, namespace, self.boot_ns, self.clock.now, self.request, Logger())

    def _to(self, state: str, reason: str = "") -> None:
        prev, self.state = self.state, state
        self.link.on_state(state, prev, reason, self.clock.now())

    def request(self, command: str, source: str) -> CommandAnswer:
        self.calls.append((command, source))
        if command == "arm":
            if self.busy:
                result = CommandAnswer(False, "compressor busy, try again", retry_later=True)
            elif self.state != "SAFE":
                result = CommandAnswer(False, f"arm refused in {self.state}: arm is accepted only in SAFE")
            else:
                result = CommandAnswer(True, "charging")
        elif command == "release":
            ok = self.state == "ARMED"
            result = CommandAnswer(ok, "released" if ok else f"release refused in {self.state}: release is accepted only in ARMED")
        elif command == "abort":
            ok = self.state in ("CHARGING", "ARMED")
            result = CommandAnswer(ok, "vented" if ok else f"abort refused in {self.state}: abort is accepted only in CHARGING or ARMED")
        else:
            result = CommandAnswer(False, f"unknown command {command}")
        self.link.on_command(command, source, result, self.clock.now())
        if result.accepted:
            if command == "arm":
                self.launches += 1
                self._to("CHARGING")
                prediction = simulate(self.params, series=False).result
                self.link.on_arm(self.params, prediction, self.launches, self.clock.now())
                self._to("ARMED")
            elif command == "release":
                self._to("LAUNCHING")
                self.link.on_release(self.clock.now())
            elif command == "abort":
                self._to("SAFE", "aborted")
                self.link.on_launch_end("aborted", None, self.clock.now())
        return result

    def fly(self, poll_every_s: float = 0.01) -> list:
        """The launch after release: a real LaunchStepper, hooks as the node calls them; returns the samples."""
        assert self.state == "LAUNCHING"
        stepper = LaunchStepper(self.params)
        release_ns = self.clock.now()
        samples, attached_a = [], []
        next_poll = 0.0
        while not stepper.settled and stepper.t < self.params.solver.t_max:
            sample = stepper.step()
            samples.append(sample)
            stamp = release_ns + round(sample.t * 1e9)
            if sample.attached:
                attached_a.append(sample.d.a)
            self.link.on_sample(sample, stamp)
            if stepper.separation is not None and self.launch_speed is None:
                sep = stepper.separation
                self.launch_speed = sep.v
                self.separation_stamp = release_ns + round(sep.t * 1e9)
                self.peak_g = max(attached_a) / GRAVITY
                self.link.on_separation(sep, self.peak_g, self.separation_stamp)
                self._to_at("BRAKING", stamp)
            if sample.t >= next_poll:
                self.clock.jump_to(stamp)
                self.link.poll(stamp)
                next_poll += poll_every_s
        self.clock.jump_to(release_ns + round(stepper.t * 1e9))
        self.link.on_settled(stepper.result(), self.clock.now())
        self._to("LAUNCHED")
        self.link.on_launch_end("settled", stepper.result(), self.clock.now())
        self.release_ns = release_ns
        return samples

    def _to_at(self, state: str, stamp: int) -> None:
        prev, self.state = self.state, state
        self.link.on_state(state, prev, "", stamp)


def make_link(twin: FakeTwin, url: str, **values):
    vals = {"mavlink.url": url, **values}
    link = mavlink_link.create(vals, twin.context())
    twin.link = link
    return link


def pump(link, clock: FakeClock, until, what: str, timeout: float = DEADLINE_S) -> None:
    """Poll the link (~200 Hz) until ``until()`` holds, or fail naming ``what`` (ground stations receive on their own thread)."""
    deadline = time.monotonic() + timeout
    while True:
        link.poll(clock.now())
        if until():
            return
        if time.monotonic() > deadline:
            diag = link.diagnostics()[0]
            raise AssertionError(f"timed out after {timeout} s waiting for {what}; link: {diag.message} {diag.values}")
        time.sleep(0.005)


def acks(gcs: GroundStation, command: int) -> list[int]:
    """The results of every COMMAND_ACK for ``command``, oldest first."""
    return [m.result for m in gcs.messages("COMMAND_ACK") if m.command == command]


def texts(gcs: GroundStation) -> list[tuple[int, str]]:
    """(severity, text) of every STATUSTEXT, chunks joined."""
    return [tuple(t) for t in gcs.statustexts()]


@pytest.fixture
def rig():
    """(clock, twin, started ground stations list) with cleanup."""
    clock = FakeClock()
    twin = FakeTwin(clock)
    started: list[GroundStation] = []
    yield clock, twin, started
    if twin.link is not None:
        twin.link.close()
    for g in started:
        g.close()


def start_gcs(started: list, url: str, **kw) -> GroundStation:
    """The kit's GroundStation on ``url``, closed by the ``rig`` fixture."""
    g = GroundStation(url, **kw)
    started.append(g)
    return g


class MonoClock:
    """The link's wall clock (monotonic s), moved by hand: reconnect delays, peer silence and
    health windows are checked against it without waiting or depending on the host's timing."""

    def __init__(self, t: float = 1000.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


def gcs_and_link(started: list, twin: FakeTwin, **values) -> tuple[GroundStation, mavlink_link.MavlinkLink]:
    """A ground station listening (udpin) on a free port, ready, and a link sending to it (udpout)."""
    port = free_udp_port()
    gcs = start_gcs(started, f"udpin:127.0.0.1:{port}")
    return gcs, make_link(twin, f"udpout:127.0.0.1:{port}", **values)


def linked_log(directory, url: str, logger: str, **link_values) -> tuple:
    """(launch log, MAVLink link) wired as the node wires them: the link's frames fanned out to the
    log's MAVLink record; the log writes into ``directory``, the link talks to ``url``."""
    holder: dict = {}
    ctx = ObserverContext(
        "catapult",
        "/",
        time.time_ns(),
        time.time_ns,
        lambda command, source: CommandAnswer(False, "refused in test"),
        logging.getLogger(logger),
        mavlink_frame=lambda d, data, ns: holder["log"].on_mavlink_frame(d, data, ns),  # the node's fan-out
    )
    holder["log"] = launch_log.create({"log.directory": str(directory)}, ctx)
    return holder["log"], mavlink_link.create({"mavlink.url": url, **link_values}, ctx)


def link_with_clock(twin: FakeTwin, url: str, clock: MonoClock, key_file: str = "", **values) -> mavlink_link.MavlinkLink:
    """A MavlinkLink (as ``create`` builds it) whose wall clock is ``clock``."""
    settings = MavlinkSettings.from_values({"mavlink.url": url, "mavlink.signing_key_file": key_file, **values})
    key = signing_key_from_file(key_file) if key_file else None
    link = mavlink_link.MavlinkLink(settings, twin.context(), key, clock=clock)
    twin.link = link
    return link


class Wire:
    """A raw UDP socket on 127.0.0.1: decodes what reaches it with its own parser; sends raw bytes."""

    def __init__(self, port: int = 0):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self._parser = mav2.MAVLink(None)
        self.msgs: list = []
        self.senders: set[tuple[str, int]] = set()

    def drain(self) -> list:
        """Read every waiting datagram; the new messages (BAD_DATA left out)."""
        new = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except BlockingIOError:
                break
            self.senders.add(addr)
            new += [m for m in self._parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]
        self.msgs += new
        return new

    def of(self, mtype: str) -> list:
        return [m for m in self.msgs if m.get_type() == mtype]

    def send(self, data: bytes, port: int) -> None:
        self.sock.sendto(data, ("127.0.0.1", port))

    def close(self) -> None:
        self.sock.close()


def wait_wire(link, stamp_ns, wires: list[Wire], until, what: str, timeout: float = DEADLINE_S) -> None:
    """Poll the link at node-clock ``stamp_ns()`` and drain ``wires`` until ``until()``, or fail naming ``what``."""
    deadline = time.monotonic() + timeout
    while True:
        link.poll(stamp_ns())
        for w in wires:
            w.drain()
        if until():
            return
        if time.monotonic() > deadline:
            diag = link.diagnostics()[0]
            raise AssertionError(f"timed out after {timeout} s waiting for {what}; link: {diag.message} {diag.values}")
        time.sleep(0.002)


def diag_values(link) -> dict[str, str]:
    """The values of the link's /diagnostics status."""
    return link.diagnostics()[0].values


class NodeSteps:
    """Node-clock stamps from ``boot_ns`` in fixed steps (``next()``): the link's schedule without wall time."""

    def __init__(self, boot_ns: int, step_s: float):
        self.t_ns = boot_ns
        self.step_ns = round(step_s * 1e9)

    def __call__(self) -> int:
        self.t_ns += self.step_ns
        return self.t_ns


def frame(msg, key: bytes | None = None, timestamp: int | None = None, src=(GCS_SYSTEM, GCS_COMPONENT)) -> bytes:
    """Pack a message here (not through the link) as a GCS would, signed with ``key`` if given."""
    m = mav2.MAVLink(io.BytesIO(), srcSystem=src[0], srcComponent=src[1])
    if key is not None:
        m.signing.secret_key = key
        m.signing.sign_outgoing = True
        m.signing.timestamp = timestamp if timestamp is not None else signing_timestamp_now()
    return bytes(msg.pack(m))


def fuzz_datagrams(seed: int, n: int) -> list[bytes]:
    """Random bytes, truncated and bit-flipped real frames, MAVLink 1 frames, bogus lengths."""
    rng = random.Random(seed)
    m = mav2.MAVLink(io.BytesIO(), srcSystem=GCS_SYSTEM, srcComponent=GCS_COMPONENT)
    templates = [
        bytes(mav2.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, 0, 0, 0, 0, 0, 0).pack(m)),
        bytes(mav2.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0).pack(m)),
        bytes(mav2.MAVLink_heartbeat_message(mav2.MAV_TYPE_GCS, 8, 0, 0, 0, 3).pack(m)),
        bytes(mav2.MAVLink_statustext_message(6, b"x" * 50, 0, 0).pack(m)),
    ]
    out = []
    for _ in range(n):
        kind = rng.randrange(6)
        if kind == 0:
            out.append(rng.randbytes(rng.randrange(1, 300)))
        elif kind == 1:  # truncated real frame
            f = rng.choice(templates)
            out.append(f[: rng.randrange(1, len(f))])
        elif kind == 2:  # one byte flipped (CRC must catch it)
            f = bytearray(rng.choice(templates))
            i = rng.randrange(len(f))
            f[i] ^= 1 << rng.randrange(8)
            out.append(bytes(f))
        elif kind == 3:  # a start marker with a bogus length, then junk
            out.append(bytes([0xFD, rng.randrange(256), rng.randrange(256)]) + rng.randbytes(rng.randrange(0, 40)))
        elif kind == 4:  # MAVLink 1 marker and junk
            out.append(bytes([0xFE]) + rng.randbytes(rng.randrange(0, 300)))
        else:  # garbage glued in front of a truncated frame
            f = rng.choice(templates)
            out.append(rng.randbytes(rng.randrange(1, 20)) + f[: rng.randrange(1, len(f))])
    return out


def a_separation() -> Separation:
    """A plausible separation (the values do not matter where it is used)."""
    return Separation(t=0.4, s=3.0, v=17.5, p=5e5)
