"""
The navigation pipeline: observation -> path -> safe path -> (v, w), for the paper's variants.

* ``gnn-rl``: the policy's path, followed as is;
* ``gnn-rl-apf``: the path pushed by the APF (Eq. 9-10) with the policy's ``k_rep``;
* ``gnn-rl-apf-lagrangian``: then refined (Eq. 11-15) until every segment keeps ``d_safe``
  from every scan point and neighbour; when the refinement fails the robot does not drive the
  unsafe path: it stops and turns in place toward the path (a disc robot turning in place
  sweeps no new area, so that is always collision-free).

Batched over robots: the simulator calls it for every robot of every world at once, the ROS
node for its one robot (B = 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import time

import torch

from gnn_rl_nav.core.apf import apply_apf, obstacle_velocities
from gnn_rl_nav.core.follower import follow
from gnn_rl_nav.core.observation import ObservationBatch, scan_points
from gnn_rl_nav.core.policy import GnnPolicy
from gnn_rl_nav.core.settings import (  # noqa: F401 - also imported from here by callers
    AT_GOAL,
    default_policy_file,
    DEFAULT_REFINE_SOLVER,
    FollowerSettings,
    INVALID_INPUT,
    K_REP_MODES,
    METHODS,
    NavigatorSettings,
    NO_GOAL,
    OK,
    REFINE_FAILED_STOP,
    REFINE_SOLVERS,
    STATUS_NAMES,
)


@dataclass
class Decision:
    cmd: torch.Tensor  # (B, 2) (v [m/s], w [rad/s])
    path: torch.Tensor  # (B, n, 2) the path followed (after APF / refinement), robot frame [m]
    path_rl: torch.Tensor  # (B, n, 2) the policy's path [m]
    k_rep: torch.Tensor  # (B,) coefficient used [m^3]
    status: torch.Tensor  # (B,) status codes
    raw_action: torch.Tensor  # (B, 2n+1) the policy's raw action
    compute_ms: float  # wall-clock time of the whole batch [ms]


class Navigator:
    """One pipeline, batched over robots."""

    def __init__(self, policy: GnnPolicy, settings: NavigatorSettings = NavigatorSettings()):
        self.policy = policy.eval()
        self.settings = settings
        self._refiner = None  # built on first use (see refiner())

    @classmethod
    def from_file(cls, policy_file: str | Path | None = None,
                  settings: NavigatorSettings = NavigatorSettings()) -> 'Navigator':
        """Load a policy file (default: the shipped one for the method) and build the pipeline."""
        from gnn_rl_nav.resources import policy_path

        path = policy_file or policy_path(default_policy_file(settings.method))
        return cls(GnnPolicy.load(path), settings)

    def update(self, settings: NavigatorSettings) -> None:
        """Swap settings atomically (already validated by construction)."""
        self.settings = settings

    def refiner(self):
        """
        Return the refinement backend of ``settings.refine_solver``, owned by this navigator.

        Built on first use (CasADi loads only for ``ipopt``) and again only when the solver
        changes; ``d_safe`` is an argument of every solve, so a live change builds nothing.
        """
        from gnn_rl_nav.core.refine import make_refiner

        if self._refiner is None or self._refiner.name != self.settings.refine_solver:
            self._refiner = make_refiner(self.settings.refine_solver)
        return self._refiner

    def refine(self, path: torch.Tensor, points: torch.Tensor, mask: torch.Tensor,
               margin: torch.Tensor, warm_start: torch.Tensor | None = None):
        """Refinement (Eq. 11-15) with the current ``d_safe`` and solver; never raises."""
        return self.refiner().refine_batch(path, points, mask, margin, self.settings.d_safe,
                                           warm_start)

    def obstacles(self, obs: ObservationBatch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Scan points plus neighbour discs: points (B, M, 2), mask (B, M), margin (B, M) [m]."""
        pts, mask = scan_points(obs.scan, self.policy.config.obs)
        margin = torch.zeros(mask.shape, dtype=pts.dtype)
        nbr_margin = torch.full(obs.nbr_mask.shape, self.settings.robot_radius, dtype=pts.dtype)
        return (torch.cat((pts, obs.nbr[..., :2]), 1), torch.cat((mask, obs.nbr_mask), 1),
                torch.cat((margin, nbr_margin), 1))

    def apf(self, path_rl: torch.Tensor, k_rep: torch.Tensor, obs: ObservationBatch,
            points: torch.Tensor, mask: torch.Tensor, margin: torch.Tensor) -> torch.Tensor:
        """Move the policy's path by the APF (Eq. 9-10 and the added terms of core/apf.py)."""
        s = self.settings
        velocities = None  # no neighbour: nothing moves (the same path, less work)
        if s.apf_predict_s and bool(obs.nbr_mask.any()):
            velocities = obstacle_velocities(points, mask, obs.nbr, obs.nbr_mask, s.robot_radius)
        return apply_apf(path_rl, points, mask, k_rep, s.r_safe, margin, s.apf_max_shift,
                         s.apf_tangential, obs.goal, s.apf_goal_radius, velocities,
                         s.follower.max_lin_vel, s.apf_predict_s)

    def k_rep(self, k_policy: torch.Tensor) -> torch.Tensor:
        s = self.settings
        if s.k_rep_mode == 'fixed':
            return torch.full_like(k_policy, s.k_rep)
        if s.k_rep_mode == 'scale':
            return k_policy * s.k_rep
        return k_policy

    @torch.no_grad()
    def act(self, obs: ObservationBatch, raw_action: torch.Tensor | None = None,
            warm_start: torch.Tensor | None = None) -> Decision:
        """
        Decide the command of every robot of the batch.

        :param obs: the observations; rows with non-finite inputs get a zero command and
            ``INVALID_INPUT``.
        :param raw_action: optional raw action to use instead of the deterministic policy
            output (the trainer passes its sampled action).
        :param warm_start: optional (B, n, 2) robot-frame path handed to the refinement as a
            warm start (``x0`` of :func:`~gnn_rl_nav.core.refine.refine`) [m]; ignored by the
            variants without refinement and where it is malformed. The node passes none (see
            :class:`~gnn_rl_nav.core.refine.ipopt.IpoptRefiner`).
        """
        t0 = time.perf_counter()
        s = self.settings
        b = obs.batch
        status = torch.full((b,), OK, dtype=torch.int64)
        finite = obs.finite_rows()
        if not bool(finite.all()):
            obs = _zero_rows(obs, ~finite)
            status[~finite] = INVALID_INPUT
        if raw_action is None:
            raw_action, _ = self.policy.act(obs, deterministic=True)
        decoded = self.policy.decode(raw_action)
        path_rl = decoded['path']
        k_rep = self.k_rep(decoded['k_rep'])
        path = path_rl
        if s.method != 'gnn-rl':
            points, mask, margin = self.obstacles(obs)
            path = self.apf(path_rl, k_rep, obs, points, mask, margin)
            if s.method == 'gnn-rl-apf-lagrangian':
                if warm_start is not None and (warm_start.shape != path.shape
                                               or not bool(torch.isfinite(warm_start).all())):
                    warm_start = None
                result = self.refine(path, points, mask, margin, warm_start)
                path = result.path
                failed = ~result.feasible
                status[failed & (status == OK)] = REFINE_FAILED_STOP
        chords = None
        if s.follower_obstacles:  # its longer lookahead and creep guard keep d_safe too
            chords = (points.to(path.dtype), mask, (margin + s.d_safe).to(path.dtype))
        # a failed refinement: turn in place only (collision-free for a disc robot), or leave
        # d_safe by the follower's escape
        cmd = follow(path, s.follower, chords, stopped=status == REFINE_FAILED_STOP)
        reached = torch.linalg.vector_norm(obs.goal, dim=-1) < s.goal_tolerance
        status[reached & (status == OK)] = AT_GOAL
        cmd[(status == AT_GOAL) | (status == INVALID_INPUT)] = 0.0
        return Decision(cmd=cmd, path=path, path_rl=path_rl, k_rep=k_rep, status=status,
                        raw_action=raw_action,
                        compute_ms=(time.perf_counter() - t0) * 1e3)


def _zero_rows(obs: ObservationBatch, rows: torch.Tensor) -> ObservationBatch:
    """Copy of ``obs`` with the given rows replaced by harmless finite values."""
    scan = obs.scan.clone()
    scan[rows] = 0.0
    goal, vel, nbr, mask = obs.goal.clone(), obs.vel.clone(), obs.nbr.clone(), obs.nbr_mask.clone()
    goal[rows] = 0.0
    vel[rows] = 0.0
    nbr[rows] = 0.0
    mask[rows] = False
    return ObservationBatch(scan, goal, vel, nbr, mask)
