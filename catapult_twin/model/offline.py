"""Offline launches through the adaptive kernel: one or many, compiled or not, on one or more cores.

``run_many`` turns configurations into rows of coefficients, runs ``adaptive.run_rows`` over
them (the numba-compiled kernel where numba is installed, else the same code interpreted)
and returns the raw events and final states; ``batch_result.assemble`` turns those into
LaunchResults. With ``workers`` > 1 the rows are cut into contiguous chunks run by worker
processes; every row is computed by the same code whatever the chunking, so the results
are identical to a serial run, bit for bit.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

import numpy as np

from . import adaptive
from .coefficients import Coefficients, coefficients
from .params import CatapultParams
from .stepper import initial_state

#: Relative tolerance after separation: the braking swings need less than the launch. On the
#: wide set 1e-7 let one leaking run's braking distance (its largest travel, reached 5 s in as the
#: gas drained) stray 6e-5 from the reference; 5e-8 keeps it within 6e-6 (7 % more evaluations).
RTOL_FREE = 5.0e-8

#: Fewest configurations per worker process worth a pool (a fork, a pickle of the rows and
#: of the results cost about 10-30 ms); smaller batches run in this process.
MIN_PER_WORKER = 64

#: Rows per chunk reported to ``progress`` (and per task of a worker).
CHUNK = 256


def default_workers() -> int:
    """All the cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def kernel_module(compiled: bool | None = None):
    """The module whose ``run``/``run_rows`` to call: the compiled variant of ``adaptive`` when
    ``compiled`` (None: when numba is available), else ``adaptive`` itself (interpreted)."""
    if compiled is False:
        return adaptive
    from . import compiled as jit

    if compiled is None and not jit.available():
        return adaptive
    return jit.module()


def coefficient_rows(coeffs: Sequence[Coefficients]) -> np.ndarray:
    """The coefficients as an (n, fields) float array: column ``coefficients.COLUMN.<field>`` holds the field."""
    return np.array([tuple(float(v) for v in c) for c in coeffs], dtype=float).reshape(len(coeffs), len(Coefficients._fields))


def _run_chunk(module_name: str, rows, y0s, t_max, until_separation, rtol, rtol_free):
    import importlib

    module = importlib.import_module(module_name) if module_name == adaptive.__name__ else kernel_module(True)
    n = rows.shape[0]
    events = np.empty((n, len(adaptive.EVENT_FIELDS)))
    y_end = np.empty((n, 10))
    module.run_rows(rows, y0s, t_max, until_separation, rtol, rtol_free, events, y_end)
    return events, y_end


def run_many(
    params_list: Sequence[CatapultParams],
    until_separation: bool,
    compiled: bool | None = None,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
    rtol: float = adaptive.RTOL,
    rtol_free: float = RTOL_FREE,
) -> tuple[np.ndarray, np.ndarray]:
    """Every configuration through the kernel: ``(events, y_end)``, (n, len(EVENT_FIELDS)) and (n, 10).

    ``workers``: processes (default: every core; 1: this process; a batch too small for a
    pool runs here). ``progress(k)`` is called with the number of configurations finished.
    """
    n = len(params_list)
    events = np.empty((n, len(adaptive.EVENT_FIELDS)))
    y_end = np.empty((n, 10))
    if n == 0:
        return events, y_end
    rows = coefficient_rows([coefficients(p) for p in params_list])
    y0s = np.array([initial_state(p) for p in params_list], dtype=float)
    t_max = np.array([p.solver.t_max for p in params_list], dtype=float)
    module = kernel_module(compiled)
    workers = default_workers() if workers is None else max(1, int(workers))
    workers = min(workers, n // MIN_PER_WORKER) or 1
    chunks = [slice(lo, min(lo + CHUNK, n)) for lo in range(0, n, CHUNK)]
    if workers == 1:
        for sl in chunks:
            module.run_rows(rows[sl], y0s[sl], t_max[sl], until_separation, rtol, rtol_free, events[sl], y_end[sl])
            if progress is not None:
                progress(sl.stop - sl.start)
        return events, y_end
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # fork: the workers inherit the loaded (and compiled) kernel; spawn where there is no fork
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    ctx = multiprocessing.get_context(method)
    name = module.__name__
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [
            (sl, pool.submit(_run_chunk, name, rows[sl], y0s[sl], t_max[sl], until_separation, rtol, rtol_free))
            for sl in chunks
        ]
        for sl, fut in futures:
            ev, ye = fut.result()
            events[sl], y_end[sl] = ev, ye
            if progress is not None:
                progress(sl.stop - sl.start)
    return events, y_end


__all__ = ["CHUNK", "MIN_PER_WORKER", "RTOL_FREE", "coefficient_rows", "default_workers", "kernel_module", "run_many"]


def warm() -> float:
    """Compile (or load from the cache) every kernel entry the offline paths call; wall s taken."""
    import time

    import numpy as np

    from . import adaptive
    from . import compiled as jit
    from .coefficients import coefficients
    from .params import CatapultParams
    from .stepper import initial_state

    start = time.perf_counter()
    p = CatapultParams()
    mod = jit.module()
    c = coefficients(p)
    mod.run(c, initial_state(p), 0.01, True, adaptive.RTOL, RTOL_FREE)
    rows = coefficient_rows([c])
    events, y_end = np.empty((1, len(adaptive.EVENT_FIELDS))), np.empty((1, 10))
    mod.run_rows(rows, np.array([initial_state(p)]), np.array([0.01]), True, adaptive.RTOL, RTOL_FREE, events, y_end)
    return time.perf_counter() - start
