"""The residuals a calibration minimises: the fitted numbers, the model at the sample times, the Jacobian.

``Residuals`` runs the offline model once per log and parameter vector (cached) and compares
it with the measured channels (``calibration_data``) inside a time window; see ``calibrate``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..model import CatapultParams, simulate
from ..model.config import SCHEMA, build, to_flat
from .calibration_data import LaunchData

#: Every channel of the residuals and its unit: the sampled ones, the launch speed, the release instant.
SAMPLED = {"position": "m", "speed": "m/s", "pressure": "Pa"}
CHANNELS = {**SAMPLED, "launch_speed": "m/s", "release": "s"}
#: The model runs this long past the window (the held tail of the series), s.
TAIL = 0.05
#: Finite-difference step of the Jacobian, relative (parameters are scaled to ~1).
DIFF_STEP = 1e-6
#: Model runs kept (per log and parameter vector) for the Jacobian's reuse.
CACHE = 64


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


@dataclass
class Model:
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


def model_at(run, data: LaunchData, offset: float, window: float = math.inf) -> Model:
    """The model's channels (``run``: a ``model.Run`` with series) at the data's sample times up
    to ``window`` s, model time = log time - offset (linear interpolation, the ends held)."""
    t = run.series["t"]

    def at(series, name: str) -> np.ndarray:
        ts = series.t[series.t <= window]
        return np.interp(ts - offset, t, run.series[name])

    speed = run.result.launch_speed
    return Model(at(data.position, "s"), at(data.speed, "v"), at(data.pressure, "p"), 0.0 if math.isnan(speed) else float(speed))


def raw_residuals(m: Model, data: LaunchData, offset: float) -> dict[str, np.ndarray]:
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


class Residuals:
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
            if len(self._cache) > CACHE:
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

    def models(self, u: np.ndarray) -> list[Model]:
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


__all__ = ["CHANNELS", "SAMPLED", "Model", "Residuals", "Unknown", "model_at", "params_for", "raw_residuals", "unknowns", "windows"]
