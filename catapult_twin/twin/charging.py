"""Charging the receiver with the compressor (ROS-free): how long it takes, the pressure meanwhile.

The compressor delivers ``free_air_flow`` m^3/s of *free air* (at ambient pressure p0 and
the initial temperature T0, the way compressors are rated; the paper's launcher uses
150 L/min). **Assumed:** the charge is slow (tens of seconds), so the heat of compression
leaves through the receiver wall and the aftercooler and the gas stays at T0 (isothermal).
Then the air mass grows at ``p0 Q / (R T0)`` and, with ``p V = m R T0``,

    dp/dt = p0 Q / V ,   V = V_r + l0 f_p   (receiver + dead volume ahead of the piston)

so the pressure rises linearly and the charge from p_start to p_charge takes
``(p_charge - p_start) V / (p0 Q)`` seconds: 111 s for the paper's 50 kg case at 0.70 MPa gauge.

An *instant* charge (node parameter ``charge.instant``, for tests and scenario runs) is at the
target pressure from its start: duration 0, whatever the flow.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..model import CatapultParams

#: The paper's compressor: 150 L/min of free air, m^3/s.
PAPER_FREE_AIR_FLOW = 150.0e-3 / 60.0


@dataclass(frozen=True)
class Charge:
    """One charge of the receiver, started at node-clock time 0 of its own."""

    start_pressure: float  #: absolute pressure when charging starts, Pa
    target_pressure: float  #: absolute charge pressure, Pa
    gas_volume: float  #: receiver + dead volume, m^3
    free_air_flow: float  #: compressor delivery of free air, m^3/s
    ambient_pressure: float  #: p0 the flow is rated at, Pa
    instant: bool = False  #: at the target from the start (``charge.instant``): duration 0

    @property
    def rate(self) -> float:
        """dp/dt while charging, Pa/s."""
        return self.ambient_pressure * self.free_air_flow / self.gas_volume

    @property
    def duration(self) -> float:
        """Time to reach the target, s (0 if already there or instant)."""
        if self.instant:
            return 0.0
        return max(0.0, self.target_pressure - self.start_pressure) / self.rate

    def pressure(self, elapsed: float) -> float:
        """Absolute pressure ``elapsed`` seconds after the start, Pa (held at the target once reached)."""
        if self.instant:
            return self.target_pressure
        if elapsed <= 0.0:
            return self.start_pressure
        return min(self.target_pressure, self.start_pressure + self.rate * elapsed)

    def done(self, elapsed: float) -> bool:
        """True once the target pressure is reached."""
        return elapsed >= self.duration


def charge_for(params: CatapultParams, free_air_flow: float, start_pressure: float | None = None, instant: bool = False) -> Charge:
    """The charge to ``params``' charge pressure from ``start_pressure`` (default: vented, ambient);
    ``instant``: at the target at once (``charge.instant``)."""
    p0 = params.environment.ambient_pressure
    volume = params.receiver.volume + params.cylinder.dead_length * params.piston_area
    return Charge(
        start_pressure=p0 if start_pressure is None else start_pressure,
        target_pressure=params.charge_pressure,
        gas_volume=volume,
        free_air_flow=free_air_flow,
        ambient_pressure=p0,
        instant=instant,
    )
