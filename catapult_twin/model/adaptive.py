"""The offline integrator: adaptive Dormand-Prince 5(4) steps with events located inside the step.

One launch from lock release to separation or to the end of the run (settled, rear stop,
``solver.t_max``), on the same derivative as the real-time stepper (``dynamics``). The
error of each step is estimated by the embedded 4th-order solution and held below
``rtol``/``atol`` on the dynamic state (s, v, p, T); the quadratures (leak, work integrals)
ride along with the same weights. Between the ends of a step the state is known through
the method's 4th-order continuous extension (dense output), which places the events:

- separation (docs/model.md §8): the root of the separation margin, found by Illinois iteration on
  the dense state, then the step retaken exactly to that instant before the phase changes;
- the piston's end stop (x_p = stroke, i.e. s = ``s_end_stop``), the rear stop (s = 0), the
  braking peak (v = 0 after separation), the gas crossing ambient (slack cable): roots of
  one component of the dense state;
- the start of the settling window (docs/model.md §9): the first instant of the step's quiet tail,
  by bisection on the dense state.

The kernel is written once, in the subset of Python that numba compiles (floats, tuples,
named tuples), over ``dynamics.rates``/``derive``: as imported it is plain Python (the
node's arm-time prediction); ``compiled.py`` compiles it with numba (offline runs).
"""

from __future__ import annotations

import math

from . import backend
from . import dense_output as _dense_output
from . import dynamics as _dynamics
from .coefficients import Coefficients
from .constants import SETTLE_ACCEL, SETTLE_SPEED, SETTLE_WINDOW

#: Relative tolerance of the steps up to separation (error per step over the state's size).
#: Measured on 24 configurations of the wide set (studies.random_set) against the step-refined
#: reference: 1e-9 gave launch speeds within 1.1e-7, 3e-10 within 2.3e-8, 1e-10 within 6.9e-9.
RTOL = 3.0e-10

#: Dormand-Prince 5(4) tableau (Dormand & Prince 1980; Hairer, Norsett & Wanner, Solving ODEs I, Table 5.2).
C2, C3, C4, C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63, A64, A65 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
B1, B3, B4, B5, B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
#: 5th minus 4th order weights (the error estimate).
E1, E3, E4, E5, E6, E7 = 71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0
#: Step size control (Hairer's DOPRI5): safety factor and the bounds of one change.
SAFETY, FAC_MIN, FAC_MAX = 0.9, 0.2, 5.0
#: PI step control exponents (Hairer, Solving ODEs I, IV.2: alpha = 1/5 - 0.75 beta, beta = 0.04).
PI_BETA = 0.04
PI_ALPHA = 0.2 - 0.75 * PI_BETA
#: First step, s (the controller grows it within a few steps).
FIRST_STEP = 1.0e-4
#: Event instants are located to this, s (as the fixed stepper's EVENT_TIME_TOL).
EVENT_TOL = 1.0e-10
#: Most iterations of an event search.
EVENT_ITER = 80
#: ``crossing``'s component index meaning the separation margin, not a state component.
SEPARATION_MARGIN = -1
#: Most steps of one run (a guard against a stalled step size; never reached in the ranges).
MAX_STEPS = 5_000_000

#: Index of each value in the kernel's ``events`` output.
EVENT_FIELDS = (
    "sep_t", "sep_s", "sep_v", "sep_p", "settle_start", "end_stop_t", "end_stop_xp", "end_stop_vp",
    "rear_t", "rear_v", "launch_accel", "trolley_decel", "piston_accel", "tension", "min_temperature",
    "max_s_after", "slack_time", "slack_intervals", "t_end", "steps", "rejected", "evaluations",
)  # fmt: skip


_settings = backend.preset(globals(), jit=backend.identity, dynamics=_dynamics, dense_output=_dense_output)
jit, dynamics, dense_output = _settings["jit"], _settings["dynamics"], _settings["dense_output"]
rates, derive = dynamics.rates, dynamics.derive
geometry = dynamics.geometry
dense, dense_state = dense_output.dense, dense_output.dense_state
sample_values, peak_max, vertex, with_item = dense_output.sample_values, dense_output.peak_max, dense_output.vertex, dense_output.with_item
PEAK_PROBE = dense_output.PEAK_PROBE

@jit
def stages(y, k1, h, c, att):
    """Stages 2-6 of a step and the 5th-order solution (stage states: the dynamic entries only)."""
    s, v, p, tt = y[0], y[1], y[2], y[3]
    k2 = rates((s + h * A21 * k1[0], v + h * A21 * k1[1], p + h * A21 * k1[2], tt + h * A21 * k1[3]), c, att)
    k3 = rates((
        s + h * (A31 * k1[0] + A32 * k2[0]), v + h * (A31 * k1[1] + A32 * k2[1]),
        p + h * (A31 * k1[2] + A32 * k2[2]), tt + h * (A31 * k1[3] + A32 * k2[3]),
    ), c, att)  # fmt: skip
    k4 = rates((
        s + h * (A41 * k1[0] + A42 * k2[0] + A43 * k3[0]), v + h * (A41 * k1[1] + A42 * k2[1] + A43 * k3[1]),
        p + h * (A41 * k1[2] + A42 * k2[2] + A43 * k3[2]), tt + h * (A41 * k1[3] + A42 * k2[3] + A43 * k3[3]),
    ), c, att)  # fmt: skip
    k5 = rates((
        s + h * (A51 * k1[0] + A52 * k2[0] + A53 * k3[0] + A54 * k4[0]),
        v + h * (A51 * k1[1] + A52 * k2[1] + A53 * k3[1] + A54 * k4[1]),
        p + h * (A51 * k1[2] + A52 * k2[2] + A53 * k3[2] + A54 * k4[2]),
        tt + h * (A51 * k1[3] + A52 * k2[3] + A53 * k3[3] + A54 * k4[3]),
    ), c, att)  # fmt: skip
    k6 = rates((
        s + h * (A61 * k1[0] + A62 * k2[0] + A63 * k3[0] + A64 * k4[0] + A65 * k5[0]),
        v + h * (A61 * k1[1] + A62 * k2[1] + A63 * k3[1] + A64 * k4[1] + A65 * k5[1]),
        p + h * (A61 * k1[2] + A62 * k2[2] + A63 * k3[2] + A64 * k4[2] + A65 * k5[2]),
        tt + h * (A61 * k1[3] + A62 * k2[3] + A63 * k3[3] + A64 * k4[3] + A65 * k5[3]),
    ), c, att)  # fmt: skip
    y5 = (
        y[0] + h * (B1 * k1[0] + B3 * k3[0] + B4 * k4[0] + B5 * k5[0] + B6 * k6[0]),
        y[1] + h * (B1 * k1[1] + B3 * k3[1] + B4 * k4[1] + B5 * k5[1] + B6 * k6[1]),
        y[2] + h * (B1 * k1[2] + B3 * k3[2] + B4 * k4[2] + B5 * k5[2] + B6 * k6[2]),
        y[3] + h * (B1 * k1[3] + B3 * k3[3] + B4 * k4[3] + B5 * k5[3] + B6 * k6[3]),
        y[4] + h * (B1 * k1[4] + B3 * k3[4] + B4 * k4[4] + B5 * k5[4] + B6 * k6[4]),
        y[5] + h * (B1 * k1[5] + B3 * k3[5] + B4 * k4[5] + B5 * k5[5] + B6 * k6[5]),
        y[6] + h * (B1 * k1[6] + B3 * k3[6] + B4 * k4[6] + B5 * k5[6] + B6 * k6[6]),
        y[7] + h * (B1 * k1[7] + B3 * k3[7] + B4 * k4[7] + B5 * k5[7] + B6 * k6[7]),
        y[8] + h * (B1 * k1[8] + B3 * k3[8] + B4 * k4[8] + B5 * k5[8] + B6 * k6[8]),
        y[9] + h * (B1 * k1[9] + B3 * k3[9] + B4 * k4[9] + B5 * k5[9] + B6 * k6[9]),
    )
    return k3, k4, k5, k6, y5


@jit
def error_norm(y, y5, k1, k3, k4, k5, k6, k7, h, rtol, scale):
    """RMS over (s, v, p, T) of the local error estimate over its tolerance."""
    total = 0.0
    for i in range(4):
        err = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i])
        tol = rtol * (scale[i] + max(abs(y[i]), abs(y5[i])))
        total += (err / tol) ** 2
    return math.sqrt(0.25 * total)


@jit
def crossing(y0, y1, k1, k3, k4, k5, k6, k7, h, c, i, level, g_lo, g_hi):
    """``(theta, evaluations)``: theta in (0, 1] where an event function changes sign inside the
    step (Illinois on the dense state; ``g_lo``, ``g_hi`` its values at the step's ends) and the
    derivative evaluations that took. The function: dense component ``i`` minus ``level``, or
    for ``i = SEPARATION_MARGIN`` the separation margin (docs/model.md §8; at the step's end <= 0)."""
    lo, hi = 0.0, 1.0
    side = 0
    n = 0
    for _ in range(EVENT_ITER):
        if (hi - lo) * h <= EVENT_TOL:
            break
        th = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        if not lo < th < hi:
            th = 0.5 * (lo + hi)
        if i == SEPARATION_MARGIN:
            g = derive(dense_state(y0, y1, k1, k3, k4, k5, k6, k7, h, th), c, 1.0)[1].separation_margin
            n += 1
            past = g <= 0.0
        else:
            g = dense(y0, y1, k1, k3, k4, k5, k6, k7, h, th, i) - level
            past = (g < 0.0) == (g_hi < 0.0)
        if past:
            hi, g_hi = th, g
            if side == -1:
                g_lo *= 0.5
            side = -1
        else:
            lo, g_lo = th, g
            if side == 1:
                g_hi *= 0.5
            side = 1
    return hi, n


@jit
def root(y0, y1, k1, k3, k4, k5, k6, k7, h, c, i, level):
    """theta in (0, 1] where dense component ``i`` crosses ``level`` (its sign at 0 and 1 differ)."""
    return crossing(y0, y1, k1, k3, k4, k5, k6, k7, h, c, i, level, y0[i] - level, y1[i] - level)[0]


@jit
def quiet(d):
    return abs(d.v) < SETTLE_SPEED and abs(d.a) < SETTLE_ACCEL


@jit
def end_stop_travel(c):
    """Trolley travel s at which the piston reaches the front of its stroke, x_p = stroke, m
    (inf if it does not before the pulley; x_p grows with s up to there)."""
    def x_p(s):
        x = c.start_distance - s
        cab = geometry.cable_paper(x, c.r, c.h) if c.paper_geometry else geometry.cable_exact(x, c.r, c.h)
        return c.length0 - cab.length

    lo, hi = 0.0, c.start_distance
    if x_p(hi) <= c.stroke:
        return math.inf
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if x_p(mid) > c.stroke:
            hi = mid
        else:
            lo = mid
        if hi - lo <= 1e-13 * c.start_distance:
            break
    return hi


@jit
def run(c, y0, t_max, until_separation, rtol, rtol_free):
    """One launch from ``y0`` at release (see the module docstring): ``(events, y_end)``.

    ``rtol`` holds until separation, ``rtol_free`` after it (the braking swings need less).
    """
    nan, inf = math.nan, math.inf
    s_end_stop = end_stop_travel(c)
    scale = (c.start_distance, 10.0, c.p0, 300.0)  # m, m/s, Pa, K: absolute part of the tolerance
    t = 0.0
    y = y0
    att = 1.0
    k1, d = derive(y, c, att)
    n_eval = 1
    sep_t = sep_s = sep_v = sep_p = nan
    settle_start = window = nan
    es_t = es_xp = es_vp = nan
    rear_t = rear_v = nan
    max_s_after = -inf
    slack_time = 0.0
    slack_n = 0
    slack_since = nan
    if d.separation_margin <= 0.0:  # the gas cannot push the trolley ahead of the UAV: it leaves at once
        sep_t, sep_s, sep_v, sep_p = 0.0, y[0], y[1], y[2]
        att = 0.0
        k1, d = derive(y, c, att)
        n_eval += 1
    # the first sample; the running maxima of sample_values, and the two samples before
    qb = sample_values(d, att)
    qa = (nan, nan, nan, nan, nan)
    peaks = (-inf, -inf, 0.0, -inf, -inf)
    for j in range(5):
        if qb[j] == qb[j]:
            peaks = with_item(peaks, j, max(peaks[j], qb[j]))
    if att == 0.0:
        max_s_after = d.s
    # the previous step (its dense output), for an extreme found just after it
    py0, py1, pk1, pk3, pk4, pk5, pk6, pk7, ph, patt = y, y, k1, k1, k1, k1, k1, k1, 0.0, att
    done = (att == 0.0 and until_separation) or t_max <= 0.0
    h = FIRST_STEP
    steps = rejected = 0
    err_prev = 1e-4
    just_rejected = False
    h_acc = err_acc = 0.0  # the last accepted step and its error (the predictive controller)
    while not done and steps < MAX_STEPS:
        h = min(h, t_max - t)
        if window == window:  # a settling window is open: end exactly at its close
            h = min(h, window + SETTLE_WINDOW - t)
        k3, k4, k5, k6, y5 = stages(y, k1, h, c, att)
        k7, d7 = derive(y5, c, att)
        n_eval += 6
        err = error_norm(y, y5, k1, k3, k4, k5, k6, k7, h, rtol if att == 1.0 else rtol_free, scale)
        if not err <= 1.0:  # rejected (NaN too): shrink, retry
            h *= max(FAC_MIN, SAFETY * err ** -0.2) if err == err else FAC_MIN
            rejected += 1
            just_rejected = True
            continue
        steps += 1
        # PI control (Gustafsson; Hairer's DOPRI5 with beta = 0.04): the previous error damps the change
        err = max(err, 1e-10)
        fac = SAFETY * err ** -PI_ALPHA * err_prev**PI_BETA
        if h_acc > 0.0:
            # and no more than Gustafsson's predictive controller allows (Hairer & Wanner,
            # Solving ODEs II, IV.8, eq. 8.25, as RADAU5 takes it): where the error grows from
            # step to step (the trolley nearing the pulley) it shrinks the step ahead of the
            # growth instead of after a rejection. Measured on 41 configurations of the wide
            # set to separation: evaluations -8 % (rejections 254 -> 110), launch speed error
            # at RTOL 6.3e-8 -> 3.1e-8; full runs +1 % evaluations.
            fac = min(fac, SAFETY * err**-0.2 * (h / h_acc) * (err_acc / err) ** 0.2)
        h_acc, err_acc = h, err
        h_next = h * min(1.0 if just_rejected else FAC_MAX, max(FAC_MIN, fac))
        err_prev = max(err, 1e-4)
        just_rejected = False
        t1 = t + h
        # --- separation inside the step: locate, retake the step to it, change phase
        if att == 1.0 and d7.separation_margin <= 0.0:
            th, n = crossing(y, y5, k1, k3, k4, k5, k6, k7, h, c, SEPARATION_MARGIN, 0.0, d.separation_margin, d7.separation_margin)
            n_eval += n
            tau = th * h
            k3, k4, k5, k6, y5 = stages(y, k1, tau, c, 1.0)  # exact step to the separation instant
            k7, d7 = derive(y5, c, 1.0)
            n_eval += 6
            h, t1 = tau, t + tau
            sep_t, sep_s, sep_v, sep_p = t1, y5[0], y5[1], y5[2]
        # --- events of the step [t, t1] on the dense state (phase of the step: att)
        if es_t != es_t and (y5[0] > s_end_stop or d7.x_p > c.stroke):
            # x_p grows with s up to the pulley: the crossing of s_end_stop (past the pulley: the step's end)
            th = root(y, y5, k1, k3, k4, k5, k6, k7, h, c, 0, s_end_stop) if y5[0] > s_end_stop else 1.0
            de = derive(dense_state(y, y5, k1, k3, k4, k5, k6, k7, h, th), c, att)[1]
            n_eval += 1
            es_t, es_xp, es_vp = t + th * h, de.x_p, de.v_p
        was_slack = y[2] < c.p0
        now_slack = y5[2] < c.p0
        if now_slack != was_slack:
            th = root(y, y5, k1, k3, k4, k5, k6, k7, h, c, 2, c.p0)
            if now_slack:
                slack_since = t + th * h
                slack_n += 1
            else:
                slack_time += t + th * h - slack_since
                slack_since = nan
        if att == 0.0 and y[1] > 0.0 and y5[1] <= 0.0:  # a forward swing ends: the braking peak candidate
            th = root(y, y5, k1, k3, k4, k5, k6, k7, h, c, 1, 0.0)
            max_s_after = max(max_s_after, dense(y, y5, k1, k3, k4, k5, k6, k7, h, th, 0))
        if y5[0] < 0.0:  # back on the start buffer: the run ends there
            th = root(y, y5, k1, k3, k4, k5, k6, k7, h, c, 0, 0.0)
            h = th * h
            k3, k4, k5, k6, y5 = stages(y, k1, h, c, att)
            k7, d7 = derive(y5, c, att)
            n_eval += 6
            t1 = t + h
            rear_t, rear_v = t1, y5[1]
            done = True
        # --- the sample at the step's end (at a separation: the last with the UAV aboard);
        # a running maximum at the last sample that the new one falls below: the extreme lies
        # in one of the two steps around it, searched on their dense states
        q = sample_values(d7, att)
        for j in range(5):
            if q[j] != q[j]:
                continue
            if qb[j] == qb[j] and qb[j] >= peaks[j] and q[j] < qb[j] and ph > 0.0:
                # the extreme lies around the middle sample: where the parabola through the
                # three samples peaks (the sample before unknown: early in this step)
                tau = vertex(-ph, qa[j], 0.0, qb[j], h, q[j]) if qa[j] == qa[j] and patt == att else 0.25 * h
                if tau != tau:
                    tau = 0.0
                before = tau < 0.0
                if before:
                    top, n, edge = peak_max(py0, py1, pk1, pk3, pk4, pk5, pk6, pk7, ph, c, att, j, 1.0 + tau / ph)
                else:
                    top, n, edge = peak_max(y, y5, k1, k3, k4, k5, k6, k7, h, c, att, j, tau / h)
                n_eval += n
                # largest at the middle sample's side: the extreme is just across it
                if before and edge == 1:
                    other, n, _ = peak_max(y, y5, k1, k3, k4, k5, k6, k7, h, c, att, j, 0.0)
                    top = max(top, other)
                    n_eval += n
                elif not before and edge == -1 and qa[j] == qa[j] and patt == att:
                    other, n, _ = peak_max(py0, py1, pk1, pk3, pk4, pk5, pk6, pk7, ph, c, att, j, 1.0)
                    top = max(top, other)
                    n_eval += n
                peaks = with_item(peaks, j, max(peaks[j], top))
            peaks = with_item(peaks, j, max(peaks[j], q[j]))
        qa, qb = qb, q
        py0, py1, pk1, pk3, pk4, pk5, pk6, pk7, ph, patt = y, y5, k1, k3, k4, k5, k6, k7, h, att
        if att == 0.0:
            max_s_after = max(max_s_after, d7.s)
        # --- settling (docs/model.md §9), after separation
        if att == 0.0 and not done:
            if quiet(d7):
                if window != window:
                    if quiet(d):
                        window = t
                    else:  # the quiet tail starts inside the step: bisect for its first instant
                        lo, hi = 0.0, 1.0
                        for _ in range(EVENT_ITER):
                            if (hi - lo) * h <= EVENT_TOL * 1e3:
                                break
                            mid = 0.5 * (lo + hi)
                            dm = derive(dense_state(y, y5, k1, k3, k4, k5, k6, k7, h, mid), c, att)[1]
                            n_eval += 1
                            if quiet(dm):
                                hi = mid
                            else:
                                lo = mid
                        window = t + hi * h
                if t1 - window >= SETTLE_WINDOW - 1e-12:
                    settle_start = window
                    done = True
            else:
                window = nan
        t, y, k1, d = t1, y5, k7, d7
        if sep_t == sep_t and att == 1.0:  # separated in this step: the free phase from here
            # A running maximum at the separation sample that was falling there: the extreme lies
            # inside the step before it (one probe just before the end tells)
            probe = (nan, nan, nan, nan, nan)
            for j in range(5):
                if qb[j] == qb[j] and qb[j] >= peaks[j] and ph > 0.0:
                    if probe[j] != probe[j]:
                        probe = sample_values(derive(dense_state(py0, py1, pk1, pk3, pk4, pk5, pk6, pk7, ph, 1.0 - 1e-3), c, 1.0)[1], 1.0)
                        n_eval += 1
                    if probe[j] > qb[j]:
                        top, n, _ = peak_max(py0, py1, pk1, pk3, pk4, pk5, pk6, pk7, ph, c, 1.0, j, 1.0 - 2.0 * PEAK_PROBE)
                        peaks = with_item(peaks, j, max(peaks[j], top))
                        n_eval += n
            att = 0.0
            k1, d = derive(y, c, att)
            n_eval += 1
            q = sample_values(d, att)  # the first sample of the trolley alone, at the same instant
            peaks = with_item(peaks, 1, max(peaks[1], q[1]))
            qa, qb = (nan, nan, nan, nan, nan), q
            ph = 0.0
            max_s_after = max(max_s_after, d.s)
            if until_separation:
                done = True
        if t >= t_max * (1.0 - 1e-15):
            done = True
        h = h_next
    if slack_since == slack_since:
        slack_time += t - slack_since
    events = (
        sep_t, sep_s, sep_v, sep_p, settle_start, es_t, es_xp, es_vp, rear_t, rear_v,
        peaks[0], peaks[1], peaks[2], peaks[3], -peaks[4], max_s_after,
        slack_time, float(slack_n), t, float(steps), float(rejected), float(n_eval),
    )  # fmt: skip
    return events, y


@jit
def coefficients_from_row(r):
    """The ``Coefficients`` of one row of ``coefficient_rows`` (the fields in their order)."""
    return Coefficients(
        r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11], r[12], r[13], r[14], r[15],
        r[16], r[17], r[18], r[19], r[20], r[21], r[22], r[23], int(r[24]), r[25] != 0.0, r[26] != 0.0, r[27] != 0.0,
    )  # fmt: skip


@jit
def run_rows(rows, y0s, t_max, until_separation, rtol, rtol_free, events, y_end):
    """``run`` for each row of ``rows`` (``coefficient_rows``), into ``events`` and ``y_end`` (n x 10)."""
    for i in range(rows.shape[0]):
        r = rows[i]
        y0 = (y0s[i, 0], y0s[i, 1], y0s[i, 2], y0s[i, 3], y0s[i, 4], y0s[i, 5], y0s[i, 6], y0s[i, 7], y0s[i, 8], y0s[i, 9])
        ev, y = run(coefficients_from_row(r), y0, t_max[i], until_separation, rtol, rtol_free)
        for j in range(len(ev)):
            events[i, j] = ev[j]
        for j in range(10):
            y_end[i, j] = y[j]
