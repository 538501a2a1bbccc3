"""The launcher drawn to scale for ``~/markers``: guides, pulley, cable, trolley, cylinder, piston, UAV. ROS-free.

``scene(params, s, x_p, uav_travel)`` returns the shapes in the frame ``guides``
(msg_docs/topics.md, "~/markers"): x forward along the guides, z up normal to them, y to the
left; the origin on the pulley axis, at the pulley's vertical tangent (the paper's x = 0),
so the pulley centre is at x = -r, the cable attachment at (s - L0, 0, H) and the
cylinder's axis at z = -r, where the cable leaves the pulley's bottom going rearward.
Sizes come from the parameters (L0, H, pulley diameter, bore, dead length, stroke, piston
length, the UAV's effective wing area); the constants below only fill in what the model has no parameter
for (rail section, trolley box, gaps), and say so. ``node/markers.py`` turns the shapes into
a ``visualization_msgs/MarkerArray``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..model import CatapultParams
from ..model.geometry import cable

# --- drawing-only sizes (no model parameter), m -------------------------------------------
RAIL_GAP = 0.30  #: between the two guide rails (y)
RAIL_SECTION = 0.04  #: square section of a rail
GUIDES_REAR = 0.40  #: guides behind the trolley's start position
GUIDES_FRONT = 0.50  #: guides ahead of the pulley's tangent
TROLLEY_BOX = (0.40, 0.34, 0.08)  #: trolley length, width, height; its underside carries the cable at height H
PULLEY_WIDTH = 0.04
CABLE_WIDTH = 0.006
HEAD_GAP = 0.10  #: cable run from the pulley's bottom to the cylinder's front head
CYLINDER_WALL = 0.006  #: radial wall thickness
WING_ASPECT = 7.0  #: UAV wing span^2 / area (span from uav.wing_area)
FUSELAGE_PER_SPAN = 0.75  #: fuselage length / span
FUSELAGE_SLENDERNESS = 0.12  #: fuselage diameter / length
ARC_SEGMENTS = 24  #: cable segments on a half turn of the pulley

GREY, DARK, BLACK = (0.6, 0.6, 0.62, 1.0), (0.25, 0.25, 0.28, 1.0), (0.05, 0.05, 0.05, 1.0)
BLUE, RED, GLASS, ORANGE = (0.15, 0.35, 0.8, 1.0), (0.8, 0.15, 0.1, 1.0), (0.7, 0.75, 0.8, 0.35), (1.0, 0.55, 0.1, 1.0)

#: Axis turns: a cylinder marker's axis is its z; these point it along y or x.
ALONG_Y = (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5))  # +90 deg about x
ALONG_X = (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))  # +90 deg about y
IDENTITY = (0.0, 0.0, 0.0, 1.0)

Vec = tuple[float, float, float]


@dataclass(frozen=True)
class Shape:
    """One marker: a box, a cylinder (axis along its z) or a line strip (``points``)."""

    ns: str
    id: int
    kind: str  #: "cube", "cylinder" or "line_strip"
    position: Vec  #: centre, m (line strips: 0)
    orientation: tuple[float, float, float, float]  #: quaternion x, y, z, w
    scale: Vec  #: size along its own axes, m (line strips: x = line width)
    color: tuple[float, float, float, float]  #: r, g, b, a in 0..1
    points: tuple[Vec, ...] = ()
    visible: bool = True  #: False: remove it (the UAV once it has flown away)


def cable_points(params: CatapultParams, s: float, x_p: float) -> tuple[Vec, ...]:
    """The cable from the trolley around the pulley to the piston, m (a polyline)."""
    r, h, l0 = params.pulley_radius, params.trolley.attach_height, params.trolley.start_distance
    beta = float(cable(l0 - s, r, h, params.solver.geometry).beta)
    cx = -r  # pulley centre (x, z) = (-r, 0)
    pts: list[Vec] = [(s - l0, 0.0, h)]
    # tangent point at angle beta on the pulley, then around its front to the bottom (-pi/2)
    sweep = beta + math.pi / 2
    n = max(2, math.ceil(ARC_SEGMENTS * sweep / math.pi))
    for i in range(n + 1):
        th = beta - sweep * i / n
        pts.append((cx + r * math.cos(th), 0.0, r * math.sin(th)))
    pts.append((piston_face(params, x_p), 0.0, -r))
    return tuple(pts)


def cylinder_front(params: CatapultParams) -> float:
    """x of the cylinder's front head, m."""
    return -params.pulley_radius - HEAD_GAP


def piston_face(params: CatapultParams, x_p: float) -> float:
    """x of the piston's front face (the cable's end), m: the dead length, then x_p rearward."""
    return cylinder_front(params) - params.cylinder.dead_length - x_p


def uav_size(params: CatapultParams) -> tuple[float, float, float, float]:
    """(span, chord, fuselage length, fuselage diameter) of the drawn UAV, m, from its wing area."""
    area = params.wing_area  # the effective area (uav.wing_area 0: scaled with the mass)
    span = math.sqrt(WING_ASPECT * area)
    length = FUSELAGE_PER_SPAN * span
    return span, area / span, length, FUSELAGE_SLENDERNESS * length


def scene(params: CatapultParams, s: float, x_p: float, uav_travel: float | None, uav_lift: float = 0.0) -> list[Shape]:
    """Every shape at trolley travel ``s`` and piston travel ``x_p`` (m); ``uav_travel``: how far
    the UAV has moved from its start along the guides (= s while attached), None once it is out
    of the picture; ``uav_lift``: how far it has risen off the guides' line (its climb-out), m."""
    r, h, l0 = params.pulley_radius, params.trolley.attach_height, params.trolley.start_distance
    cyl = params.cylinder
    shapes: list[Shape] = []
    # guides: two rails from behind the start to ahead of the pulley, their tops at z = H
    rear, front = -l0 - GUIDES_REAR, GUIDES_FRONT
    for i, y in enumerate((RAIL_GAP / 2, -RAIL_GAP / 2)):
        shapes.append(
            Shape("guides", i, "cube", ((rear + front) / 2, y, h - RAIL_SECTION / 2), IDENTITY, (front - rear, RAIL_SECTION, RAIL_SECTION), GREY)
        )
    shapes.append(Shape("pulley", 0, "cylinder", (-r, 0.0, 0.0), ALONG_Y, (2 * r, 2 * r, PULLEY_WIDTH), DARK))
    shapes.append(Shape("cable", 0, "line_strip", (0.0, 0.0, 0.0), IDENTITY, (CABLE_WIDTH, 0.0, 0.0), BLACK, cable_points(params, s, x_p)))
    tl, tw, th = TROLLEY_BOX
    shapes.append(Shape("trolley", 0, "cube", (s - l0, 0.0, h + th / 2), IDENTITY, (tl, tw, th), BLUE))
    # cylinder: from the front head rearward over dead length + stroke + piston
    length = cyl.dead_length + cyl.stroke + cyl.piston_length
    outer = cyl.bore + 2 * CYLINDER_WALL
    x0 = cylinder_front(params)
    shapes.append(Shape("cylinder", 0, "cylinder", (x0 - length / 2, 0.0, -r), ALONG_X, (outer, outer, length), GLASS))
    face = piston_face(params, x_p)
    shapes.append(Shape("piston", 0, "cylinder", (face - cyl.piston_length / 2, 0.0, -r), ALONG_X, (cyl.bore, cyl.bore, cyl.piston_length), RED))
    span, chord, fus_len, fus_d = uav_size(params)
    visible = uav_travel is not None
    ux = (uav_travel if visible else 0.0) - l0
    z = h + th + fus_d / 2 + uav_lift
    shapes.append(Shape("uav", 0, "cylinder", (ux, 0.0, z), ALONG_X, (fus_d, fus_d, fus_len), ORANGE, visible=visible))
    shapes.append(Shape("uav", 1, "cube", (ux, 0.0, z + fus_d / 2), IDENTITY, (chord, span, 0.02), ORANGE, visible=visible))
    return shapes


#: How long after separation the UAV is still drawn flying ahead along the guides, s.
UAV_SHOWN_AFTER_SEPARATION = 2.0


def flight_in_guides(x: float, h: float, elevation_rad: float) -> tuple[float, float]:
    """The climb-out's position (``x`` downrange, ``h`` up from the UAV's start, m) in the guides'
    frame: (along the guides, off them), m."""
    c, s_ = math.cos(elevation_rad), math.sin(elevation_rad)
    return x * c + h * s_, h * c - x * s_


def uav_travel(s: float, t: float, separation) -> float | None:
    """The UAV's travel from its start, m: the trolley's until separation, then straight on at the
    launch speed (``separation``: the model's Separation, or None), None after ``UAV_SHOWN_AFTER_SEPARATION``."""
    if separation is None:
        return s
    dt = t - separation.t
    if dt > UAV_SHOWN_AFTER_SEPARATION:
        return None
    return separation.s + separation.v * max(0.0, dt)
