"""The offline kernel's continuous extension, and the extremes it finds between two samples.

``dense``/``dense_state``: Dormand-Prince 5(4)'s 4th-order continuous extension (Hairer's
DOPRI5), the state anywhere inside a step from its stages. ``sample_values``: the quantities
whose extremes the LaunchResult reports; ``peak_max``: the largest of one of them inside a
step (``adaptive.run`` calls it where a running maximum is passed). Written, like
``adaptive``, in the subset of Python numba compiles; ``compiled.py`` compiles it with numba.
"""

from __future__ import annotations

import math

from . import backend
from . import dynamics as _dynamics

#: Dense output (Hairer's DOPRI5 continuous extension of order 4).
D1, D3, D4 = -12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0, -10690763975.0 / 1880347072.0
D5, D6, D7 = 701980252875.0 / 199316789632.0, -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0

#: Most moves and most parabolic steps of the search for an extreme between two samples
#: (``peak_max``; it stops well before).
PEAK_ITER = 40
#: Spacing of ``peak_max``'s first three points, a fraction of the step.
PEAK_PROBE = 0.05
#: Halvings towards the step's edge when the largest of ``peak_max``'s points lies there
#: (0.5^8 of the probe spacing: an extreme closer to the edge than that is the edge's value).
PEAK_EDGE_HALVINGS = 8
#: ``peak_max`` stops when the vertex moves by less than this, a fraction of the step: the
#: value is then off the top by ~(1e-6)^2 of the step's curvature, far below ``adaptive.RTOL``.
PEAK_XTOL = 1.0e-6

_settings = backend.preset(globals(), jit=backend.identity, dynamics=_dynamics)
jit, dynamics = _settings["jit"], _settings["dynamics"]
derive = dynamics.derive


@jit
def dense(y0, y1, k1, k3, k4, k5, k6, k7, h, theta, i):
    """Component ``i`` of the 4th-order continuous extension at t0 + theta h."""
    r2 = y1[i] - y0[i]
    r3 = h * k1[i] - r2
    r4 = r2 - h * k7[i] - r3
    r5 = h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i])
    return y0[i] + theta * (r2 + (1.0 - theta) * (r3 + theta * (r4 + (1.0 - theta) * r5)))


@jit
def dense_state(y0, y1, k1, k3, k4, k5, k6, k7, h, theta):
    """The whole state at t0 + theta h."""
    return (
        dense(y0, y1, k1, k3, k4, k5, k6, k7, h, theta, 0),
        dense(y0, y1, k1, k3, k4, k5, k6, k7, h, theta, 1),
        dense(y0, y1, k1, k3, k4, k5, k6, k7, h, theta, 2),
        dense(y0, y1, k1, k3, k4, k5, k6, k7, h, theta, 3),
        dense(y0, y1, k1, k3, k4, k5, k6, k7, h, theta, 4),
        dense(y0, y1, k1, k3, k4, k5, k6, k7, h, theta, 5),
        dense(y0, y1, k1, k3, k4, k5, k6, k7, h, theta, 6),
        dense(y0, y1, k1, k3, k4, k5, k6, k7, h, theta, 7),
        dense(y0, y1, k1, k3, k4, k5, k6, k7, h, theta, 8),
        dense(y0, y1, k1, k3, k4, k5, k6, k7, h, theta, 9),
    )


@jit
def sample_values(d, att):
    """The sampled quantities whose extremes the LaunchResult reports (docs/model.md §10), each as a
    maximum: launch acceleration (UAV aboard), trolley deceleration (alone), |a_p|, tension, -T."""
    nan = math.nan
    return (d.a if att == 1.0 else nan, -d.a if att == 0.0 else nan, abs(d.a_p), d.tension, -d.T)


@jit
def step_value(y0, y1, k1, k3, k4, k5, k6, k7, h, c, att, j, theta):
    """``sample_values(...)[j]`` at t0 + theta h of the step (its dense state)."""
    return sample_values(derive(dense_state(y0, y1, k1, k3, k4, k5, k6, k7, h, theta), c, att)[1], att)[j]


@jit
def vertex(xa, fa, xb, fb, xc, fc):
    """Abscissa of the parabola's vertex through three points (nan if they lie on a line)."""
    p = (xb - xa) * (fb - fc)
    q = (xb - xc) * (fb - fa)
    den = p - q
    if den == 0.0:
        return math.nan
    return xb - 0.5 * ((xb - xa) * p - (xb - xc) * q) / den


@jit
def peak_max(y0, y1, k1, k3, k4, k5, k6, k7, h, c, att, j, theta0):
    """Largest ``sample_values(...)[j]`` inside the step, on its dense state, searched from
    ``theta0`` (the guess: where the parabola through the last three samples peaks): the
    extreme between two samples, which the step-refined reference samples densely. Returns
    (value, evaluations, edge): ``edge`` -1 or 1 when the largest value lies at the step's
    start or end (the extreme, if any, is in the neighbouring step), else 0.

    Three points ``PEAK_PROBE`` apart around the guess, moved along while the largest is at
    an end; then Brent's rule (Brent 1973, ch. 5): a parabolic step to the vertex where it
    falls inside the bracket, else a golden-section step into the larger part, until the
    vertex moves by less than ``PEAK_XTOL`` or the bracket is that narrow. Measured on the
    wide set: 4-8 evaluations where the golden-section search alone took 18 (and two steps' 36).
    """
    d = PEAK_PROBE
    x = min(max(theta0, 0.5 * d), 1.0 - 0.5 * d)
    a, b = max(x - d, 0.0), min(x + d, 1.0)
    fa = step_value(y0, y1, k1, k3, k4, k5, k6, k7, h, c, att, j, a)
    fx = step_value(y0, y1, k1, k3, k4, k5, k6, k7, h, c, att, j, x)
    fb = step_value(y0, y1, k1, k3, k4, k5, k6, k7, h, c, att, j, b)
    n = 3
    for _ in range(PEAK_ITER):  # walk until the middle point is the largest
        if fa > fx and a > 0.0:
            b, fb, x, fx = x, fx, a, fa
            a = max(a - d, 0.0)
            fa = step_value(y0, y1, k1, k3, k4, k5, k6, k7, h, c, att, j, a)
        elif fb > fx and b < 1.0:
            a, fa, x, fx = x, fx, b, fb
            b = min(b + d, 1.0)
            fb = step_value(y0, y1, k1, k3, k4, k5, k6, k7, h, c, att, j, b)
        else:
            break
        n += 1
    # the largest at the step's edge: halve towards it while the extreme may lie between
    for _ in range(PEAK_EDGE_HALVINGS):
        left = fa > fx
        if not (left or fb > fx):
            break
        edge, f_edge = (a, fa) if left else (b, fb)
        m = 0.5 * (edge + x)
        fm = step_value(y0, y1, k1, k3, k4, k5, k6, k7, h, c, att, j, m)
        n += 1
        if fm >= f_edge:  # above the edge's value: the extreme lies around m
            if left:
                b, fb = x, fx
            else:
                a, fa = x, fx
            x, fx = m, fm
            break
        x, fx = m, fm
    if fa > fx:
        return fa, n, -1
    if fb > fx:
        return fb, n, 1
    for _ in range(PEAK_ITER):  # the bracket [a, b] around the best point x
        if b - a < PEAK_XTOL:
            break
        u = vertex(a, fa, x, fx, b, fb)
        if a + 0.5 * PEAK_XTOL < u < b - 0.5 * PEAK_XTOL:
            if abs(u - x) < PEAK_XTOL:
                break
        else:  # no usable parabola: golden section of the larger part
            u = x + 0.3819660112501051 * (b - x) if b - x > x - a else x - 0.3819660112501051 * (x - a)
        fu = step_value(y0, y1, k1, k3, k4, k5, k6, k7, h, c, att, j, u)
        n += 1
        if fu >= fx:
            if u > x:
                a, fa = x, fx
            else:
                b, fb = x, fx
            x, fx = u, fu
        elif u > x:
            b, fb = u, fu
        else:
            a, fa = u, fu
    return fx, n, 0


@jit
def with_item(t5, j, value):
    """The 5-tuple ``t5`` with item ``j`` replaced."""
    return (
        value if j == 0 else t5[0], value if j == 1 else t5[1], value if j == 2 else t5[2],
        value if j == 3 else t5[3], value if j == 4 else t5[4],
    )  # fmt: skip
