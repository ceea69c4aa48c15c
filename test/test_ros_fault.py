"""
The fault matrix (issue 13): what the navigator does on each fault, over real DDS.

Real ``navigator`` processes on an isolated domain, scripted Turtlebot3 burgers in the test
process (:class:`ros_helpers.Tb3StandIn`: LDS-01 scans at 5 Hz, odometry integrating the
commands). Cases that need the same set-up run in parallel robots of one test (their own
namespaces and worlds) to keep the suite short; the README's fault table lists them.
"""

import math
import re
import signal
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from ros_helpers import (
    first_zero_after,
    MAX_ANG_VEL,
    MAX_LIN_VEL,
    moving,
    NAVIGATOR,
    ParamClient,
    PLUMBING_METHOD,
    start_robots,
    wait_until,
    World,
)
from sensor_msgs.msg import LaserScan

from gnn_rl_nav.core.health import Level
from gnn_rl_nav.ros import conversions as conv
from gnn_rl_nav.ros.diagnostics import level_of

pytestmark = pytest.mark.slow

START_TIMEOUT = 120.0  # [s] several navigators importing torch at once on a busy machine
WALL_X = 0.65  # [m] the wall ahead of the blind-sensor robots


def start(ros, policy, robots: dict, **params):
    """Start ``robots`` (namespace -> (world, start pose, stand-in kwargs)); see start_robots."""
    return start_robots(ros, policy, robots, START_TIMEOUT, **params)


def blind_scan(kind: str) -> LaserScan:
    """Build an LDS-01 scan where nothing returns, in each way a driver says so."""
    value = {'zero': 0.0, 'nan': math.nan, 'inf': math.inf, 'beyond': 12.0}[kind]
    return LaserScan(angle_min=0.0, angle_max=2 * math.pi, angle_increment=2 * math.pi / 360,
                     scan_time=0.2, range_min=0.12, range_max=3.5, ranges=[value] * 360)


class Repeater:
    """Call ``fn`` at ``hz`` on a background thread until stopped."""

    def __init__(self, fn, hz: float):
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(fn, 1.0 / hz), daemon=True)
        self._thread.start()

    def _run(self, fn, period):
        while not self._stop.wait(period):
            fn()

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5.0)


# -- 1. blind LiDAR ---------------------------------------------------------------------------
def test_navigator__blind_lidar_of_every_kind_stops_says_so_and_resumes_on_returns(
        ros, untrained_policy):
    kinds = ('zero', 'nan', 'inf', 'beyond')
    robots = {f'/blind_{k}': (World.room(extra=[((WALL_X, -2.0), (WALL_X, 2.0))]),
                              (0.0, 0.0, 0.0), {'drive': False}) for k in kinds}
    out = start(ros, untrained_policy, robots)
    for robot, _, _ in out.values():
        robot.send_goal(2.5, 0.0)
    for ns, (robot, _, _) in out.items():
        wait_until(lambda r=robot: any(moving(c) for c in r.cmds), 20.0, f'{ns} driving')
    # The LiDAR dies: every scan from now on says "no return" (its way).
    pubs = []
    for kind, (robot, _, _) in zip(kinds, out.values(), strict=True):
        robot.scan_enabled = False
        pubs.append(Repeater(lambda r=robot, k=kind: r.publish_raw_scan(blind_scan(k)), 5.0))
    t_blind = time.monotonic()
    try:
        for ns, (_, _, status) in out.items():
            _, msg = status.wait_for(lambda m: m['state'] == 'stopped', 5.0, since=t_blind,
                                     what=f'{ns} stopped on a blind LiDAR')
            assert 'LiDAR' in msg['reason'], msg
        time.sleep(2.0)
        for ns, (robot, _, status) in out.items():
            t_zero = first_zero_after(robot, t_blind)
            assert t_zero - t_blind < 1.0, f'{ns} stopped {t_zero - t_blind:.2f} s late'
            late = robot.cmds_since(t_zero)
            assert late and not any(moving(c) for c in late), f'{ns} drove blind'
            assert status.last()['state'] == 'stopped'
    finally:
        for pub in pubs:
            pub.stop()
    # The LiDAR comes back: the robots drive again.
    for robot, _, _ in out.values():
        robot.scan_enabled = True
    t_back = time.monotonic()
    for ns, (robot, _, _) in out.items():
        wait_until(lambda r=robot: any(moving(c) for c in r.cmds_since(t_back)), 10.0,
                   f'{ns} driving once the LiDAR returns')


def test_navigator__an_empty_scan_from_start_up_holds_it_until_require_first_return_is_off(
        ros, untrained_policy):
    # Nothing within 3.5 m: every scan is "no return" from the start. A dead LiDAR reads the
    # same, so by default the robot waits for a first return; off, it drives (a robot that
    # starts in the open), and switching it off live releases a waiting robot.
    robots = {'/wait': (World.room(half=7.5), (0.0, 0.0, 0.0), {'drive': False}),
              '/open': (World.room(half=7.5), (0.0, 0.0, 0.0),
                        {'drive': False, 'params': {'require_first_return': False}})}
    out = start(ros, untrained_policy, robots)
    for robot, _, _ in out.values():
        robot.send_goal(3.0, 0.0)
    robot, _, status = out['/open']
    status.wait_for(lambda m: m['state'] == 'navigating', 15.0, what='/open navigating')
    wait_until(lambda: any(moving(c) for c in robot.cmds), 10.0, '/open driving')
    robot, _, status = out['/wait']
    t0 = time.monotonic()
    _, msg = status.wait_for(lambda m: m['goal'] is not None, 15.0, what='/wait has the goal')
    time.sleep(2.0)
    msg = status.last()
    assert msg['state'] == 'stopped' and 'since start-up' in msg['reason'], msg
    assert not any(moving(c) for c in robot.cmds), '/wait drove on a LiDAR that never returned'
    [answer] = ParamClient(ros.session.node, '/wait/navigator').set(require_first_return=False)
    assert answer.successful, answer.reason
    wait_until(lambda: any(moving(c) for c in robot.cmds_since(t0)), 10.0,
               '/wait driving once require_first_return is off')


# -- 2. speed limits and the robot model ------------------------------------------------------
def test_navigator__speed_limits_above_the_robot_model_are_refused_at_start_and_live(
        ros, untrained_policy):
    bad = {'lin': {'max_lin_vel': 1.5},
           'ang': {'max_ang_vel': 10.0},
           'waffle': {'robot_model': 'waffle_pi', 'max_ang_vel': 2.84}}
    procs = {k: ros.navigator(f'/bad_{k}', {'policy': str(untrained_policy), **v})
             for k, v in bad.items()}
    out = start(ros, untrained_policy, {'/tb3_0': (World.room(), (0.0, 0.0, 0.0),
                                                   {'drive': False})})
    for proc in procs.values():
        assert proc.wait(timeout=START_TIMEOUT) == 2, proc.output()
        err = proc.stderr()
        assert 'above the' in err and 'limit' in err, err
    params = ParamClient(ros.session.node, '/tb3_0/navigator')
    [refused] = params.set(max_lin_vel=0.5)
    assert not refused.successful and '0.22' in refused.reason
    [accepted] = params.set(max_lin_vel=0.1)
    assert accepted.successful, accepted.reason
    robot, _, status = out['/tb3_0']
    robot.send_goal(2.0, 0.0)
    wait_until(lambda: len(robot.cmds) > 10, 15.0, 'commands')
    assert all(abs(v) <= 0.1 + 1e-9 and abs(w) <= MAX_ANG_VEL + 1e-9 for _, v, w in robot.cmds)


# -- 3. read-only while running ---------------------------------------------------------------
def test_navigator__identity_and_message_type_are_read_only_while_running(
        ros, untrained_policy):
    out = start(ros, untrained_policy, {'/tb3_0': (World.room(), (0.0, 0.0, 0.0),
                                                   {'drive': False})})
    params = ParamClient(ros.session.node, '/tb3_0/navigator')
    for name, value in (('cmd_vel_stamped', False), ('robot_name', 'tb3_1'),
                        ('world_frame', 'odom'), ('initial_pose', [1.0, 0.0, 0.0]),
                        ('robot_model', 'waffle_pi')):
        [result] = params.set(**{name: value})
        assert not result.successful and 'read-only' in result.reason, (name, result.reason)
    assert params.get('cmd_vel_stamped', 'robot_name') == [True, '']
    robot, _, status = out['/tb3_0']
    robot.send_goal(2.0, 0.0)
    wait_until(lambda: robot.cmds, 10.0, 'commands of the unchanged type')
    assert status.last()['robot'] == 'tb3_0'


# -- 4. stop latency --------------------------------------------------------------------------
@pytest.mark.parametrize('sensor', ['scan', 'odom'])
def test_navigator__stops_within_sensor_timeout_even_when_a_tick_takes_a_second(
        ros, untrained_policy, tmp_path, sensor):
    timeout = 0.5
    robot_ns = '/tb3_0'
    robot = ros.stand_in(World.room(), robot_ns, (0.0, 0.0, 0.0), drive=False)
    status = ros.session.status(robot_ns)
    proc = ros.navigator(robot_ns, {'method': PLUMBING_METHOD, 'policy': str(untrained_policy),
                                    'sensor_timeout_s': timeout},
                         extra_env={'GNN_RL_NAV_TEST_BUSY_TICK_S': '1.0'})
    wait_until(lambda: status.last() is not None or not proc.alive(), START_TIMEOUT, 'status')
    robot.send_goal(2.0, 0.0)
    wait_until(lambda: any(moving(c) for c in robot.cmds), 20.0, 'a moving command')
    status.wait_for(lambda m: m['tick_ms'] >= 900.0, 10.0, what='a tick of a second')
    setattr(robot, f'{sensor}_enabled', False)
    t_off = time.monotonic()
    zero = wait_until(lambda: [c for c in robot.cmds_since(t_off) if not moving(c)],
                      timeout + 2.0, 'a zero command')[0]
    # (read now: a scan being published as the flag fell still went out after t_off)
    last = robot.scans_sent[-1] if sensor == 'scan' else t_off
    assert zero[0] - last <= timeout + 0.1, f'zero {zero[0] - last:.3f} s after the last reading'
    time.sleep(1.5)  # the slow tick that was running must not send a moving command after it
    assert not any(moving(c) for c in robot.cmds_since(zero[0]))


def test_navigator__odometry_stamped_too_long_ago_counts_as_stale(ros, untrained_policy):
    out = start(ros, untrained_policy, {'/tb3_0': (World.room(), (0.0, 0.0, 0.0),
                                                   {'drive': False})}, sensor_timeout_s=0.5)
    robot, _, status = out['/tb3_0']
    robot.send_goal(2.0, 0.0)
    wait_until(lambda: any(moving(c) for c in robot.cmds), 15.0, 'a moving command')
    robot.odom_enabled = False

    def late_odom():  # delivered now, measured 0.7 s ago (a delayed link)
        msg = Odometry()
        stamp = robot.get_clock().now().nanoseconds * 1e-9 - 0.7
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp), int(stamp % 1 * 1e9)
        msg.pose.pose.orientation.w = 1.0
        robot.publish_raw_odom(msg)

    pub = Repeater(late_odom, 20.0)
    t0 = time.monotonic()
    try:
        _, msg = status.wait_for(lambda m: m['state'] == 'stopped', 3.0, since=t0)
        assert 'odom' in msg['reason']
        time.sleep(1.0)
        t_zero = first_zero_after(robot, t0)
        assert t_zero - t0 < 1.0
        assert not any(moving(c) for c in robot.cmds_since(t_zero))
    finally:
        pub.stop()


# -- 5. /fleet/states -------------------------------------------------------------------------
def fleet_msg(name, x, y, stamp, vx=0.0, vy=0.0):
    return conv.fleet_state_to_msg(name, stamp, (x, y, 0.0), (vx, vy), 0.0, 'map')


def stamp_in(node, dt: float = 0.0):
    t = node.get_clock().now().nanoseconds * 1e-9 + dt
    return conv.Time(sec=int(t), nanosec=int(t % 1 * 1e9))


def test_navigator__a_phantom_ahead_does_not_push_it_an_occluded_neighbour_does(
        ros, untrained_policy):
    # phantom: claimed 0.35 m ahead of the robot at (0, 0); its LiDAR sees open space there.
    # occluded: claimed 1.5 m ahead of the robot at (0, 10), behind a wall 0.8 m ahead of it.
    # (The two robots are 10 m apart, out of each other's comm_radius. A wall 1.5 m behind the
    # phantom's robot gives its LiDAR a return: require_first_return.)
    starts = {'/ph': (0.0, 0.0, 0.0), '/oc': (0.0, 10.0, 0.0)}
    world = World.room(half=12.0, extra=[((0.8, 8.0), (0.8, 12.0)), ((-1.5, -2.0), (-1.5, 2.0))])
    out = start(ros, untrained_policy, {ns: (world, pose, {'drive': False})
                                        for ns, pose in starts.items()})
    pub = ros.session.node.create_publisher(Odometry, '/fleet/states', 10)
    node = ros.session.node

    def claims():
        pub.publish(fleet_msg('ghost', 0.35, 0.0, stamp_in(node)))
        pub.publish(fleet_msg('hidden', 1.5, 10.0, stamp_in(node)))

    rep = Repeater(claims, 10.0)
    try:
        for ns, (x, y, _) in starts.items():
            out[ns][0].send_goal(x + 2.5, y)
        _, ph = out['/ph'][2].wait_for(lambda m: 'ghost' in m.get('phantoms', []), 15.0,
                                       what='the phantom found out')
        assert 'ghost' not in ph['fleet']
        out['/oc'][2].wait_for(lambda m: 'hidden' in m['fleet'], 15.0,
                               what='the occluded neighbour used')
        t0 = time.monotonic()
        time.sleep(2.0)
        statuses = [m for m in out['/ph'][2].messages(t0) if 'cmd' in m]
        assert statuses and all('ghost' not in m['fleet'] for m in statuses)
    finally:
        rep.stop()


def test_navigator__refuses_future_stale_and_jumping_fleet_states(ros, untrained_policy):
    out = start(ros, untrained_policy, {'/tb3_0': (World.room(), (0.0, 0.0, 0.0),
                                                   {'drive': False})}, phantom_tolerance=0.0)
    _, _, status = out['/tb3_0']
    pub = ros.session.node.create_publisher(Odometry, '/fleet/states', 10)
    node = ros.session.node
    flip = [1.0]

    def claims():
        pub.publish(fleet_msg('ok', 1.0, 1.0, stamp_in(node)))
        pub.publish(fleet_msg('future', 1.0, -1.0, stamp_in(node, 10.0)))
        pub.publish(fleet_msg('stale', -1.0, 1.0, stamp_in(node, -5.0)))
        flip[0] = -flip[0]
        pub.publish(fleet_msg('jumper', -1.0, 1.5 * flip[0], stamp_in(node)))  # 3 m per 0.1 s
        pub.publish(fleet_msg('tb3_0', 2.0, -1.0, stamp_in(node)))  # a robot under its name

    rep = Repeater(claims, 10.0)
    try:
        t0 = time.monotonic()
        time.sleep(3.0)
        heard = [m['fleet'] for m in status.messages(t0 + 1.0)]
        assert heard and all(f in (['ok'], ['jumper', 'ok']) for f in heard), heard
        # the jumper's first state is taken, every later one is a jump: it times out
        assert sum(f == ['ok'] for f in heard) >= 0.5 * len(heard), heard
        refused = status.last()['fleet_refused']
        assert refused.get('future') and refused.get('stale') and refused.get('jump'), refused
        assert refused.get('name_clash') and refused.get('own_name'), refused  # + its echo
        log = out['/tb3_0'][1].output()
        assert 'another robot publishes fleet states as' in log
        # (stamped 10 s ahead and 5 s ago when sent; the hop and the reader add a little)
        ahead = re.search(r"fleet states from 'future' are stamped ([\d.]+) s ahead", log)
        ago = re.search(r"fleet states from 'stale' are stamped ([\d.]+) s ago", log)
        assert ahead and 9.0 < float(ahead[1]) <= 10.05 and 'chrony' in log, log
        assert ago and 4.95 <= float(ago[1]) < 6.0, log
    finally:
        rep.stop()


FLOOD = r"""
import math, random, sys, time
import rclpy
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from gnn_rl_nav.ros import conversions as conv
rate, seconds, mode = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
rclpy.init()
node = rclpy.create_node('flood')
pub = node.create_publisher(Odometry, '/fleet/states',
                            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
time.sleep(2.0)  # discovery
rng = random.Random(0)
t_end, i = time.monotonic() + seconds, 0
t_next = time.monotonic()
while time.monotonic() < t_end:
    stamp = node.get_clock().now().to_msg()
    if mode == 'rotating':
        name, x, y = f'flood_{i % 100000}', rng.uniform(-20, 20), rng.uniform(-20, 20)
    else:  # a large fleet: robot k on a 40 x 25 grid every 1.2 m, around the origin
        k = i % 1000
        name, x, y = f'r{k}', (k % 40 - 19.5) * 1.2, (k // 40 - 12) * 1.2
    pub.publish(conv.fleet_state_to_msg(name, stamp, (x, y, 0.0), (0.0, 0.0), 0.0, 'map'))
    i += 1
    t_next += 1.0 / rate
    delay = t_next - time.monotonic()
    if delay > 0:
        time.sleep(delay)
print(f'sent {i} in {seconds} s', flush=True)
"""


def test_navigator__a_flood_of_rotating_names_does_not_hide_a_real_neighbour(
        ros, untrained_policy, tmp_path):
    world = World.room()
    # the real neighbour: a burger standing 1.5 m ahead (its disc is in the scans), its state
    # published at 10 Hz as a navigator would
    ros.stand_in(world, '/real', (1.5, 0.0, math.pi), drive=False)
    out = start(ros, untrained_policy, {'/tb3_0': (world, (0.0, 0.0, 0.0), {'drive': False})})
    _, _, status = out['/tb3_0']
    pub = ros.session.node.create_publisher(Odometry, '/fleet/states', 10)
    rep = Repeater(lambda: pub.publish(fleet_msg('real', 1.5, 0.0,
                                                 stamp_in(ros.session.node))), 10.0)
    flood = subprocess.Popen([sys.executable, '-c', FLOOD, '1700', '12', 'rotating'],
                             env=ros.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True)
    try:
        status.wait_for(lambda m: 'real' in m['fleet'], 15.0, what='the real neighbour')
        time.sleep(3.0)  # the flood is on
        t0 = time.monotonic()
        time.sleep(6.0)
        ticks = status.messages(t0)
        used = sum('real' in m['fleet'] for m in ticks)
        print(f'real neighbour used in {used} of {len(ticks)} ticks; '
              f'refused {status.last().get("fleet_refused")}')
        assert len(ticks) >= 20 and used >= 0.95 * len(ticks)
        assert flood.poll() is None, 'the flood ended before the measurement did'
    finally:
        rep.stop()
        sent = flood.communicate(timeout=30)[0]
        print(sent)


def test_navigator__a_large_fleet_keeps_the_nearest_neighbours_within_comm_radius(
        ros, untrained_policy):
    # 1,000 robots on a grid; the robot at (0.6, 0.6) must keep those within 3.5 m, not the
    # first ~100 that fit (phantom check off: there are no discs in this world).
    pose = (0.6, 0.6, 0.0)
    out = start(ros, untrained_policy, {'/me': (World.room(half=30.0), pose, {'drive': False})},
                phantom_tolerance=0.0, max_neighbours=6)
    _, _, status = out['/me']
    flood = subprocess.Popen([sys.executable, '-c', FLOOD, '2000', '10', 'grid'], env=ros.env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    k = np.arange(1000)
    xy = np.stack(((k % 40 - 19.5) * 1.2, (k // 40 - 12) * 1.2), -1)
    want = {f'r{i}' for i in np.flatnonzero(np.hypot(*(xy - pose[:2]).T) <= 3.5)}
    try:
        _, msg = status.wait_for(lambda m: set(m['fleet']) == want, 20.0,
                                 what=f'the {len(want)} robots within comm_radius')
    finally:
        flood.communicate(timeout=30)


# -- 6. configuration mistakes at start-up ----------------------------------------------------
def test_navigator__configuration_mistakes_refuse_start_up_with_one_line(ros, tmp_path):
    typo = tmp_path / 'typo.yaml'
    typo.write_text('/**:\n  ros__parameters:\n    d_saef: 0.3\n')
    other = tmp_path / 'other.yaml'
    other.write_text('/tb3_1/navigatr:\n  ros__parameters:\n    d_safe: 0.3\n')
    broken = tmp_path / 'broken.yaml'
    broken.write_text('/**:\n  ros__parameters:\n    d_safe: [0.3\n')
    cases = {  # name: (arguments after --ros-args, what the line must say)
        'param': (['-p', 'd_saef:=0.3'], ["'d_saef'", "'d_safe'"]),
        'yaml_param': (['--params-file', str(typo)], ["'d_saef'", "'d_safe'"]),
        'no_entry': (['--params-file', str(other)], ['no entry', '/tb3_0/navigator']),
        'yaml_syntax': (['--params-file', str(broken)], ['YAML', 'line']),
        'namespace': (['-r', '__ns:=/tb3-0'], ['namespace']),
        'remap': (['-r', 'cmd_vel:=:x'], ['remap']),
        # the waffle pi's body (R 0.22 m) would reach past a 0.2 m clearance of its centre
        'd_safe_body': (['-p', 'robot_model:=waffle_pi', '-p', 'd_safe:=0.2'],
                        ['d_safe 0.2 m does not clear the robot itself', 'waffle_pi']),
    }
    procs = {}
    for name, (args, _) in cases.items():
        ns = [] if name == 'namespace' else ['-r', '__ns:=/tb3_0']
        procs[name] = subprocess.Popen([str(NAVIGATOR), '--ros-args', *ns, *args],
                                       env=ros.env, stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True)
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=START_TIMEOUT)
        lines = [ln for ln in (out + err).splitlines() if ln.strip()]
        assert proc.returncode == 2, (name, out, err)
        assert len(lines) == 1 and 'Traceback' not in err, (name, lines)
        for text in cases[name][1]:
            assert text in lines[0], (name, lines[0])


# -- 7. goals, odometry, signals --------------------------------------------------------------
def test_navigator__refused_goals_cancel_the_previous_goal_and_stop_it(ros, untrained_policy):
    cases = {'/frame': ('odom', (2.0, 1.0)), '/far': ('map', (1e6, 0.0))}
    out = start(ros, untrained_policy, {ns: (World.room(), (0.0, 0.0, 0.0), {'drive': False})
                                        for ns in cases})
    for robot, _, _ in out.values():
        robot.send_goal(2.0, 0.0)
    for ns, (robot, _, _) in out.items():
        wait_until(lambda r=robot: any(moving(c) for c in r.cmds), 15.0, f'{ns} driving')
    t0 = time.monotonic()
    for ns, (frame, goal) in cases.items():
        out[ns][0].send_goal(*goal, frame=frame)
    for ns, (robot, _, status) in out.items():
        _, msg = status.wait_for(lambda m: m['goal'] is None, 5.0, since=t0,
                                 what=f'{ns} goal cancelled')
        assert msg['state'] == 'stopped' and 'refused' in msg['reason'], msg
        time.sleep(0.5)
        cmds = robot.cmds_since(t0)
        assert cmds and not moving(cmds[-1]), f'{ns} still driving: {cmds[-3:]}'
        t_zero = first_zero_after(robot, t0)
        assert t_zero - t0 < 1.0, f'{ns} stopped {t_zero - t0:.2f} s after the refused goal'
        assert not any(moving(c) for c in robot.cmds_since(t_zero))


def test_navigator__odometry_jump_stops_it_until_odometry_is_consistent(ros, untrained_policy):
    out = start(ros, untrained_policy, {'/tb3_0': (World.room(), (0.0, 0.0, 0.0),
                                                   {'drive': False})})
    robot, _, status = out['/tb3_0']
    robot.send_goal(2.0, 0.0)
    wait_until(lambda: any(moving(c) for c in robot.cmds), 15.0, 'a moving command')
    robot.odom_enabled = False

    def jumped():
        msg = Odometry()
        msg.header.stamp = robot.get_clock().now().to_msg()
        msg.pose.pose.position.x = 100.0
        msg.pose.pose.orientation.w = 1.0
        robot.publish_raw_odom(msg)

    pub = Repeater(jumped, 20.0)
    t0 = time.monotonic()
    try:
        _, msg = status.wait_for(lambda m: m['state'] == 'stopped', 3.0, since=t0)
        assert 'odometry jumped' in msg['reason'], msg
        time.sleep(1.0)
        t_zero = first_zero_after(robot, t0)
        assert t_zero - t0 < 1.0
        assert not any(moving(c) for c in robot.cmds_since(t_zero))
    finally:
        pub.stop()
    robot.odom_enabled = True
    t1 = time.monotonic()
    wait_until(lambda: any(moving(c) for c in robot.cmds_since(t1)), 5.0,
               'driving again on consistent odometry')


def test_navigator__a_goal_inside_an_obstacle_ends_stuck_with_the_reason(
        ros, shipped_policy):
    # A closed box around the goal: no way in. The robot must not "navigate" forever.
    box = [((1.2, -0.4), (2.0, -0.4)), ((2.0, -0.4), (2.0, 0.4)), ((2.0, 0.4), (1.2, 0.4)),
           ((1.2, 0.4), (1.2, -0.4))]
    out = start(ros, shipped_policy, {'/tb3_0': (World.room(extra=box), (0.0, 0.0, 0.0), {})},
                method='gnn-rl-apf-lagrangian', stuck_timeout_s=6.0)
    robot, _, status = out['/tb3_0']
    robot.send_goal(1.6, 0.0)
    _, msg = status.wait_for(lambda m: m['state'] == 'stuck', 60.0, what='stuck')
    assert 'no progress' in msg['reason'] and msg['goal'] is None
    assert not robot.trace.collided, robot.trace.collision_reason
    time.sleep(0.5)
    assert robot.cmds and not moving(robot.cmds[-1])


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_navigator__a_signal_sends_zero_and_exits_within_a_second(ros, untrained_policy, sig):
    out = start(ros, untrained_policy, {'/tb3_0': (World.room(), (0.0, 0.0, 0.0),
                                                   {'drive': False})})
    robot, proc, _ = out['/tb3_0']
    robot.send_goal(2.0, 0.0)
    wait_until(lambda: any(moving(c) for c in robot.cmds), 15.0, 'a moving command')
    t0 = time.monotonic()
    proc.proc.send_signal(sig)
    rc = proc.wait(timeout=15.0)
    took = time.monotonic() - t0
    assert rc == 0 and took < 1.0, f'exit {rc} after {took:.2f} s'
    wait_until(lambda: robot.cmds_since(t0), 2.0, 'the last command')
    assert not moving(robot.cmds[-1])


def test_navigator__keeps_the_robot_stopped_when_its_world_is_killed(ros, untrained_policy):
    # kill -9 of the world: scans and odometry stop at once, without a word.
    out = start(ros, untrained_policy, {'/tb3_0': (World.room(), (0.0, 0.0, 0.0),
                                                   {'drive': False})})
    robot, proc, status = out['/tb3_0']
    robot.send_goal(2.0, 0.0)
    wait_until(lambda: any(moving(c) for c in robot.cmds), 15.0, 'a moving command')
    robot.scan_enabled = robot.odom_enabled = False
    t0 = time.monotonic()
    _, msg = status.wait_for(lambda m: m['state'] == 'stopped', 2.0, since=t0)
    time.sleep(1.0)
    assert proc.alive() and not moving(robot.cmds[-1])
    assert all(abs(v) <= MAX_LIN_VEL and abs(w) <= MAX_ANG_VEL for _, v, w in robot.cmds)


def test_navigator__goal_in_odom_frame_is_counted_as_a_bad_goal(ros, untrained_policy):
    out = start(ros, untrained_policy, {'/tb3_0': (World.room(), (0.0, 0.0, 0.0),
                                                   {'drive': False})})
    robot, _, status = out['/tb3_0']
    wait_until(lambda: robot.goal_pub.get_subscription_count() > 0, 10.0, 'goal reader')
    msg = PoseStamped()
    msg.header.frame_id = 'odom'
    robot.goal_pub.publish(msg)
    status.wait_for(lambda m: m['bad_messages']['goal'] >= 1, 5.0)


# -- another node on the robot's cmd_vel --------------------------------------------------------
def test_navigator__another_cmd_vel_publisher_holds_it_as_a_fault_until_it_goes(
        ros, untrained_policy):
    # A teleop left running, a second navigator, a stray script: the base would take both
    # nodes' commands. The rogue here sends zeros at 5 Hz, so every motion on the topic is the
    # navigator's; /shared_ok allows the sharing and keeps driving beside the same rogue.
    robots = {'/shared': (World.room(), (0.0, 0.0, 0.0), {'drive': False}),
              '/shared_ok': (World.room(), (0.0, 0.0, 0.0),
                             {'drive': False, 'params': {'allow_shared_cmd_vel': True}}),
              '/twist': (World.room(), (0.0, 0.0, 0.0), {'drive': False})}
    diag = ros.session.record(DiagnosticArray, '/diagnostics')
    out = start(ros, untrained_policy, robots)
    for robot, _, _ in out.values():
        robot.send_goal(2.5, 0.0)
    for ns, (robot, _, _) in out.items():
        wait_until(lambda r=robot: any(moving(c) for c in r.cmds), 20.0, f'{ns} driving')
    node = ros.session.node
    # /twist's rogue writes plain Twist, which its TwistStamped base never receives: no hold
    # (from a participant of its own: one participant has one type per topic)
    other = ros.new_session().node
    rogues = {ns: (other if ns == '/twist' else node).create_publisher(
        Twist if ns == '/twist' else TwistStamped, f'{ns}/cmd_vel', 10) for ns in out}
    zeros = {ns: Twist() if ns == '/twist' else TwistStamped() for ns in out}
    pub = Repeater(lambda: [r.publish(zeros[ns]) for ns, r in rogues.items()], 5.0)
    t_rogue = time.monotonic()
    try:
        robot, _, status = out['/shared']
        t_held, msg = status.wait_for(
            lambda m: m['state'] == 'stopped'
            and 'other nodes publish on /shared/cmd_vel' in m['reason'], 10.0, since=t_rogue,
            what='/shared held while another node publishes on cmd_vel')
        assert node.get_name() in msg['reason'], msg
        time.sleep(2.0)
        # (the rogue's zeros arrive too: the navigator's stop is read from its status; a tick
        # sends its command before its status)
        assert not any(moving(c) for c in robot.cmds_since(t_held + 0.2)), 'drove while shared'
        assert status.last()['state'] == 'stopped'
        # /diagnostics: ERROR (a fault, not an operator's hold), naming the other node
        diag.wait_for(lambda m: any(
            s.name == 'gnn_rl_nav: shared' and level_of(s) is Level.ERROR
            and 'other nodes publish on' in s.message for s in m.status), 10.0, since=t_held,
            what='an ERROR diagnostic of /shared naming the other cmd_vel publisher')
        for ns in ('/shared_ok', '/twist'):
            ok_robot, _, ok_status = out[ns]
            assert any(moving(c) for c in ok_robot.cmds_since(time.monotonic() - 1.0)), \
                f'{ns} stopped'
            assert ok_status.last()['state'] == 'navigating', ok_status.last()
    finally:
        pub.stop()
    for ns, r in rogues.items():
        (other if ns == '/twist' else node).destroy_publisher(r)
    t_gone = time.monotonic()
    robot, _, _ = out['/shared']
    wait_until(lambda: any(moving(c) for c in robot.cmds_since(t_gone)), 10.0,
               '/shared driving once the other publisher is gone')


# -- a LiDAR mounted turned round -----------------------------------------------------------------
def test_navigator__scan_mount_reads_a_lidar_turned_round_from_the_base_centre(
        ros, untrained_policy):
    # The LiDAR faces backward, 3 cm behind the centre (an LD08 put on turned): its beam 0 sees
    # what is behind the robot. With scan_mount the wall 0.65 m ahead is where it is; were the
    # mount ignored, the wall would read as behind the robot and the way ahead as free.
    mount = (-0.03, 0.0, math.pi)
    robots = {'/turned': (World.room(extra=[((WALL_X, -2.0), (WALL_X, 2.0))]), (0.0, 0.0, 0.0),
                          {'scan_mount': mount, 'params': {'scan_mount': list(mount)}})}
    out = start(ros, untrained_policy, robots)
    robot, _, status = out['/turned']
    robot.send_goal(2.5, 0.0)
    status.wait_for(lambda m: m['goal'] is not None, 15.0, what='/turned has the goal')
    time.sleep(8.0)
    assert not robot.trace.collided, robot.trace.collision_reason
    assert robot.trace.min_wall_clearance > 0.15, robot.trace.min_wall_clearance
    assert robot.pose[0] < WALL_X - 0.15
    # it drove (a robot that never moved would pass the above too)
    assert any(moving(c) for c in robot.cmds)
    assert np.hypot(*(robot.pose[:2] - np.asarray(robot.start[:2]))) > 0.05, robot.pose
