"""The simulator benchmark runs and reports what it promises."""

from gnn_rl_nav.apps.bench_sim import run


def test_bench__reports_throughput_per_batch_and_the_lidar_speedup():
    rows = run(batch_sizes=(2, 4), robots=3, steps=2, reference_batch=1)
    assert [r['batch'] for r in rows[:2]] == [2, 4]
    for row in rows[:2]:
        assert row['robot_steps_per_s'] > 0 and row['robot_steps_per_cpu_s'] > 0
        assert row['beams'] == 180
    assert rows[2]['lidar_speedup'] > 1.0
