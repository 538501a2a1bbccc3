"""Receiver + cylinder gas as one adiabatic volume with leakage (docs/model.md §4-5, paper eqs. 22-32).

The functions take floats (the interpreted stepper and kernel, and numba's compiled variant).
"""

from __future__ import annotations

import math

from . import backend
from .constants import (
    ADIABATIC_INDEX,
    AIR_VISCOSITY,
    CRITICAL_PRESSURE_RATIO,
    LABYRINTH_A0,
    LABYRINTH_B0,
    TURBULENT_REYNOLDS,
    XI_PRIME,
)

_settings = backend.preset(globals(), xp=backend.SCALAR, jit=backend.identity)
xp, jit = _settings["xp"], _settings["jit"]

_K = ADIABATIC_INDEX
#: (2/(k+1))^(1/(k-1)) sqrt(2k/(k+1)): the choked flow function times sqrt(R T) (eq. 30).
_CHOKED = (2.0 / (_K + 1.0)) ** (1.0 / (_K - 1.0)) * math.sqrt(2.0 * _K / (_K + 1.0))
_SUBSONIC = 2.0 * _K / (_K - 1.0)


def minor_loss(labyrinth_grooves: int, groove_width: float, gap: float) -> float:
    """xi_1 + xi_2 of eq. 32 (the Reynolds-independent part of the gap resistance), -."""
    xi_1 = 1.0 + XI_PRIME
    if labyrinth_grooves <= 0 or gap <= 0.0:
        return xi_1
    s_bar = groove_width / gap
    a0 = LABYRINTH_A0[0] * (1.0 - math.exp(-LABYRINTH_A0[1] * s_bar))
    b0 = LABYRINTH_B0[0] * (1.0 - math.exp(-LABYRINTH_B0[1] * s_bar))
    return xi_1 + labyrinth_grooves * (a0 + XI_PRIME * b0)


@jit
def flow_function(p, temperature, p0, gas_constant):
    """psi = mdot / (mu A_g p), s/m: choked above the critical ratio, subsonic below, 0 at p <= p0."""
    rt = gas_constant * temperature
    if p >= CRITICAL_PRESSURE_RATIO * p0:
        return _CHOKED / xp.sqrt(rt)
    ratio = p0 / p
    # ratio^(2/k) - ratio^((k+1)/k) from one power: r^(1/k) squared, and times r
    root_k = ratio ** (1.0 / _K)
    return xp.sqrt(_SUBSONIC / rt * xp.maximum(root_k * root_k - ratio * root_k, 0.0))


@jit
def leak_rate(p, temperature, p0, gas_constant, gap_area, hydraulic_diameter, friction_length, xi_minor):
    """Leak mass flow out of the system through the piston gap, kg/s (eqs. 30-32, docs/model.md §5).

    u = R T psi does not depend on mu, so Re, lambda and mu follow without iteration.
    """
    psi = flow_function(p, temperature, p0, gas_constant)
    # Re = rho_g u d_g / mu_air with rho_g = p/(R T), u = R T psi.
    reynolds = xp.maximum(p * psi * hydraulic_diameter / AIR_VISCOSITY, 1e-9)
    if reynolds >= TURBULENT_REYNOLDS:
        colebrook = 1.8 * xp.log10(reynolds) - 1.64
        friction_factor = 1.0 / (colebrook * colebrook)  # (1.8 lg Re - 1.64)^-2, without a pow() call
    else:
        friction_factor = 64.0 / reynolds
    mu = 1.0 / xp.sqrt(1.0 + xi_minor + friction_factor * friction_length / hydraulic_diameter)
    return mu * gap_area * p * psi


@jit
def gas_rates(p, temperature, volume, volume_rate, mdot, gas_constant):
    """dp/dt, Pa/s and dT/dt, K/s of the adiabatic volume (docs/model.md eqs. 4.3-4.5, paper eq. 29).

    q = dV/dt + R T mdot / p is the volume flow that lowers the pressure.
    """
    q = volume_rate + gas_constant * temperature * mdot / p
    return -_K * p * q / volume, -(_K - 1.0) * temperature * q / volume
