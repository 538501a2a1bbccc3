"""Fit model parameters to recorded launches: weighted least squares on the measured channels.

``fit(logs, base, keys)`` runs ``scipy.optimize.least_squares`` (trust region reflective,
bounded by each key's documented range) on the residuals of every log:

- trolley position and speed (``~/joint_states``) and the absolute pressure (``~/pressure``)
  at each sample time, against the offline model's series (``model.simulate``, at
  ``solver.dt``; linear interpolation between its steps);
- the launch speed (``~/launch_speed``) against the model's;
- the release instant: each log gets a time offset (model release minus the log's), fitted,
  with the residual offset / sigma of the release instant (calibration_data).

Each residual is divided by its channel's noise (1 sigma): by default estimated from the
data (the median absolute deviation of second differences, which a smooth signal sampled
densely leaves to the noise: var(y[i+1] - 2 y[i] + y[i-1]) = 6 sigma^2 for white noise),
never below the channel's floor (``NOISE_FLOOR``); then, after a first fit, from the RMS
residual of each sampled channel, floored likewise, and fitted again. ``noise={channel: sigma}``
fixes a channel's sigma instead.

Intervals: the covariance ``s^2 (J^T J)^-1`` of the weighted residuals at the solution
(``s^2`` = reduced chi-square, at least 1), 95 % two-sided with Student's t; correlations
from it. Keys listed in ``per_log`` get one value per log (a charge pressure is set anew for
each launch), the others one value for all.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..model import CatapultParams, simulate
from ..model.config import SCHEMA, ConfigError, build, to_flat
from .calibration_data import LaunchData

#: Sampled channels and their units.
SAMPLED = {"position": "m", "speed": "m/s", "pressure": "Pa"}
#: Every channel: the sampled ones, the launch speed and the release instant.
CHANNELS = {**SAMPLED, "launch_speed": "m/s", "release": "s"}
#: Smallest noise a channel is given, 1 sigma: a sensor's resolution, and what keeps a
#: noise-free record (the twin's joint states are exact) from weighing infinitely.
#: 0.1 mm of travel and 1 mm/s (a trolley encoder), 100 Pa (0.01 % of a 1 MPa transducer),
#: 0.01 m/s of launch speed.
NOISE_FLOOR = {"position": 1e-4, "speed": 1e-3, "pressure": 100.0, "launch_speed": 0.01}
#: Two keys with a correlation at least this large cannot be told apart by these launches.
CORRELATION_WARNING = 0.95
#: Confidence level of the intervals.
CONFIDENCE = 0.95
#: Keys fitted per log by default (each launch is charged anew).
PER_LOG_DEFAULT = ("receiver.charge_pressure_gauge",)
#: The model runs this long past the last sample, s (the held tail of the series).
TAIL = 0.05
#: Finite-difference step of the Jacobian, relative (parameters are scaled to ~1).
DIFF_STEP = 1e-6
#: Reweighting passes (noise from the residuals of the previous fit); a pass is skipped when
#: no channel's noise changed by more than REWEIGHT_RATIO (the weights were right already).
PASSES = 2
REWEIGHT_RATIO = 1.5
#: Tolerances (xtol = ftol = gtol of least_squares) of the shorter windows and of the last one,
#: and the most iterations per window.
STAGE_TOL = 1e-6
FINAL_TOL = 1e-8
MAX_ITERATIONS = 100
#: A shorter window's fit that leaves the whole record within this reduced chi-square goes
#: straight to the whole record (the longer windows would only cost time).
JUMP_CHI2 = 10.0


def noise_estimate(y: np.ndarray) -> float:
    """Noise sigma of a densely sampled smooth signal from its second differences (MAD)."""
    if y.size < 5:
        return 0.0
    d2 = y[2:] - 2.0 * y[1:-1] + y[:-2]
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    return 1.4826 * mad / math.sqrt(6.0)


def check_keys(keys: Sequence[str]) -> list[str]:
    """The fitted keys, validated: known, numeric, given once."""
    out = []
    for key in keys:
        key = key.strip()
        if not key:
            continue
        if key not in SCHEMA:
            import difflib

            near = difflib.get_close_matches(key, SCHEMA, n=1)
            raise ConfigError(key, None, f"unknown key{'; did you mean ' + near[0] + '?' if near else ''} (keys: msg_docs/parameters.md)")
        if SCHEMA[key].type is not float:
            raise ConfigError(key, None, f"cannot be fitted: only real-valued keys (this one is {SCHEMA[key].range_text()})")
        if key in out:
            raise ConfigError(key, None, "fitted twice")
        out.append(key)
    if not out:
        raise ConfigError("--fit", None, "give at least one KEY to fit")
    return out


@dataclass(frozen=True)
class Unknown:
    """One fitted number: a key (for one log or all), or a log's release offset."""

    name: str  #: the key, "key[log]" for a per-log key, "release_offset[log]"
    key: str | None  #: None for a release offset
    log: int | None  #: None: shared by every log
    start: float
    scale: float  #: the optimiser works on value / scale
    lo: float
    hi: float
    unit: str


def _bounds(key: str, base: CatapultParams) -> tuple[float, float]:
    meta = SCHEMA[key]
    lo = -math.inf if meta.lo is None else meta.lo
    hi = math.inf if meta.hi is None else meta.hi
    if meta.lo_open:  # open ends: stay a hair inside
        lo += 1e-9 * max(1.0, abs(lo))
    if meta.hi_open:
        hi -= 1e-9 * max(1.0, abs(hi))
    # cross-checks of config.validate that bound a fitted key
    if key == "cylinder.piston_gap":
        hi = min(hi, 0.5 * base.cylinder.bore * (1.0 - 1e-9))
    if key == "receiver.charge_pressure_gauge":
        hi = min(hi, base.receiver.max_pressure_gauge)
    return lo, hi


def unknowns(keys: Sequence[str], per_log: Sequence[str], logs: Sequence[LaunchData], base: CatapultParams) -> list[Unknown]:
    """The fitted numbers, in the optimiser's order."""
    start = to_flat(base)
    out = []
    for key in keys:
        lo, hi = _bounds(key, base)
        x0 = float(start[key])
        scale = abs(x0) if x0 != 0.0 else (1e-3 * (hi - lo) if math.isfinite(hi - lo) else 1.0)
        unit = SCHEMA[key].unit
        if key in per_log and len(logs) > 1:
            out += [Unknown(f"{key}[{lg.path.name}]", key, i, x0, scale, lo, hi, unit) for i, lg in enumerate(logs)]
        else:
            out.append(Unknown(key, key, None, x0, scale, lo, hi, unit))
    for i, lg in enumerate(logs):
        out.append(Unknown(f"release_offset[{lg.path.name}]", None, i, 0.0, lg.release_sigma, -math.inf, math.inf, "s"))
    return out


@dataclass(frozen=True)
class Fit:
    """A finished calibration."""

    unknowns: tuple[Unknown, ...]
    value: np.ndarray  #: fitted values, each unknown's unit
    stderr: np.ndarray  #: 1 sigma
    interval: np.ndarray  #: (n, 2) 95 % interval
    correlation: np.ndarray  #: (n, n)
    noise: list[dict[str, float]]  #: per log: channel -> sigma used
    rms: list[dict[str, float]]  #: per log: channel -> RMS residual (unit of the channel)
    residuals: list[dict[str, np.ndarray]]  #: per log, model - data
    model: list[_Model]
    logs: tuple[LaunchData, ...]
    base: CatapultParams
    chi2_reduced: float
    evaluations: int
    status: str  #: least_squares' message
    warnings: tuple[str, ...]

    def params(self, log_i: int = 0) -> CatapultParams:
        """The configuration with the fitted values (per-log keys: those of log ``log_i``)."""
        return build({u.key: float(v) for u, v in zip(self.unknowns, self.value, strict=True) if u.key is not None and u.log in (None, log_i)}, self.base)


@dataclass
class _Model:
    """The model of one log at one parameter vector: its series at the sample times."""

    position: np.ndarray
    speed: np.ndarray
    pressure: np.ndarray
    launch_speed: float


def params_for(log_i: int, theta: np.ndarray, unknowns_: Sequence[Unknown], base: CatapultParams, until: float | None = None) -> CatapultParams:
    """The configuration of log ``log_i`` at ``theta``; the run stops ``TAIL`` past ``until`` (s)."""
    values = {u.key: float(v) for u, v in zip(unknowns_, theta, strict=True) if u.key is not None and u.log in (None, log_i)}
    params = build(values, base)
    if until is None:
        return params
    return replace(params, solver=replace(params.solver, t_max=min(params.solver.t_max, until + TAIL)))


def model_at(run, data: LaunchData, offset: float, window: float = math.inf) -> _Model:
    """The model's channels (``run``: a ``model.Run`` with series) at the data's sample times up
    to ``window`` s, model time = log time - offset (linear interpolation, the ends held)."""
    t = run.series["t"]

    def at(series, name: str) -> np.ndarray:
        ts = series.t[series.t <= window]
        return np.interp(ts - offset, t, run.series[name])

    speed = run.result.launch_speed
    return _Model(at(data.position, "s"), at(data.speed, "v"), at(data.pressure, "p"), 0.0 if math.isnan(speed) else float(speed))


def raw_residuals(m: _Model, data: LaunchData, offset: float) -> dict[str, np.ndarray]:
    """Model minus measurement per channel, in the channel's unit."""
    return {
        "position": m.position - data.position.y[: m.position.size],
        "speed": m.speed - data.speed.y[: m.speed.size],
        "pressure": m.pressure - data.pressure.y[: m.pressure.size],
        "launch_speed": np.array([m.launch_speed - data.launch_speed]),
        "release": np.array([offset]),
    }


def windows(logs: Sequence[LaunchData]) -> list[float]:
    """The fit's growing time windows, s after release: twice the time of the fastest measured
    sample (about the separation), doubling up to the longest record.

    The braking oscillation after separation makes the full record's residual wavy in the
    parameters (a wrong friction shifts every later cycle): fitted on the launch first, each
    longer window starts close enough to the truth to stay in its valley.
    """
    first = max(2.0 * float(lg.speed.t[np.argmax(lg.speed.y)]) for lg in logs)
    end = max(lg.end_t for lg in logs)
    out = []
    w = max(first, 1e-3)
    while w < end:
        out.append(w)
        w *= 2.0
    return [*out, end]


class _Problem:
    """The weighted residuals and their Jacobian; one simulation per log and parameter vector.

    The Jacobian is forward differences: a key column re-simulates the logs the key belongs
    to; a release offset column only re-interpolates its log's run (no simulation).
    """

    def __init__(self, logs, unk, base, scale, sigmas, progress):
        self.logs, self.unk, self.base, self.scale, self.sigmas = logs, unk, base, scale, sigmas
        self.progress = progress
        self.window = math.inf
        self.evaluations = 0
        self.offset_index = {u.log: j for j, u in enumerate(unk) if u.key is None}
        self._cache: dict[tuple, Any] = {}

    def _run(self, i: int, u: np.ndarray):
        theta = u * self.scale
        mine = tuple(float(theta[j]) for j, x in enumerate(self.unk) if x.key is not None and x.log in (None, i))
        key = (i, mine, self.window)
        run = self._cache.get(key)
        if run is None:
            until = min(self.window, self.logs[i].end_t)
            run = simulate(params_for(i, theta, self.unk, self.base, until), series=True)
            self.evaluations += 1
            if self.progress is not None:
                self.progress(1)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = run
        return run

    def residuals(self, u: np.ndarray) -> list[dict[str, np.ndarray]]:
        """Model minus data per log and channel at ``u`` (within the window)."""
        out = []
        for i, data in enumerate(self.logs):
            offset = float(u[self.offset_index[i]] * self.scale[self.offset_index[i]])
            out.append(raw_residuals(model_at(self._run(i, u), data, offset, self.window), data, offset))
        return out

    def models(self, u: np.ndarray) -> list[_Model]:
        return [model_at(self._run(i, u), d, float(u[self.offset_index[i]] * self.scale[self.offset_index[i]]), self.window) for i, d in enumerate(self.logs)]

    def weighted(self, u: np.ndarray) -> np.ndarray:
        res = self.residuals(u)
        return np.concatenate([res[i][c] / self.sigmas[i][c] for i in range(len(self.logs)) for c in CHANNELS])

    def jacobian(self, u: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
        f0 = self.weighted(u)
        jac = np.empty((f0.size, u.size))
        for j in range(u.size):
            h = DIFF_STEP * max(1.0, abs(u[j]))
            if u[j] + h > ub[j]:
                h = -h
            up = u.copy()
            up[j] += h
            jac[:, j] = (self.weighted(up) - f0) / h
        return jac


def _fits_whole(problem: _Problem, u: np.ndarray) -> bool:
    """Whether the whole record's weighted residuals at ``u`` are within JUMP_CHI2 (reduced chi-square)."""
    window, problem.window = problem.window, math.inf
    try:
        r = problem.weighted(u)
    finally:
        problem.window = window
    return float(r @ r) / max(1, r.size - u.size) <= JUMP_CHI2


def fit(
    logs: Sequence[LaunchData],
    base: CatapultParams,
    keys: Sequence[str],
    per_log: Sequence[str] = PER_LOG_DEFAULT,
    noise: dict[str, float] | None = None,
    progress: Callable[[int], None] | None = None,
) -> Fit:
    """Fit ``keys`` to ``logs``, starting from their values in ``base`` (see the module doc)."""
    from scipy.optimize import least_squares
    from scipy.stats import t as student_t

    keys = check_keys(keys)
    noise = dict(noise or {})
    for channel, sigma in noise.items():
        if channel not in NOISE_FLOOR:
            raise ConfigError("--noise", channel, f"unknown channel: one of {' | '.join(NOISE_FLOOR)}")
        if not (math.isfinite(sigma) and sigma > 0.0):
            raise ConfigError(f"--noise {channel}", sigma, "must be a noise sigma > 0")
    logs = tuple(logs)
    unk = unknowns(keys, per_log, logs, base)
    scale = np.array([u.scale for u in unk])
    for u in unk:
        if not (u.lo <= u.start <= u.hi):
            raise ConfigError(u.key or u.name, u.start, f"start value outside the fitted range [{u.lo:g}, {u.hi:g}]")
    u0 = np.array([u.start for u in unk]) / scale
    lb = np.array([u.lo for u in unk]) / scale
    ub = np.array([u.hi for u in unk]) / scale

    sigmas = []
    for data in logs:
        est = {"position": noise_estimate(data.position.y), "speed": noise_estimate(data.speed.y),
               "pressure": noise_estimate(data.pressure.y), "launch_speed": 0.0}  # fmt: skip
        sig = {c: noise.get(c, max(NOISE_FLOOR[c], est[c])) for c in NOISE_FLOOR}
        sig["release"] = data.release_sigma
        sigmas.append(sig)
    problem = _Problem(logs, unk, base, scale, sigmas, progress)

    def solve(u_start: np.ndarray, tol: float):
        return least_squares(
            problem.weighted, u_start, jac=lambda u: problem.jacobian(u, lb, ub), bounds=(lb, ub),
            x_scale=1.0, xtol=tol, ftol=tol, gtol=tol, max_nfev=MAX_ITERATIONS,
        )  # fmt: skip

    result = None
    stages = windows(logs)
    for k, window in enumerate(stages):  # continuation: the launch first, then ever more of the braking
        problem.window = window if k + 1 < len(stages) else math.inf
        result = solve(u0, STAGE_TOL if k + 1 < len(stages) else FINAL_TOL)
        u0 = result.x
        if k + 2 < len(stages) and _fits_whole(problem, u0):
            problem.window = math.inf  # the whole record is within its noise already: straight to the last window
            result = solve(u0, FINAL_TOL)
            u0 = result.x
            break
    for _ in range(PASSES - 1):  # reweight: each sampled channel's noise from its residuals
        res = problem.residuals(u0)
        changed = False
        for i in range(len(logs)):
            for c in SAMPLED:
                if c not in noise:
                    new = max(NOISE_FLOOR[c], float(np.sqrt(np.mean(res[i][c] ** 2))))
                    changed |= not (1.0 / REWEIGHT_RATIO <= new / sigmas[i][c] <= REWEIGHT_RATIO)
                    sigmas[i][c] = new
        if not changed:
            break
        result = solve(u0, FINAL_TOL)
        u0 = result.x
    res = problem.residuals(result.x)
    models = problem.models(result.x)
    value = result.x * scale
    r = problem.weighted(result.x)
    dof = max(1, r.size - len(unk))
    chi2_red = float(r @ r) / dof
    jac = problem.jacobian(result.x, lb, ub)
    jtj = jac.T @ jac
    warnings = []
    try:
        cov_u = np.linalg.inv(jtj)
    except np.linalg.LinAlgError:
        cov_u = np.linalg.pinv(jtj)
        warnings.append("the fit's Jacobian is singular: some fitted keys do not change the model at all")
    cov = cov_u * max(1.0, chi2_red) * np.outer(scale, scale)
    stderr = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    q = float(student_t.ppf(0.5 + CONFIDENCE / 2.0, dof))
    interval = np.column_stack([value - q * stderr, value + q * stderr])
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(stderr, stderr)
    for a in range(len(unk)):
        for b in range(a + 1, len(unk)):
            if abs(corr[a, b]) >= CORRELATION_WARNING:
                warnings.append(
                    f"{unk[a].name} and {unk[b].name} cannot be told apart by these launches "
                    f"(correlation {corr[a, b]:+.3f}): fix one of them, or add launches that move them differently"
                )
    for j, u in enumerate(unk):
        if u.key is not None and (np.isclose(value[j], u.lo) or np.isclose(value[j], u.hi)):
            warnings.append(f"{u.name} = {value[j]:g} ended on its bound [{u.lo:g}, {u.hi:g}]: the interval means little")
    rms = [{c: float(np.sqrt(np.mean(res[i][c] ** 2))) for c in CHANNELS} for i in range(len(logs))]
    return Fit(tuple(unk), value, stderr, interval, corr, sigmas, rms, res, models, logs, base, chi2_red, problem.evaluations, result.message, tuple(warnings))


def summary(f: Fit) -> dict[str, Any]:
    """The fit as a JSON-ready mapping (NaN as None)."""

    def num(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    return {
        "fitted": [
            {"name": u.name, "key": u.key, "log": None if u.log is None else f.logs[u.log].path.name, "unit": u.unit,
             "start": u.start, "value": num(v), "stderr": num(s), "ci95": [num(lo), num(hi)]}
            for u, v, s, (lo, hi) in zip(f.unknowns, f.value, f.stderr, f.interval, strict=True)
        ],
        "correlation": {"names": [u.name for u in f.unknowns], "matrix": [[num(x) for x in row] for row in f.correlation]},
        "logs": [
            {"file": str(lg.path), "release_from": lg.release_source, "samples": {c: int(getattr(lg, c).t.size) for c in SAMPLED},
             "end_t_s": lg.end_t, "launch_speed": lg.launch_speed, "noise": f.noise[i], "rms": f.rms[i]}
            for i, lg in enumerate(f.logs)
        ],
        "chi2_reduced": f.chi2_reduced,
        "evaluations": f.evaluations,
        "status": f.status,
        "warnings": list(f.warnings),
    }  # fmt: skip


__all__ = ["CHANNELS", "NOISE_FLOOR", "PER_LOG_DEFAULT", "Fit", "Unknown", "check_keys", "fit", "model_at", "noise_estimate", "summary"]
