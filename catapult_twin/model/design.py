"""Inverse design: the charge pressure that gives a target launch speed (Illinois root finding, then a correction)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .params import CatapultParams
from .roots import illinois, illinois_point

#: Lowest charge pressure tried, Pa gauge: it launches nothing, so it brackets the root.
LOWEST_PRESSURE = 1.0e3
#: Kernel tolerance of the search's first runs (the arm-time prediction's, ``arm.RTOL_PREDICTION``:
#: launch speed within ~5e-7, i.e. the charge within ~1e-6 relative, about half the steps).
SEARCH_RTOL = 1.0e-8
#: Where the search at ``SEARCH_RTOL`` hands over to the correction at the model's tolerance:
#: a bracket this fraction of the rated maximum wide (or ``xtol``, the wider). Measured on 14
#: designs (the paper's two, 12 of the wide set): Illinois down to a 1 Pa bracket took 121
#: runs, to 1e-3 of the maximum 99, to 3e-3 94, to 1e-2 92 (the secant search it replaced:
#: 92), every charge within 0.36 Pa of brentq's root; 3e-3 keeps the correction's start close.
SEARCH_BRACKET = 3.0e-3
#: Most runs of one search (it takes 6-9).
MAX_ITER = 60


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


def launch_speed(params: CatapultParams, compiled: bool | None = None, rtol: float | None = None) -> float:
    """Launch speed, m/s: a run only to separation (0 if the UAV never leaves by t_max).

    ``compiled``: the kernel to use (``simulate``; None = numba's where available); ``rtol``:
    its tolerance up to separation (None: the offline model's, ``adaptive.RTOL``)."""
    from .simulate import simulate

    kw = {} if rtol is None else {"rtol": rtol}
    sep = simulate(params, series=False, until="separation", compiled=compiled, **kw).separation
    return sep.v if sep is not None else 0.0


def design_pressure(params: CatapultParams, target_speed: float, xtol: float = 1.0, compiled: bool | None = None) -> Design:
    """Charge pressure (Pa gauge, to ``xtol`` Pa) whose launch speed is ``target_speed`` (m/s).

    Raises DesignError when the target is not reached at ``receiver.max_pressure_gauge``.
    ``compiled``: the kernel of the runs to separation (``launch_speed``).

    The root of the shortfall F(p) = v_target^2 - v(p)^2, close to linear in the charge above
    the pressure that starts the trolley (the gas's work goes into kinetic energy), in two
    parts. The search: Illinois (``roots.illinois``, the rule the batch design and the
    kernel's events use) on the bracket [``LOWEST_PRESSURE``, rated maximum], its runs at
    ``SEARCH_RTOL`` (half the steps), until the bracket is ``SEARCH_BRACKET`` of the maximum
    wide. The correction: from the chord's root in that bracket, steps along the slope of the
    search's last two runs, each run at the model's own tolerance, until a step is below
    ``xtol`` / 2; its last run gives the launch speed reported. 6-9 runs in all.
    """
    if not target_speed > 0.0:
        raise DesignError(f"target speed {target_speed!r} m/s: must be > 0")
    if not xtol > 0.0:
        raise DesignError(f"xtol {xtol!r} Pa: must be > 0")
    target_sq = target_speed * target_speed
    runs: list[tuple[float, float]] = []  # (gauge, shortfall) of the search's runs, in order

    def shortfall(gauge: float, rtol: float | None) -> tuple[float, float]:
        v = launch_speed(with_pressure(params, gauge), compiled, rtol)
        return target_sq - v * v, v

    def searched(gauge: float) -> float:
        g = shortfall(gauge, SEARCH_RTOL)[0]
        runs.append((gauge, g))
        return g

    top = params.receiver.max_pressure_gauge
    g_top, v_top = shortfall(top, SEARCH_RTOL)
    if g_top > 0.0:
        raise DesignError(
            f"target speed {target_speed:g} m/s is out of reach: the rated maximum "
            f"receiver.max_pressure_gauge = {top:g} Pa gives {v_top:.2f} m/s"
        )
    g_low, _ = shortfall(LOWEST_PRESSURE, SEARCH_RTOL)
    if g_low <= 0.0:  # fast enough with (next to) no charge
        _, v = shortfall(LOWEST_PRESSURE, None)
        return Design(LOWEST_PRESSURE, v, with_pressure(params, LOWEST_PRESSURE))
    runs.extend([(LOWEST_PRESSURE, g_low), (top, g_top)])
    width = max(xtol, SEARCH_BRACKET * top)
    lo, hi, g_lo, g_hi, _ = illinois(searched, LOWEST_PRESSURE, top, g_low, g_top, width, MAX_ITER)
    if hi - lo > width:
        raise DesignError(f"no charge pressure for {target_speed:g} m/s found in {MAX_ITER} runs (bracket {lo:.1f}-{hi:.1f} Pa)")
    (xa, ga), (xb, gb) = runs[-2], runs[-1]
    slope = (gb - ga) / (xb - xa) if xb != xa else math.nan  # d(shortfall)/d(gauge) < 0
    if not slope < 0.0:
        slope = (g_hi - g_lo) / (hi - lo)
    x = illinois_point(lo, hi, g_lo, g_hi)
    for _ in range(MAX_ITER):  # the correction, at the model's tolerance
        gx, v = shortfall(x, None)
        step = gx / slope if slope < 0.0 else 0.0
        if abs(step) < 0.5 * xtol:
            return Design(x, v, with_pressure(params, x))
        x = min(max(x - step, LOWEST_PRESSURE), top)
    raise DesignError(f"no charge pressure for {target_speed:g} m/s found: the correction did not settle at {x:.1f} Pa")
