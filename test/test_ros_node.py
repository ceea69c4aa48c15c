"""
The navigator node as a user runs it, over real DDS on an isolated domain.

The installed ``navigator`` script runs in its own process and a Turtlebot3 stand-in in the test
process.

These tests check the plumbing (topics, QoS, parameters, safety stops, fleet states) and use an
untrained policy file where a policy is needed; the driving tests that need the trained policy
are in ``test_ros_navigation.py``.
"""

import math
import time

from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from ros_helpers import (
    needs_refine,
    ParamClient,
    PLUMBING_METHOD,
    point_segment_distance,
    wait_until,
    World,
)
from sensor_msgs.msg import LaserScan

from gnn_rl_nav.ros import conversions as conv

pytestmark = pytest.mark.slow

START_TIMEOUT = 90.0  # [s] torch + casadi import and DDS discovery on a busy 2-core machine
NS = '/tb3_0'


def start(ros, policy, world=None, start_pose=(0.0, 0.0, 0.0), ns=NS, stand_in=True,
          drive=True, stamped=True, **params):
    """Start a stand-in (optional) and a navigator; return them once the status is up."""
    robot = None
    if stand_in:
        robot = ros.stand_in(world or World.room(), ns, start_pose, drive=drive,
                             stamped=stamped)
    status = ros.session.status(ns)
    params.setdefault('method', PLUMBING_METHOD)
    proc = ros.navigator(ns, {'policy': str(policy), 'initial_pose': list(start_pose),
                              **params})
    wait_until(lambda: status.last() is not None or not proc.alive(), START_TIMEOUT,
               f'the first status of {ns}')
    assert proc.alive(), proc.output()
    return robot, proc, status


def state_is(*states):
    return lambda m: m['state'] in states


# -- start-up --------------------------------------------------------------------------------
@pytest.mark.parametrize('kind', ['missing', 'corrupt'])
def test_navigator__bad_policy_file_exits_non_zero_naming_the_file(ros, tmp_path, kind):
    policy = tmp_path / 'no_such_policy.pt'
    if kind == 'corrupt':
        policy = tmp_path / 'corrupt_policy.pt'
        policy.write_bytes(b'this is not a policy')
    proc = ros.navigator(NS, {'policy': str(policy)})
    rc = proc.wait(timeout=START_TIMEOUT)
    assert rc != 0
    assert str(policy) in proc.stderr()


# -- goals and commands ----------------------------------------------------------------------
def test_navigator__no_command_without_a_goal_then_commands_for_a_goal(ros, untrained_policy):
    robot, proc, status = start(ros, untrained_policy, drive=False)
    t0 = time.monotonic()
    first = status.last()['ticks']
    status.wait_for(lambda m: m['ticks'] >= first + 10, timeout=10.0, what='10 more ticks')
    idle = status.messages(since=t0)
    assert {m['state'] for m in idle} == {'idle'}
    assert robot.cmds == [], 'a command was published without a goal'

    robot.send_goal(2.0, 0.0)
    t_goal, msg = status.wait_for(state_is('navigating', 'stopped'), timeout=10.0, since=t0)
    assert msg['goal'] == [2.0, 0.0]
    wait_until(lambda: robot.cmds_since(t_goal), 5.0, 'a command after the goal')
    assert msg['tick_ms'] > 0 and msg['overruns'] >= 0
    assert msg['bad_messages'] == {'scan': 0, 'odom': 0, 'goal': 0, 'fleet': 0}
    assert proc.stop() == 0  # SIGINT ends it cleanly...
    assert robot.cmds[-1][1:] == (0.0, 0.0), '...and sends zero before it goes'


def test_navigator__takes_a_latched_goal_published_before_it_started(ros, untrained_policy):
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = ros.session.node.create_publisher(PoseStamped, f'{NS}/goal_pose', latched)
    goal = PoseStamped()
    goal.header.frame_id = 'map'
    goal.pose.position.x, goal.pose.position.y = -1.5, 1.0
    pub.publish(goal)
    _, _, status = start(ros, untrained_policy, drive=False)
    _, msg = status.wait_for(lambda m: m['goal'] == [-1.5, 1.0], timeout=10.0)
    assert msg['state'] in ('navigating', 'stopped')


def test_navigator__plain_twist_when_not_stamped_and_the_type_cannot_flip_live(
        ros, untrained_policy):
    robot, _, status = start(ros, untrained_policy, drive=False, stamped=False,
                             cmd_vel_stamped=False)
    stamped = ros.new_session().record(TwistStamped, f'{NS}/cmd_vel')
    robot.send_goal(2.0, 1.0)
    wait_until(lambda: robot.cmds, 10.0, 'a plain Twist on cmd_vel')
    params = ParamClient(ros.session.node, f'{NS}/navigator')
    [result] = params.set(cmd_vel_stamped=True)  # the base would lose its commands (issue 13)
    assert not result.successful and 'read-only' in result.reason
    n = len(robot.cmds)
    wait_until(lambda: len(robot.cmds) > n + 3, 5.0, 'more plain Twists after the refusal')
    assert stamped.messages() == []


# -- safety stops ----------------------------------------------------------------------------
@pytest.mark.parametrize('sensor', ['scan', 'odom'])
def test_navigator__zero_within_sensor_timeout_when_a_sensor_stops_and_drives_again(
        ros, untrained_policy, sensor):
    timeout = 0.5
    robot, _, status = start(ros, untrained_policy, drive=False, sensor_timeout_s=timeout)
    robot.send_goal(2.0, 0.0)
    wait_until(lambda: any(c[1:] != (0.0, 0.0) for c in robot.cmds), 10.0, 'a moving command')

    setattr(robot, f'{sensor}_enabled', False)
    t_off = time.monotonic()
    zero = wait_until(lambda: [c for c in robot.cmds_since(t_off) if c[1:] == (0.0, 0.0)],
                      timeout + 2.0, 'a zero command')[0]
    # (read now: a scan being published as the flag fell still went out after t_off)
    last_sent = robot.scans_sent[-1] if sensor == 'scan' else t_off
    # At most sensor_timeout_s after the last good reading (+ delivery on a busy machine).
    assert zero[0] - last_sent <= timeout + 0.1
    _, msg = status.wait_for(state_is('stopped'), timeout=2.0, since=t_off)
    assert sensor in msg['reason']
    time.sleep(1.0)  # it keeps the robot stopped while the sensor is away
    later = robot.cmds_since(zero[0])
    assert len(later) >= 5 and all(c[1:] == (0.0, 0.0) for c in later)

    setattr(robot, f'{sensor}_enabled', True)
    t_on = time.monotonic()
    wait_until(lambda: any(c[1:] != (0.0, 0.0) for c in robot.cmds_since(t_on)), 5.0,
               'a moving command once the sensor is back')


def test_navigator__bad_messages_are_counted_and_do_not_crash_it(ros, untrained_policy):
    robot, proc, status = start(ros, untrained_policy, drive=False)
    robot.send_goal(2.0, 0.0)
    status.wait_for(state_is('navigating', 'stopped'), timeout=10.0)

    short = LaserScan(angle_min=0.0, angle_max=2 * math.pi, angle_increment=2 * math.pi / 360,
                      range_min=0.12, range_max=3.5, ranges=[1.0] * 100)
    nan_angles = LaserScan(angle_min=0.0, angle_max=2 * math.pi, angle_increment=math.nan,
                           range_min=0.12, range_max=3.5, ranges=[1.0] * 360)
    bad_odom = Odometry()
    bad_odom.pose.pose.position.x = math.nan
    fleet = ros.session.node.create_publisher(Odometry, '/fleet/states', 10)
    wait_until(lambda: fleet.get_subscription_count() > 0, 10.0, 'a fleet subscriber')
    want = {'scan': 2, 'odom': 1, 'fleet': 1}  # a refused goal stops it: test_ros_fault.py

    def counted():
        # Scans are best effort: publish again until every kind has been counted.
        robot.publish_raw_scan(short)
        robot.publish_raw_scan(nan_angles)
        robot.publish_raw_odom(bad_odom)
        fleet.publish(Odometry())  # no robot name
        time.sleep(0.2)
        last = status.last()
        return last if all(last['bad_messages'][k] >= n for k, n in want.items()) else None

    msg = wait_until(counted, 10.0, f'every bad message counted ({want})')
    assert msg['goal'] == [2.0, 0.0], 'bad sensor messages do not cancel the goal'
    t = time.monotonic()
    status.wait_for(state_is('navigating', 'stopped'), timeout=5.0, since=t + 0.5)
    assert proc.alive()


# -- parameters ------------------------------------------------------------------------------
def test_navigator__parameter_service_refuses_negative_d_safe_with_a_reason(
        ros, untrained_policy):
    start(ros, untrained_policy, stand_in=False)
    params = ParamClient(ros.session.node, f'{NS}/navigator')
    [method] = params.get('method')
    [refused] = params.set(d_safe=-1.0)
    assert not refused.successful
    assert 'd_safe' in refused.reason
    assert params.get('d_safe') == [0.0]  # the model's: 0.2 m on the burger
    [refused] = params.set(d_safe=0.1)  # the burger's body reaches 0.105 m from its centre
    assert not refused.successful and 'does not clear the robot itself' in refused.reason

    # Atomic: one bad value refuses the whole change, with the reason naming it.
    result = params.set_atomically(d_safe=0.3, method='dwa')
    assert not result.successful and 'method' in result.reason
    assert params.get('d_safe', 'method') == [0.0, method]

    [accepted] = params.set(d_safe=0.3)
    assert accepted.successful, accepted.reason
    assert params.get('d_safe') == [0.3]


def _plan_wall_clearance(world: World, plan: Path) -> float:
    pts = conv.path_from_msg(plan)
    # Sample the plan's segments densely and measure against the real wall segments.
    samples = np.concatenate([np.linspace(a, b, 20) for a, b in zip(pts[:-1], pts[1:],
                                                                      strict=True)])
    return float(point_segment_distance(samples, world.a, world.b).min())


@needs_refine
def test_navigator__bigger_d_safe_keeps_the_plan_farther_from_the_wall_or_stops(
        ros, untrained_policy):
    # A wall 0.8 m ahead, the goal behind it. With d_safe 0.15 the robot drives a plan that
    # comes closer to the wall than 0.6 m; after d_safe := 0.6 every tick must either keep
    # 0.6 m in its plan or stop (refinement infeasible) instead of driving the old plan.
    world = World.room(extra=[((0.8, -2.0), (0.8, 2.0))])
    robot, _, status = start(ros, untrained_policy, world, drive=False, d_safe=0.15)
    plans = ros.session.record(Path, f'{NS}/plan')
    robot.send_goal(2.0, 0.0)

    def ticks(since):
        """(status, plan clearance) of the ticks since ``since``, paired by stamp."""
        clearance = {round(conv.stamp_to_sec(p.header.stamp), 9): _plan_wall_clearance(world, p)
                     for p in plans.messages(since)}
        return [(m, clearance[m['stamp']]) for m in status.messages(since)
                if 'cmd' in m and m['stamp'] in clearance]

    t0 = time.monotonic()
    before = wait_until(lambda: len(ticks(t0)) >= 5 and ticks(t0), 15.0, '5 planned ticks')
    assert {m['state'] for m, _ in before} == {'navigating'}
    assert min(c for _, c in before) >= 0.15 - 0.03
    assert min(c for _, c in before) < 0.6 - 0.03, 'the old plans must violate the new d_safe'

    params = ParamClient(ros.session.node, f'{NS}/navigator')
    [result] = params.set(d_safe=0.6)
    assert result.successful, result.reason
    t1 = time.monotonic() + 0.3  # ticks that started before the change may still arrive
    after = wait_until(lambda: len(ticks(t1)) >= 5 and ticks(t1), 15.0, '5 ticks after')
    print('before', [(m['state'], c) for m, c in before])
    print('after', [(m['state'], c) for m, c in after])
    for msg, clearance in after:
        if msg['state'] == 'stopped':
            assert 'd_safe' in msg['reason'] and msg['cmd'][0] == 0.0, msg
        else:
            assert msg['state'] == 'navigating' and clearance >= 0.6 - 0.03, (msg, clearance)


# -- the fleet -------------------------------------------------------------------------------
def test_navigators__see_each_other_on_fleet_states_and_drop_a_silent_one(
        ros, untrained_policy):
    world = World.room()
    poses = {'/tb3_0': (-1.0, 0.5, 0.0), '/tb3_1': (1.0, -0.5, math.pi)}
    fleet = ros.session.record(Odometry, '/fleet/states', qos_profile_sensor_data,
                               convert=conv.fleet_state_from_msg)
    procs, statuses = {}, {}
    for ns, pose in poses.items():
        _, procs[ns], statuses[ns] = start(ros, untrained_policy, world, pose, ns=ns,
                                           drive=False, fleet_timeout_s=1.0)
    for ns, pose in poses.items():
        name = ns.strip('/')
        _, state = fleet.wait_for(lambda s, name=name: s.name == name, timeout=10.0)
        assert state.pose == pytest.approx(pose, abs=0.02), 'initial_pose ∘ odom'
        other = 'tb3_1' if name == 'tb3_0' else 'tb3_0'
        statuses[ns].wait_for(lambda m, other=other: m['fleet'] == [other], timeout=10.0,
                              what=f'{name} hearing only {other} (own echo ignored)')

    assert procs['/tb3_1'].stop() == 0
    t_stop = time.monotonic()
    t_gone, _ = statuses['/tb3_0'].wait_for(lambda m: m['fleet'] == [], timeout=5.0,
                                           since=t_stop)
    assert t_gone - t_stop <= 1.0 + 0.5
