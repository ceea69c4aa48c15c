"""/diagnostics: the ROS-free health judgement and the DiagnosticArray built from it."""

from __future__ import annotations

from dataclasses import replace

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from gnn_rl_nav.core.health import (
    assess,
    fleet_rejects,
    HealthCounters,
    HealthSummary,
    HealthThresholds,
    HealthWindow,
    Level,
    WindowStats,
)
from gnn_rl_nav.ros.diagnostics import (
    diagnostic_array,
    diagnostic_status,
    level_of,
    status_name,
    values_of,
)

TH = HealthThresholds(control_rate_hz=10.0, sensor_timeout_s=0.5)


def _healthy(robot: str = 'tb3_0', **changes) -> HealthSummary:
    """Summarize a robot driving at 10 Hz for 1 s with fresh sensors and one neighbour."""
    summary = HealthSummary(
        robot=robot, state='navigating', reason='following the refined path',
        scan_age_s=0.05, odom_age_s=0.02, window=WindowStats(1.0, ticks=10),
        counters=HealthCounters(stamp=12.0, ticks=120), tick_ms=7.5, tick_ms_max=21.0,
        neighbours=('tb3_1',))
    return replace(summary, **changes)


def test_health__fresh_sensors_and_full_rate_are_ok_with_the_state_as_message():
    assert assess(_healthy(), TH) == (Level.OK, 'navigating')


@pytest.mark.parametrize('changes, level, text', [
    ({'scan_age_s': None}, Level.STALE, 'no scan received'),
    ({'odom_age_s': None, 'scan_age_s': None}, Level.STALE, 'no scan received; no odometry'),
    ({'scan_age_s': 0.8}, Level.ERROR, 'scan stale (0.80 s old, sensor_timeout_s 0.5)'),
    ({'odom_age_s': 2.0}, Level.ERROR, 'odometry stale (2.00 s old'),
    ({'window': WindowStats(1.0, ticks=4)}, Level.ERROR, 'control rate 4.0 Hz, target 10 Hz'),
    ({'window': WindowStats(1.0, ticks=7)}, Level.WARN, 'control rate 7.0 Hz, target 10 Hz'),
    ({'window': WindowStats(1.0, ticks=10, overruns=1)}, Level.WARN,
     '10% of ticks overran the period'),
    ({'window': WindowStats(1.0, ticks=10, overruns=6)}, Level.ERROR,
     '60% of ticks overran the period'),
    ({'window': WindowStats(1.0, ticks=10, refine_failures=5)}, Level.WARN,
     'refinement failed in 50% of ticks'),
    ({'window': WindowStats(1.0, ticks=10, fleet_rejects=3)}, Level.WARN,
     '3 fleet states refused in 1.0 s'),
    ({'window': WindowStats(1.0, ticks=10, bad_messages=2)}, Level.WARN, '2 bad messages'),
    ({'window': WindowStats(1.0, ticks=10, name_clashes=10)}, Level.WARN,
     "10 fleet states under this robot's own name from elsewhere in 1.0 s: another robot"),
    ({'faults': ('LiDAR has returned nothing since start-up: ...',)}, Level.ERROR,
     'LiDAR has returned nothing since start-up'),
    ({'faults': ('odometry jumped 3.2 m', 'LiDAR lost every return'),
      'window': WindowStats(1.0, ticks=10, bad_messages=2)}, Level.ERROR,
     'odometry jumped 3.2 m; LiDAR lost every return'),
    ({'pose_source': 'localization', 'localization_ok': False,
      'localization_reason': 'waiting for the first localization fix (or an initialpose)'},
     Level.WARN, 'waiting for the first localization fix'),
    ({'pose_source': 'localization', 'localization_ok': False,
      'localization_reason': 'localization stale: no fix for 6.0 s of motion'},
     Level.ERROR, 'localization stale'),
])
def test_health__levels_follow_freshness_rate_overruns_failures_and_rejects(changes, level,
                                                                            text):
    got, message = assess(_healthy(**changes), TH)
    assert got is level
    assert message.startswith(text), message


def test_health__the_message_names_only_the_worst_findings():
    summary = _healthy(scan_age_s=3.0, window=WindowStats(1.0, ticks=10, bad_messages=1))
    level, message = assess(summary, TH)
    assert level is Level.ERROR and 'scan stale' in message and 'bad messages' not in message


def test_health__a_rare_refinement_failure_or_a_short_window_stays_ok():
    assert assess(_healthy(window=WindowStats(1.0, ticks=10, refine_failures=2)), TH)[0] \
        is Level.OK
    # One late fleet state in a second is no warning (fleet_reject_warn_hz 1).
    assert assess(_healthy(window=WindowStats(1.0, ticks=10, fleet_rejects=1)), TH)[0] \
        is Level.OK
    # 0.1 s is one control period: too short to judge the rate by.
    assert assess(_healthy(window=WindowStats(0.1, ticks=0)), TH)[0] is Level.OK


def test_health__window_gives_increments_between_snapshots():
    window = HealthWindow(HealthCounters(stamp=1.0, ticks=10, overruns=1, fleet_rejects=2))
    stats = window.update(HealthCounters(stamp=2.0, ticks=20, overruns=3, fleet_rejects=2,
                                         refine_failures=4, bad_messages=1))
    assert stats == WindowStats(1.0, ticks=10, overruns=2, refine_failures=4, fleet_rejects=0,
                                bad_messages=1)
    assert stats.tick_rate_hz == pytest.approx(10.0)
    # The counting restarted (a node restart): the new totals are the increments.
    restarted = window.update(HealthCounters(stamp=2.5, ticks=5))
    assert restarted.ticks == 5 and restarted.duration_s == pytest.approx(0.5)


def test_health__window_spans_at_least_a_second_so_a_10_hz_loop_reads_10_hz():
    # Snapshots every 0.25 s of a loop ticking at exactly 10 Hz (2 or 3 ticks between two).
    window = HealthWindow(HealthCounters(stamp=0.0, ticks=0))
    rates = [window.update(HealthCounters(stamp=0.25 * k, ticks=int(2.5 * k + 0.5)))
             .tick_rate_hz for k in range(1, 20)]
    assert all(r == pytest.approx(10.0, abs=0.6) for r in rates[4:]), rates
    assert window.update(HealthCounters(stamp=5.25, ticks=53)).duration_s == pytest.approx(1.0)


def test_health__routine_fleet_filter_refusals_are_not_rejects():
    # The own echo, two states of one robot back to back and far robots: the filter at work.
    assert fleet_rejects({'own_name': 459, 'rate': 22, 'far': 3}) == 0  # seen over DDS
    assert fleet_rejects({'rate': 22, 'jump': 2, 'stale': 1, 'future': 1}) == 4
    # another robot under this one's name: a warning of its own (name_clashes), not a reject
    assert fleet_rejects({'name_clash': 10, 'stale': 1}) == 1


@pytest.mark.parametrize('field, value', [('control_rate_hz', 0.0), ('sensor_timeout_s', -1.0),
                                          ('rate_warn_fraction', 1.5),
                                          ('overrun_warn_fraction', 0.0),
                                          ('fleet_reject_warn_hz', 0.0)])
def test_health__thresholds_refuse_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        HealthThresholds(**{field: value})


def test_diagnostics__one_status_per_robot_named_for_rqt_with_hardware_id_and_values():
    summaries = [_healthy('tb3_0'), _healthy('tb3_1', scan_age_s=None, neighbours=())]
    msg = diagnostic_array(summaries, TH, Time(sec=12, nanosec=500))
    assert isinstance(msg, DiagnosticArray) and msg.header.stamp == Time(sec=12, nanosec=500)
    assert [s.name for s in msg.status] == ['gnn_rl_nav: tb3_0', 'gnn_rl_nav: tb3_1']
    assert [s.hardware_id for s in msg.status] == ['tb3_0', 'tb3_1']
    assert [level_of(s) for s in msg.status] == [Level.OK, Level.STALE]
    assert msg.status[0].level == DiagnosticStatus.OK
    assert msg.status[1].level == DiagnosticStatus.STALE
    values = values_of(msg.status[0])
    assert values['State'] == 'navigating'
    assert values['Scan age (s)'] == '0.050' and values['Odometry age (s)'] == '0.020'
    assert values['Control rate (Hz)'] == '10.0'
    assert values['Overruns'] == '0 (0 in the last 1.0 s)'
    assert values['Neighbours heard'] == '1' and values['Neighbours'] == 'tb3_1'
    assert values['Fleet-state rejects'] == '0 (0 in the last 1.0 s)'
    assert values['Pose source'] == 'odom' and 'Fix age (s)' not in values
    assert values_of(msg.status[1])['Scan age (s)'] == 'never'
    assert values_of(msg.status[1])['Neighbours'] == '-'


def test_diagnostics__levels_map_onto_the_message_constants():
    for changes, constant in (({}, DiagnosticStatus.OK),
                              ({'window': WindowStats(1.0, ticks=7)}, DiagnosticStatus.WARN),
                              ({'odom_age_s': 1.0}, DiagnosticStatus.ERROR),
                              ({'odom_age_s': None}, DiagnosticStatus.STALE)):
        assert diagnostic_status(_healthy(**changes), TH).level == constant


def test_diagnostics__localization_values_and_a_wire_round_trip():
    summary = _healthy(pose_source='localization', localization_ok=False, fix_age_s=7.25,
                       localization_reason='localization stale: 2.10 m dead-reckoned',
                       extra=(('Policy', 'gnn-rl-apf.pt'),))
    status = diagnostic_status(summary, TH)
    values = values_of(status)
    assert values['Localization'] == 'localization stale: 2.10 m dead-reckoned'
    assert values['Fix age (s)'] == '7.250' and values['Policy'] == 'gnn-rl-apf.pt'
    msg = diagnostic_array([summary], TH, Time(sec=1))
    back = deserialize_message(serialize_message(msg), DiagnosticArray)
    assert back.status[0].name == status_name('tb3_0') and level_of(back.status[0]) is Level.ERROR
    assert values_of(back.status[0]) == values
