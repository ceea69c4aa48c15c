"""
The fleet environment shared by the trainer and the evaluation harness.

:class:`FleetEnv` wraps a :class:`~gnn_rl_nav.sim.world.BatchedWorld` of B worlds x N robots,
keeps each robot's 3-frame scan stack, builds the policy's observations for all B*N robots at
once (rows ordered world-major: row ``b * N + i`` is robot i of world b) and, when asked,
replaces finished worlds with fresh ones from its scenario generator (auto-reset).

Realism (:mod:`gnn_rl_nav.sim.realism`): with the ``ideal`` profile one :meth:`FleetEnv.step`
is one 0.1 s control period of the synchronous world (the code path of the paper's protocols,
unchanged). Otherwise one step is one *physics* step (``1 / physics_hz``), batched over every
robot, with no per-robot Python loop:

* :meth:`observe_active` returns the robots that are ACTIVE and whose control tick falls on
  this physics step (each robot its own phase when ``async_ticks``); the others hold their last
  command, so a controller simply decides for the rows it is given;
* a robot's frame stack advances only when its own scan arrives (``scan_hz``, own phase); the
  scan is cast from the true pose (only for the robots that scan, see :func:`cast_subset`);
* the pose a robot believes (odometry with drift) gives its goal and neighbours in its frame,
  and it arrives when it believes it is within the goal tolerance (collisions: the truth);
* neighbours are what the others last published (belief pose and velocity, at each publisher's
  control tick), delivered ``neighbour_delay_s`` later unless lost, forgotten after
  ``neighbour_timeout_s``;
* commands reach the wheels ``command_latency_s`` after the decision.

``scenario.max_steps`` stays in control periods (0.1 s); the world counts physics steps, so its
limit is ``max_steps * physics_hz / control_hz`` and :attr:`FleetEnv.steps_per_control` converts.
"""

from __future__ import annotations

from collections import deque
import dataclasses
from typing import Callable

import torch

from gnn_rl_nav.core.geometry import wrap_angle
from gnn_rl_nav.core.observation import (
    build_observation,
    NO_MOUNT,
    ObservationBatch,
    ObservationSpec,
)
from gnn_rl_nav.sim.lidar import cast_rays, others_index
from gnn_rl_nav.sim.realism import RealismSettings
from gnn_rl_nav.sim.world import ACTIVE, BatchedWorld, LidarSpec, REACHED, RobotSpec, Scenario

ScenarioMaker = Callable[[int, int], Scenario]  # (worlds, seed) -> Scenario


def cast_subset(world: BatchedWorld, rows: torch.Tensor) -> torch.Tensor:
    """
    Cast the scans of some robots only: :meth:`BatchedWorld.scan` restricted to ``rows``.

    Each robot becomes a one-robot world whose circles are its world's circles plus the other
    robots (discs of radius R_s), so the rays meet the same surfaces as in a full cast.

    :param rows: (M,) flat robot indices ``b * N + i``.
    :return: (M, beams) ranges [m] with the lidar's range filter, noise and dropout.
    """
    if tuple(world.lidar_mount) != NO_MOUNT:
        raise ValueError("cast_subset scans from the robots' centres: a world with a "
                         'lidar_mount scans with BatchedWorld.scan')
    n = world.num_robots
    b_idx, i_idx = rows // n, rows % n
    pos = world.pos[b_idx, i_idx][:, None]  # (M, 1, 2)
    yaw = world.yaw[b_idx, i_idx][:, None]
    circles, circle_mask = world.circles[b_idx], world.circle_mask[b_idx]
    if n > 1:
        others = world.pos[b_idx[:, None], others_index(n, world.device)[i_idx]]  # (M, N-1, 2)
        discs = torch.cat((others, others.new_full((*others.shape[:2], 1), world.robot.radius)),
                          dim=-1)
        circles = torch.cat((circles, discs), dim=1)
        circle_mask = torch.cat((circle_mask, circle_mask.new_ones(discs.shape[:2])), dim=1)
    ranges = cast_rays(world.beam_table, pos, yaw, world.map_size[b_idx], circles, circle_mask,
                       world.boxes[b_idx], world.box_mask[b_idx], world.robot.radius,
                       world.lidar.range_max)[:, 0]
    spec = world.lidar
    valid = (ranges >= spec.range_min) & (ranges <= spec.range_max)
    if spec.noise_std > 0:
        noise = torch.randn(ranges.shape, generator=world.generator, dtype=ranges.dtype,
                            device=world.device)
        ranges = ranges.add_(noise, alpha=spec.noise_std).clamp_(spec.range_min, spec.range_max)
    if spec.dropout > 0:
        keep = torch.rand(ranges.shape, generator=world.generator, dtype=ranges.dtype,
                          device=world.device)
        valid &= keep >= spec.dropout
    return ranges.masked_fill_(~valid, spec.no_return_value)


class FleetEnv:
    """B worlds x N robots with frame stacks, realism and auto-reset; see the module docstring."""

    def __init__(
        self,
        make: ScenarioMaker,
        worlds: int,
        spec: ObservationSpec | None = None,
        robot: RobotSpec | None = None,
        lidar: LidarSpec | None = None,
        seed: int = 0,
        auto_reset: bool = True,
        realism: RealismSettings | None = None,
    ) -> None:
        self.make = make
        self.spec = spec = spec or ObservationSpec()
        self.seed = seed
        self.realism = realism = realism or RealismSettings()
        self.ideal = realism.is_ideal()
        self._episodes = 0
        lidar = lidar or LidarSpec(beams=spec.beams, range_min=spec.range_min,
                                   range_max=spec.range_max)
        if realism.lidar_noise_std > 0 or realism.lidar_dropout > 0:
            lidar = dataclasses.replace(lidar, noise_std=realism.lidar_noise_std,
                                        dropout=realism.lidar_dropout)
        self.steps_per_control = realism.control_period  # physics steps per 0.1 s decision
        dt = 0.1 if self.ideal else realism.physics_dt
        self.world = BatchedWorld(self._new(worlds), robot=robot, lidar=lidar, dt=dt, seed=seed)
        self.auto_reset = auto_reset
        self.stack = self.world.scan()[:, :, None, :].repeat(1, 1, spec.frames, 1)
        if not self.ideal:
            self._init_realism()

    def _new(self, worlds: int) -> Scenario:
        scenario = self.make(worlds, self.seed * 1_000_003 + self._episodes)
        self._episodes += worlds
        if self.steps_per_control != 1 and not self.ideal:
            scenario = dataclasses.replace(scenario, max_steps=scenario.max_steps
                                           * self.steps_per_control)
        return scenario

    @property
    def rows(self) -> int:
        return self.world.batch * self.world.num_robots

    @property
    def physics_dt(self) -> float:
        """[s] the duration of one :meth:`step`."""
        return self.world.dt

    # ------------------------------------------------------------------ realism state
    def _init_realism(self) -> None:
        w = self.world
        b, n = w.batch, w.num_robots
        # A generator of its own, so realism never shifts the lidar noise stream of the world.
        self.rng = torch.Generator(device=w.device)
        self.rng.manual_seed(self.seed * 7919 + 17)
        self.ctrl_phase = torch.zeros((b, n), dtype=torch.int64)
        self.scan_phase = torch.zeros((b, n), dtype=torch.int64)
        self.stack_time = w.pos.new_zeros((b, n, self.spec.frames))  # [s] of each frame's scan
        self.belief_pos, self.belief_yaw = w.pos.clone(), w.yaw.clone()
        self.cmd_hold = w.pos.new_zeros((b, n, 2))
        self.view_pos = w.pos[:, None, :, :].expand(b, n, n, 2).clone()  # receiver, sender
        self.view_vel = w.pos.new_zeros((b, n, n, 2))
        self.view_time = w.pos.new_zeros((b, n, n))  # [s] publication time of the held state
        self._outbox: deque = deque()  # published, not yet delivered (oldest first)
        self._cmd_queue: deque = deque()  # decided, not yet at the wheels (oldest first)
        self._draw_phases(torch.arange(b))

    def _draw_phases(self, worlds: torch.Tensor) -> None:
        r, n = self.realism, self.world.num_robots
        m = worlds.numel()
        if r.async_ticks:
            self.ctrl_phase[worlds] = torch.randint(r.control_period, (m, n), generator=self.rng)
        if r.async_scans:
            self.scan_phase[worlds] = torch.randint(r.scan_period, (m, n), generator=self.rng)

    def _reset_realism(self, worlds: torch.Tensor) -> None:
        """Fresh realism state for the worlds just reset (their step counter is 0)."""
        w = self.world
        self._draw_phases(worlds)
        self.stack_time[worlds] = 0.0
        bp, by = self.belief_pos.clone(), self.belief_yaw.clone()
        bp[worlds], by[worlds] = w.pos[worlds], w.yaw[worlds]
        self.belief_pos, self.belief_yaw = bp, by
        self.cmd_hold[worlds] = 0.0
        n = w.num_robots
        self.view_pos[worlds] = w.pos[worlds][:, None].expand(-1, n, n, 2)
        self.view_vel[worlds] = 0.0
        self.view_time[worlds] = 0.0
        for msg in self._outbox:
            msg[2][worlds] = False
        for queued in self._cmd_queue:
            queued[1][worlds] = False

    def time_s(self) -> torch.Tensor:
        """(B,) simulated time since each world's reset [s]."""
        return self.world.steps.to(self.world.dtype) * self.world.dt

    def due(self) -> torch.Tensor:
        """(B, N) bool: robots whose control tick is this physics step (any status)."""
        if self.ideal:
            return torch.ones_like(self.world.status, dtype=torch.bool)
        t = self.world.steps[:, None]
        return torch.remainder(t - self.ctrl_phase, self.realism.control_period) == 0

    def belief_pose(self) -> torch.Tensor:
        """(B, N, 3) the pose each robot believes it has (the truth when ideal)."""
        if self.ideal:
            return self.world.pose
        return torch.cat((self.belief_pos, self.belief_yaw[..., None]), dim=-1)

    def neighbour_view(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """
        Return what each robot knows of the others (receiver, sender).

        :return: ``pos`` (B, N, N, 2) [m], ``vel`` (B, N, N, 2) world frame [m/s] and
            ``valid`` (B, N, N) (never itself; only states within the timeout).
        """
        w = self.world
        n = w.num_robots
        if self.ideal:
            v = w.vel[..., 0]
            vel = torch.stack((v * torch.cos(w.yaw), v * torch.sin(w.yaw)), dim=-1)
            eye = torch.eye(n, dtype=torch.bool)
            return (w.pos[:, None].expand(-1, n, n, 2), vel[:, None].expand(-1, n, n, 2),
                    ~eye.expand(w.batch, n, n))
        age = self.time_s()[:, None, None] - self.view_time
        eye = torch.eye(n, dtype=torch.bool)
        valid = (age <= self.realism.neighbour_timeout_s + 1e-9) & ~eye
        return self.view_pos, self.view_vel, valid

    # ------------------------------------------------------------------ observations
    def observe(self) -> ObservationBatch:
        """Observations of every robot, (B*N) rows."""
        w, s = self.world, self.spec
        b, n = w.batch, w.num_robots
        if self.ideal:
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
        return self._observe_rows(torch.arange(b * n))

    def _observe_rows(self, idx: torch.Tensor) -> ObservationBatch:
        w, s = self.world, self.spec
        b, n = w.batch, w.num_robots
        pos, vel, valid = self.neighbour_view()
        return build_observation(
            self.stack.reshape(b * n, s.frames, s.beams)[idx],
            self.belief_pose().reshape(b * n, 3)[idx],
            w.vel.reshape(b * n, 2)[idx],
            w.goal.reshape(b * n, 2)[idx],
            pos.reshape(b * n, n, 2)[idx],
            vel.reshape(b * n, n, 2)[idx],
            valid.reshape(b * n, n)[idx],
            s,
        )

    def observe_active(self) -> tuple[ObservationBatch, torch.Tensor, int]:
        """
        Observations of the robots that decide now: ACTIVE and (with realism) at their tick.

        :return: the observations (None when no robot decides), their row indices and the
            total row count B*N.
        """
        deciding = (self.world.status == ACTIVE) & self.due()
        idx = deciding.reshape(-1).nonzero().squeeze(-1)
        if not idx.numel():
            return None, idx, deciding.numel()
        if self.ideal:
            return self.observe().index(idx), idx, deciding.numel()
        return self._observe_rows(idx), idx, deciding.numel()

    # ------------------------------------------------------------------ stepping
    def step(self, cmd: torch.Tensor) -> dict[str, torch.Tensor]:
        """
        Apply (B*N, 2) commands; returns flat (B*N,) masks and ``world_done`` (B,).

        With realism, only the rows of robots at their tick are read (the rest hold), and one
        call is one physics step. With auto-reset, worlds that finished are replaced after the
        masks are computed, so the next :meth:`observe` shows the new episodes.
        """
        if not self.ideal:
            return self._step_realism(cmd)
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

    def _publish_and_deliver(self, due: torch.Tensor) -> None:
        """
        Robots at their tick publish their belief state; deliver what is due now.

        Called at the end of a physics step, so a state published at time t with no delay is
        seen by every robot deciding at t.
        """
        r, w = self.realism, self.world
        v = w.vel[..., 0]
        vel = torch.stack((v * torch.cos(self.belief_yaw), v * torch.sin(self.belief_yaw)), -1)
        self._outbox.append((self.belief_pos.clone(), vel, due.clone(), self.time_s().clone()))
        while len(self._outbox) > r.delay_steps:
            pos, vel, sent, stamp = self._outbox.popleft()
            b, n = sent.shape
            got = sent[:, None, :].expand(b, n, n)
            if r.neighbour_loss > 0:
                got = got & (torch.rand((b, n, n), generator=self.rng, dtype=w.dtype)
                             >= r.neighbour_loss)
            self.view_pos = torch.where(got[..., None], pos[:, None], self.view_pos)
            self.view_vel = torch.where(got[..., None], vel[:, None], self.view_vel)
            self.view_time = torch.where(got, stamp[:, None, None], self.view_time)

    def _odometry(self, pos0: torch.Tensor, yaw0: torch.Tensor) -> None:
        """Move the belief by the true increment of this step, with odometry noise."""
        r, w = self.realism, self.world
        if not r.odometry_noise:
            self.belief_pos, self.belief_yaw = w.pos, w.yaw
            return
        ds = torch.linalg.vector_norm(w.pos - pos0, dim=-1)
        dth = wrap_angle(w.yaw - yaw0)
        noise = torch.randn((2, *ds.shape), generator=self.rng, dtype=w.dtype)
        ds_n = ds + r.odom_trans_noise * ds.sqrt() * noise[0]
        dth_n = dth + torch.sqrt(r.odom_rot_noise ** 2 * dth.abs()
                                 + r.odom_rot_per_m_noise ** 2 * ds) * noise[1]
        # The true chord leaves along the mid-step heading; the belief does the same in its frame.
        chord_dir = torch.atan2(w.pos[..., 1] - pos0[..., 1], w.pos[..., 0] - pos0[..., 0])
        rel = torch.where(ds > 0, wrap_angle(chord_dir - yaw0), torch.zeros_like(ds))
        heading = self.belief_yaw + rel + (dth_n - dth) / 2
        step = torch.stack((ds_n * torch.cos(heading), ds_n * torch.sin(heading)), dim=-1)
        self.belief_pos = self.belief_pos + step
        self.belief_yaw = wrap_angle(self.belief_yaw + dth_n)

    def _arrive_on_belief(self, info: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """
        Mark as arrived the robots that believe they are within the goal tolerance.

        That is what a real robot reports (and where its navigator stops); judged on the truth
        alone, a robot whose odometry drifted a centimetre would stop 0.201 m from its goal and
        time out. Collisions stay judged on the truth (:meth:`BatchedWorld.step`).
        """
        w = self.world
        b, n = w.status.shape
        believed = torch.linalg.vector_norm(w.goal - self.belief_pos, dim=-1)
        arrive = (w.status == ACTIVE) & (believed < w.goal_tolerance)
        if not bool(arrive.any()):
            return info
        w.status = w.status.masked_fill(arrive, REACHED)
        w.steps_to_finish = torch.where(arrive, w.steps[:, None].expand(b, n), w.steps_to_finish)
        w.vel = w.vel * ~arrive[..., None]
        return {**info, 'newly_reached': info['newly_reached'] | arrive}

    def _step_realism(self, cmd: torch.Tensor) -> dict[str, torch.Tensor]:
        r, w, s = self.realism, self.world, self.spec
        b, n = w.batch, w.num_robots
        deciding = self.due() & (w.status == ACTIVE)
        # Commands: decided now, at the wheels latency_steps later (held in between).
        self._cmd_queue.append((cmd.reshape(b, n, 2).to(w.dtype), deciding))
        while len(self._cmd_queue) > r.latency_steps:
            new, mask = self._cmd_queue.popleft()
            self.cmd_hold = torch.where(mask[..., None], new, self.cmd_hold)
        pos0, yaw0 = w.pos, w.yaw
        info = w.step(self.cmd_hold)
        self._odometry(pos0, yaw0)
        if r.odometry_noise:
            info = self._arrive_on_belief(info)
        flat = {k: v.reshape(b * n) for k, v in info.items()}
        flat['done'] = flat['was_active'] & (w.status != ACTIVE).reshape(b * n)
        world_done = w.done()
        flat['world_done'] = world_done
        reset = (world_done.nonzero().squeeze(-1) if self.auto_reset
                 else torch.zeros(0, dtype=torch.int64))
        if reset.numel():
            w.reset_worlds(reset, self._new(reset.numel()))
            self._reset_realism(reset)
        # Scans: the robots whose scan arrives now (and every robot of a fresh episode).
        t = w.steps[:, None]
        scanning = torch.remainder(t - self.scan_phase, r.scan_period) == 0
        fresh = torch.zeros(b, dtype=torch.bool)
        fresh[reset] = True
        scanning = (scanning & ~world_done[:, None]) | fresh[:, None]
        rows = scanning.reshape(-1).nonzero().squeeze(-1)
        if rows.numel():
            scan = cast_subset(w, rows)
            flat_stack = self.stack.reshape(b * n, s.frames, s.beams)
            flat_time = self.stack_time.reshape(b * n, s.frames)
            now = self.time_s()[:, None].expand(b, n).reshape(-1)[rows]
            old = flat_stack[rows]
            new_stack = torch.cat((old[:, 1:], scan[:, None]), dim=1)
            new_time = torch.cat((flat_time[rows][:, 1:], now[:, None]), dim=1)
            is_fresh = fresh[:, None].expand(b, n).reshape(-1)[rows]
            if is_fresh.any():
                new_stack[is_fresh] = scan[is_fresh][:, None].expand(-1, s.frames, -1)
                new_time[is_fresh] = now[is_fresh][:, None].expand(-1, s.frames)
            flat_stack = flat_stack.clone()
            flat_stack[rows] = new_stack
            flat_time = flat_time.clone()
            flat_time[rows] = new_time
            self.stack = flat_stack.view(b, n, s.frames, s.beams)
            self.stack_time = flat_time.view(b, n, s.frames)
        # The robots whose tick is now publish the state they will decide from; delivery of
        # what is due now (with no delay: these very states, before anyone decides).
        self._publish_and_deliver(self.due())
        return flat
