"""Simulator observations for the parity tests of the exported policy and the numpy pipeline."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from gnn_rl_nav.core.navigator import Navigator
from gnn_rl_nav.core.observation import build_observation, ObservationSpec
from gnn_rl_nav.core.robot import RobotState
from gnn_rl_nav.sim.scenarios import make_scenario
from gnn_rl_nav.sim.world import BatchedWorld, LidarSpec


@dataclass
class WorldInputs:
    """World-frame inputs of the active robots at one step (what a node has), numpy float32."""

    scan: np.ndarray  # (R, F, beams) [m]
    pose: np.ndarray  # (R, 3)
    vel: np.ndarray  # (R, 2)
    goal: np.ndarray  # (R, 2)
    other_pos: np.ndarray  # (R, M, 2) every other robot of the world, world frame
    other_vel: np.ndarray  # (R, M, 2)
    other_mask: np.ndarray  # (R, M)

    def torch_observation(self, spec: ObservationSpec):
        t = [torch.from_numpy(x) for x in (self.scan, self.pose, self.vel, self.goal,
                                           self.other_pos, self.other_vel, self.other_mask)]
        return build_observation(*t, spec)


def rollout(navigator: Navigator, scenario: str, worlds: int, robots: int, steps: int,
            seed: int = 0):
    """
    Drive ``worlds`` x ``robots`` with the torch ``navigator`` and yield each step's inputs.

    Every other robot of the world is a neighbour candidate (more than K when robots > K + 1),
    so the neighbour selection is exercised too.
    """
    spec = navigator.policy.config.obs
    world = BatchedWorld(make_scenario(scenario, worlds, robots, seed),
                         lidar=LidarSpec(beams=spec.beams, range_min=spec.range_min,
                                         range_max=spec.range_max), seed=seed)
    b, n = world.batch, world.num_robots
    stack = world.scan()[:, :, None, :].repeat(1, 1, spec.frames, 1)
    for _ in range(steps):
        active = (world.status == RobotState.ACTIVE).reshape(-1)
        if not bool(active.any()):
            return
        pos, vel, mask = world.neighbours(n - 1, 1e3)
        rows = active.nonzero().squeeze(-1)
        inputs = WorldInputs(*(x.reshape(b * n, *x.shape[2:])[rows].contiguous().numpy()
                               for x in (stack, world.pose, world.vel, world.goal, pos, vel,
                                         mask)))
        yield inputs
        cmd = torch.zeros(b * n, 2)
        cmd[rows] = navigator.act(inputs.torch_observation(spec)).cmd
        world.step(cmd.reshape(b, n, 2))
        stack = torch.cat((stack[:, :, 1:], world.scan()[:, :, None]), dim=2)
