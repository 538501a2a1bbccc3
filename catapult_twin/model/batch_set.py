"""The active set of a batch: per-configuration arrays stepped together (``batch.simulate_batch``).

``ActiveSet`` runs the algorithm of the scalar ``LaunchStepper`` elementwise: the same fixed
step ``dt`` with the same number of RK4 substeps per configuration (substep ``j`` updates
configuration ``i`` only while ``j < n_i``), FSAL reuse of k1, separation located inside the
substep by Illinois root finding on the event function (then the rest of the substep in the
free phase), the settling rule of spec §8, and running extrema over the same samples.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from types import SimpleNamespace

import numpy as np

from .backend import ARRAY
from .coefficients import Coefficients, coefficients, stack
from .constants import SETTLE_ACCEL, SETTLE_SPEED, SETTLE_WINDOW
from .dynamics import N_DYNAMIC, evaluate
from .integrators import METHODS
from .params import CatapultParams
from .stepper import EVENT_MAX_ITER, EVENT_TIME_TOL

#: settling: 589 launches/s in one block, 463 in blocks of 2,048, 380 of 1,024): numpy's
#: per-call overhead outweighs any cache gain.
BLOCK = 16384

#: Compact the active arrays when at least this fraction of them has finished (finished
#: configurations are carried along, frozen, until then: compaction costs about one step).
COMPACT_FRACTION = 0.05

_COEFF_FIELDS = tuple(f.name for f in fields(Coefficients))

#: The Derived fields a step's bookkeeping reads (end stop, settling, extrema).
_SAMPLE = ("s", "v", "a", "x_p", "a_p", "tension", "T", "p")


def _take(c: Coefficients, idx) -> Coefficients:
    """The coefficients of the configurations ``idx`` (index array or slice) of a stacked batch."""
    return Coefficients(**{n: (v[idx] if isinstance(v, np.ndarray) else v) for n, v in ((n, getattr(c, n)) for n in _COEFF_FIELDS)})


def _scatter(a: np.ndarray, idx: np.ndarray, b) -> np.ndarray:
    """A copy of ``a`` with ``a[idx] = b``."""
    out = np.array(a, dtype=float, copy=True)
    out[idx] = b
    return out


def _locate_events(advance, margin, y, h, g0, g1, y1):
    """Illinois root of the event function on (0, h], elementwise: ``stepper.locate_event``.

    Each element follows exactly the scalar iteration (it stops once its bracket is below
    EVENT_TIME_TOL and is then left alone). Returns (tau, y(tau)).
    """
    lo = np.zeros_like(h)
    hi = h.copy()
    g_lo, g_hi = g0.copy(), g1.copy()
    y_hi = list(y1)
    side = np.zeros(h.shape, dtype=np.int8)
    for _ in range(EVENT_MAX_ITER):
        active = hi - lo > EVENT_TIME_TOL
        if not active.any():
            break
        tau = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        tau = np.where((lo < tau) & (tau < hi), tau, 0.5 * (lo + hi))
        tau = np.where(active, tau, hi)  # frozen elements: any harmless value
        y_tau = advance(y, tau)
        g_tau = margin(y_tau)
        neg = active & (g_tau <= 0.0)
        pos = active & ~(g_tau <= 0.0)
        new_g_lo = np.where(neg & (side == -1), 0.5 * g_lo, np.where(pos, g_tau, g_lo))
        new_g_hi = np.where(neg, g_tau, np.where(pos & (side == 1), 0.5 * g_hi, g_hi))
        hi = np.where(neg, tau, hi)
        lo = np.where(pos, tau, lo)
        y_hi = [np.where(neg, a, b) for a, b in zip(y_tau, y_hi, strict=True)]
        side = np.where(neg, -1, np.where(pos, 1, side)).astype(np.int8)
        g_lo, g_hi = new_g_lo, new_g_hi
    return hi, tuple(y_hi)


class ActiveSet:
    """Per-configuration arrays of one group of a batch (same method, geometry, separation)."""

    # Per-configuration local arrays, compacted together with the state.
    _LOCAL = (
        "ids", "dt", "steps", "k", "n", "t", "att", "live", "window", "settled_now",
        "sep_t", "sep_s", "sep_v", "sep_p", "end_stop", "rear_stop", "slack_time", "slack_intervals", "slack",
        "launch_accel", "trolley_decel", "piston_accel", "tension", "min_temperature", "max_s_after",
    )  # fmt: skip

    def __init__(self, params: Sequence[CatapultParams], ids: np.ndarray, dts: np.ndarray, until: str):
        n_cfg = len(params)
        self.until_separation = until == "separation"
        self.method = METHODS[params[0].solver.method]
        coeffs = [coefficients(p, float(dt)) for p, dt in zip(params, dts, strict=True)]
        # Most substeps first: the configurations taking substep j are then a prefix.
        order = np.argsort([-int(c.substeps) for c in coeffs], kind="stable")
        params = [params[i] for i in order]
        ids, dts = ids[order], dts[order]
        self.c = stack([coeffs[i] for i in order])
        self.ids = ids
        self.dt = dts.astype(float)
        self.steps = np.array([round(p.solver.t_max / float(dt)) for p, dt in zip(params, dts, strict=True)], dtype=np.int64)
        self.n = np.asarray(self.c.substeps, dtype=np.int64)
        self.t = np.zeros(n_cfg)
        self.att = np.ones(n_cfg)
        self.live = np.ones(n_cfg, dtype=bool)
        self.window = np.full(n_cfg, np.nan)
        for name in ("sep_t", "sep_s", "sep_v", "sep_p", "end_stop", "rear_stop"):
            setattr(self, name, np.full(n_cfg, np.nan))
        self.slack_time = np.zeros(n_cfg)
        self.slack_intervals = np.zeros(n_cfg, dtype=np.int64)
        self.slack = np.zeros(n_cfg, dtype=bool)
        self.launch_accel = np.full(n_cfg, -np.inf)
        self.trolley_decel = np.full(n_cfg, -np.inf)
        self.piston_accel = np.zeros(n_cfg)
        self.tension = np.full(n_cfg, -np.inf)
        self.min_temperature = np.full(n_cfg, np.inf)
        self.max_s_after = np.full(n_cfg, -np.inf)
        zero = np.zeros(n_cfg)
        charge = np.array([p.charge_pressure for p in params])
        temp0 = np.array([p.environment.temperature for p in params])
        self.y = (zero, zero, charge, temp0, zero, zero, zero, zero, zero, zero)
        self.k = np.zeros(n_cfg, dtype=np.int64)  # steps taken
        self.settled_now = np.zeros(n_cfg, dtype=bool)
        self._index()

        rates, d = evaluate(self.y, self.c, self.att, ARRAY, full=True)
        first = d.separation_margin <= 0.0
        if first.any():  # the gas cannot push the trolley ahead of the UAV: it leaves at once
            idx = np.nonzero(first)[0]
            self._separate(idx, self.t[idx], tuple(a[idx] for a in self.y))
            rates, d = evaluate(self.y, self.c, self.att, ARRAY, full=True)
        self.rates = rates
        self._peaks(d)

    # --- bookkeeping ------------------------------------------------------------------
    def _separate(self, idx: np.ndarray, t_sep: np.ndarray, y_sep: Sequence) -> None:
        """Record separation of local configurations ``idx`` at ``t_sep`` with their states ``y_sep``."""
        self.sep_t[idx] = t_sep
        self.sep_s[idx], self.sep_v[idx], self.sep_p[idx] = y_sep[0], y_sep[1], y_sep[2]
        self.att[idx] = 0.0

    def _peaks(self, d) -> None:
        """Running extrema over the samples (stepper._Peaks), by phase after the step."""
        attached = self.att == 1.0
        self.launch_accel = np.where(attached, np.maximum(self.launch_accel, d.a), self.launch_accel)
        self.trolley_decel = np.where(attached, self.trolley_decel, np.maximum(self.trolley_decel, -d.a))
        self.max_s_after = np.where(attached, self.max_s_after, np.maximum(self.max_s_after, d.s))
        self.piston_accel = np.maximum(self.piston_accel, np.abs(d.a_p))
        self.tension = np.maximum(self.tension, d.tension)
        self.min_temperature = np.minimum(self.min_temperature, d.T)

    def finished_at_release(self) -> np.ndarray:
        """Local indices done before the first step (t_max of zero steps, or stopping at separation at release)."""
        return np.nonzero(self.live & ((self.steps <= 0) | ((self.att == 0.0) & self.until_separation)))[0]

    def compact(self) -> None:
        """Drop finished configurations from every local array."""
        self._reindex(np.nonzero(self.live)[0])

    def admit(self, other: ActiveSet) -> None:
        """Add the configurations of ``other`` (freshly released) to this active set."""
        for name in self._LOCAL:
            setattr(self, name, np.concatenate([getattr(self, name), getattr(other, name)]))
        self.y = tuple(np.concatenate(ab) for ab in zip(self.y, other.y, strict=True))
        self.rates = tuple(np.concatenate(ab) for ab in zip(self.rates, other.rates, strict=True))
        merged = {}
        for name in _COEFF_FIELDS:
            a, b = getattr(self.c, name), getattr(other.c, name)
            merged[name] = np.concatenate([a, b]) if isinstance(a, np.ndarray) else (a or b if name == "has_leak" else a)
        self.c = Coefficients(**merged)
        self._reindex(np.argsort(-self.n, kind="stable"))  # most substeps first again

    def _reindex(self, idx: np.ndarray) -> None:
        for name in self._LOCAL:
            setattr(self, name, getattr(self, name)[idx])
        self.y = tuple(a[idx] for a in self.y)
        self.rates = tuple(a[idx] for a in self.rates)
        self.c = _take(self.c, idx)
        self._index()

    def _index(self) -> None:
        """Blocks of the (sorted) active set, and per block the prefix taking each substep."""
        size = len(self.n)
        self.blocks = []
        for lo in range(0, size, BLOCK):
            hi = min(lo + BLOCK, size)
            n_max = int(self.n[lo:hi].max())
            counts = [int(np.count_nonzero(self.n[lo:hi] > j)) for j in range(n_max)]
            prefix = [_take(self.c, slice(lo, lo + cnt)) for cnt in counts]
            self.blocks.append((lo, hi, counts, prefix))

    # --- one step -----------------------------------------------------------------------
    def step(self) -> np.ndarray:
        """Advance every live configuration by its dt; return the local indices that finished.

        The active set is stepped in blocks of at most BLOCK configurations, whose arrays stay
        in the CPU cache through the ~100 array operations of one evaluation.
        """
        parts = [self._advance(lo, hi, counts, prefix) for lo, hi, counts, prefix in self.blocks]
        if len(parts) == 1:
            self.y, self.rates, d = parts[0]
        else:
            self.y = tuple(np.concatenate(col) for col in zip(*(p[0] for p in parts), strict=True))
            self.rates = tuple(np.concatenate(col) for col in zip(*(p[1] for p in parts), strict=True))
            d = {k: np.concatenate([p[2][k] for p in parts]) for k in _SAMPLE}
        self.t = self.t + self.dt
        self.k = self.k + 1
        return self._after_step(d)

    def _advance(self, lo: int, hi: int, counts: list[int], prefix: list[Coefficients]):
        """One step of the block ``[lo:hi]``: its new state, rates (FSAL) and sample values.

        The block is sorted by substep count, descending, so those still taking substep ``j``
        are the prefix ``[:counts[j]]`` (views, no copies); each configuration's final sample
        comes from its own last substep.
        """
        method = self.method
        h = self.dt[lo:hi] / self.n[lo:hi]
        att, live = self.att[lo:hi], self.live[lo:hi]  # views: a separation updates att in place
        cur_y = tuple(a[lo:hi] for a in self.y)
        cur_r = tuple(a[lo:hi] for a in self.rates)
        cur_d = None
        tails: list[tuple] = []  # (y, rates, d) of the configurations whose last substep was j - 1
        prev = hi - lo
        for j, cnt in enumerate(counts):
            cs, hs, atts = prefix[j], h[:cnt], att[:cnt]
            if j == 0:
                ys, k1 = cur_y, cur_r
            else:
                ys = tuple(a[:cnt] for a in cur_y)
                # f at the substep's start is the previous substep's end: the scalar recomputes
                # the same value, reusing it saves an evaluation.
                k1 = tuple(a[:cnt] for a in cur_r)
                if cnt < prev:
                    tails.append((
                        tuple(a[cnt:prev] for a in cur_y),
                        tuple(a[cnt:prev] for a in cur_r),
                        {k: v[cnt:prev] for k, v in cur_d.items()},
                    ))
            y_new = method(lambda yy, cs=cs, atts=atts: evaluate(yy, cs, atts, ARRAY), ys, hs, k1, N_DYNAMIC)
            r_new, derived = evaluate(y_new, cs, atts, ARRAY, full=True)
            d_new = {k: getattr(derived, k) for k in _SAMPLE}
            cross = (atts == 1.0) & (derived.separation_margin <= 0.0) & live[:cnt]
            if cross.any():
                ci = np.nonzero(cross)[0]
                y_new = self._cross(j, lo, ci, ys, cs, hs, y_new, derived.separation_margin)
                # only the separated rows changed: re-evaluate those, free phase
                r_ci, d_ci = evaluate(tuple(a[ci] for a in y_new), _take(cs, ci), 0.0, ARRAY, full=True)
                r_new = tuple(_scatter(a, ci, b) for a, b in zip(r_new, r_ci, strict=True))
                d_new = {k: _scatter(v, ci, getattr(d_ci, k)) for k, v in d_new.items()}
            cur_y, cur_r, cur_d, prev = y_new, r_new, d_new, cnt
        if not tails:
            return cur_y, cur_r, cur_d
        tails.reverse()
        y = tuple(np.concatenate([a, *(tl[0][i] for tl in tails)]) for i, a in enumerate(cur_y))
        rates = tuple(np.concatenate([a, *(tl[1][i] for tl in tails)]) for i, a in enumerate(cur_r))
        d = {k: np.concatenate([v, *(tl[2][k] for tl in tails)]) for k, v in cur_d.items()}
        return y, rates, d

    def _cross(self, j, lo, ci, ys, cs, hs, y_new, margin_new):
        """Locate separation inside substep ``j`` for the block rows ``ci`` (local index lo + ci); free phase after."""
        method = self.method
        cc = _take(cs, ci)
        y0 = tuple(a[ci] for a in ys)
        h_ci = hs[ci]
        g0 = evaluate(y0, cc, 1.0, ARRAY, full=True)[1].separation_margin
        y1 = tuple(a[ci] for a in y_new)
        f_att = lambda yy: evaluate(yy, cc, 1.0, ARRAY)  # noqa: E731
        f_free = lambda yy: evaluate(yy, cc, 0.0, ARRAY)  # noqa: E731
        advance = lambda y_, tau: method(f_att, y_, tau, None, N_DYNAMIC)  # noqa: E731
        margin = lambda yy: evaluate(yy, cc, 1.0, ARRAY, full=True)[1].separation_margin  # noqa: E731
        tau, y_sep = _locate_events(advance, margin, y0, h_ci, g0, margin_new[ci], y1)
        rows = lo + ci
        self._separate(rows, self.t[rows] + j * h_ci + tau, y_sep)
        rest = h_ci - tau
        y_free = method(f_free, y_sep, np.maximum(rest, 0.0), None, N_DYNAMIC)
        y_out = tuple(a.copy() for a in y_new)
        for a, yf, ys_ in zip(y_out, y_free, y_sep, strict=True):
            a[ci] = np.where(rest > 0.0, yf, ys_)
        return y_out

    def _after_step(self, d) -> np.ndarray:
        t = self.t
        d = SimpleNamespace(**d)
        out = np.isnan(self.end_stop) & (d.x_p > self.c.stroke)  # the front stop (x_p < 0 is the rear stop)
        self.end_stop = np.where(out, t, self.end_stop)
        slack = d.p < self.c.p0
        self.slack_time = np.where(slack, self.slack_time + self.dt, self.slack_time)
        self.slack_intervals = self.slack_intervals + (slack & ~self.slack)
        self.slack = slack
        free = self.att == 0.0
        quiet = (np.abs(d.v) < SETTLE_SPEED) & (np.abs(d.a) < SETTLE_ACCEL)
        self.window = np.where(free & quiet & np.isnan(self.window), t, self.window)
        self.window = np.where(free & ~quiet, np.nan, self.window)
        settled = free & quiet & (t - self.window >= SETTLE_WINDOW - 1e-12)
        # Back on the start buffer (s < 0): the run ends there, as in the scalar stepper.
        rear = (d.s < 0.0) & ~settled
        self.rear_stop = np.where(rear, t, self.rear_stop)
        self._peaks(d)  # the settling sample counts (the scalar adds it before stopping)
        done = settled | rear | (self.k >= self.steps)
        if self.until_separation:
            done |= free
        done &= self.live
        self.settled_now = settled & done
        return np.nonzero(done)[0]


__all__ = ["BLOCK", "COMPACT_FRACTION", "ActiveSet"]
