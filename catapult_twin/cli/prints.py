"""Text output of results (kept out of the model)."""

from __future__ import annotations

import math

from ..model.arm import DEFAULT_MIN_SPEED_MARGIN
from ..model.results import UNITS, LaunchResult

#: Display scale for some fields: (factor, unit shown).
_DISPLAY = {"pressure_at_separation": (1e-6, "MPa abs"), "leaked_air_mass": (1e3, "g"), "engine_power": (1e-3, "kW")}


def result_table(result: LaunchResult, run=None) -> str:
    """The LaunchResult as an aligned two-column table, units shown."""
    lines = []
    for name, value in result.to_dict().items():
        factor, unit = _DISPLAY.get(name, (1.0, UNITS[name]))
        if isinstance(value, str):
            text, unit = value, ""
        elif value is None or (isinstance(value, float) and math.isnan(value)):
            text = "—"
        else:
            text = f"{value * factor:.6g}"
        lines.append(f"{name:<24} {text:>14}  {unit}".rstrip())
    if run is not None:
        lines += _notes(result, run)
    return "\n".join(lines)


def _notes(result: LaunchResult, run) -> list[str]:
    """One line on what the outcome means, and on a short speed margin."""
    lines = []
    end = result.outcome
    if end == "no_launch":
        lines.append("warning: no launch: the UAV did not leave the trolley moving forward")
    elif end == "end_stop":
        lines.append(f"warning: piston end-stop impact at t = {run.end_stop.t:.4f} s (x_p = {run.end_stop.x_p:.3f} m)")
    elif end == "rear_stop":
        rs = run.rear_stop
        lines.append(f"warning: the trolley rolled back onto its start buffer at t = {rs.t:.4f} s, v = {rs.v:.2f} m/s")
    elif end == "not_settled":
        lines.append(f"note: the trolley did not settle within solver.t_max = {run.params.solver.t_max:g} s")
    if end != "no_launch" and result.speed_margin < DEFAULT_MIN_SPEED_MARGIN:
        lines.append(f"warning: speed margin {result.speed_margin:.3f} below {DEFAULT_MIN_SPEED_MARGIN:g}: launch speed {result.launch_speed:.2f} m/s, "
                     f"lift-off speed {result.lift_off_speed:.2f} m/s")  # fmt: skip
    return lines
