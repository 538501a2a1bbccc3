"""Parameters of the catapult as frozen dataclasses, in SI units.

Each field carries its unit, allowed range and meaning in ``metadata``; the YAML loader
(``config.py``) and the ROS node build their validation and parameter descriptors from
these, so the dotted names (``uav.mass``, ...) are defined exactly once, here.

Derived values (piston area, propeller diameter, ...) are properties, never stored
fields, so they cannot go stale when a field is replaced.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .constants import (
    GRAVITY,
    POWER_COEFFICIENT,
    REFERENCE_UAV_MASS,
    REFERENCE_WING_AREA,
    THRUST_COEFFICIENT_STATIC,
    ZERO_THRUST_ADVANCE_RATIO,
)


def spec(
    default,
    unit: str,
    doc: str,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    choices: tuple[str, ...] | None = None,
):
    """A dataclass field with its unit, range and description (used by config and node)."""
    return field(
        default=default,
        metadata={
            "unit": unit,
            "doc": doc,
            "lo": lo,
            "hi": hi,
            "lo_open": lo_open,
            "hi_open": hi_open,
            "choices": choices,
        },
    )


@dataclass(frozen=True)
class UavParams:
    """The UAV riding the trolley (paper §3.1.2, docs/model.md §6-§8)."""

    mass: float = spec(50.0, "kg", "UAV take-off mass M", 0.0, 10000.0, lo_open=True)
    wing_area: float = spec(
        0.0, "m^2", "wing area S; 0 = scale the paper's 3.8 m^2 at 50 kg with mass", 0.0, 1000.0
    )
    lift_coefficient: float = spec(0.865, "-", "take-off lift coefficient Cy", 0.0, 5.0)
    lift_to_drag: float = spec(3.0, "-", "take-off lift-to-drag ratio K = Cy/Cx", 0.0, 100.0, lo_open=True)
    static_thrust_ratio: float = spec(
        0.2, "-", "static thrust over weight k_T; 0 turns thrust off", 0.0, 3.0
    )
    propeller_rpm: float = spec(6000.0, "rpm", "propeller speed n", 0.0, 100000.0, lo_open=True)
    propeller_diameter: float = spec(
        0.0, "m", "propeller diameter D; 0 = from paper eq. 18", 0.0, 10.0
    )
    # The drag polar of the climb-out (docs/model.md §15): the paper gives none; the defaults
    # and their sources are there (Raymer's estimates for an assumed aspect ratio 8 wing).
    # The launch keeps lift_coefficient and lift_to_drag.
    cd0: float = spec(0.033, "-", "zero-lift drag coefficient C_D0 of the fly-out's polar C_D = C_D0 + k C_L^2", 0.0, 1.0, lo_open=True)
    induced_drag: float = spec(0.049, "-", "induced-drag factor k = 1 / (pi e A) of the fly-out's polar", 0.0, 1.0)
    max_lift_coefficient: float = spec(
        1.3, "-", "maximum lift coefficient C_L,max of the fly-out (>= lift_coefficient); the stall limit", 0.0, 5.0, lo_open=True
    )


@dataclass(frozen=True)
class TrolleyParams:
    """The trolley on the guides (paper §3.2)."""

    mass: float = spec(10.0, "kg", "trolley + cable mass m", 0.0, 10000.0, lo_open=True)
    start_distance: float = spec(
        4.5, "m", "start distance L0 behind the pulley's vertical tangent", 0.0, 100.0, lo_open=True
    )
    attach_height: float = spec(
        0.3, "m", "cable attachment height H over the pulley axis (> pulley radius)", 0.0, 20.0, lo_open=True
    )
    roller_friction: float = spec(0.03, "-", "rolling friction coefficient k_f of the rollers", 0.0, 1.0)


@dataclass(frozen=True)
class PulleyParams:
    """The fixed pulley at the front of the launcher."""

    diameter: float = spec(0.15, "m", "pulley diameter d", 0.0, 10.0, lo_open=True)
    bearing_friction: float = spec(0.002, "-", "pulley bearing friction coefficient k_fp", 0.0, 1.0)


@dataclass(frozen=True)
class CylinderParams:
    """The pneumatic cylinder and its piston (paper §3.1.3, docs/model.md §4-5)."""

    bore: float = spec(0.075, "m", "cylinder bore d_p", 0.0, 2.0, lo_open=True)
    dead_length: float = spec(0.05, "m", "dead length l0 (channel + cylinder ahead of piston)", 0.0, 100.0)
    stroke: float = spec(4.4, "m", "usable piston stroke", 0.0, 100.0, lo_open=True)
    piston_gap: float = spec(0.0, "m", "radial piston gap delta (0 = no leak)", 0.0, 0.01)
    piston_mass: float = spec(0.0, "kg", "piston + rod mass (0 as in the paper)", 0.0, 1000.0)
    piston_length: float = spec(0.05, "m", "piston side length l_f (gap friction length)", 0.0, 10.0, lo_open=True)
    labyrinth_grooves: int = spec(0, "-", "number of labyrinth grooves n_lab on the piston", 0, 1000)
    groove_width: float = spec(0.002, "m", "labyrinth groove width s", 0.0, 1.0, lo_open=True)


@dataclass(frozen=True)
class ReceiverParams:
    """The air receiver (tank)."""

    volume: float = spec(0.040, "m^3", "receiver volume V_r", 0.0, 100.0, lo_open=True)
    charge_pressure_gauge: float = spec(
        0.9e6, "Pa", "charge pressure above ambient (<= max_pressure_gauge)", 0.0, 1.0e8, lo_open=True
    )
    max_pressure_gauge: float = spec(3.0e6, "Pa", "rated maximum gauge pressure", 0.0, 1.0e8, lo_open=True)


@dataclass(frozen=True)
class LauncherParams:
    """The launcher's installation."""

    elevation_deg: float = spec(0.0, "deg", "elevation angle phi of the guides", 0.0, 60.0)
    # The default is ArduPilot SITL's default home heading at CMAC (see SiteParams).
    azimuth_deg: float = spec(
        353.0, "deg", "azimuth psi of the guides: true heading of the launch, clockwise from north", 0.0, 360.0, hi_open=True
    )


@dataclass(frozen=True)
class EnvironmentParams:
    """Ambient conditions (docs/model.md §2)."""

    ambient_pressure: float = spec(101325.0, "Pa", "ambient pressure p0", 1.0e4, 2.0e5)
    air_density: float = spec(1.225, "kg/m^3", "ambient air density rho", 0.0, 5.0, lo_open=True)
    temperature: float = spec(293.15, "K", "initial gas temperature T0", 150.0, 400.0)


@dataclass(frozen=True)
class SolverParams:
    """Numerics (docs/model.md §8, §12)."""

    dt: float = spec(0.001, "s", "fixed integration step", 1.0e-6, 0.02)
    # 30 s, not 5 s: the 50 kg default needs ~6.7 s after separation to settle (docs/model.md §9).
    t_max: float = spec(30.0, "s", "longest simulated time after release", 0.0, 600.0, lo_open=True)
    method: str = spec("rk4", "-", "integrator: rk4 | heun (the paper's improved Euler)", choices=("rk4", "heun"))
    separation: str = spec(
        "contact", "-", "separation: contact (UAV contact force <= 0) | paper (a <= 0)", choices=("contact", "paper")
    )
    geometry: str = spec(
        "exact", "-", "cable geometry: exact | paper (the paper's eq. 3 approximation)", choices=("exact", "paper")
    )


#: The default site: ArduPilot SITL's default home, Canberra Model Aircraft Club (CMAC),
#: -35.363261 deg, 149.165230 deg, 584 m, heading 353 deg (ArduPilot Tools/autotest/locations.txt),
#: a place ground-station teams know from SITL.
DEFAULT_SITE = (-35.363261, 149.165230, 584.0)


@dataclass(frozen=True)
class SiteParams:
    """Where the launcher stands on the Earth (WGS-84); the guides' start is the site point.

    Used only by the vehicle's position for ground stations (catapult_twin/twin/site.py), never
    by the launch physics.
    """

    latitude_deg: float = spec(DEFAULT_SITE[0], "deg", "site latitude (WGS-84, north positive)", -90.0, 90.0)
    longitude_deg: float = spec(DEFAULT_SITE[1], "deg", "site longitude (WGS-84, east positive)", -180.0, 180.0)
    altitude_m: float = spec(
        DEFAULT_SITE[2], "m", "site altitude above mean sea level (the guides' start, the home position)", -500.0, 9000.0
    )


@dataclass(frozen=True)
class FlyoutParams:
    """The UAV's climb-out after separation (docs/model.md §15)."""

    duration: float = spec(0.0, "s", "how long the UAV flies after separation; 0 = off (no fly-out)", 0.0, 3600.0)
    climb_angle_deg: float = spec(
        2.0, "deg", "commanded flight-path angle gamma_c of the climb law (must be holdable with the UAV's thrust)", -20.0, 30.0
    )
    # >= 0.05 s: faster than an autopilot's flight-path loop, and RK4 stays stable on the climb
    # law's rate 1/tau at every allowed step (dt / tau <= 0.02 / 0.05, far inside 2.78).
    response_time: float = spec(1.0, "s", "time constant tau of the climb law d(gamma)/dt = (gamma_c - gamma) / tau", 0.05, 60.0)
    check_time: float = spec(
        5.0, "s", "time after separation of the reported height, climb rate and speed (NaN if the fly-out is shorter)", 0.0, 600.0, lo_open=True
    )
    release_height: float = spec(
        1.5, "m", "height of the UAV above the ground at release (trolley at s = 0); the fly-out ends on the ground", 0.0, 100.0
    )


@dataclass(frozen=True)
class CatapultParams:
    """The whole configuration; derived quantities are properties."""

    uav: UavParams = field(default_factory=UavParams)
    trolley: TrolleyParams = field(default_factory=TrolleyParams)
    pulley: PulleyParams = field(default_factory=PulleyParams)
    cylinder: CylinderParams = field(default_factory=CylinderParams)
    receiver: ReceiverParams = field(default_factory=ReceiverParams)
    launcher: LauncherParams = field(default_factory=LauncherParams)
    environment: EnvironmentParams = field(default_factory=EnvironmentParams)
    solver: SolverParams = field(default_factory=SolverParams)
    flyout: FlyoutParams = field(default_factory=FlyoutParams)
    site: SiteParams = field(default_factory=SiteParams)

    # --- derived (docs/model.md §4, §6) -------------------------------------------------------
    @property
    def pulley_radius(self) -> float:
        """r = d/2, m."""
        return 0.5 * self.pulley.diameter

    @property
    def piston_area(self) -> float:
        """f_p = pi d_p^2 / 4, m^2."""
        return 0.25 * math.pi * self.cylinder.bore**2

    @property
    def gap_area(self) -> float:
        """Annular leak area A_g = pi d_p delta, m^2 (docs/model.md eq. 5.1; the paper's eq. 30 misprints f_p)."""
        return math.pi * self.cylinder.bore * self.cylinder.piston_gap

    @property
    def elevation(self) -> float:
        """phi, rad."""
        return math.radians(self.launcher.elevation_deg)

    @property
    def azimuth(self) -> float:
        """psi, rad (true heading of the guides, clockwise from north)."""
        return math.radians(self.launcher.azimuth_deg)

    @property
    def charge_pressure(self) -> float:
        """Absolute charge pressure p(0), Pa."""
        return self.receiver.charge_pressure_gauge + self.environment.ambient_pressure

    @property
    def wing_area(self) -> float:
        """S, m^2: as given, or 3.8 m^2 * M / 50 kg (docs/model.md §2)."""
        if self.uav.wing_area > 0.0:
            return self.uav.wing_area
        return REFERENCE_WING_AREA * self.uav.mass / REFERENCE_UAV_MASS

    @property
    def drag_coefficient(self) -> float:
        """Cx = Cy / K, -."""
        return self.uav.lift_coefficient / self.uav.lift_to_drag

    @property
    def static_thrust(self) -> float:
        """T0 = k_T M g, N (docs/model.md eq. 6.2)."""
        return self.uav.static_thrust_ratio * self.uav.mass * GRAVITY

    @property
    def propeller_rev_per_s(self) -> float:
        """f = n / 60, 1/s."""
        return self.uav.propeller_rpm / 60.0

    @property
    def propeller_diameter(self) -> float:
        """D, m: as given, or paper eq. 18 D = (k_T M g / (C_T0 rho f^2))^(1/4)."""
        if self.uav.propeller_diameter > 0.0:
            return self.uav.propeller_diameter
        # With thrust off (k_T = 0) eq. 18 gives D = 0: no propeller, no engine power.
        return (self.static_thrust / (THRUST_COEFFICIENT_STATIC * self.environment.air_density * self.propeller_rev_per_s**2)) ** 0.25

    @property
    def zero_thrust_speed(self) -> float:
        """Speed of zero thrust J0 f D, m/s (docs/model.md eq. 6.4, paper eq. 21)."""
        return ZERO_THRUST_ADVANCE_RATIO * self.propeller_rev_per_s * self.propeller_diameter

    @property
    def lift_off_speed(self) -> float:
        """Speed at which the lift equals the weight's normal component, m/s (docs/model.md eq. 10.4):
        sqrt(2 M g cos phi / (rho S Cy)); inf when Cy = 0 (the UAV never lifts)."""
        lift = self.environment.air_density * self.wing_area * self.uav.lift_coefficient
        if lift <= 0.0:
            return math.inf
        return math.sqrt(2.0 * self.uav.mass * GRAVITY * math.cos(self.elevation) / lift)

    @property
    def engine_power(self) -> float:
        """N = T0 (C_n / C_T0) f D, W (paper eq. 19, docs/model.md eq. 6.5)."""
        return self.static_thrust * (POWER_COEFFICIENT / THRUST_COEFFICIENT_STATIC) * self.propeller_rev_per_s * self.propeller_diameter
