"""``~/markers``: the launcher drawn to scale (scene.py), its CDR, and the node publishing it.

Geometry is checked against docs/model.md's cable kinematics computed here (§3: pulley centre at
x = r behind the tangent, attachment at (x, H), free cable tangent to the pulley, the cable
inextensible so the piston takes up what the trolley pays out), not against scene.py's own
numbers; the CDR against rclpy's own deserializer.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray

from catapult_twin.model import CatapultParams, LaunchStepper, config
from catapult_twin.topics.markers import encode_markers, marker_array
from catapult_twin.twin import scene


def spec_cable_length(x: float, r: float, h: float) -> float:
    """l1 + l2 at the paper's coordinate x (docs/model.md §3, exact geometry)."""
    big_r = math.hypot(x - r, h)
    beta = math.acos(-r / big_r) - math.atan2(h, x - r)
    return math.sqrt(big_r**2 - r**2) + r * (math.pi / 2 + beta)


def polyline_length(points) -> float:
    p = np.array(points)
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def by_name(shapes):
    return {(s.ns, s.id): s for s in shapes}


@pytest.mark.parametrize("overrides", [{}, {"uav.mass": 80.0, "trolley.attach_height": 0.5, "pulley.diameter": 0.3}])
def test_shapes_follow_the_parameters_and_the_launch(overrides):
    params = config.load(overrides=overrides)
    r, h, l0 = params.pulley_radius, params.trolley.attach_height, params.trolley.start_distance
    stepper = LaunchStepper(params)
    lengths = []
    checked = 0
    while not stepper.settled and stepper.t < 3.0:
        sample = stepper.step()
        if round(sample.t * 1000) % 50:
            continue
        s, x_p = float(sample.d.s), float(sample.d.x_p)
        shapes = by_name(scene.scene(params, s, x_p, s))
        cable = shapes[("cable", 0)].points
        # the cable starts at the attachment under the trolley: (s - L0, 0, H)
        assert cable[0] == pytest.approx((s - l0, 0.0, h))
        trolley = shapes[("trolley", 0)]
        assert trolley.position[0] == pytest.approx(s - l0)
        assert trolley.position[2] - trolley.scale[2] / 2 == pytest.approx(h)  # underside at the attachment height
        # free cable tangent to the pulley (centre (-r, 0) in x forward / z up), arc on the pulley
        centre = np.array([-r, 0.0])
        tangent = np.array([cable[1][0], cable[1][2]])
        attach = np.array([cable[0][0], cable[0][2]])
        assert np.linalg.norm(tangent - centre) == pytest.approx(r)
        assert np.dot(attach - tangent, tangent - centre) == pytest.approx(0.0, abs=1e-9)
        for x, _y, z in cable[1:-1]:
            assert math.hypot(x + r, z) == pytest.approx(r)
        # the cable ends at the piston's face, on the cylinder axis
        piston = shapes[("piston", 0)]
        assert cable[-1][2] == pytest.approx(-r) and piston.position[2] == pytest.approx(-r)
        assert piston.position[0] + params.cylinder.piston_length / 2 == pytest.approx(cable[-1][0])
        # the free cable and the arc are l1 + l2 of docs/model.md eqs. 3.3-3.4 (arc to 1e-3 with its segments)
        free_and_arc = polyline_length(cable[:-1])
        assert free_and_arc == pytest.approx(spec_cable_length(l0 - s, r, h), rel=2e-3)
        # inextensible: what the trolley pays out the piston takes up (x_p from the physics)
        lengths.append(polyline_length(cable))
        checked += 1
    assert checked > 10
    assert max(lengths) - min(lengths) < 2e-3 * lengths[0]
    # sizes from the parameters
    shapes = by_name(scene.scene(params, 0.0, 0.0, 0.0))
    assert shapes[("pulley", 0)].scale[:2] == pytest.approx((params.pulley.diameter,) * 2)
    assert shapes[("piston", 0)].scale[:2] == pytest.approx((params.cylinder.bore,) * 2)
    cyl = shapes[("cylinder", 0)]
    assert cyl.scale[2] == pytest.approx(params.cylinder.dead_length + params.cylinder.stroke + params.cylinder.piston_length)
    assert cyl.scale[0] > params.cylinder.bore
    rail = shapes[("guides", 0)]
    assert rail.position[0] - rail.scale[0] / 2 < -l0 and rail.position[0] + rail.scale[0] / 2 > 0.0  # start to past the pulley
    span = shapes[("uav", 1)].scale[1]
    chord = shapes[("uav", 1)].scale[0]
    assert span * chord == pytest.approx(params.wing_area)


def test_uav_rides_the_trolley_then_flies_on_then_goes():
    params = CatapultParams()
    stepper = LaunchStepper(params)
    while stepper.separation is None:
        stepper.step()
    sep = stepper.separation
    assert scene.uav_travel(1.0, 0.1, None) == 1.0
    assert scene.uav_travel(sep.s, sep.t + 0.5, sep) == pytest.approx(sep.s + 0.5 * sep.v)
    assert scene.uav_travel(sep.s, sep.t + scene.UAV_SHOWN_AFTER_SEPARATION + 0.1, sep) is None
    hidden = [s for s in scene.scene(params, 1.0, 0.1, None) if s.ns == "uav"]
    assert hidden and not any(s.visible for s in hidden)
    msg = marker_array(scene.scene(params, 1.0, 0.1, None), 0)
    assert [m.action for m in msg.markers if m.ns == "uav"] == [Marker.DELETE, Marker.DELETE]


@pytest.mark.parametrize("args", [(0.0, 0.0, 0.0), (1.3, 0.4, 1.3), (4.7, 1.1, None), (5.2, 0.8, 9.0)])
@pytest.mark.parametrize("frame_id", ["guides", "g"])
def test_direct_cdr_is_what_rclpy_reads(args, frame_id):
    params = CatapultParams()
    shapes = scene.scene(params, *args)
    data = encode_markers(shapes, 1_765_000_000_123_456_789, frame_id)
    got = deserialize_message(data, MarkerArray)
    want = deserialize_message(serialize_message(marker_array(shapes, 1_765_000_000_123_456_789, frame_id)), MarkerArray)
    assert got == want
    assert len(data) == len(serialize_message(want))
    assert {m.header.frame_id for m in got.markers} == {frame_id}
    kinds = {(m.ns, m.id): m.type for m in got.markers if m.action == Marker.ADD}
    assert kinds[("cable", 0)] == Marker.LINE_STRIP and kinds[("trolley", 0)] == Marker.CUBE and kinds[("pulley", 0)] == Marker.CYLINDER
    assert {ns for ns, _ in kinds} | ({"uav"} if args[2] is None else set()) == {"guides", "pulley", "cable", "trolley", "cylinder", "piston", "uav"}


@pytest.mark.ros
def test_node_publishes_and_logs_markers(ros_domain, tmp_path):
    # msg_docs/topics.md: ~/markers (30 Hz while launching, 1 Hz at rest, frame guides, logged)
    from std_msgs.msg import String

    from catapult_twin.client.process import RawTwinProcess
    from catapult_twin.client.ros_probe import RosProbe, stamp_ns
    from catapult_twin.log.reader import read

    scale = 5.0
    args = ["-p", "compressor.free_air_flow:=2.5", "-p", f"time_scale:={scale}", "-p", f"log.directory:={tmp_path}", "-p", "mavlink.enabled:=false"]
    with RawTwinProcess(ros_domain, args), RosProbe(ros_domain) as ros:
        states = ros.subscribe_latched("/catapult/state", String)
        markers = ros.subscribe("/catapult/markers", MarkerArray)
        ros.wait_for_service("/catapult/arm", 30.0)
        ros.wait_for(lambda: len(markers) >= 4, 15.0, "four markers at rest")
        rest = [stamp_ns(m.markers[0].header.stamp) for _, m in markers]
        assert ros.trigger("/catapult/arm").success
        ros.wait_for_state("/catapult/state", "ARMED", 20.0)
        n_before = len(markers)
        assert ros.trigger("/catapult/release").success
        ros.wait_for_state("/catapult/state", "LAUNCHED", 30.0)
        ros.spin_for(0.3)
        launch = markers[n_before:]
        assert [m.data for _, m in states][-1] == "LAUNCHED"
    # The documented rates (msg_docs/topics.md, typed here): 1 Hz of wall time at rest, 30 Hz
    # while the physics runs, each riding on the next telemetry round after it is due. A round
    # goes out every 1 / publish_rate = 5 ms of wall time (at rest on the wall clock; launching
    # on the physics grid, time_scale / publish_rate = 25 ms of physics), so an interval is the
    # period rounded to the rounds: 1.000 s (+-5 ms) at rest, 30 or 35 ms launching. The node
    # clock runs time_scale times faster than the wall.
    round_s = 1.0 / 200.0
    gaps = np.diff(rest) / 1e9 / scale
    # the due times are kept on a 1 s grid, so the intervals average out a stall between them
    assert abs(float(np.mean(gaps)) - 1.0) <= round_s + 0.002, gaps
    # while launching: the trolley marker moves forward between frames
    trolley_x = [next(mk.pose.position.x for mk in m.markers if mk.ns == "trolley") for _, m in launch]
    moving = [b - a for a, b in itertools.pairwise(trolley_x) if abs(b - a) > 1e-9]
    assert len(moving) >= 5, f"only {len(moving)} moving marker frames"
    stamps = [stamp_ns(m.markers[0].header.stamp) for _, m in launch]
    run = [(b - a) / 1e9 / scale for a, b, x0, x1 in zip(stamps, stamps[1:], trolley_x, trolley_x[1:]) if x1 != x0]
    # the median: a host stall makes the physics catch up, stretching the one interval across it
    assert 1 / 30 - round_s - 1e-6 <= float(np.median(run)) <= 1 / 30 + round_s + 1e-6, run
    params = CatapultParams()
    assert min(trolley_x) == pytest.approx(-params.trolley.start_distance, abs=0.05)
    assert {mk.header.frame_id for _, m in markers for mk in m.markers} == {"guides"}
    # logged like every node topic
    (path,) = tmp_path.glob("*.mcap")
    log = read(path)
    ch = log.by_topic()["/catapult/markers"]
    assert ch.type_name == "visualization_msgs/msg/MarkerArray"
    logged = [d for _t, _p, cid, d in log.messages if cid == ch.id]
    assert len(logged) >= len(moving)
    assert deserialize_message(logged[-1], MarkerArray).markers[0].header.frame_id == "guides"


def test_the_uav_is_drawn_along_its_climb_out():
    # msg_docs/topics.md ~/markers: after separation the UAV leaves along its climb-out, in the
    # guides' frame: (x, h) rotated by the elevation, by hand
    params = CatapultParams()
    phi = math.radians(12.0)
    x, h = 30.0, 4.0
    along, off = scene.flight_in_guides(x, h, phi)
    assert (along, off) == pytest.approx((x * math.cos(phi) + h * math.sin(phi), h * math.cos(phi) - x * math.sin(phi)))
    level = {(sh.ns, sh.id): sh for sh in scene.scene(params, 4.0, 1.0, along)}
    risen = {(sh.ns, sh.id): sh for sh in scene.scene(params, 4.0, 1.0, along, off)}
    for key in (("uav", 0), ("uav", 1)):
        assert risen[key].position[0] == level[key].position[0]
        assert risen[key].position[2] - level[key].position[2] == pytest.approx(off)
