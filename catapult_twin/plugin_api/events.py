"""What the twin tells its I/O modules, and how they ask it to act. ROS-free.

The node owns timing, the state machine and the ROS interfaces; the MAVLink link and
the MCAP launch log are *observers*: the node calls these methods (from its one twin
thread, never concurrently) and they must return quickly. Times are the node clock in
integer nanoseconds (``stamp_ns``), the same clock the ROS messages are stamped with.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..model import CatapultParams, LaunchResult, Sample, Separation

#: Commands the state machine takes, from ROS services or from a ground station.
COMMANDS = ("arm", "release", "abort", "reset", "clear_fault")

#: The twin's states (msg_docs/state_machine.md; ``twin/state_machine.py`` moves between them):
#: defined once here, where the core and the plug-ins meet.
SAFE, CHARGING, ARMED, LAUNCHING, BRAKING, LAUNCHED, FAULT = "SAFE", "CHARGING", "ARMED", "LAUNCHING", "BRAKING", "LAUNCHED", "FAULT"
#: Every state, in the order of a launch.
STATES = (SAFE, CHARGING, ARMED, LAUNCHING, BRAKING, LAUNCHED, FAULT)


@dataclass(frozen=True)
class CommandAnswer:
    """Answer to a command."""

    accepted: bool
    message: str  #: the reason when refused; a short confirmation when accepted
    retry_later: bool = False  #: refused only for now (e.g. busy charging): MAVLink TEMPORARILY_REJECTED


#: ``request(command, source) -> CommandAnswer``: how an observer asks the twin to act
#: (source is e.g. "mavlink"); runs the same state machine as the ROS services.
CommandRequest = Callable[[str, str], CommandAnswer]


@dataclass(frozen=True)
class DiagnosticEntry:
    """One status for ``/diagnostics`` (level as diagnostic_msgs: 0 OK, 1 WARN, 2 ERROR, 3 STALE)."""

    name: str
    level: int
    message: str
    values: dict[str, str]


@dataclass(frozen=True)
class VehicleState:
    """The aircraft as an autopilot would report it (``catapult_twin/twin/vehicle.py``), SI units.

    Position WGS-84; velocity in the local north-east-down frame; attitude in radians (roll
    right wing down positive, pitch nose up positive, yaw = true heading clockwise from north,
    [0, 2 pi)). The site (the guides' start) is the home position.
    """

    lat_deg: float  #: latitude, deg
    lon_deg: float  #: longitude, deg
    alt_msl_m: float  #: altitude above mean sea level, m
    rel_alt_m: float  #: altitude above the home position (the site), m
    vn: float  #: velocity north, m/s
    ve: float  #: velocity east, m/s
    vd: float  #: velocity down, m/s
    roll: float  #: rad
    pitch: float  #: rad
    yaw: float  #: rad, true heading of the body
    airspeed: float  #: m/s (still air: equal to the speed along the path)
    groundspeed: float  #: horizontal speed, m/s
    climb_rate: float  #: m/s, up positive
    heading_deg: float  #: heading of the track, deg in [0, 360)
    in_air: bool  #: off the trolley
    phase: str  #: on_trolley | released (fly-out off) | climb_out | loiter | on_ground (twin/vehicle.py)
    home_lat_deg: float  #: the home position = the site (the guides' start), deg
    home_lon_deg: float  #: deg
    home_alt_msl_m: float  #: m above mean sea level
    ready_to_arm: bool = False  #: set by the core: an arm would be accepted now
    east_m: float = 0.0  #: position in the site's local east-north-up frame (the guides' start), m
    north_m: float = 0.0  #: m
    up_m: float = 0.0  #: m


class TwinObserver:
    """Base class with no-op hooks; override what you need.

    Every hook is called from the core's one thread, never concurrently, and must return
    quickly (``on_sample`` and ``on_vehicle`` run at the physics rate): store what you need
    and do the slow work (sockets, files) in ``poll()``.
    """

    def on_advertise(self, topic: str, type_name: str, qos: Any) -> None:
        """A publisher exists: ``type_name`` like ``sensor_msgs/msg/JointState``, ``qos`` an rclpy QoSProfile."""

    def on_publish(self, topic: str, data: bytes, stamp_ns: int) -> None:
        """The node published on ``topic`` (fully resolved name) at ``stamp_ns``: ``data`` is the
        message's CDR bytes (encapsulation header included), exactly what went out."""

    def on_state(self, state: str, previous: str, reason: str, stamp_ns: int) -> None:
        """The state machine changed state."""

    def on_arm(self, params: CatapultParams, prediction: LaunchResult, launch_number: int, stamp_ns: int) -> None:
        """A launch begins: armed with these parameters and this offline prediction."""

    def on_release(self, stamp_ns: int) -> None:
        """The locks were released: t = 0 of the physics."""

    def on_sample(self, sample: Sample, stamp_ns: int) -> None:
        """One physics step after release (every step, e.g. 1 kHz)."""

    def on_separation(self, separation: Separation, peak_accel_g: float, stamp_ns: int) -> None:
        """The UAV left the trolley; ``stamp_ns`` is the exact separation instant on the node clock."""

    def on_settled(self, result: LaunchResult, stamp_ns: int) -> None:
        """The trolley settled: the launch's final result."""

    def on_launch_end(self, reason: str, result: LaunchResult | None, stamp_ns: int) -> None:
        """The launch is over (settled, aborted or faulted): close what belongs to it."""

    def on_vehicle(self, vehicle: VehicleState, stamp_ns: int) -> None:
        """The aircraft's state at ``stamp_ns``: at the physics rate while the trolley or the UAV
        moves, at the telemetry rate at rest. Keep it cheap per call: store it, send in ``poll()``."""

    def on_command(self, command: str, source: str, result: CommandAnswer, stamp_ns: int) -> None:
        """A command was taken or refused (from any source)."""

    def on_fault(self, name: str, message: str, stamp_ns: int) -> None:
        """A fault became active."""

    def on_mavlink_frame(self, direction: str, data: bytes, stamp_ns: int) -> None:
        """A whole raw MAVLink frame went out (``direction`` "sent") or was received and accepted
        ("received") at ``stamp_ns``; a MAVLink plug-in reports them through
        ``ObserverContext.mavlink_frame`` and the node hands them to every observer (the log records them)."""

    def poll(self, stamp_ns: int) -> None:
        """Called from a node timer (about 100 Hz): read sockets, send periodic messages."""

    def diagnostics(self) -> list[DiagnosticEntry]:
        """Statuses for ``/diagnostics`` (1 Hz)."""
        return []

    def close(self) -> None:
        """The node is shutting down: flush and release resources."""
