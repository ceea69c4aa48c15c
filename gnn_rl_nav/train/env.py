"""
The training reward of Section 4.1 (Eq. 5-8): :func:`reward` and :class:`RewardSettings`.

The fleet environment itself (:class:`~gnn_rl_nav.sim.fleet.FleetEnv`) lives in the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from gnn_rl_nav.core.geometry import path_clearance
from gnn_rl_nav.core.navigator import Decision
from gnn_rl_nav.core.observation import ObservationBatch, ObservationSpec, scan_points


@dataclass(frozen=True)
class RewardSettings:
    """Reward of Section 4.1, r = r_c + r_g + r_s (Eq. 5), plus the named extra terms."""

    collision: float = -30.0  # r_c (Eq. 6) when the robot collides
    path_collision: float = -30.0  # r_c when the followed path passes within R_s of a scan point
    goal_weight: float = 1.0  # scale of r_g = sum_i (d_goal - d_i) / i (Eq. 7)
    smooth_weight: float = 5e-4  # w_s of r_s = -w_s sum_i phi_i^2 (Eq. 8)
    arrival_bonus: float = 10.0  # extra term (not in the paper): on reaching the goal
    step_penalty: float = 0.0  # extra term (not in the paper): per step while active

    def __post_init__(self) -> None:
        if self.collision > 0 or self.path_collision > 0:
            raise ValueError('collision penalties must be <= 0')
        if self.smooth_weight < 0 or self.goal_weight < 0:
            raise ValueError('goal_weight and smooth_weight must be >= 0')


def reward(obs: ObservationBatch, decision: Decision, phi: torch.Tensor, info: dict,
           settings: RewardSettings, spec: ObservationSpec, robot_radius: float) -> torch.Tensor:
    """
    Per-robot reward (R,) of one step (Eq. 5-8); zero for robots that were not active.

    :param obs: the observations the decision was made from.
    :param decision: the pipeline's decision (``path`` is the path that was followed).
    :param phi: (R, n) the policy's angular coordinates [rad] (Eq. 8).
    :param info: flat (R,) masks ``was_active``, ``newly_collided``, ``newly_reached``.
    """
    goal = obs.goal[:, None, :]
    d_goal = torch.linalg.vector_norm(obs.goal, dim=-1)  # (R,)
    d_i = torch.linalg.vector_norm(decision.path - goal, dim=-1)  # (R, n)
    idx = torch.arange(1, d_i.shape[1] + 1, dtype=d_i.dtype)
    r_g = settings.goal_weight * ((d_goal[:, None] - d_i) / idx).sum(-1)  # Eq. 7
    r_s = -settings.smooth_weight * phi.square().sum(-1)  # Eq. 8
    pts, mask = scan_points(obs.scan, spec)
    d_path = path_clearance(decision.path, pts, mask)
    r_c = torch.where(info['newly_collided'], torch.full_like(r_g, settings.collision),
                      torch.zeros_like(r_g))  # Eq. 6
    r_c = torch.where(d_path < robot_radius, r_c + settings.path_collision, r_c)
    r = r_c + r_g + r_s + settings.step_penalty
    r = r + settings.arrival_bonus * info['newly_reached'].to(r.dtype)
    return torch.where(info['was_active'], r, torch.zeros_like(r))
