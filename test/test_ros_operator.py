"""
An operator's controls of real ``navigator`` processes over DDS (issue 15).

The lifecycle (``autostart:=false``, then configure / activate / deactivate / shutdown through
the node's lifecycle services, what ``ros2 lifecycle set`` calls), ``navigator/cancel``,
``navigator/pause`` / ``resume``, the latched fleet-wide ``/fleet/stop`` (obeyed by a navigator
started after it), and the goal's heading at arrival. Scripted Turtlebot3 burgers
(:class:`ros_helpers.Tb3StandIn`) in the test process.
"""

import math
import time

from geometry_msgs.msg import PoseStamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
import pytest
from ros_helpers import (
    first_zero_after,
    moving,
    PLUMBING_METHOD,
    start_robots,
    wait_until,
    World,
)
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from gnn_rl_nav.ros import conversions as conv
from gnn_rl_nav.ros.qos import FLEET_STOP_QOS

pytestmark = pytest.mark.slow

START_TIMEOUT = 120.0  # [s] navigators starting together on a busy 2-core machine
ONE_TICK_S = 0.1  # [s] the control period at the default 10 Hz
# A stop is "within one tick" when the first zero reaches the robot this soon after the
# operator's message left: one period, plus DDS's two hops on a loaded 2-core machine.
STOP_LATENCY_S = ONE_TICK_S + 0.1


def call(node, srv_type, name: str, request, timeout: float = 20.0):
    """Call a service from the test's node and return the response."""
    client = node.create_client(srv_type, name)
    wait_until(client.service_is_ready, timeout, f'service {name}')
    future = client.call_async(request)
    wait_until(future.done, timeout, f'an answer from {name}')
    return future.result()


def start(ros, policy, robots: dict, **params):
    """Start robots (namespace -> (start pose, extra params)), each in an empty room of its own."""
    return start_robots(ros, policy, {ns: (World.room(), pose, {'params': extra})
                                      for ns, (pose, extra) in robots.items()},
                        START_TIMEOUT, **params)


def assert_still(robot, since: float, what: str) -> None:
    late = robot.cmds_since(since)
    assert not any(moving(c) for c in late), f'{robot.name} moved while {what}'


def test_lifecycle__waits_unconfigured_then_configure_activate_deactivate_shutdown(
        ros, shipped_policy):
    ns = '/life'
    [(robot, proc, status)] = start(ros, shipped_policy, {ns: ((0.0, 0.0, 0.0), {})},
                                    autostart=False).values()
    node = ros.session.node

    def lifecycle_state() -> str:
        answer = call(node, GetState, f'{ns}/navigator/get_state', GetState.Request())
        return answer.current_state.label

    def change(transition: int) -> bool:
        request = ChangeState.Request(transition=Transition(id=transition))
        return call(node, ChangeState, f'{ns}/navigator/change_state', request).success

    assert lifecycle_state() == 'unconfigured'
    robot.send_goal(2.0, 0.0)
    t_goal = time.monotonic()
    time.sleep(2.0)
    assert status.last()['state'] == 'unconfigured', status.last()
    assert_still(robot, t_goal, 'unconfigured')

    assert change(Transition.TRANSITION_CONFIGURE)
    assert lifecycle_state() == 'inactive'
    t_conf = time.monotonic()
    status.wait_for(lambda m: m['state'] == 'inactive', 5.0, since=t_conf, what='inactive')
    time.sleep(1.5)
    assert_still(robot, t_goal, 'inactive')
    assert status.last()['policy'].endswith('.onnx'), status.last()

    assert change(Transition.TRANSITION_ACTIVATE)  # the goal it got while unconfigured counts
    wait_until(lambda: any(moving(c) for c in robot.cmds_since(t_conf)), 10.0, 'driving')
    t_off = time.monotonic()
    assert change(Transition.TRANSITION_DEACTIVATE)
    t_zero = first_zero_after(robot, t_off)
    assert t_zero - t_off < 1.0
    assert lifecycle_state() == 'inactive'
    time.sleep(1.0)
    assert_still(robot, t_zero, 'deactivated')  # nothing but zeros from the first one on
    # an inactive robot still tells the fleet where it is (it is an obstacle to the others)
    fleet = ros.session.record(Odometry, '/fleet/states', convert=conv.fleet_state_from_msg)
    fleet.wait_for(lambda m: m.name == 'life', 5.0, what='the inactive robot on /fleet/states')

    assert change(Transition.TRANSITION_ACTIVATE)
    t_on = time.monotonic()
    wait_until(lambda: any(moving(c) for c in robot.cmds_since(t_on)), 10.0, 'driving again')
    t_end = time.monotonic()
    assert change(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    assert first_zero_after(robot, t_end) - t_end < 1.0
    assert proc.wait(timeout=10.0) == 0, proc.output()


def test_operator__pause_keeps_the_goal_resume_drives_on_cancel_drops_it(ros, shipped_policy):
    ns = '/op'
    [(robot, _, status)] = start(ros, shipped_policy, {ns: ((-1.5, 0.0, 0.0), {})}).values()
    node = ros.session.node
    robot.send_goal(1.5, 0.0)
    wait_until(lambda: any(moving(c) for c in robot.cmds), 30.0, 'driving')
    time.sleep(0.5)

    t_pause = time.monotonic()
    answer = call(node, Trigger, f'{ns}/navigator/pause', Trigger.Request())
    assert answer.success, answer.message
    t_zero = first_zero_after(robot, t_pause)
    assert t_zero - t_pause < STOP_LATENCY_S + 0.2
    _, msg = status.wait_for(lambda m: m['state'] == 'paused', 2.0, since=t_pause,
                             what='paused')
    assert msg['goal'] == [1.5, 0.0] and 'navigator/pause' in msg['reason'], msg
    time.sleep(1.5)
    assert_still(robot, t_zero, 'paused')
    assert not call(node, Trigger, f'{ns}/navigator/pause', Trigger.Request()).success

    t_resume = time.monotonic()
    assert call(node, Trigger, f'{ns}/navigator/resume', Trigger.Request()).success
    wait_until(lambda: any(moving(c) for c in robot.cmds_since(t_resume)), 5.0, 'driving on')
    status.wait_for(lambda m: m['state'] == 'navigating', 5.0, since=t_resume, what='navigating')

    t_cancel = time.monotonic()
    answer = call(node, Trigger, f'{ns}/navigator/cancel', Trigger.Request())
    assert answer.success, answer.message
    t_zero = first_zero_after(robot, t_cancel)
    assert t_zero - t_cancel < STOP_LATENCY_S + 0.2
    _, msg = status.wait_for(lambda m: m['state'] == 'idle', 2.0, since=t_cancel,
                             what='idle after cancel')
    assert msg['goal'] is None and 'cancel' in msg['reason'], msg
    time.sleep(1.0)
    assert_still(robot, t_zero, 'cancelled')
    answer = call(node, Trigger, f'{ns}/navigator/cancel', Trigger.Request())
    assert not answer.success and 'no goal' in answer.message


def test_fleet_stop__stops_every_navigator_within_a_tick_and_a_restarted_one_obeys_it(
        ros, shipped_policy):
    # Each in a room of its own, 5 m apart in the shared frame: they do not see each other.
    robots = {'/fs_0': ((-2.0, -2.5, 0.0), {}), '/fs_1': ((2.0, 2.5, math.pi), {})}
    goals = {'/fs_0': (2.0, -2.5), '/fs_1': (-2.0, 2.5)}
    out = start(ros, shipped_policy, robots)
    for ns, (robot, _, _) in out.items():
        robot.send_goal(*goals[ns])
    for ns, (robot, _, _) in out.items():
        wait_until(lambda r=robot: any(moving(c) for c in r.cmds), 30.0, f'{ns} driving')
    time.sleep(0.5)
    stop_pub = ros.session.node.create_publisher(Bool, '/fleet/stop', FLEET_STOP_QOS)
    wait_until(lambda: stop_pub.get_subscription_count() >= 2, 10.0, 'both on /fleet/stop')
    t_stop = time.monotonic()
    stop_pub.publish(Bool(data=True))
    latencies = {ns: first_zero_after(robot, t_stop) - t_stop
                 for ns, (robot, _, _) in out.items()}
    print(f'fleet stop: first zero after {latencies} s')
    assert all(dt < STOP_LATENCY_S for dt in latencies.values()), latencies
    time.sleep(1.0)
    for robot, _, status in out.values():
        assert_still(robot, first_zero_after(robot, t_stop), 'fleet-stopped')
        msg = status.last()
        assert msg['state'] == 'stopped' and '/fleet/stop' in msg['reason'], msg

    # fs_0's navigator restarts while the stop stands: the latched stop holds it too.
    robot0, proc0, _ = out['/fs_0']
    assert proc0.stop() == 0
    status0 = ros.session.status('/fs_0')
    t_restart = time.monotonic()
    p = {'method': PLUMBING_METHOD, 'policy': str(shipped_policy),
         'initial_pose': [float(v) for v in robot0.start]}
    proc0 = ros.navigator('/fs_0', p)
    status0.wait_for(lambda m: True, START_TIMEOUT, since=t_restart,
                     what='the restarted navigator')
    robot0.send_goal(*goals['/fs_0'])  # the stand-in's goal writer is volatile: send it again
    status0.wait_for(lambda m: m['goal'] is not None, 5.0, since=t_restart, what='its goal')
    time.sleep(2.0)
    assert_still(robot0, t_restart, 'fleet-stopped after a restart')
    msg = status0.last()
    assert msg['state'] == 'stopped' and '/fleet/stop' in msg['reason'], msg

    t_go = time.monotonic()
    stop_pub.publish(Bool(data=False))
    for ns, (robot, _, _) in out.items():
        wait_until(lambda r=robot: any(moving(c) for c in r.cmds_since(t_go)), 10.0,
                   f'{ns} driving after the release')


def test_goal_heading__turns_to_the_goal_yaw_at_arrival_only_when_asked(ros, shipped_policy):
    # Each in a room of its own, 5 m apart in the shared frame: they do not see each other.
    robots = {'/yaw_on': ((-2.0, -2.5, 0.0), {'align_goal_heading': True,
                                              'goal_yaw_tolerance': 0.1}),
              '/yaw_off': ((2.0, 2.5, math.pi), {})}
    goals = {'/yaw_on': (-1.0, -2.5), '/yaw_off': (1.0, 2.5)}
    # Each goal faces back the way its robot came: arriving straight on is pi off.
    goal_yaws = {'/yaw_on': math.pi, '/yaw_off': 0.0}
    out = start(ros, shipped_policy, robots)
    for ns, (robot, _, _) in out.items():
        wait_until(lambda r=robot: r.goal_pub.get_subscription_count() > 0, 10.0, 'a reader')
        msg = PoseStamped()
        msg.header.frame_id = 'map'
        msg.header.stamp = robot.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y = goals[ns]
        msg.pose.orientation = conv.quaternion_from_yaw(goal_yaws[ns])
        robot.goal_pub.publish(msg)
    for ns, (_, _, status) in out.items():
        status.wait_for(lambda m: m['state'] == 'reached', 60.0, what=f'{ns} reached')
    time.sleep(0.5)
    on, off = out['/yaw_on'][0].pose, out['/yaw_off'][0].pose
    err_on = abs(math.remainder(on[2] - goal_yaws['/yaw_on'], 2 * math.pi))
    err_off = abs(math.remainder(off[2] - goal_yaws['/yaw_off'], 2 * math.pi))
    print(f'heading error at arrival: aligned {err_on:.3f} rad, not aligned {err_off:.3f} rad')
    assert err_on <= 0.1 + 0.05, on  # the tolerance, plus the turn during the last tick
    assert err_off > 1.0, off  # it arrived heading along its path, not turned round
    assert math.dist(on[:2], goals['/yaw_on']) <= 0.25
    assert out['/yaw_on'][0].last_cmd() == (0.0, 0.0)
