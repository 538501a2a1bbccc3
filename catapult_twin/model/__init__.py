"""The pneumatic catapult model (Khrulev 2023; spec ``shared/spec/model.md``).

Pure Python + numpy (+ scipy for root finding): nothing here imports ROS, MAVLink or MCAP.
numba compiles the offline kernel where it is installed (``compiled.py``, imported by the
offline paths only: the stepper and the arm-time prediction never import it).

Many launches at once (sweeps, Monte Carlo, inverse design), the batch API: ``simulate_batch``
(``batch_run``) runs every configuration as ``simulate(params, series=False)`` does, through
the adaptive kernel (``adaptive``, compiled by ``compiled``) on every core (``offline``), with
results that do not depend on the number of processes; configurations asking for fixed steps
(``dt``, ``solver.method = heun``) run the real-time stepper. ``BatchResult``
(``batch_result``) holds one array per LaunchResult field; ``design_batch``
(``batch_design``) solves the charge pressure per configuration. Root finding, once, for the
events and the designs: ``roots``.
"""

from .batch_design import DesignBatch, design_batch
from .batch_result import BatchResult
from .batch_run import simulate_batch
from .params import (
    CatapultParams,
    CylinderParams,
    EnvironmentParams,
    LauncherParams,
    PulleyParams,
    ReceiverParams,
    SolverParams,
    TrolleyParams,
    UavParams,
)
from .results import RESULT_FIELDS, UNITS, CableBreak, EndStop, LaunchResult, PhysicsFaults, Separation
from .simulate import Run, reference, simulate
from .stepper import ATTACHED, FREE, SETTLED, LaunchStepper, Sample

__all__ = [
    "ATTACHED",
    "FREE",
    "RESULT_FIELDS",
    "SETTLED",
    "UNITS",
    "BatchResult",
    "CableBreak",
    "CatapultParams",
    "CylinderParams",
    "DesignBatch",
    "EndStop",
    "EnvironmentParams",
    "LaunchResult",
    "LaunchStepper",
    "LauncherParams",
    "PhysicsFaults",
    "PulleyParams",
    "ReceiverParams",
    "Run",
    "Sample",
    "Separation",
    "SolverParams",
    "TrolleyParams",
    "UavParams",
    "design_batch",
    "reference",
    "simulate",
    "simulate_batch",
]
