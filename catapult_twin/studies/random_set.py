"""Random configurations drawn across the documented ranges (the "wide set"), for Monte Carlo,
benchmarks and tests of the offline model.

``wide_set(n, seed)`` draws each configuration independently (uniform unless stated):

| key | range |
|---|---|
| uav.mass | 20-300 kg (wing area scaled 3.8 m^2 * M / 50 kg) |
| receiver.charge_pressure_gauge | 0.3-3.0 MPa |
| receiver.volume | 20-100 L |
| launcher.elevation_deg | 0-30 deg |
| cylinder.piston_gap | none for a quarter, else 0-1 mm |
| trolley.attach_height | 0.15-0.6 m |
| uav.static_thrust_ratio | 0-0.5 |
| cylinder.bore | 50-100 mm |
| pulley.diameter | 0.10-0.20 m |
| trolley.roller_friction, pulley.bearing_friction | 0.02-0.05, 0.001-0.004 |
| environment.ambient_pressure, .temperature, .air_density | 90-105 kPa, 263-313 K, 1.0-1.3 kg/m^3 |
| solver.separation | paper for one in ten, else contact |

The stroke is lengthened where a draw needs more than 4.4 m of piston travel to bring the
trolley to the pulley (docs/model.md §9), so every draw is a valid configuration.
"""

from __future__ import annotations

import numpy as np

from ..model import config
from ..model.geometry import cable
from ..model.params import CatapultParams

#: The distribution, in one line, for the figures printed beside it.
WIDE_SET = (
    "wide: M U(20,300) kg, charge U(0.3,3.0) MPa, receiver U(20,100) L, elevation U(0,30) deg, "
    "gap 0 (1/4) or U(0,1) mm, H U(0.15,0.6) m, k_T U(0,0.5), bore U(50,100) mm, pulley U(0.10,0.20) m, "
    "k_f U(0.02,0.05), k_fp U(0.001,0.004), p0/T0/rho varied, separation=paper 1/10"
)


def wide_set(n: int, seed: int = 1, base: CatapultParams | None = None) -> list[CatapultParams]:
    """``n`` configurations drawn from the wide set (see the module docstring), reproducibly from ``seed``."""
    rng = np.random.default_rng(seed)
    base = base or config.load(config.config_dir() / "paper_50kg.yaml")
    u = rng.uniform
    out = []
    for _ in range(n):
        mass = float(u(20.0, 300.0))
        height = float(u(0.15, 0.6))
        diameter = float(u(0.10, 0.20))
        r = 0.5 * diameter
        # piston travel to bring the trolley from L0 to the pulley (docs/model.md §9)
        travel = cable(base.trolley.start_distance, r, height).length - cable(0.0, r, height).length
        values = {
            "uav.mass": mass,
            "uav.wing_area": 3.8 * mass / 50.0,
            "receiver.charge_pressure_gauge": float(u(0.3e6, 3.0e6)),
            "receiver.volume": float(u(0.020, 0.100)),
            "launcher.elevation_deg": float(u(0.0, 30.0)),
            "cylinder.piston_gap": 0.0 if rng.random() < 0.25 else float(u(0.0, 1.0e-3)),
            "trolley.attach_height": height,
            "uav.static_thrust_ratio": float(u(0.0, 0.5)),
            "cylinder.bore": float(u(0.050, 0.100)),
            "pulley.diameter": diameter,
            "trolley.roller_friction": float(u(0.02, 0.05)),
            "pulley.bearing_friction": float(u(0.001, 0.004)),
            "environment.ambient_pressure": float(u(90e3, 105e3)),
            "environment.temperature": float(u(263.0, 313.0)),
            "environment.air_density": float(u(1.0, 1.3)),
            "solver.separation": "paper" if rng.random() < 0.1 else "contact",
            "cylinder.stroke": max(base.cylinder.stroke, 1.02 * travel),
        }
        out.append(config.build(values, base))
    return out


__all__ = ["WIDE_SET", "wide_set"]
