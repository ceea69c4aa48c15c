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

from dataclasses import dataclass, field, replace
from pathlib import Path
import time

import torch

from gnn_rl_nav.core.apf import apply_apf
from gnn_rl_nav.core.follower import follow, FollowerSettings
from gnn_rl_nav.core.observation import ObservationBatch, scan_points
from gnn_rl_nav.core.policy import GnnPolicy
from gnn_rl_nav.core.robot import BURGER, DECISION_TEXT, DecisionStatus, GOAL_TOLERANCE

METHODS = ('gnn-rl', 'gnn-rl-apf', 'gnn-rl-apf-lagrangian')
K_REP_MODES = ('policy', 'scale', 'fixed')
REFINE_SOLVERS = ('ipopt', 'dual')
DEFAULT_REFINE_SOLVER = 'ipopt'  # the one default of the node, the evaluation and the benches

# Status codes of a decision (gnn_rl_nav.core.robot.DecisionStatus), by the names users import.
OK, REFINE_FAILED_STOP, NO_GOAL, AT_GOAL, INVALID_INPUT = (
    DecisionStatus.OK, DecisionStatus.REFINE_FAILED_STOP, DecisionStatus.NO_GOAL,
    DecisionStatus.AT_GOAL, DecisionStatus.INVALID_INPUT)
STATUS_NAMES = DECISION_TEXT


def default_policy_file(method: str) -> str:
    """Shipped policy for a method: ``gnn-rl`` has its own, the APF variants share one."""
    return 'gnn-rl.pt' if method == 'gnn-rl' else 'gnn-rl-apf.pt'


@dataclass(frozen=True)
class NavigatorSettings:
    """Pipeline settings; every field is also a ROS parameter of the navigator node."""

    method: str = 'gnn-rl-apf-lagrangian'  # one of METHODS
    k_rep_mode: str = 'policy'  # policy: the policy's k_rep; scale: times k_rep; fixed: k_rep
    k_rep: float = 1.0  # scale factor [-] (scale) or the coefficient [m^3] (fixed)
    r_safe: float = 0.5  # [m] APF safety radius R_safe (Eq. 9)
    d_safe: float = 0.2  # [m] clearance every path segment keeps after refinement (Eq. 12)
    refine_solver: str = DEFAULT_REFINE_SOLVER  # one of REFINE_SOLVERS
    robot_radius: float = BURGER.radius  # [m] R_s; neighbours are discs of this radius
    goal_tolerance: float = GOAL_TOLERANCE  # [m] arrival radius
    apf_max_shift: float = 0.3  # [m] cap on the APF displacement of one path point
    follower: FollowerSettings = field(default_factory=FollowerSettings)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f'method must be one of {METHODS}, got {self.method!r}')
        if self.k_rep_mode not in K_REP_MODES:
            raise ValueError(f'k_rep_mode must be one of {K_REP_MODES}, got {self.k_rep_mode!r}')
        if self.refine_solver not in REFINE_SOLVERS:
            raise ValueError(
                f'refine_solver must be one of {REFINE_SOLVERS}, got {self.refine_solver!r}')
        checks = (('k_rep', self.k_rep >= 0, '>= 0'), ('r_safe', self.r_safe > 0, '> 0 [m]'),
                  ('d_safe', self.d_safe > 0, '> 0 [m]'),
                  ('robot_radius', self.robot_radius > 0, '> 0 [m]'),
                  ('goal_tolerance', self.goal_tolerance > 0, '> 0 [m]'),
                  ('apf_max_shift', self.apf_max_shift > 0, '> 0 [m]'))
        for name, ok, need in checks:
            if not ok:
                raise ValueError(f'{name} must be {need}, got {getattr(self, name)}')

    def with_changes(self, **changes) -> 'NavigatorSettings':
        """Return a validated copy with some fields changed (ValueError leaves self as is)."""
        return replace(self, **changes)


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
        self._refine_settings = None  # built on first use: casadi loads only when refining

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

    def refine(self, path: torch.Tensor, points: torch.Tensor, mask: torch.Tensor,
               margin: torch.Tensor, warm_start: torch.Tensor | None = None):
        """Refinement (Eq. 11-15) with the current ``d_safe`` and solver; never raises."""
        from gnn_rl_nav.core.refine import refine, RefineSettings  # casadi only when needed

        s = self.settings
        if self._refine_settings is None or self._refine_settings.d_safe != s.d_safe:
            self._refine_settings = RefineSettings(d_safe=s.d_safe)
        return refine(path, points, mask, margin, self._refine_settings, backend=s.refine_solver,
                      x0=warm_start)

    def obstacles(self, obs: ObservationBatch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Scan points plus neighbour discs: points (B, M, 2), mask (B, M), margin (B, M) [m]."""
        pts, mask = scan_points(obs.scan, self.policy.config.obs)
        margin = torch.zeros(mask.shape, dtype=pts.dtype)
        nbr_margin = torch.full(obs.nbr_mask.shape, self.settings.robot_radius, dtype=pts.dtype)
        return (torch.cat((pts, obs.nbr[..., :2]), 1), torch.cat((mask, obs.nbr_mask), 1),
                torch.cat((margin, nbr_margin), 1))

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
            :class:`~gnn_rl_nav.core.refine.IpoptRefiner`).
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
            path = apply_apf(path_rl, points, mask, k_rep, s.r_safe, margin, s.apf_max_shift)
            if s.method == 'gnn-rl-apf-lagrangian':
                if warm_start is not None and (warm_start.shape != path.shape
                                               or not bool(torch.isfinite(warm_start).all())):
                    warm_start = None
                result = self.refine(path, points, mask, margin, warm_start)
                path = result.path
                failed = ~result.feasible
                status[failed & (status == OK)] = REFINE_FAILED_STOP
        cmd = follow(path, s.follower)
        stop = status == REFINE_FAILED_STOP
        cmd[stop, 0] = 0.0  # turn in place only: always collision-free for a disc robot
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
