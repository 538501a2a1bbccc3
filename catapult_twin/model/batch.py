"""Many launches at once (sweeps, Monte Carlo, inverse design): the batch API.

``simulate_batch`` runs every configuration as ``simulate(params, series=False)`` does: the
adaptive Dormand-Prince kernel (``adaptive``), compiled by numba for the offline paths where
it is installed (``compiled``), on every core (``workers``) with results that do not depend on
the number of processes. Configurations asking for fixed steps (``dt``, ``solver.method =
heun``) run the real-time stepper.

The code lives in ``batch_run`` (``simulate_batch``), ``offline`` (the kernel's rows and the
worker processes), ``batch_result`` (``BatchResult``) and ``batch_design`` (``design_batch``);
this module is their public face.
"""

from .batch_design import DesignBatch, design_batch
from .batch_result import BatchResult
from .batch_run import UNTIL, simulate_batch

__all__ = ["UNTIL", "BatchResult", "DesignBatch", "design_batch", "simulate_batch"]
