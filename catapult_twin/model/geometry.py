"""Cable and pulley kinematics (docs/model.md §3, paper eqs. 1-5).

``x`` is the paper's coordinate: horizontal distance of the cable attachment behind the
pulley's vertical tangent, m (positive before the pulley). All functions are pure; as
imported they work on floats, ``vectorised()`` is the same module over numpy arrays
(``backend.variant``), and ``compiled.py`` compiles it with numba.
"""

from __future__ import annotations

import sys
from typing import NamedTuple

from . import backend
from .constants import HALF_PI

_settings = backend.preset(globals(), xp=backend.SCALAR, jit=backend.identity)
xp, jit = _settings["xp"], _settings["jit"]


class Cable(NamedTuple):
    """Cable state at one trolley position."""

    beta: float  #: angle of the free cable from vertical, rad (> 0 before the pulley)
    sin_beta: float  #: -
    cos_beta: float  #: -
    length: float  #: free cable l1 plus cable on the pulley l2, m
    dbeta_dx: float  #: d beta / d x, rad/m


@jit
def cable_exact(x, r, h) -> Cable:
    """Exact tangent geometry: pulley centre at (r, 0), attachment at (x, h).

    beta = arccos(-r/R) - atan2(h, x - r); sin and cos follow algebraically, and
    d(l1 + l2)/dx = sin beta, d beta/dx = cos beta / l1 (docs/model.md §3).
    """
    dx = x - r
    rr = dx * dx + h * h
    l1 = xp.sqrt(rr - r * r)
    sin_b = (dx * l1 + r * h) / rr
    cos_b = (h * l1 - r * dx) / rr
    beta = xp.atan2(sin_b, cos_b)
    return Cable(beta, sin_b, cos_b, l1 + r * (HALF_PI + beta), cos_b / l1)


@jit
def cable_paper(x, r, h) -> Cable:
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


@jit
def cable(x, r, h, geometry="exact") -> Cable:
    """Dispatch on the ``solver.geometry`` option."""
    return cable_paper(x, r, h) if geometry == "paper" else cable_exact(x, r, h)


def piston_travel(x, start_distance, r, h, geometry: str = "exact"):
    """Piston travel x_p from its start (rearward positive), m: the cable is inextensible."""
    return cable(start_distance, r, h, geometry).length - cable(x, r, h, geometry).length


def vectorised():
    """This module over numpy arrays (elementwise): ``vectorised().cable(xs, r, h)``."""
    return backend.variant(sys.modules[__name__], __name__ + "_array", xp=backend.ARRAY)
