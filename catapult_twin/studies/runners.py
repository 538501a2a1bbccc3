"""Where the chunks of a study run: in this process, in local worker processes, or on a Dask cluster.

A runner maps a module-level function over a list of tasks and returns the results in task
order, whatever order they finish in, so a study's results depend only on its tasks (the
chunks, fixed by ``sampling.CHUNK_SIZE``), never on the runner or the number of workers.

- ``SerialRunner``: one task after the other, here.
- ``ProcessRunner(workers)``: ``concurrent.futures.ProcessPoolExecutor`` with the ``spawn``
  start method (no inherited threads or locks).
- ``DaskRunner(address)``: an existing ``dask.distributed`` scheduler (``tcp://HOST:8786``);
  every worker needs catapult_twin installed (same version). Optional extra:
  ``pip install 'catapult_twin[studies]'``.

A task function takes ``(*task, progress=None)``: the serial runner passes ``progress`` on (a
bar that moves within a chunk); the others call ``progress(len(task[0]))`` as each task ends.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

from ..model.config import ConfigError

#: How to get the optional dependencies of the studies (setup.py extras_require "studies").
INSTALL_HINT = "pip install 'catapult_twin[studies]' (or: pip install dask distributed SALib pyarrow)"

#: Seconds to wait for a Dask scheduler to answer.
DASK_CONNECT_TIMEOUT = 10.0

Progress = Callable[[int], None] | None


def _size(task: Any) -> int:
    try:
        return len(task[0])
    except (TypeError, IndexError, KeyError):
        return 1


class SerialRunner:
    """Every task in this process, in order."""

    name = "serial"

    def map(self, fn: Callable, tasks: Sequence[tuple], progress: Progress = None) -> list:
        return [fn(*task, progress=progress) for task in tasks]

    def close(self) -> None:
        pass


class ProcessRunner:
    """Tasks on ``workers`` local processes (``spawn``); results in task order."""

    def __init__(self, workers: int):
        if workers < 1:
            raise ConfigError("--workers", workers, "must be >= 1")
        self.workers = workers
        self.name = f"{workers} worker processes"

    def map(self, fn: Callable, tasks: Sequence[tuple], progress: Progress = None) -> list:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        if self.workers == 1 or len(tasks) <= 1:
            return SerialRunner().map(fn, tasks, progress)
        out: list = [None] * len(tasks)
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(self.workers, len(tasks)), mp_context=context) as pool:
            futures = {pool.submit(fn, *task): i for i, task in enumerate(tasks)}
            for future in as_completed(futures):
                i = futures[future]
                out[i] = future.result()
                if progress is not None:
                    progress(_size(tasks[i]))
        return out

    def close(self) -> None:
        pass


def dask_client(address: str):
    """A ``distributed.Client`` connected to ``address``; ConfigError (one line) when it cannot be."""
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError("--dask", address, f"needs dask.distributed, which is not installed: {INSTALL_HINT}") from None
    try:
        return Client(address, timeout=DASK_CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError("--dask", address, f"cannot reach the Dask scheduler: {first}") from None


class DaskRunner:
    """Tasks on a Dask cluster (submitted at once, run as the cluster schedules them); results in task order."""

    def __init__(self, address: str):
        self.address = address
        self.client = dask_client(address)
        self.name = f"Dask at {address}"

    def map(self, fn: Callable, tasks: Sequence[tuple], progress: Progress = None) -> list:
        # pure=False: a task is never taken from a cache of another study's results
        futures = [self.client.submit(fn, *task, pure=False) for task in tasks]
        out: list = []
        for task, future in zip(tasks, futures, strict=True):  # in task order (the bar may wait on a slow one)
            out.append(future.result())
            if progress is not None:
                progress(_size(task))
        return out

    def close(self) -> None:
        self.client.close()


def make_runner(workers: int | None = None, dask: str | None = None):
    """The runner the options ask for: ``--dask ADDRESS`` wins over ``--workers N``; neither: serial."""
    if dask:
        return DaskRunner(dask)
    if workers is None or workers == 1:
        return SerialRunner()
    if workers == 0:  # 0 = every core
        workers = os.cpu_count() or 1
    return ProcessRunner(workers)


__all__ = ["INSTALL_HINT", "DaskRunner", "ProcessRunner", "SerialRunner", "dask_client", "make_runner"]
