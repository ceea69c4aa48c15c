"""The navigator's /fleet/states reader (gnn_rl_nav.ros.fleet_reader) over DDS, in this process."""

from __future__ import annotations

import time

from nav_msgs.msg import Odometry
import rclpy.node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import wait_until

from gnn_rl_nav.core.fleet_filter import FleetFilterSettings
from gnn_rl_nav.ros import conversions as conv
from gnn_rl_nav.ros import fleet_reader
from gnn_rl_nav.ros.fleet_reader import FleetReader

TOPIC = '/fleet/states'


def _state(node, name: str, x: float, y: float) -> Odometry:
    t = node.get_clock().now().nanoseconds * 1e-9
    return conv.fleet_state_to_msg(name, conv.Time(sec=int(t), nanosec=int(t % 1 * 1e9)),
                                   (x, y, 0.0), (0.0, 0.0), 0.0, 'map')


def _reader(session, name: str):
    node = session.add(rclpy.create_node(name, context=session.context))
    bad = []
    reader = FleetReader(node, TOPIC, 'me', FleetFilterSettings(), bad.append)
    pub = session.node.create_publisher(Odometry, TOPIC, QoSProfile(
        depth=200, reliability=ReliabilityPolicy.RELIABLE))
    return reader, pub, bad


def test_fleet_reader__the_polls_take_the_states_and_no_thread_wakes_for_them(
        session, monkeypatch):
    monkeypatch.setattr(fleet_reader, 'POLL_GAP_S', 60.0)  # (a slow CI's gap between polls)
    reader, pub, bad = _reader(session, 'fleet_poll')
    try:
        def polled_until(predicate, timeout, what):  # a tick's polls, every 50 ms
            def step():
                reader.poll()
                return predicate()
            return wait_until(step, timeout, what, poll=0.05)

        polled_until(lambda: pub.get_subscription_count() > 0, 5.0, 'discovery')
        for k in range(5):
            pub.publish(_state(session.node, f'r{k}', 0.5 + 0.1 * k, 0.0))
        polled_until(lambda: len(reader.neighbours((0.0, 0.0))) == 5, 5.0, 'five neighbours')
        assert [n.name for n in reader.neighbours((0.0, 0.0))] == [f'r{k}' for k in range(5)]
        assert reader.taken == {'poll': 5, 'thread': 0} and reader.drains == 0 and not bad
    finally:
        reader.close()


def test_fleet_reader__a_backlog_wakes_the_thread_and_it_drains_it(session, monkeypatch):
    monkeypatch.setattr(fleet_reader, 'POLL_GAP_S', 60.0)  # only the backlog wakes it
    reader, pub, bad = _reader(session, 'fleet_flood')
    try:
        wait_until(lambda: (reader.poll(), pub.get_subscription_count() > 0)[1], 5.0,
                   'discovery', poll=0.05)
        with reader._take_lock:  # (a tick busy elsewhere: they wait in the queue)
            for k in range(150):  # more than a poll takes
                pub.publish(_state(session.node, f'f{k}', 1.0, 0.01 * k))
            time.sleep(0.3)
        assert reader.poll() == fleet_reader.POLL_MOST and reader.drains == 1
        wait_until(lambda: sum(reader.taken.values()) == 150, 5.0, 'the rest, by the thread')
        assert reader.taken['thread'] == 150 - fleet_reader.POLL_MOST and not bad
    finally:
        reader.close()


def test_fleet_reader__without_polls_the_thread_takes_them_before_they_go_stale(session):
    """A tick that hangs or a stalled /clock: the states do not wait until they are stale."""
    reader, pub, bad = _reader(session, 'fleet_nopoll')
    try:
        wait_until(lambda: pub.get_subscription_count() > 0, 5.0, 'discovery')
        pub.publish(_state(session.node, 'late', 1.0, 0.0))
        # (within POLL_GAP_S + DORMANT_WAIT_S, 0.55 s, of a stalled poll; 3 s for a slow CI)
        wait_until(lambda: reader.taken['thread'] == 1, 3.0, 'the thread to take it')
        assert reader.taken['poll'] == 0 and not bad
        assert [n.name for n in reader.neighbours((0.0, 0.0))] == ['late']
    finally:
        reader.close()


def test_fleet_reader__its_own_echo_is_counted_unparsed_a_namesake_elsewhere_is_a_clash(
        session, monkeypatch):
    monkeypatch.setattr(fleet_reader, 'POLL_GAP_S', 60.0)
    reader, _, bad = _reader(session, 'fleet_echo')
    pub = session.node.create_publisher(Odometry, TOPIC, 10)  # best effort, as the navigator's
    parsed = []
    real_parse = conv.fleet_state_from_cdr
    monkeypatch.setattr(conv, 'fleet_state_from_cdr', lambda data: parsed.append(1) or
                        real_parse(data))
    try:
        wait_until(lambda: pub.get_subscription_count() > 0, 5.0, 'discovery')
        stamp = _state(session.node, 'me', 0.0, 0.0).header.stamp
        for k in range(3):  # the navigator's way: bytes noted, then published
            data = conv.fleet_state_to_cdr('me', stamp, (0.1 * k, 0.0, 0.0), (0.0, 0.0), 0.0,
                                           'map')
            reader.set_own_position((0.1 * k, 0.0), data)
            pub.publish(data)
            wait_until(lambda k=k: (reader.poll(), reader.refused().get('own_name', 0))[1]
                       == k + 1, 5.0, f'echo {k}')
        assert parsed == [] and reader.taken['poll'] == 3
        # another robot under the same name, 2 m away: parsed, and a name clash
        pub.publish(conv.fleet_state_to_cdr('me', stamp, (2.2, 0.0, 0.0), (0.0, 0.0), 0.0, 'map'))
        wait_until(lambda: (reader.poll(), reader.refused().get('name_clash'))[1], 5.0,
                   'the clash')
        assert parsed == [1] and reader.refused()['own_name'] == 3 and not bad
    finally:
        reader.close()
