"""Inverse design over a batch: the charge pressure giving a target launch speed, per configuration
(vectorised Illinois over ``simulate_batch`` runs to separation; scalar: ``design.design_pressure``)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .batch_run import simulate_batch
from .design import LOWEST_PRESSURE, with_pressure
from .params import CatapultParams


@dataclass(frozen=True)
class DesignBatch:
    """Charge pressures for a target launch speed, per configuration (NaN: out of reach)."""

    charge_pressure_gauge: np.ndarray  #: Pa
    launch_speed: np.ndarray  #: m/s at that pressure
    reachable: np.ndarray  #: bool: the target is reached at receiver.max_pressure_gauge
    params: tuple[CatapultParams, ...]  #: the inputs with the pressure applied (unchanged when unreachable)


def _speeds(params_list: Sequence[CatapultParams], gauges: np.ndarray, workers: int | None = None) -> np.ndarray:
    """Launch speed at each gauge pressure, m/s (0 if the UAV never leaves, as design.launch_speed)."""
    res = simulate_batch([with_pressure(p, g) for p, g in zip(params_list, gauges, strict=True)], until="separation", workers=workers)
    return np.where(res.separated, res.launch_speed, 0.0)


def design_batch(
    params_list: Sequence[CatapultParams],
    target_speed,
    xtol: float = 1.0,
    max_iter: int = 100,
    progress: Callable[[int], None] | None = None,
    workers: int | None = None,
) -> DesignBatch:
    """Charge pressure (Pa gauge, to ``xtol`` Pa) giving ``target_speed`` (m/s, scalar or per config).

    Vectorised Illinois (regula falsi) on [design.LOWEST_PRESSURE, receiver.max_pressure_gauge],
    each iteration one batch run to separation of the configurations not yet converged.
    The scalar counterpart is ``design.design_pressure`` (which raises where this gives NaN).
    ``progress(k)`` is called with the number of configurations settled (solved or out of reach) per iteration.
    ``workers``: processes per batch run (``simulate_batch``).
    """
    params_list = list(params_list)
    n = len(params_list)
    target = np.broadcast_to(np.asarray(target_speed, dtype=float), (n,)).copy()
    if not np.all(target > 0.0):
        raise ValueError(f"target speed {target[~(target > 0.0)][0]!r} m/s: must be > 0")
    lo = np.full(n, LOWEST_PRESSURE)
    hi = np.array([p.receiver.max_pressure_gauge for p in params_list])
    f_hi = _speeds(params_list, hi, workers) - target
    reachable = f_hi >= 0.0
    f_lo = _speeds(params_list, lo, workers) - target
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
        fx = _speeds([params_list[i] for i in todo], x, workers) - target[todo]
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
        speeds[ok] = _speeds([params_list[i] for i in ok], root[ok], workers)
    return DesignBatch(root, speeds, reachable, designed)


__all__ = ["DesignBatch", "design_batch"]
