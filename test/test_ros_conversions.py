"""gnn_rl_nav.ros.conversions: messages <-> arrays, no DDS involved."""

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from gnn_rl_nav.core.observation import ObservationSpec
from gnn_rl_nav.ros import conversions as conv

SPEC = ObservationSpec()


def lds01(ranges) -> LaserScan:
    msg = LaserScan()
    msg.angle_min, msg.angle_max = 0.0, 2.0 * math.pi
    msg.angle_increment = 2.0 * math.pi / 360
    msg.range_min, msg.range_max = 0.12, 3.5
    msg.ranges = [float(r) for r in ranges]
    return msg


def odom(x, y, yaw, v=0.0, w=0.0) -> Odometry:
    msg = Odometry()
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation = conv.quaternion_from_yaw(yaw)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, w
    return msg


def test_scan_to_beams__lds01_zero_is_no_return_and_beams_keep_their_angle():
    ranges = np.zeros(360)
    ranges[90] = 1.0  # 90 deg to the left
    beams = conv.scan_to_beams(lds01(ranges), SPEC)
    assert beams.shape == (180,)
    assert beams[45] == pytest.approx(1.0)
    assert np.all(np.delete(beams, 45) == pytest.approx(SPEC.range_max))


def test_scan_to_beams__reversed_rplidar_scan_with_inf():
    msg = LaserScan()
    msg.angle_min, msg.angle_max = math.pi, -math.pi + 2 * math.pi / 720
    msg.angle_increment = -2 * math.pi / 720
    msg.range_min, msg.range_max = 0.15, 12.0
    ranges = np.full(720, np.inf)
    ranges[360] = 2.0  # angle_min + 360 * inc = 0: straight ahead
    msg.ranges = ranges.tolist()
    beams = conv.scan_to_beams(msg, SPEC)
    assert beams[0] == pytest.approx(2.0)
    assert beams[90] == pytest.approx(SPEC.range_max)


def test_scan_to_beams__length_that_does_not_match_the_angles_is_refused():
    msg = lds01(np.ones(200))
    with pytest.raises(ValueError, match='does not match'):
        conv.scan_to_beams(msg, SPEC)


def test_odom_to_pose_twist__reads_pose_yaw_and_body_twist():
    (x, y, yaw), (v, w) = conv.odom_to_pose_twist(odom(1.0, -2.0, 2.5, 0.2, -0.3))
    assert (x, y, v, w) == pytest.approx((1.0, -2.0, 0.2, -0.3))
    assert yaw == pytest.approx(2.5)


@pytest.mark.parametrize('field', ['position', 'twist', 'quaternion'])
def test_odom_to_pose_twist__nan_or_zero_quaternion_is_a_value_error(field):
    msg = odom(0.0, 0.0, 0.0)
    if field == 'position':
        msg.pose.pose.position.x = math.nan
    elif field == 'twist':
        msg.twist.twist.angular.z = math.inf
    else:
        msg.pose.pose.orientation.w = 0.0
    with pytest.raises(ValueError):
        conv.odom_to_pose_twist(msg)
    from rclpy.serialization import serialize_message

    with pytest.raises(ValueError):  # the raw reader refuses the same messages
        conv.odom_from_cdr(serialize_message(msg))


def test_compose_pose__initial_pose_then_odometry():
    world = conv.compose_pose((1.0, 2.0, math.pi / 2), (1.0, 0.5, 0.25))
    assert world == pytest.approx((0.5, 3.0, math.pi / 2 + 0.25))
    wrapped = conv.compose_pose((0.0, 0.0, 3.0), (0.0, 0.0, 1.0))
    assert wrapped[2] == pytest.approx(4.0 - 2 * math.pi)


def test_fleet_state__round_trip_keeps_name_world_pose_and_world_velocity():
    msg = conv.fleet_state_to_msg('tb3_1', Time(sec=12, nanosec=500_000_000),
                                  (1.0, 2.0, -0.5), (0.1, -0.2), 0.3, 'map')
    assert msg.child_frame_id == 'tb3_1' and msg.header.frame_id == 'map'
    state = conv.fleet_state_from_msg(msg)
    assert state.name == 'tb3_1'
    assert state.stamp == pytest.approx(12.5)
    assert state.pose == pytest.approx((1.0, 2.0, -0.5))
    assert state.velocity == pytest.approx((0.1, -0.2))
    assert state.yaw_rate == pytest.approx(0.3)


def test_fleet_state__without_name_or_with_nan_is_refused():
    msg = conv.fleet_state_to_msg('', Time(), (0.0, 0.0, 0.0), (0.0, 0.0), 0.0, 'map')
    with pytest.raises(ValueError, match='name'):
        conv.fleet_state_from_msg(msg)
    msg.child_frame_id = 'x'
    msg.twist.twist.linear.y = math.nan
    with pytest.raises(ValueError):
        conv.fleet_state_from_msg(msg)


def test_world_velocity__points_along_the_heading():
    assert conv.world_velocity(math.pi / 2, 0.2) == pytest.approx((0.0, 0.2))


def test_path_to_msg__robot_frame_path_lands_in_the_world_from_the_robot():
    path = np.array([[0.25, 0.0], [0.5, 0.25]])
    msg = conv.path_to_msg(path, (1.0, 1.0, math.pi / 2), 'map', Time(sec=3))
    assert msg.header.frame_id == 'map'
    pts = conv.path_from_msg(msg)
    assert pts == pytest.approx(np.array([[1.0, 1.0], [1.0, 1.25], [0.75, 1.5]]))
    yaws = [conv.yaw_from_quaternion(p.pose.orientation) for p in msg.poses]
    assert yaws == pytest.approx([math.pi / 2, math.pi / 2, 3 * math.pi / 4])


def test_twist_msg__stamped_by_default_plain_on_request():
    stamped = conv.twist_msg(0.1, -0.5, True, Time(sec=1), 'base_footprint')
    assert isinstance(stamped, TwistStamped)
    assert stamped.header.frame_id == 'base_footprint'
    assert conv.twist_from_msg(stamped) == pytest.approx((0.1, -0.5))
    plain = conv.twist_msg(0.1, -0.5, False)
    assert isinstance(plain, Twist)
    assert conv.twist_from_msg(plain) == pytest.approx((0.1, -0.5))


@pytest.mark.parametrize('frame', ['map', '/map', ''])
def test_goal_to_world__accepts_the_world_frame_or_none(frame):
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y = 2.0, -1.0
    assert conv.goal_to_world(msg, 'map') == (2.0, -1.0)


def test_goal_to_world__refuses_another_frame_and_nan():
    msg = PoseStamped()
    msg.header.frame_id = 'odom'
    with pytest.raises(ValueError, match='frame'):
        conv.goal_to_world(msg, 'map')
    msg.header.frame_id = 'map'
    msg.pose.position.y = math.nan
    with pytest.raises(ValueError):
        conv.goal_to_world(msg, 'map')


def test_status_msg__is_json_and_refuses_nan():
    msg = conv.status_msg({'state': 'idle', 'tick_ms': 1.5})
    assert isinstance(msg, String)
    assert conv.status_from_msg(msg) == {'state': 'idle', 'tick_ms': 1.5}
    with pytest.raises(ValueError):
        conv.status_msg({'tick_ms': math.nan})


def test_fleet_state_from_cdr__reads_what_fleet_state_from_msg_reads():
    import random

    from rclpy.serialization import serialize_message

    rng = random.Random(0)
    for _ in range(50):
        msg = conv.fleet_state_to_msg(
            'tb3_' * rng.randint(1, 5), Time(sec=rng.randint(0, 2**31 - 1),
                                             nanosec=rng.randint(0, 999_999_999)),
            (rng.uniform(-9, 9), rng.uniform(-9, 9), rng.uniform(-3, 3)),
            (rng.uniform(-1, 1), rng.uniform(-1, 1)), rng.uniform(-2, 2), 'm' * rng.randint(0, 9))
        a, b = conv.fleet_state_from_msg(msg), conv.fleet_state_from_cdr(serialize_message(msg))
        assert (a.name, a.velocity, a.yaw_rate) == (b.name, b.velocity, b.yaw_rate)
        assert a.stamp == pytest.approx(b.stamp, abs=1e-9)
        assert a.pose == pytest.approx(b.pose, abs=1e-12)
    with pytest.raises(ValueError, match='name'):
        conv.fleet_state_from_cdr(serialize_message(Odometry()))
    with pytest.raises(ValueError):
        conv.fleet_state_from_cdr(b'\x00\x01\x00\x00\x01')


def test_odom_from_cdr__reads_what_odom_to_pose_twist_reads():
    import random

    from rclpy.serialization import serialize_message

    rng = random.Random(1)
    for _ in range(50):
        msg = Odometry()
        msg.header.stamp = Time(sec=rng.randint(0, 2**31 - 1), nanosec=rng.randint(0, 999_999_999))
        msg.header.frame_id = 'odom' * rng.randint(0, 3)
        msg.child_frame_id = 'base_footprint' * rng.randint(0, 2)
        p = msg.pose.pose
        p.position.x, p.position.y, p.position.z = (rng.uniform(-9, 9) for _ in range(3))
        q = conv.quaternion_from_yaw(rng.uniform(-3, 3))
        p.orientation.z, p.orientation.w = q.z * 2.0, q.w * 2.0  # not normalised
        t = msg.twist.twist
        t.linear.x, t.linear.y, t.angular.z = (rng.uniform(-1, 1) for _ in range(3))
        msg.pose.covariance[0] = msg.twist.covariance[35] = rng.uniform(0, 1)
        stamp, pose, twist = conv.odom_from_cdr(serialize_message(msg))
        assert (stamp.sec, stamp.nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
        want_pose, want_twist = conv.odom_to_pose_twist(msg)
        assert pose == pytest.approx(want_pose, abs=1e-12)
        assert twist == want_twist
    with pytest.raises(ValueError):
        conv.odom_from_cdr(b'\x00\x01\x00\x00\x01')


def test_scan_from_cdr__reads_what_the_message_holds_and_the_same_beams():
    import random

    from rclpy.serialization import deserialize_message, serialize_message

    rng = random.Random(2)
    for _ in range(60):
        n = rng.choice([0, 1, 90, 228, 360, 720])
        msg = LaserScan()
        msg.header.stamp = Time(sec=rng.randint(0, 2**31 - 1), nanosec=rng.randint(0, 999_999_999))
        msg.header.frame_id = 'base_scan'[:rng.randint(0, 9)]  # every alignment of what follows
        msg.angle_min = rng.uniform(-math.pi, math.pi)
        msg.angle_increment = (2.0 * math.pi / max(n, 1)) * rng.choice([1.0, -1.0])
        msg.angle_max = msg.angle_min + msg.angle_increment * max(n - 1, 0)
        msg.time_increment, msg.scan_time = 1e-4, 0.2
        msg.range_min, msg.range_max = 0.12, rng.choice([3.5, 8.0, 12.0])
        msg.ranges = [rng.choice([0.0, math.nan, math.inf, rng.uniform(0.0, 9.0)])
                      for _ in range(n)]
        msg.intensities = [rng.uniform(0, 100) for _ in range(rng.choice([0, n]))]
        data = serialize_message(msg)
        raw, msg = conv.scan_from_cdr(data), deserialize_message(data, LaserScan)  # rclpy's
        assert (raw.stamp.sec, raw.stamp.nanosec) == (msg.header.stamp.sec,
                                                      msg.header.stamp.nanosec)
        assert (raw.angle_min, raw.angle_max, raw.angle_increment, raw.range_min,
                raw.range_max) == (msg.angle_min, msg.angle_max, msg.angle_increment,
                                   msg.range_min, msg.range_max)
        assert raw.ranges.dtype == np.float32 and raw.ranges.shape == (n,)
        assert np.array_equal(raw.ranges, np.asarray(msg.ranges, dtype=np.float32),
                              equal_nan=True)
        if n:
            for mount in ((0.0, 0.0, 0.0), (-0.032, 0.0, 0.0)):
                assert np.array_equal(conv.scan_to_beams(raw, SPEC, mount),
                                      conv.scan_to_beams(msg, SPEC, mount))
    whole = serialize_message(lds01([1.0] * 360))
    for bad in (b'', b'\x00\x01\x00\x00\x01', whole[:-5], whole[:60], b'\x07\x07' + whole[2:]):
        with pytest.raises(ValueError, match='scan'):
            conv.scan_from_cdr(bad)


def test_cdr_readers__take_an_xcdr2_buffer_as_rclpy_does_and_name_one_it_cannot_read():
    from rclpy.serialization import serialize_message

    scan = lds01([0.5 + 0.01 * k for k in range(360)])
    scan.header.stamp = Time(sec=12, nanosec=34)
    odom_msg = odom(1.5, -2.0, 0.7, 0.2, 0.1)
    odom_msg.header.frame_id, odom_msg.child_frame_id = 'odom', 'tb30'  # XCDR1's layout too
    for msg, read in ((scan, conv.scan_from_cdr), (odom_msg, conv.odom_from_cdr),
                      (odom_msg, conv.fleet_state_from_cdr)):
        plain = serialize_message(msg)
        want, got = read(plain), read(b'\x00\x07' + plain[2:])  # XCDR2, little endian
        if read is conv.scan_from_cdr:
            assert got.stamp == want.stamp and got.angle_increment == want.angle_increment
            assert np.array_equal(got.ranges, want.ranges)
        else:
            assert got == want
        with pytest.raises(ValueError, match='encapsulation 0x0006'):
            read(b'\x00\x06' + plain[2:])  # big endian XCDR2 of little-endian bytes


def test_fleet_state_to_cdr__is_the_serialized_fleet_state_to_msg():
    import random

    from rclpy.serialization import deserialize_message, serialize_message

    rng = random.Random(2)
    for _ in range(100):
        args = ('tb3_' * rng.randint(0, 5) + 'x' * rng.randint(0, 3),
                Time(sec=rng.randint(0, 2**31 - 1), nanosec=rng.randint(0, 999_999_999)),
                (rng.uniform(-9, 9), rng.uniform(-9, 9), rng.uniform(-3, 3)),
                (rng.uniform(-1, 1), rng.uniform(-1, 1)), rng.uniform(-2, 2),
                'm' * rng.randint(0, 9))
        want = serialize_message(conv.fleet_state_to_msg(*args))
        got = conv.fleet_state_to_cdr(*args)
        assert len(got) == len(want)  # the same layout (padding bytes may differ)
        assert deserialize_message(got, Odometry) == deserialize_message(want, Odometry)


def test_path_to_cdr__is_the_serialized_path_to_msg():
    import random

    from nav_msgs.msg import Path
    from rclpy.serialization import deserialize_message, serialize_message

    rng = random.Random(3)
    for n in [0, 1, 2, 7, 20, 33]:
        path = np.cumsum(np.array([[rng.uniform(-0.1, 0.2), rng.uniform(-0.1, 0.1)]
                                   for _ in range(n)]).reshape(-1, 2), axis=0)
        if n > 3:
            path[2] = path[1]  # a repeated point keeps the previous heading
        args = (path, (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-3, 3)),
                'map' * rng.randint(0, 2), Time(sec=rng.randint(0, 2**31 - 1), nanosec=17))
        want, got = serialize_message(conv.path_to_msg(*args)), conv.path_to_cdr(*args)
        assert len(got) == len(want)
        assert deserialize_message(got, Path) == deserialize_message(want, Path)


@pytest.mark.parametrize('stamped', [True, False])
def test_twist_to_cdr__is_the_serialized_twist_msg(stamped):
    from rclpy.serialization import deserialize_message, serialize_message

    kind = TwistStamped if stamped else Twist
    for v, w, stamp, frame in [(0.0, 0.0, None, 'base_footprint'),
                               (0.21, -2.5, Time(sec=1_700_000_000, nanosec=123), 'base_link'),
                               (-0.1, 1e-9, Time(sec=5, nanosec=999_999_999), '')]:
        want = serialize_message(conv.twist_msg(v, w, stamped, stamp, frame))
        got = conv.twist_to_cdr(v, w, stamped, stamp, frame)
        assert len(got) == len(want)
        assert deserialize_message(got, kind) == deserialize_message(want, kind)


def test_string_to_cdr__is_the_serialized_string_msg():
    from rclpy.serialization import deserialize_message, serialize_message

    for text in ['', '{"state":"idle"}', 'ünïcødé → 1.5 m', 'x' * 1001]:
        want, got = serialize_message(String(data=text)), conv.string_to_cdr(text)
        assert got == want
        assert deserialize_message(got, String).data == text
