"""navigator/markers: the MarkerArray RViz shows of a navigator's view."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray

from gnn_rl_nav.core.robot import BURGER, GOAL_TOLERANCE
from gnn_rl_nav.ros.markers import MarkerBuilder, MarkerScene, to_world

STAMP = Time(sec=5, nanosec=250)
D_SAFE = 0.15  # [m]


def _scene(**changes) -> MarkerScene:
    scene = MarkerScene(
        robot='tb3_0', frame_id='map', pose=(1.0, 2.0, math.pi / 2),
        robot_radius=BURGER.radius, d_safe=D_SAFE,
        neighbours=[('tb3_2', (3.0, 2.0)), ('tb3_1', (0.0, 0.5))],
        policy_path=np.array([[0.1, 0.0], [0.2, 0.05]]),
        refined_path=np.array([[0.1, 0.02], [0.2, 0.1], [0.3, 0.1]]),
        goal=(1.0, 4.0), goal_tolerance=GOAL_TOLERANCE)
    return scene._replace(**changes)


def _by_ns(msg: MarkerArray) -> dict[str, list[Marker]]:
    out: dict[str, list[Marker]] = {}
    for m in msg.markers:
        out.setdefault(m.ns, []).append(m)
    return out


def _xy(p) -> tuple[float, float]:
    return (p.x, p.y)


def test_markers__footprint_ring_paths_goal_and_named_neighbours_in_the_world_frame():
    msg = MarkerBuilder(lifetime_s=2.5).build(_scene(), STAMP)
    ns = _by_ns(msg)
    assert set(ns) == {f'tb3_0/{w}' for w in (
        'footprint', 'heading', 'name', 'd_safe', 'policy_path', 'refined_path', 'goal',
        'neighbours', 'neighbour_names')}
    assert all(m.header.frame_id == 'map' and m.header.stamp == STAMP for m in msg.markers)
    assert all(m.action == Marker.ADD for m in msg.markers)
    assert all(m.lifetime.sec == 2 and m.lifetime.nanosec == 500_000_000 for m in msg.markers)
    assert all(m.pose.orientation.w == 1.0 for m in msg.markers)  # a valid quaternion
    foot = ns['tb3_0/footprint'][0]
    assert foot.type == Marker.CYLINDER and _xy(foot.pose.position) == (1.0, 2.0)
    assert foot.scale.x == pytest.approx(2 * BURGER.radius)
    heading = ns['tb3_0/heading'][0]
    assert heading.type == Marker.ARROW
    assert _xy(heading.points[1]) == pytest.approx((1.0, 2.0 + 2 * BURGER.radius))  # yaw +y
    assert ns['tb3_0/name'][0].text == 'tb3_0'
    ring = ns['tb3_0/d_safe'][0]
    assert ring.type == Marker.LINE_STRIP
    radii = [math.hypot(p.x - 1.0, p.y - 2.0) for p in ring.points]
    assert radii == pytest.approx([D_SAFE] * len(radii))
    assert _xy(ring.points[0]) == pytest.approx(_xy(ring.points[-1]))  # closed
    goal = ns['tb3_0/goal'][0]
    assert _xy(goal.pose.position) == (1.0, 4.0)
    assert goal.scale.x == pytest.approx(2 * GOAL_TOLERANCE)
    # Paths start at the robot and are rotated by its heading (robot x = world +y here).
    refined = ns['tb3_0/refined_path'][0]
    assert refined.type == Marker.LINE_STRIP and len(refined.points) == 4
    assert np.array([_xy(p) for p in refined.points]) == pytest.approx(
        np.array([(1.0, 2.0), (0.98, 2.1), (0.9, 2.2), (0.9, 2.3)]))
    assert len(ns['tb3_0/policy_path'][0].points) == 3
    names = {m.id: m.text for m in ns['tb3_0/neighbour_names']}
    discs = {m.id: _xy(m.pose.position) for m in ns['tb3_0/neighbours']}
    assert names == {0: 'tb3_1', 1: 'tb3_2'}  # slots in name order
    assert discs == {0: (0.0, 0.5), 1: (3.0, 2.0)}


def test_markers__ids_stay_stable_and_vanished_markers_are_deleted():
    builder = MarkerBuilder()
    builder.build(_scene(), STAMP)
    # tb3_1 is no longer heard, tb3_3 is new: tb3_2 keeps id 1, tb3_3 takes the free id 0...
    second = builder.build(_scene(neighbours=[('tb3_2', (3.1, 2.0)), ('tb3_3', (5.0, 5.0))]),
                           STAMP)
    ns = _by_ns(second)
    assert {m.id: m.text for m in ns['tb3_0/neighbour_names']} == {0: 'tb3_3', 1: 'tb3_2'}
    assert not any(m.action == Marker.DELETE for m in second.markers)  # id 0 is reused
    # ... and when only tb3_2 remains, id 0 (tb3_3) is deleted in both namespaces.
    third = builder.build(_scene(neighbours=[('tb3_2', (3.2, 2.0))]), STAMP)
    deleted = sorted((m.ns, m.id) for m in third.markers if m.action == Marker.DELETE)
    assert deleted == [('tb3_0/neighbour_names', 0), ('tb3_0/neighbours', 0)]
    assert {m.id for m in _by_ns(third)['tb3_0/neighbours'] if m.action == Marker.ADD} == {1}


def test_markers__a_lost_pose_deletes_the_robot_markers_and_keeps_goal_and_neighbours():
    builder = MarkerBuilder()
    builder.build(_scene(), STAMP)
    lost = builder.build(_scene(pose=None), STAMP)
    deleted = {m.ns for m in lost.markers if m.action == Marker.DELETE}
    assert deleted == {f'tb3_0/{w}' for w in ('footprint', 'heading', 'name', 'd_safe',
                                              'policy_path', 'refined_path')}
    kept = {m.ns for m in lost.markers if m.action == Marker.ADD}
    assert kept == {'tb3_0/goal', 'tb3_0/neighbours', 'tb3_0/neighbour_names'}
    # Nothing to delete twice.
    again = builder.build(_scene(pose=None), STAMP)
    assert not any(m.action == Marker.DELETE for m in again.markers)


def test_markers__no_paths_no_path_markers_and_a_wire_round_trip():
    msg = MarkerBuilder().build(_scene(policy_path=None, refined_path=np.zeros((0, 2)),
                                       goal=None, neighbours=[]), STAMP)
    assert {m.ns for m in msg.markers} == {'tb3_0/footprint', 'tb3_0/heading', 'tb3_0/name',
                                           'tb3_0/d_safe'}
    back = deserialize_message(serialize_message(msg), MarkerArray)
    assert [(m.ns, m.id, m.type) for m in back.markers] == \
        [(m.ns, m.id, m.type) for m in msg.markers]


def test_markers__to_world_places_a_robot_frame_path():
    world = to_world(np.array([[1.0, 0.0], [1.0, 1.0]]), (2.0, 0.0, math.pi))
    assert world == pytest.approx(np.array([[2.0, 0.0], [1.0, 0.0], [1.0, -1.0]]))


def test_markers__refuses_a_negative_lifetime():
    with pytest.raises(ValueError, match='lifetime_s'):
        MarkerBuilder(lifetime_s=-1.0)
