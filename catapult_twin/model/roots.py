"""Illinois root finding (modified regula falsi), written once for every root the model looks for.

The residual is normalised: positive at the bracket's low end, at or below zero at its high
end; the root is where it first turns <= 0. Each iterate is the regula falsi point of the
bracket (its midpoint if rounding puts that outside); the end that stays on the same side
twice running has its residual halved (Dahlquist & Bjorck, Numerical Methods, 1974, 6.2.3:
the Illinois rule), which keeps the convergence superlinear (order ~1.44) where plain
regula falsi would creep from one side.

Two forms of the same rule:

- ``illinois_point`` / ``illinois_update``: one iterate and the bracket it leaves, for a
  caller that evaluates the residual itself. Written with ``xp.where``, so they run on
  floats, elementwise on numpy arrays (``vectorised()``; ``batch_design``: one batch run per
  iterate) and compiled by numba (``adaptive.crossing``, inside the kernel, where a residual cannot be
  passed as a function without losing numba's disk cache);
- ``illinois``: the loop over a residual function (the stepper's events, ``design``).
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from . import backend

_settings = backend.preset(globals(), jit=backend.identity, xp=backend.SCALAR)
jit, xp = _settings["jit"], _settings["xp"]


@jit
def illinois_point(lo, hi, g_lo, g_hi):
    """The next iterate in (lo, hi): where the chord through the bracket's ends crosses zero."""
    x = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
    return xp.where((lo < x) & (x < hi), x, 0.5 * (lo + hi))


@jit
def illinois_update(lo, hi, g_lo, g_hi, side, x, g, past):
    """The bracket ``(lo, hi, g_lo, g_hi, side)`` after the iterate ``x`` with residual ``g``.

    ``past``: the root lies at or below ``x`` (normally ``g <= 0``); ``side`` is the end the
    last iterate replaced (-1 high, 1 low, 0 none yet); the end kept twice running is halved.
    """
    new_g_lo = xp.where(past, xp.where(side == -1, 0.5 * g_lo, g_lo), g)
    new_g_hi = xp.where(past, g, xp.where(side == 1, 0.5 * g_hi, g_hi))
    return xp.where(past, lo, x), xp.where(past, x, hi), new_g_lo, new_g_hi, xp.where(past, -1, 1)


def illinois(
    residual: Callable[[float], float], lo: float, hi: float, g_lo: float, g_hi: float, xtol: float, max_iter: int,
) -> tuple[float, float, float, float, int]:
    """Shrink the bracket [lo, hi] (``g_lo > 0 >= g_hi``, the residual there) to ``xtol``:
    ``(lo, hi, g_lo, g_hi, evaluations)``. The first root is at ``hi`` to within ``xtol``
    (after ``max_iter`` residuals the bracket may be wider: the caller checks ``hi - lo``)."""
    side = 0
    n = 0
    while n < max_iter and hi - lo > xtol:
        x = illinois_point(lo, hi, g_lo, g_hi)
        g = residual(x)
        n += 1
        lo, hi, g_lo, g_hi, side = illinois_update(lo, hi, g_lo, g_hi, side, x, g, g <= 0.0)
    return lo, hi, g_lo, g_hi, n


def vectorised():
    """This module over numpy arrays (elementwise): ``vectorised().illinois_point(lo, hi, g_lo, g_hi)``."""
    return backend.variant(sys.modules[__name__], __name__ + "_array", xp=backend.ARRAY)


__all__ = ["illinois", "illinois_point", "illinois_update", "vectorised"]
