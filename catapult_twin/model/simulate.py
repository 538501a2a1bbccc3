"""The offline run: one launch to completion (RocketPy-style Flight), with its time series or fast.

``simulate(params, series=False)`` runs the adaptive Dormand-Prince kernel (``adaptive``;
compiled by numba where installed): the accurate and fast answer. With ``series=True`` (the
time series for plots), an explicit ``dt`` or ``solver.method = heun`` it runs the
fixed-step stepper of the real-time loop and samples every step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from . import flyout, offline
from .adaptive import EVENT_FIELDS, RTOL
from .batch_run import UNTIL, fixed_run, uses_adaptive
from .coefficients import coefficients
from .dynamics import Derived
from .params import CatapultParams
from .results import EndStop, LaunchResult, RearStop, Separation, outcome
from .stepper import ATTACHED, LaunchStepper, Peaks, Sample, initial_state, launch_result

#: Columns of the time series: t, attached (0/1), every Derived field, leaked, gas_work.
SERIES_FIELDS = ("t", "attached", *Derived._fields, "leaked", "gas_work")


@dataclass(frozen=True)
class Run:
    """An offline launch: the LaunchResult, the events and the time series (dict of arrays, SI)."""

    params: CatapultParams
    result: LaunchResult
    separation: Separation | None
    end_stop: EndStop | None
    settled: bool  #: the trolley settled (docs/model.md §9) before solver.t_max (not at the rear stop)
    series: dict[str, np.ndarray]  #: empty unless asked for (fixed steps)
    rear_stop: RearStop | None = None
    stats: dict[str, float] | None = None  #: the adaptive kernel's counts: steps, rejected, evaluations


def _row(sample: Sample) -> tuple:
    return (sample.t, 1.0 if sample.phase == ATTACHED else 0.0, *sample.d, sample.leaked, sample.gas_work)


def _to_separation(result: LaunchResult) -> LaunchResult:
    """A fixed-step result read at separation: what comes after is not known (NaN)."""
    end = outcome(result.launch_speed, False, False, False) if result.outcome != "end_stop" else result.outcome
    return replace(result, braking_distance=math.nan, peak_trolley_decel=math.nan, settle_time=math.nan, outcome=end)


def simulate(
    params: CatapultParams,
    dt: float | None = None,
    series: bool = True,
    until: str = "settled",
    compiled: bool | None = None,
    rtol: float = RTOL,
) -> Run:
    """Run one launch from release to the end of the run (or, ``until="separation"``, to separation).

    ``series=False`` gives the result alone from the adaptive kernel (``compiled``: None = the
    numba-compiled kernel when available, False = interpreted); ``series=True`` (default), an
    explicit ``dt`` (s, overrides ``solver.dt``) or ``solver.method = heun`` run the fixed-step
    stepper and, with ``series``, record every step. ``until="separation"``: the launch fields
    only (braking fields NaN), as ``simulate_batch(until="separation")``. ``rtol``: the
    kernel's tolerance up to separation (``adaptive.RTOL``; after it ``offline.RTOL_FREE``).

    With ``flyout.duration > 0`` a run to ``"settled"`` also flies the UAV out after separation
    (``flyout.fly_out``: the ``flyout_*`` fields); ``until="separation"`` does nothing more than
    before (those fields NaN), as fast as without it.
    """
    run = _simulate(params, dt, series, until, compiled, rtol)
    if until == "settled" and flyout.flies(params, run.separation):
        run = replace(run, result=flyout.with_flyout(params, run.result, run.separation))
    return run


def _simulate(params: CatapultParams, dt: float | None, series: bool, until: str, compiled: bool | None, rtol: float) -> Run:
    """``simulate`` without the fly-out."""
    if until not in UNTIL:
        raise ValueError(f"until = {until!r}: must be one of {' | '.join(UNTIL)}")
    if not series and uses_adaptive(params, dt):
        return _adaptive(params, until, compiled, rtol)
    if until == "separation" and not series:
        st = fixed_run(params, dt, until)
        return Run(params, _to_separation(st.result()), st.separation, st.end_stop, False, {}, st.rear_stop)
    stepper = LaunchStepper(params, dt)
    rows = [_row(stepper.sample)] if series else None
    record = (lambda s: rows.append(_row(s))) if series else None
    if until == "settled":
        result = stepper.run(record=record)
    else:
        for _ in range(round(params.solver.t_max / stepper.dt)):
            if stepper.phase != ATTACHED:
                break
            sample = stepper.step()
            if record is not None:
                record(sample)
        result = _to_separation(stepper.result())
    columns = {}
    if series:
        table = np.array(rows, dtype=float)
        columns = {name: table[:, i] for i, name in enumerate(SERIES_FIELDS)}
    return Run(params, result, stepper.separation, stepper.end_stop, stepper.settle_start is not None, columns, stepper.rear_stop)


def _adaptive(params: CatapultParams, until: str, compiled: bool | None, rtol: float = RTOL) -> Run:
    """One run through the kernel, assembled by the stepper's own ``launch_result`` (scalar)."""
    module = offline.kernel_module(compiled)
    events, y_end = module.run(coefficients(params), initial_state(params), params.solver.t_max, until == "separation", rtol, offline.RTOL_FREE)
    e = dict(zip(EVENT_FIELDS, events, strict=True))
    sep = Separation(e["sep_t"], e["sep_s"], e["sep_v"], e["sep_p"]) if not math.isnan(e["sep_t"]) else None
    end_stop = EndStop(e["end_stop_t"], e["end_stop_xp"], e["end_stop_vp"]) if not math.isnan(e["end_stop_t"]) else None
    rear = RearStop(e["rear_t"], e["rear_v"]) if not math.isnan(e["rear_t"]) else None
    settled = not math.isnan(e["settle_start"])
    peaks = Peaks()
    for name in ("launch_accel", "trolley_decel", "piston_accel", "tension", "min_temperature", "max_s_after"):
        setattr(peaks, name, e[name])
    end = outcome(sep.v if sep else math.nan, end_stop is not None, rear is not None, settled)
    result = launch_result(params, sep, e["settle_start"] if settled else None, peaks, tuple(y_end), e["slack_time"], int(e["slack_intervals"]), end)
    if until == "separation":
        result = _to_separation(result)
    stats = {k: e[k] for k in ("t_end", "steps", "rejected", "evaluations")}
    return Run(params, result, sep, end_stop, settled, {}, rear, stats)


def reference(params: CatapultParams, refinement: int = 16) -> Run:
    """The reference solution: the same equations, fixed RK4 steps ``refinement`` times finer."""
    return simulate(params, dt=params.solver.dt / refinement, series=False)
