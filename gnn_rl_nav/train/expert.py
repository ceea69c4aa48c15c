"""
Scripted, decentralized expert in the policy's action space (the behaviour-cloning teacher).

The expert sees exactly what the policy sees (one :class:`ObservationBatch` row per robot) and
picks, among a fixed fan of candidate paths of ``n`` points, the one that makes the most
progress toward the goal while keeping clear of the scan points and of the neighbours' predicted
positions (their reported velocity extrapolated to the time the robot would reach each path
point). Ties between mirror-image choices are broken toward the right (a right-hand rule), which
keeps head-on encounters from deadlocking. When no candidate is clear the expert turns in place
toward the best one (a very short path).

With a :class:`GoalDistance` (``TrainSettings.expert_geodesic``) the expert is *privileged*: it
also knows the true static map and the robot's pose, and where the straight line to the goal
is blocked it measures progress as the drop of the shortest grid path around the walls
(:func:`gnn_rl_nav.sim.wavefront.goal_fields`) instead of the straight-line distance. Where
the goal is in sight both are the same, so the teacher changes only behind walls (doorways,
corridors, traps), where the straight-line teacher walks into local minima.

It is only a teacher: the shipped policies are networks trained from it (behaviour cloning,
then PPO); the expert itself is never used as a navigation method.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import torch

from gnn_rl_nav.core.geometry import point_segment_distance, polar_to_path
from gnn_rl_nav.core.observation import ObservationBatch, scan_points
from gnn_rl_nav.core.policy import PolicyConfig
from gnn_rl_nav.core.robot import BURGER


@dataclass(frozen=True)
class ExpertSettings:
    robot_radius: float = BURGER.radius  # [m] R_s
    static_hard: float = 0.17  # [m] a candidate closer than this to a scan point is refused
    static_soft: float = 0.40  # [m] clearance below this costs (linearly)
    robot_hard: float = 0.30  # [m] closest predicted approach to a neighbour's centre
    robot_soft: float = 0.70  # [m]
    w_static: float = 3.0  # cost per metre of static clearance deficit
    w_robot: float = 3.0  # cost per metre of neighbour clearance deficit
    w_turn: float = 0.05  # cost per radian of first-step turn
    right_bias: float = 0.02  # [m] bonus for turning right when a neighbour is ahead
    headings: int = 25  # first-step directions over (-pi, pi)
    near_points: int = 40  # only the nearest scan points are checked
    max_lin_vel: float = BURGER.max_lin_vel  # [m/s] to time the path for the neighbour prediction


class Expert:
    """Batched candidate-path expert; see the module docstring."""

    def __init__(self, config: PolicyConfig, settings: ExpertSettings = ExpertSettings()):
        self.config = config
        self.settings = settings
        n = config.path_points
        heads = torch.linspace(-0.95 * math.pi, 0.95 * math.pi, settings.headings)
        bends = torch.tensor([-0.3, 0.0, 0.3]) * config.phi_max / (math.pi / 3)
        h, b = torch.meshgrid(heads, bends, indexing='ij')
        phi = torch.cat((h.reshape(-1, 1), b.reshape(-1, 1).expand(-1, n - 1)), dim=1)
        self.phi = phi  # (C, n)
        self.unit_path = polar_to_path(torch.ones_like(phi), phi)  # (C, n, 2), unit steps

    @torch.no_grad()
    def __call__(self, obs: ObservationBatch, goal_distance=None) -> torch.Tensor:
        """
        Raw actions (B, 2n+1) of the expert (k_rep set to the middle of its range).

        :param goal_distance: optional privileged progress: a callable taking the candidates'
            end points (B, C, 2) [m, robot frame] and returning ``(blocked (B,), now (B,), end
            (B, C))`` [m]: rows whose straight line to the goal is blocked, and the shortest
            path to the goal from the robot and from each end (see :class:`GoalDistance`).
        """
        cfg, s = self.config, self.settings
        n = cfg.path_points
        b = obs.batch
        goal_dist = torch.linalg.vector_norm(obs.goal, dim=-1)  # (B,)
        step = (goal_dist / n).clamp(0.02, cfg.rho_max * 0.98)  # [m] so the path can end at it
        paths = self.unit_path[None] * step[:, None, None, None]  # (B, C, n, 2)
        pts, mask = scan_points(obs.scan, cfg.obs)
        near = torch.topk(obs.scan[:, -1], min(s.near_points, pts.shape[1]), dim=1,
                          largest=False).indices
        pts = pts.gather(1, near[..., None].expand(-1, -1, 2))
        mask = mask.gather(1, near)
        a = torch.cat((torch.zeros_like(paths[:, :, :1]), paths[:, :, :-1]), dim=2)
        d = point_segment_distance(pts[:, None], a, paths)  # (B, C, n, M)
        d = d.masked_fill(~mask[:, None, None, :], float('inf'))
        static = d.amin(dim=(2, 3)) if d.shape[-1] else torch.full(paths.shape[:2], 9.0)
        # Neighbours: predicted positions when the robot reaches each point.
        t = torch.arange(1, n + 1, dtype=paths.dtype) * step[:, None] / s.max_lin_vel  # (B, n)
        pred = obs.nbr[:, None, :, :2] + obs.nbr[:, None, :, 2:] * t[..., None, None]
        gap = torch.linalg.vector_norm(paths[:, :, :, None, :] - pred[:, None], dim=-1)
        now = torch.linalg.vector_norm(paths[:, :, :, None, :] - obs.nbr[:, None, None, :, :2],
                                       dim=-1)
        gap = torch.minimum(gap, now).masked_fill(~obs.nbr_mask[:, None, None, :], float('inf'))
        robot = gap.amin(dim=(2, 3)) if gap.shape[-1] else torch.full(paths.shape[:2], 9.0)
        end = paths[:, :, -1]
        progress = goal_dist[:, None] - torch.linalg.vector_norm(end - obs.goal[:, None], dim=-1)
        if goal_distance is not None:
            blocked_line, now, far = goal_distance(end)
            progress = torch.where(blocked_line[:, None], (now[:, None] - far).to(end.dtype),
                                   progress)
        cost = -progress
        cost = cost + s.w_static * (s.static_soft - static).clamp_min(0)
        cost = cost + s.w_robot * (s.robot_soft - robot).clamp_min(0)
        cost = cost + s.w_turn * self.phi[None, :, 0].abs()
        ahead = (obs.nbr_mask & (obs.nbr[..., 0] > 0) & (obs.nbr[..., :2].norm(dim=-1) < 2.0))
        right = (self.phi[:, 0] < 0).to(paths.dtype)
        cost = cost - s.right_bias * ahead.any(1, keepdim=True).to(paths.dtype) * right[None]
        refused = (static < s.static_hard) | (robot < s.robot_hard)
        best_any = torch.argmin(cost, dim=1)
        cost_ok = cost.masked_fill(refused, float('inf'))
        best = torch.argmin(cost_ok, dim=1)
        blocked = torch.isinf(cost_ok.gather(1, best[:, None])[:, 0])
        best = torch.where(blocked, best_any, best)
        rho = step[:, None].expand(-1, n).clone()
        rho[blocked] = 0.01 * cfg.rho_max  # turn in place toward the best direction
        phi = self.phi[best]
        return to_raw(rho, phi, torch.full((b,), 0.5), cfg)


def to_raw(rho: torch.Tensor, phi: torch.Tensor, k_frac: torch.Tensor,
           config: PolicyConfig) -> torch.Tensor:
    """Invert :meth:`GnnPolicy.decode`: (rho, phi, k_rep / k_rep_max) -> raw action (B, 2n+1)."""
    n = config.path_points
    phi_max = torch.full((n,), config.phi_max)
    phi_max[0] = math.pi
    r = (rho / config.rho_max).clamp(0.005, 0.995)
    p = (phi / phi_max).clamp(-0.995, 0.995)
    u = torch.stack((torch.logit(r), torch.atanh(p)), dim=-1).reshape(rho.shape[0], 2 * n)
    k = torch.logit(k_frac.clamp(0.005, 0.995))[:, None]
    return torch.cat((u, k), dim=1)


class GoalDistance:
    """
    Privileged progress of the teacher on one :class:`~gnn_rl_nav.sim.fleet.FleetEnv`.

    For every robot (row ``b * N + i``) it keeps the wavefront from its goal around the true
    static obstacles of its world (recomputed when the world's goals or map change, i.e. after
    a reset) and answers the :class:`Expert`'s ``goal_distance`` calls: candidate ends are
    placed in the world with the pose the robot believes it has (the frame of its observation).

    :param clearance: the grid paths keep this from every static surface [m] (R_s + 5 cm).
    :param cell: grid resolution [m] (0.15 m: a 14 m map with 20 robots in ~0.3 s a reset).
    """

    def __init__(self, env, clearance: float = BURGER.radius + 0.05, cell: float = 0.15):
        self.env = env
        self.clearance = clearance
        self.cell = cell
        self._fields: list = [None] * env.world.batch
        self._keys: list = [None] * env.world.batch

    def _refresh(self) -> None:
        from gnn_rl_nav.sim.wavefront import goal_fields

        w = self.env.world
        snapshot = None
        changed = False
        for b in range(w.batch):
            key = (w.goal[b].double().numpy().tobytes(), w.map_size[b].double().numpy().tobytes(),
                   w.box_mask[b].numpy().tobytes(), w.circle_mask[b].numpy().tobytes())
            if key != self._keys[b]:
                snapshot = snapshot or w.snapshot()
                self._fields[b] = goal_fields(snapshot, b, self.clearance, self.cell)
                self._keys[b] = key
                changed = True
        if changed:  # one padded stack of every world's grids (outside a map: blocked)
            ny = max(f.free.shape[0] for f in self._fields)
            nx = max(f.free.shape[1] for f in self._fields)
            self._dist = np.full((w.batch, w.num_robots, ny, nx), np.inf)
            self._free = np.zeros((w.batch, ny, nx), dtype=bool)
            for b, f in enumerate(self._fields):
                self._dist[b, :, :f.free.shape[0], :f.free.shape[1]] = f.dist
                self._free[b, :f.free.shape[0], :f.free.shape[1]] = f.free

    def _cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from gnn_rl_nav.sim.wavefront import cell_index

        return cell_index(xy, self.cell, self._free.shape[1:])

    def __call__(self, ends: torch.Tensor, rows: torch.Tensor | None = None):
        """
        See :meth:`Expert.__call__`: ``(blocked, now, end)`` for (R, C, 2) ends.

        :param rows: the env rows (``b * N + i``) the ends belong to (default: all B*N).
        """
        self._refresh()
        w = self.env.world
        n = w.num_robots
        rows = np.arange(w.batch * n) if rows is None else np.asarray(rows)
        pose = self.env.belief_pose().reshape(-1, 3).double().numpy()[rows]
        e = ends.double().numpy()
        c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
        world = np.stack((pose[:, None, 0] + c * e[..., 0] - s * e[..., 1],
                          pose[:, None, 1] + s * e[..., 0] + c * e[..., 1]), -1)  # (R, C, 2)
        goal = w.goal.reshape(-1, 2).double().numpy()[rows]
        wb, ri = rows // n, rows % n
        y, x = self._cells(pose[:, :2])
        here = self._dist[wb, ri, y, x]  # (R,) [m]
        # the straight line to the goal, sampled every half cell, through free cells only
        length = np.linalg.norm(goal - pose[:, :2], axis=-1)
        samples = max(2, int(length.max(initial=0.0) / (0.5 * self.cell)) + 2)
        t = np.linspace(0.0, 1.0, samples)[1:-1]
        line = pose[:, None, :2] + t[None, :, None] * (goal - pose[:, :2])[:, None]
        ly, lx = self._cells(line)
        in_sight = self._free[wb[:, None], ly, lx].all(-1)
        # in a cell within the clearance (no finite distance): keep the straight line
        blocked = ~in_sight & np.isfinite(here)
        ey, ex = self._cells(world)
        far = self._dist[wb[:, None], ri[:, None], ey, ex]  # (R, C)
        far = np.where(np.isfinite(far), far, here[:, None] + 1.0)  # into a wall: 1 m lost
        now = np.where(blocked, here, 0.0)
        far = np.where(blocked[:, None], far, 0.0)
        return torch.from_numpy(blocked), torch.from_numpy(now), torch.from_numpy(far)
