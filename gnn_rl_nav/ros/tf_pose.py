"""
The TF pose source: ``localization_input: tf`` reads ``world_frame -> base_frame`` from tf2.

Where a localizer publishes only TF (AMCL's and slam_toolbox's ``map -> odom``, composed by the
tree with the base's ``odom -> base_footprint``), :class:`TfPoseSource` looks the transform up
at ``rate_hz`` and hands each new one to the node's pose estimator as a fix without covariance
(it replaces the pose; the estimator dead-reckons between lookups and stops the robot when they
stop, as with fixes on a topic).

tf2_ros is imported only when this source is asked for: it is part of a ROS 2 Jazzy install
(``ros-jazzy-tf2-ros``) but not of the PyPI wheels this project is tested with, so here the
source is refused at start-up with one line, and its lookups are untested (the conversion
:func:`fix_from_transform` is tested). A namespaced robot's TF usually lives on ``/tb3_0/tf``:
remap ``-r /tf:=tf -r /tf_static:=tf_static``.
"""

from __future__ import annotations

import math
from typing import Callable

from geometry_msgs.msg import TransformStamped
from rclpy.node import Node
from rclpy.time import Time

from gnn_rl_nav.core.localization import PoseFix
from gnn_rl_nav.ros.conversions import stamp_to_sec, yaw_from_quaternion

TF_RATE_HZ = 10.0  # [Hz] lookups of the transform


def fix_from_transform(t: TransformStamped) -> PoseFix:
    """
    Read a ``world -> base`` transform as a world-frame :class:`PoseFix` (no covariance).

    :raises ValueError: a non-finite translation or an unusable rotation.
    """
    p = t.transform.translation
    if not (math.isfinite(p.x) and math.isfinite(p.y)):
        raise ValueError(f'non-finite transform ({p.x}, {p.y})')
    yaw = yaw_from_quaternion(t.transform.rotation)
    stamp = t.header.stamp
    sec = stamp_to_sec(stamp) if (stamp.sec or stamp.nanosec) else math.nan
    return PoseFix(sec, (p.x, p.y, yaw))


class TfPoseSource:
    """
    Look up ``world_frame -> base_frame`` at ``rate_hz`` and pass each new one to ``on_fix``.

    :raises ValueError: tf2_ros is not importable (the message says what to install).
    """

    def __init__(self, node: Node, world_frame: str, base_frame: str,
                 on_fix: Callable[[PoseFix], None], rate_hz: float = TF_RATE_HZ,
                 callback_group=None) -> None:
        try:
            import tf2_ros
        except ImportError as exc:
            raise ValueError('localization_input tf needs tf2_ros, which is not importable '
                             '(on Jazzy: apt install ros-jazzy-tf2-ros); use '
                             'localization_input topic') from exc
        self._tf2 = tf2_ros
        self._node = node
        self._frames = (world_frame, base_frame)
        self._on_fix = on_fix
        self._last_stamp: float | None = None
        self.misses = 0  # lookups that found no transform
        self._buffer = tf2_ros.Buffer()
        self._listener = tf2_ros.TransformListener(self._buffer, node)
        node.create_timer(1.0 / rate_hz, self._poll, callback_group=callback_group)

    def _poll(self) -> None:
        errors = (self._tf2.LookupException, self._tf2.ConnectivityException,
                  self._tf2.ExtrapolationException)
        try:
            t = self._buffer.lookup_transform(*self._frames, Time())
            fix = fix_from_transform(t)
        except errors + (ValueError,) as exc:
            self.misses += 1
            self._node.get_logger().warning(
                f'no {self._frames[0]} -> {self._frames[1]} transform: {exc}',
                throttle_duration_sec=5.0)
            return
        if fix.stamp == self._last_stamp:
            return  # nothing new since the last lookup
        self._last_stamp = fix.stamp
        self._on_fix(fix)
