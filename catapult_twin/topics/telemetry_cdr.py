"""CDR bytes of the node's telemetry messages, written straight from floats (ROS-free).

The node publishes seven stamped messages at ``publish_rate`` (200 Hz by default). Building
rclpy message objects and letting rclpy convert them costs about 10 µs per message here;
these templates cost about 1 µs: each message type is laid out once as a template buffer
(encapsulation header, frame id, joint names, sequence counts and padding are constant),
and an encode only writes the stamp and the float64 fields into a copy at fixed offsets.
The bytes go to ``Publisher.publish(bytes)`` and, unchanged, to the MCAP log.

Layout: classic CDR (XCDR1), little endian (encapsulation ``00 01 00 00``); a primitive is
aligned to its size counted from the byte after the encapsulation header; a string is a
uint32 length including the NUL, then the bytes; a sequence is a uint32 count, then the
elements (see ``cdr.py``). A test decodes every template with rclpy's own type support.
"""

from __future__ import annotations

import struct

#: CDR encapsulation: representation CDR_LE, no options.
CDR_LE = b"\x00\x01\x00\x00"
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_U32 = struct.Struct("<I")
NS_PER_S = 1_000_000_000


class StampedLayout:
    """Template of one message type that begins with a ``std_msgs/Header``.

    Build it field by field in IDL order (``string``, ``u32``, ``doubles``, ``double_seq``);
    ``encode(stamp_ns, *values)`` then takes the float64 fields in that order.
    """

    def __init__(self, frame_id: str):
        self._buf = bytearray(CDR_LE)
        self._fields: list[tuple[int, struct.Struct]] = []  # (offset, packer) of each float64 run
        self._pad(4)
        self._stamp_at = len(self._buf)
        self._buf += bytes(_STAMP.size)
        self.string(frame_id)

    def _pad(self, align: int) -> None:
        self._buf += bytes(-(len(self._buf) - len(CDR_LE)) % align)

    def string(self, text: str) -> StampedLayout:
        data = text.encode() + b"\0"
        self.u32(len(data))
        self._buf += data
        return self

    def u32(self, value: int) -> StampedLayout:
        self._pad(4)
        self._buf += _U32.pack(value)
        return self

    def doubles(self, n: int) -> StampedLayout:
        """``n`` float64 fields in a row (nested structures of doubles add no padding)."""
        self._pad(8)
        self._fields.append((len(self._buf), struct.Struct(f"<{n}d")))
        self._buf += bytes(8 * n)
        return self

    def double_seq(self, n: int) -> StampedLayout:
        """A ``float64[]`` that always holds ``n`` values."""
        return self.u32(n).doubles(n)

    @property
    def size(self) -> int:
        """Bytes of every encoded message, encapsulation included."""
        return len(self._buf)

    @property
    def n_values(self) -> int:
        """How many floats ``encode`` takes after the stamp."""
        return sum(s.size // 8 for _, s in self._fields)

    def encode(self, stamp_ns: int, *values: float) -> bytes:
        """The message stamped ``stamp_ns`` (node clock, ns) with these float64 fields."""
        if len(values) != self.n_values:
            raise ValueError(f"{self.n_values} values expected, got {len(values)}")
        buf = bytearray(self._buf)
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        _STAMP.pack_into(buf, self._stamp_at, sec, nanosec)
        i = 0
        for offset, packer in self._fields:
            n = packer.size // 8
            packer.pack_into(buf, offset, *values[i : i + n])
            i += n
        return bytes(buf)


def joint_state(frame_id: str, names: tuple[str, ...]) -> StampedLayout:
    """sensor_msgs/JointState with these joints: values = positions, velocities, efforts."""
    layout = StampedLayout(frame_id).u32(len(names))
    for name in names:
        layout.string(name)
    n = len(names)
    return layout.double_seq(n).double_seq(n).double_seq(n)


def fluid_pressure(frame_id: str) -> StampedLayout:
    """sensor_msgs/FluidPressure: values = fluid_pressure (Pa), variance (Pa²)."""
    return StampedLayout(frame_id).doubles(2)


def temperature(frame_id: str) -> StampedLayout:
    """sensor_msgs/Temperature: values = temperature (°C), variance."""
    return StampedLayout(frame_id).doubles(2)


def accel_stamped(frame_id: str) -> StampedLayout:
    """geometry_msgs/AccelStamped: values = linear x, y, z (m/s²), angular x, y, z (rad/s²)."""
    return StampedLayout(frame_id).doubles(6)


def vector3_stamped(frame_id: str) -> StampedLayout:
    """geometry_msgs/Vector3Stamped: values = x, y, z."""
    return StampedLayout(frame_id).doubles(3)


def wrench_stamped(frame_id: str) -> StampedLayout:
    """geometry_msgs/WrenchStamped: values = force x, y, z (N), torque x, y, z (N m)."""
    return StampedLayout(frame_id).doubles(6)
