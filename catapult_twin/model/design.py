"""Inverse design: the charge pressure that gives a target launch speed (root finding)."""

from __future__ import annotations

from dataclasses import dataclass, replace

from scipy.optimize import brentq

from .params import CatapultParams

#: Lowest charge pressure tried, Pa gauge: it launches nothing, so it brackets the root.
LOWEST_PRESSURE = 1.0e3


class DesignError(ValueError):
    """The target cannot be reached within the allowed pressure range."""


@dataclass(frozen=True)
class Design:
    """Result of the inverse design."""

    charge_pressure_gauge: float  #: Pa
    launch_speed: float  #: m/s, at that pressure
    params: CatapultParams  #: the input with the pressure applied


def with_pressure(params: CatapultParams, gauge: float) -> CatapultParams:
    """``params`` with ``receiver.charge_pressure_gauge = gauge`` (Pa)."""
    return replace(params, receiver=replace(params.receiver, charge_pressure_gauge=float(gauge)))


def launch_speed(params: CatapultParams, compiled: bool | None = None) -> float:
    """Launch speed, m/s: a run only to separation (0 if the UAV never leaves by t_max).

    ``compiled``: the kernel to use (``simulate``; None = numba's where available)."""
    from .simulate import simulate

    sep = simulate(params, series=False, until="separation", compiled=compiled).separation
    return sep.v if sep is not None else 0.0


def design_pressure(params: CatapultParams, target_speed: float, xtol: float = 1.0, compiled: bool | None = None) -> Design:
    """Charge pressure (Pa gauge, to ``xtol`` Pa) whose launch speed is ``target_speed`` (m/s).

    Raises DesignError when the target is not reached at ``receiver.max_pressure_gauge``.
    ``compiled``: the kernel of the runs to separation (``launch_speed``).
    """
    if not target_speed > 0.0:
        raise DesignError(f"target speed {target_speed!r} m/s: must be > 0")
    top = params.receiver.max_pressure_gauge
    v_top = launch_speed(with_pressure(params, top), compiled)
    if v_top < target_speed:
        raise DesignError(
            f"target speed {target_speed:g} m/s is out of reach: the rated maximum "
            f"receiver.max_pressure_gauge = {top:g} Pa gives {v_top:.2f} m/s"
        )
    f = lambda g: launch_speed(with_pressure(params, g), compiled) - target_speed  # noqa: E731
    gauge = brentq(f, LOWEST_PRESSURE, top, xtol=xtol)
    designed = with_pressure(params, gauge)
    return Design(gauge, launch_speed(designed, compiled), designed)
