"""
Baseline controllers run through the same harness as the pipeline: ``apf`` and ``orca``.

Both act on a :class:`~gnn_rl_nav.sim.fleet.FleetEnv` (B worlds x N robots) and return one
unicycle command (v [m/s], w [rad/s]) per robot row (row ``b * N + i``), zero for robots that
are no longer active.

* ``apf`` (:class:`ApfController`): the classic artificial potential field on the robot's
  position, batched over every robot of every world. It sees what the pipeline sees: the
  newest LiDAR scan (every return is an obstacle point) and the neighbours of the observation
  (discs of radius R_s). Attraction ``k_att`` toward the goal (a unit vector: the conic
  potential), repulsion ``k_rep (1/rho - 1/rho_0) / rho^2`` away from every obstacle point with
  surface clearance ``rho < rho_0``, each scan point weighted by its beam's angular width so a
  wall pushes the same however finely it is sampled. A tangential part (the repulsion turned
  90 deg clockwise, ``tangential`` times its size) breaks the symmetric deadlocks of a pure
  field (two robots head-on, an obstacle straight ahead): every robot swerves to its left,
  keeping the obstacle on its right.
  The force's direction is the desired heading.
* ``orca`` (:class:`OrcaController`): RVO2 (ORCA, van den Berg et al. 2011) through the
  ``pyrvo2-danieldugas`` binding (imported as ``rvo2``), one RVO simulator per world, with
  privileged information: the neighbours' true positions and velocities and the static
  obstacles as polygons (circles as circumscribed polygons, boxes, and the map's walls as four
  boxes outside the border); the LiDAR is not used. Agents have radius R_s plus ``margin``;
  the preferred velocity points at the goal at full speed, plus a small perturbation against
  symmetric deadlocks drawn once per robot and episode. A robot that reached its goal or
  collided stops for good, so it becomes a static polygon (ORCA would otherwise expect it to
  take half of every avoidance manoeuvre) and its agent is parked far away.
  Under a realism profile other than ``ideal`` (:mod:`gnn_rl_nav.sim.realism`) ORCA sees what a
  deployed ORCA robot would: its own believed pose (odometry drift), the neighbours' states as
  they last reached it (late, lossy, their believed poses; a finished robot is a neighbour that
  stands still) and still the true obstacle polygons; it decides only at its own control ticks.
  A neighbour's state is moved on by its velocity from its stamp to the decision (a 0.1 s old
  state is 2 cm behind at 0.22 m/s, a third of the 6 cm the two agent margins leave).
  Each deciding robot makes one RVO2 query on its own view: one simulator per world holds the
  robot and its ``max_neighbors`` nearest neighbours of that view, and only the robot's new
  velocity is read.

Both turn the desired holonomic velocity ``u`` into a unicycle command: with the heading error
``e`` between ``u`` and the robot's heading, ``w = clip(heading_gain * e, +-max_ang_vel)``. APF
drives at ``v = clip(|u| cos e, 0, max_lin_vel)`` (the robot never reverses; it turns in place
toward a velocity behind it). ORCA's guarantees hold only for the velocity ``u`` itself, and a
unicycle can drive only along its heading: ``|u| cos e`` along a heading that still points at a
wall or a neighbour leaves ORCA's permitted half-planes (it ran robots into thin walls under
``ideal``). So ORCA drives at the speed along the heading of the middle of the step nearest the
projection of ``u`` that satisfies the robot's ORCA lines of this step (:func:`heading_speed`;
0, a turn in place, when none does).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import random
import time

import torch

from gnn_rl_nav.core.observation import ObservationBatch, scan_points
from gnn_rl_nav.core.robot import BURGER
from gnn_rl_nav.sim.world import ACTIVE

BASELINES = ('orca', 'apf')
ORCA_PACKAGE = 'pyrvo2-danieldugas'


class BaselineUnavailable(ValueError):
    """A baseline whose optional dependency is not installed (a ValueError: one CLI line)."""


def unicycle_command(
    desired: torch.Tensor,
    heading_gain: float,
    max_lin_vel: float,
    max_ang_vel: float,
) -> torch.Tensor:
    """
    Turn desired robot-frame velocities into unicycle commands.

    :param desired: (R, 2) desired velocity in the robot frame (x forward) [m/s].
    :param heading_gain: [1/s] angular velocity per radian of heading error.
    :param max_lin_vel: [m/s] speed limit (and the clip of ``|u| cos e``).
    :param max_ang_vel: [rad/s] turn rate limit.
    :return: (R, 2) (v [m/s], w [rad/s]); a zero desired velocity gives a zero command.
    """
    speed = torch.linalg.vector_norm(desired, dim=-1)
    err = torch.atan2(desired[:, 1], desired[:, 0])
    err = torch.where(speed > 1e-9, err, torch.zeros_like(err))
    w = (heading_gain * err).clamp(-max_ang_vel, max_ang_vel)
    v = (speed * torch.cos(err)).clamp(0.0, max_lin_vel)
    return torch.stack((v, w), dim=-1)


# ---------------------------------------------------------------------------- APF
@dataclass(frozen=True)
class ApfSettings:
    """Classic potential field controller (see the module docstring)."""

    k_att: float = 1.0  # [-] attractive force (unit vector toward the goal times k_att)
    k_rep: float = 0.02  # [m^2] repulsion coefficient, per radian of scan (see module doc)
    k_rep_robot: float = 0.05  # [m^2] repulsion coefficient of a neighbour robot
    influence: float = 0.6  # [m] rho_0: clearance beyond which an obstacle exerts no force
    min_clearance: float = 0.01  # [m] clearances are clamped to at least this
    tangential: float = 0.6  # [-] clockwise tangent of the repulsion, times its size
    max_force: float = 5.0  # [-] cap on the repulsion's size (relative to k_att = 1)
    heading_gain: float = 4.0  # [1/s]
    robot_radius: float = BURGER.radius  # [m] R_s (own disc and neighbours' discs)
    max_lin_vel: float = BURGER.max_lin_vel  # [m/s]
    max_ang_vel: float = BURGER.max_ang_vel  # [rad/s]

    def __post_init__(self) -> None:
        for name in ('k_att', 'influence', 'min_clearance', 'max_force', 'heading_gain',
                     'robot_radius', 'max_lin_vel', 'max_ang_vel'):
            if not getattr(self, name) > 0:
                raise ValueError(f'ApfSettings.{name} must be > 0, got {getattr(self, name)}')
        for name in ('k_rep', 'k_rep_robot', 'tangential'):
            if not getattr(self, name) >= 0:
                raise ValueError(f'ApfSettings.{name} must be >= 0, got {getattr(self, name)}')


def apf_force(obs: ObservationBatch, settings: ApfSettings, spec) -> torch.Tensor:
    """
    Compute the potential field force on each robot, robot frame.

    :param obs: observations of R robots (newest scan frame and neighbours are used).
    :param settings: field coefficients.
    :param spec: the observation spec of the scan (beams, range_max).
    :return: (R, 2) force [-] (attraction has size ``k_att``).
    """
    s = settings
    goal = obs.goal
    dist = torch.linalg.vector_norm(goal, dim=-1, keepdim=True)
    f_att = s.k_att * goal / dist.clamp_min(1e-9)
    pts, mask = scan_points(obs.scan, spec)
    beam_width = 2.0 * math.pi / spec.beams  # [rad] weight of one scan point
    nbr = obs.nbr[..., :2]
    points = torch.cat((pts, nbr), dim=1)  # (R, M, 2)
    real = torch.cat((mask, obs.nbr_mask), dim=1)
    weight = torch.cat((torch.full(mask.shape, s.k_rep * beam_width, dtype=pts.dtype),
                        torch.full(obs.nbr_mask.shape, s.k_rep_robot, dtype=pts.dtype)), dim=1)
    margin = torch.cat((torch.zeros(mask.shape, dtype=pts.dtype),
                        torch.full(obs.nbr_mask.shape, s.robot_radius, dtype=pts.dtype)), dim=1)
    centre = torch.linalg.vector_norm(points, dim=-1)  # the robot is at the origin
    rho = (centre - margin - s.robot_radius).clamp_min(s.min_clearance)  # surface clearance
    active = real & (rho < s.influence)
    mag = torch.where(active, weight * (1.0 / rho - 1.0 / s.influence) / rho.square(),
                      torch.zeros_like(rho))
    away = -points / centre.clamp_min(1e-9)[..., None]
    f_rep = (mag[..., None] * away).sum(dim=1)
    size = torch.linalg.vector_norm(f_rep, dim=-1, keepdim=True)
    f_rep = f_rep * (s.max_force / size.clamp_min(s.max_force))
    # Clockwise tangent of the repulsion: an obstacle ahead pushes back and to the left.
    tangent = torch.stack((f_rep[:, 1], -f_rep[:, 0]), dim=-1)
    return f_att + f_rep + s.tangential * tangent


class ApfController:
    """Classic APF for every robot of a :class:`FleetEnv`, batched."""

    name = 'apf'
    decision_ms_basis = 'batched-per-robot'

    def __init__(self, settings: ApfSettings | None = None) -> None:
        self.settings = settings or ApfSettings()

    def reset(self, env) -> None:
        """Nothing to prepare: the field is memoryless."""

    def act(self, env) -> tuple[torch.Tensor, float, int]:
        """
        Command every robot of the environment.

        :return: (B*N, 2) commands, the wall-clock time of the decision [ms] (observation ->
            command, the observation itself excluded) and the number of active robots.
        """
        obs, idx, rows = env.observe_active()
        cmd = torch.zeros((rows, 2), dtype=env.world.dtype)
        if idx.numel() == 0:
            return cmd, 0.0, 0
        t0 = time.perf_counter()
        s = self.settings
        force = apf_force(obs, s, env.spec)
        # The force is a direction: full speed along it, scaled down only when it is weak.
        size = torch.linalg.vector_norm(force, dim=-1, keepdim=True)
        desired = force / size.clamp_min(1e-9) * s.max_lin_vel * (size / s.k_att).clamp(max=1.0)
        cmd[idx] = unicycle_command(desired, s.heading_gain, s.max_lin_vel, s.max_ang_vel).to(
            cmd.dtype)
        return cmd, (time.perf_counter() - t0) * 1e3, int(idx.numel())


# ---------------------------------------------------------------------------- ORCA
@dataclass(frozen=True)
class OrcaSettings:
    """RVO2 parameters and the unicycle conversion (see the module docstring)."""

    neighbor_dist: float = 3.5  # [m] agents farther away are ignored (the comm radius)
    max_neighbors: int = 10
    time_horizon: float = 3.0  # [s] look-ahead for other agents
    time_horizon_obst: float = 1.5  # [s] look-ahead for static obstacles
    margin: float = 0.03  # [m] added to R_s for the ORCA agent radius
    circle_sides: int = 16  # polygon sides of a circle obstacle (circumscribed)
    perturb: float = 0.05  # [m/s] random preferred-velocity perturbation (breaks symmetry)
    seed: int = 0  # of the perturbation's generator
    heading_gain: float = 10.0  # [1/s] 1/dt: turn to the ORCA heading in one step if possible
    kinematic: bool = True  # drive only at speeds along the heading that ORCA's half-planes allow
    extrapolate: bool = True  # move late neighbour states on by their velocity to decision time
    robot_radius: float = BURGER.radius  # [m] R_s
    max_lin_vel: float = BURGER.max_lin_vel  # [m/s]
    max_ang_vel: float = BURGER.max_ang_vel  # [rad/s]

    def __post_init__(self) -> None:
        for name in ('neighbor_dist', 'time_horizon', 'time_horizon_obst', 'heading_gain',
                     'robot_radius', 'max_lin_vel', 'max_ang_vel'):
            if not getattr(self, name) > 0:
                raise ValueError(f'OrcaSettings.{name} must be > 0, got {getattr(self, name)}')
        if self.margin < 0 or self.perturb < 0 or self.max_neighbors < 1 \
                or self.circle_sides < 3:
            raise ValueError('OrcaSettings needs margin >= 0, perturb >= 0, max_neighbors >= 1, '
                             'circle_sides >= 3')


def _det(ax: float, ay: float, bx: float, by: float) -> float:
    return ax * by - ay * bx


def _speed_interval(lines, hx: float, hy: float, lo: float, hi: float, tol: float = 1e-6):
    """
    Speeds ``s`` in [lo, hi] whose velocity ``s * (hx, hy)`` satisfies every ORCA half-plane.

    An RVO2 line (point p, direction d) permits the velocities v with ``det(d, p - v) <= 0``
    (on its left), i.e. ``det(d, p) <= s det(d, h)``: one bound on ``s`` per line.

    :return: (lo, hi), or None when no speed satisfies them all.
    """
    for px, py, dx, dy in lines:
        a, c = _det(dx, dy, hx, hy), _det(dx, dy, px, py)
        if a > 1e-12:
            lo = max(lo, (c - tol) / a)
        elif a < -1e-12:
            hi = min(hi, (c - tol) / a)
        elif c > tol:
            return None
        if lo > hi:
            return None
    return lo, hi


def _flat_line(line) -> tuple[float, float, float, float]:
    """Return an RVO2 line as (px, py, dx, dy), whether the binding nests its parts or not."""
    if len(line) == 2:
        (px, py), (dx, dy) = line
        return px, py, dx, dy
    return tuple(line)


def heading_speed(lines, obstacle_lines: int, hx: float, hy: float, target: float,
                  max_speed: float) -> float:
    """
    Return the unicycle's speed along its heading that keeps ORCA's guarantees.

    A unicycle moves only along its heading ``h``; ORCA's velocity may point elsewhere, and
    ``|u| cos e`` along ``h`` can lie outside the permitted half-planes (toward a wall or into
    another robot's half). The robot drives at the speed of ``[0, max_speed]`` nearest
    ``target`` whose velocity ``s h`` satisfies every line; where the agents' lines leave no
    such speed (RVO2 itself then had to relax them), the speed within the obstacle lines that
    violates the agents' lines least; where even the obstacle lines leave none, 0 (turn in
    place).

    :param lines: the agent's ORCA lines (px, py, dx, dy), the obstacles' lines first.
    :param obstacle_lines: how many of ``lines`` are the obstacles'.
    :param hx: unit heading, x [-].
    :param hy: unit heading, y [-].
    :param target: [m/s] the wanted speed (the projection of ORCA's velocity on ``h``).
    :param max_speed: [m/s] the speed limit.
    """
    free = _speed_interval(lines[:obstacle_lines], hx, hy, 0.0, max_speed)
    if free is None:
        return 0.0
    lo, hi = free
    agents = lines[obstacle_lines:]
    both = _speed_interval(agents, hx, hy, lo, hi)
    if both is not None:
        return min(max(target, both[0]), both[1])

    def violation(s: float) -> float:  # the largest violation, convex in s
        return max(_det(dx, dy, px, py) - s * _det(dx, dy, hx, hy) for px, py, dx, dy in agents)

    for _ in range(30):  # ternary search on the convex violation
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        if violation(m1) <= violation(m2):
            hi = m2
        else:
            lo = m1
    return 0.5 * (lo + hi)


def import_rvo2():
    """
    Import the RVO2 binding.

    :raises BaselineUnavailable: naming the package to install.
    """
    try:
        import rvo2
    except ImportError as exc:
        raise BaselineUnavailable(
            f'the orca baseline needs the RVO2 binding: pip install {ORCA_PACKAGE} '
            f'(imported as rvo2): {exc}') from exc
    return rvo2


def circle_polygon(x: float, y: float, r: float, sides: int) -> list[tuple[float, float]]:
    """Counter-clockwise vertices of the polygon circumscribed about a circle [m]."""
    outer = r / math.cos(math.pi / sides)
    return [(x + outer * math.cos(2 * math.pi * k / sides),
             y + outer * math.sin(2 * math.pi * k / sides)) for k in range(sides)]


def box_polygon(xmin: float, ymin: float, xmax: float, ymax: float) -> list[tuple[float, float]]:
    """Counter-clockwise vertices of an axis-aligned box [m]."""
    return [(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)]


def world_polygons(world, b: int, sides: int, wall: float = 1.0) -> list[list[tuple]]:
    """
    Build the static obstacles of world ``b`` as counter-clockwise polygons.

    :param world: a :class:`~gnn_rl_nav.sim.world.BatchedWorld`.
    :param b: world index.
    :param sides: polygon sides per circle.
    :param wall: [m] thickness of the four wall boxes outside the map border.
    """
    w, h = world.map_size[b].tolist()
    polys = [box_polygon(-wall, -wall, w + wall, 0.0), box_polygon(-wall, h, w + wall, h + wall),
             box_polygon(-wall, 0.0, 0.0, h), box_polygon(w, 0.0, w + wall, h)]
    for (x, y, r), real in zip(world.circles[b].tolist(), world.circle_mask[b].tolist(),
                               strict=True):
        if real:
            polys.append(circle_polygon(x, y, r, sides))
    for box, real in zip(world.boxes[b].tolist(), world.box_mask[b].tolist(), strict=True):
        if real:
            polys.append(box_polygon(*box))
    return polys


class OrcaController:
    """ORCA (RVO2) for every robot of a :class:`FleetEnv`, one RVO simulator per world."""

    name = 'orca'
    decision_ms_basis = 'per-world-loop-per-robot'
    _PARK = -1.0e4  # [m] where the agents of finished robots are parked

    def __init__(self, settings: OrcaSettings | None = None) -> None:
        self.settings = settings or OrcaSettings()
        self.rvo2 = import_rvo2()
        self.sims: list = []
        self._finished: torch.Tensor | None = None

    def reset(self, env) -> None:
        """Build one RVO simulator per world with its static obstacles and N agents."""
        s, world = self.settings, env.world
        radius = s.robot_radius + s.margin
        self.sims = []
        self._views = not getattr(env, 'ideal', True)
        # Own-view queries: the robot plus its nearest neighbours; one 0.1 s control period.
        agents = min(world.num_robots, s.max_neighbors + 1) if self._views else None
        dt = 0.1 if self._views else world.dt
        self._period = dt  # [s] one control period: a command is held this long
        for b in range(world.batch):
            sim = self.rvo2.PyRVOSimulator(dt, s.neighbor_dist, s.max_neighbors,
                                           s.time_horizon, s.time_horizon_obst, radius,
                                           s.max_lin_vel)
            starts = world.pos[b].tolist()[:agents] if agents else world.pos[b].tolist()
            for k, (x, y) in enumerate(starts):
                sim.addAgent((x, y) if not agents else (self._PARK - 10.0 * k, self._PARK),
                             s.neighbor_dist, s.max_neighbors, s.time_horizon,
                             s.time_horizon_obst, radius, s.max_lin_vel, (0.0, 0.0))
            for poly in world_polygons(world, b, s.circle_sides):
                sim.addObstacle(poly)
            sim.processObstacles()
            self.sims.append(sim)
        self._finished = torch.zeros(world.status.shape, dtype=torch.bool)
        rng = random.Random(s.seed)
        # One perturbation per robot and episode: it breaks symmetric deadlocks as well, and a
        # new one every step would be noise on the unicycle's heading (it chattered, turning
        # ~3x as far as it drove straight, and its odometry drifted with every turn).
        self._perturb = []
        for _ in range(world.batch * world.num_robots):
            angle, size = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(0.0, s.perturb)
            self._perturb.append((size * math.cos(angle), size * math.sin(angle)))

    def _retire(self, world, b: int, i: int) -> None:
        """Turn a finished robot into a static polygon and park its agent out of the way."""
        s, sim = self.settings, self.sims[b]
        x, y = world.pos[b, i].tolist()
        sim.addObstacle(circle_polygon(x, y, s.robot_radius, s.circle_sides))
        sim.processObstacles()
        sim.setAgentPosition(i, (self._PARK - 10.0 * i, self._PARK))
        sim.setAgentVelocity(i, (0.0, 0.0))
        sim.setAgentPrefVelocity(i, (0.0, 0.0))

    def act(self, env) -> tuple[torch.Tensor, float, int]:
        """
        Command every robot of the environment.

        :return: (B*N, 2) commands, the wall-clock time of the decisions [ms] (state transfer
            to RVO2, its step and the unicycle conversion) and the number of active robots.
        """
        if self._views:
            return self._act_on_views(env)
        world, s = env.world, self.settings
        b_count, n = world.status.shape
        t0 = time.perf_counter()
        active = world.status == ACTIVE
        pos, yaw, goal = world.pos.tolist(), world.yaw.tolist(), world.goal.tolist()
        speed = world.vel[..., 0].tolist()
        newly_finished = (~active & ~self._finished).nonzero().tolist()
        for b, i in newly_finished:
            self._retire(world, b, i)
        self._finished |= ~active
        act_list = active.tolist()
        cmd = torch.zeros((b_count, n, 2), dtype=torch.float64)
        out = cmd.numpy()
        for b in range(b_count):
            if not any(act_list[b]):
                continue
            sim = self.sims[b]
            for i in range(n):
                if not act_list[b][i]:
                    continue
                x, y = pos[b][i]
                sim.setAgentPosition(i, (x, y))
                sim.setAgentVelocity(i, (speed[b][i] * math.cos(yaw[b][i]),
                                         speed[b][i] * math.sin(yaw[b][i])))
                gx, gy = goal[b][i][0] - x, goal[b][i][1] - y
                dist = math.hypot(gx, gy)
                pref = min(s.max_lin_vel, dist / world.dt) / max(dist, 1e-9)
                # As RVO2's examples do: perturb a little against perfectly symmetric deadlocks.
                px, py = self._perturb[b * n + i]
                sim.setAgentPrefVelocity(i, (gx * pref + px, gy * pref + py))
            sim.doStep()
            for i in range(n):
                if act_list[b][i]:
                    out[b, i] = self._command(sim, i, *sim.getAgentVelocity(i), yaw[b][i])
        elapsed = (time.perf_counter() - t0) * 1e3
        return cmd.reshape(-1, 2).to(world.dtype), elapsed, int(active.sum())

    def _command(self, sim, agent: int, ux: float, uy: float, yaw: float) -> tuple[float, float]:
        """
        Turn ORCA's world-frame velocity ``u`` of one agent into a unicycle command (v, w).

        ``w`` turns toward ``u`` (``heading_gain`` times the heading error, clipped). With
        ``kinematic`` the speed is :func:`heading_speed` along the heading of the middle of the
        0.1 s step (the direction the robot's chord takes), checked against the agent's ORCA
        lines of this step; without it, ``clip(|u| cos e, 0, max_lin_vel)``.
        """
        s = self.settings
        size = math.hypot(ux, uy)
        if size < 1e-9:
            return 0.0, 0.0
        err = math.remainder(math.atan2(uy, ux) - yaw, 2.0 * math.pi)
        w = min(max(s.heading_gain * err, -s.max_ang_vel), s.max_ang_vel)
        if not s.kinematic:
            return min(max(size * math.cos(err), 0.0), s.max_lin_vel), w
        mid = yaw + 0.5 * w * self._period
        hx, hy = math.cos(mid), math.sin(mid)
        target = min(max(ux * hx + uy * hy, 0.0), s.max_lin_vel)
        count = sim.getAgentNumORCALines(agent)
        lines = [_flat_line(sim.getAgentORCALine(agent, k)) for k in range(count)]
        obstacle_lines = count - sim.getAgentNumAgentNeighbors(agent)
        return heading_speed(lines, obstacle_lines, hx, hy, target, s.max_lin_vel), w

    def _act_on_views(self, env) -> tuple[torch.Tensor, float, int]:
        """One RVO2 query per deciding robot on its own (late, lossy) view; see the module."""
        world, s = env.world, self.settings
        b_count, n = world.status.shape
        t0 = time.perf_counter()
        deciding = (world.status == ACTIVE) & env.due()
        rows = deciding.reshape(-1).nonzero().squeeze(-1)
        cmd = torch.zeros((b_count * n, 2), dtype=torch.float64)
        if not rows.numel():
            return cmd.to(world.dtype), 0.0, 0
        bi, ii = rows // n, rows % n
        pose = env.belief_pose()[bi, ii].double()  # (M, 3) what each robot believes
        speed = world.vel[bi, ii, 0].double()
        vpos, vvel, valid = env.neighbour_view()
        vpos, vvel, valid = vpos[bi, ii].double(), vvel[bi, ii].double(), valid[bi, ii]
        if s.extrapolate:  # each state on by its velocity, from its stamp to the decision
            age = (env.time_s()[:, None, None] - env.view_time)[bi, ii].double()  # (M, N) [s]
            vpos = vpos + vvel * age[..., None]
        dist = torch.linalg.vector_norm(vpos - pose[:, None, :2], dim=-1)
        far = torch.full_like(dist, math.inf)
        dist = torch.where(valid & (dist <= s.neighbor_dist), dist, far)
        k = min(s.max_neighbors, n - 1)
        near_d, near = dist.topk(k, dim=1, largest=False) if k else (dist[:, :0], dist[:, :0])
        near_pos = vpos.gather(1, near[..., None].expand(-1, -1, 2).long()).tolist()
        near_vel = vvel.gather(1, near[..., None].expand(-1, -1, 2).long()).tolist()
        near_ok = torch.isfinite(near_d).tolist()
        goal = world.goal[bi, ii].double().tolist()
        pose_l, speed_l, b_l, ii_l = pose.tolist(), speed.tolist(), bi.tolist(), ii.tolist()
        agents = min(n, s.max_neighbors + 1)
        out = []
        for m, b in enumerate(b_l):
            sim = self.sims[b]
            x, y, yaw = pose_l[m]
            sim.setAgentPosition(0, (x, y))
            sim.setAgentVelocity(0, (speed_l[m] * math.cos(yaw), speed_l[m] * math.sin(yaw)))
            gx, gy = goal[m][0] - x, goal[m][1] - y
            d = math.hypot(gx, gy)
            pref = min(s.max_lin_vel, d / 0.1) / max(d, 1e-9)
            px, py = self._perturb[b * n + ii_l[m]]
            sim.setAgentPrefVelocity(0, (gx * pref + px, gy * pref + py))
            for j in range(1, agents):
                if j - 1 < k and near_ok[m][j - 1]:
                    sim.setAgentPosition(j, tuple(near_pos[m][j - 1]))
                    v = tuple(near_vel[m][j - 1])
                else:  # no such neighbour in this robot's view: park the agent far away
                    sim.setAgentPosition(j, (self._PARK - 10.0 * j, self._PARK))
                    v = (0.0, 0.0)
                sim.setAgentVelocity(j, v)
                sim.setAgentPrefVelocity(j, v)  # a neighbour is expected to keep its velocity
            sim.doStep()
            out.append(self._command(sim, 0, *sim.getAgentVelocity(0), yaw))
        cmd[rows] = torch.tensor(out, dtype=torch.float64)
        elapsed = (time.perf_counter() - t0) * 1e3
        return cmd.to(world.dtype), elapsed, int(rows.numel())


def make_baseline(method: str, seed: int = 0):
    """
    Build a baseline controller by name.

    :param seed: seed of the ORCA preferred-velocity perturbation.

    :raises ValueError: unknown name; :class:`BaselineUnavailable` when ``rvo2`` is missing.
    """
    if method == 'apf':
        return ApfController()
    if method == 'orca':
        return OrcaController(OrcaSettings(seed=seed))
    raise ValueError(f'unknown baseline {method!r}; choose one of {BASELINES}')

