"""Inverse design over a batch: the charge pressure giving a target launch speed, per configuration
(Illinois, ``roots``, elementwise over ``simulate_batch`` runs to separation; scalar: ``design.design_pressure``)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .batch_run import simulate_batch
from .design import LOWEST_PRESSURE, with_pressure
from .params import CatapultParams
from .roots import vectorised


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

    Illinois (``roots``, elementwise) on the shortfall v_target^2 - v^2 over
    [design.LOWEST_PRESSURE, receiver.max_pressure_gauge], each iteration one batch run to
    separation of the configurations not yet converged.
    The scalar counterpart is ``design.design_pressure`` (which raises where this gives NaN).
    ``progress(k)`` is called with the number of configurations settled (solved or out of reach) per iteration.
    ``workers``: processes per batch run (``simulate_batch``).
    """
    params_list = list(params_list)
    n = len(params_list)
    target = np.broadcast_to(np.asarray(target_speed, dtype=float), (n,)).copy()
    if not np.all(target > 0.0):
        raise ValueError(f"target speed {target[~(target > 0.0)][0]!r} m/s: must be > 0")
    target_sq = target * target

    def shortfall(rows, gauges: np.ndarray) -> np.ndarray:
        """v_target^2 - v^2 at each gauge pressure (as ``design.design_pressure``'s residual)."""
        v = _speeds([params_list[i] for i in rows], gauges, workers)
        return target_sq[rows] - v * v

    every = np.arange(n)
    lo = np.full(n, LOWEST_PRESSURE)
    hi = np.array([p.receiver.max_pressure_gauge for p in params_list])
    g_hi = shortfall(every, hi)
    reachable = g_hi <= 0.0
    g_lo = shortfall(every, lo)
    root = np.where(reachable, hi, np.nan)
    exact = reachable & (g_lo <= 0.0)  # already fast enough at the lowest pressure
    root[exact] = lo[exact]
    todo = np.nonzero(reachable & ~exact & (g_hi != 0.0))[0]
    if progress is not None:
        progress(n - todo.size)
    side = np.zeros(n, dtype=np.int8)
    illinois_point, illinois_update = vectorised().illinois_point, vectorised().illinois_update
    for _ in range(max_iter):
        if todo.size == 0:
            break
        x = illinois_point(lo[todo], hi[todo], g_lo[todo], g_hi[todo])
        gx = shortfall(todo, x)
        lo[todo], hi[todo], g_lo[todo], g_hi[todo], side[todo] = illinois_update(
            lo[todo], hi[todo], g_lo[todo], g_hi[todo], side[todo], x, gx, gx <= 0.0
        )
        hit = gx == 0.0
        conv = hit | (hi[todo] - lo[todo] <= xtol)
        # a converged bracket: report the chord's root inside it (within xtol of the root)
        with np.errstate(invalid="ignore", divide="ignore"):
            est = illinois_point(lo[todo], hi[todo], g_lo[todo], g_hi[todo])
        root[todo] = np.where(hit | ~conv, x, est)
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
