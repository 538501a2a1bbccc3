"""Parameter sweeps for launcher designers: a grid over one or two dotted keys through the batch API.

``parse_axis("uav.mass=50:250:21")`` reads one axis (validated against ``config.SCHEMA``);
``run_sweep(base, axes)`` runs every grid point (optionally solving each point's charge
pressure for a target launch speed) and ``write_csv`` writes every LaunchResult field.
Plotting lives in ``plots.sweep``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import product
from pathlib import Path

import numpy as np

from ..model import BatchResult, CatapultParams, design_batch, simulate_batch
from ..model.config import SCHEMA, ConfigError, build, unknown_key
from ..model.results import RESULT_FIELDS

#: Most points along one axis, and in a whole grid (memory and time stay reasonable).
MAX_AXIS_POINTS = 1000
MAX_GRID_POINTS = 250_000
#: Most axes of a grid.
MAX_AXES = 2
#: The key a ``--target-speed`` sweep solves for.
PRESSURE_KEY = "receiver.charge_pressure_gauge"


@dataclass(frozen=True)
class Axis:
    """One swept key and its values (SI, the key's unit)."""

    key: str
    values: np.ndarray
    unit: str

    @property
    def label(self) -> str:
        """Axis label with the unit."""
        return self.key if self.unit == "-" else f"{self.key}, {self.unit}"


def _number(key: str, text: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(key, spec, f"{text!r} is not a number; expected {key}=START:STOP:N") from None
    if not math.isfinite(value):
        raise ConfigError(key, spec, f"{text!r} is not a finite number")
    return value


def parse_axis(text: str) -> Axis:
    """``KEY=START:STOP:N`` -> Axis with N evenly spaced values from START to STOP (both included).

    Raises ConfigError naming the key and what is wrong: unknown or non-numeric key, bad
    range syntax, N not a whole number in [1, MAX_AXIS_POINTS], an end outside the key's range.
    """
    key, sep, spec = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(text, None, "expected KEY=START:STOP:N")
    if key not in SCHEMA:
        raise unknown_key(key, spec)
    meta = SCHEMA[key]
    if meta.type not in (int, float):
        raise ConfigError(key, spec, f"cannot sweep a {meta.range_text()} key: only numeric keys")
    parts = spec.split(":")
    if len(parts) != 3:
        raise ConfigError(key, spec, "expected START:STOP:N (two numbers and a point count)")
    start, stop = _number(key, parts[0], spec), _number(key, parts[1], spec)
    try:
        count = int(parts[2])
    except ValueError:
        raise ConfigError(key, spec, f"point count {parts[2]!r} must be a whole number in [1, {MAX_AXIS_POINTS}]") from None
    if not 1 <= count <= MAX_AXIS_POINTS:
        raise ConfigError(key, spec, f"point count {count} must be in [1, {MAX_AXIS_POINTS}]")
    if count == 1 and start != stop:
        raise ConfigError(key, spec, "one point needs START = STOP")
    meta.check(start)  # each end in the key's range (ConfigError names the allowed range)
    meta.check(stop)
    values = np.linspace(start, stop, count)
    if meta.type is int:
        if not np.all(values == np.round(values)):
            raise ConfigError(key, spec, "an integer key needs whole-number grid values (choose N so the step is whole)")
        values = np.round(values)
    return Axis(key, values, meta.unit)


def grid(base: CatapultParams, axes: Sequence[Axis]) -> tuple[np.ndarray, list[CatapultParams]]:
    """Every grid point (row-major: the first axis varies slowest) and its validated parameters."""
    if not 1 <= len(axes) <= MAX_AXES:
        raise ConfigError("sweep", len(axes), f"give 1 to {MAX_AXES} KEY=START:STOP:N axes")
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        raise ConfigError(keys[0], None, "the same key is swept twice")
    total = math.prod(len(a.values) for a in axes)
    if total > MAX_GRID_POINTS:
        raise ConfigError("sweep", total, f"grid points, at most {MAX_GRID_POINTS}")
    points = np.array(list(product(*(a.values for a in axes))), dtype=float).reshape(total, len(axes))
    params = []
    for row in points:
        values = {a.key: (int(v) if SCHEMA[a.key].type is int else float(v)) for a, v in zip(axes, row, strict=True)}
        try:
            params.append(build(values, base))
        except ConfigError as exc:
            where = ", ".join(f"{a.key} = {v:g}" for a, v in zip(axes, row, strict=True))
            raise ConfigError(exc.key, exc.value, f"{exc.allowed} (at the sweep point {where})") from None
    return points, params


@dataclass(frozen=True)
class Sweep:
    """A finished sweep: the axes, the grid points and a LaunchResult per point."""

    axes: tuple[Axis, ...]
    points: np.ndarray  #: (n_points, n_axes), SI
    result: BatchResult
    charge_pressure_gauge: np.ndarray | None  #: Pa per point when solved for a target speed (NaN: out of reach)
    target_speed: float | None  #: m/s

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape (len of each axis)."""
        return tuple(len(a.values) for a in self.axes)


def run_sweep(
    base: CatapultParams,
    axes: Sequence[Axis],
    target_speed: float | None = None,
    until: str = "settled",
    progress: Callable[[str, int, int], None] | None = None,
    runner=None,
    workers: int | None = None,
) -> Sweep:
    """Run the grid through the batch API (``workers`` processes, default every core).

    With ``target_speed`` (m/s) each point's charge pressure is first solved (``design_batch``);
    points out of reach at ``receiver.max_pressure_gauge`` get NaN results.
    ``progress(stage, done, total)`` reports configurations finished.
    ``runner`` (studies.runners, e.g. a Dask cluster): the grid runs in chunks of
    ``sampling.CHUNK_SIZE`` points on it, each chunk designed and simulated there.
    """
    axes = tuple(axes)
    if target_speed is not None:
        if not (math.isfinite(target_speed) and target_speed > 0.0):
            raise ConfigError("--target-speed", target_speed, "must be a finite speed > 0 m/s")
        if PRESSURE_KEY in (a.key for a in axes):
            raise ConfigError(PRESSURE_KEY, None, "cannot be swept with --target-speed (it is what is solved for)")
    points, params = grid(base, axes)
    n = len(params)
    if runner is not None:
        return _run_chunked(axes, points, params, target_speed, until, progress, runner)

    def reporter(stage: str):
        if progress is None:
            return None
        count = [0]

        def report(k: int) -> None:
            count[0] += k
            progress(stage, count[0], n)

        return report

    pressure = None
    if target_speed is not None:
        design = design_batch(params, target_speed, progress=reporter("design"), workers=workers)
        pressure = design.charge_pressure_gauge
        run_idx = np.nonzero(design.reachable)[0]
        params = [design.params[i] for i in run_idx]
    else:
        run_idx = np.arange(n)
    res = simulate_batch(params, until=until, progress=reporter("simulate"), workers=workers)
    if len(run_idx) < n:
        res = _expand(res, run_idx, n)
    return Sweep(axes, points, res, pressure, target_speed)


def sweep_chunk(params: Sequence[CatapultParams], target_speed: float | None, until: str, progress=None) -> tuple[np.ndarray | None, BatchResult]:
    """One chunk of a sweep (a module-level function: workers import it by name): the solved
    pressures (None without a target speed) and the results, NaN where out of reach."""
    params = list(params)
    if target_speed is None:
        return None, simulate_batch(params, until=until, progress=progress)
    design = design_batch(params, target_speed)
    run_idx = np.nonzero(design.reachable)[0]
    res = simulate_batch([design.params[i] for i in run_idx], until=until, progress=progress)
    return design.charge_pressure_gauge, (_expand(res, run_idx, len(params)) if len(run_idx) < len(params) else res)


def _run_chunked(axes, points, params, target_speed, until, progress, runner) -> Sweep:
    from .montecarlo import concat
    from .sampling import CHUNK_SIZE

    n = len(params)
    done = [0]

    def report(k: int) -> None:
        done[0] += k
        if progress is not None:
            progress("simulate", done[0], n)

    tasks = [(params[lo : lo + CHUNK_SIZE], target_speed, until) for lo in range(0, n, CHUNK_SIZE)]
    parts = runner.map(sweep_chunk, tasks, report)
    pressure = None if target_speed is None else np.concatenate([p for p, _ in parts])
    return Sweep(tuple(axes), points, concat([r for _, r in parts]), pressure, target_speed)


def _expand(res: BatchResult, idx: np.ndarray, n: int) -> BatchResult:
    """A BatchResult over ``n`` points from one over the points ``idx`` (NaN / False / "" elsewhere)."""
    values = {}
    for name in res.__dataclass_fields__:
        col = getattr(res, name)
        if col.dtype == bool:
            full = np.zeros(n, dtype=bool)
        elif col.dtype.kind == "U":  # outcome: empty where not run
            full = np.full(n, "", dtype=col.dtype)
        else:
            full = np.full(n, np.nan)
        full[idx] = col
        values[name] = full
    return BatchResult(**values)


def columns(sweep: Sweep) -> dict[str, np.ndarray]:
    """Every CSV column: the axis values, the solved pressure, every LaunchResult field, flags."""
    cols = {a.key: sweep.points[:, i] for i, a in enumerate(sweep.axes)}
    if sweep.charge_pressure_gauge is not None:
        cols[PRESSURE_KEY] = sweep.charge_pressure_gauge
    cols.update(sweep.result.columns())
    cols["settled"] = sweep.result.settled
    cols["separated"] = sweep.result.separated
    return cols


def write_csv(sweep: Sweep, path: str | Path) -> Path:
    """CSV with a header row of column names (units in msg_docs / UNITS); NaN written as ``nan``,
    ``outcome`` as its name (empty for a point out of reach with ``--target-speed``)."""
    path = Path(path)
    cols = columns(sweep)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for i in range(len(sweep.points)):
            row = []
            for v in cols.values():
                x = v[i]
                if v.dtype == bool:
                    row.append(str(bool(x)).lower())
                elif v.dtype.kind == "U":
                    row.append(str(x))
                else:
                    row.append(repr(float(x)))
            w.writerow(row)
    return path


__all__ = ["RESULT_FIELDS", "Axis", "Sweep", "columns", "grid", "parse_axis", "run_sweep", "write_csv"]
