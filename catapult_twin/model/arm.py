"""The arm-time prediction and check: will the launch fly, and can the airframe take it?

``predict(params, limits)`` runs the launch to separation through the adaptive kernel,
interpreted (the node must not import numba: ~1 s), and returns the run and the reason to
refuse arming (None: fine). The limits are the node's ``uav.max_accel_g``,
``uav.min_speed_margin``, ``uav.min_launch_speed`` and, off by default, the least height of
the climb-out after separation (``ArmLimits.min_flyout_height``): with it on, the prediction
flies the UAV out too (``flyout.fly_out``, a few ms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from . import flyout
from .params import CatapultParams
from .results import LaunchResult
from .simulate import Run, simulate

#: Kernel tolerance of the arm-time prediction: the launch speed within 5.2e-7 of a run at
#: rtol 1e-13 on 41 configurations of the wide set, in a little over half the evaluations of
#: ``adaptive.RTOL`` (195 against 320 for the 50 kg preset; 1.8 ms interpreted, bench_physics).
RTOL_PREDICTION = 1.0e-8

#: Default least launch speed over lift-off speed, - (docs/model.md eq. 10.5: a catapult launch is usually
#: wanted at >= 1.1, i.e. 10 % above the speed at which the lift carries the weight).
DEFAULT_MIN_SPEED_MARGIN = 1.1

#: Default ceiling on the predicted peak launch acceleration, g (a common limit for
#: catapult-launched fixed-wing UAVs' airframe and avionics; the paper's case peaks at 5.4 g).
DEFAULT_MAX_ACCEL_G = 10.0

#: Default absolute floor on the predicted launch speed, m/s: 0 = off, the margin decides.
DEFAULT_MIN_LAUNCH_SPEED = 0.0

#: Default least predicted height of the fly-out above the separation point, m: -inf = off
#: (no fly-out predicted). 0 refuses any sink below the point where the UAV left the trolley.
DEFAULT_MIN_FLYOUT_HEIGHT = -math.inf


@dataclass(frozen=True)
class ArmLimits:
    """What a predicted launch must meet to be armed."""

    max_accel_g: float = DEFAULT_MAX_ACCEL_G  #: largest peak launch acceleration, g
    min_speed_margin: float = DEFAULT_MIN_SPEED_MARGIN  #: least launch_speed / lift_off_speed, -
    min_launch_speed: float = DEFAULT_MIN_LAUNCH_SPEED  #: least launch speed, m/s (0: off)
    #: least lowest height of the fly-out above the separation point, m (-inf: off)
    min_flyout_height: float = DEFAULT_MIN_FLYOUT_HEIGHT

    @property
    def checks_flyout(self) -> bool:
        """True when the fly-out's height is checked (the prediction then flies it)."""
        return self.min_flyout_height > -math.inf


def arm_check(params: CatapultParams, result: LaunchResult, limits: ArmLimits = ArmLimits()) -> str | None:
    """The reason to refuse arming with the predicted ``result`` of ``params`` (None: fine).

    ``result`` may come from a run stopped at separation. Checked in order: a launch at all
    (separation with a speed > 0), the peak acceleration, the speed margin, the absolute
    launch speed floor, the fly-out's lowest height (when ``limits.checks_flyout`` and
    ``result`` has it). Each reason names the value and the limit's key.
    """
    t_max = params.solver.t_max
    if math.isnan(result.launch_speed):
        return f"predicted no separation within solver.t_max = {t_max:g} s"
    if not result.launch_speed > 0.0:
        return (
            f"predicted no launch: launch speed {result.launch_speed:.2f} m/s at separation is not above 0 m/s "
            "(the UAV leaves the trolley at release: the gas cannot push it ahead)"
        )
    if result.peak_launch_accel_g > limits.max_accel_g:
        return (
            f"predicted peak launch acceleration {result.peak_launch_accel_g:.2f} g exceeds "
            f"uav.max_accel_g = {limits.max_accel_g:g} g"
        )
    if result.speed_margin < limits.min_speed_margin:
        return (
            f"predicted speed margin {result.speed_margin:.3f} (launch speed {result.launch_speed:.2f} m/s over "
            f"lift-off speed {result.lift_off_speed:.2f} m/s) is below uav.min_speed_margin = {limits.min_speed_margin:g}"
        )
    if result.launch_speed < limits.min_launch_speed:
        return (
            f"predicted launch speed {result.launch_speed:.2f} m/s is below "
            f"uav.min_launch_speed = {limits.min_launch_speed:g} m/s"
        )
    if limits.checks_flyout and result.flyout_min_height < limits.min_flyout_height:
        stalled = f", stalled {result.flyout_stall_time:.2f} s after separation" if result.flyout_stalled == 1.0 else ""
        return (
            f"predicted fly-out sinks to {result.flyout_min_height:.2f} m from the separation point{stalled} "
            f"(launch speed {result.launch_speed:.2f} m/s), below uav.min_flyout_height = {limits.min_flyout_height:g} m"
        )
    return None


def predict(params: CatapultParams, limits: ArmLimits = ArmLimits()) -> tuple[Run, str | None]:
    """The launch to separation (interpreted kernel, ~1-2 ms) and the reason to refuse it (None: fine).

    Refused besides ``arm_check``: a piston end-stop impact before separation; the trolley
    rolling back onto its start buffer before separation (no launch; the run ends there).
    With ``limits.checks_flyout`` the UAV is flown out from the predicted separation, for
    ``flyout.duration`` s or, with the fly-out off, ``flyout.check_time`` s (the result's
    ``flyout_*`` fields).
    """
    run = simulate(params, series=False, until="separation", compiled=False, rtol=RTOL_PREDICTION)
    if limits.checks_flyout:
        duration = params.flyout.duration or params.flyout.check_time
        run = replace(run, result=flyout.with_flyout(params, run.result, run.separation, duration))
    if run.end_stop is not None and (run.separation is None or run.end_stop.t <= run.separation.t):
        stroke = params.cylinder.stroke
        return run, (
            f"predicted piston end-stop impact at t = {run.end_stop.t:.3f} s before separation: piston travel "
            f"{run.end_stop.x_p:.3f} m reaches cylinder.stroke = {stroke:g} m at {run.end_stop.v_p:.2f} m/s"
        )
    if run.separation is None and run.rear_stop is not None:  # the run ended there, not at t_max
        return run, (
            f"predicted no launch: the trolley rolls back onto its start buffer (travel below 0 m) at "
            f"t = {run.rear_stop.t:.3f} s, {run.rear_stop.v:.2f} m/s, before separation (the gas cannot hold it "
            f"at launcher.elevation_deg = {params.launcher.elevation_deg:g} deg)"
        )
    return run, arm_check(params, run.result, limits)


__all__ = ["DEFAULT_MAX_ACCEL_G", "DEFAULT_MIN_FLYOUT_HEIGHT", "DEFAULT_MIN_LAUNCH_SPEED", "DEFAULT_MIN_SPEED_MARGIN", "RTOL_PREDICTION", "ArmLimits", "arm_check", "predict"]
