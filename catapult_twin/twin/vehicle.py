"""The aircraft on the catapult as a ground station sees it: on the trolley, climbing out, loitering.

``Vehicle`` is told what the core knows (the parameters at arm, each physics sample while
the UAV rides the trolley, the separation, a reset) and gives a ``VehicleState`` at any
node-clock time. Its phases:

- ``on_trolley``: at the travel ``s`` along the guides (``site.guides_to_enu``), velocity
  along them, pitch = the guides' elevation, yaw = their azimuth, roll 0; on the ground.
- ``climb_out`` (``flyout.duration`` > 0): ``model.flyout.FlyoutStepper`` stepped at the
  core's physics ``dt`` from the separation for ``flyout.duration`` s; the flight is in the
  vertical plane of the azimuth (``site.flight_to_enu``), pitch = the flight-path angle
  (a point mass has no angle of attack), in the air.
- ``loiter``: after the climb-out the UAV holds its altitude and speed and circles clockwise
  (ArduPlane's default loiter direction) with the bank ``LOITER_BANK_DEG``: radius
  R = v^2 / (g tan bank) (e.g. 70.6 m at 20 m/s; ArduPlane's default WP_LOITER_RAD is 60 m),
  on the circle tangent to the climb-out track at its end, so position, velocity and heading
  are continuous (only the roll steps to the bank). Its centre is R to the right of the
  climb-out's end, within ``x_end + R`` of the site. Until ``reset``.
- ``on_ground``: the climb-out reached the ground (``FlightState.on_ground``: h =
  -``flyout.release_height``, a launch too slow that sank or stalled): the UAV rests there,
  speed 0, not in the air, until ``reset``. An outcome, not an error.
- ``released`` (``flyout.duration`` = 0, the fly-out off): the twin does not model the flight.
  The UAV stays at the separation point, reported with the launch speed along the guides
  (airspeed = groundspeed / cos(elevation) = the launch speed, climb = speed * sin(elevation)),
  in the air, as the VFR_HUD of earlier versions did; a ground station sees it a few metres
  from home, not moving, at the launch speed.

``reset`` puts it back on the trolley at the guides' start. Every method is cheap except
the stepping (one RK4 fly-out step per physics step, done when the state is asked for).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from ..model import CatapultParams, Sample, Separation
from ..model.constants import GRAVITY
from ..plugin_api.events import VehicleState
from .site import Site, enu_to_geodetic, flight_to_enu, guides_to_enu

#: Bank angle of the loiter, deg: the usual coordinated-turn bank of a small fixed-wing
#: autopilot's loiter (ArduPlane's WP_LOITER_RAD 60 m at 18-20 m/s corresponds to 29-34 deg).
LOITER_BANK_DEG = 30.0
#: Smallest loiter radius, m: a UAV that left the climb-out nearly at rest still draws a circle.
LOITER_MIN_RADIUS_M = 10.0
#: Phases (``VehicleState.phase``).
ON_TROLLEY, RELEASED, CLIMB_OUT, LOITER, ON_GROUND = "on_trolley", "released", "climb_out", "loiter", "on_ground"
TWO_PI = 2.0 * math.pi


def flyout_duration(params: CatapultParams) -> float:
    """``flyout.duration``, s (0 = off)."""
    return float(params.flyout.duration)


def default_stepper(params: CatapultParams, separation: Separation, dt: float) -> Any:
    """The model's fly-out stepper (imported here: the vehicle needs it only once a UAV flies)."""
    from ..model.flyout import FlyoutStepper

    return FlyoutStepper(params, separation, dt)


class Vehicle:
    """The aircraft's state from what the core tells it (module docstring).

    ``dt`` is the core's physics step, s; ``stepper`` builds the fly-out stepper
    (``FlyoutStepper(params, separation, dt)`` with ``.step()`` returning a state with
    ``x``, ``h``, ``v``, ``gamma``, ``on_ground``: ``model.flyout.FlightState``; tests pass their own).
    """

    def __init__(self, params: CatapultParams, dt: float, stepper: Callable[[CatapultParams, Separation, float], Any] = default_stepper):
        self.dt = dt
        self._make_stepper = stepper
        self.set_params(params)
        self.reset()

    # --- what the core tells it -------------------------------------------------------------
    def set_params(self, params: CatapultParams) -> None:
        """The parameters of the coming launch (at arm): site, guides, UAV, fly-out."""
        self.params = params
        self.site = Site.from_params(params)
        self._phi = params.elevation
        self._psi = params.azimuth
        self._duration = flyout_duration(params)

    def reset(self) -> None:
        """A UAV on the trolley at the guides' start, at rest (also after a flight)."""
        self.phase = ON_TROLLEY
        self._s = 0.0
        self._v = 0.0
        self._separation: Separation | None = None
        self._separation_ns = 0
        self._stepper: Any = None
        self._flight: Any = None
        self._steps = 0
        self._loiter: tuple[float, float, float, float, float, float, int] | None = None
        self._still: tuple[tuple, VehicleState] | None = None  # the last state while not moving

    def on_sample(self, sample: Sample) -> None:
        """A physics sample: while the UAV rides the trolley, its travel and speed."""
        if self.phase == ON_TROLLEY and sample.attached:
            self._s = float(sample.d.s)
            self._v = float(sample.d.v)

    def on_separation(self, separation: Separation, stamp_ns: int) -> None:
        """The UAV left the trolley at node-clock ``stamp_ns``: the climb-out begins (or, with the
        fly-out off, the UAV stays at the separation point)."""
        if self.phase != ON_TROLLEY:
            return
        self._separation, self._separation_ns = separation, stamp_ns
        self._s, self._v = separation.s, separation.v
        if self._duration > 0.0:
            self._stepper = self._make_stepper(self.params, separation, self.dt)
            self._flight = self._stepper.state
            self.phase = CLIMB_OUT
        else:
            self.phase = RELEASED

    # --- what it gives ------------------------------------------------------------------------
    def advance(self, stamp_ns: int) -> None:
        """Step the climb-out to ``stamp_ns`` (whole physics steps since the separation), and start
        the loiter once ``flyout.duration`` has passed."""
        if self.phase != CLIMB_OUT:
            return
        elapsed = (stamp_ns - self._separation_ns) * 1e-9
        last = round(self._duration / self.dt)  # the climb-out's number of steps
        due = min(last, math.floor(elapsed / self.dt + 1e-9))
        while self._steps < due:
            self._flight = self._stepper.step()
            self._steps += 1
            if self._flight.on_ground:
                self.phase = ON_GROUND  # the flight ended on the ground: no loiter
                return
        if self._steps >= last:
            self._start_loiter(self._separation_ns + round(self._duration * 1e9))

    def _start_loiter(self, start_ns: int) -> None:
        f = self._flight
        e, n, u = flight_to_enu((0.0, 0.0, 0.0), float(f.x), float(f.h), self._psi)
        speed = max(0.0, float(f.v))
        radius = max(LOITER_MIN_RADIUS_M, speed * speed / (GRAVITY * math.tan(math.radians(LOITER_BANK_DEG))))
        # clockwise: the centre lies R to the right of the track (heading + 90 deg)
        ce, cn = e + radius * math.cos(self._psi), n - radius * math.sin(self._psi)
        self._loiter = (ce, cn, u, radius, speed, self._psi, start_ns)
        self.phase = LOITER

    def state(self, stamp_ns: int, ready_to_arm: bool = False) -> VehicleState:
        """The aircraft at node-clock ``stamp_ns`` (steps the climb-out up to it first); the
        same object again while it is at rest and nothing changed."""
        self.advance(stamp_ns)
        phase = self.phase
        # At rest (on the trolley before release, released, on the ground) the state does not
        # change between calls: the core asks at the telemetry rate, so keep the geodesy's ~10 us.
        still = phase in (ON_TROLLEY, RELEASED, ON_GROUND) and (phase != ON_TROLLEY or self._v == 0.0)
        key = (phase, self._s, self._v, ready_to_arm, self.site, self._steps)
        if still and self._still is not None and self._still[0] == key:
            return self._still[1]
        state = self._compute(stamp_ns, phase, ready_to_arm)
        self._still = (key, state) if still else None
        return state

    def _compute(self, stamp_ns: int, phase: str, ready_to_arm: bool) -> VehicleState:
        roll = 0.0
        if phase in (CLIMB_OUT, ON_GROUND):
            f = self._flight
            e, n, u = flight_to_enu((0.0, 0.0, 0.0), float(f.x), float(f.h), self._psi)
            speed, gamma, yaw = float(f.v), float(f.gamma), self._psi
        elif phase == LOITER:
            ce, cn, u, radius, speed, psi0, start_ns = self._loiter
            yaw = (psi0 + speed / radius * max(0.0, (stamp_ns - start_ns) * 1e-9)) % TWO_PI
            e, n = ce - radius * math.cos(yaw), cn + radius * math.sin(yaw)
            gamma, roll = 0.0, math.radians(LOITER_BANK_DEG)
        else:  # on the trolley, or released with the fly-out off: along the guides
            e, n, u = guides_to_enu(self._s, self._phi, self._psi)
            speed, gamma, yaw = self._v, self._phi, self._psi
        horizontal = speed * math.cos(gamma)
        vn, ve, vd = horizontal * math.cos(yaw), horizontal * math.sin(yaw), -speed * math.sin(gamma)
        lat, lon, alt = enu_to_geodetic(self.site, e, n, u)
        return VehicleState(
            lat_deg=lat,
            lon_deg=lon,
            alt_msl_m=alt,
            rel_alt_m=alt - self.site.altitude_m,
            vn=vn,
            ve=ve,
            vd=vd,
            roll=roll,
            pitch=gamma,
            yaw=yaw % TWO_PI,
            airspeed=abs(speed),
            groundspeed=abs(horizontal),
            climb_rate=-vd,
            heading_deg=math.degrees(yaw % TWO_PI) % 360.0,
            in_air=phase not in (ON_TROLLEY, ON_GROUND),
            phase=phase,
            home_lat_deg=self.site.latitude_deg,
            home_lon_deg=self.site.longitude_deg,
            home_alt_msl_m=self.site.altitude_m,
            ready_to_arm=ready_to_arm,
            east_m=e,
            north_m=n,
            up_m=u,
        )

    @property
    def flight(self) -> Any:
        """The fly-out's last state (None before the separation or with the fly-out off)."""
        return self._flight
