"""Results of a launch: the LaunchResult of spec §12 and the separation event."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields


@dataclass(frozen=True)
class LaunchResult:
    """What a launch reports (spec §12); also the CLI's JSON keys and the node's launch report."""

    launch_speed: float  #: trolley (= UAV) speed at separation, m/s
    separation_time: float  #: from lock release to separation, s
    separation_travel: float  #: s at separation, m
    braking_distance: float  #: largest s after separation minus separation_travel, m
    settle_time: float  #: from separation to the start of the settled window, s (nan: not settled)
    peak_launch_accel_g: float  #: largest a/g while attached, -
    peak_trolley_decel: float  #: largest -a after separation, m/s^2
    peak_piston_accel: float  #: largest |a_p| over the run, m/s^2
    peak_cable_tension: float  #: largest cable tension over the run, N
    pressure_at_separation: float  #: absolute gas pressure at separation, Pa
    min_temperature: float  #: lowest gas temperature, K
    leaked_air_mass: float  #: integral of the leak over the run, kg
    gas_work: float  #: integral of (p - p0) f_p v_p dt, J
    energy_balance_rel: float  #: energy residual over gas work, -
    propeller_diameter: float  #: m
    engine_power: float  #: W

    def to_dict(self) -> dict[str, float | None]:
        """JSON-ready: NaN (e.g. never settled) becomes None."""
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(self).items()}


#: Units of the LaunchResult fields, for tables and reports.
UNITS = {
    "launch_speed": "m/s",
    "separation_time": "s",
    "separation_travel": "m",
    "braking_distance": "m",
    "settle_time": "s",
    "peak_launch_accel_g": "g",
    "peak_trolley_decel": "m/s^2",
    "peak_piston_accel": "m/s^2",
    "peak_cable_tension": "N",
    "pressure_at_separation": "Pa",
    "min_temperature": "K",
    "leaked_air_mass": "kg",
    "gas_work": "J",
    "energy_balance_rel": "-",
    "propeller_diameter": "m",
    "engine_power": "W",
}

RESULT_FIELDS = tuple(f.name for f in fields(LaunchResult))


@dataclass(frozen=True)
class Separation:
    """The UAV leaving the trolley (spec §7), located inside the step."""

    t: float  #: time after release, s
    s: float  #: travel, m
    v: float  #: launch speed, m/s
    p: float  #: pressure, Pa absolute


@dataclass(frozen=True)
class EndStop:
    """The piston left its stroke 0 <= x_p <= stroke (spec §8): an end-stop impact."""

    t: float  #: s
    x_p: float  #: piston travel, m
    v_p: float  #: piston speed at impact, m/s


@dataclass(frozen=True)
class RearStop:
    """The trolley rolled back onto its start buffer (s < 0), e.g. a leaking launcher on a
    slope: the run ends there, the impact's kinetic energy counted as the trolley's final."""

    t: float  #: s
    v: float  #: trolley speed at the buffer, m/s (negative)


@dataclass(frozen=True)
class CableBreak:
    """The cable parted (fault injection): the trolley and UAV coast from here."""

    t: float  #: s
    s: float  #: trolley travel at the break, m
    v: float  #: trolley speed at the break, m/s


@dataclass(frozen=True)
class PhysicsFaults:
    """Physical failures a test can switch on (issue 7); none by default."""

    cable_break_at: float = math.inf  #: trolley travel s at which the cable parts, m
    uav_hang_up: bool = False  #: the UAV does not leave the trolley and brakes with it
