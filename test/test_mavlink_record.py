"""The launch log's MAVLink record: the link's raw frames reach the log through the plug-in contract.

The MAVLink link and the launch log are wired as the node wires them (the context's
``mavlink_frame`` fans out to ``on_mavlink_frame``), a ground station on a plain UDP socket
captures what it was sent and sends frames of its own; the file is then read with mcap's own
ros2 decoder (from the schema text in the file), and every record is compared with the bytes
the ground station captured or sent — an independent account of what was on the wire.
"""

from __future__ import annotations

import socket
import time

from conftest import free_udp_port
from mavlink_rig import linked_log
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from pymavlink.dialects.v20 import common as mav2

from catapult_twin.log import launch_log, mavlink_channel
from catapult_twin.model import CatapultParams, simulate
from catapult_twin.plugin_api import observers
from catapult_twin.plugin_api.events import CommandAnswer, TwinObserver
from catapult_twin.plugin_api.observers import ObserverContext


def test_the_plugins_do_not_import_each_other():
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "catapult_twin"
    for pkg, other in (("mavlink", "log"), ("log", "mavlink")):
        for path in (root / pkg).glob("*.py"):
            tree = ast.parse(path.read_text())
            names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
            names += [("." * n.level) + (n.module or "") for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
            assert not [n for n in names if n in (f"..{other}", f"catapult_twin.{other}") or n.startswith((f"..{other}.", f"catapult_twin.{other}."))], path


def test_mavlink_frame_is_a_hook_of_the_contract():
    assert "on_mavlink_frame" in observers.HOOKS
    # the default context drops frames (plug-ins built without a node)
    ctx = ObserverContext("n", "/", 0, time.time_ns, lambda c, s: CommandAnswer(False, ""), None)
    ctx.mavlink_frame("sent", b"\xfd", 1)
    table = observers.hook_table([TwinObserver(), launch_log.create({"log.enabled": False}, ctx)])
    assert [type(o).__name__ for o in table["on_mavlink_frame"]] == ["LaunchLog"]


def test_cdr_layout_matches_a_ros2_decoder():
    """Our struct packing against mcap_ros2's generic decoder for the schema text (odd name lengths too)."""
    frame = bytes(range(0xFD, 0x100)) + bytes(range(40))
    for name in ("c", "ab", "catapult", "pad_two"):
        data = mavlink_channel.Encoder(name).encode(1_765_000_000_123_456_789, mavlink_channel.RECEIVED, frame)
        decoder = DecoderFactory().decoder_for("cdr", _Schema(mavlink_channel.TYPE_NAME, mavlink_channel.schema_text()))
        msg = decoder(data)
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (1_765_000_000, 123_456_789, name)
        assert msg.direction == 1 and bytes(msg.data) == frame
        assert mavlink_channel.decode(data) == (1_765_000_000_123_456_789, name, 1, frame[7] | frame[8] << 8 | frame[9] << 16, frame)


class _Schema:
    def __init__(self, name, text):
        self.name, self.encoding, self.data, self.id = name, "ros2msg", text.encode(), 1


def test_frames_sent_and_received_are_in_the_log(tmp_path):
    port = free_udp_port()
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", port))
    gcs.settimeout(0.05)
    log, link = linked_log(tmp_path, f"udpout:127.0.0.1:{port}", "test_mavlink_record")
    params = CatapultParams()
    log.on_arm(params, None, 1, time.time_ns())
    link.on_arm(params, simulate(params, series=False).result, 1, time.time_ns())
    gcs_mav = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    captured, sent_by_gcs = [], []
    deadline = time.monotonic() + 10
    while (len(captured) < 4 or len(sent_by_gcs) < 3) and time.monotonic() < deadline:
        link.poll(time.time_ns())
        try:
            data, addr = gcs.recvfrom(4096)
        except TimeoutError:
            continue
        captured.append(data)
        if len(sent_by_gcs) < 3:
            hb = gcs_mav.heartbeat_encode(mav2.MAV_TYPE_GCS, mav2.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3).pack(gcs_mav)
            gcs.sendto(hb, addr)
            sent_by_gcs.append(bytes(hb))
    # the link reads what the GCS sent at its next polls
    while link.counts["received"] < len(sent_by_gcs) and time.monotonic() < deadline:
        link.poll(time.time_ns())
        time.sleep(0.01)
    assert link.counts["received"] == len(sent_by_gcs), link.counts
    log.on_launch_end("aborted", None, time.time_ns())
    link.close()
    log.close()
    gcs.close()
    (path,) = tmp_path.glob("*.mcap")
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        (channel,) = [c for c in summary.channels.values() if c.topic == "/catapult/mavlink"]
        assert summary.schemas[channel.schema_id].name == "catapult_twin/msg/MavlinkFrame"
        assert channel.metadata.get("catapult_twin_log_only") == "true"
        records = [(m.log_time, d) for _s, _c, m, d in reader.iter_decoded_messages(topics=["/catapult/mavlink"])]
    sent = [bytes(d.data) for _t, d in records if d.direction == 0]
    received = [bytes(d.data) for _t, d in records if d.direction == 1]
    # every datagram the GCS captured is one whole frame the log holds, in order (the link may
    # have sent a few more after the last capture, e.g. the POWEROFF heartbeat after the file closed)
    assert sent[: len(captured)] == captured
    assert received == sent_by_gcs
    for _t, d in records:
        assert d.msgid == mav2.MAVLink(None).parse_char(bytes(d.data)).get_msgId()
        assert d.header.frame_id == "catapult"
    stamps = [t for t, _ in records]
    assert stamps == sorted(stamps)
    assert all(t == d.header.stamp.sec * 10**9 + d.header.stamp.nanosec for t, d in records)
