"""
ROS messages <-> the arrays and tuples of the core; no navigation math here.

Frames (``docs/design.md``): the shared world frame (a parameter, e.g. ``map``) holds every
robot's pose ``(x [m], y [m], yaw [rad])``; each robot's odometry starts at its ``initial_pose``
in that frame, so its world pose is ``initial_pose ∘ odom_pose`` (:func:`compose_pose`).

Fleet states are ``nav_msgs/Odometry`` on ``/fleet/states``: ``child_frame_id`` is the robot's
name, ``header.frame_id`` the world frame, and, unlike a robot's own odometry, the twist is in
the world frame too (``linear.x``, ``linear.y`` = (vx, vy) [m/s], ``angular.z`` = w [rad/s]).

Every reader raises ``ValueError`` on a message it cannot use (wrong lengths, NaN, a frame it
cannot place), so the node can count and skip it.
"""

from __future__ import annotations

import json
import math
import struct
from typing import NamedTuple

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Quaternion, Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from gnn_rl_nav.core.observation import adapt_scan, NO_MOUNT, ObservationSpec

Pose2D = tuple[float, float, float]  # (x [m], y [m], yaw [rad])


class FleetState(NamedTuple):
    """One robot's state as read from ``/fleet/states``."""

    name: str
    stamp: float  # [s] header stamp
    pose: Pose2D  # world frame
    velocity: tuple[float, float]  # world-frame (vx, vy) [m/s]
    yaw_rate: float  # [rad/s]


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def stamp_to_sec(stamp: Time) -> float:
    """Return a ``builtin_interfaces/Time`` in seconds [s]."""
    return stamp.sec + stamp.nanosec * 1e-9


# -- scans -----------------------------------------------------------------------------------
class RawScan(NamedTuple):
    """The fields of a ``sensor_msgs/LaserScan`` the navigator reads (:func:`scan_from_cdr`)."""

    stamp: Time  # header stamp
    angle_min: float  # [rad]
    angle_max: float  # [rad]
    angle_increment: float  # [rad]
    range_min: float  # [m]
    range_max: float  # [m]
    ranges: np.ndarray  # (n,) float32 [m], a read-only view of the buffer


def scan_to_beams(msg: LaserScan | RawScan, spec: ObservationSpec,
                  mount: tuple[float, float, float] = NO_MOUNT) -> np.ndarray:
    """
    Resample a LaserScan (LDS-01/02, RPLIDAR, Gazebo) to the policy's (spec.beams,) ranges [m].

    ``mount``: the LiDAR's pose in the base frame (x [m], y [m], yaw [rad]), see ``adapt_scan``.

    :raises ValueError: from :func:`gnn_rl_nav.core.observation.adapt_scan` (empty scan, bad
        angles or limits, a length that does not match ``angle_min``/``angle_max``).
    """
    ranges = np.asarray(msg.ranges, dtype=np.float64)
    return adapt_scan(ranges, msg.angle_min, msg.angle_increment, msg.range_min, msg.range_max,
                      spec, angle_max=msg.angle_max, mount=mount)


# -- poses and odometry ----------------------------------------------------------------------
def yaw_from_quaternion(q: Quaternion) -> float:
    """Yaw [rad] of a quaternion (normalised first); ``ValueError`` if it is zero or NaN."""
    return _yaw(q.x, q.y, q.z, q.w)


def _yaw(qx: float, qy: float, qz: float, qw: float) -> float:
    """:func:`yaw_from_quaternion` of the four numbers (no message built: the CDR readers)."""
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if not (math.isfinite(norm) and norm > 1e-9):
        raise ValueError(f'bad orientation quaternion ({qx}, {qy}, {qz}, {qw})')
    x, y, z, w = qx / norm, qy / norm, qz / norm, qw / norm
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(yaw: float) -> Quaternion:
    """Return the quaternion of a rotation by ``yaw`` [rad] about z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def odom_to_pose_twist(msg: Odometry) -> tuple[Pose2D, tuple[float, float]]:
    """
    Odometry -> pose in the odom frame ``(x, y, yaw)`` and body twist ``(v [m/s], w [rad/s])``.

    :raises ValueError: on a non-finite position or twist or an unusable orientation.
    """
    p = msg.pose.pose.position
    t = msg.twist.twist
    if not _finite(p.x, p.y, t.linear.x, t.angular.z):
        raise ValueError(f'non-finite odometry: position ({p.x}, {p.y}), '
                         f'twist ({t.linear.x}, {t.angular.z})')
    return (p.x, p.y, yaw_from_quaternion(msg.pose.pose.orientation)), (t.linear.x, t.angular.z)


def compose_pose(a: Pose2D, b: Pose2D) -> Pose2D:
    """Compose ``a ∘ b``: the pose ``b``, given in frame ``a``, in ``a``'s parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    yaw = math.remainder(a[2] + b[2], 2.0 * math.pi)
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], yaw)


def world_velocity(yaw: float, v: float) -> tuple[float, float]:
    """Forward speed ``v`` [m/s] of a robot heading ``yaw`` [rad] -> world (vx, vy) [m/s]."""
    return (v * math.cos(yaw), v * math.sin(yaw))


# -- fleet states ----------------------------------------------------------------------------
def fleet_state_to_msg(name: str, stamp: Time, pose: Pose2D, velocity: tuple[float, float],
                       yaw_rate: float, frame_id: str) -> Odometry:
    """Build a robot's own ``/fleet/states`` message (world-frame pose and twist)."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = name
    msg.pose.pose.position.x = float(pose[0])
    msg.pose.pose.position.y = float(pose[1])
    msg.pose.pose.orientation = quaternion_from_yaw(float(pose[2]))
    msg.twist.twist.linear.x = float(velocity[0])
    msg.twist.twist.linear.y = float(velocity[1])
    msg.twist.twist.angular.z = float(yaw_rate)
    return msg


def fleet_state_from_msg(msg: Odometry) -> FleetState:
    """Read a ``/fleet/states`` message; ``ValueError`` if it has no name or non-finite values."""
    if not msg.child_frame_id:
        raise ValueError('fleet state without a robot name (child_frame_id is empty)')
    p = msg.pose.pose.position
    t = msg.twist.twist
    if not _finite(p.x, p.y, t.linear.x, t.linear.y, t.angular.z):
        raise ValueError(f'non-finite fleet state from {msg.child_frame_id!r}')
    yaw = yaw_from_quaternion(msg.pose.pose.orientation)
    return FleetState(msg.child_frame_id, stamp_to_sec(msg.header.stamp), (p.x, p.y, yaw),
                      (t.linear.x, t.linear.y), t.angular.z)


# -- goals, commands, plans, status ----------------------------------------------------------
def goal_to_world(msg: PoseStamped, world_frame: str) -> tuple[float, float]:
    """
    Read a goal pose as world (x, y) [m].

    An empty ``frame_id`` is taken as the world frame; any other frame is refused (there is no
    tf here to transform it, and driving to a misread goal is worse than not driving).
    """
    frame = msg.header.frame_id.lstrip('/')
    if frame and frame != world_frame.lstrip('/'):
        raise ValueError(f'goal in frame {msg.header.frame_id!r}, expected {world_frame!r}')
    p = msg.pose.position
    if not _finite(p.x, p.y):
        raise ValueError(f'non-finite goal ({p.x}, {p.y})')
    return (p.x, p.y)


def goal_heading(msg: PoseStamped) -> float | None:
    """
    Return the goal's heading [rad] in the world frame, or None when its orientation is unset.

    An all-zero quaternion (what a script that fills only the position sends) is "no heading";
    a non-finite one too. RViz's "2D Goal Pose" always sets one.
    """
    try:
        return yaw_from_quaternion(msg.pose.orientation)
    except ValueError:
        return None


def twist_msg(v: float, w: float, stamped: bool, stamp: Time | None = None,
              frame_id: str = 'base_footprint') -> Twist | TwistStamped:
    """(v [m/s], w [rad/s]) -> ``TwistStamped`` (``stamped``) or plain ``Twist``."""
    twist = Twist()
    twist.linear.x = float(v)
    twist.angular.z = float(w)
    if not stamped:
        return twist
    msg = TwistStamped()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.twist = twist
    return msg


def twist_from_msg(msg: Twist | TwistStamped) -> tuple[float, float]:
    """(v [m/s], w [rad/s]) of a ``Twist`` or ``TwistStamped``."""
    twist = msg.twist if isinstance(msg, TwistStamped) else msg
    return (twist.linear.x, twist.angular.z)


def _path_poses(path: np.ndarray, pose: Pose2D) -> list[Pose2D]:
    """World poses of a robot-frame path from the robot, each along the segment arriving at it."""
    pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    world = [(float(pose[0]), float(pose[1]))] + [
        (pose[0] + c * px - s * py, pose[1] + s * px + c * py) for px, py in pts.tolist()]
    out = []
    heading = float(pose[2])
    for i, (x, y) in enumerate(world):
        if i > 0:
            dx, dy = x - world[i - 1][0], y - world[i - 1][1]
            if dx * dx + dy * dy > 1e-12:
                heading = math.atan2(dy, dx)
        out.append((float(x), float(y), heading))
    return out


def path_to_msg(path: np.ndarray, pose: Pose2D, frame_id: str, stamp: Time) -> Path:
    """
    Turn a robot-frame path (n, 2) [m] into a world-frame ``nav_msgs/Path`` from the robot.

    Each pose points along the segment that arrives at it (the first one along the robot).
    """
    msg = Path()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    for x, y, heading in _path_poses(path, pose):
        ps = PoseStamped()
        ps.header = msg.header
        ps.pose.position.x = x
        ps.pose.position.y = y
        ps.pose.orientation = quaternion_from_yaw(heading)
        msg.poses.append(ps)
    return msg


# -- serialized messages the node writes itself (Publisher.publish takes bytes) --------------
# Building a Python message of nested objects costs the tick more than the decision's smaller
# steps (a 20-pose Path: ~0.4 ms here, against ~0.02 ms for these); the result is the CDR that
# rmw_fastrtps writes for the same message (plain CDR, little endian), tested against
# rclpy.serialization in test_ros_conversions.
_ENCAPSULATION = b'\x00\x01\x00\x00'
_ZERO_COVARIANCE = bytes(36 * 8)


def _cdr_string(out: bytearray, text: str) -> None:
    """Append a CDR string (4-aligned length with the NUL, bytes, NUL) to a body."""
    data = text.encode('utf-8') + b'\x00'
    out += bytes(-len(out) % 4)
    out += struct.pack('<I', len(data))
    out += data


def _cdr_header(out: bytearray, stamp: Time, frame_id: str) -> None:
    out += bytes(-len(out) % 4)
    out += struct.pack('<iI', stamp.sec, stamp.nanosec)
    _cdr_string(out, frame_id)


def _cdr_pose(out: bytearray, x: float, y: float, yaw: float) -> None:
    """Append a geometry_msgs/Pose at z = 0 turned by ``yaw`` about z."""
    out += bytes(-len(out) % 8)
    out += struct.pack('<7d', x, y, 0.0, 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def path_to_cdr(path: np.ndarray, pose: Pose2D, frame_id: str, stamp: Time) -> bytes:
    """:func:`path_to_msg` serialized (``nav_msgs/Path``), without building the message."""
    out = bytearray()
    _cdr_header(out, stamp, frame_id)
    poses = _path_poses(path, pose)
    out += bytes(-len(out) % 4)
    out += struct.pack('<I', len(poses))
    for x, y, heading in poses:
        _cdr_header(out, stamp, frame_id)
        _cdr_pose(out, x, y, heading)
    return _ENCAPSULATION + bytes(out)


def twist_to_cdr(v: float, w: float, stamped: bool, stamp: Time | None = None,
                 frame_id: str = 'base_footprint') -> bytes:
    """:func:`twist_msg` serialized (``TwistStamped``, or ``Twist``), without the message."""
    out = bytearray()
    if stamped:
        _cdr_header(out, stamp if stamp is not None else Time(), frame_id)
        out += bytes(-len(out) % 8)
    out += struct.pack('<6d', float(v), 0.0, 0.0, 0.0, 0.0, float(w))
    return _ENCAPSULATION + bytes(out)


def fleet_state_to_cdr(name: str, stamp: Time, pose: Pose2D, velocity: tuple[float, float],
                       yaw_rate: float, frame_id: str) -> bytes:
    """:func:`fleet_state_to_msg` serialized (``nav_msgs/Odometry``), without the message."""
    out = bytearray()
    _cdr_header(out, stamp, frame_id)
    _cdr_string(out, name)
    _cdr_pose(out, float(pose[0]), float(pose[1]), float(pose[2]))
    out += _ZERO_COVARIANCE
    out += struct.pack('<6d', float(velocity[0]), float(velocity[1]), 0.0, 0.0, 0.0,
                       float(yaw_rate))
    out += _ZERO_COVARIANCE
    return _ENCAPSULATION + bytes(out)


def string_to_cdr(text: str) -> bytes:
    """Serialize a ``std_msgs/String`` without building the message (the navigator's status)."""
    data = text.encode('utf-8')
    return b''.join((_ENCAPSULATION, struct.pack('<I', len(data) + 1), data, b'\x00'))


def path_from_msg(msg: Path) -> np.ndarray:
    """(len(poses), 2) world points [m] of a ``nav_msgs/Path``."""
    return np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses],
                    dtype=np.float64).reshape(-1, 2)


def status_msg(status: dict) -> String:
    """Wrap the status dictionary in a ``std_msgs/String`` as JSON."""
    return String(data=json.dumps(status, separators=(',', ':'), allow_nan=False))


def status_from_msg(msg: String) -> dict:
    """Inverse of :func:`status_msg`."""
    return json.loads(msg.data)


_CDR_LE = b'\x00\x01'  # encapsulation: plain CDR, little endian (what Fast DDS writes)
_CDR_BE = b'\x00\x00'


def _plain_cdr(data: bytes, what: str) -> tuple[str, memoryview | None]:
    """
    Return (struct byte order, the body after the encapsulation) of a plain CDR buffer.

    ``(..., None)``: another encapsulation (for :func:`_deserialized`). A buffer too short for
    an encapsulation is a ``ValueError``.
    """
    if len(data) < 4:
        raise ValueError(f'{what}: not a CDR buffer')
    if data[:2] not in (_CDR_LE, _CDR_BE):
        return '', None
    return '<' if data[:2] == _CDR_LE else '>', memoryview(data)[4:]


def _stamp_and_frame(end: str, body: memoryview) -> tuple[int, int, int]:
    """Read a leading ``std_msgs/Header``: (sec, nanosec, the offset past its frame_id)."""
    sec, nanosec, n_frame = struct.unpack_from(end + 'iII', body, 0)
    off = 12 + n_frame
    return sec, nanosec, off + (-off % 4)


def _deserialized(data: bytes, msg_type, what: str):
    """
    Read a buffer in an encapsulation the raw readers do not parse with rclpy's deserializer.

    Jazzy's middlewares write plain CDR (XCDR1), which the readers below parse; a writer on
    XCDR2 (another DDS, or one configured so) is read as rclpy would read it rather than
    refused: the robot would otherwise hold for want of a scan it can take.
    """
    from rclpy.serialization import deserialize_message

    try:
        return deserialize_message(bytes(data), msg_type)
    except Exception as exc:  # noqa: BLE001 - rclpy's RMWError, or a buffer it cannot take
        raise ValueError(f'{what}: not a CDR buffer (encapsulation 0x{bytes(data[:2]).hex()}, '
                         f'{type(exc).__name__})') from None


def _odometry_from_cdr(data: bytes, what: str) -> tuple:
    """Return (sec, nanosec, child_frame_id, x, y, qx, qy, qz, qw, vx, vy, wz) of an Odometry."""
    end, body = _plain_cdr(data, what)
    if body is None:
        msg = _deserialized(data, Odometry, what)
        p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        return (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.child_frame_id, p.x, p.y,
                q.x, q.y, q.z, q.w, t.linear.x, t.linear.y, t.angular.z)
    try:
        sec, nanosec, off = _stamp_and_frame(end, body)
        (n_child,) = struct.unpack_from(end + 'I', body, off)
        child = bytes(body[off + 4:off + 4 + n_child]).rstrip(b'\x00').decode('utf-8')
        off += 4 + n_child
        off += -off % 8
        px, py, _pz, qx, qy, qz, qw = struct.unpack_from(end + '7d', body, off)
        off += 7 * 8 + 36 * 8  # pose, its covariance
        vx, vy, _vz, _ax, _ay, wz = struct.unpack_from(end + '6d', body, off)
    except (struct.error, UnicodeDecodeError) as exc:
        raise ValueError(f'{what}: unreadable buffer ({exc})') from None
    return sec, nanosec, child, px, py, qx, qy, qz, qw, vx, vy, wz


def scan_from_cdr(data: bytes) -> RawScan:
    """
    Read a serialized ``sensor_msgs/LaserScan`` without building the message object.

    The navigator takes its scans raw (issue 14): rclpy's message (its ranges and intensities
    copied into Python arrays) cost ~0.3 ms a scan on the robot's cold caches, this a tenth.
    The same fields as the message and the same refusals: a truncated or non-CDR buffer is a
    ``ValueError`` (the intensities are checked to fit, not read). A buffer in another
    encapsulation than plain CDR (XCDR2) goes through rclpy's deserializer (:func:`_deserialized`).
    """
    end, body = _plain_cdr(data, 'scan')
    if body is None:
        msg = _deserialized(data, LaserScan, 'scan')
        return RawScan(msg.header.stamp, msg.angle_min, msg.angle_max, msg.angle_increment,
                       msg.range_min, msg.range_max, np.asarray(msg.ranges, dtype=np.float32))
    try:
        sec, nanosec, off = _stamp_and_frame(end, body)
        a_min, a_max, a_inc, _t_inc, _scan_time, r_min, r_max, n = struct.unpack_from(
            end + '7fI', body, off)
        off += 32
        ranges = np.frombuffer(body, dtype=end + 'f4', count=n, offset=off)
        off += 4 * n
        (n_int,) = struct.unpack_from(end + 'I', body, off)
        if off + 4 + 4 * n_int > len(body):
            raise struct.error(f'{n_int} intensities past the end of the buffer')
    except (struct.error, ValueError) as exc:
        raise ValueError(f'scan: unreadable buffer ({exc})') from None
    return RawScan(Time(sec=sec, nanosec=nanosec), a_min, a_max, a_inc, r_min, r_max, ranges)


def fleet_state_from_cdr(data: bytes) -> FleetState:
    """
    Read a serialized ``/fleet/states`` Odometry without building the message object.

    The reader thread of the navigator takes fleet states raw: building a Python Odometry (two
    36-double covariances) costs ten times what this parse does, and a flood of states must not
    cost the robot its CPU. Same result and errors as :func:`fleet_state_from_msg`.

    :raises ValueError: a truncated or non-CDR buffer, no name, non-finite values.
    """
    sec, nanosec, name, px, py, qx, qy, qz, qw, vx, vy, wz = _odometry_from_cdr(
        data, 'fleet state')
    if not name:
        raise ValueError('fleet state without a robot name (child_frame_id is empty)')
    if not _finite(px, py, vx, vy, wz):
        raise ValueError(f'non-finite fleet state from {name!r}')
    yaw = _yaw(qx, qy, qz, qw)
    return FleetState(name, sec + nanosec * 1e-9, (px, py, yaw), (vx, vy), wz)


def odom_from_cdr(data: bytes) -> tuple[Time, Pose2D, tuple[float, float]]:
    """
    Read a serialized Odometry as (header stamp, odom-frame pose, body twist (v, w)).

    The navigator takes its odometry raw (20-30 Hz): the same result and errors as
    :func:`odom_to_pose_twist` on the message, at a tenth of the cost of building it.

    :raises ValueError: a truncated or non-CDR buffer, a non-finite position or twist, an
        unusable orientation.
    """
    sec, nanosec, _, px, py, qx, qy, qz, qw, vx, _vy, wz = _odometry_from_cdr(data, 'odometry')
    if not _finite(px, py, vx, wz):
        raise ValueError(f'non-finite odometry: position ({px}, {py}), twist ({vx}, {wz})')
    yaw = _yaw(qx, qy, qz, qw)
    return Time(sec=sec, nanosec=nanosec), (px, py, yaw), (vx, wz)
