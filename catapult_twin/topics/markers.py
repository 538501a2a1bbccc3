"""``~/markers``: the launcher to scale as a ``visualization_msgs/MarkerArray`` (RViz, Foxglove 3D).

The shapes come from ``twin/scene.py``; here they become markers in frame ``guides``, as a
message (``marker_array``) or its exact CDR written directly (``encode_markers``). When they go
out (``MARKERS_RATE_LAUNCHING`` while the physics runs, ``MARKERS_RATE_AT_REST`` otherwise,
riding on the telemetry rounds) is ``outlet.py``'s.
"""

from __future__ import annotations

import struct

from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray

from ..twin import scene
from .frames import FRAME_GUIDES, stamp

#: Marker rates, wall Hz: while launching / braking (smooth in RViz / Foxglove), and at rest.
MARKERS_RATE_LAUNCHING = 30.0
MARKERS_RATE_AT_REST = 1.0

_KINDS = {"cube": Marker.CUBE, "cylinder": Marker.CYLINDER, "line_strip": Marker.LINE_STRIP}


def marker_array(shapes: list[scene.Shape], stamp_ns: int, frame_id: str = FRAME_GUIDES) -> MarkerArray:
    """The MarkerArray of ``shapes`` (a hidden shape becomes a DELETE of its ns/id)."""
    stamp_msg = stamp(stamp_ns)
    out = MarkerArray()
    for sh in shapes:
        m = Marker()
        m.header.stamp = stamp_msg
        m.header.frame_id = frame_id
        m.ns, m.id = sh.ns, sh.id
        if not sh.visible:
            m.action = Marker.DELETE
            out.markers.append(m)
            continue
        m.type = _KINDS[sh.kind]
        m.action = Marker.ADD
        p = m.pose.position
        p.x, p.y, p.z = sh.position
        q = m.pose.orientation
        q.x, q.y, q.z, q.w = sh.orientation
        m.scale.x, m.scale.y, m.scale.z = sh.scale
        m.color.r, m.color.g, m.color.b, m.color.a = sh.color
        if sh.points:
            m.points = [Point(x=x, y=y, z=z) for x, y, z in sh.points]
        out.markers.append(m)
    return out


_KIND_IDS = {"cube": 1, "cylinder": 3, "line_strip": 4}  # visualization_msgs/Marker type constants
_ADD, _DELETE = 0, 2


def _string(text: str) -> bytes:
    raw = text.encode("utf-8")
    return struct.pack("<I", len(raw) + 1) + raw + b"\0"


def _aligned4(*parts: bytes) -> bytes:
    """``parts`` laid out from a 4-aligned offset, each padded to 4 (they hold nothing wider)."""
    out = b""
    for part in parts:
        out += b"\0" * ((-len(out)) % 4) + part
    return out


_EMPTY, _ZERO = _string(""), struct.pack("<I", 0)
#: A Marker's fields after ``points``: colors, texture_resource, texture (stamp, frame_id, format,
#: data), uv_coordinates, text, mesh_resource, mesh_file (filename, data) all empty or 0, and
#: mesh_use_embedded_materials false. Nothing wider than 4 bytes: the same bytes at any 4-aligned offset.
_TAIL = _aligned4(_ZERO, _EMPTY, struct.pack("<iI", 0, 0), _EMPTY, _EMPTY, _ZERO, _ZERO, _EMPTY, _EMPTY, _EMPTY, _ZERO, b"\0")
_BODY = struct.Struct("<10d4fiI?")  # pose, scale, color, lifetime (0 = forever), frame_locked
_HIDDEN = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # a default Marker's pose..color


def encode_markers(shapes: list[scene.Shape], stamp_ns: int, frame_id: str = FRAME_GUIDES) -> bytes:
    """The exact CDR (classic, little endian) of ``marker_array(shapes, stamp_ns, frame_id)``, written
    directly: a few times faster than building the rclpy message and serializing it (the twin
    thread runs it at 30 Hz). Offsets count from after the 4-byte encapsulation header."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    head = _aligned4(struct.pack("<iI", sec, nsec), _string(frame_id), b"")  # padded to 4 for the ns string
    buf = bytearray(b"\x00\x01\x00\x00")
    buf += struct.pack("<I", len(shapes))
    for sh in shapes:
        buf += b"\0" * ((-len(buf)) % 4)  # (len - 4) % 4 == len % 4
        buf += head
        buf += _string(sh.ns)
        buf += b"\0" * ((-len(buf)) % 4)
        visible = sh.visible
        buf += struct.pack("<iii", sh.id, _KIND_IDS[sh.kind] if visible else 0, _ADD if visible else _DELETE)
        buf += b"\0" * ((4 - len(buf)) % 8)  # 8-aligned from after the header
        values = (*sh.position, *sh.orientation, *sh.scale, *sh.color) if visible else _HIDDEN
        buf += _BODY.pack(*values, 0, 0, False)
        buf += b"\0" * ((-len(buf)) % 4)
        points = sh.points if visible else ()
        buf += struct.pack("<I", len(points))
        if points:
            buf += b"\0" * ((4 - len(buf)) % 8)
            buf += struct.pack(f"<{3 * len(points)}d", *(c for p in points for c in p))
        buf += _TAIL
    return bytes(buf)
