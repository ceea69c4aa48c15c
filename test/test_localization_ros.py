"""The ROS side of the pose source: PoseWithCovarianceStamped fixes and initialpose over DDS."""

from __future__ import annotations

import math
import types

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseWithCovarianceStamped
import pytest
import rclpy.node
from rclpy.parameter import Parameter
from ros_helpers import wait_until

from gnn_rl_nav.ros import conversions as conv
from gnn_rl_nav.ros.pose_input import fix_from_msg, PoseInput


def _msg(x, y, yaw, frame='map', stamp=(12, 500_000_000), var=(0.01, 0.04, 0.09)):
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = frame
    msg.header.stamp = Time(sec=stamp[0], nanosec=stamp[1])
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
    msg.pose.pose.orientation = conv.quaternion_from_yaw(yaw)
    cov = [0.0] * 36
    cov[0], cov[7], cov[35] = var
    msg.pose.covariance = cov
    return msg


def test_fix_from_msg__reads_pose_stamp_and_the_xy_yaw_variances():
    fix = fix_from_msg(_msg(1.5, -2.0, 0.75), 'map')
    assert fix.stamp == pytest.approx(12.5)
    assert fix.pose == pytest.approx((1.5, -2.0, 0.75))
    assert fix.var_xy == pytest.approx((0.01, 0.04)) and fix.var_yaw == pytest.approx(0.09)
    assert fix_from_msg(_msg(0, 0, 0, frame=''), 'map').pose == (0.0, 0.0, 0.0)
    assert math.isnan(fix_from_msg(_msg(0, 0, 0, stamp=(0, 0)), 'map').stamp)  # "now"


def test_fix_from_msg__refuses_another_frame_nan_and_a_zero_quaternion():
    with pytest.raises(ValueError, match="frame 'odom'"):
        fix_from_msg(_msg(0, 0, 0, frame='odom'), 'map')
    with pytest.raises(ValueError, match='non-finite'):
        fix_from_msg(_msg(math.nan, 0, 0), 'map')
    msg = _msg(0, 0, 0)
    msg.pose.pose.orientation.w = 0.0
    with pytest.raises(ValueError, match='quaternion'):
        fix_from_msg(msg, 'map')


def _navigator_node(session, pose_source: str, **params):
    overrides = [Parameter('pose_source', value=pose_source)] + [
        Parameter(k, value=v) for k, v in params.items()]
    node = rclpy.node.Node('navigator', namespace='/tb3_0', context=session.context,
                           parameter_overrides=overrides)
    return session.add(node)


def _drive(pose_input: PoseInput, t0: float, t1: float, x0: float = 0.0, v: float = 0.2):
    """Odometry of a straight drive along odom x at v [m/s] from t0 to t1 [s], 25 Hz."""
    n = round((t1 - t0) * 25)
    for k in range(n + 1):
        t = t0 + k / 25
        pose_input.on_odom(Time(sec=int(t), nanosec=round((t - int(t)) * 1e9)),
                           (x0 + v * (t - t0), 0.0, 0.0))


def test_pose_input__a_late_amcl_pose_fix_over_dds_corrects_the_world_pose(session):
    node = _navigator_node(session, 'localization')
    pose_input = PoseInput(node, (0.0, 0.0, 0.0), 'map')
    _drive(pose_input, 10.0, 13.0)  # odom x: 0 -> 0.6
    assert pose_input.world_pose() is None
    assert 'waiting for the first localization fix' in pose_input.stop_reason()
    pub = session.node.create_publisher(PoseWithCovarianceStamped, '/tb3_0/amcl_pose', 5)
    wait_until(lambda: pub.get_subscription_count() > 0, 10.0, 'the amcl_pose subscription')
    # AMCL's pose for the scan at 12.5 s (odom x 0.5 then), delivered at 13 s.
    pub.publish(_msg(3.5, 1.0, 0.0, stamp=(12, 500_000_000), var=(0.0, 0.0, 0.0)))
    wait_until(lambda: pose_input.estimator.fixes == 1, 10.0, 'the fix to be applied')
    assert pose_input.world_pose() == pytest.approx((3.6, 1.0, 0.0), abs=1e-9)
    assert pose_input.stop_reason() == ''
    # A fix in another frame is counted, not applied.
    pub.publish(_msg(9.0, 9.0, 0.0, frame='odom'))
    wait_until(lambda: pose_input.bad_fixes == 1, 10.0, 'the bad fix to be counted')
    assert pose_input.world_pose() == pytest.approx((3.6, 1.0, 0.0), abs=1e-9)


def test_pose_input__initialpose_replaces_initial_pose_in_the_odom_source(session):
    node = _navigator_node(session, 'odom')
    pose_input = PoseInput(node, (1.0, 0.0, 0.0), 'map')
    _drive(pose_input, 1.0, 2.0)  # (a zero stamp would mean "now")
    assert pose_input.world_pose() == pytest.approx((1.2, 0.0, 0.0))
    assert pose_input.stop_reason() == ''
    pub = session.node.create_publisher(PoseWithCovarianceStamped, '/tb3_0/initialpose', 5)
    wait_until(lambda: pub.get_subscription_count() > 0, 10.0, 'the initialpose subscription')
    pub.publish(_msg(-1.0, 2.0, math.pi / 2, stamp=(0, 0)))  # RViz: "the robot is here, now"
    wait_until(lambda: pose_input.estimator.fixes == 1, 10.0, 'the initialpose to be applied')
    assert pose_input.world_pose() == pytest.approx((-1.0, 2.0, math.pi / 2))
    _drive(pose_input, 2.04, 3.0, x0=0.208)
    assert pose_input.world_pose() == pytest.approx((-1.0, 2.2, math.pi / 2), abs=1e-9)


def test_pose_input__parameters_are_validated_and_the_source_is_read_only(session):
    node = _navigator_node(session, 'localization', localization_timeout_s=2.0)
    pose_input = PoseInput(node, (0.0, 0.0, 0.0), 'map')
    assert pose_input.settings.fix_timeout_s == 2.0
    result = node.set_parameters([Parameter('pose_source', value='odom')])[0]
    assert not result.successful and pose_input.pose_source == 'localization'
    assert not node.set_parameters([Parameter('localization_timeout_s', value=-1.0)])[0] \
        .successful
    assert node.set_parameters([Parameter('max_dead_reckoning_m', value=0.5)])[0].successful
    assert pose_input.estimator.settings.max_dead_reckoning_m == 0.5


def test_fleet_launch__passes_pose_source_and_localization_topic_to_every_navigator(
        monkeypatch):
    """Run the launch file against recording stand-ins of launch / launch_ros (not here)."""
    from test_ros_files import LaunchNode, load_launch_file

    launch = load_launch_file(monkeypatch)
    actions = launch.generate_launch_description().args[0]
    defaults = {a.args[0]: a.kwargs['default_value'] for a in actions[:-1]}
    assert defaults['pose_source'] == '' and defaults['localization_topic'] == ''

    def overrides(**args):
        context = types.SimpleNamespace(launch_configurations={
            **defaults, 'robots': 'tb3_0:0.0,0.0,0.0;tb3_1:1.0,0.0,0.0', **args})
        out = actions[-1].kwargs['function'](context)
        return [a.kwargs['parameters'][1] for a in out if isinstance(a, LaunchNode)]

    assert all('pose_source' not in o for o in overrides())  # '' leaves it to the params file
    for o in overrides(pose_source='localization', localization_topic='pose'):
        assert o['pose_source'] == 'localization' and o['localization_topic'] == 'pose'
