"""The offline run: one launch to completion, with its time series (RocketPy-style Flight)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dynamics import Derived
from .params import CatapultParams
from .results import EndStop, LaunchResult, RearStop, Separation
from .stepper import ATTACHED, LaunchStepper, Sample

#: Columns of the time series: t, attached (0/1), every Derived field, leaked, gas_work.
SERIES_FIELDS = ("t", "attached", *Derived._fields, "leaked", "gas_work")


@dataclass(frozen=True)
class Run:
    """An offline launch: the LaunchResult, the events and the time series (dict of arrays, SI)."""

    params: CatapultParams
    result: LaunchResult
    separation: Separation | None
    end_stop: EndStop | None
    settled: bool  #: the trolley settled (spec §8) before solver.t_max (not at the rear stop)
    series: dict[str, np.ndarray]
    rear_stop: RearStop | None = None


def _row(sample: Sample) -> tuple:
    return (sample.t, 1.0 if sample.phase == ATTACHED else 0.0, *sample.d, sample.leaked, sample.gas_work)


def simulate(params: CatapultParams, dt: float | None = None, series: bool = True) -> Run:
    """Run one launch from release to settling (or ``solver.t_max``).

    ``dt`` overrides ``solver.dt`` (s); ``series=False`` skips the time series (faster).
    """
    stepper = LaunchStepper(params, dt)
    rows = [_row(stepper.sample)] if series else None
    result = stepper.run(record=(lambda s: rows.append(_row(s))) if series else None)
    if series:
        table = np.array(rows, dtype=float)
        columns = {name: table[:, i] for i, name in enumerate(SERIES_FIELDS)}
    else:
        columns = {}
    return Run(params, result, stepper.separation, stepper.end_stop, stepper.settle_start is not None, columns, stepper.rear_stop)


def reference(params: CatapultParams, refinement: int = 16) -> Run:
    """The reference solution: the same equations at a step ``refinement`` times finer."""
    return simulate(params, dt=params.solver.dt / refinement, series=False)
