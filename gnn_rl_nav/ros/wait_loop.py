"""
A thread that waits on a few entities of a node with one rcl wait set, outside any executor.

Why (issue 14): rclpy's executors rebuild their wait set in Python at every wake, and a wake of
the navigator node's executor (15 services, subscriptions, timers and their QoS event handlers)
cost ~1.3 ms of CPU on this project's 2-core VM, a ``MultiThreadedExecutor`` waking at least
twice per callback: ~7 ms of CPU per 10 Hz tick with the robot idle. The navigator's frequent
work (scans, the control tick) therefore runs on :class:`WaitLoop` threads that wait on their
own entities only; the executor keeps the rare ones (goals, services, parameters, lifecycle,
``/clock``, the health timers). Odometry (20-30 Hz) wakes no thread at all: a *polled*
subscription (:meth:`WaitLoop.add_polled`) is left waiting until the scan or the tick that
needs the pose takes its messages (:meth:`WaitLoop.poll`); a wake costs ~0.2 ms of CPU here
before its callback does anything.

The entities stay the node's own (same names, QoS and graph as before) but are created in
:data:`NOT_EXECUTED`, a callback group no executor runs, so only their loop takes them. A loop
runs its callbacks one at a time, in its own thread: a timer's when it is due, a guard
condition's after each trigger, a subscription's for every message waiting, in order, and then
the subscription's ``then`` once (the navigator's scans: the tick follows the scans it woke for,
on the same wake). Another thread may take a waited subscription's messages too
(:meth:`WaitLoop.poll` with ``waited``: the navigator's watchdog, while a long tick holds the
loop); every take runs under one lock, so each subscription's messages are handled once and in
order whoever takes them. A callback that raises ends the loop; :attr:`WaitLoop.failure`
holds the exception and ``on_failure`` is told (the navigator stops the robot and its program
exits, as it did when an exception ended the executor's spin).
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import ExitStack
import threading

from rclpy.callback_groups import CallbackGroup
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.subscription import Subscription
from rclpy.timer import Timer

WAIT_S = 1.0  # [s] longest wait (then the loop checks whether its context is shut down)
JOIN_S = 1.0  # [s] longest wait for a callback in flight when closing
# messages one poll takes from a polled subscription at most (odometry's history keeps 5: more
# than this in one poll is a flood, arriving while it runs)
POLL_MOST = 16
# messages a wake takes from a waited subscription at most (its history keeps fewer: a flood
# arriving while it takes them must not hold the loop; the next wait returns at once for the rest)
MAX_TAKE = 64


class NotExecuted(CallbackGroup):
    """A callback group whose entities no executor waits on (a :class:`WaitLoop` takes them)."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


NOT_EXECUTED = NotExecuted()


class WaitLoop:
    """
    Wait on subscriptions, timers and guard conditions of ``node`` in a thread named ``name``.

    Add the entities (created with ``callback_group=NOT_EXECUTED``), then :meth:`start`.

    :param on_failure: called on the loop's thread with the exception that ended it (must not
        raise).
    """

    def __init__(self, node: Node, name: str,
                 on_failure: Callable[[BaseException], None]) -> None:
        self._context = node.context
        self._on_failure = on_failure
        self.failure: BaseException | None = None
        self._subs: list[Subscription] = []
        self._then: list[Callable[[], None] | None] = []  # per waited subscription
        self._timers: list[Timer] = []
        self._guards: list[GuardCondition] = []
        self._polled: list[Subscription] = []
        self._poll_lock = threading.RLock()  # a callback may poll (a scan takes the odometry)
        self._stop = threading.Event()
        self._wake = GuardCondition(None, None, context=node.context)  # close() ends the wait
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def add_subscription(self, sub: Subscription,
                         then: Callable[[], None] | None = None) -> None:
        """
        Wait on ``sub``; after a wake's messages of it were handled, call ``then`` (if given).

        ``then`` runs on the loop's thread, outside the take lock, only when the loop itself
        took at least one message (not for those a :meth:`poll` took).
        """
        self._subs.append(sub)
        self._then.append(then)

    def add_polled(self, sub: Subscription) -> None:
        """
        Add a subscription the loop does not wait on: :meth:`poll` takes its messages.

        For a frequent message that only the next scan or tick needs (odometry at 20-30 Hz):
        a wake of this thread costs ~0.2 ms of CPU before its callback runs.
        """
        self._polled.append(sub)

    def poll(self, most: int = POLL_MOST, waited: bool = False) -> int:
        """
        Run the callback of the messages waiting on the polled subscriptions, oldest first.

        On the caller's thread; one caller at a time (a lock), so each subscription's messages
        are handled in order whichever thread polls. At most ``most`` a subscription per call:
        a publisher flooding the topic cannot hold the caller (the tick) in the loop; what it
        leaves waiting the subscription's history depth drops. With ``waited``, the
        subscriptions the loop waits on too (their ``then`` is not called). Returns how many
        were taken.
        """
        subs = self._polled + self._subs if waited else self._polled
        with self._poll_lock:
            return sum(self._take(sub, most) for sub in subs)

    @staticmethod
    def _take(sub: Subscription, most: int) -> int:
        """Handle up to ``most`` waiting messages of ``sub`` (the caller holds the lock)."""
        with sub.handle:  # valid while it is used (as an executor holds it)
            for count in range(most):
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    return count
                sub.callback(taken[0])
        return most

    def add_timer(self, timer: Timer) -> None:
        self._timers.append(timer)

    def add_guard_condition(self, guard: GuardCondition) -> None:
        self._guards.append(guard)

    def start(self) -> None:
        self._thread.start()

    @property
    def alive(self) -> bool:
        """Whether the thread runs (False before :meth:`start`, after a failure or close)."""
        return self._thread.is_alive()

    def close(self) -> None:
        """End the loop (waits up to JOIN_S for a callback in flight)."""
        self._stop.set()
        try:
            self._wake.trigger()
        except Exception:  # noqa: BLE001 - the context is gone: the loop ends on its own
            pass
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=JOIN_S)
        self._wake.destroy()

    def _run(self) -> None:
        try:
            self._loop()
        except Exception as exc:  # noqa: BLE001 - reported; the program decides what follows
            if self._stop.is_set() or not self._context.ok():
                return
            self.failure = exc
            self._on_failure(exc)

    def _loop(self) -> None:
        subs, timers, guards = self._subs, self._timers, self._guards
        wait_ns = int(WAIT_S * 1e9)
        with ExitStack() as held:  # the handles stay valid while the loop uses them
            held.enter_context(self._context.handle)
            for entity in subs + timers + guards + [self._wake]:
                held.enter_context(entity.handle)
            wait_set = _rclpy.WaitSet(len(subs), len(guards) + 1, len(timers), 0, 0, 0,
                                      self._context.handle)
            while not self._stop.is_set():
                wait_set.clear_entities()
                for sub in subs:
                    wait_set.add_subscription(sub.handle)
                for guard in guards:
                    wait_set.add_guard_condition(guard.handle)
                wait_set.add_guard_condition(self._wake.handle)
                for timer in timers:
                    wait_set.add_timer(timer.handle)
                wait_set.wait(wait_ns)
                if self._stop.is_set() or not self._context.ok():
                    return
                # Only the kinds this loop has (each query builds a list in Python). Messages
                # first: a due timer's callback (the tick) then sees the scan that came with it,
                # and a ``then`` that resets the timer (the tick on a scan) leaves it not due.
                ready = set(wait_set.get_ready_entities('subscription')) if subs else ()
                for sub, then in zip(subs, self._then, strict=True):
                    if sub.handle.pointer in ready:
                        with self._poll_lock:
                            taken = self._take(sub, MAX_TAKE)
                        if taken and then is not None:
                            then()
                ready = set(wait_set.get_ready_entities('timer')) if timers else ()
                for timer in timers:
                    if timer.handle.pointer in ready and timer.handle.is_timer_ready():
                        timer.handle.call_timer()
                        timer.callback()
                ready = set(wait_set.get_ready_entities('guard_condition')) if guards else ()
                for guard in guards:
                    if guard.handle.pointer in ready:
                        guard.callback()
