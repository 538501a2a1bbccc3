"""The MAVLink link's transports: bad input, floods, endpoints that come and go, reconnect backoff (msg_docs "Link health").

Driven as test_mavlink_link.py drives it (test/mavlink_rig.py). The reconnect backoff is
judged on the link's clock moved by hand (``MonoClock``), so nothing depends on how fast the
host runs. Peers, signing and the status: test_mavlink_health.py.
"""

from __future__ import annotations

import random
import socket
import subprocess
import sys
import time

import mavlink_rig
import numpy as np
import pytest
from conftest import free_tcp_port, free_udp_port
from host_probe import StallProcess
from mavlink_rig import (
    COMP,
    DEADLINE_S,
    SYS,
    MonoClock,
    NodeSteps,
    a_separation,
    acks,
    diag_values,
    frame,
    fuzz_datagrams,
    link_with_clock,
    make_link,
    pump,
    start_gcs,
    wait_wire,
)
from pymavlink.dialects.v20 import common as mav2

from catapult_twin.mavlink import tcp
from catapult_twin.mavlink.transport import parse_url
from catapult_twin.model import LaunchStepper

rig = mavlink_rig.rig  # the fixture: (clock, twin, started ground stations)


# --- robustness ------------------------------------------------------------------------------


#: A separate process sending 2 kB junk datagrams to 127.0.0.1:argv[1] until it is killed.
FLOOD_SCRIPT = """
import random, socket, sys
tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
junk, to = random.Random(98).randbytes(2000), ("127.0.0.1", int(sys.argv[1]))
print("flooding", flush=True)
while True:
    try:
        tx.sendto(junk, to)
    except BlockingIOError:
        pass
"""
#: msg_docs/mavlink.md "Link health": a poll() reads at most 256 chunks or 2 ms (typed from the page).
POLL_READ_BUDGET_S = 0.002
#: What a poll may take beyond its reading budget, s: the chunk it was parsing when the budget
#: ran out (a fuzz datagram: ~0.1 ms in pymavlink) and the rest of the poll (the transport's
#: service, a heartbeat): measured up to 0.3 ms here, 1 ms allowed.
POLL_OVERHEAD_S = 0.001


def test_fuzz_and_flood_then_link_still_works(rig):
    """msg_docs "Link health": bad input never takes the node down; a poll() reads at most 256 chunks
    or 2 ms; every datagram is parsed on its own; then a real ground station launches as if nothing happened."""
    clock, twin, started = rig
    port = free_udp_port()
    link = make_link(twin, f"udpin:127.0.0.1:{port}")
    transport, reads = link._transport, [0]
    real_read = transport.read

    def counted_read():  # the chunks each poll() takes from the socket
        reads[0] += 1
        return real_read()

    transport.read = counted_read
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    per_poll = []  # chunks read

    def counted_poll():
        reads[0] = 0
        link.poll(clock.now())
        per_poll.append(reads[0])

    try:
        for batch in range(20):
            for d in fuzz_datagrams(seed=batch, n=100):
                tx.sendto(d, ("127.0.0.1", port))
            counted_poll()
        # A flood: far more datagrams than one poll may read.
        junk = random.Random(99).randbytes(200)
        for _ in range(20000):
            try:
                tx.sendto(junk, ("127.0.0.1", port))
            except BlockingIOError:
                break
        for _ in range(5):
            counted_poll()
    finally:
        tx.close()
    diag = link.diagnostics()[0].values
    assert int(diag["bad_data"]) > 100 and int(diag["read_budget_exhausted"]) >= 1
    assert diag["hook_errors"] == "0"
    assert max(per_poll) <= 256, per_poll  # READ_MAX_CHUNKS, msg_docs: "at most 256 chunks"
    # (the 2 ms budget: test_a_poll_under_a_sustained_flood_keeps_its_2_ms_budget)
    assert all(call[1] == "mavlink" for call in twin.calls)
    twin.calls.clear()
    twin.state = "SAFE"
    # Drain what is left of the flood, then a real GCS launches as if nothing happened.
    pump(link, clock, lambda: link._transport.read() is None, "flood drained")
    gcs = start_gcs(started, f"udpout:127.0.0.1:{port}")
    pump(link, clock, lambda: gcs.messages("HEARTBEAT"), "heartbeat after the fuzz")
    gcs.send_command(mav2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0], target=(SYS, COMP))
    pump(link, clock, lambda: acks(gcs, mav2.MAV_CMD_COMPONENT_ARM_DISARM), "ARM ack after the fuzz")
    gcs.send_command(mav2.MAV_CMD_NAV_TAKEOFF, target=(SYS, COMP))
    pump(link, clock, lambda: acks(gcs, mav2.MAV_CMD_NAV_TAKEOFF), "TAKEOFF ack after the fuzz")
    twin.fly()
    pump(link, clock, lambda: gcs.messages("NAMED_VALUE_FLOAT"), "LAUNCH_SPD after the fuzz")
    assert np.float32(gcs.messages("NAMED_VALUE_FLOAT")[0].value) == np.float32(twin.launch_speed)


@pytest.mark.process
def test_a_poll_under_a_sustained_flood_keeps_its_2_ms_budget(rig):
    """msg_docs "Link health": a poll() reads at most 256 chunks or 2 ms. Another process keeps the
    socket full of 2 kB junk datagrams (~0.1 ms to parse each), so only the 2 ms budget ends a poll
    (256 chunks would take ~30 ms). Each poll is judged on its own: its wall time or, when other
    processes held this one off the CPU meanwhile, its thread's CPU time, less what the host
    stalled a separate probe process in the poll's window (a VM freeze stops the link and the
    probe alike). Starts two processes (the flood and the probe), so it is no fast-tier test."""
    clock, twin, _started = rig
    port = free_udp_port()
    link = make_link(twin, f"udpin:127.0.0.1:{port}")
    polls = []  # (start, end, thread CPU), s
    with StallProcess() as probe:
        flood = subprocess.Popen([sys.executable, "-c", FLOOD_SCRIPT, str(port)], stdout=subprocess.PIPE)
        try:
            assert flood.stdout.readline().strip() == b"flooding"
            for _ in range(40):
                time.sleep(0.005)  # the socket fills again between polls
                c0, t0 = time.thread_time(), time.monotonic()
                link.poll(clock.now())
                polls.append((t0, time.monotonic(), time.thread_time() - c0))
        finally:
            flood.kill()
            flood.wait(timeout=5)
    assert int(link.diagnostics()[0].values["read_budget_exhausted"]) >= 20, "the flood did not hold the polls"
    stalls = probe.stalled(0.0005)  # beyond the timer slack of a 1 ms sleep
    over = []
    for t0, t1, cpu in polls:
        stalled = sum(min(b, t1) - max(a, t0) for a, b in stalls if a < t1 and b > t0)
        if min(t1 - t0, cpu) - stalled > POLL_READ_BUDGET_S + POLL_OVERHEAD_S:
            over.append((round((t1 - t0) * 1e3, 2), round(cpu * 1e3, 2), round(stalled * 1e3, 2)))
    assert not over, f"polls over 2 ms + {POLL_OVERHEAD_S * 1e3:g} ms, (wall, CPU, host stall) ms: {over}"
    link.close()


def test_udpout_to_nobody_then_gcs_appears(rig):
    """msg_docs url forms, udpout: sending to nobody breaks nothing; a ground station that starts later is served."""
    clock, twin, started = rig
    port = free_udp_port()
    link = make_link(twin, f"udpout:127.0.0.1:{port}")
    deadline = time.monotonic() + 0.3
    while time.monotonic() < deadline:  # sending into a closed port: ICMP unreachable, nothing breaks
        link.poll(clock.now())
        link.on_fault("test", "nobody listens", clock.now())
        time.sleep(0.01)
    assert link.diagnostics()[0].values["hook_errors"] == "0"
    gcs = start_gcs(started, f"udpin:127.0.0.1:{port}")
    pump(link, clock, lambda: gcs.messages("HEARTBEAT"), "heartbeat once the GCS listens")


def test_tcp_refused_then_listener_appears_and_goes_away(rig):
    """msg_docs url forms, tcp: non-blocking, reconnects; "Link health": ERROR while refused (messages dropped,
    counted dropped_link_down), OK once connected, down again when the server leaves, up after it returns."""
    clock, twin, started = rig
    port = free_tcp_port()
    link = make_link(twin, f"tcp:127.0.0.1:{port}")
    pump(link, clock, lambda: int(link.diagnostics()[0].values["open_failures"]) >= 3, "three refused connects")
    diag = link.diagnostics()[0]
    assert diag.level == 2 and "refused" in diag.message.lower() and diag.values["link_up"] == "false"
    link.on_separation(LaunchStepper(twin.params).separation or a_separation(), 5.0, clock.now())  # sending while down: dropped, no error
    assert int(link.diagnostics()[0].values["dropped_link_down"]) >= 1

    gcs = start_gcs(started, f"tcpin:127.0.0.1:{port}")
    pump(link, clock, lambda: gcs.messages("HEARTBEAT"), "heartbeat over TCP once the listener is up", timeout=15.0)
    assert link.diagnostics()[0].level == 0 and link.diagnostics()[0].values["link_up"] == "true"
    gcs.send_command(mav2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0], target=(SYS, COMP))
    pump(link, clock, lambda: acks(gcs, mav2.MAV_CMD_COMPONENT_ARM_DISARM), "ARM ack over TCP")

    gcs.close()
    pump(link, clock, lambda: link.diagnostics()[0].values["link_up"] == "false", "link down after the GCS left")
    gcs2 = start_gcs(started, f"tcpin:127.0.0.1:{port}")
    pump(link, clock, lambda: gcs2.messages("HEARTBEAT"), "heartbeat after reconnect", timeout=15.0)
    assert int(link.diagnostics()[0].values["opens"]) >= 2


def test_tcpin_serves_a_gcs_and_a_second_one_after_it(rig):
    """msg_docs url forms, tcpin: a ground station, then another after it (mavutil's tcpin never accepts a second)."""
    clock, twin, started = rig
    port = free_tcp_port()
    link = make_link(twin, f"tcpin:127.0.0.1:{port}")
    link.poll(clock.now())  # the link listens: a ground station's connect completes in the kernel
    for i in range(2):
        gcs = start_gcs(started, f"tcp:127.0.0.1:{port}")
        pump(link, clock, lambda g=gcs: g.messages("HEARTBEAT"), f"heartbeat to TCP client {i}")
        gcs.send_command(mav2.MAV_CMD_NAV_TAKEOFF, target=(SYS, COMP))
        pump(link, clock, lambda g=gcs: acks(g, mav2.MAV_CMD_NAV_TAKEOFF), f"ack to TCP client {i}")
        gcs.close()


def test_missing_serial_device_is_retried_not_fatal(rig):
    """msg_docs url forms, serial; "Link health": a missing device is ERROR and retried, the twin goes on."""
    clock, twin, _ = rig
    link = make_link(twin, "/dev/catapult_twin_no_such_tty,57600")
    pump(link, clock, lambda: int(link.diagnostics()[0].values["open_failures"]) >= 2, "two failed opens")
    diag = link.diagnostics()[0]
    assert diag.level == 2 and diag.values["link_up"] == "false" and diag.values["hook_errors"] == "0"
    link.on_fault("test", "while the radio is missing", clock.now())  # sending while down: dropped, counted
    assert int(link.diagnostics()[0].values["dropped_link_down"]) >= 1




# --- the reconnect backoff (msg_docs/mavlink.md) ------------------------------------------------------------


def test_reconnect_backoff_doubles_from_a_quarter_second_to_4_s(rig):
    """msg_docs "Link health": retried after 0.25 s, doubling with each failure up to 4 s (a missing serial device)."""
    _, twin, _ = rig
    mono = MonoClock(1000.0)
    link = link_with_clock(twin, "/dev/catapult_twin_no_such_tty,57600", mono)
    steps = NodeSteps(twin.boot_ns, 0.01)

    def failures() -> int:
        return int(diag_values(link)["open_failures"])

    assert failures() == 1  # the attempt at start
    for k in range(8):
        delay = min(0.25 * 2**k, 4.0)  # 0.25, 0.5, 1, 2, 4, 4, 4, 4
        failed_at = mono.t
        assert f"retry in {delay:.1f} s" in link.diagnostics()[0].message
        mono.t = failed_at + delay - 0.001
        link.poll(steps())
        assert failures() == k + 1, f"attempt {k + 2} came before {delay} s"
        mono.t = failed_at + delay
        link.poll(steps())
        assert failures() == k + 2, f"attempt {k + 2} not made {delay} s after failure {k + 1}"
    assert link.diagnostics()[0].level == 2 and diag_values(link)["hook_errors"] == "0"


def test_reconnect_backoff_starts_over_after_a_good_connection(rig):
    """msg_docs "Link health": a connection that comes up resets the delay to 0.25 s."""
    _, twin, _ = rig
    port = free_tcp_port()
    mono = MonoClock(1000.0)
    link = link_with_clock(twin, f"tcp:127.0.0.1:{port}", mono)
    steps = NodeSteps(twin.boot_ns, 0.01)

    def advance_until(cond, what):  # every attempt due at once: the refusals themselves take real time
        def step():
            mono.t += 10.0
            return steps()

        wait_wire(link, step, [], cond, what)

    advance_until(lambda: int(diag_values(link)["open_failures"]) >= 4, "four refused connects")  # delay now 4 s
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    listener.bind(("127.0.0.1", port))
    listener.listen(1)
    listener.settimeout(DEADLINE_S)
    try:
        advance_until(lambda: diag_values(link)["link_up"] == "true", "the link up once the listener is there")
        conn, _ = listener.accept()
        conn.close()  # the ground station goes away: the link fails and retries
        failures = int(diag_values(link)["open_failures"])
        wait_wire(link, steps, [], lambda: int(diag_values(link)["open_failures"]) > failures, "the link failure seen")
        failed_at, opens = mono.t, int(diag_values(link)["opens"])
        mono.t = failed_at + 0.249
        link.poll(steps())
        assert int(diag_values(link)["opens"]) == opens, "retried before 0.25 s"
        mono.t = failed_at + 0.25
        link.poll(steps())
        assert int(diag_values(link)["opens"]) == opens + 1, "not retried 0.25 s after a failure that followed a good connection"
    finally:
        listener.close()


# --- msg_docs "mavlink.url forms" and "Link health", row by row ---------------------------------
@pytest.mark.parametrize(
    "url, kind, host, port, device, baud",
    [
        ("udpout:127.0.0.1:14550", "udpout", "127.0.0.1", 14550, "", 0),
        ("udpin:0.0.0.0:14550", "udpin", "0.0.0.0", 14550, "", 0),
        ("udp:127.0.0.1:14551", "udp", "127.0.0.1", 14551, "", 0),
        ("tcp:localhost:5760", "tcp", "localhost", 5760, "", 0),
        ("tcpin:127.0.0.1:5760", "tcpin", "127.0.0.1", 5760, "", 0),
        ("/dev/ttyUSB0", "serial", "", 0, "/dev/ttyUSB0", 57600),  # msg_docs: default 57600 baud
        ("/dev/ttyACM0,115200", "serial", "", 0, "/dev/ttyACM0", 115200),
    ],
)
def test_url_forms(url, kind, host, port, device, baud):
    e = parse_url(url)
    assert (e.kind, e.host, e.port, e.device, e.baud) == (kind, host, port, device, baud)
    assert e.datagram == kind.startswith("udp")


def test_a_truncated_datagram_does_not_swallow_the_next(rig):
    """msg_docs "Link health": every UDP datagram is parsed on its own."""
    _, twin, _ = rig
    port = free_udp_port()
    link = link_with_clock(twin, f"udpin:127.0.0.1:{port}", MonoClock())
    arm = frame(mav2.MAVLink_command_long_message(SYS, COMP, mav2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, 0, 0, 0, 0, 0, 0))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        tx.sendto(arm[:12], ("127.0.0.1", port))  # a header and a little payload: the parser waits for more
        tx.sendto(arm, ("127.0.0.1", port))
        wait_wire(link, NodeSteps(twin.boot_ns, 0.01), [], lambda: twin.calls, "the ARM of the whole datagram")
    finally:
        tx.close()
    assert twin.calls == [("arm", "mavlink")]


def _connect(port: int) -> socket.socket:
    s = socket.create_connection(("127.0.0.1", port), timeout=DEADLINE_S)
    s.setblocking(False)
    return s


def _recv_some(s: socket.socket) -> bytes | None:
    """Bytes waiting on ``s``: b"" once the peer closed, None when nothing is there yet."""
    try:
        return s.recv(65536)
    except BlockingIOError:
        return None


def test_tcpin_a_newer_connection_replaces_the_older(rig):
    """msg_docs: tcpin serves one ground station at a time, a newer connection replaces the older;
    WARN while no ground station is connected."""
    _, twin, _ = rig
    port = free_tcp_port()
    link = link_with_clock(twin, f"tcpin:127.0.0.1:{port}", MonoClock())
    steps = NodeSteps(twin.boot_ns, 1.0)  # a heartbeat at each poll
    link.poll(steps())
    diag = link.diagnostics()[0]
    assert diag.level == 1 and "waiting for a ground station" in diag.message
    first = _connect(port)
    second = None
    try:
        got = bytearray()
        wait_wire(link, steps, [], lambda: got.extend(_recv_some(first) or b"") or len(got) > 0, "bytes at the first client")
        assert link.diagnostics()[0].level == 0
        second = _connect(port)
        closed, got2 = [], bytearray()

        def first_closed_second_served():
            data = _recv_some(first)
            if data == b"":
                closed.append(True)
            got2.extend(_recv_some(second) or b"")
            return closed and got2

        wait_wire(link, steps, [], first_closed_second_served, "the first client closed and the second served")
        parsed = [m.get_type() for m in mav2.MAVLink(None).parse_buffer(bytes(got2)) or []]
        assert "HEARTBEAT" in parsed
    finally:
        first.close()
        if second is not None:
            second.close()


def test_tcp_send_queue_holds_whole_frames_up_to_256_kib_then_drops():
    """msg_docs "Link health": sends never block; TCP queues up to 256 KiB of whole frames, then drops.
    A peer that never reads: the queue stops at the cap and the reader gets exactly the frames accepted."""
    ours, peer = socket.socketpair()
    ours.setblocking(False)
    peer.setblocking(False)
    stream = tcp._Stream(ours)
    mav = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [bytes(mav2.MAVLink_statustext_message(6, f"{i:08d}".encode() * 6, 0, 0).pack(mav)) for i in range(20_000)]
    try:
        accepted = [f for f in frames if stream.write(f)]
        assert len(accepted) < len(frames), "nothing dropped: the peer's buffers took 1.2 MB"
        assert len(stream.queue) <= 256 * 1024 < len(stream.queue) + len(frames[0]) * 2  # full up to the cap
        received = bytearray()
        deadline = time.monotonic() + DEADLINE_S
        while True:  # now the peer reads: the queue drains into it
            stream.flush()
            data = _recv_some(peer)
            if data:
                received += data
            elif not stream.queue:
                break
            assert time.monotonic() < deadline, "the queue did not drain"
    finally:
        ours.close()
        peer.close()
    msgs = mav2.MAVLink(None).parse_buffer(bytes(received)) or []
    assert [m.get_type() for m in msgs] == ["STATUSTEXT"] * len(accepted)  # whole frames only, none cut
    assert [m.text for m in msgs] == [f"{i:08d}" * 6 for i in range(len(accepted))]  # in order: the first ones
