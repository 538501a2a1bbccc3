"""What the link sends: MAVLink constants of the twin and the field values of each message.

Pure functions of the twin's state (no socket, no clock): HEARTBEAT fields from the state,
VFR_HUD values from the physics, STATUSTEXT chunking, AUTOPILOT_VERSION's version word,
``time_boot_ms`` and the fixed-rate schedule. Every message and field is listed in
msg_docs/mavlink.md ("Messages sent").
"""

from __future__ import annotations

import math
import re

from pymavlink.dialects.v20 import common as mav2

from ..model import CatapultParams
from ..plugin_api.events import ARMED, BRAKING, CHARGING, FAULT, LAUNCHED, LAUNCHING, SAFE, STATES, Sample, Separation

MAV_TYPE = mav2.MAV_TYPE_FIXED_WING
MAV_AUTOPILOT = mav2.MAV_AUTOPILOT_GENERIC
#: HEARTBEAT.mavlink_version (the MAVLink spec fixes it at 3).
MAVLINK_VERSION = 3

#: Twin states -> HEARTBEAT custom_mode (with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED); 255 = unknown state.
CUSTOM_MODES = {state: mode for mode, state in enumerate(STATES)}  # SAFE 0 ... FAULT 6, in the order of a launch
UNKNOWN_CUSTOM_MODE = 255
#: States in which the UAV counts as armed (MAV_MODE_FLAG_SAFETY_ARMED): ARMED or later.
ARMED_STATES = frozenset({ARMED, LAUNCHING, BRAKING, LAUNCHED})
#: States from release on (MAV_STATE_ACTIVE); on the ground it is MAV_STATE_STANDBY.
ACTIVE_STATES = frozenset({LAUNCHING, BRAKING, LAUNCHED})
#: States that put the UAV back on the ground (a new UAV on the trolley).
GROUND_STATES = frozenset({SAFE, CHARGING, ARMED})

#: Periodic messages (HEARTBEAT, EXTENDED_SYS_STATE, idle VFR_HUD), s. MAVLink's heartbeat rate is 1 Hz.
HEARTBEAT_PERIOD_S = 1.0
HEARTBEAT_PERIOD_NS = int(HEARTBEAT_PERIOD_S * 1e9)
#: STATUSTEXT text field, bytes (MAVLink 2 chunks longer texts with id/chunk_seq).
STATUSTEXT_LEN = 50
#: Longest text sent, in chunks (longer reasons are cut).
STATUSTEXT_MAX_CHUNKS = 4
#: time_boot_ms is a uint32 of milliseconds: it wraps at 2^32 ms (~49.7 days).
TIME_BOOT_MS_MASK = 0xFFFFFFFF

#: AUTOPILOT_VERSION.capabilities: MAVLink 2, COMMAND_INT, parameters as floats.
CAPABILITIES = (
    mav2.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mav2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
)
#: flight_sw_version's release type byte (FIRMWARE_VERSION_TYPE_DEV: a twin, not flight software).
FIRMWARE_VERSION_TYPE_DEV = mav2.FIRMWARE_VERSION_TYPE_DEV
#: The one (read-only) parameter offered to ground stations: our system id.
PARAM_SYSID = "SYSID_THISMAV"

_SEVERITY_NAMES = {
    mav2.MAV_SEVERITY_EMERGENCY: "EMERGENCY",
    mav2.MAV_SEVERITY_ALERT: "ALERT",
    mav2.MAV_SEVERITY_CRITICAL: "CRITICAL",
    mav2.MAV_SEVERITY_ERROR: "ERROR",
    mav2.MAV_SEVERITY_WARNING: "WARNING",
    mav2.MAV_SEVERITY_NOTICE: "NOTICE",
    mav2.MAV_SEVERITY_INFO: "INFO",
    mav2.MAV_SEVERITY_DEBUG: "DEBUG",
}


def severity_name(severity: int) -> str:
    """MAV_SEVERITY name, for logs and docs."""
    return _SEVERITY_NAMES.get(severity, str(severity))


def heartbeat_fields(state: str, status: int | None = None) -> tuple[int, int, int]:
    """(base_mode, custom_mode, system_status) of HEARTBEAT in twin ``state``; ``status`` overrides the last."""
    base_mode = mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if state in ARMED_STATES:
        base_mode |= mav2.MAV_MODE_FLAG_SAFETY_ARMED
    if status is None:
        if state == FAULT:
            status = mav2.MAV_STATE_CRITICAL
        elif state in ACTIVE_STATES:
            status = mav2.MAV_STATE_ACTIVE
        else:
            status = mav2.MAV_STATE_STANDBY
    return base_mode, CUSTOM_MODES.get(state, UNKNOWN_CUSTOM_MODE), status


def boot_ms(stamp_ns: int, boot_ns: int) -> int:
    """time_boot_ms of a node-clock stamp: ms since the node's start ``boot_ns``, wrapping at 2^32."""
    return max(0, (stamp_ns - boot_ns) // 1_000_000) & TIME_BOOT_MS_MASK


def flight_sw_version(version: str) -> int:
    """AUTOPILOT_VERSION.flight_sw_version of a package version "MAJOR.MINOR.PATCH".

    major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE_DEV, one byte each (the
    MAVLink encoding): missing parts are 0, a suffix ("1.2.3rc1", "1.2.dev0") is ignored,
    a part over 255 is 255.
    """
    m = re.match(r"(\d+)(?:\.(\d+))?(?:\.(\d+))?", version.strip())
    major, minor, patch = (min(255, int(g)) if g else 0 for g in (m.groups() if m else ()) or (None, None, None))
    return (major << 24) | (minor << 16) | (patch << 8) | FIRMWARE_VERSION_TYPE_DEV


def launch_text(speed: float, peak_g: float, margin: float) -> str:
    """The takeoff STATUSTEXT, e.g. ``Launch: takeoff 17.52 m/s, peak 5.4 g, margin 1.12``:
    launch speed (m/s), peak acceleration while attached (g), speed margin (launch speed /
    lift-off speed, -). 50 characters up to 99.99 m/s and 9.9 g, so one STATUSTEXT; longer
    ones go out in chunks (``statustext_chunks``)."""
    return f"Launch: takeoff {speed:.2f} m/s, peak {peak_g:.1f} g, margin {margin:.2f}"


def statustext_chunks(text: str) -> list[bytes]:
    """Text as STATUSTEXT chunks of <= 50 bytes (ASCII; longer than 4 chunks is cut).

    A text that fills its last chunk exactly is followed by an empty chunk, so the
    receiver sees the terminator (MAVLink STATUSTEXT chunking).
    """
    data = text.encode("ascii", "replace")[: STATUSTEXT_LEN * STATUSTEXT_MAX_CHUNKS]
    if len(data) <= STATUSTEXT_LEN:
        return [data]
    chunks = [data[i : i + STATUSTEXT_LEN] for i in range(0, len(data), STATUSTEXT_LEN)]
    if len(chunks[-1]) == STATUSTEXT_LEN and len(chunks) < STATUSTEXT_MAX_CHUNKS:
        chunks.append(b"")
    return chunks


def schedule(next_ns: int | None, stamp_ns: int, period_ns: int) -> tuple[bool, int | None]:
    """Fixed-rate schedule on the node clock: (send now?, next due stamp).

    Keeps its phase while on time (no drift), re-anchors after a stall longer than a
    period (no burst of catch-up messages) and when the clock goes back (sim time reset).
    """
    if next_ns is None or stamp_ns < next_ns - period_ns:
        return True, stamp_ns + period_ns
    if stamp_ns < next_ns:
        return False, next_ns
    nxt = next_ns + period_ns
    return True, nxt if nxt > stamp_ns else stamp_ns + period_ns


def propeller_thrust(params: CatapultParams, v: float) -> float:
    """The propeller of docs/model.md eq. 6.4: T(v) = T0 max(0, 1 - v / (J0 f D)), N (0 with thrust off)."""
    v0 = params.zero_thrust_speed
    return params.static_thrust * max(0.0, 1.0 - v / v0) if v0 > 0 else 0.0


def hud_values(
    params: CatapultParams | None,
    separation: Separation | None,
    separation_ns: int,
    sample: Sample | None,
    stamp_ns: int,
    at_release: bool = False,
) -> tuple[float, int, float, float]:
    """VFR_HUD's (air/ground speed m/s, throttle %, alt m, climb m/s) of the UAV.

    Attached (``sample``): the trolley's speed and the propeller model's thrust T(v) as a
    percentage of static thrust T0. ``at_release`` (no sample yet): at rest at the start of
    the guides, T(0) = T0, so throttle 100. After ``separation`` (at node-clock
    ``separation_ns``) the twin does not model the flight: the UAV keeps its launch speed
    along the guides' direction (thrust at that speed). None of these (on the ground): all zero.
    Once the twin reports the aircraft (``on_vehicle``) the link takes speed, altitude, climb
    and heading from the ``VehicleState`` instead and keeps only the throttle from here.
    """
    p = params
    sin_phi = math.sin(p.elevation) if p is not None else 0.0
    t0 = p.static_thrust if p is not None else 0.0
    sep = separation
    if sep is not None:
        speed = sep.v
        dt = max(0.0, (stamp_ns - separation_ns) * 1e-9)
        alt = (sep.s + sep.v * dt) * sin_phi
        thrust = propeller_thrust(p, sep.v) if p is not None else 0.0
    elif sample is not None:
        speed = sample.d.v
        alt = sample.d.s * sin_phi
        thrust = sample.d.thrust
    elif at_release and p is not None:
        speed, alt, thrust = 0.0, 0.0, propeller_thrust(p, 0.0)
    else:
        return 0.0, 0, 0.0, 0.0
    throttle = round(100.0 * thrust / t0) if t0 > 0.0 else 0
    return float(speed), max(0, min(100, throttle)), float(alt), float(speed * sin_phi)
