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

Continuation: the braking oscillation makes the whole record's residual wavy in the
parameters, so the fit runs on growing windows (``calibration_model.windows``: the launch
first, doubling), each started from the last; once a window's fit explains the whole record
(reduced chi-square <= JUMP_CHI2) it goes straight to the whole record.

Intervals: the covariance ``s^2 (J^T J)^-1`` of the weighted residuals at the solution
(``s^2`` = reduced chi-square, at least 1), 95 % two-sided with Student's t; correlations
from it. Keys listed in ``per_log`` get one value per log (a charge pressure is set anew for
each launch), the others one value for all.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..model import CatapultParams
from ..model.config import SCHEMA, ConfigError, build
from .calibration_data import LaunchData
from .calibration_model import CHANNELS, SAMPLED, Model, Residuals, Unknown, unknowns, windows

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
    model: list[Model]
    logs: tuple[LaunchData, ...]
    base: CatapultParams
    chi2_reduced: float
    evaluations: int
    status: str  #: least_squares' message
    warnings: tuple[str, ...]

    def params(self, log_i: int = 0) -> CatapultParams:
        """The configuration with the fitted values (per-log keys: those of log ``log_i``)."""
        return build({u.key: float(v) for u, v in zip(self.unknowns, self.value, strict=True) if u.key is not None and u.log in (None, log_i)}, self.base)


def _fits_whole(problem: Residuals, u: np.ndarray) -> bool:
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
    problem = Residuals(logs, unk, base, scale, sigmas, progress)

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


__all__ = ["CHANNELS", "NOISE_FLOOR", "PER_LOG_DEFAULT", "SAMPLED", "Fit", "check_keys", "fit", "noise_estimate"]
