"""Results of a launch: the LaunchResult of docs/model.md §10, its outcome and the events of a run."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

#: How a run ended (docs/model.md §10), the ``outcome`` of a LaunchResult. Checked in this order; the
#: first that holds is the outcome:
#:
#: - ``no_launch``: the UAV did not leave the trolley moving forward: no separation by the
#:   end of the run, or separation at a launch speed <= 0 (the gas cannot push the trolley
#:   ahead of the UAV at release, so it leaves at once, or the trolley rolled back with it).
#: - ``end_stop``: launched, but the piston left the front of its stroke (x_p > stroke) at
#:   some time of the run: an end-stop impact (docs/model.md §9). The model does not stop the piston
#:   there, so what follows the impact is not physical. (The rear of the stroke, x_p < 0,
#:   is reached exactly when s < 0: that is the rear stop.)
#: - ``rear_stop``: launched, and the trolley rolled back onto its start buffer (s < 0, e.g. a
#:   leaking launcher on a slope): the run ends there; ``settle_time`` is undefined.
#: - ``settled``: launched, and the trolley settled (docs/model.md §9: |v| < 0.05 m/s and
#:   |a| < 0.5 m/s^2 for 0.1 s) before ``solver.t_max``.
#: - ``not_settled``: launched, and the run stopped before the trolley settled:
#:   ``solver.t_max`` was reached, or the run was asked to stop at separation (a prediction,
#:   ``simulate_batch(until="separation")``); a result read while a run is still going says so too.
OUTCOMES = ("settled", "rear_stop", "end_stop", "not_settled", "no_launch")
SETTLED_OUTCOME, REAR_STOP_OUTCOME, END_STOP_OUTCOME, NOT_SETTLED_OUTCOME, NO_LAUNCH_OUTCOME = OUTCOMES


def outcome(launch_speed: float, end_stop: bool, rear_stop: bool, settled: bool) -> str:
    """The outcome (one of ``OUTCOMES``) of a run: launch speed (m/s, NaN: never separated),
    whether the piston hit its end stop, whether the trolley reached the rear stop, whether it settled."""
    if not launch_speed > 0.0:
        return NO_LAUNCH_OUTCOME
    if end_stop:
        return END_STOP_OUTCOME
    if rear_stop:
        return REAR_STOP_OUTCOME
    return SETTLED_OUTCOME if settled else NOT_SETTLED_OUTCOME


def speed_margin(launch_speed: float, lift_off_speed: float) -> float:
    """launch_speed / lift_off_speed, - (docs/model.md §10); NaN without a launch, 0 if the UAV never lifts."""
    if math.isnan(launch_speed):
        return math.nan
    return launch_speed / lift_off_speed


@dataclass(frozen=True)
class LaunchResult:
    """What a launch reports (docs/model.md §10); also the CLI's JSON keys and the node's launch report.

    Undefined values are NaN (``to_dict``: None, JSON null): a run that never separated has no
    launch speed, one that never settled no settle time, one whose UAV left at release no
    peak launch acceleration.
    """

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
    gas_work: float  #: integral of max(p - p0, 0) f_p v_p dt (the cable's work), J
    energy_balance_rel: float  #: energy residual over gas work, -
    propeller_diameter: float  #: m
    engine_power: float  #: W
    lift_off_speed: float  #: speed of lift = weight's normal component, sqrt(2 M g cos phi / (rho S Cy)), m/s (inf: Cy = 0)
    speed_margin: float  #: launch_speed / lift_off_speed, - (a launch is usually wanted at >= 1.1)
    slack_cable_time: float  #: time the gas was below ambient and the cable slack, s (at the step's resolution)
    slack_cable_intervals: int  #: number of separate slack-cable intervals, -
    outcome: str  #: how the run ended: one of OUTCOMES (see there)
    # The climb-out after separation (docs/model.md §15): NaN when it did not run (flyout.duration 0,
    # a run stopped at separation, no launch). Heights are from the separation point.
    flyout_min_height: float = math.nan  #: lowest height above the separation point over the fly-out (the sink), m
    flyout_check_height: float = math.nan  #: height above the separation point at flyout.check_time, m
    flyout_check_climb_rate: float = math.nan  #: climb rate at flyout.check_time, m/s
    flyout_check_speed: float = math.nan  #: airspeed at flyout.check_time, m/s
    flyout_stalled: float = math.nan  #: 1.0 if it stalled during the fly-out, else 0.0, -
    flyout_stall_time: float = math.nan  #: first stall, s after separation (NaN: none)
    flyout_ground_time: float = math.nan  #: reached the ground, s after separation (NaN: never)

    def to_dict(self) -> dict[str, float | int | str | None]:
        """JSON-ready (strict JSON: ``json.dumps(..., allow_nan=False)`` accepts it): NaN and
        infinities (undefined, e.g. never settled; never lifting) become None."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()}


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
    "lift_off_speed": "m/s",
    "speed_margin": "-",
    "slack_cable_time": "s",
    "slack_cable_intervals": "-",
    "outcome": "-",
    "flyout_min_height": "m",
    "flyout_check_height": "m",
    "flyout_check_climb_rate": "m/s",
    "flyout_check_speed": "m/s",
    "flyout_stalled": "-",
    "flyout_stall_time": "s",
    "flyout_ground_time": "s",
}

RESULT_FIELDS = tuple(f.name for f in fields(LaunchResult))
#: The LaunchResult fields of the climb-out after separation (NaN when it did not run).
FLYOUT_FIELDS = tuple(name for name in RESULT_FIELDS if name.startswith("flyout_"))
#: The LaunchResult fields that are numbers (all but ``outcome``).
NUMERIC_FIELDS = tuple(f.name for f in fields(LaunchResult) if f.type in ("float", "int"))


@dataclass(frozen=True)
class Separation:
    """The UAV leaving the trolley (docs/model.md §8), located inside the step."""

    t: float  #: time after release, s
    s: float  #: travel, m
    v: float  #: launch speed, m/s
    p: float  #: pressure, Pa absolute


@dataclass(frozen=True)
class EndStop:
    """The piston left the front of its stroke, x_p > stroke (docs/model.md §9): an end-stop impact.

    (x_p < 0, the rear of the stroke, happens exactly when s < 0: the ``RearStop``.)"""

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
    """Physical failures a test can switch on (docs/model.md §9; msg_docs/faults.md); none by default."""

    cable_break_at: float = math.inf  #: trolley travel s at which the cable parts, m
    uav_hang_up: bool = False  #: the UAV does not leave the trolley and brakes with it
