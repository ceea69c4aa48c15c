"""The navigator's executor-free threads (gnn_rl_nav.ros.wait_loop) over DDS, in this process."""

from __future__ import annotations

import threading
import time

import rclpy.node
from ros_helpers import wait_until
from std_msgs.msg import String

from gnn_rl_nav.ros.wait_loop import NOT_EXECUTED, WaitLoop


def test_wait_loop__runs_timer_guard_and_every_message_on_its_thread_not_the_executors(session):
    node = session.add(rclpy.create_node('loop_test', context=session.context))
    calls: dict[str, list] = {'timer': [], 'guard': [], 'msg': []}

    def record(kind):
        return lambda *args: calls[kind].append((threading.current_thread().name, *args))

    loop = WaitLoop(node, 'test_loop', on_failure=record('failure'))
    timer = node.create_timer(0.05, record('timer'), callback_group=NOT_EXECUTED)
    guard = node.create_guard_condition(record('guard'), callback_group=NOT_EXECUTED)
    sub = node.create_subscription(String, 'loop_topic', lambda m: calls['msg'].append(
        (threading.current_thread().name, m.data)), 10, callback_group=NOT_EXECUTED)
    for entity, add in ((timer, loop.add_timer), (guard, loop.add_guard_condition),
                        (sub, loop.add_subscription)):
        add(entity)
    pub = session.node.create_publisher(String, 'loop_topic', 10)
    loop.start()
    try:
        wait_until(lambda: len(calls['timer']) >= 4, 5.0, 'four timer calls')
        guard.trigger()
        wait_until(lambda: calls['guard'], 2.0, 'the guard callback')
        wait_until(lambda: pub.get_subscription_count() > 0, 5.0, 'discovery')
        for k in range(5):
            pub.publish(String(data=str(k)))
        wait_until(lambda: len(calls['msg']) >= 5, 5.0, 'five messages')
        assert [d for _, d in calls['msg']] == ['0', '1', '2', '3', '4']  # each once, in order
        names = {c[0] for kind in ('timer', 'guard', 'msg') for c in calls[kind]}
        assert names == {'test_loop'}  # the session's executor runs none of them
        assert loop.alive and loop.failure is None
    finally:
        loop.close()
    assert not loop.alive
    n = len(calls['timer'])
    time.sleep(0.2)
    assert len(calls['timer']) == n  # closed: no more calls


def test_wait_loop__a_raising_callback_ends_it_and_reports_the_exception(session):
    node = session.add(rclpy.create_node('loop_fail', context=session.context))
    failures = []
    loop = WaitLoop(node, 'failing', on_failure=failures.append)

    def boom():
        raise RuntimeError('tick broke')

    loop.add_timer(node.create_timer(0.02, boom, callback_group=NOT_EXECUTED))
    loop.start()
    try:
        wait_until(lambda: failures, 5.0, 'the failure')
        wait_until(lambda: not loop.alive, 2.0, 'the loop to end')
        assert isinstance(loop.failure, RuntimeError) and failures == [loop.failure]
    finally:
        loop.close()


def test_wait_loop_poll__takes_a_polled_subscriptions_messages_once_in_order_on_the_callers_thread(
        session):
    """Odometry's way (issue 14): the loop never wakes for a polled subscription, poll() does."""
    node = session.add(rclpy.create_node('loop_poll', context=session.context))
    got: list[tuple[str, str]] = []
    loop = WaitLoop(node, 'poll_loop', on_failure=lambda exc: got.append(('failure', repr(exc))))
    sub = node.create_subscription(String, 'poll_topic', lambda m: got.append(
        (threading.current_thread().name, m.data)), 20, callback_group=NOT_EXECUTED)
    loop.add_polled(sub)
    pub = session.node.create_publisher(String, 'poll_topic', 20)
    loop.start()
    try:
        wait_until(lambda: pub.get_subscription_count() > 0, 5.0, 'discovery')
        for k in range(6):
            pub.publish(String(data=str(k)))
        time.sleep(0.5)
        assert got == []  # waiting for a poll, not taken by the loop's thread
        taken = [0]

        def poll():
            taken[0] += loop.poll()

        threads = [threading.Thread(target=poll, name=f'poller{i}') for i in range(3)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        # six messages, each once, in the order sent, on the pollers' threads
        assert taken[0] == 6 and [d for _, d in got] == [str(k) for k in range(6)]
        assert {name for name, _ in got} <= {'poller0', 'poller1', 'poller2'}
        assert loop.poll() == 0  # nothing left
        for k in range(6, 26):  # a burst (a flood's beginning): at most `most` a poll
            pub.publish(String(data=str(k)))
        time.sleep(0.5)  # all 20 arrived (the subscription keeps 20)
        assert [loop.poll(most=8), loop.poll(most=8), loop.poll(most=8)] == [8, 8, 4]
        assert [d for _, d in got] == [str(k) for k in range(26)]
        assert loop.alive and loop.failure is None
    finally:
        loop.close()



def test_wait_loop__then_follows_a_wakes_messages_and_another_thread_may_take_them_in_order(
        session):
    """The navigator's scans: the tick (``then``) after each wake's scans; the watchdog's poll."""
    node = session.add(rclpy.create_node('loop_then', context=session.context))
    got: list[tuple[str, str]] = []
    thens: list[tuple[str, int]] = []
    loop = WaitLoop(node, 'then_loop', on_failure=lambda exc: got.append(('failure', repr(exc))))
    sub = node.create_subscription(String, 'then_topic', lambda m: got.append(
        (threading.current_thread().name, m.data)), 20, callback_group=NOT_EXECUTED)
    loop.add_subscription(sub, then=lambda: thens.append(
        (threading.current_thread().name, len(got))))
    pub = session.node.create_publisher(String, 'then_topic', 20)
    loop.start()
    try:
        wait_until(lambda: pub.get_subscription_count() > 0, 5.0, 'discovery')
        for k in range(3):
            pub.publish(String(data=str(k)))
            wait_until(lambda k=k: len(thens) == k + 1, 5.0, f'then after message {k}')
        # each then ran on the loop's thread after its message was handled
        assert thens == [('then_loop', 1), ('then_loop', 2), ('then_loop', 3)]
        assert {name for name, _ in got} == {'then_loop'}
        # another thread takes what waits (the loop's lock keeps the order); then is not called
        taken = []
        with loop._poll_lock:  # hold the loop off while the messages arrive
            for k in range(3, 8):
                pub.publish(String(data=str(k)))
            time.sleep(0.5)
            taken.append(loop.poll(waited=True))
        assert taken == [5]
        assert [d for _, d in got] == [str(k) for k in range(8)]
        assert {name for name, _ in got[3:]} == {threading.current_thread().name}
        time.sleep(0.2)
        assert len(thens) == 3 and loop.poll(waited=True) == 0
        assert loop.poll() == 0  # without waited: only polled subscriptions (none here)
        assert loop.alive and loop.failure is None
    finally:
        loop.close()
