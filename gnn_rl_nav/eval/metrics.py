"""
Evaluation metrics of Section 5.1, from the final state of a batch of episodes.

Each world of an evaluation batch is one episode. A robot *succeeds* when it reached its goal
without colliding (the world's ``REACHED`` status is final, so a robot that reached cannot
collide afterwards); it *collided* (``COLLIDED``) or *timed out* (``TIMEOUT``, or still
``ACTIVE`` if the caller stopped early). The paper ends a test at the first collision; our
worlds keep the other robots going (the collided robot stays as an obstacle), so the per-robot
rates below count every robot, and :data:`episode_success_rate` is the share of episodes in
which every robot succeeded (the paper's "success of the robot team").

Trajectory length, time steps and extra distance are averaged over the successful robots only
(the paper: "the average length of the trajectory of the robot in the team that successfully
moves to the target").
"""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np
import torch

from gnn_rl_nav.sim.world import ACTIVE, COLLIDED, REACHED, TIMEOUT

METRIC_KEYS = (
    'success_rate',
    'collision_rate',
    'timeout_rate',
    'episode_success_rate',
    'avg_trajectory_length_m',
    'avg_time_steps',
    'extra_distance_ratio',
    'decision_ms_mean',
    'decision_ms_p50',
    'decision_ms_p99',
)


def _mean(values: torch.Tensor) -> float:
    """Mean of a 1-d tensor as a float, NaN when it is empty."""
    return float(values.double().mean()) if values.numel() else math.nan


def decision_stats(decision_ms: Iterable[float]) -> dict[str, float]:
    """
    Mean, median and 99th percentile of per-robot decision times.

    :param decision_ms: samples [ms]; empty gives NaN everywhere.
    :return: ``decision_ms_mean``, ``decision_ms_p50``, ``decision_ms_p99`` [ms].
    """
    samples = np.asarray(list(decision_ms), dtype=np.float64)
    if samples.size == 0:
        return {'decision_ms_mean': math.nan, 'decision_ms_p50': math.nan,
                'decision_ms_p99': math.nan}
    return {
        'decision_ms_mean': float(samples.mean()),
        'decision_ms_p50': float(np.percentile(samples, 50)),
        'decision_ms_p99': float(np.percentile(samples, 99)),
    }


def compute_metrics(
    status: torch.Tensor,
    path_length: torch.Tensor,
    steps_to_finish: torch.Tensor,
    start: torch.Tensor,
    goal: torch.Tensor,
    decision_ms: Iterable[float] = (),
) -> dict[str, float]:
    """
    Compute the Section 5.1 metrics of B episodes of N robots.

    :param status: (B, N) final status codes (ACTIVE, REACHED, COLLIDED, TIMEOUT).
    :param path_length: (B, N) distance travelled [m].
    :param steps_to_finish: (B, N) step at which the robot reached or collided (-1 otherwise).
    :param start: (B, N, 2) start positions [m] (recorded at reset).
    :param goal: (B, N, 2) goal positions [m].
    :param decision_ms: per-robot decision time samples [ms].
    :return: the :data:`METRIC_KEYS` plus ``robots_total``, ``robots_reached``,
        ``robots_collided``, ``robots_timeout`` and ``episodes``. Rates are fractions in
        [0, 1]; averages over no successful robot are NaN.
    :raises ValueError: on inconsistent shapes.
    """
    if status.dim() != 2:
        raise ValueError(f'status must be (B, N), got {tuple(status.shape)}')
    b, n = status.shape
    for name, t, shape in (('path_length', path_length, (b, n)),
                           ('steps_to_finish', steps_to_finish, (b, n)),
                           ('start', start[..., :2], (b, n, 2)), ('goal', goal, (b, n, 2))):
        if tuple(t.shape) != shape:
            raise ValueError(f'{name} must be {shape}, got {tuple(t.shape)}')
    reached = status == REACHED
    collided = status == COLLIDED
    timeout = (status == TIMEOUT) | (status == ACTIVE)
    total = b * n
    straight = torch.linalg.vector_norm(goal.double() - start[..., :2].double(), dim=-1)
    length = path_length.double()
    ok = reached & (straight > 1e-9)
    out = {
        'success_rate': float(reached.sum()) / total,
        'collision_rate': float(collided.sum()) / total,
        'timeout_rate': float(timeout.sum()) / total,
        'episode_success_rate': float(reached.all(dim=1).sum()) / b,
        'avg_trajectory_length_m': _mean(length[reached]),
        'avg_time_steps': _mean(steps_to_finish[reached]),
        'extra_distance_ratio': _mean(length[ok] / straight[ok] - 1.0),
        'avg_straight_distance_m': _mean(straight.reshape(-1)),
        **decision_stats(decision_ms),
        'episodes': b,
        'robots_total': total,
        'robots_reached': int(reached.sum()),
        'robots_collided': int(collided.sum()),
        'robots_timeout': int(timeout.sum()),
    }
    return out


def world_metrics(world, start: torch.Tensor, decision_ms: Iterable[float] = ()) -> dict:
    """
    Compute :func:`compute_metrics` on a :class:`~gnn_rl_nav.sim.world.BatchedWorld`.

    :param world: the world after its episodes ended.
    :param start: (B, N, 2) or (B, N, 3) start poses recorded at reset [m].
    :param decision_ms: per-robot decision time samples [ms].
    """
    return compute_metrics(world.status, world.path_length, world.steps_to_finish,
                           start[..., :2], world.goal, decision_ms)
