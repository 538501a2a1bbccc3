"""The launch log's full-rate physics channel: schema ``catapult_twin/msg/PhysicsSample``.

One message per physics step (every ``Sample`` of the ``LaunchStepper``, e.g. 1 kHz),
with every quantity the model derives, SI units. It exists only in the log (the node
does not publish it at this rate), so its schema is carried by the MCAP file itself:
``ros2msg`` text below plus its dependencies, which rosbags, Foxglove and the mcap tools
read from the file; ``ros2 bag play`` skips it (no installed type) and so does ``replay``.

The CDR is packed here with a fixed layout (struct), exactly as a ROS 2 serializer would
write the definition below: Header (int32 sec, uint32 nanosec, string frame_id), padding
to 8, the float64 fields in order, then the uint8 phase.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

from ..model import ATTACHED, FREE, SETTLED
from .msg_definitions import full_text_from, msg_text

#: Schema (type) name, rosbag2 style.
TYPE_NAME = "catapult_twin/msg/PhysicsSample"

#: Channel metadata key that marks a channel as log-only (not a topic of the node).
LOG_ONLY_KEY = "catapult_twin_log_only"

#: (field, unit, meaning) of the float64 fields, in wire order.
FIELDS: tuple[tuple[str, str, str], ...] = (
    ("t", "s", "time since lock release"),
    ("s", "m", "trolley travel from its start"),
    ("v", "m/s", "trolley speed"),
    ("a", "m/s^2", "trolley acceleration"),
    ("x", "m", "distance behind the pulley tangent, L0 - s"),
    ("beta", "rad", "cable angle from vertical"),
    ("x_p", "m", "piston travel"),
    ("v_p", "m/s", "piston speed"),
    ("a_p", "m/s^2", "piston acceleration"),
    ("p", "Pa", "gas pressure, absolute"),
    ("temperature", "K", "gas temperature"),
    ("air_mass", "kg", "air in receiver and cylinder"),
    ("mdot", "kg/s", "leak rate out through the piston gap"),
    ("f_p", "N", "gas force on the piston (p - p0) f_p"),
    ("tension", "N", "cable tension"),
    ("lift", "N", "UAV lift"),
    ("drag", "N", "UAV drag"),
    ("thrust", "N", "propeller thrust"),
    ("friction", "N", "roller and bearing friction, signed with v"),
    ("normal_load", "N", "normal load on the guides"),
    ("uav_accel", "m/s^2", "acceleration of the UAV alone (its acceleration after separation)"),
    ("separation_margin", "m/s^2", "separation event function (UAV leaves when <= 0)"),
    ("leaked_air_mass", "kg", "air leaked so far"),
    ("gas_work", "J", "gas work on the piston so far"),
)

#: Values of the ``phase`` field.
PHASES = {ATTACHED: 0, FREE: 1, SETTLED: 2}
PHASE_NAMES = {v: k for k, v in PHASES.items()}


def _msg_text() -> str:
    lines = [
        "# One physics step of a catapult launch, logged at the full physics rate by catapult_twin.",
        "# Log-only channel (not a ROS topic). SI units.",
        "uint8 PHASE_ATTACHED=0  # the UAV rides the trolley",
        "uint8 PHASE_FREE=1      # after separation, the trolley brakes on the cable",
        "uint8 PHASE_SETTLED=2   # the trolley has settled",
        "",
        "std_msgs/Header header  # stamp: node clock at this step; frame_id: node name",
    ]
    for name, unit, doc in FIELDS:
        lines.append(f"float64 {name}  # {doc}, {unit}")
    lines.append("uint8 phase  # PHASE_*")
    return "\n".join(lines) + "\n"


#: The ``.msg`` text of PhysicsSample.
MSG_TEXT = _msg_text()


def schema_text() -> str:
    """Full concatenated definition (PhysicsSample, then std_msgs/Header, builtin_interfaces/Time)."""
    return full_text_from(MSG_TEXT, "catapult_twin", msg_text)


_FLOATS = struct.Struct(f"<{len(FIELDS)}d")
_PHASE = struct.Struct("<B")
_STAMP = struct.Struct("<iI")


class Encoder:
    """CDR of PhysicsSample for a fixed ``frame_id``: one ``struct`` call per sample."""

    def __init__(self, frame_id: str):
        raw = frame_id.encode("utf-8")
        # body offsets (after the 4-byte encapsulation): stamp 0..8, string length 8..12, bytes + NUL
        end = 12 + len(raw) + 1
        pad = (-end) % 8
        self._frame = struct.pack("<I", len(raw) + 1) + raw + b"\0" + b"\0" * pad
        self._struct = struct.Struct(f"<4siI{len(self._frame)}s{len(FIELDS)}dB")
        self._pack = self._struct.pack

    def encode(self, stamp_ns: int, values: Sequence[float], phase: int) -> bytes:
        """Exact CDR bytes for one sample (``values`` in ``FIELDS`` order)."""
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        return self._pack(b"\x00\x01\x00\x00", sec, nsec, self._frame, *values, phase)

    def encode_sample(self, sample, stamp_ns: int) -> bytes:
        """Exact CDR bytes of a model ``Sample`` stamped ``stamp_ns``."""
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        if _DERIVED_IN_ORDER:  # Derived's fields are FIELDS[1:22]: unpack the NamedTuple directly
            return self._pack(
                b"\x00\x01\x00\x00", sec, nsec, self._frame, sample.t, *sample.d, sample.leaked, sample.gas_work, PHASES.get(sample.phase, 255)
            )
        return self.encode(stamp_ns, sample_values(sample), PHASES.get(sample.phase, 255))


def _derived_in_order() -> bool:
    from ..model.dynamics import Derived

    names = tuple(n if n != "T" else "temperature" for n in Derived._fields)
    return names == tuple(f[0] for f in FIELDS[1 : 1 + len(names)]) and len(names) + 3 == len(FIELDS)


#: True when the model's Derived tuple lists exactly the fields s .. separation_margin in wire order.
_DERIVED_IN_ORDER = _derived_in_order()


def sample_values(sample) -> tuple[float, ...]:
    """The float64 fields of a model ``Sample`` in ``FIELDS`` order."""
    d = sample.d
    return (
        sample.t,
        d.s,
        d.v,
        d.a,
        d.x,
        d.beta,
        d.x_p,
        d.v_p,
        d.a_p,
        d.p,
        d.T,
        d.air_mass,
        d.mdot,
        d.f_p,
        d.tension,
        d.lift,
        d.drag,
        d.thrust,
        d.friction,
        d.normal_load,
        d.uav_accel,
        d.separation_margin,
        sample.leaked,
        sample.gas_work,
    )


def decode(data: bytes) -> tuple[int, str, tuple[float, ...], int]:
    """(stamp_ns, frame_id, values, phase) from the CDR of one PhysicsSample."""
    sec, nsec = _STAMP.unpack_from(data, 4)
    (length,) = struct.unpack_from("<I", data, 12)
    frame = data[16 : 16 + length - 1].decode("utf-8")
    end = 12 + length  # body offset after the string
    start = 4 + end + ((-end) % 8)
    values = _FLOATS.unpack_from(data, start)
    (phase,) = _PHASE.unpack_from(data, start + _FLOATS.size)
    return sec * 1_000_000_000 + nsec, frame, values, phase
