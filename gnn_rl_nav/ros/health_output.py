"""
The navigator's operator view: ``/diagnostics`` and ``navigator/markers`` at a low rate.

:class:`HealthOutput` attaches to a node: it declares ``diagnostics_rate_hz`` and
``markers_rate_hz``, creates the two publishers and their timers, and on each timer asks the
node for a :class:`NavigatorView` (plain numbers the node already keeps), which it turns into a
``DiagnosticArray`` (:mod:`gnn_rl_nav.ros.diagnostics`, levels from
:mod:`gnn_rl_nav.core.health`) or a ``MarkerArray`` (:mod:`gnn_rl_nav.ros.markers`). Nothing
here runs in the control tick; a view that cannot be built is logged (throttled), never raised.

Topics: ``/diagnostics`` (absolute, ``diagnostic_msgs/DiagnosticArray``, reliable depth 10:
what the diagnostic aggregator and rqt_robot_monitor read) and ``navigator/markers``
(relative, ``visualization_msgs/MarkerArray``, reliable depth 1). Timers run on the steady
clock, so diagnostics keep coming while ``/clock`` stands still (and can say so); the counters'
rates are per second of the node's time (``now``: the simulated one under ``use_sim_time``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import math
import time
from typing import NamedTuple

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import MarkerArray

from gnn_rl_nav.core.health import (
    HealthCounters,
    HealthSummary,
    HealthThresholds,
    HealthWindow,
)
from gnn_rl_nav.ros.diagnostics import diagnostic_array, DIAGNOSTICS_TOPIC
from gnn_rl_nav.ros.markers import MarkerBuilder, MARKERS_TOPIC, MarkerScene
from gnn_rl_nav.ros.params import describe, ParamSpec
from gnn_rl_nav.ros.pose_input import PoseInput
from gnn_rl_nav.ros.wait_loop import NOT_EXECUTED, WaitLoop

DIAGNOSTICS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
MARKERS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
LOG_THROTTLE_S = 10.0  # [s]
# No QoS event handlers on these reliable volatile outputs (no reader asks more of them): each
# would be waited on at every wake of the node's executor (issue 14).
NO_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)

OUTPUT_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec('diagnostics_rate_hz', 1.0, 'rate of /diagnostics [Hz]; 0 = off (read only)',
              0.0, 10.0),
    ParamSpec('markers_rate_hz', 2.0, 'rate of navigator/markers [Hz]; 0 = off (read only)',
              0.0, 30.0),
)
OUTPUT_PARAMETER_NAMES = tuple(p.name for p in OUTPUT_PARAMETERS)


class NavigatorView(NamedTuple):
    """What the operator view shows of one navigator, as plain numbers (world frame)."""

    robot: str
    world_frame: str
    state: str  # idle / navigating / reached / stopped / paused / inactive / ...
    reason: str
    scan_age_s: float | None  # [s]; None: no valid scan yet
    odom_age_s: float | None  # [s]; None: no valid odometry yet
    pose: tuple[float, float, float] | None  # [m, m, rad]
    goal: tuple[float, float] | None  # [m]
    neighbours: Sequence[tuple[str, tuple[float, float]]]  # (name, (x, y) [m])
    counters: HealthCounters  # totals, stamped on the node's time [s]
    tick_ms: float  # [ms]
    tick_ms_max: float  # [ms]
    control_rate_hz: float  # [Hz] target
    sensor_timeout_s: float  # [s]
    robot_radius: float  # [m]
    d_safe: float  # [m]
    goal_tolerance: float  # [m]
    policy_path: np.ndarray | None = None  # (n, 2) robot frame [m], last decision
    refined_path: np.ndarray | None = None  # (n, 2) robot frame [m], last decision
    extra: tuple[tuple[str, str], ...] = ()  # more key/values for the diagnostics
    faults: tuple[str, ...] = ()  # the reasons of the node's fault holds (HealthSummary.faults)


class HealthOutput:
    """
    ``/diagnostics`` and ``navigator/markers`` of one navigator (see the module docstring).

    :param node: the navigator node.
    :param view: returns the navigator's current :class:`NavigatorView`.
    :param pose_input: the node's pose source, for the localization's part of the health.
    :param loop: run the timers on this :class:`~gnn_rl_nav.ros.wait_loop.WaitLoop` (the
        navigator's ``health`` thread) instead of the node's executor.

    Nothing is built for an output nobody reads (no matched subscription): a ``MarkerArray``
    cost ~2 ms of CPU here, a ``DiagnosticArray`` ~1 ms.
    """

    def __init__(self, node: Node, view: Callable[[], NavigatorView],
                 pose_input: PoseInput | None = None,
                 now: Callable[[], float] = time.monotonic, loop: WaitLoop | None = None) -> None:
        self._node = node
        self._now = now
        self._view = view
        self._pose_input = pose_input
        for spec in OUTPUT_PARAMETERS:
            if not node.has_parameter(spec.name):
                node.declare_parameter(spec.name, spec.default, describe(spec, read_only=True))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        group = None if loop is None else NOT_EXECUTED

        def timer(period: float, callback: Callable[[], None]) -> None:
            made = node.create_timer(period, callback, clock=steady, callback_group=group)
            if loop is not None:
                loop.add_timer(made)

        # Built last in the node's __init__: its counters are zero now.
        self._window = HealthWindow(HealthCounters(stamp=self.now()))
        self._markers = MarkerBuilder()
        self.diagnostics_pub = self.markers_pub = None
        rate = float(node.get_parameter('diagnostics_rate_hz').value)
        if rate > 0:
            self.diagnostics_pub = node.create_publisher(
                DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS, event_callbacks=NO_EVENTS)
            timer(1.0 / rate, self.publish_diagnostics)
        rate = float(node.get_parameter('markers_rate_hz').value)
        if rate > 0:
            self.markers_lifetime_s = max(3.0 / rate, 1.0)  # [s] three periods
            self._markers = MarkerBuilder(lifetime_s=self.markers_lifetime_s)
            self.markers_pub = node.create_publisher(MarkerArray, MARKERS_TOPIC, MARKERS_QOS,
                                                     event_callbacks=NO_EVENTS)
            timer(1.0 / rate, self.publish_markers)

    def now(self) -> float:
        """Return the node's time [s] (``now``), the clock of the view's ages and counters."""
        return self._now()

    def summary(self, view: NavigatorView) -> tuple[HealthSummary, HealthThresholds]:
        """Turn a view into the health summary and the thresholds to judge it by."""
        window = self._window.update(view.counters)
        loc_ok, loc_reason, fix_age, source = True, '', None, 'odom'
        if self._pose_input is not None:
            status = self._pose_input.status()
            source = self._pose_input.pose_source
            loc_reason = self._pose_input.stop_reason()
            loc_ok = not loc_reason
            fix_age = status.fix_age_s
        summary = HealthSummary(
            robot=view.robot, state=view.state, reason=view.reason, scan_age_s=view.scan_age_s,
            odom_age_s=view.odom_age_s, window=window, counters=view.counters,
            tick_ms=view.tick_ms, tick_ms_max=view.tick_ms_max,
            neighbours=tuple(sorted(n for n, _ in view.neighbours)), pose_source=source,
            localization_ok=loc_ok, localization_reason=loc_reason, fix_age_s=fix_age,
            faults=tuple(view.faults), extra=tuple(view.extra))
        thresholds = HealthThresholds(control_rate_hz=view.control_rate_hz,
                                      sensor_timeout_s=view.sensor_timeout_s)
        return summary, thresholds

    def publish_diagnostics(self) -> None:
        """
        Publish one ``DiagnosticArray`` (a timer's callback; never raises; none for nobody).

        While nobody reads ``/diagnostics`` (no aggregator, no monitor) nothing is built: ~0.1 ms
        of CPU a tick here (issue 14). The first array a new reader gets counts its rates over
        the time since the last one built (the window reaches back to it).
        """
        if self.diagnostics_pub.get_subscription_count() == 0:
            return
        try:
            summary, thresholds = self.summary(self._view())
            msg = diagnostic_array([summary], thresholds, self._node.get_clock().now().to_msg())
        except Exception as exc:  # noqa: BLE001 - diagnostics must not take the node down
            self._node.get_logger().error(f'diagnostics failed: {exc!r}',
                                          throttle_duration_sec=LOG_THROTTLE_S)
            return
        self.diagnostics_pub.publish(msg)

    def publish_markers(self) -> None:
        """Publish one ``MarkerArray`` (a timer's callback; never raises; none for nobody)."""
        if self.markers_pub.get_subscription_count() == 0:
            return
        try:
            v = self._view()
            scene = MarkerScene(
                robot=v.robot, frame_id=v.world_frame, pose=v.pose,
                robot_radius=v.robot_radius, d_safe=v.d_safe, neighbours=list(v.neighbours),
                policy_path=v.policy_path, refined_path=v.refined_path, goal=v.goal,
                goal_tolerance=v.goal_tolerance)
            msg = self._markers.build(scene, self._node.get_clock().now().to_msg())
        except Exception as exc:  # noqa: BLE001 - markers must not take the node down
            self._node.get_logger().error(f'markers failed: {exc!r}',
                                          throttle_duration_sec=LOG_THROTTLE_S)
            return
        self.markers_pub.publish(msg)


def age(now: float, then: float | None) -> float | None:
    """Return ``now - then`` [s], or ``None`` when ``then`` is ``None`` or not finite."""
    if then is None or not math.isfinite(then):
        return None
    return max(0.0, now - then)
