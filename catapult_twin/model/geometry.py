"""Cable and pulley kinematics (spec §3, paper eqs. 1-5).

``x`` is the paper's coordinate: horizontal distance of the cable attachment behind the
pulley's vertical tangent, m (positive before the pulley). All functions are pure and
work on floats (``xp=SCALAR``) or numpy arrays (``xp=ARRAY``).
"""

from __future__ import annotations

from typing import NamedTuple

from .backend import SCALAR
from .constants import HALF_PI


class Cable(NamedTuple):
    """Cable state at one trolley position."""

    beta: float  #: angle of the free cable from vertical, rad (> 0 before the pulley)
    sin_beta: float  #: -
    cos_beta: float  #: -
    length: float  #: free cable l1 plus cable on the pulley l2, m
    dbeta_dx: float  #: d beta / d x, rad/m


def cable_exact(x, r, h, xp=SCALAR) -> Cable:
    """Exact tangent geometry: pulley centre at (r, 0), attachment at (x, h).

    beta = arccos(-r/R) - atan2(h, x - r); sin and cos follow algebraically, and
    d(l1 + l2)/dx = sin beta, d beta/dx = cos beta / l1 (spec §3).
    """
    dx = x - r
    rr = dx * dx + h * h
    l1 = xp.sqrt(rr - r * r)
    sin_b = (dx * l1 + r * h) / rr
    cos_b = (h * l1 - r * dx) / rr
    beta = xp.atan2(sin_b, cos_b)
    return Cable(beta, sin_b, cos_b, l1 + r * (HALF_PI + beta), cos_b / l1)


def cable_paper(x, r, h, xp=SCALAR) -> Cable:
    """The paper's approximation, eq. 3: tan beta = [x + r (sqrt(1 + (x/h)^2) - 1)] / h.

    The cable length follows the paper's eqs. 4-5, l1 = (h - r sin beta) / cos beta.
    """
    root = xp.sqrt(1.0 + (x / h) ** 2)
    tan_b = (x + r * (root - 1.0)) / h
    beta = xp.atan(tan_b)
    cos_b = 1.0 / xp.sqrt(1.0 + tan_b * tan_b)
    sin_b = tan_b * cos_b
    l1 = (h - r * sin_b) / cos_b
    dtan_dx = (1.0 + r * x / (h * h * root)) / h
    return Cable(beta, sin_b, cos_b, l1 + r * (HALF_PI + beta), cos_b * cos_b * dtan_dx)


def cable(x, r, h, geometry: str = "exact", xp=SCALAR) -> Cable:
    """Dispatch on the ``solver.geometry`` option."""
    return cable_paper(x, r, h, xp) if geometry == "paper" else cable_exact(x, r, h, xp)


def piston_travel(x, start_distance, r, h, geometry: str = "exact", xp=SCALAR):
    """Piston travel x_p from its start (rearward positive), m: the cable is inextensible."""
    return cable(start_distance, r, h, geometry, xp).length - cable(x, r, h, geometry, xp).length
