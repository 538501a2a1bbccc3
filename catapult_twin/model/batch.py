"""Many launches at once, vectorised over numpy arrays (sweeps, Monte Carlo, inverse design).

``simulate_batch`` runs the algorithm of the scalar ``LaunchStepper`` elementwise over a
batch of configurations: the same fixed step ``dt`` with the same number of RK4 substeps
per configuration (substep ``j`` updates configuration ``i`` only while ``j < n_i``), FSAL
reuse of k1, separation located inside the substep by Illinois root finding on the event
function (then the rest of the substep in the free phase), the settling rule of spec §8,
and running extrema over the same samples. It therefore agrees with ``simulate()`` to
rounding (numpy's and ``math``'s elementary functions may differ in the last bit).

The batch runs the fault-free physics (no ``PhysicsFaults``: fault injection belongs to the
node's scalar stepper). RK4 stages are built for the dynamic entries only (``N_DYNAMIC``),
as in the scalar stepper.

Configurations leave the active set as they settle, reach ``solver.t_max`` or (with
``until="separation"``) separate; the arrays are compacted when enough have left, so the
cost per step falls with time.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from types import SimpleNamespace

import numpy as np

from .backend import ARRAY
from .coefficients import Coefficients, coefficients, stack
from .constants import GRAVITY, SETTLE_ACCEL, SETTLE_SPEED, SETTLE_WINDOW
from .design import LOWEST_PRESSURE, with_pressure
from .dynamics import N_DYNAMIC, evaluate
from .geometry import cable
from .integrators import METHODS
from .params import CatapultParams
from .results import RESULT_FIELDS, LaunchResult
from .stepper import EVENT_MAX_ITER, EVENT_TIME_TOL

#: ``until`` options of ``simulate_batch``.
UNTIL = ("settled", "separation")

#: Most configurations stepped at once, per group; more wait in a queue and are admitted as
#: others finish. This bounds memory for very large sweeps. Smaller pools were measured slower
#: (bench_batch, 4,000 configs: 2,048 gave 340 launches/s to settling against 455 with one
#: pool): admitted late, configurations stretch the run's tail, where steps cost per call.
POOL = 16384

#: Most configurations evaluated as one array in a step (larger active sets are stepped in
#: blocks, bounding the temporaries). Smaller blocks were measured slower (10,000 configs to
#: settling: 589 launches/s in one block, 463 in blocks of 2,048, 380 of 1,024): numpy's
#: per-call overhead outweighs any cache gain.
BLOCK = 16384

#: Compact the active arrays when at least this fraction of them has finished (finished
#: configurations are carried along, frozen, until then: compaction costs about one step).
COMPACT_FRACTION = 0.05

_COEFF_FIELDS = tuple(f.name for f in fields(Coefficients))

#: The Derived fields a step's bookkeeping reads (end stop, settling, extrema).
_SAMPLE = ("s", "v", "a", "x_p", "a_p", "tension", "T")


@dataclass(frozen=True)
class BatchResult:
    """LaunchResults of a batch: one array per LaunchResult field (spec §12), SI, index = config.

    NaN where the scalar LaunchResult has NaN (never separated, never settled).
    """

    launch_speed: np.ndarray  #: m/s
    separation_time: np.ndarray  #: s
    separation_travel: np.ndarray  #: m
    braking_distance: np.ndarray  #: m
    settle_time: np.ndarray  #: s
    peak_launch_accel_g: np.ndarray  #: -
    peak_trolley_decel: np.ndarray  #: m/s^2
    peak_piston_accel: np.ndarray  #: m/s^2
    peak_cable_tension: np.ndarray  #: N
    pressure_at_separation: np.ndarray  #: Pa absolute
    min_temperature: np.ndarray  #: K
    leaked_air_mass: np.ndarray  #: kg
    gas_work: np.ndarray  #: J
    energy_balance_rel: np.ndarray  #: -
    propeller_diameter: np.ndarray  #: m
    engine_power: np.ndarray  #: W
    settled: np.ndarray  #: bool: the trolley settled (spec §8) before solver.t_max
    separated: np.ndarray  #: bool: the UAV left the trolley
    end_stop_time: np.ndarray  #: s, first time the piston left its stroke (NaN: never)

    def __len__(self) -> int:
        return len(self.launch_speed)

    def result(self, i: int) -> LaunchResult:
        """The LaunchResult of configuration ``i``."""
        return LaunchResult(**{name: float(getattr(self, name)[i]) for name in RESULT_FIELDS})

    def results(self) -> list[LaunchResult]:
        """Every configuration's LaunchResult, in order."""
        return [self.result(i) for i in range(len(self))]

    def columns(self) -> dict[str, np.ndarray]:
        """The LaunchResult fields as a dict of arrays (for tables and CSV)."""
        return {name: getattr(self, name) for name in RESULT_FIELDS}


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


class _Run:
    """Per-configuration arrays of one group of a batch (same method, geometry, separation)."""

    # Per-configuration local arrays, compacted together with the state.
    _LOCAL = (
        "ids", "dt", "steps", "k", "n", "t", "att", "live", "window", "settled_now",
        "sep_t", "sep_s", "sep_v", "sep_p", "end_stop",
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
        for name in ("sep_t", "sep_s", "sep_v", "sep_p", "end_stop"):
            setattr(self, name, np.full(n_cfg, np.nan))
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

    def admit(self, other: _Run) -> None:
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
        out = np.isnan(self.end_stop) & ~((d.x_p >= 0.0) & (d.x_p <= self.c.stroke))
        self.end_stop = np.where(out, t, self.end_stop)
        free = self.att == 0.0
        quiet = (np.abs(d.v) < SETTLE_SPEED) & (np.abs(d.a) < SETTLE_ACCEL)
        self.window = np.where(free & quiet & np.isnan(self.window), t, self.window)
        self.window = np.where(free & ~quiet, np.nan, self.window)
        settled = free & quiet & (t - self.window >= SETTLE_WINDOW - 1e-12)
        # Back on the start buffer (s < 0): the run ends there, as in the scalar stepper.
        rear = (d.s < 0.0) & ~settled
        self.window = np.where(rear, t, self.window)
        settled |= rear
        self._peaks(d)  # the settling sample counts (the scalar adds it before stopping)
        done = settled | (self.k >= self.steps)
        if self.until_separation:
            done |= free
        done &= self.live
        self.settled_now = settled & done
        return np.nonzero(done)[0]


class _Outputs:
    """Raw per-configuration values collected as configurations finish (global index)."""

    def __init__(self, n: int):
        nan = np.full(n, np.nan)
        self.values = {
            name: nan.copy()
            for name in (
                "sep_t", "sep_s", "sep_v", "sep_p", "end_stop", "settle_start",
                "launch_accel", "trolley_decel", "piston_accel", "tension", "min_temperature", "max_s_after",
            )
        }  # fmt: skip
        self.y = [nan.copy() for _ in range(10)]
        self.settled = np.zeros(n, dtype=bool)

    def collect(self, run: _Run, idx: np.ndarray) -> None:
        gid = run.ids[idx]
        for name in self.values:
            if name == "settle_start":
                self.values[name][gid] = np.where(run.settled_now[idx], run.window[idx], np.nan)
            else:
                self.values[name][gid] = getattr(run, name)[idx]
        for a, b in zip(self.y, run.y, strict=True):
            a[gid] = b[idx]
        self.settled[gid] = run.settled_now[idx]


def _assemble(params: Sequence[CatapultParams], o: _Outputs, to_separation: bool = False) -> BatchResult:
    """The BatchResult from the raw values: ``stepper.launch_result`` elementwise.

    ``to_separation``: the runs stopped at separation, so the braking fields are NaN.
    """
    v = o.values
    uav = np.array([p.uav.mass for p in params])
    m = np.array([p.trolley.mass for p in params])
    mp = np.array([p.cylinder.piston_mass for p in params])
    leaked, w_gas, w_thrust, w_fric, w_drag, w_grav = o.y[4:10]
    v_end = o.y[1]
    sep = ~np.isnan(v["sep_v"])
    ke = np.where(sep, 0.5 * uav * v["sep_v"] ** 2 + 0.5 * m * v_end**2, 0.5 * (uav + m) * v_end**2)
    if np.any(mp > 0.0):
        sin_b = np.empty(len(params))
        for geometry in {p.solver.geometry for p in params}:
            rows = np.array([p.solver.geometry == geometry for p in params])
            r = np.array([params[i].pulley_radius for i in np.nonzero(rows)[0]])
            h = np.array([params[i].trolley.attach_height for i in np.nonzero(rows)[0]])
            x = np.array([params[i].trolley.start_distance for i in np.nonzero(rows)[0]]) - o.y[0][rows]
            sin_b[rows] = cable(x, r, h, geometry, ARRAY).sin_beta
        ke = np.where(mp > 0.0, ke + 0.5 * mp * (v_end * sin_b) ** 2, ke)
    residual = w_gas + w_thrust - ke - w_fric - w_drag - w_grav
    with np.errstate(invalid="ignore", divide="ignore"):
        balance = np.where(w_gas != 0.0, residual / np.where(w_gas != 0.0, w_gas, 1.0), np.nan)
    nan = np.nan
    return BatchResult(
        launch_speed=np.where(sep, v["sep_v"], nan),
        separation_time=np.where(sep, v["sep_t"], nan),
        separation_travel=np.where(sep, v["sep_s"], nan),
        braking_distance=np.where(sep & (not to_separation), np.maximum(v["max_s_after"], v["sep_s"]) - v["sep_s"], nan),
        settle_time=np.where(sep & o.settled, v["settle_start"] - v["sep_t"], nan),
        peak_launch_accel_g=v["launch_accel"] / GRAVITY,
        peak_trolley_decel=np.where(sep & (not to_separation), v["trolley_decel"], nan),
        peak_piston_accel=v["piston_accel"],
        peak_cable_tension=v["tension"],
        pressure_at_separation=np.where(sep, v["sep_p"], nan),
        min_temperature=v["min_temperature"],
        leaked_air_mass=leaked,
        gas_work=w_gas,
        energy_balance_rel=balance,
        propeller_diameter=np.array([p.propeller_diameter for p in params]),
        engine_power=np.array([p.engine_power for p in params]),
        settled=o.settled.copy(),
        separated=sep,
        end_stop_time=v["end_stop"],
    )


def simulate_batch(
    params_list: Sequence[CatapultParams],
    dt: float | None = None,
    until: str = "settled",
    progress: Callable[[int], None] | None = None,
) -> BatchResult:
    """Run many launches at once; element ``i`` agrees with ``simulate(params_list[i], dt)``.

    ``dt`` overrides every ``solver.dt`` (s). ``until="separation"`` stops each launch at the
    end of the step in which the UAV leaves (as ``design.launch_speed`` does): the launch
    fields are final, the braking fields (braking_distance, peak_trolley_decel, settle_time)
    are NaN, and the run-wide extrema and integrals cover release to separation.
    ``progress(k)`` is called with the number of configurations that finished in a step.
    Configurations with different ``solver.method``/``geometry``/``separation``, and leaking or
    not, run in separate groups.
    """
    if until not in UNTIL:
        raise ValueError(f"until = {until!r}: must be one of {' | '.join(UNTIL)}")
    params_list = list(params_list)
    n = len(params_list)
    out = _Outputs(n)
    if n == 0:
        return _assemble(params_list, out)
    dts = np.array([p.solver.dt if dt is None else float(dt) for p in params_list])
    # Leak-free configurations run apart: one leaking member makes a group evaluate the leak for all.
    groups: dict[tuple[str, str, str, bool], list[int]] = {}
    for i, p in enumerate(params_list):
        groups.setdefault((p.solver.method, p.solver.geometry, p.solver.separation, p.cylinder.piston_gap > 0.0), []).append(i)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for idx in groups.values():
            ids = np.asarray(idx)
            _drive([params_list[i] for i in idx], ids, dts[ids], until, out, progress)
    return _assemble(params_list, out, to_separation=until == "separation")


def _drive(params: Sequence[CatapultParams], ids: np.ndarray, dts: np.ndarray, until: str, out: _Outputs, progress) -> None:
    """Run one group through an active set of at most POOL configurations, refilled as they finish."""
    queue = 0

    def fresh(count: int) -> _Run:
        nonlocal queue
        sl = slice(queue, queue + count)
        queue += count
        return _Run(params[sl], ids[sl], dts[sl], until)

    def finish(r: _Run, idx: np.ndarray) -> None:
        if idx.size:
            out.collect(r, idx)
            r.live[idx] = False
            if progress is not None:
                progress(int(idx.size))

    run = fresh(min(POOL, len(params)))
    finish(run, run.finished_at_release())
    while True:
        n_live = int(run.live.sum())
        if n_live == 0 or len(run.live) - n_live >= COMPACT_FRACTION * len(run.live):
            run.compact()
            while queue < len(params) and (n_live == 0 or POOL - n_live >= COMPACT_FRACTION * POOL):
                new = fresh(min(POOL - n_live, len(params) - queue))
                finish(new, new.finished_at_release())
                run.admit(new)
                n_live = int(run.live.sum())
            if n_live == 0:
                return
        finish(run, run.step())


# --- inverse design -----------------------------------------------------------------------


@dataclass(frozen=True)
class DesignBatch:
    """Charge pressures for a target launch speed, per configuration (NaN: out of reach)."""

    charge_pressure_gauge: np.ndarray  #: Pa
    launch_speed: np.ndarray  #: m/s at that pressure
    reachable: np.ndarray  #: bool: the target is reached at receiver.max_pressure_gauge
    params: tuple[CatapultParams, ...]  #: the inputs with the pressure applied (unchanged when unreachable)


def _speeds(params_list: Sequence[CatapultParams], gauges: np.ndarray) -> np.ndarray:
    """Launch speed at each gauge pressure, m/s (0 if the UAV never leaves, as design.launch_speed)."""
    res = simulate_batch([with_pressure(p, g) for p, g in zip(params_list, gauges, strict=True)], until="separation")
    return np.where(res.separated, res.launch_speed, 0.0)


def design_batch(
    params_list: Sequence[CatapultParams],
    target_speed,
    xtol: float = 1.0,
    max_iter: int = 100,
    progress: Callable[[int], None] | None = None,
) -> DesignBatch:
    """Charge pressure (Pa gauge, to ``xtol`` Pa) giving ``target_speed`` (m/s, scalar or per config).

    Vectorised Illinois (regula falsi) on [design.LOWEST_PRESSURE, receiver.max_pressure_gauge],
    each iteration one batch run to separation of the configurations not yet converged.
    The scalar counterpart is ``design.design_pressure`` (which raises where this gives NaN).
    ``progress(k)`` is called with the number of configurations settled (solved or out of reach) per iteration.
    """
    params_list = list(params_list)
    n = len(params_list)
    target = np.broadcast_to(np.asarray(target_speed, dtype=float), (n,)).copy()
    if not np.all(target > 0.0):
        raise ValueError(f"target speed {target[~(target > 0.0)][0]!r} m/s: must be > 0")
    lo = np.full(n, LOWEST_PRESSURE)
    hi = np.array([p.receiver.max_pressure_gauge for p in params_list])
    f_hi = _speeds(params_list, hi) - target
    reachable = f_hi >= 0.0
    f_lo = _speeds(params_list, lo) - target
    root = np.where(reachable, hi, np.nan)
    exact = reachable & (f_lo >= 0.0)  # already fast enough at the lowest pressure
    root[exact] = lo[exact]
    todo = np.nonzero(reachable & ~exact & (f_hi != 0.0))[0]
    if progress is not None:
        progress(n - todo.size)
    side = np.zeros(n, dtype=np.int8)
    for _ in range(max_iter):
        if todo.size == 0:
            break
        a, b, fa, fb = lo[todo], hi[todo], f_lo[todo], f_hi[todo]
        x = (a * fb - b * fa) / (fb - fa)
        x = np.where((a < x) & (x < b), x, 0.5 * (a + b))
        fx = _speeds([params_list[i] for i in todo], x) - target[todo]
        below = fx < 0.0  # root above x
        s = side[todo]
        lo[todo] = np.where(below, x, a)
        f_lo[todo] = np.where(below, fx, np.where(s == -1, 0.5 * fa, fa))
        hi[todo] = np.where(below, b, x)
        f_hi[todo] = np.where(below, np.where(s == 1, 0.5 * fb, fb), fx)
        side[todo] = np.where(below, 1, -1)
        root[todo] = x
        hit = fx == 0.0
        conv = hit | (hi[todo] - lo[todo] <= xtol)
        # a converged bracket: report the secant estimate inside it (within xtol of the root)
        est = (lo[todo] * f_hi[todo] - hi[todo] * f_lo[todo]) / (f_hi[todo] - f_lo[todo])
        est = np.where(np.isfinite(est) & (lo[todo] <= est) & (est <= hi[todo]), est, 0.5 * (lo[todo] + hi[todo]))
        root[todo] = np.where(hit, x, np.where(conv, est, x))
        todo = todo[~conv]
        if progress is not None:
            progress(int(conv.sum()))
    designed = tuple(with_pressure(p, g) if ok else p for p, g, ok in zip(params_list, root, reachable, strict=True))
    speeds = np.full(n, np.nan)
    ok = np.nonzero(reachable)[0]
    if ok.size:
        speeds[ok] = _speeds([params_list[i] for i in ok], root[ok])
    return DesignBatch(root, speeds, reachable, designed)


__all__ = ["UNTIL", "BatchResult", "DesignBatch", "design_batch", "simulate_batch"]
