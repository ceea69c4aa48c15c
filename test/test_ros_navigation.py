"""
Driving with the shipped trained policy: navigator processes against Turtlebot3 stand-ins.

Each test skips (reason 'no shipped policy yet') until ``gnn_rl_nav/policies/gnn-rl-apf.pt``
exists; no test drives with an untrained or fake policy.
"""

import math

import numpy as np
import pytest
from ros_helpers import (
    ROBOT_RADIUS,
    wait_until,
    World,
)

pytestmark = pytest.mark.slow

START_TIMEOUT = 90.0  # [s]
GOAL_TOLERANCE = 0.2  # [m] the navigator's default


def drive(ros, world, robots: dict, timeout: float, policy):
    """
    Start one stand-in and one navigator per robot, send the goals, wait until all arrive.

    :param robots: namespace -> (start pose, goal).
    :return: namespace -> (stand-in, status recorder).
    """
    out = {}
    for ns, (start, _) in robots.items():
        robot = ros.stand_in(world, ns, start)
        status = ros.session.status(ns)
        proc = ros.navigator(ns, {'initial_pose': list(start), 'policy': str(policy)})
        out[ns] = (robot, status, proc)
    for ns, (_, status, proc) in out.items():
        wait_until(lambda s=status, p=proc: s.last() is not None or not p.alive(),
                   START_TIMEOUT, f'the first status of {ns}')
        assert proc.alive(), proc.output()
    for ns, (_, goal) in robots.items():
        out[ns][0].send_goal(*goal)

    def arrived():
        for robot, _, _ in out.values():
            assert not robot.trace.collided, f'{robot.name}: {robot.trace.collision_reason}'
        return all(s.last() and s.last()['state'] == 'reached' for _, s, _ in out.values())

    try:
        wait_until(arrived, timeout, 'every robot at its goal')
    finally:
        for ns, (robot, status, _) in out.items():
            print(ns, 'pose', robot.pose, 'last status', status.last())
    return {ns: (robot, status) for ns, (robot, status, _) in out.items()}


def test_navigator__reaches_a_goal_2m_away(ros, shipped_policy):
    start, goal = (-1.0, -0.5, 0.4), (1.0, -0.5)
    [(robot, status)] = drive(ros, World.room(), {'/tb3_0': (start, goal)}, 60.0,
                              shipped_policy).values()
    assert math.dist(robot.pose[:2], goal) <= GOAL_TOLERANCE + 0.05
    # (the zero and the status that ended the drive come on two readers, in either order)
    wait_until(lambda: robot.last_cmd() == (0.0, 0.0), 2.0, 'zero on arrival')


def test_navigator__goes_around_a_wall_between_it_and_its_goal(ros, shipped_policy):
    wall = ((0.0, -0.6), (0.0, 0.6))
    world = World.room(extra=[wall])
    start, goal = (-1.2, 0.0, 0.0), (1.2, 0.0)
    [(robot, _)] = drive(ros, world, {'/tb3_0': (start, goal)}, 120.0, shipped_policy).values()
    assert not robot.trace.collided
    assert robot.trace.min_wall_clearance > ROBOT_RADIUS
    assert math.dist(robot.pose[:2], goal) <= GOAL_TOLERANCE + 0.05


def test_navigator__detours_along_a_dividing_wall_to_a_door_out_of_lidar_reach(
        ros, shipped_policy):
    # A 10 m room split at x = 0 by a wall with one 1 m door at y in [2.2, 3.2]: from where the
    # robot meets the wall, the door is over 3.5 m away (out of the LDS-01's reach), so the
    # straight-to-goal policy alone dithers at the wall (the arena's doorway failure).
    walls = [((0.0, -5.0), (0.0, 2.2)), ((0.0, 3.2), (0.0, 5.0))]
    world = World.room(half=5.0, extra=walls)
    start, goal = (-1.2, -1.5, 0.0), (1.2, -1.5)
    [(robot, status)] = drive(ros, world, {'/tb3_0': (start, goal)}, 180.0,
                              shipped_policy).values()
    assert not robot.trace.collided
    assert robot.trace.min_wall_clearance > ROBOT_RADIUS
    assert math.dist(robot.pose[:2], goal) <= GOAL_TOLERANCE + 0.05
    assert max(p[1] for p in robot.trace.poses) > 2.2, 'it went through the door'
    assert any(m.get('detour') for m in status.messages()), 'the status said it was detouring'


def test_navigators__two_processes_pass_each_other_head_on_without_collision(
        ros, shipped_policy):
    robots = {'/tb3_0': ((-1.5, 0.0, 0.0), (1.5, 0.0)),
              '/tb3_1': ((1.5, 0.0, math.pi), (-1.5, 0.0))}
    out = drive(ros, World.room(), robots, 120.0, shipped_policy)
    (a, _), (b, _) = out.values()
    # Closest approach, from the stand-ins' traces resampled on a's clock.
    ta, pa = np.array(a.trace.times), np.array(a.trace.poses)[:, :2]
    tb, pb = np.array(b.trace.times), np.array(b.trace.poses)[:, :2]
    pb_on_a = np.stack([np.interp(ta, tb, pb[:, i]) for i in range(2)], -1)
    gap = np.linalg.norm(pa - pb_on_a, axis=1).min()
    assert gap > 2 * ROBOT_RADIUS, f'closest approach {gap:.3f} m'
    for ns, (robot, _) in out.items():
        assert not robot.trace.collided, (ns, robot.trace.collision_reason)
        assert math.dist(robot.pose[:2], robots[ns][1]) <= GOAL_TOLERANCE + 0.05
