"""Inverse design: the charge pressure that gives a target launch speed (root finding)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .params import CatapultParams

#: Lowest charge pressure tried, Pa gauge: it launches nothing, so it brackets the root.
LOWEST_PRESSURE = 1.0e3
#: Kernel tolerance of the search's first runs (the arm-time prediction's, ``arm.RTOL_PREDICTION``:
#: launch speed within ~5e-7, i.e. the charge within ~1e-6 relative, about half the steps).
SEARCH_RTOL = 1.0e-8
#: Most runs of one search (it takes 4-7).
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

    The root of the excess F(p) = v(p)^2 - v_target^2, which is close to linear in the charge
    above the pressure that starts the trolley (the gas's work goes into kinetic energy):
    secant steps through the last two runs, kept inside the bracket [``LOWEST_PRESSURE``,
    rated maximum] (a step that leaves it: regula falsi on the bracket). The first iterate is
    the line through the bracket's ends; it converges in 3-4 runs where ``brentq`` on
    v - v_target took ~12. Those runs are made at ``SEARCH_RTOL`` (half the steps); once the
    next step would be below ``xtol`` / 2, one run at the model's own tolerance corrects the
    root (a secant step, repeated while the correction is not below ``xtol`` / 2: it is
    0.01-0.3 Pa) and gives the launch speed reported.
    """
    if not target_speed > 0.0:
        raise DesignError(f"target speed {target_speed!r} m/s: must be > 0")
    if not xtol > 0.0:
        raise DesignError(f"xtol {xtol!r} Pa: must be > 0")
    target_sq = target_speed * target_speed

    def excess(gauge: float, rtol: float | None) -> tuple[float, float]:
        v = launch_speed(with_pressure(params, gauge), compiled, rtol)
        return v * v - target_sq, v

    top = params.receiver.max_pressure_gauge
    f_top, v_top = excess(top, SEARCH_RTOL)
    if f_top < 0.0:
        raise DesignError(
            f"target speed {target_speed:g} m/s is out of reach: the rated maximum "
            f"receiver.max_pressure_gauge = {top:g} Pa gives {v_top:.2f} m/s"
        )
    f_low, _ = excess(LOWEST_PRESSURE, SEARCH_RTOL)
    if f_low >= 0.0:  # fast enough with (next to) no charge
        _, v = excess(LOWEST_PRESSURE, None)
        return Design(LOWEST_PRESSURE, v, with_pressure(params, LOWEST_PRESSURE))
    lo, f_lo, hi, f_hi = LOWEST_PRESSURE, f_low, top, f_top
    (xa, fa), (xb, fb) = (lo, f_lo), (hi, f_hi)  # the last two runs, newest last
    for _ in range(MAX_ITER):  # the search, at SEARCH_RTOL
        x = xb - fb * (xb - xa) / (fb - fa) if fb != fa else math.nan
        if not lo < x < hi:
            x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
            if not lo < x < hi:
                x = 0.5 * (lo + hi)
        fx, _ = excess(x, SEARCH_RTOL)
        if fx < 0.0:
            lo, f_lo = x, fx
        else:
            hi, f_hi = x, fx
        (xa, fa), (xb, fb) = (xb, fb), (x, fx)
        if fx == 0.0 or (fb != fa and abs(fx * (xb - xa) / (fb - fa)) < 0.5 * xtol) or hi - lo < 0.5 * xtol:
            break
    else:
        raise DesignError(f"no charge pressure for {target_speed:g} m/s found in {MAX_ITER} runs (bracket {lo:.1f}-{hi:.1f} Pa)")
    slope = (fb - fa) / (xb - xa) if xb != xa else (f_hi - f_lo) / (hi - lo)
    for _ in range(MAX_ITER):  # the correction, at the model's tolerance
        fx, v = excess(x, None)
        step = fx / slope if slope > 0.0 else 0.0
        if abs(step) < 0.5 * xtol:
            return Design(x, v, with_pressure(params, x))
        x = min(max(x - step, LOWEST_PRESSURE), top)
    raise DesignError(f"no charge pressure for {target_speed:g} m/s found: the correction did not settle at {x:.1f} Pa")
