"""
The fleet environment shared by the trainer and the evaluation harness.

:class:`FleetEnv` wraps a :class:`~gnn_rl_nav.sim.world.BatchedWorld` of B worlds x N robots,
keeps each robot's 3-frame scan stack, builds the policy's observations for all B*N robots at
once (rows ordered world-major: row ``b * N + i`` is robot i of world b) and, when asked,
replaces finished worlds with fresh ones from its scenario generator (auto-reset). The reward of
Section 4.1 (Eq. 5-8) is :func:`reward`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch

from gnn_rl_nav.core.geometry import path_clearance
from gnn_rl_nav.core.navigator import Decision
from gnn_rl_nav.core.observation import (
    build_observation,
    ObservationBatch,
    ObservationSpec,
    scan_points,
)
from gnn_rl_nav.sim.world import ACTIVE, BatchedWorld, LidarSpec, RobotSpec, Scenario

ScenarioMaker = Callable[[int, int], Scenario]  # (worlds, seed) -> Scenario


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


class FleetEnv:
    """B worlds x N robots with frame stacks and auto-reset; see the module docstring."""

    def __init__(
        self,
        make: ScenarioMaker,
        worlds: int,
        spec: ObservationSpec | None = None,
        robot: RobotSpec | None = None,
        lidar: LidarSpec | None = None,
        seed: int = 0,
        auto_reset: bool = True,
    ) -> None:
        self.make = make
        self.spec = spec = spec or ObservationSpec()
        self.seed = seed
        self._episodes = 0
        lidar = lidar or LidarSpec(beams=spec.beams, range_min=spec.range_min,
                                   range_max=spec.range_max)
        self.world = BatchedWorld(self._new(worlds), robot=robot, lidar=lidar, seed=seed)
        self.auto_reset = auto_reset
        self.stack = self.world.scan()[:, :, None, :].repeat(1, 1, spec.frames, 1)

    def _new(self, worlds: int) -> Scenario:
        scenario = self.make(worlds, self.seed * 1_000_003 + self._episodes)
        self._episodes += worlds
        return scenario

    @property
    def rows(self) -> int:
        return self.world.batch * self.world.num_robots

    def observe(self) -> ObservationBatch:
        """Observations of every robot, (B*N) rows."""
        w, s = self.world, self.spec
        b, n = w.batch, w.num_robots
        pos, vel, mask = w.neighbours(s.max_neighbours, s.comm_radius)
        return build_observation(
            self.stack.reshape(b * n, s.frames, s.beams),
            w.pose.reshape(b * n, 3),
            w.vel.reshape(b * n, 2),
            w.goal.reshape(b * n, 2),
            pos.reshape(b * n, -1, 2),
            vel.reshape(b * n, -1, 2),
            mask.reshape(b * n, -1),
            s,
        )

    def observe_active(self) -> tuple[ObservationBatch, torch.Tensor, int]:
        """Observations of the ACTIVE robots only, their row indices and the total row count."""
        active = (self.world.status == ACTIVE).reshape(-1)
        idx = active.nonzero().squeeze(-1)
        obs = self.observe().index(idx) if idx.numel() else None
        return obs, idx, active.numel()

    def step(self, cmd: torch.Tensor) -> dict[str, torch.Tensor]:
        """
        Apply (B*N, 2) commands; returns flat (B*N,) masks and ``world_done`` (B,).

        With auto-reset, worlds that finished are replaced after the masks are computed, so the
        next :meth:`observe` shows the new episodes.
        """
        w = self.world
        b, n = w.batch, w.num_robots
        info = w.step(cmd.reshape(b, n, 2))
        flat = {k: v.reshape(b * n) for k, v in info.items()}
        flat['done'] = flat['was_active'] & (w.status != ACTIVE).reshape(b * n)
        world_done = w.done()
        flat['world_done'] = world_done
        reset = world_done.nonzero().squeeze(-1) if self.auto_reset else world_done[:0]
        if reset.numel():
            w.reset_worlds(reset, self._new(reset.numel()))
        scan = w.scan()  # one ray cast per step, after any reset
        self.stack = torch.cat((self.stack[:, :, 1:], scan[:, :, None]), dim=2)
        if reset.numel():  # a new episode starts with its first scan in every frame
            self.stack[reset] = scan[reset][:, :, None, :].expand(-1, -1, self.spec.frames, -1)
        return flat
