"""``simulate_batch``: many launches, each exactly as ``simulate(params, series=False)`` runs it."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from . import flyout, offline
from .batch_result import BatchResult, Outputs, assemble
from .params import CatapultParams
from .stepper import ATTACHED, LaunchStepper

#: ``until`` options of ``simulate_batch`` and ``simulate``.
UNTIL = ("settled", "separation")


def uses_adaptive(params: CatapultParams, dt: float | None) -> bool:
    """True when an offline run of ``params`` goes through the adaptive kernel: no explicit
    step ``dt`` asked for and ``solver.method = rk4`` (``heun`` asks for the paper's method)."""
    return dt is None and params.solver.method == "rk4"


def fixed_run(params: CatapultParams, dt: float | None, until: str) -> LaunchStepper:
    """The fixed-step run (the real-time loop's algorithm) to settling or to the separation step."""
    stepper = LaunchStepper(params, dt)
    if until == "settled":
        stepper.run()
        return stepper
    for _ in range(round(params.solver.t_max / stepper.dt)):
        if stepper.phase != ATTACHED:
            break
        stepper.step()
    return stepper


def simulate_batch(
    params_list: Sequence[CatapultParams],
    dt: float | None = None,
    until: str = "settled",
    progress: Callable[[int], None] | None = None,
    workers: int | None = None,
    compiled: bool | None = None,
) -> BatchResult:
    """Run many launches; element ``i`` equals ``simulate(params_list[i], dt, series=False, until=until)``.

    Offline runs go through the adaptive kernel (``adaptive``; compiled by numba where it is
    installed, ``compiled``: None = when available), or with ``dt`` given or
    ``solver.method = heun`` through the fixed-step stepper. ``until="separation"`` stops each
    launch at separation: the launch fields are final, the braking fields (braking_distance,
    peak_trolley_decel, settle_time) are NaN, and the run-wide extrema and integrals cover
    release to separation; with ``flyout.duration > 0`` a run to ``"settled"`` flies the UAV out
    after separation too (the ``flyout_*`` fields, NaN otherwise). ``workers``: processes for the adaptive runs (default every core;
    the results do not depend on it). ``progress(k)`` is called with the number of
    configurations that finished.
    """
    if until not in UNTIL:
        raise ValueError(f"until = {until!r}: must be one of {' | '.join(UNTIL)}")
    params_list = list(params_list)
    n = len(params_list)
    out = Outputs(n)
    fast = np.array([uses_adaptive(p, dt) for p in params_list], dtype=bool)
    idx = np.nonzero(fast)[0]
    if idx.size:
        events, y_end = offline.run_many([params_list[i] for i in idx], until == "separation", compiled, workers, progress)
        out.put_events(idx, events, y_end)
    for i in np.nonzero(~fast)[0]:
        out.put_stepper(int(i), fixed_run(params_list[i], dt, until))
        if progress is not None:
            progress(1)
    result = assemble(params_list, out, to_separation=until == "separation")
    # the climb-outs after separation (flyout.duration > 0), run to "settled" only; none: as before
    cols = flyout.batch_columns(params_list, result) if until == "settled" else None
    return result if cols is None else replace(result, **cols)


__all__ = ["UNTIL", "fixed_run", "simulate_batch", "uses_adaptive"]
