"""Generic fixed-step integrators over state tuples (floats or arrays).

``f(y) -> dy`` is a pure derivative; ``k1`` may be passed in when the caller already has
f(y) (first-same-as-last reuse), which saves one evaluation a step. ``n_dyn`` says that f
reads only the first ``n_dyn`` entries of the state (the rest are quadratures such as work
integrals): the intermediate stage states are then built for those entries only, while
every entry is advanced with the same weights.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

Rates = Callable[[Sequence], Sequence]


def rk4_step(f: Rates, y: Sequence, h, k1: Sequence | None = None, n_dyn: int | None = None) -> tuple:
    """Classical 4th-order Runge-Kutta step of size h, s."""
    if k1 is None:
        k1 = f(y)
    half = 0.5 * h
    if n_dyn == 4:  # the catapult's (s, v, p, T): the same sums, written out (a third faster in CPython)
        y0, y1, y2, y3 = y[0], y[1], y[2], y[3]
        k2 = f((y0 + half * k1[0], y1 + half * k1[1], y2 + half * k1[2], y3 + half * k1[3]))
        k3 = f((y0 + half * k2[0], y1 + half * k2[1], y2 + half * k2[2], y3 + half * k2[3]))
        k4 = f((y0 + h * k3[0], y1 + h * k3[1], y2 + h * k3[2], y3 + h * k3[3]))
    else:
        head = y[:n_dyn] if n_dyn else y
        k2 = f(tuple([a + half * b for a, b in zip(head, k1)]))
        k3 = f(tuple([a + half * b for a, b in zip(head, k2)]))
        k4 = f(tuple([a + h * b for a, b in zip(head, k3)]))
    sixth = h / 6.0
    return tuple([a + sixth * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4)])


def heun_step(f: Rates, y: Sequence, h, k1: Sequence | None = None, n_dyn: int | None = None) -> tuple:
    """Improved Euler (Heun) step: the paper's method (§3.2), 2nd order."""
    if k1 is None:
        k1 = f(y)
    head = y[:n_dyn] if n_dyn else y
    k2 = f(tuple(a + h * b for a, b in zip(head, k1)))
    half = 0.5 * h
    return tuple(a + half * (b1 + b2) for a, b1, b2 in zip(y, k1, k2))


METHODS = {"rk4": rk4_step, "heun": heun_step}
