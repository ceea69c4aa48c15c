"""
Batched Stage-like world: B independent worlds of N unicycle robots, static obstacles, lidar.

Leading dimension = batch of worlds (VMAS style). Every tensor is on one device with one float
dtype (float32 by default). Map ``b`` spans ``[0, W_b] x [0, H_b]`` with walls on the border;
static obstacles are circles ``(x, y, r)`` and axis-aligned boxes ``(xmin, ymin, xmax, ymax)``,
padded per batch and masked. Robots are discs of radius ``R_s`` (:class:`RobotSpec`).

Episode semantics (Eq. 6 of Bi et al. 2025, checked after every move):

* an ACTIVE robot whose centre is closer than ``R_s`` to a static obstacle or a wall, or closer
  than ``2 R_s`` to another robot's centre (whatever that robot's status), becomes COLLIDED;
* otherwise an ACTIVE robot within ``goal_tolerance`` of its goal becomes REACHED
  (a collision in the same step wins);
* a robot that collided or arrived stops (zero velocity) and stays in the world as an obstacle,
  seen by the lidar and by the other robots' collision checks; its status never changes again;
* after ``max_steps`` steps of a world, its remaining ACTIVE robots become TIMEOUT.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import math
from typing import Callable, TypeVar

import torch

from gnn_rl_nav.core.geometry import wrap_angle
from gnn_rl_nav.core.observation import NO_MOUNT
from gnn_rl_nav.core.robot import GOAL_TOLERANCE, RobotSpec, RobotState
from gnn_rl_nav.sim.lidar import cast_rays, make_beam_table

# The robot states (gnn_rl_nav.core.robot.RobotState), by the names this module's users import.
ACTIVE, REACHED, COLLIDED, TIMEOUT = (RobotState.ACTIVE, RobotState.REACHED, RobotState.COLLIDED,
                                      RobotState.TIMEOUT)
STATUS_NAMES = tuple(state.name for state in RobotState)


def _check_positive(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(
                f'{type(obj).__name__}.{name} must be a finite number > 0, got {value!r}'
            )


@dataclass(frozen=True)
class LidarSpec:
    """
    A 360 degree single-line scanner (policy convention of ``docs/design.md``).

    Ranges below ``range_min`` or beyond ``range_max`` are "no return" and read ``no_return``
    (``None``: ``range_max``, the policy convention; ``0.0``: LDS-01 style raw scans).
    Noise is added to returns only and clipped to ``[range_min, range_max]``; a dropped beam
    reads ``no_return``. Both use the world's own generator.
    """

    beams: int = 180
    range_min: float = 0.12  # [m]
    range_max: float = 3.5  # [m]
    noise_std: float = 0.0  # [m] Gaussian range noise on returns
    dropout: float = 0.0  # probability that a beam is dropped (reads no_return)
    no_return: float | None = None  # [m] value of a beam without return; None -> range_max

    def __post_init__(self) -> None:
        if not isinstance(self.beams, int) or isinstance(self.beams, bool) or self.beams < 1:
            raise ValueError(f'LidarSpec.beams must be an int >= 1, got {self.beams!r}')
        _check_positive(self, 'range_max')
        if not (0.0 <= self.range_min < self.range_max):
            raise ValueError(
                f'LidarSpec needs 0 <= range_min < range_max, got {self.range_min}, '
                f'{self.range_max}'
            )
        if not (math.isfinite(self.noise_std) and self.noise_std >= 0.0):
            raise ValueError(f'LidarSpec.noise_std must be >= 0, got {self.noise_std!r}')
        if not (0.0 <= self.dropout <= 1.0):
            raise ValueError(f'LidarSpec.dropout must be in [0, 1], got {self.dropout!r}')
        if self.no_return is not None and not (
            math.isfinite(self.no_return) and self.no_return >= 0.0
        ):
            raise ValueError(
                f'LidarSpec.no_return must be None or a finite value >= 0, got {self.no_return!r}'
            )

    @property
    def no_return_value(self) -> float:
        """The range written for a beam without return [m]."""
        return self.range_max if self.no_return is None else float(self.no_return)


F = TypeVar('F', bound=Callable)


def _threaded(method: F) -> F:
    """Run a BatchedWorld method with ``self.threads`` torch intra-op threads, then restore."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        previous = torch.get_num_threads()
        if self.threads is None or self.threads == previous:
            return method(self, *args, **kwargs)
        torch.set_num_threads(self.threads)
        try:
            return method(self, *args, **kwargs)
        finally:
            torch.set_num_threads(previous)

    return wrapper  # type: ignore[return-value]


_TENSOR_FIELDS = ('map_size', 'start', 'goal', 'circles', 'circle_mask', 'boxes', 'box_mask')


@dataclass
class Scenario:
    """
    A batch of initial conditions: B worlds with N robots each.

    :ivar name: scenario name (``'a+b'`` after concatenating different scenarios).
    :ivar map_size: (B, 2) map width, height [m]; the map spans ``[0, W] x [0, H]``.
    :ivar start: (B, N, 3) start x, y [m], yaw [rad].
    :ivar goal: (B, N, 2) goal x, y [m].
    :ivar circles: (B, C, 3) circle obstacles x, y, r [m] (C may be 0).
    :ivar circle_mask: (B, C) bool, False on padding rows.
    :ivar boxes: (B, K, 4) box obstacles xmin, ymin, xmax, ymax [m] (K may be 0).
    :ivar box_mask: (B, K) bool, False on padding rows.
    :ivar max_steps: (B,) int64 episode length limit per world; an int is broadcast.
    """

    name: str
    map_size: torch.Tensor
    start: torch.Tensor
    goal: torch.Tensor
    circles: torch.Tensor
    circle_mask: torch.Tensor
    boxes: torch.Tensor
    box_mask: torch.Tensor
    max_steps: torch.Tensor | int

    def __post_init__(self) -> None:
        b = self.map_size.shape[0]
        if isinstance(self.max_steps, int):
            self.max_steps = torch.full((b,), self.max_steps, dtype=torch.int64)
        self.max_steps = self.max_steps.to(dtype=torch.int64, device=self.map_size.device)
        n = self.start.shape[1] if self.start.dim() == 3 else -1
        c = self.circles.shape[1] if self.circles.dim() == 3 else -1
        k = self.boxes.shape[1] if self.boxes.dim() == 3 else -1
        expected = {
            'map_size': (b, 2),
            'start': (b, n, 3),
            'goal': (b, n, 2),
            'circles': (b, c, 3),
            'circle_mask': (b, c),
            'boxes': (b, k, 4),
            'box_mask': (b, k),
            'max_steps': (b,),
        }
        for name, shape in expected.items():
            got = tuple(getattr(self, name).shape)
            assert got == shape, f'Scenario.{name} must have shape {shape} (B, N, C, K), got {got}'
        assert self.circle_mask.dtype == torch.bool and self.box_mask.dtype == torch.bool, (
            'Scenario masks must be bool tensors'
        )
        assert n >= 1, 'a Scenario needs at least one robot'
        if bool((self.max_steps < 1).any()):
            raise ValueError('Scenario.max_steps must be >= 1')

    @property
    def batch(self) -> int:
        return self.map_size.shape[0]

    @property
    def robots(self) -> int:
        return self.start.shape[1]

    def __len__(self) -> int:
        return self.batch

    def to(
        self, dtype: torch.dtype | None = None, device: torch.device | str | None = None
    ) -> Scenario:
        """Copy with the float tensors cast to ``dtype`` and everything moved to ``device``."""

        def conv(t: torch.Tensor) -> torch.Tensor:
            if t.is_floating_point():
                return t.to(dtype=dtype or t.dtype, device=device or t.device)
            return t.to(device=device or t.device)

        parts = {name: conv(getattr(self, name)) for name in (*_TENSOR_FIELDS, 'max_steps')}
        return Scenario(name=self.name, **parts)

    def select(self, idx: torch.Tensor | slice | list[int]) -> Scenario:
        """Return the worlds ``idx`` (indices, a bool mask or a slice) as a new Scenario."""
        if isinstance(idx, list):
            idx = torch.as_tensor(idx, dtype=torch.int64)
        if isinstance(idx, torch.Tensor) and idx.dtype == torch.bool:
            idx = idx.nonzero().squeeze(-1)
        parts = {name: getattr(self, name)[idx] for name in (*_TENSOR_FIELDS, 'max_steps')}
        return Scenario(name=self.name, **parts)

    __getitem__ = select

    def padded(self, circles: int, boxes: int) -> Scenario:
        """Copy with C and K padded (masked rows) up to ``circles`` and ``boxes``."""
        c, k = self.circles.shape[1], self.boxes.shape[1]
        assert circles >= c and boxes >= k, f'cannot pad ({c}, {k}) down to ({circles}, {boxes})'
        b = self.batch
        pad_c, pad_k = circles - c, boxes - k
        return Scenario(
            name=self.name,
            map_size=self.map_size,
            start=self.start,
            goal=self.goal,
            circles=torch.cat((self.circles, self.circles.new_zeros((b, pad_c, 3))), 1),
            circle_mask=torch.cat((self.circle_mask, self.circle_mask.new_zeros((b, pad_c))), 1),
            boxes=torch.cat((self.boxes, self.boxes.new_zeros((b, pad_k, 4))), 1),
            box_mask=torch.cat((self.box_mask, self.box_mask.new_zeros((b, pad_k))), 1),
            max_steps=self.max_steps,
        )

    @classmethod
    def cat(cls, scenarios: list[Scenario] | tuple[Scenario, ...]) -> Scenario:
        """Concatenate scenarios with the same robot count along B, padding C and K."""
        if not scenarios:
            raise ValueError('Scenario.cat needs at least one scenario')
        counts = sorted({s.robots for s in scenarios})
        if len(counts) != 1:
            raise ValueError(f'Scenario.cat needs the same robot count everywhere, got {counts}')
        c = max(s.circles.shape[1] for s in scenarios)
        k = max(s.boxes.shape[1] for s in scenarios)
        padded = [s.padded(c, k) for s in scenarios]
        names = list(dict.fromkeys(s.name for s in scenarios))
        parts = {
            name: torch.cat([getattr(s, name) for s in padded], 0)
            for name in (*_TENSOR_FIELDS, 'max_steps')
        }
        return cls(name='+'.join(names), **parts)


def box_signed_distance(points: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
    """
    Signed distance from points to axis-aligned boxes (negative inside).

    :param points: (..., M, 2) [m].
    :param boxes: (..., K, 4) xmin, ymin, xmax, ymax [m].
    :return: (..., M, K) [m].
    """
    centre = 0.5 * (boxes[..., :2] + boxes[..., 2:])
    half = 0.5 * (boxes[..., 2:] - boxes[..., :2])
    q = (points[..., :, None, :] - centre[..., None, :, :]).abs() - half[..., None, :, :]
    outside = torch.linalg.vector_norm(q.clamp_min(0.0), dim=-1)
    inside = q.amax(dim=-1).clamp_max(0.0)
    return outside + inside


class BatchedWorld:
    """
    B worlds x N robots: unicycle dynamics, Eq. 6 collisions, lidar, neighbour queries.

    State tensors (replaced, never modified in place, by :meth:`step` and :meth:`reset_worlds`,
    so a caller may keep references to old ones):

    * ``pos`` (B, N, 2) [m], ``yaw`` (B, N) [rad], ``vel`` (B, N, 2) applied (v [m/s], w [rad/s]);
    * ``goal`` (B, N, 2) [m]; ``status`` (B, N) int64 (ACTIVE, REACHED, COLLIDED, TIMEOUT);
    * ``steps`` (B,) int64 steps since reset (frozen once a world is done);
    * ``path_length`` (B, N) distance travelled [m];
    * ``steps_to_finish`` (B, N) the step at which the robot reached or collided, -1 otherwise;
    * ``map_size``, ``circles``, ``circle_mask``, ``boxes``, ``box_mask``, ``max_steps`` as in
      :class:`Scenario`.

    :param scenario: initial conditions; its float tensors are cast to ``dtype``.
    :param robot: robot disc and limits (the same for every robot).
    :param lidar: scanner settings.
    :param dt: control period [s].
    :param goal_tolerance: arrival radius around the goal [m].
    :param seed: seed of the world's own ``torch.Generator`` (lidar noise and dropout).
    :param dtype: float dtype of the state (float64 for exact comparisons in tests).
    :param threads: torch intra-op threads inside the world's methods (set per call and
        restored; None: leave torch's setting). Default 1: the world's tensors are small, and
        on a busy 2-core machine a second OpenMP thread makes each op many times slower.
    """

    def __init__(
        self,
        scenario: Scenario,
        robot: RobotSpec | None = None,
        lidar: LidarSpec | None = None,
        dt: float = 0.1,
        goal_tolerance: float = GOAL_TOLERANCE,
        seed: int = 0,
        dtype: torch.dtype = torch.float32,
        threads: int | None = 1,
    ) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f'dt must be > 0 [s], got {dt!r}')
        if not (math.isfinite(goal_tolerance) and goal_tolerance > 0):
            raise ValueError(f'goal_tolerance must be > 0 [m], got {goal_tolerance!r}')
        self.robot = robot if robot is not None else RobotSpec()
        self.lidar = lidar if lidar is not None else LidarSpec()
        self.dt = float(dt)
        self.goal_tolerance = float(goal_tolerance)
        if threads is not None and (not isinstance(threads, int) or threads < 1):
            raise ValueError(f'threads must be None or an int >= 1, got {threads!r}')
        self.threads = threads
        # [m, m, rad] where the LiDAR sits in each robot's frame (the fake world's scan_mount);
        # the training and evaluation worlds scan from the centre
        self.lidar_mount = NO_MOUNT
        self.dtype = dtype
        self.device = scenario.map_size.device
        self.num_robots = scenario.robots
        self.beam_table = make_beam_table(self.lidar.beams, dtype, self.device)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(seed)
        self._load(scenario.to(dtype=dtype))

    # ------------------------------------------------------------------ state
    def _load(self, sc: Scenario) -> None:
        b, n = sc.batch, sc.robots
        self.name = sc.name
        self.map_size = sc.map_size
        self.circles, self.circle_mask = sc.circles, sc.circle_mask
        self.boxes, self.box_mask = sc.boxes, sc.box_mask
        self.max_steps = sc.max_steps
        self.pos = sc.start[..., :2].clone()
        self.yaw = wrap_angle(sc.start[..., 2])
        self.goal = sc.goal.clone()
        self.vel = self.pos.new_zeros((b, n, 2))
        self.status = torch.full((b, n), ACTIVE, dtype=torch.int64, device=self.device)
        self.steps = torch.zeros(b, dtype=torch.int64, device=self.device)
        self.path_length = self.pos.new_zeros((b, n))
        self.steps_to_finish = torch.full((b, n), -1, dtype=torch.int64, device=self.device)

    @property
    def batch(self) -> int:
        return self.pos.shape[0]

    @property
    def pose(self) -> torch.Tensor:
        """(B, N, 3) x, y [m], yaw [rad]."""
        return torch.cat((self.pos, self.yaw[..., None]), dim=-1)

    def active(self) -> torch.Tensor:
        """(B, N) bool, True for ACTIVE robots."""
        return self.status == ACTIVE

    def done(self) -> torch.Tensor:
        """(B,) bool, True where no robot is ACTIVE."""
        return ~self.active().any(dim=1)

    def goal_distance(self) -> torch.Tensor:
        """(B, N) distance from each robot centre to its goal [m]."""
        return torch.linalg.vector_norm(self.goal - self.pos, dim=-1)

    @_threaded
    def reset_worlds(self, idx: torch.Tensor, scenario: Scenario) -> None:
        """
        Replace worlds ``idx`` by the scenario's worlds (for auto-reset in training).

        :param idx: (M,) int64 world indices (or a (B,) bool mask), no duplicates.
        :param scenario: M worlds with the same robot count; C and K are padded as needed.
        """
        idx = torch.as_tensor(idx, device=self.device)
        if idx.dtype == torch.bool:
            assert idx.shape == (self.batch,), f'a bool idx must be ({self.batch},)'
            idx = idx.nonzero().squeeze(-1)
        idx = idx.to(torch.int64).reshape(-1)
        if scenario.batch != idx.numel():
            raise ValueError(f'reset_worlds: {idx.numel()} indices but {scenario.batch} worlds')
        if scenario.robots != self.num_robots:
            raise ValueError(
                f'reset_worlds: scenario has {scenario.robots} robots, world has {self.num_robots}'
            )
        if idx.numel() == 0:
            return
        c = max(self.circles.shape[1], scenario.circles.shape[1])
        k = max(self.boxes.shape[1], scenario.boxes.shape[1])
        new = scenario.to(dtype=self.dtype, device=self.device).padded(c, k)
        old = self.snapshot().padded(c, k)
        vel, status, steps = self.vel, self.status, self.steps
        path_length, steps_to_finish = self.path_length, self.steps_to_finish
        yaw = self.yaw.clone()
        yaw[idx] = wrap_angle(new.start[..., 2])
        for name in _TENSOR_FIELDS + ('max_steps',):
            if name in ('start', 'goal'):
                continue
            merged = getattr(old, name).clone()
            merged[idx] = getattr(new, name)
            setattr(self, name, merged)
        pos, goal = self.pos.clone(), self.goal.clone()
        pos[idx], goal[idx] = new.start[..., :2], new.goal
        self.pos, self.goal, self.yaw = pos, goal, yaw
        self.vel = vel.index_fill(0, idx, 0.0)
        self.status = status.index_fill(0, idx, ACTIVE)
        self.steps = steps.index_fill(0, idx, 0)
        self.path_length = path_length.index_fill(0, idx, 0.0)
        self.steps_to_finish = steps_to_finish.index_fill(0, idx, -1)

    def snapshot(self) -> Scenario:
        """Return the current state as a Scenario (poses as starts; no status or counters)."""
        return Scenario(
            name=self.name,
            map_size=self.map_size,
            start=self.pose,
            goal=self.goal,
            circles=self.circles,
            circle_mask=self.circle_mask,
            boxes=self.boxes,
            box_mask=self.box_mask,
            max_steps=self.max_steps,
        )

    # ------------------------------------------------------------------ geometry
    @_threaded
    def obstacle_distance(self) -> torch.Tensor:
        """
        Signed distance from each robot centre to the nearest static surface.

        :return: (B, N) distance [m] to the nearest wall, circle or box surface, negative
            inside an obstacle or outside the map.
        """
        px, py = self.pos[..., 0], self.pos[..., 1]
        w, h = self.map_size[:, 0, None], self.map_size[:, 1, None]
        dist = torch.minimum(torch.minimum(px, w - px), torch.minimum(py, h - py))
        if self.circles.shape[1]:
            centre = self.circles[:, None, :, :2]
            d = torch.linalg.vector_norm(self.pos[:, :, None] - centre, dim=-1)
            d = (d - self.circles[:, None, :, 2]).masked_fill(~self.circle_mask[:, None], math.inf)
            dist = torch.minimum(dist, d.amin(dim=-1))
        if self.boxes.shape[1]:
            d = box_signed_distance(self.pos, self.boxes)
            d = d.masked_fill(~self.box_mask[:, None], math.inf)
            dist = torch.minimum(dist, d.amin(dim=-1))
        return dist

    def robot_distances(self) -> torch.Tensor:
        """(B, N, N) centre distances between robots [m], ``inf`` on the diagonal."""
        d = torch.cdist(self.pos, self.pos)
        eye = torch.eye(self.num_robots, dtype=torch.bool, device=self.device)
        return d.masked_fill(eye, math.inf)

    @_threaded
    def neighbours(self, k: int, radius: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """
        Return the ``k`` nearest other robots within ``radius`` (any status), nearest first.

        :param k: neighbour slots per robot (padded with masked rows if N - 1 < k).
        :param radius: communication radius [m] (centre distance ``<= radius``).
        :return: ``pos`` (B, N, k, 2) world positions [m], ``vel`` (B, N, k, 2) world-frame
            velocities (vx, vy) [m/s], ``mask`` (B, N, k) bool; masked slots are zero.
        """
        assert k >= 0, f'k must be >= 0, got {k}'
        b, n = self.status.shape
        kk = min(k, n - 1)
        dist, idx = self.robot_distances().topk(kk, dim=-1, largest=False, sorted=True)
        mask = dist <= radius
        v = self.vel[..., 0]
        world_vel = torch.stack((v * torch.cos(self.yaw), v * torch.sin(self.yaw)), dim=-1)
        gather = idx.reshape(b, n * kk, 1).expand(b, n * kk, 2)
        pos = self.pos.gather(1, gather).view(b, n, kk, 2) * mask[..., None]
        vel = world_vel.gather(1, gather).view(b, n, kk, 2) * mask[..., None]
        if kk < k:
            pad = k - kk
            pos = torch.cat((pos, pos.new_zeros((b, n, pad, 2))), dim=2)
            vel = torch.cat((vel, vel.new_zeros((b, n, pad, 2))), dim=2)
            mask = torch.cat((mask, mask.new_zeros((b, n, pad))), dim=2)
        return pos, vel, mask

    # ------------------------------------------------------------------ sensing
    @_threaded
    def raw_ranges(self) -> torch.Tensor:
        """
        Noiseless distance to the first surface along each beam, no range filtering.

        :return: (B, N, beams) [m], exact up to ``range_max`` (beyond it, some larger value);
            0 on every beam of a robot inside a solid. Seen from ``lidar_mount`` in each robot's
            frame (beam 0 along the LiDAR's heading).
        """
        yaw, origin = self.yaw, None
        if tuple(self.lidar_mount) != NO_MOUNT:
            mx, my, myaw = self.lidar_mount
            c, s = torch.cos(yaw), torch.sin(yaw)
            origin = self.pos + torch.stack((c * mx - s * my, s * mx + c * my), dim=-1)
            yaw = yaw + myaw
        return cast_rays(
            self.beam_table,
            self.pos,
            yaw,
            self.map_size,
            self.circles,
            self.circle_mask,
            self.boxes,
            self.box_mask,
            self.robot.radius,
            self.lidar.range_max,
            origin=origin,
        )

    @_threaded
    def scan(self) -> torch.Tensor:
        """
        (B, N, beams) lidar ranges [m], beam k at ``2*pi*k/beams`` CCW from the heading.

        Sees walls, circles, boxes and the other robots (discs of radius R_s, every status).
        Ranges outside ``[range_min, range_max]`` read ``lidar.no_return_value``.
        """
        spec = self.lidar
        ranges = self.raw_ranges()
        valid = (ranges >= spec.range_min) & (ranges <= spec.range_max)
        if spec.noise_std > 0:
            noise = torch.randn(
                ranges.shape, generator=self.generator, dtype=ranges.dtype, device=self.device
            )
            ranges = ranges.add_(noise, alpha=spec.noise_std).clamp_(
                spec.range_min, spec.range_max
            )
        if spec.dropout > 0:
            keep = torch.rand(
                ranges.shape, generator=self.generator, dtype=ranges.dtype, device=self.device
            )
            valid &= keep >= spec.dropout
        return ranges.masked_fill_(~valid, spec.no_return_value)

    # ------------------------------------------------------------------ dynamics
    @_threaded
    def step(self, cmd: torch.Tensor) -> dict[str, torch.Tensor]:
        """
        Apply one control period of velocity commands, then Eq. 6 collisions and arrivals.

        :param cmd: (B, N, 2) commanded (v [m/s], w [rad/s]); NaN reads 0; clipped to
            ``v in [0, max_lin_vel]``, ``|w| <= max_ang_vel``; robots not ACTIVE get zero.
        :return: ``newly_reached``, ``newly_collided``, ``newly_timeout`` and ``was_active``
            (ACTIVE before this step), each (B, N) bool.
        """
        b, n = self.status.shape
        assert cmd.shape == (b, n, 2), (
            f'cmd must be (B, N, 2) = ({b}, {n}, 2), got {tuple(cmd.shape)}'
        )
        spec = self.robot
        was_active = self.status == ACTIVE
        running = was_active.any(dim=1)  # (B,) worlds not done yet
        cmd = torch.nan_to_num(cmd.to(self.dtype), nan=0.0)
        v = cmd[..., 0].clamp(0.0, spec.max_lin_vel) * was_active
        w = cmd[..., 1].clamp(-spec.max_ang_vel, spec.max_ang_vel) * was_active

        # Exact unicycle arc: chord v*dt*sinc(w*dt/2) along the mid-step heading.
        half_turn = 0.5 * self.dt * w
        chord = v * self.dt * torch.sinc(half_turn / math.pi)
        mid = self.yaw + half_turn
        self.pos = self.pos + torch.stack((chord * torch.cos(mid), chord * torch.sin(mid)), -1)
        self.yaw = wrap_angle(self.yaw + 2.0 * half_turn)
        self.path_length = self.path_length + chord
        self.steps = self.steps + running

        # Eq. 6: R_s from static obstacles and walls, 2 R_s between robot centres.
        hit = self.obstacle_distance() < spec.radius
        if n > 1:
            hit |= self.robot_distances().amin(dim=-1) < 2.0 * spec.radius
        newly_collided = was_active & hit
        newly_reached = was_active & ~hit & (self.goal_distance() < self.goal_tolerance)
        status = self.status.masked_fill(newly_collided, COLLIDED)
        status = status.masked_fill(newly_reached, REACHED)
        finished = newly_collided | newly_reached
        self.steps_to_finish = torch.where(
            finished, self.steps[:, None].expand(b, n), self.steps_to_finish
        )
        newly_timeout = (status == ACTIVE) & (self.steps >= self.max_steps)[:, None]
        self.status = status.masked_fill(newly_timeout, TIMEOUT)
        moving = self.status == ACTIVE
        self.vel = torch.stack((v, w), dim=-1) * moving[..., None]
        return {
            'newly_reached': newly_reached,
            'newly_collided': newly_collided,
            'newly_timeout': newly_timeout,
            'was_active': was_active,
        }
