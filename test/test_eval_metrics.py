"""Section 5.1 metrics computed from a hand-made final state of an evaluation batch."""

import math

import pytest
import torch

from gnn_rl_nav.eval.metrics import compute_metrics, decision_stats, METRIC_KEYS
from gnn_rl_nav.sim.world import ACTIVE, COLLIDED, REACHED, TIMEOUT


def hand_state():
    """Two episodes of three robots: episode 0 all reached, episode 1 mixed."""
    status = torch.tensor([[REACHED, REACHED, REACHED], [REACHED, COLLIDED, TIMEOUT]])
    start = torch.tensor([[[0.0, 0.0], [0.0, 1.0], [0.0, 2.0]],
                          [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]])
    goal = torch.tensor([[[3.0, 4.0], [6.0, 1.0], [0.0, 4.0]],
                         [[0.0, 10.0], [1.0, 5.0], [2.0, 3.0]]])
    # Straight lines: 5, 6, 2 | 10, 4, 1 [m].
    path_length = torch.tensor([[5.5, 6.0, 3.0], [12.0, 2.0, 7.0]])
    steps = torch.tensor([[100, 120, 40], [300, 50, -1]])
    return status, path_length, steps, start, goal


def test_metrics__rates_per_robot_and_per_episode():
    m = compute_metrics(*hand_state())
    assert m['success_rate'] == pytest.approx(4 / 6)
    assert m['collision_rate'] == pytest.approx(1 / 6)
    assert m['timeout_rate'] == pytest.approx(1 / 6)
    assert m['episode_success_rate'] == pytest.approx(1 / 2)
    assert (m['robots_reached'], m['robots_collided'], m['robots_timeout']) == (4, 1, 1)
    assert m['episodes'] == 2 and m['robots_total'] == 6


def test_metrics__lengths_steps_and_extra_distance_average_successful_robots_only():
    m = compute_metrics(*hand_state())
    assert m['avg_trajectory_length_m'] == pytest.approx((5.5 + 6.0 + 3.0 + 12.0) / 4)
    assert m['avg_time_steps'] == pytest.approx((100 + 120 + 40 + 300) / 4)
    extra = (5.5 / 5 - 1) + (6 / 6 - 1) + (3 / 2 - 1) + (12 / 10 - 1)
    assert m['extra_distance_ratio'] == pytest.approx(extra / 4)


def test_metrics__still_active_robots_count_as_timeouts_and_no_success_gives_nan():
    status = torch.tensor([[ACTIVE, COLLIDED]])
    m = compute_metrics(status, torch.ones(1, 2), torch.tensor([[-1, 7]]),
                        torch.zeros(1, 2, 2), torch.ones(1, 2, 2))
    assert m['timeout_rate'] == 0.5 and m['collision_rate'] == 0.5
    assert m['success_rate'] == 0.0 and m['episode_success_rate'] == 0.0
    assert math.isnan(m['avg_trajectory_length_m']) and math.isnan(m['avg_time_steps'])
    assert math.isnan(m['extra_distance_ratio'])


def test_metrics__decision_percentiles_and_every_key_present():
    m = compute_metrics(*hand_state(), decision_ms=[float(v) for v in range(1, 101)])
    assert set(METRIC_KEYS) <= set(m)
    assert m['decision_ms_p50'] == pytest.approx(50.5)
    assert m['decision_ms_p99'] == pytest.approx(99.01)
    assert m['decision_ms_mean'] == pytest.approx(50.5)
    assert all(math.isnan(v) for v in decision_stats([]).values())


def test_metrics__refuse_mismatched_shapes():
    status, path_length, steps, start, goal = hand_state()
    with pytest.raises(ValueError, match='path_length'):
        compute_metrics(status, path_length[:, :2], steps, start, goal)
