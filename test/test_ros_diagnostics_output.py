"""HealthOutput over DDS: /diagnostics and navigator/markers from a node's view, at their rates."""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
import rclpy.node
from rclpy.parameter import Parameter
from ros_helpers import median_period
from visualization_msgs.msg import Marker, MarkerArray

from gnn_rl_nav.core.health import HealthCounters, Level
from gnn_rl_nav.core.robot import BURGER, GOAL_TOLERANCE
from gnn_rl_nav.ros.diagnostics import level_of, values_of
from gnn_rl_nav.ros.health_output import HealthOutput, NavigatorView


class FakeNavigator:
    """The numbers a navigator keeps, ticking at 10 Hz in the test's imagination."""

    def __init__(self):
        self.t0 = time.monotonic()
        self.scan_age = 0.05
        self.fail = False

    def view(self) -> NavigatorView:
        if self.fail:
            raise RuntimeError('view broke')
        now = time.monotonic()
        ticks = int((now - self.t0) * 10)
        return NavigatorView(
            robot='tb3_0', world_frame='map', state='navigating', reason='following',
            scan_age_s=self.scan_age, odom_age_s=0.02, pose=(1.0, 2.0, 0.0), goal=(3.0, 2.0),
            neighbours=[('tb3_1', (2.0, 2.5))],
            counters=HealthCounters(stamp=now, ticks=ticks), tick_ms=8.0, tick_ms_max=20.0,
            control_rate_hz=10.0, sensor_timeout_s=0.5, robot_radius=BURGER.radius,
            d_safe=0.15, goal_tolerance=GOAL_TOLERANCE,
            policy_path=np.array([[0.1, 0.0], [0.2, 0.0]]),
            refined_path=np.array([[0.1, 0.01], [0.2, 0.02]]))


def _node(session, **params):
    node = rclpy.node.Node('navigator', namespace='/tb3_0', context=session.context,
                           parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    return session.add(node)


def test_health_output__publishes_diagnostics_and_markers_at_their_rates(session):
    diag = session.record(DiagnosticArray, '/diagnostics')
    markers = session.record(MarkerArray, '/tb3_0/navigator/markers')
    fake = FakeNavigator()
    node = _node(session, diagnostics_rate_hz=4.0, markers_rate_hz=8.0)
    HealthOutput(node, fake.view)
    _, first = diag.wait_for(lambda m: True, timeout=20.0)
    status = first.status[0]
    assert status.name == 'gnn_rl_nav: tb3_0' and status.hardware_id == 'tb3_0'
    t0 = time.monotonic()
    time.sleep(2.0)
    # Median periods: a stall of a shared machine moves the count in 2 s, not the timers' period.
    assert 0.2 < median_period(diag.items(since=t0), stamped=True) < 0.3  # 4 Hz
    assert 0.1 < median_period(markers.items(since=t0)) < 0.15  # 8 Hz
    last = diag.last().status[0]
    assert level_of(last) is Level.OK, last.message
    values = values_of(last)
    assert values['Neighbours'] == 'tb3_1' and values['State'] == 'navigating'
    assert 8.0 <= float(values['Control rate (Hz)']) <= 12.0
    m = markers.last()
    assert {'tb3_0/footprint', 'tb3_0/refined_path', 'tb3_0/neighbour_names'} <= {
        x.ns for x in m.markers}
    assert all(x.header.frame_id == 'map' for x in m.markers)
    assert all(x.lifetime.sec + x.lifetime.nanosec * 1e-9 >= 1.0 for x in m.markers
               if x.action == Marker.ADD)


def test_health_output__a_stale_scan_turns_the_status_to_error_and_a_broken_view_is_survived(
        session):
    diag = session.record(DiagnosticArray, '/diagnostics')
    fake = FakeNavigator()
    node = _node(session, diagnostics_rate_hz=5.0, markers_rate_hz=0.0)
    output = HealthOutput(node, fake.view)
    assert output.markers_pub is None
    diag.wait_for(lambda m: level_of(m.status[0]) is Level.OK, timeout=20.0)
    fake.scan_age = 1.5
    _, msg = diag.wait_for(lambda m: level_of(m.status[0]) is Level.ERROR, timeout=10.0,
                           since=time.monotonic())
    assert msg.status[0].message.startswith('scan stale (1.50 s old')
    fake.fail = True
    time.sleep(0.6)
    fake.fail, fake.scan_age = False, 0.05
    diag.wait_for(lambda m: level_of(m.status[0]) is Level.OK, timeout=10.0,
                  since=time.monotonic())


@pytest.mark.parametrize('output_name', ['markers', 'diagnostics'])
def test_health_output__on_a_wait_loop_builds_an_output_only_for_a_reader(session, output_name):
    from gnn_rl_nav.ros.wait_loop import WaitLoop

    fake = FakeNavigator()
    asked = []

    def view() -> NavigatorView:
        asked.append(time.monotonic())
        return fake.view()

    rates = {'markers_rate_hz': 0.0, 'diagnostics_rate_hz': 0.0, f'{output_name}_rate_hz': 10.0}
    node = _node(session, **rates)
    failures = []
    loop = WaitLoop(node, 'health', failures.append)
    output = HealthOutput(node, view, loop=loop)
    pub = getattr(output, f'{output_name}_pub')
    loop.start()
    try:
        time.sleep(1.0)  # ten timer periods on the loop's thread, and nobody reads the output
        assert asked == [] and pub.get_subscription_count() == 0
        if output_name == 'markers':
            markers = session.record(MarkerArray, '/tb3_0/navigator/markers')
            _, msg = markers.wait_for(lambda m: True, timeout=20.0)
            assert 'tb3_0/footprint' in {x.ns for x in msg.markers} and asked
        else:
            diag = session.record(DiagnosticArray, '/diagnostics')
            _, msg = diag.wait_for(lambda m: True, timeout=20.0)
            assert msg.status[0].name.endswith('tb3_0') and asked
    finally:
        loop.close()
    assert failures == []
