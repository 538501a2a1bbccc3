"""Fault injection: what a test can switch on, and what each one does (msg_docs/faults.md). ROS-free.

The node declares one ROS parameter per ``FAULT_KEYS`` entry (``fault.*``, settable in any
state) and asks this module what follows: the physics faults go to the stepper as
``PhysicsFaults``, the sensor fault filters what is published, the others change the
state machine's timing (charging that never completes, locks that do not open).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, fields
from typing import Any

from ..model.results import PhysicsFaults
from .charging import charge_for

#: Pressure sensor modes: only what is published changes, never the physics.
SENSOR_MODES = ("ok", "dropout", "stuck", "noisy")

#: A charge that has not completed after this many times its nominal duration (at full
#: compressor flow) plus CHARGE_TIMEOUT_MARGIN seconds is a fault.
CHARGE_TIMEOUT_FACTOR = 1.5
CHARGE_TIMEOUT_MARGIN = 2.0  # s

#: The trolley must have moved this far (m) within LOCK_RELEASE_TIMEOUT (s) of a release.
LOCK_RELEASE_TIMEOUT = 1.0
LOCK_RELEASE_MIN_TRAVEL = 0.001


@dataclass(frozen=True)
class FaultKey:
    """One ``fault.*`` parameter."""

    name: str
    default: Any
    description: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] | None = None


FAULT_KEYS: tuple[FaultKey, ...] = (
    FaultKey("fault.piston_gap", 0.0, "worn seal: radial piston gap from the next launch on, m (0 = off; max of this and cylinder.piston_gap)", 0.0, 0.005),
    FaultKey("fault.valve_stuck_closed", False, "receiver valve never opens: CHARGING times out into FAULT"),
    FaultKey("fault.lock_release_fails", False, "release accepted but the locks hold: FAULT after the lock timeout"),
    FaultKey("fault.compressor_flow_factor", 1.0, "scales the compressor flow, - (0 = dead compressor: the charge times out)", 0.0, 1.0),
    FaultKey("fault.pressure_sensor", "ok", "pressure sensor: ok | dropout (no messages) | stuck (last value) | noisy", choices=SENSOR_MODES),
    FaultKey("fault.pressure_noise_std", 0.0, "standard deviation of the noisy sensor, Pa", 0.0, 1.0e7),
    FaultKey("fault.seed", 0, "seed of the sensor noise", 0, 2**31 - 1),
    FaultKey("fault.cable_break_at", 0.0, "the cable parts at this trolley travel, m (0 = never)", 0.0, 100.0),
    FaultKey("fault.uav_hang_up", False, "the UAV does not leave the trolley and brakes with it"),
)


class FaultError(ValueError):
    """A fault parameter is of the wrong type or out of range."""


def check_fault(name: str, value: Any) -> Any:
    """``value`` converted for fault key ``name``, or FaultError naming key, value and range."""
    key = next((k for k in FAULT_KEYS if k.name == name), None)
    if key is None:
        raise FaultError(f"{name}: unknown fault key (fault keys: {', '.join(k.name for k in FAULT_KEYS)})")
    kind = type(key.default)
    if kind is bool:
        if not isinstance(value, bool):
            raise FaultError(f"{name} = {value!r}: must be true or false")
        return value
    if kind is str:
        if value not in key.choices:
            raise FaultError(f"{name} = {value!r}: must be one of {' | '.join(key.choices)}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (kind is int and isinstance(value, float) and not value.is_integer()):
        raise FaultError(f"{name} = {value!r}: must be a {'whole number' if kind is int else 'number'} in [{key.lo:g}, {key.hi:g}]")
    value = kind(value)
    if not math.isfinite(value) or not key.lo <= value <= key.hi:
        raise FaultError(f"{name} = {value!r}: out of range, allowed [{key.lo:g}, {key.hi:g}]")
    return value


@dataclass(frozen=True)
class FaultConfig:
    """The faults switched on (field names are the keys without ``fault.``)."""

    piston_gap: float = 0.0
    valve_stuck_closed: bool = False
    lock_release_fails: bool = False
    compressor_flow_factor: float = 1.0
    pressure_sensor: str = "ok"
    pressure_noise_std: float = 0.0
    seed: int = 0
    cable_break_at: float = 0.0
    uav_hang_up: bool = False

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> FaultConfig:
        """From ``fault.*`` values (missing keys keep their defaults); FaultError on bad ones."""
        kwargs = {}
        for name, value in values.items():
            if name.startswith("fault."):
                kwargs[name[len("fault."):]] = check_fault(name, value)
        return cls(**kwargs)

    def physics(self) -> PhysicsFaults:
        """What the stepper must model."""
        return PhysicsFaults(cable_break_at=self.cable_break_at if self.cable_break_at > 0.0 else math.inf, uav_hang_up=self.uav_hang_up)

    def active(self) -> list[tuple[str, str]]:
        """(name, what a real launcher would show) of every fault switched on."""
        out = []
        default = FaultConfig()
        messages = {
            "piston_gap": f"worn piston seal: {self.piston_gap * 1e3:.2f} mm radial gap, expect lower launch speed",
            "valve_stuck_closed": "receiver valve stuck closed: the cylinder will not pressurise",
            "lock_release_fails": "trolley locks fail to release",
            "compressor_flow_factor": f"compressor at {self.compressor_flow_factor * 100:.0f} % flow",
            "pressure_sensor": f"pressure sensor {self.pressure_sensor}",
            "cable_break_at": f"cable will part at {self.cable_break_at:.2f} m of travel",
            "uav_hang_up": "UAV will hang up on the trolley",
        }
        for f in fields(self):
            if f.name in messages and getattr(self, f.name) != getattr(default, f.name):
                out.append((f"fault.{f.name}", messages[f.name]))
        return out


def charge_timeout(nominal_charge_s: float) -> float:
    """Seconds after which a charge that has not completed is a fault."""
    return CHARGE_TIMEOUT_FACTOR * nominal_charge_s + CHARGE_TIMEOUT_MARGIN


def charge_timeout_fault(faults: FaultConfig, timeout_s: float, gauge: float, elapsed: float) -> tuple[str, str]:
    """(the ``fault.*`` key that caused it, the message) of a charge that timed out
    (``timeout_s`` after arm; the receiver at ``gauge`` Pa gauge after ``elapsed`` s)."""
    if faults.valve_stuck_closed:
        cause = "fault.valve_stuck_closed"
        why = "receiver valve stuck closed (fault.valve_stuck_closed): the cylinder did not pressurise"
    else:
        cause = "fault.compressor_flow_factor"
        why = f"compressor at {faults.compressor_flow_factor * 100:.0f} % flow (fault.compressor_flow_factor)"
    return cause, f"ARMED not reached within {timeout_s:.2f} s of arm ({why}); receiver at {gauge:.0f} Pa gauge after {elapsed:.2f} s"


def clear_fault_refusal(cause: str | None, cfg: FaultConfig, values: dict[str, Any], params, free_air_flow: float) -> str | None:
    """Why FAULT cannot be left yet: the injected fault ``cause`` is still switched on (None: it can).

    A real launcher does not leave FAULT before the valve, lock, cable or hook is repaired; a
    compressor still too slow to charge within the timeout counts as not repaired.
    """
    still = {
        "fault.valve_stuck_closed": cfg.valve_stuck_closed,
        "fault.lock_release_fails": cfg.lock_release_fails,
        "fault.cable_break_at": cfg.cable_break_at > 0.0,
        "fault.uav_hang_up": cfg.uav_hang_up,
    }.get(cause, False)
    if cause == "fault.compressor_flow_factor":
        nominal = charge_for(params, free_air_flow).duration
        flow = free_air_flow * cfg.compressor_flow_factor
        still = flow <= 0.0 or charge_for(params, flow).duration >= charge_timeout(nominal)
    if still:
        return f"the cause is still present ({cause} = {values[cause]!r}); set it back to its default first"
    return None


#: Full scale of the receiver's pressure transducer (absolute), as a multiple of the receiver's
#: rated maximum absolute pressure (ambient + ``receiver.max_pressure_gauge``): a transducer is
#: chosen so the working range ends at about two thirds of its span (common practice), so it
#: reads up to 1.5 times the rated maximum. No reading goes below 0 Pa absolute or above this.
SENSOR_FULL_SCALE_FACTOR = 1.5


def sensor_full_scale(ambient_pressure: float, max_pressure_gauge: float) -> float:
    """Full scale of the pressure transducer, Pa absolute (``SENSOR_FULL_SCALE_FACTOR``)."""
    return SENSOR_FULL_SCALE_FACTOR * (ambient_pressure + max_pressure_gauge)


class PressureSensor:
    """The published pressure: the true one, or what a failing sensor shows.

    One sensor lives as long as the node; ``configure`` changes its mode and keeps the
    last good value, so ``stuck`` repeats what was shown before it stuck. Every reading is
    what a transducer could show: within [0, full scale] Pa absolute (a noise of
    1e7 Pa published negative absolute pressures).
    """

    def __init__(self, mode: str = "ok", noise_std: float = 0.0, seed: int = 0):
        self._last: float | None = None
        self.configure(mode, noise_std, seed)

    def configure(self, mode: str, noise_std: float = 0.0, seed: int = 0) -> None:
        """Switch the mode (``SENSOR_MODES``); the noise restarts from ``seed``."""
        if mode not in SENSOR_MODES:
            raise FaultError(f"fault.pressure_sensor = {mode!r}: must be one of {' | '.join(SENSOR_MODES)}")
        self.mode, self.noise_std = mode, noise_std
        self._rng = random.Random(seed)

    def read(self, true_pressure: float, full_scale: float = math.inf) -> float | None:
        """What the sensor reports for ``true_pressure`` (Pa absolute), clamped to [0, ``full_scale``];
        None = no message (dropout)."""
        if self.mode == "dropout":
            return None
        if self.mode == "stuck":
            if self._last is None:
                self._last = true_pressure
            shown = self._last
        else:
            self._last = true_pressure
            shown = true_pressure + self._rng.gauss(0.0, self.noise_std) if self.mode == "noisy" else true_pressure
        return min(max(shown, 0.0), full_scale)
