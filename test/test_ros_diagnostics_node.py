"""
The navigator process's operator view over DDS: ``/diagnostics`` and ``navigator/markers``.

Two navigators (untrained policy: plumbing, not driving) with Turtlebot3 stand-ins: each
publishes one ``DiagnosticStatus`` named ``gnn_rl_nav: <robot>`` that names the neighbour it
hears and turns to ERROR when its scan stops; its markers show its footprint where it stands,
the ``d_safe`` ring, the neighbour by name, and the paths once it has a goal.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from ros_helpers import (
    PLUMBING_METHOD,
    wait_until,
    World,
)
from visualization_msgs.msg import Marker, MarkerArray

from gnn_rl_nav.core.health import Level
from gnn_rl_nav.ros.diagnostics import level_of, values_of

pytestmark = pytest.mark.slow

START_TIMEOUT = 90.0  # [s]
D_SAFE = 0.2  # [m]
POSES = {'tb3_0': (-1.0, 0.5, 0.0), 'tb3_1': (1.0, -0.5, math.pi)}
# What a shared 2-core machine may cost a 10 Hz loop: a WARN or ERROR about the rate or overruns
# is the machine's, not a sensor's; the sensor and fleet findings are what these tests check
# (the levels of the rate and overrun findings are unit-tested in test_ros_diagnostics.py).
MACHINE_FINDINGS = ('control rate', 'overran')
WAIT_S = 40.0  # [s] for a status to show a change (published at 1 Hz; a loaded machine)


def _status(msg: DiagnosticArray, robot: str):
    return next((s for s in msg.status if s.name == f'gnn_rl_nav: {robot}'), None)


def _healthy(status) -> bool:
    """OK, or nothing wrong but what a loaded machine does to the control rate."""
    return level_of(status) is Level.OK or level_of(status) is not Level.STALE and all(
        any(w in part for w in MACHINE_FINDINGS) for part in status.message.split('; '))


def _last(diag, robot: str):
    """Return the newest status of ``robot`` (for failure messages)."""
    for msg in reversed(diag.messages()):
        s = _status(msg, robot)
        if s is not None:
            return level_of(s).name, s.message, values_of(s).get('Fleet-state refusals')
    return None


def _by_ns(msg: MarkerArray) -> dict:
    return {m.ns: m for m in msg.markers if m.action == Marker.ADD}


def test_navigator__diagnostics_per_robot_and_markers_of_footprint_ring_neighbour_and_paths(
        ros, untrained_policy):
    world = World.room()
    diag = ros.session.record(DiagnosticArray, '/diagnostics')
    markers = ros.session.record(MarkerArray, '/tb3_0/navigator/markers')
    robots, statuses, procs = {}, {}, {}
    for name, pose in POSES.items():
        ns = f'/{name}'
        robots[name] = ros.stand_in(world, ns, pose, drive=False)
        statuses[name] = ros.session.status(ns)
        procs[name] = ros.navigator(ns, {'policy': str(untrained_policy),
                                         'method': PLUMBING_METHOD, 'initial_pose': list(pose),
                                         'd_safe': D_SAFE, 'markers_rate_hz': 5.0})
    for name, status in statuses.items():
        wait_until(lambda s=status, p=procs[name]: s.last() is not None or not p.alive(),
                   START_TIMEOUT, f'the first status of {name}')
        assert procs[name].alive(), procs[name].output()

    for name in POSES:
        other = 'tb3_1' if name == 'tb3_0' else 'tb3_0'

        def heard(msg, name=name, other=other):
            s = _status(msg, name)
            return s is not None and values_of(s).get('Neighbours') == other and _healthy(s)

        try:
            _, msg = diag.wait_for(heard, timeout=WAIT_S, what=f'{name} healthy hearing {other}')
        except AssertionError as exc:
            raise AssertionError(f'{exc}; last status: {_last(diag, name)}') from None
        status = _status(msg, name)
        assert status.hardware_id == name
        values = values_of(status)
        assert values['State'] == 'idle' and values['Neighbours heard'] == '1'
        assert float(values['Scan age (s)']) < 0.5 and float(values['Odometry age (s)']) < 0.5
        assert values['Pose source'] == 'odom'

    # Markers: the footprint where tb3_0 stands, the d_safe ring around it, tb3_1 by name.
    def complete(msg):
        ns = _by_ns(msg)
        return all(k in ns for k in ('tb3_0/footprint', 'tb3_0/d_safe',
                                     'tb3_0/neighbour_names'))

    _, msg = markers.wait_for(complete, timeout=WAIT_S, what='the markers of tb3_0')
    ns = _by_ns(msg)
    foot = ns['tb3_0/footprint'].pose.position
    assert (foot.x, foot.y) == pytest.approx(POSES['tb3_0'][:2], abs=0.02)
    assert all(m.header.frame_id == 'map' for m in msg.markers)
    ring = ns['tb3_0/d_safe'].points
    assert [math.hypot(p.x - foot.x, p.y - foot.y) for p in ring] == pytest.approx(
        [D_SAFE] * len(ring))
    assert ns['tb3_0/neighbour_names'].text == 'tb3_1'
    nb = ns['tb3_0/neighbours'].pose.position
    assert (nb.x, nb.y) == pytest.approx(POSES['tb3_1'][:2], abs=0.02)

    # A goal: the policy's path and the refined path appear, starting at the robot.
    robots['tb3_0'].send_goal(0.5, 1.5)
    _, msg = markers.wait_for(
        lambda m: {'tb3_0/policy_path', 'tb3_0/refined_path', 'tb3_0/goal'} <= set(_by_ns(m)),
        timeout=WAIT_S, since=time.monotonic(), what='path markers after a goal')
    ns = _by_ns(msg)
    for what in ('policy_path', 'refined_path'):
        first = ns[f'tb3_0/{what}'].points[0]
        assert (first.x, first.y) == pytest.approx(POSES['tb3_0'][:2], abs=0.02)
        assert len(ns[f'tb3_0/{what}'].points) >= 2
    goal = ns['tb3_0/goal'].pose.position
    assert (goal.x, goal.y) == pytest.approx((0.5, 1.5))

    # tb3_0's scan stops: its status turns to ERROR, naming the stale scan; tb3_1's does not.
    robots['tb3_0'].scan_enabled = False
    t_off = time.monotonic()
    _, msg = diag.wait_for(
        lambda m: _status(m, 'tb3_0') is not None
        and level_of(_status(m, 'tb3_0')) is Level.ERROR
        and 'scan stale' in _status(m, 'tb3_0').message, timeout=WAIT_S, since=t_off,
        what='an ERROR status of tb3_0 naming the stale scan')
    assert 'scan stale' in _status(msg, 'tb3_0').message
    later = [_status(m, 'tb3_1') for m in diag.messages(since=t_off)]
    assert all(_healthy(s) for s in later if s is not None), [
        (level_of(s).name, s.message) for s in later if s is not None] + [_last(diag, 'tb3_1')]
    robots['tb3_0'].scan_enabled = True
    diag.wait_for(lambda m: _status(m, 'tb3_0') is not None and _healthy(_status(m, 'tb3_0')),
                  timeout=WAIT_S, since=time.monotonic(), what='tb3_0 healthy again')
