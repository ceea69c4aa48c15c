"""
The navigator's ``/fleet/states`` reader: taken by the tick, and by a thread of its own in a flood.

rclpy's executors dispatch one Python callback per message, and building a Python
``nav_msgs/Odometry`` (two 36-double covariances) costs about a millisecond on a busy robot: a
flood of ~1.7k states/s of other names then fills the reader's queue, and a real neighbour's
states are dropped or arrive stale (issue 13). :class:`FleetReader` takes the messages raw from
a subscription no executor waits on, parses them from CDR
(:func:`gnn_rl_nav.ros.conversions.fleet_state_from_cdr`, ~30x cheaper) and offers them to the
ROS-free :class:`gnn_rl_nav.core.fleet_filter.FleetFilter`.

Who takes them (issue 14): the control thread, at each tick (:meth:`FleetReader.poll`, at
most :data:`POLL_MOST` a call), so the neighbours are as fresh as the tick that uses them and
no thread wakes for a state: a thread woken per message (the robot's own echo after each tick,
each neighbour's states at 10 Hz) cost ~0.14 ms of CPU a wake here, ~1.3 ms a tick in a fleet of
ten. When a poll finds more waiting than it may take (a burst, a flood), the reader's thread
wakes and drains the subscription as fast as messages come (after a take of more than one it
sleeps :data:`BATCH_S`, so the next take finds a batch; the polls take nothing meanwhile) until a
second passes without a backlog; then it sleeps again. The sleeping thread looks every
:data:`DORMANT_WAIT_S` whether the polls still come and, when none came for :data:`POLL_GAP_S`
(a tick that hangs, a stalled ``/clock``), drains the queue itself: states never wait in it
until they are stale. The subscription belongs to a helper node that no executor waits on
(otherwise the executor would take the messages too).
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
BATCH_S = 0.005  # [s] the draining thread sleeps this long after taking more than one message
WAIT_S = 0.5  # [s] longest wait for a message (then it checks whether the context is shut down)
# states one poll takes at most (more waiting than this: the thread drains the rest); a fleet of
# 60 robots at 10 Hz leaves fewer between two 10 Hz ticks
POLL_MOST = 64
MAX_TAKE = 5000  # states one take of the thread handles at most (the queue keeps 1000)
IDLE_S = 1.0  # [s] without a take of more than one message: the draining thread sleeps again
DORMANT_WAIT_S = 0.25  # [s] the sleeping thread's look whether the polls still come
POLL_GAP_S = 0.3  # [s] no poll for this long: the thread drains the queue itself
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
        self._draining = threading.Event()  # a backlog: the thread drains the subscription
        self._take_lock = threading.Lock()  # one taker at a time: every state once, in order
        self._polled_at = time.monotonic()  # [s] the last poll
        self.drains = 0  # times a poll woke the thread to drain a backlog
        self._own_sent: tuple[bytes, ...] = ()  # the robot's last two states as it sent them
        self.taken = {'poll': 0, 'thread': 0}  # states taken by the polls and by the thread
        self._thread = threading.Thread(target=self._run, name='fleet_reader', daemon=True)
        self._thread.start()

    def poll(self, most: int = POLL_MOST) -> int:
        """
        Take the states waiting, at most ``most`` (the control thread, at each tick).

        More waiting than that (a burst, a flood) wakes the thread, which drains the rest; while
        it drains, a poll takes nothing (a drain of a full queue holds its lock ~30 ms here: the
        tick does not wait for it). Returns how many were taken.
        """
        self._polled_at = time.monotonic()
        if self._draining.is_set():
            return 0  # the thread drains a backlog: the tick neither waits for it nor helps
        taken = self._take(most, 'poll')
        if taken >= most:
            self.drains += 1
            self._draining.set()
        return taken

    def _take(self, most: int | None = None, by: str = 'thread') -> int:
        """Take and offer up to ``most`` waiting states (None: MAX_TAKE); return the count."""
        taken, most = 0, MAX_TAKE if most is None else most
        with self._take_lock, self._sub.handle:
            while taken < most:
                try:
                    item = self._sub.handle.take_message(Odometry, True)
                except Exception as exc:  # noqa: BLE001 - a message rcl cannot take
                    if self._stop.is_set() or not self._node.context.ok():
                        return taken
                    self._on_bad(exc)
                    taken += 1
                    continue
                if item is None:
                    break
                if item[0] in self._own_sent:  # its own echo, byte for byte: nothing to parse
                    with self._lock:
                        self._filter.refused['own_name'] += 1
                else:
                    self._offer(item[0])
                taken += 1
            self.taken[by] += taken
        return taken

    def _run(self) -> None:
        context = self._node.context
        try:
            self._loop(context)
        except Exception:  # noqa: BLE001 - the context or a handle went while closing
            if not (self._stop.is_set() or not context.ok()):
                raise

    def _loop(self, context) -> None:
        handle, wake = self._sub.handle, self._wake.handle
        wait_ns = int(WAIT_S * 1e9)
        busy_at = time.monotonic()  # [s] the last take of more than one message
        with context.handle, wake:
            wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, context.handle)
            while not self._stop.is_set():
                if not self._draining.is_set():  # asleep: the polls take the states
                    self._draining.wait(DORMANT_WAIT_S)
                    if self._stop.is_set():
                        return
                    if not self._draining.is_set():
                        if time.monotonic() - self._polled_at >= POLL_GAP_S:
                            self._take()  # nobody polls: states must not wait until stale
                        continue
                    busy_at = time.monotonic()
                with handle:
                    wait_set.clear_entities()
                    wait_set.add_subscription(handle)
                    wait_set.add_guard_condition(wake)
                    wait_set.wait(wait_ns)
                if self._stop.is_set():
                    return
                taken = self._take()
                if taken > 1:
                    busy_at = time.monotonic()
                    self._stop.wait(BATCH_S)
                elif time.monotonic() - busy_at >= IDLE_S:
                    self._draining.clear()  # the backlog is gone: the polls keep up again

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

    def set_own_position(self, xy, sent: bytes | None = None) -> None:
        """
        Set where the robot is (world [m]): its own echo on the topic comes from there.

        ``sent``: the state it publishes from there (CDR bytes). Its echo, the same bytes, is
        counted as ``own_name`` without being parsed (another robot under the same name sends
        other bytes, and is judged by the filter as before).
        """
        with self._lock:
            self._filter.set_own_position(xy)
            if sent is not None:
                self._own_sent = (self._own_sent[-1:] + (sent,))

    def refused(self) -> dict[str, int]:
        """Refusals so far by reason (only the reasons that happened)."""
        with self._lock:
            return {k: v for k, v in self._filter.refused.items() if v}

    def close(self) -> None:
        self._stop.set()
        self._draining.set()
        self._wake.trigger()
        self._thread.join(timeout=1.0)
        self._node.destroy_node()
