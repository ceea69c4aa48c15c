"""The fleet benchmark runs end to end on a small fleet (its figures are for the report)."""

import pytest
from ros_helpers import isolated_domain

from gnn_rl_nav.apps import bench_fleet


@pytest.mark.slow
def test_bench_fleet__measures_each_navigators_tick_rate_and_overruns(
        monkeypatch, tmp_path, untrained_policy):
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path))
    with isolated_domain() as domain_id:
        monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
        result = bench_fleet.run(robots=2, seconds=4.0, warmup_s=0.5, policy=untrained_policy,
                                 world='room2', quiet=True)
    text = bench_fleet.report(result)
    print(text)
    assert sorted(result['per_robot']) == ['tb3_0', 'tb3_1']
    assert result['window_s'] > 2.5
    for stats in result['per_robot'].values():
        # The timer's period, whatever a stall of a shared CI machine did to the mean rate (a
        # 1.3 s stall in a 3 s window took it to 6.9 Hz once); the rate itself is the report's.
        assert 80.0 < stats['gap_ms_p50'] < 125.0, stats
        assert 0.0 < stats['rate_hz'] < 12.0, stats
        assert stats['overruns'] >= 0 and stats['tick_ms_p50'] > 0
    assert result['ticks_total'] > 20
    assert set(result['cpu_percent']) == {'fake_world', 'tb3_0', 'tb3_1'}
    assert 'KEEP' in text and 'tb3_1' in text
