"""The pneumatic catapult model (Khrulev 2023; spec ``shared/spec/model.md``).

Pure Python + numpy (+ scipy for root finding and the fly-out): nothing here imports ROS,
MAVLink or MCAP. The UAV's climb-out after separation is ``flyout.py`` (its real-time stepper,
the offline fly-out, the check of the climb law). numba compiles the offline kernel where it is installed (``compiled.py``, imported by the
offline paths only: the stepper and the arm-time prediction never import it).
"""

from .batch import BatchResult, DesignBatch, design_batch, simulate_batch
from .params import (
    CatapultParams,
    CylinderParams,
    EnvironmentParams,
    FlyoutParams,
    LauncherParams,
    PulleyParams,
    ReceiverParams,
    SiteParams,
    SolverParams,
    TrolleyParams,
    UavParams,
)
from .results import FLYOUT_FIELDS, RESULT_FIELDS, UNITS, CableBreak, EndStop, LaunchResult, PhysicsFaults, Separation
from .simulate import Run, reference, simulate
from .stepper import ATTACHED, FREE, SETTLED, LaunchStepper, Sample

__all__ = [
    "ATTACHED",
    "FLYOUT_FIELDS",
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
    "FlyoutParams",
    "LaunchResult",
    "LaunchStepper",
    "LauncherParams",
    "PhysicsFaults",
    "PulleyParams",
    "ReceiverParams",
    "Run",
    "Sample",
    "Separation",
    "SiteParams",
    "SolverParams",
    "TrolleyParams",
    "UavParams",
    "design_batch",
    "reference",
    "simulate",
    "simulate_batch",
]
