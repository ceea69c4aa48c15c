"""The latency benchmark runs end to end (its numbers are for the report, not asserted tight)."""

import pytest
from ros_helpers import PLUMBING_METHOD

from gnn_rl_nav.apps import bench_latency

pytestmark = pytest.mark.slow


def test_bench_latency__measures_scan_to_cmd_latency_with_ten_neighbours(untrained_policy):
    result = bench_latency.run(seconds=3.0, neighbours=10, policy=untrained_policy,
                               params={'method': PLUMBING_METHOD})
    print(result)
    assert result['answered'] >= 10 and result['unanswered'] <= 1
    assert result['neighbours_heard'] == 10
    # (p99 of ~15 scans is their worst: one stall of a loaded machine; 200 ms holds the p50)
    assert 0 < result['latency_p50_ms'] < 200.0
    assert result['latency_p50_ms'] <= result['latency_p99_ms'] < 1000.0
    # the middleware's reception time is real (not 0) and comes before this bench's callback
    assert result['latency_p50_ms'] <= result['callback_latency_p50_ms'] + 1.0
    assert result['ticks'] >= 25 and result['overruns'] >= 0
    assert result['states'] != ['idle']
