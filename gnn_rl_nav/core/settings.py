"""
What a navigator is configured with, and what a policy file promises: pure Python, no torch.

* :class:`FollowerSettings` and :class:`NavigatorSettings` (every field is a ROS parameter of
  the navigator node), the method, ``k_rep`` mode and refinement backend names, the shipped
  policy of each method, and the decision status codes by the names the callers import;
* :class:`PolicyConfig` (the constructor arguments of
  :class:`~gnn_rl_nav.core.policy.GnnPolicy`, saved in every policy file, ``.pt`` and
  ``.onnx``) and :class:`PolicyFileError`.

The torch pipeline (:mod:`gnn_rl_nav.core.navigator`, :mod:`gnn_rl_nav.core.policy`) and the
torch-free one of the robot (:mod:`gnn_rl_nav.core.runtime`) share these definitions; the old
import paths (``core.navigator``, ``core.follower``, ``core.policy``) still name them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
import math

from gnn_rl_nav.core.observation import ObservationSpec
from gnn_rl_nav.core.robot import BURGER, DECISION_TEXT, DecisionStatus, GOAL_TOLERANCE


@dataclass(frozen=True)
class FollowerSettings:
    max_lin_vel: float = BURGER.max_lin_vel  # [m/s]
    max_ang_vel: float = BURGER.max_ang_vel  # [rad/s]
    lookahead: float = 0.3  # [m] arc length of the pursued point; shorter paths slow the robot
    k_heading: float = 3.0  # [1/s] heading gain
    # [m] pursue up to this far along the path where the straight chord to that point keeps
    # the path's clearance (d_safe) from every obstacle point (not in the paper); = lookahead: off
    max_lookahead: float = 0.8
    lookahead_steps: int = 3  # candidates between lookahead and max_lookahead (farthest first)
    # [s] a robot already inside its required clearance (d_safe) of an obstacle point takes no
    # forward speed whose arc over this long would bring it nearer than it is (it turns away
    # from its nearest points and drives out: core/follower.py's creep_guard and escape; not in
    # the paper); 0 = off
    guard_horizon: float = 0.2

    def __post_init__(self) -> None:
        for name in ('max_lin_vel', 'max_ang_vel', 'lookahead', 'k_heading', 'max_lookahead'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise ValueError(f'follower {name} must be > 0, got {value}')
        if self.max_lookahead < self.lookahead:
            raise ValueError(f'follower max_lookahead ({self.max_lookahead} m) must be >= '
                             f'lookahead ({self.lookahead} m)')
        if not (isinstance(self.guard_horizon, (int, float)) and 0 <= self.guard_horizon <= 2):
            raise ValueError(f'follower guard_horizon must be in [0, 2] [s], got '
                             f'{self.guard_horizon}')
        if not (isinstance(self.lookahead_steps, int) and self.lookahead_steps >= 1):
            raise ValueError(f'follower lookahead_steps must be an int >= 1, got '
                             f'{self.lookahead_steps}')

    def lookaheads(self) -> list[float]:
        """Return the longer pursuit distances tried, farthest first [m] (empty: off)."""
        if self.max_lookahead <= self.lookahead:
            return []
        k = self.lookahead_steps
        step = (self.max_lookahead - self.lookahead) / k
        return [self.max_lookahead - i * step for i in range(k)]

    @classmethod
    def burger(cls) -> 'FollowerSettings':
        return cls()

    @classmethod
    def waffle(cls) -> 'FollowerSettings':
        return cls(max_lin_vel=0.26, max_ang_vel=1.82)


METHODS = ('gnn-rl', 'gnn-rl-apf', 'gnn-rl-apf-lagrangian')
K_REP_MODES = ('policy', 'scale', 'fixed')
REFINE_SOLVERS = ('ipopt', 'dual', 'sqp')  # gnn_rl_nav.core.refine.BACKENDS
# The one default of the node, the evaluation and the benches: the numpy + DAQP SQP (no torch,
# no CasADi). On a tuning seed (777, 6 episodes, tb3) it matched or beat Ipopt: circle 16 93.8
# against 89.6 %, doorway 45.8 / 50.0, trap 83.3 / 66.7, swap 100 / 100, in 0.55-0.7x the time;
# alone it solves 98.8 % of bench_refine's cases against Ipopt's 94.4 %. Ipopt stays the
# reference backend (refine_solver: ipopt).
DEFAULT_REFINE_SOLVER = 'sqp'

# Status codes of a decision (gnn_rl_nav.core.robot.DecisionStatus), by the names users import.
OK, REFINE_FAILED_STOP, NO_GOAL, AT_GOAL, INVALID_INPUT = (
    DecisionStatus.OK, DecisionStatus.REFINE_FAILED_STOP, DecisionStatus.NO_GOAL,
    DecisionStatus.AT_GOAL, DecisionStatus.INVALID_INPUT)
STATUS_NAMES = DECISION_TEXT


def default_policy_file(method: str) -> str:
    """Shipped policy for a method: ``gnn-rl`` has its own, the APF variants share one."""
    return 'gnn-rl.pt' if method == 'gnn-rl' else 'gnn-rl-apf.pt'


#: fractions of the pure-pursuit speed the follower's creep guard tries, fastest first (then 0)
GUARD_FRACTIONS = (1.0, 0.5, 0.25)
#: [m] a guarded arc may lose this much of the worst clearance (along a straight wall the nearest
#: sampled scan point moves by well under a millimetre)
GUARD_TOLERANCE = 1e-3
#: [m] the follower's escape (core/follower.py) leaves the points within this of the worst
#: clearance slack (a door's corner: the scan points of both walls near it)
ESCAPE_BAND = 0.03
#: [m] a scan point within a neighbour's radius plus this of its reported centre is taken for the
#: neighbour's body by the APF's prediction (``apf_predict_s``, core/apf.py): the fleet state is
#: ~0.1 s old (2 cm at the burger's top speed) and the LDS-01 is ~1 cm noisy.
BODY_TOLERANCE = 0.08
#: [m/s] the prediction takes no neighbour faster than this (the fastest Turtlebot3, the waffle,
#: drives 0.26 m/s): a state that claims to race away cannot hide its robot from the APF.
PREDICT_MAX_SPEED = 0.3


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
    apf_tangential: float = 0.5  # [-] clockwise term of the APF (core/apf.py; not in the paper)
    # [m] the APF fades within this of the goal (core/apf.py, after Ge and Cui; not in the paper)
    apf_goal_radius: float = 0.6
    # [s] neighbours push the path from where they will be when the robot gets there, up to this
    # far ahead (core/apf.py; not in the paper); 0 = off (the paper's static field)
    apf_predict_s: float = 1.0
    # a stalled robot with a remembered wall across its way detours round it (core/detour.py;
    # not in the paper)
    detour: bool = True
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
                  ('apf_max_shift', self.apf_max_shift > 0, '> 0 [m]'),
                  ('apf_tangential', 0 <= self.apf_tangential <= 2, 'in [0, 2] [-]'),
                  ('apf_goal_radius', 0 <= self.apf_goal_radius <= 5, 'in [0, 5] [m]'),
                  ('apf_predict_s', 0 <= self.apf_predict_s <= 10, 'in [0, 10] [s]'))
        for name, ok, need in checks:
            if not ok:
                raise ValueError(f'{name} must be {need}, got {getattr(self, name)}')
        if not isinstance(self.detour, bool):
            raise ValueError(f'detour must be true or false, got {self.detour!r}')

    @property
    def chord_lookahead(self) -> bool:
        """
        Whether the follower's longer lookahead (``follower.max_lookahead``) applies.

        Only behind the refinement: its chord check keeps the refined path's clearance, and a
        path without it (``gnn-rl``, ``gnn-rl-apf``) has no verified clearance to keep; there the
        policy's bends are its avoidance (measured: the paper's protocols lost 1-5 points of
        success on ``gnn-rl-apf`` with it, none on the refined variant).
        """
        return self.method == 'gnn-rl-apf-lagrangian' and bool(self.follower.lookaheads())

    @property
    def follower_obstacles(self) -> bool:
        """
        Whether the follower is given the obstacle points.

        For its longer lookahead or its creep guard (``follower.guard_horizon``); only behind
        the refinement, whose clearance they keep (see :attr:`chord_lookahead`).
        """
        return self.method == 'gnn-rl-apf-lagrangian' and (
            bool(self.follower.lookaheads()) or self.follower.guard_horizon > 0)

    @property
    def max_lookahead(self) -> float | None:
        """The follower's longest lookahead [m] where it applies, else None (a row field)."""
        return self.follower.max_lookahead if self.method == 'gnn-rl-apf-lagrangian' else None

    @property
    def guard_horizon(self) -> float | None:
        """The follower's creep-guard horizon [s] where it applies, else None (a row field)."""
        return self.follower.guard_horizon if self.method == 'gnn-rl-apf-lagrangian' else None

    def with_changes(self, **changes) -> 'NavigatorSettings':
        """Return a validated copy with some fields changed (ValueError leaves self as is)."""
        return replace(self, **changes)


POLICY_FORMAT = 'gnn_rl_nav.policy/1'  # the .pt files (torch.save of a dict)


class PolicyFileError(ValueError):
    """A policy file that is missing, unreadable or does not match what the caller expects."""


@dataclass(frozen=True)
class PolicyConfig:
    """Constructor arguments of :class:`GnnPolicy`; saved with the weights."""

    obs: ObservationSpec = field(default_factory=ObservationSpec)
    path_points: int = 5  # n
    rho_max: float = 0.25  # [m] longest step between path points
    phi_max: float = math.pi / 3  # [rad] largest turn between steps (after the first)
    k_rep_max: float = 0.01  # [m^3] largest APF coefficient the policy can output
    goal_scale: float = 5.0  # [m] goal distances are clipped to this and divided by it
    max_lin_vel: float = BURGER.max_lin_vel  # [m/s] to normalise the own-velocity input
    max_ang_vel: float = BURGER.max_ang_vel  # [rad/s]
    conv_channels: int = 32
    scan_features: int = 128
    gcn_features: int = 64
    hidden: int = 256
    log_std_init: float = -0.5

    def __post_init__(self) -> None:
        if isinstance(self.obs, dict):
            object.__setattr__(self, 'obs', ObservationSpec(**self.obs))
        if self.path_points < 1:
            raise ValueError(f'path_points must be >= 1, got {self.path_points}')
        for name in ('rho_max', 'phi_max', 'k_rep_max', 'goal_scale', 'max_lin_vel',
                     'max_ang_vel'):
            if not getattr(self, name) > 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')

    @property
    def action_dim(self) -> int:
        return 2 * self.path_points + 1

    def to_dict(self) -> dict:
        return asdict(self)
