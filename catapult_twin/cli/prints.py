"""Text output of results (kept out of the model)."""

from __future__ import annotations

import math

from ..model.results import UNITS, LaunchResult

#: Display scale for some fields: (factor, unit shown).
_DISPLAY = {"pressure_at_separation": (1e-6, "MPa abs"), "leaked_air_mass": (1e3, "g"), "engine_power": (1e-3, "kW")}


def result_table(result: LaunchResult, run=None) -> str:
    """The LaunchResult as an aligned two-column table, units shown."""
    lines = []
    for name, value in result.to_dict().items():
        factor, unit = _DISPLAY.get(name, (1.0, UNITS[name]))
        text = "—" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value * factor:.6g}"
        lines.append(f"{name:<24} {text:>14}  {unit}")
    if run is not None:
        if not run.settled:
            lines.append(f"note: the trolley did not settle within solver.t_max = {run.params.solver.t_max:g} s")
        if run.end_stop is not None:
            lines.append(f"warning: piston end-stop impact at t = {run.end_stop.t:.4f} s (x_p = {run.end_stop.x_p:.3f} m)")
    return "\n".join(lines)
