"""The pneumatic catapult model (Khrulev 2023; the equations, numbered, in ``docs/model.md``).

Imports: pure Python + numpy (+ scipy for root finding and the offline fly-out), nothing of the package outside
``model``; never ROS, MAVLink or MCAP. numba compiles the offline kernel where it is installed
(``compiled``, imported by the offline paths only: the stepper and the arm-time prediction never
import it). The presets are YAML (``config``).

- ``params``, ``config``, ``constants``: frozen parameter dataclasses (SI, each field with unit,
  range, meaning); dotted keys, YAML presets, validation once at load; named constants with sources.
- ``geometry``, ``gas``, ``dynamics``: the equations, once: cable and pulley kinematics
  (docs/model.md §3), the adiabatic gas and the gap leak (§4-§5), forces and the derivative
  (§6-§8: ``rates``, ``derive``).
- ``coefficients``, ``backend``: the numbers the equations use; the math backends and
  ``variant`` (the same source over floats, numpy arrays or numba).
- ``stepper``, ``integrators``: ``LaunchStepper``, the real-time loop's fixed steps (RK4 / Heun),
  events inside the step, settling, faults, and ``launch_result``.
- ``adaptive``, ``dense_output``, ``compiled``, ``build_cache``, ``offline``: the offline kernel
  (Dormand-Prince 5(4), events on the dense output), its continuous extension and the search for
  extremes between samples, its numba build and on-disk cache, rows and worker processes.
- ``simulate``, ``results``, ``arm``: ``simulate()`` (one launch, fast or with its time series),
  ``LaunchResult`` and its ``outcome``, the arm-time prediction and check.
- ``flyout``: the UAV's climb-out after separation (docs/model.md §15): one derivative, its
  real-time stepper ``FlyoutStepper``, the offline ``fly_out`` and the check of the climb law.
- ``roots``: the Illinois root finder, once, for the events and the designs (floats, arrays, numba).
- ``design``: inverse design, the charge for a target launch speed (Illinois on v_target² - v², §13).
- ``batch_run``, ``batch_result``, ``batch_design``: many configurations at once (sweeps, Monte
  Carlo, inverse design), ``simulate_batch``, ``BatchResult``, ``design_batch``; results that do
  not depend on the number of processes.
"""

from .batch_design import DesignBatch, design_batch
from .batch_result import BatchResult
from .batch_run import simulate_batch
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
