"""
The navigator's world pose: ``pose_source: odom | localization`` and RViz's ``initialpose``.

:class:`PoseInput` attaches to a node (the navigator): it declares its parameters, subscribes
to the localization fixes and to ``initialpose``, keeps a
:class:`gnn_rl_nav.core.localization.PoseEstimator` fed with the node's odometry, and answers
the tick's two questions: where is the robot in the world (:meth:`PoseInput.world_pose`), and
must it stand still because of the localization (:meth:`PoseInput.stop_reason`).

* ``pose_source: odom`` (default): world pose = ``initial_pose ∘ odometry``, as before; an
  ``initialpose`` message (RViz's "2D Pose Estimate") replaces ``initial_pose`` (the
  odom frame is put where the message says the robot is now).
* ``pose_source: localization``: ``geometry_msgs/PoseWithCovarianceStamped`` fixes on
  ``localization_topic`` (relative, default ``amcl_pose``; slam_toolbox: ``pose``) correct the
  odometry at their stamps, and the robot dead-reckons between them; it does not move before
  the first fix (or ``initialpose``), and stops while the localization is stale (no fix for
  ``localization_timeout_s`` of motion, or more than ``max_dead_reckoning_m`` driven since
  one). The odometry's own timeout (``sensor_timeout_s``) is unchanged: fixes may be sparse.

Topics (relative, so the namespace moves them): in ``amcl_pose`` (or ``localization_topic``)
and ``initialpose``, both ``PoseWithCovarianceStamped`` in the world frame, reliable (AMCL's
latched writer and RViz's volatile one both match a reliable volatile reader). In RViz, set the
"2D Pose Estimate" tool's topic to ``/<robot>/initialpose``.

Stamps: odometry and fixes are placed by their header stamps (one time base: the robots' ROS
time, ``/clock`` under ``use_sim_time``); a zero stamp means "now" on the node's clock.
"""

from __future__ import annotations

import math
import threading

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseWithCovarianceStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from gnn_rl_nav.core.localization import (
    FixOutcome,
    LocalizationSettings,
    LocalizationStatus,
    POSE_SOURCES,
    PoseEstimator,
    PoseFix,
)
from gnn_rl_nav.ros.conversions import stamp_to_sec, yaw_from_quaternion
from gnn_rl_nav.ros.params import describe, ParamSpec

INITIALPOSE_TOPIC = 'initialpose'
FIX_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
LOG_THROTTLE_S = 5.0  # [s] between two warnings about refused fixes

_LOC = LocalizationSettings()
POSE_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec('pose_source', _LOC.pose_source,
              "'odom': initial_pose composed with odometry; 'localization': fixes on "
              'localization_topic correct the odometry (read only)', choices=POSE_SOURCES),
    ParamSpec('localization_topic', 'amcl_pose',
              'PoseWithCovarianceStamped fixes, relative (slam_toolbox: pose) (read only)'),
    ParamSpec('localization_input', 'topic',
              "where pose_source localization takes its fixes: 'topic' (localization_topic) or "
              "'tf' (world_frame -> tf_base_frame looked up in tf2; needs tf2_ros) (read only)",
              choices=('topic', 'tf')),
    ParamSpec('tf_base_frame', 'base_footprint',
              "the robot's frame in TF (localization_input tf) (read only)"),
    ParamSpec('localization_timeout_s', _LOC.fix_timeout_s,
              'longest motion without a localization fix before the robot stops [s]',
              0.1, 600.0),
    ParamSpec('max_dead_reckoning_m', _LOC.max_dead_reckoning_m,
              'longest distance driven without a localization fix before the robot stops [m]',
              0.01, 1000.0),
    ParamSpec('localization_history_s', _LOC.history_s,
              'odometry kept to place a late fix at its stamp [s]', 0.1, 60.0),
    ParamSpec('use_fix_covariance', _LOC.use_fix_covariance,
              "blend a fix with the odometry's prediction by their variances; false: a fix "
              'replaces the pose'),
)
READ_ONLY = ('pose_source', 'localization_topic', 'localization_input', 'tf_base_frame')
POSE_PARAMETER_NAMES = tuple(p.name for p in POSE_PARAMETERS)


def localization_settings(values: dict) -> LocalizationSettings:
    """
    Build the estimator's settings from parameter values (names of :data:`POSE_PARAMETERS`).

    :raises ValueError: naming the value that is wrong.
    """
    return LocalizationSettings(
        pose_source=values['pose_source'], history_s=float(values['localization_history_s']),
        fix_timeout_s=float(values['localization_timeout_s']),
        max_dead_reckoning_m=float(values['max_dead_reckoning_m']),
        use_fix_covariance=bool(values['use_fix_covariance']))


def fix_from_msg(msg: PoseWithCovarianceStamped, world_frame: str) -> PoseFix:
    """
    Read a ``PoseWithCovarianceStamped`` as a world-frame :class:`PoseFix`.

    The variances are the covariance's x, y and yaw diagonal (row-major 6 x 6: indices 0, 7,
    35). A zero stamp becomes ``nan`` (:meth:`PoseInput` places such a pose "now").

    :raises ValueError: a frame other than the world frame (an empty one is taken as it),
        a non-finite position, an unusable orientation or a covariance of the wrong length.
    """
    frame = msg.header.frame_id.lstrip('/')
    if frame and frame != world_frame.lstrip('/'):
        raise ValueError(f'pose in frame {msg.header.frame_id!r}, expected {world_frame!r}')
    p = msg.pose.pose.position
    if not (math.isfinite(p.x) and math.isfinite(p.y)):
        raise ValueError(f'non-finite pose ({p.x}, {p.y})')
    yaw = yaw_from_quaternion(msg.pose.pose.orientation)
    cov = list(msg.pose.covariance)
    if len(cov) != 36:
        raise ValueError(f'covariance has {len(cov)} entries, expected 36')
    stamp = msg.header.stamp
    sec = stamp_to_sec(stamp) if (stamp.sec or stamp.nanosec) else math.nan
    return PoseFix(sec, (p.x, p.y, yaw), (float(cov[0]), float(cov[7])), float(cov[35]))


class PoseInput:
    """
    A navigator's pose source (see the module docstring).

    :param node: the node to declare parameters and subscriptions on.
    :param initial_pose: the ``initial_pose`` parameter's value (the odom frame in the world).
    :param world_frame: the frame fixes must be in.
    :param callback_group: of the two subscriptions (the node's default group if ``None``).

    Thread-safe: the estimator is used under one lock (odometry, fixes and the tick may come
    from different threads of a MultiThreadedExecutor).
    """

    def __init__(self, node: Node, initial_pose, world_frame: str,
                 callback_group=None) -> None:
        self._node = node
        self._world_frame = world_frame
        self._lock = threading.Lock()
        for spec in POSE_PARAMETERS:
            if not node.has_parameter(spec.name):
                node.declare_parameter(spec.name, spec.default,
                                       describe(spec, read_only=spec.name in READ_ONLY))
        values = {n: node.get_parameter(n).value for n in POSE_PARAMETER_NAMES}
        self.settings = localization_settings(values)
        self.topic = str(values['localization_topic']).strip() or 'amcl_pose'
        seed = tuple(initial_pose) if self.settings.pose_source == 'odom' else None
        self.estimator = PoseEstimator(self.settings, seed)
        self.bad_fixes = 0  # messages that could not be read
        self.tf_source = None
        if self.settings.pose_source == 'localization' and values['localization_input'] == 'tf':
            from gnn_rl_nav.ros.tf_pose import TfPoseSource

            base = str(values['tf_base_frame']).strip() or 'base_footprint'
            self.topic = f'tf ({world_frame} -> {base})'
            self.tf_source = TfPoseSource(node, world_frame, base, self._apply_fix,
                                          callback_group=callback_group)
        elif self.settings.pose_source == 'localization':
            node.create_subscription(PoseWithCovarianceStamped, self.topic, self._on_fix,
                                     FIX_QOS, callback_group=callback_group)
        node.create_subscription(PoseWithCovarianceStamped, INITIALPOSE_TOPIC,
                                 self._on_initialpose, FIX_QOS, callback_group=callback_group)
        node.add_on_set_parameters_callback(self._on_set_parameters)
        node.add_post_set_parameters_callback(self._after_set_parameters)

    # -- parameters -------------------------------------------------------------------------
    def _on_set_parameters(self, params) -> SetParametersResult:
        mine = {p.name: p.value for p in params if p.name in POSE_PARAMETER_NAMES}
        if not mine:
            return SetParametersResult(successful=True)
        values = {n: self._node.get_parameter(n).value for n in POSE_PARAMETER_NAMES}
        values.update(mine)
        try:
            localization_settings(values)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params) -> None:
        if {p.name for p in params} & set(POSE_PARAMETER_NAMES):
            values = {n: self._node.get_parameter(n).value for n in POSE_PARAMETER_NAMES}
            with self._lock:
                self.settings = localization_settings(values)
                self.estimator.settings = self.settings

    def world_frame_changed(self, world_frame: str) -> None:
        """Take a new world frame for the fixes (the node's ``world_frame`` parameter)."""
        self._world_frame = world_frame

    # -- inputs -----------------------------------------------------------------------------
    def on_odom(self, stamp: Time, odom_pose) -> None:
        """Feed one good odometry reading (odom frame) with its header stamp."""
        sec = stamp_to_sec(stamp) if (stamp.sec or stamp.nanosec) else self._now()
        try:
            with self._lock:
                first = self.estimator.fixes == 0
                kept = self.estimator.add_odometry(sec, odom_pose)
                localized = first and self.estimator.fixes > 0  # a held fix was placed
                pose = self.estimator.pose()
        except ValueError as exc:  # the node checks odometry first: this is a backstop
            self._node.get_logger().warning(f'odometry not usable for the pose: {exc}',
                                            throttle_duration_sec=LOG_THROTTLE_S)
            return
        if localized:
            self._log_localized(pose)
        if not kept:
            self._node.get_logger().warning(
                f'odometry reset ({self.estimator.last_reset_reason}): world pose kept, '
                'older localization fixes can no longer be placed')

    def _now(self) -> float:
        return self._node.get_clock().now().nanoseconds * 1e-9

    def _read(self, msg: PoseWithCovarianceStamped, topic: str) -> PoseFix | None:
        try:
            return fix_from_msg(msg, self._world_frame)
        except ValueError as exc:
            self.bad_fixes += 1
            self._node.get_logger().warning(f'bad {topic} message ({self.bad_fixes} so far): '
                                            f'{exc}', throttle_duration_sec=LOG_THROTTLE_S)
            return None

    def _on_fix(self, msg: PoseWithCovarianceStamped) -> None:
        fix = self._read(msg, self.topic)
        if fix is not None:
            self._apply_fix(fix)

    def _apply_fix(self, fix: PoseFix) -> None:
        """Hand one fix (a message's, or a TF lookup's) to the estimator."""
        now = self._now()
        with self._lock:
            if not math.isfinite(fix.stamp):
                newest = self.estimator.newest_stamp
                fix = fix._replace(stamp=now if newest is None else newest)
            first = self.estimator.fixes == 0
            result = self.estimator.add_fix(fix)
            pose = self.estimator.pose()
        log = self._node.get_logger()
        if result.applied and first:
            self._log_localized(pose)
        elif result.outcome is FixOutcome.HELD:
            log.debug(f'{self.topic} fix {result.reason}')
        elif not result.applied:
            level = log.info if result.outcome is FixOutcome.NO_ODOMETRY else log.warning
            level(f'{self.topic} fix refused: {result.reason}',
                  throttle_duration_sec=LOG_THROTTLE_S)

    def _log_localized(self, pose) -> None:
        x, y, yaw = pose
        self._node.get_logger().info(f'localized by {self.topic}: ({x:.2f}, {y:.2f}, {yaw:.2f})')

    def _on_initialpose(self, msg: PoseWithCovarianceStamped) -> None:
        fix = self._read(msg, INITIALPOSE_TOPIC)
        if fix is None:
            return
        stamp = fix.stamp if math.isfinite(fix.stamp) else None
        with self._lock:
            result = self.estimator.set_pose(fix.pose, stamp)
        log = self._node.get_logger()
        if result.applied:
            x, y, yaw = fix.pose
            log.info(f'initialpose: the robot is at ({x:.2f}, {y:.2f}, {yaw:.2f})')
        else:
            log.warning(f'initialpose refused: {result.reason}')

    # -- outputs ----------------------------------------------------------------------------
    def world_pose(self):
        """Return the robot's world pose ``(x, y, yaw)`` at the newest odometry, or ``None``."""
        with self._lock:
            return self.estimator.pose()

    def status(self) -> LocalizationStatus:
        """Return the estimator's status (localized, stale, reason, fix age, counts)."""
        with self._lock:
            return self.estimator.status()

    def stop_reason(self) -> str:
        """Return '' when the localization lets the robot drive, else why it must stand."""
        status = self.status()
        if not status.localized or status.stale:
            return status.reason
        return ''

    @property
    def pose_source(self) -> str:
        """``odom`` or ``localization``."""
        return self.settings.pose_source
