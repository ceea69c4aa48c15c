"""
The ``fake_robot`` node in ``sim`` mode: a fleet of simulated Turtlebot3s over real DDS.

Each test starts the installed ``fake_robot`` script in its own process on an isolated domain
and plays the navigators' part from the test process: it publishes ``cmd_vel`` and reads
``odom``, ``scan``, ``goal_pose`` and ``/fake_world/status``.
"""

import math
from pathlib import Path
import sys
import time

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.qos import (
    DurabilityPolicy,
    qos_profile_sensor_data,
    QoSProfile,
    ReliabilityPolicy,
)
from ros_helpers import median_period, ParamClient, wait_until
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String
import yaml

from gnn_rl_nav.core.status import WorldStatus
from gnn_rl_nav.ros import conversions as conv
from gnn_rl_nav.sim.world_file import load_world, world_from_dict

FAKE_ROBOT = Path(sys.executable).parent / 'fake_robot'
START_TIMEOUT = 60.0  # [s] torch import on a busy 2-core machine
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def start_world(ros, world, ns='/sim', **params):
    """Start ``fake_robot`` in sim mode; return (process, world status recorder) once it runs."""
    status = ros.session.record(String, '/fake_world/status', RELIABLE,
                                convert=lambda m: WorldStatus.from_json(m.data).to_dict())
    proc = ros.navigator(ns, {'mode': 'sim', 'world': str(world), **params},
                         executable=FAKE_ROBOT)
    wait_until(lambda: status.last() is not None or not proc.alive(), START_TIMEOUT,
               'the first world status')
    assert proc.alive(), proc.output()
    return proc, status


def odom_xy_yaw(msg: Odometry):
    (x, y, yaw), _ = conv.odom_to_pose_twist(msg)
    return x, y, yaw


def test_world_files__every_shipped_world_loads_and_scenario_worlds_take_overrides():
    worlds = sorted(p.stem for p in (Path(__file__).parents[1] / 'config' / 'worlds')
                    .glob('*.yaml'))
    assert {'circle4', 'circle4_small', 'single', 'circle10'} <= set(worlds)
    for name in worlds:
        spec = load_world(name)
        assert spec.robots == len(spec.starts) == len(spec.goals) >= 1, name
    circle = load_world('circle4')
    assert circle.names == ('tb3_0', 'tb3_1', 'tb3_2', 'tb3_3')
    for (sx, sy, _), (gx, gy) in zip(circle.starts, circle.goals, strict=True):
        # each goal the antipode of its start through the map's centre, across the circle
        assert (sx + gx, sy + gy) == pytest.approx(circle.map_size, abs=1e-4)
        assert 8.0 < math.dist((sx, sy), (gx, gy)) < 10.0
    assert load_world('circle4', robots=6).robots == 6
    single = load_world('single')
    assert single.circles == ((4.0, 4.0, 0.3),)


def test_world_files__explicit_world_checked_and_bad_keys_named():
    spec = world_from_dict({'map_size': [4, 3], 'namespace': 'robot{i}',
                            'obstacles': {'boxes': [[1, 1, 2, 2]]},
                            'robots': [{'start': [0.5, 0.5, 0], 'goal': [3.5, 2.5]}]})
    assert spec.names == ('robot0',) and spec.boxes == ((1.0, 1.0, 2.0, 2.0),)
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['robot'\]"):
        world_from_dict({'map_size': [4, 3], 'robot': []})
    with pytest.raises(ValueError, match=r'robots\[0\]\.goal must be a list of 2 numbers'):
        world_from_dict({'map_size': [4, 3], 'robots': [{'start': [0, 0, 0], 'goal': [1]}]})
    with pytest.raises(ValueError, match='unknown scenario'):
        world_from_dict({'scenario': 'nowhere'})
    with pytest.raises(ValueError, match=r'no config/worlds/atlantis\.yaml'):
        load_world('atlantis')


def test_fake_world__integrates_cmd_vel_into_odom_and_publishes_lds01_scans_best_effort(ros):
    # room2: tb3_1 starts at (5, 2) facing -x, the box [2.6, 3.4] x [1.5, 2.5] ahead of it.
    scans = ros.session.record(LaserScan, '/tb3_1/scan', qos_profile_sensor_data)
    odom = ros.session.record(Odometry, '/tb3_1/odom', RELIABLE)
    proc, status = start_world(ros, 'room2', cmd_timeout_s=0.0)  # the last command holds
    _, first = scans.wait_for(timeout=10.0)
    assert (len(first.ranges), first.angle_min) == (360, 0.0)
    assert (first.range_min, first.range_max) == pytest.approx((0.12, 3.5))
    assert first.angle_max == pytest.approx(2 * math.pi)
    assert first.ranges[0] == pytest.approx(5.0 - 3.4, abs=1e-3)  # ahead: the box
    assert first.ranges[180] == pytest.approx(1.0, abs=1e-3)  # behind: the wall at x = 6
    assert first.ranges[90] == pytest.approx(2.0, abs=1e-3)  # to its left (-y): wall at y = 0
    assert min(first.ranges) == 0.0, 'LDS-01: no return reads 0.0'
    infos = ros.session.node.get_publishers_info_by_topic('/tb3_1/scan')
    assert [i.qos_profile.reliability for i in infos] == [ReliabilityPolicy.BEST_EFFORT]
    _, o = odom.wait_for(timeout=5.0)
    assert odom_xy_yaw(o) == pytest.approx((0.0, 0.0, 0.0), abs=1e-6), 'odom starts at start'

    cmd = ros.session.node.create_publisher(TwistStamped, '/tb3_1/cmd_vel', 10)
    wait_until(lambda: cmd.get_subscription_count() > 0, 10.0, 'the cmd_vel subscription')
    msg = TwistStamped()
    msg.twist.linear.x, msg.twist.angular.z = 0.2, 0.5
    t0 = scans.items()[-1][0]
    cmd.publish(msg)
    t_moved, moved = odom.wait_for(lambda m: m.pose.pose.position.x > 0.3, timeout=10.0)
    cmd.publish(TwistStamped())
    t_stop, stopped = odom.wait_for(lambda m: m.twist.twist.linear.x == 0.0, since=t_moved,
                                    timeout=5.0)
    x, y, yaw = odom_xy_yaw(stopped)
    # A unicycle arc of radius v / w = 0.4 m, in the odom frame that starts at (5, 2, pi).
    assert y == pytest.approx(0.4 * (1 - math.cos(yaw)), abs=0.01)
    assert x == pytest.approx(0.4 * math.sin(yaw), abs=0.01)
    assert moved.twist.twist.linear.x == pytest.approx(0.2)
    assert moved.twist.twist.angular.z == pytest.approx(0.5)
    world = status.wait_for(lambda s: s['robots'][1]['cmd'] == [0.0, 0.0], since=t_stop,
                            timeout=5.0)[1]
    wx, wy, wyaw = world['robots'][1]['pose']
    assert (wx, wy) == pytest.approx((5.0 - x, 2.0 - y), abs=0.01)  # start ∘ odom
    assert math.remainder(wyaw - (math.pi + yaw), 2 * math.pi) == pytest.approx(0.0, abs=0.01)
    # The median period of the stamps: a stall of a busy machine (seen in CI: 3.9 Hz by the mean
    # of the arrivals) moves the mean, not the timer's period.
    assert 0.17 < median_period(scans.items(since=t0), stamped=True) < 0.23, 'LDS-01: 5 Hz'
    assert 0.04 < median_period(odom.items(since=t0), stamped=True) < 0.06, 'odom: 20 Hz'

    # A goal from elsewhere (RViz's "2D Goal Pose": volatile) is the robot's goal from then on.
    rviz = ros.session.node.create_publisher(PoseStamped, '/tb3_0/goal_pose', 1)
    wait_until(lambda: rviz.get_subscription_count() > 0, 10.0, 'the goal subscription')
    goal = PoseStamped()
    goal.header.frame_id = 'map'
    goal.pose.position.x, goal.pose.position.y = 2.0, 3.0
    rviz.publish(goal)
    _, s = status.wait_for(lambda m: m['robots'][0]['goal'] == [2.0, 3.0], timeout=5.0)
    assert s['goals_sent_t'] is not None and not s['done']
    assert proc.alive()


def test_fake_world__latched_goals_when_asked_arrival_and_collision_named(ros, tmp_path):
    world = tmp_path / 'duel.yaml'
    world.write_text(yaml.safe_dump({
        'map_size': [5.0, 2.0],
        'robots': [{'start': [1.0, 1.0, 0.0], 'goal': [4.0, 1.0]},
                   {'start': [1.6, 1.0, math.pi], 'goal': [0.5, 1.0]},
                   {'start': [3.5, 1.0, 0.0], 'goal': [3.8, 1.0]}]}))
    proc, status = start_world(ros, world, cmd_vel_stamped=False, cmd_timeout_s=0.0)
    assert status.last()['goals_sent_t'] is None
    params = ParamClient(ros.session.node, '/sim/fake_robot')
    [refused] = params.set(world='circle4')
    assert not refused.successful and 'read-only parameter: world' in refused.reason
    [ok] = params.set(send_goals=True)
    assert ok.successful, ok.reason
    goals = ros.session.record(PoseStamped, '/tb3_0/goal_pose', LATCHED)  # a late joiner
    _, goal = goals.wait_for(timeout=10.0)
    assert (goal.header.frame_id, goal.pose.position.x, goal.pose.position.y) == (
        'map', 4.0, 1.0)
    status.wait_for(lambda s: s['goals_sent_t'] is not None, timeout=5.0)

    pubs = [ros.session.node.create_publisher(Twist, f'/tb3_{i}/cmd_vel', 10)
            for i in range(3)]
    wait_until(lambda: all(p.get_subscription_count() for p in pubs), 10.0, 'cmd_vel subs')
    forward = Twist()
    forward.linear.x = 0.2
    for p in pubs:
        p.publish(forward)
    odom2 = ros.session.record(Odometry, '/tb3_2/odom', RELIABLE)
    odom2.wait_for(lambda m: m.pose.pose.position.x > 0.22, timeout=10.0)
    pubs[2].publish(Twist())
    _, s = status.wait_for(lambda s: s['done'], timeout=15.0, what='every robot done')
    names = {r['name']: r for r in s['robots']}
    assert names['tb3_2']['state'] == 'reached'
    assert names['tb3_2']['goal_distance'] < 0.25
    assert (names['tb3_0']['state'], names['tb3_0']['collision']) == ('collided', 'tb3_1')
    assert (names['tb3_1']['state'], names['tb3_1']['collision']) == ('collided', 'tb3_0')
    assert s['collided'] == 2 and s['reached'] == 1
    # A collision is a centre distance under 2 R_s = 0.21 m; status rounds to 0.1 mm.
    assert s['min_separation'] <= 0.21
    events = [e for m in status.messages() for e in m['events']]
    assert 'tb3_0 collided with tb3_1' in events and 'tb3_2 reached its goal' in events
    # A collided robot stays put: its odometry reports no motion from then on.
    frozen = names['tb3_0']['pose']
    _, later = status.wait_for(lambda m: m['t'] > s['t'] + 0.5, timeout=5.0)
    assert later['robots'][0]['pose'] == frozen
    assert proc.alive()


def test_fake_world__scan_mount_casts_each_scan_from_the_lidar(ros):
    # room2: tb3_1 at (5, 2) facing -x, the box [2.6, 3.4] x [1.5, 2.5] ahead, the wall x = 6
    # behind. Its LiDAR 0.08 m ahead of the centre (toward the box) and turned round: its beam
    # 0 looks at the wall behind the robot, its beam 180 at the box.
    scans = ros.session.record(LaserScan, '/tb3_1/scan', qos_profile_sensor_data)
    proc, _ = start_world(ros, 'room2', scan_mount=[0.08, 0.0, math.pi])
    _, first = scans.wait_for(timeout=10.0)
    assert first.ranges[0] == pytest.approx(1.0 + 0.08, abs=1e-3)  # the wall at x = 6
    assert first.ranges[180] == pytest.approx(5.0 - 0.08 - 3.4, abs=1e-3)  # the box
    assert first.ranges[270] == pytest.approx(2.0, abs=1e-3)  # the robot's left (-y): y = 0
    assert proc.alive()


def test_fake_world__a_silent_navigators_last_command_expires_and_the_robot_stops(ros):
    # A navigator killed mid-run sends no zero command: by default its last command must not
    # drive the robot on (cmd_timeout_s, 0.5 s), as a real Turtlebot3's would.
    odom = ros.session.record(Odometry, '/tb3_1/odom', RELIABLE)
    proc, _ = start_world(ros, 'room2')
    cmd = ros.session.node.create_publisher(TwistStamped, '/tb3_1/cmd_vel', 10)
    wait_until(lambda: cmd.get_subscription_count() > 0, 10.0, 'the cmd_vel subscription')
    msg = TwistStamped()
    msg.twist.linear.x = 0.2  # [m/s] toward the box 1.6 m ahead: no collision in 2 s
    for _ in range(5):  # 10 Hz for 0.5 s, then silence
        cmd.publish(msg)
        time.sleep(0.1)
    t_last = time.monotonic()
    t_moving, _ = odom.wait_for(lambda m: m.twist.twist.linear.x > 0.1, timeout=5.0)
    t_stop, stopped = odom.wait_for(lambda m: m.twist.twist.linear.x == 0.0, since=t_moving,
                                    timeout=10.0, what='the robot to stop')
    assert t_stop - t_last < 0.5 + 0.5, f'stopped {t_stop - t_last:.2f} s after the last command'
    time.sleep(1.0)
    later = odom.last()
    assert odom_xy_yaw(later) == pytest.approx(odom_xy_yaw(stopped), abs=1e-6)
    assert odom_xy_yaw(later)[0] < 0.3, 'it drove on long after the last command'
    assert proc.alive()


def test_fake_world__unknown_world_ends_the_node_naming_it(ros):
    proc = ros.navigator('/sim', {'mode': 'sim', 'world': 'atlantis'}, executable=FAKE_ROBOT)
    assert proc.wait(timeout=START_TIMEOUT) == 1
    assert "world 'atlantis': no such file" in proc.output()
