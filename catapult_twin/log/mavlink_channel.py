"""The launch log's MAVLink record: schema ``catapult_twin/msg/MavlinkFrame``, one message per frame.

Every whole MAVLink frame the twin's link sent or accepted, raw as on the wire (v2 with its
sequence number and, when signing is on, its signature), on the log-only channel
``<node>/mavlink``, so a log holds what the ground station saw and ``catapult-twin replay
FILE --mavlink URL`` can send it again (``SentFrames``, on ``replay``'s timeline). The frames reach the log
through the plug-in contract (``TwinObserver.on_mavlink_frame``): the MAVLink plug-in and
this package never import each other. Documented in msg_docs/log_format.md.

The CDR is packed here with a fixed layout, exactly as a ROS 2 serializer writes the
definition below: Header (int32 sec, uint32 nanosec, string frame_id), uint8 direction,
padding to 4, uint32 msgid, uint8[] data (uint32 count, then the bytes).
"""

from __future__ import annotations

import struct

from .msg_definitions import full_text_from, msg_text

#: Schema (type) name, rosbag2 style.
TYPE_NAME = "catapult_twin/msg/MavlinkFrame"

#: Channel leaf name under the node: ``<namespace>/<node>/mavlink``.
TOPIC_LEAF = "mavlink"

#: ``direction`` values, and the names the observer hook uses.
SENT, RECEIVED = 0, 1
DIRECTIONS = {"sent": SENT, "received": RECEIVED}
DIRECTION_NAMES = {v: k for k, v in DIRECTIONS.items()}

#: Frame start markers (MAVLink 1 and 2).
STX_V1, STX_V2 = 0xFE, 0xFD

MSG_TEXT = """\
# One raw MAVLink frame the catapult_twin link sent or received, logged by the launch log.
# Log-only channel (not a ROS topic).
uint8 DIRECTION_SENT=0      # the twin sent it to the ground station
uint8 DIRECTION_RECEIVED=1  # the twin received and accepted it (parsed, signature checked)

std_msgs/Header header  # stamp: node clock when the frame was sent / received; frame_id: node name
uint8 direction  # DIRECTION_*
uint32 msgid  # MAVLink message id (from the frame header; 0 if the frame is not v1/v2)
uint8[] data  # the whole frame as on the wire: STX .. checksum (and signature if signed)
"""


def schema_text() -> str:
    """Full concatenated definition (MavlinkFrame, then std_msgs/Header, builtin_interfaces/Time)."""
    return full_text_from(MSG_TEXT, "catapult_twin", msg_text)


def frame_msgid(frame: bytes) -> int:
    """The message id in a MAVLink 1 or 2 frame header (0 when ``frame`` is neither)."""
    if len(frame) >= 10 and frame[0] == STX_V2:
        return frame[7] | (frame[8] << 8) | (frame[9] << 16)
    if len(frame) >= 6 and frame[0] == STX_V1:
        return frame[5]
    return 0


_STAMP = struct.Struct("<iI")


class Encoder:
    """CDR of MavlinkFrame for a fixed ``frame_id``."""

    def __init__(self, frame_id: str):
        raw = frame_id.encode("utf-8")
        self._prefix = struct.pack("<I", len(raw) + 1) + raw + b"\0"
        end = 12 + len(self._prefix) - 4  # body offset after the string (stamp 8 + length 4 + bytes)
        self._pad = b"\0" * ((-(end + 1)) % 4)  # after the uint8 direction, msgid aligns to 4

    def encode(self, stamp_ns: int, direction: int, frame: bytes) -> bytes:
        """Exact CDR bytes of one frame record."""
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        return b"".join(
            (
                b"\x00\x01\x00\x00",
                _STAMP.pack(sec, nsec),
                self._prefix,
                bytes((direction,)),
                self._pad,
                struct.pack("<II", frame_msgid(frame), len(frame)),
                frame,
            )
        )


def decode(data: bytes) -> tuple[int, str, int, int, bytes]:
    """(stamp_ns, frame_id, direction, msgid, frame) from the CDR of one MavlinkFrame."""
    sec, nsec = _STAMP.unpack_from(data, 4)
    (length,) = struct.unpack_from("<I", data, 12)
    frame_id = data[16 : 16 + length - 1].decode("utf-8")
    end = 12 + length  # body offset after the string
    direction = data[4 + end]
    pos = end + 1
    pos += (-pos) % 4
    msgid, count = struct.unpack_from("<II", data, 4 + pos)
    start = 4 + pos + 8
    return sec * 1_000_000_000 + nsec, frame_id, direction, msgid, bytes(data[start : start + count])


class SentFrames:
    """A sink of the replay's timeline (``replay.play``) for the MAVLink record: each record's
    frame, when the twin sent it, goes to ``send(frame)``; the frames it received are skipped."""

    def __init__(self, send):
        self._send = send

    def publish(self, data: bytes) -> None:
        """One MavlinkFrame record (CDR)."""
        _stamp, _frame_id, direction, _msgid, frame = decode(data)
        if direction == SENT:
            self._send(frame)
