"""Many launches at once, vectorised over numpy arrays (sweeps, Monte Carlo, inverse design).

``simulate_batch`` runs the algorithm of the scalar ``LaunchStepper`` elementwise over a
batch of configurations: the same fixed step ``dt`` with the same number of RK4 substeps
per configuration (substep ``j`` updates configuration ``i`` only while ``j < n_i``), FSAL
reuse of k1, separation located inside the substep by Illinois root finding on the event
function (then the rest of the substep in the free phase), the settling rule of spec §8,
and running extrema over the same samples. It therefore agrees with ``simulate()`` to
rounding (numpy's and ``math``'s elementary functions may differ in the last bit).

The batch runs the fault-free physics (no ``PhysicsFaults``: fault injection belongs to the
node's scalar stepper). RK4 stages are built for the dynamic entries only (``N_DYNAMIC``),
as in the scalar stepper.

Configurations leave the active set as they settle, reach ``solver.t_max`` or (with
``until="separation"``) separate; the arrays are compacted when enough have left, so the
cost per step falls with time.

The code lives in ``batch_run`` (``simulate_batch`` and the pool), ``batch_set`` (the active
set's step), ``batch_result`` (``BatchResult``) and ``batch_design`` (``design_batch``); this
module is their public face.
"""

from .batch_design import DesignBatch, design_batch
from .batch_result import BatchResult
from .batch_run import UNTIL, simulate_batch

__all__ = ["UNTIL", "BatchResult", "DesignBatch", "design_batch", "simulate_batch"]
