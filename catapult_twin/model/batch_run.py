"""``simulate_batch``: many launches at once through active sets of at most ``POOL`` configurations."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .batch_result import BatchResult, Outputs, assemble
from .batch_set import COMPACT_FRACTION, ActiveSet
from .params import CatapultParams

#: ``until`` options of ``simulate_batch``.
UNTIL = ("settled", "separation")

#: Most configurations stepped at once, per group; more wait in a queue and are admitted as
#: others finish. This bounds memory for very large sweeps. Smaller pools were measured slower
#: (bench_batch, 4,000 configs: 2,048 gave 340 launches/s to settling against 455 with one
#: pool): admitted late, configurations stretch the run's tail, where steps cost per call.
POOL = 16384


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
    out = Outputs(n)
    if n == 0:
        return assemble(params_list, out)
    dts = np.array([p.solver.dt if dt is None else float(dt) for p in params_list])
    # Leak-free configurations run apart: one leaking member makes a group evaluate the leak for all.
    groups: dict[tuple[str, str, str, bool], list[int]] = {}
    for i, p in enumerate(params_list):
        groups.setdefault((p.solver.method, p.solver.geometry, p.solver.separation, p.cylinder.piston_gap > 0.0), []).append(i)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for idx in groups.values():
            ids = np.asarray(idx)
            _drive([params_list[i] for i in idx], ids, dts[ids], until, out, progress)
    return assemble(params_list, out, to_separation=until == "separation")


def _drive(params: Sequence[CatapultParams], ids: np.ndarray, dts: np.ndarray, until: str, out: Outputs, progress) -> None:
    """Run one group through an active set of at most POOL configurations, refilled as they finish."""
    queue = 0

    def fresh(count: int) -> ActiveSet:
        nonlocal queue
        sl = slice(queue, queue + count)
        queue += count
        return ActiveSet(params[sl], ids[sl], dts[sl], until)

    def finish(r: ActiveSet, idx: np.ndarray) -> None:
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


__all__ = ["POOL", "UNTIL", "simulate_batch"]
