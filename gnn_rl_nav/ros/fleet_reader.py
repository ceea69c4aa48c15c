"""
The navigator's ``/fleet/states`` reader: a thread of its own, outside the executor.

rclpy's executors dispatch one Python callback per message, and building a Python
``nav_msgs/Odometry`` (two 36-double covariances) costs about a millisecond on a busy robot: a
flood of ~1.7k states/s of other names then fills the reader's queue, and a real neighbour's
states are dropped or arrive stale (issue 13). :class:`FleetReader` instead waits on the
subscription alone (an rcl wait set built once, no executor), takes every message there is,
raw, parses it from CDR (:func:`gnn_rl_nav.ros.conversions.fleet_state_from_cdr`, ~30x cheaper)
and offers it to the ROS-free :class:`gnn_rl_nav.core.fleet_filter.FleetFilter`; after a take
of more than one message (a burst, or a flood) it sleeps :data:`BATCH_S` so that the next take
finds a batch. The subscription belongs to a helper node that no executor waits on (otherwise
the executor would take the messages too). It used to poll every 5 ms: 200 wakeups a second of
a robot with no neighbour (~1.5 ms of CPU per 10 Hz tick on this project's VM, issue 14).
"""

from __future__ import annotations

import math
import threading
import time

from nav_msgs.msg import Odometry
import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from gnn_rl_nav.core.fleet_filter import FleetFilter, FleetFilterSettings
from gnn_rl_nav.ros import conversions as conv

# Read best effort (matches any writer), deep enough for a burst of a large fleet between two
# takes of the reader thread.
FLEET_SUB_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                           history=HistoryPolicy.KEEP_LAST)
BATCH_S = 0.005  # [s] the reader sleeps this long after taking more than one message
WAIT_S = 0.5  # [s] longest wait for a message (then it checks whether the context is shut down)
CLASH_LOG_S = 5.0  # [s] between two errors about another robot using this robot's name
SKEW_LOG_S = 10.0  # [s] between two warnings about fleet states stamped too far off


class FleetReader:
    """
    Read ``topic`` for ``node`` into a :class:`FleetFilter` (thread-safe accessors).

    :param on_bad: called with the exception of a message that cannot be used (counting,
        logging: it must be cheap and must not raise).
    """

    def __init__(self, node: Node, topic: str, own_name: str, settings: FleetFilterSettings,
                 on_bad) -> None:
        self._clock = node.get_clock()
        self._logger = node.get_logger()
        self._logged: dict[str, float] = {}  # refusal reason -> when last logged (monotonic)
        self._on_bad = on_bad
        self._lock = threading.Lock()
        self._filter = FleetFilter(own_name, settings)
        self._node = rclpy.create_node(
            f'{node.get_name()}_fleet_reader', namespace=node.get_namespace(),
            context=node.context, use_global_arguments=False, start_parameter_services=False,
            enable_rosout=False)
        self._sub = self._node.create_subscription(
            Odometry, node.resolve_topic_name(topic), lambda _: None, FLEET_SUB_QOS)
        self._wake = self._node.create_guard_condition(lambda: None)  # close() ends the wait
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='fleet_reader', daemon=True)
        self._thread.start()

    def _run(self) -> None:
        handle, wake, context = self._sub.handle, self._wake.handle, self._node.context
        wait_ns = int(WAIT_S * 1e9)
        try:
            with context.handle, wake:
                wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, context.handle)
                while not self._stop.is_set():
                    taken = 0
                    try:
                        with handle:
                            wait_set.clear_entities()
                            wait_set.add_subscription(handle)
                            wait_set.add_guard_condition(wake)
                            wait_set.wait(wait_ns)
                            while (item := handle.take_message(Odometry, True)) is not None:
                                self._offer(item[0])
                                taken += 1
                    except Exception as exc:  # noqa: BLE001 - shut down, or a message rcl cannot take
                        if self._stop.is_set() or not context.ok():
                            return
                        self._on_bad(exc)
                    if taken > 1:
                        self._stop.wait(BATCH_S)
        except Exception:  # noqa: BLE001 - the context or a handle went while closing
            if not (self._stop.is_set() or not context.ok()):
                raise

    def _offer(self, data: bytes) -> None:
        try:
            state = conv.fleet_state_from_cdr(data)
        except ValueError as exc:
            self._on_bad(exc)
            return
        now = self._clock.now().nanoseconds * 1e-9
        with self._lock:
            reason = self._filter.offer(state, now)
            clash = self._filter.last_clash
            limits = self._filter.settings
        if reason not in ('name_clash', 'future', 'stale') or now <= 0.0:
            return  # (a simulated clock before its first /clock reads 0: nothing to say)
        # throttled here: rclpy's own throttle inspects the caller's frame on every call,
        # which a flood of refused states would pay per message
        mono = time.monotonic()
        if mono - self._logged.get(reason, -math.inf) < (
                CLASH_LOG_S if reason == 'name_clash' else SKEW_LOG_S):
            return
        self._logged[reason] = mono
        age = now - state.stamp  # [s] (what the filter judged)
        if reason == 'name_clash':
            x, y, dist = clash
            self._logger.error(
                f"another robot publishes fleet states as {state.name!r}, this robot's name "
                f"(at ({x:.2f}, {y:.2f}), {dist:.2f} m away): the two ignore each other's "
                'states; give every robot its own robot_name (or namespace)')
        elif reason == 'future':  # a Raspberry Pi without network time starts with its own
            self._logger.warning(
                f'fleet states from {state.name!r} are stamped {-age:.2f} s ahead of this '
                f"robot's clock (more than {limits.future_s:g} s): refused; are the robots' "
                'clocks synchronised (chrony / NTP on every robot)?')
        elif reason == 'stale':
            self._logger.warning(
                f'fleet states from {state.name!r} are stamped {age:.2f} s ago (more than '
                f'fleet_timeout_s {limits.timeout_s:g} s): refused; a slow link, or clocks '
                'out of sync (chrony / NTP on every robot)?')

    # -- for the tick and the parameter callback --------------------------------------------
    @property
    def own_name(self) -> str:
        return self._filter.own_name

    def set_settings(self, settings: FleetFilterSettings) -> None:
        with self._lock:
            self._filter.settings = settings

    def neighbours(self, xy) -> list:
        """Fresh states within comm_radius of the robot at world ``xy`` [m], nearest first."""
        now = self._clock.now().nanoseconds * 1e-9
        with self._lock:
            self._filter.set_own_position(xy)
            return self._filter.neighbours(xy, now)

    def set_own_position(self, xy) -> None:
        """Set where the robot is (world [m]): its own echo on the topic comes from there."""
        with self._lock:
            self._filter.set_own_position(xy)

    def refused(self) -> dict[str, int]:
        """Refusals so far by reason (only the reasons that happened)."""
        with self._lock:
            return {k: v for k, v in self._filter.refused.items() if v}

    def close(self) -> None:
        self._stop.set()
        self._wake.trigger()
        self._thread.join(timeout=1.0)
        self._node.destroy_node()
