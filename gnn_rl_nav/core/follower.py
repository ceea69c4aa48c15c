"""
Path follower: a robot-frame path -> (v, w) within the Turtlebot3's limits.

Pure pursuit on the path polyline (which starts at the robot): the target is the point at arc
length ``lookahead`` along the path (its end if the path is shorter). The heading error
``alpha`` to the target sets ``w = clip(k_heading * alpha, +-max_ang_vel)``; the speed is
``max_lin_vel * max(cos alpha, 0)^2``, scaled down when the path is shorter than ``lookahead``
(a short path is the policy's way to slow down) so the robot turns in place toward a target
behind it. Batched over robots; never reverses.

Behind the refinement the follower also gets the obstacle points. A robot already inside its
required clearance (the refinement lets the path's first segment come as close as the robot
already is, so that it can leave) could still creep nearer: the pure-pursuit arc starts along
the heading, not along that segment. :func:`creep_guard` cuts the forward speed until the arc
of the next ``guard_horizon`` seconds keeps the worst clearance where it is; the robot turns
first (not in the paper). A robot the guard holds, or whose path the refinement could not make
safe, leaves by :func:`escape`: it turns away from its nearest points and drives out once its
arc gains clearance (turning toward the path's first point instead deadlocks at a door's
corner, where the policy's path swings from side to side as the robot turns).
"""

from __future__ import annotations

import math

import torch

from gnn_rl_nav.core.settings import (
    ESCAPE_BAND,
    FollowerSettings,  # noqa: F401 - defined there
    GUARD_FRACTIONS,
    GUARD_TOLERANCE,
)


def points_along(path: torch.Tensor, lookaheads: list[float]) -> tuple[torch.Tensor, torch.Tensor]:
    """
    Find the points at the arc lengths ``lookaheads`` along origin->q1->...->qn.

    :param path: (B, n, 2) [m].
    :return: points (B, K, 2) [m] (a path shorter than a lookahead gives its end) and the total
        path length (B,) [m].
    """
    pts = torch.cat((torch.zeros_like(path[:, :1]), path), dim=1)  # (B, n+1, 2)
    seg = pts[:, 1:] - pts[:, :-1]
    seg_len = torch.linalg.vector_norm(seg, dim=-1)  # (B, n)
    cum = torch.cumsum(seg_len, dim=1)
    total = cum[:, -1]
    ahead = torch.tensor(lookaheads, dtype=path.dtype, device=path.device)
    s = torch.minimum(ahead[None, :], total[:, None])  # (B, K)
    # First segment whose cumulative length reaches s.
    idx = torch.searchsorted(cum.contiguous(), s.contiguous()).clamp(max=path.shape[1] - 1)
    start = pts.gather(1, idx[..., None].expand(-1, -1, 2))  # (B, K, 2)
    before = torch.where(idx > 0, cum.gather(1, (idx - 1).clamp_min(0)), torch.zeros_like(s))
    length = seg_len.gather(1, idx)
    t = ((s - before) / length.clamp_min(1e-9)).clamp(0.0, 1.0)
    direction = seg.gather(1, idx[..., None].expand(-1, -1, 2))
    return start + t[..., None] * direction, total


def lookahead_point(path: torch.Tensor, lookahead: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Return the point (B, 2) [m] at arc length ``lookahead`` and the path length (B,) [m]."""
    along, total = points_along(path, [lookahead])
    return along[:, 0], total


def chord_clearance(target: torch.Tensor, points: torch.Tensor, mask: torch.Tensor,
                    required: torch.Tensor) -> torch.Tensor:
    """
    Smallest clearance slack of the chords origin -> ``target`` [m].

    ``min_m (distance of point m to the segment - required_m)`` over the real points (``mask``),
    +inf without any; ``target`` (B, 2) -> (B,) or (B, K, 2) -> (B, K), ``points`` (B, M, 2)
    [m], ``required`` (B, M) [m].
    """
    if target.dim() == 2:
        return chord_clearance(target[:, None], points, mask, required)[:, 0]
    if points.shape[1] == 0:
        return torch.full(target.shape[:2], math.inf, dtype=target.dtype)
    len2 = (target * target).sum(-1, keepdim=True).clamp_min(1e-12)  # (B, K, 1)
    t = ((points[:, None] * target[:, :, None]).sum(-1) / len2).clamp(0.0, 1.0)  # (B, K, M)
    gap = torch.linalg.vector_norm(points[:, None] - t[..., None] * target[:, :, None],
                                   dim=-1) - required[:, None]
    return torch.where(mask[:, None], gap, torch.full_like(gap, math.inf)).amin(-1)


def pursued_point(path: torch.Tensor, settings: FollowerSettings,
                  obstacles: tuple | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """
    Return the point the follower steers at (B, 2) [m] and the path's length (B,) [m].

    The point at ``lookahead`` along the path; with ``max_lookahead`` longer and ``obstacles``
    = (points (B, M, 2), mask (B, M), required clearance (B, M)) given, the farthest of
    :meth:`FollowerSettings.lookaheads` whose straight chord from the robot keeps the required
    clearance from every point (a robot steering straight at it stays as clear as the path
    must; pure pursuit at 0.3 m follows every tick's bend of the path, a wiggle the chord
    smooths out). The candidates and their chords in one batched pass (no loop over them).
    """
    longer = settings.lookaheads() if obstacles is not None else []
    along, total = points_along(path, longer + [settings.lookahead])  # farthest first, base last
    if not longer:
        return along[:, 0], total
    points, mask, required = obstacles
    clear = chord_clearance(along[:, :-1], points, mask, required) >= 0.0  # (B, K)
    first = clear.to(torch.int8).argmax(1)  # the farthest clear one of a row
    chosen = along.gather(1, first[:, None, None].expand(-1, 1, 2))[:, 0]
    return torch.where(clear.any(1)[:, None], chosen, along[:, -1]), total


def arc_positions(v: torch.Tensor, w: torch.Tensor, times: list[float]) -> torch.Tensor:
    """
    Robot-frame positions (..., T, 2) [m] after driving (v [m/s], w [rad/s]) for ``times`` [s].

    The exact unicycle arc from the origin along +x: the chord v t sinc(w t / 2) along the
    mid-arc heading w t / 2 (the simulator's step, sim/world.py).
    """
    t = torch.tensor(times, dtype=v.dtype, device=v.device)
    half = 0.5 * w[..., None] * t
    chord = v[..., None] * t * torch.sinc(half / math.pi)
    return torch.stack((chord * torch.cos(half), chord * torch.sin(half)), dim=-1)


def worst_slack(points: torch.Tensor, mask: torch.Tensor, required: torch.Tensor) -> torch.Tensor:
    """Return ``min_m (||p_m|| - required_m)`` (B,) over the real points [m] (+inf without)."""
    if points.shape[1] == 0:
        return torch.full(points.shape[:1], math.inf, dtype=points.dtype, device=points.device)
    far = torch.full_like(required, math.inf)
    return torch.where(mask, torch.linalg.vector_norm(points, dim=-1) - required, far).amin(-1)


def creep_guard(cmd: torch.Tensor, points: torch.Tensor, mask: torch.Tensor,
                required: torch.Tensor, horizon: float) -> tuple[torch.Tensor, torch.Tensor]:
    """
    Cut the forward speed of robots inside their required clearance that would creep nearer.

    A row whose worst slack ``min_m (||p_m|| - required_m)`` is negative keeps the largest of
    :data:`GUARD_FRACTIONS` of its speed whose arc (at half and all of ``horizon`` [s]) keeps that
    worst slack (within :data:`GUARD_TOLERANCE`), else 0. ``blocked``: inside and no forward
    speed left (refused, or none asked for); it may only turn in place, which moves a disc
    robot nowhere. Other rows are unchanged.

    :param cmd: (B, 2) (v [m/s], w [rad/s]); ``points`` (B, M, 2) [m], ``mask`` (B, M),
        ``required`` (B, M) [m] as for :func:`chord_clearance`.
    :return: (B, 2) the guarded commands (the turn as given) and ``blocked`` (B,).
    """
    blocked = torch.zeros(cmd.shape[0], dtype=torch.bool, device=cmd.device)
    if horizon <= 0 or points.shape[1] == 0:
        return cmd, blocked
    now = worst_slack(points, mask, required)
    inside = now < 0.0  # (B,)
    if not bool(inside.any()):
        return cmd, blocked
    fractions = torch.tensor(GUARD_FRACTIONS, dtype=cmd.dtype, device=cmd.device)
    v = cmd[:, 0:1] * fractions  # (B, F)
    ends = arc_positions(v, cmd[:, 1:2].expand_as(v), [0.5 * horizon, horizon])  # (B, F, T, 2)
    gap = torch.linalg.vector_norm(points[:, None, None] - ends[:, :, :, None], dim=-1)
    after = torch.where(mask[:, None, None], gap - required[:, None, None], math.inf)
    keeps = after.amin(-1).amin(-1) >= (now - GUARD_TOLERANCE)[:, None]  # (B, F)
    first = keeps.to(torch.int8).argmax(1)  # the fastest that keeps it
    chosen = torch.where(keeps.any(1), v.gather(1, first[:, None])[:, 0], torch.zeros_like(now))
    guarded = cmd.clone()
    guarded[:, 0] = torch.where(inside, chosen, cmd[:, 0])
    return guarded, inside & (guarded[:, 0] <= 0.0)


def escape(points: torch.Tensor, mask: torch.Tensor, required: torch.Tensor,
           settings: FollowerSettings) -> tuple[torch.Tensor, torch.Tensor]:
    """
    Command (B, 2) that leads a robot inside its required clearance out of it, and ``valid`` (B,).

    The way out points away from the points within :data:`ESCAPE_BAND` of the worst slack,
    ``e = -sum_m w_m p_m / ||p_m||`` with ``w_m = 1 - (slack_m - worst) / band`` (the worst
    weighs 1): fixed in the world while the robot turns in place. The robot turns toward ``e``
    (``w = k_heading * angle(e)``) and drives at ``max_lin_vel cos^2`` of that angle, as far as
    :func:`creep_guard` lets it. ``valid`` is false outside the clearance, without points, and
    where the near points surround the robot (``||e|| < sum_m w_m / 2``: no side is out).
    """
    zero = torch.zeros(points.shape[0], 2, dtype=points.dtype, device=points.device)
    none = torch.zeros(points.shape[0], dtype=torch.bool, device=points.device)
    if points.shape[1] == 0:
        return zero, none
    dist = torch.linalg.vector_norm(points, dim=-1)  # (B, M)
    slack = torch.where(mask, dist - required, torch.full_like(dist, math.inf))
    now = slack.amin(-1)  # (B,)
    weight = (1.0 - (slack - now[:, None]) / ESCAPE_BAND).clamp(0.0, 1.0)
    weight = torch.where(mask & torch.isfinite(slack), weight, torch.zeros_like(weight))
    away = -(weight[..., None] * points / dist.clamp_min(1e-9)[..., None]).sum(1)  # (B, 2)
    valid = (now < 0.0) & (torch.linalg.vector_norm(away, dim=-1) >= 0.5 * weight.sum(-1))
    alpha = torch.atan2(away[:, 1], away[:, 0])
    w = (settings.k_heading * alpha).clamp(-settings.max_ang_vel, settings.max_ang_vel)
    v = settings.max_lin_vel * torch.cos(alpha).clamp_min(0.0).square()
    cmd, _ = creep_guard(torch.stack((v, w), dim=-1), points, mask, required,
                         settings.guard_horizon)
    return torch.where(valid[:, None], cmd, zero), valid


def follow(path: torch.Tensor, settings: FollowerSettings = FollowerSettings(),
           obstacles: tuple | None = None, stopped: torch.Tensor | None = None) -> torch.Tensor:
    """
    (B, n, 2) robot-frame path -> (B, 2) command (v [m/s], w [rad/s]).

    :param obstacles: (points, mask, required clearance) for :func:`pursued_point`'s longer
        lookahead, :func:`creep_guard` and :func:`escape`; None: the point at ``lookahead``, no
        guard.
    :param stopped: (B,) rows whose path may not be driven (the refinement failed): no forward
        speed along it, the turn toward it; with ``obstacles`` and the guard on, such a row
        inside its clearance leaves by :func:`escape` instead.
    """
    target, total = pursued_point(path, settings, obstacles)
    alpha = torch.atan2(target[:, 1], target[:, 0])
    alpha = torch.where(total > 1e-6, alpha, torch.zeros_like(alpha))
    w = (settings.k_heading * alpha).clamp(-settings.max_ang_vel, settings.max_ang_vel)
    speed_scale = (total / settings.lookahead).clamp(0.0, 1.0)
    v = settings.max_lin_vel * torch.cos(alpha).clamp_min(0.0).square() * speed_scale
    cmd = torch.stack((v, w), dim=-1)
    if stopped is not None:
        cmd[stopped, 0] = 0.0  # turn in place only: always collision-free for a disc robot
    if obstacles is None:
        return cmd
    cmd, blocked = creep_guard(cmd, *obstacles, settings.guard_horizon)
    if bool(blocked.any()):  # inside its clearance and not driving: held, path behind, stopped
        # a robot that may not drive leaves its nearest points; where no side is out it turns to
        # the path's first point, which the refinement keeps from coming nearer
        out, valid = escape(*obstacles, settings)
        first = torch.atan2(path[:, 0, 1], path[:, 0, 0])
        turn = (settings.k_heading * first).clamp(-settings.max_ang_vel, settings.max_ang_vel)
        cmd[:, 1] = torch.where(blocked, turn, cmd[:, 1])
        cmd = torch.where((blocked & valid)[:, None], out, cmd)
    return cmd
