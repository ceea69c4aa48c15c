"""
Artificial potential field on the generated path (Section 4.3, Eq. 9-10).

Each path point q is pushed away from every obstacle point O within ``R_safe`` by the repulsive
force of Eq. 10,

    f_rep(O) = k_rep (1/d - 1/R_safe) (1/d^2) dd/dq,   d = ||q - O||_2 <= R_safe,

the gradient of the repulsive potential U_rep = 1/2 k_rep (1/d - 1/R_safe)^2 of Eq. 9 (with the
sign that points away from O). The displacement of a point is the sum of the forces of all
obstacles (``k_rep`` has units of m^3 so that the displacement is in metres). Neighbour robots
are discs: their distance is measured to the disc (centre distance minus ``margin``). The
displacement of each point is capped at ``max_shift`` so that a point that lands on an obstacle
does not fly off to infinity.

Added term (not in the paper), off with ``tangential = 0``: the displacement ``f`` of each point
gets ``tangential`` times its clockwise perpendicular ``(f_y, -f_x)`` before the cap, so an
obstacle straight ahead pushes the path back and to the left. Every robot turns the same way,
which breaks the symmetric standoffs of crowds (two robots head-on pass each other, neither
waits for the other) the way the tangential term of the classic APF baseline does.

Added term (not in the paper), off with ``goal_radius = 0``: the displacement of a point
``rho_g`` from the goal is scaled by ``min(1, rho_g / goal_radius)^2``, the goal-distance factor
of Ge and Cui's repulsive potential for "goals non-reachable with obstacles nearby" (GNRON;
Robotics and Autonomous Systems 2000). Without it a neighbour parked beside a robot's goal
pushes the path's end off the goal for ever, and with the clockwise term the robot circles that
neighbour until it times out. Near its goal the path is left to the refinement, which keeps
``d_safe`` from every point whatever the APF did.

Added term (not in the paper), off with ``predict_s = 0``: a neighbour pushes each path point
from where it will be when the robot gets there, not from where it is. The path point ``i`` is
reached after ``t_i = min(s_i / v_max, predict_s)`` (``s_i`` its arc length from the robot,
``v_max`` the robot's top speed), and a neighbour moving at ``v`` (its fleet state) is taken at
``p + t_i v``; so are the scan points that lie on its body (within its radius plus
:data:`BODY_TOLERANCE` of its reported centre: the LiDAR sees the neighbour too). The paper's
static field pushes a robot off every neighbour it passes, also the ones crossing away from its
way, which in a crowd bends every path (random 80: 13 % extra distance against ORCA's -1 %); a
velocity-aware field is what the velocity obstacles of ORCA give that method. Walls and other
scan points stay where they are; the refinement and the follower keep ``d_safe`` from where
everything is now.
"""

from __future__ import annotations

import torch

from gnn_rl_nav.core.settings import BODY_TOLERANCE, PREDICT_MAX_SPEED


def repulsion(
    path: torch.Tensor,
    obstacles: torch.Tensor,
    mask: torch.Tensor,
    k_rep: torch.Tensor,
    r_safe: float,
    margin: torch.Tensor | None = None,
    min_distance: float = 0.02,
    moved: torch.Tensor | None = None,
) -> torch.Tensor:
    """
    Sum of the repulsive forces of Eq. 10 on every path point.

    :param path: (B, n, 2) path points, robot frame [m].
    :param obstacles: (B, M, 2) obstacle points, robot frame [m].
    :param mask: (B, M) bool, True for real obstacle points.
    :param k_rep: (B,) repulsion coefficients [m^3].
    :param r_safe: R_safe [m]; obstacles farther away exert no force.
    :param margin: optional (B, M) [m] subtracted from the distance (disc obstacles).
    :param min_distance: [m] distances are clamped to at least this (the force is singular at 0).
    :param moved: optional (B, n, M, 2) [m] how far each obstacle has moved by the time the
        robot reaches each path point (``predict_s``), added to ``obstacles``.
    :return: (B, n, 2) displacement [m].
    """
    diff = path[:, :, None, :] - obstacles[:, None, :, :]  # (B, n, M, 2) = q - O
    if moved is not None:
        diff = diff - moved
    centre = torch.linalg.vector_norm(diff, dim=-1)  # (B, n, M)
    d = centre if margin is None else centre - margin[:, None, :]
    d = d.clamp_min(min_distance)
    active = mask[:, None, :] & (d <= r_safe)
    # |f| = k (1/d - 1/R) / d^2 (Eq. 10); dd/dq = (q - O) / ||q - O||.
    mag = torch.where(active, (1.0 / d - 1.0 / r_safe) / d.square(), torch.zeros_like(d))
    unit = diff / centre.clamp_min(1e-9)[..., None]
    return k_rep[:, None, None] * (mag[..., None] * unit).sum(dim=2)


def obstacle_velocities(points: torch.Tensor, mask: torch.Tensor, nbr: torch.Tensor,
                        nbr_mask: torch.Tensor, radius: float) -> torch.Tensor:
    """
    Velocity of every obstacle point for ``predict_s`` (module doc), robot frame [m/s].

    :param points: (B, S + K, 2) scan points then the K neighbour centres (the layout of
        ``Navigator.obstacles``) [m].
    :param mask: (B, S + K) bool, real points.
    :param nbr: (B, K, 4) neighbours (x, y [m], vx, vy [m/s]), robot frame.
    :param nbr_mask: (B, K) bool.
    :param radius: [m] the neighbours' radius.
    :return: (B, S + K, 2): a neighbour's velocity (its speed cut to ``PREDICT_MAX_SPEED``) for
        its centre and for the scan points on its body (the nearest neighbour within ``radius +
        BODY_TOLERANCE``), zero elsewhere.
    """
    k = nbr.shape[1]
    s = points.shape[1] - k
    vel = nbr[..., 2:4]
    speed = torch.linalg.vector_norm(vel, dim=-1, keepdim=True)
    vel = vel * (PREDICT_MAX_SPEED / speed.clamp_min(PREDICT_MAX_SPEED))
    vel = torch.where(nbr_mask[..., None], vel, torch.zeros_like(vel))
    if k == 0 or s == 0:
        return torch.cat((torch.zeros_like(points[:, :s]), vel), 1)
    d = torch.linalg.vector_norm(points[:, :s, None, :] - nbr[:, None, :, :2], dim=-1)
    d = torch.where(nbr_mask[:, None, :], d, torch.full_like(d, float('inf')))
    nearest, idx = d.min(dim=2)  # (B, S)
    body = (nearest <= radius + BODY_TOLERANCE) & mask[:, :s]
    scan_vel = vel.gather(1, idx[..., None].expand(-1, -1, 2))
    return torch.cat((torch.where(body[..., None], scan_vel, torch.zeros_like(scan_vel)), vel), 1)


def arrival_times(path: torch.Tensor, v_max: float, horizon: float) -> torch.Tensor:
    """(B, n) [s] when the robot reaches each path point at ``v_max``, capped at ``horizon``."""
    step = torch.diff(path, dim=1, prepend=torch.zeros_like(path[:, :1]))
    return (torch.linalg.vector_norm(step, dim=-1).cumsum(1) / v_max).clamp(max=horizon)


def apply_apf(
    path: torch.Tensor,
    obstacles: torch.Tensor,
    mask: torch.Tensor,
    k_rep: torch.Tensor,
    r_safe: float,
    margin: torch.Tensor | None = None,
    max_shift: float = 0.3,
    tangential: float = 0.0,
    goal: torch.Tensor | None = None,
    goal_radius: float = 0.0,
    velocities: torch.Tensor | None = None,
    v_max: float = 0.22,
    predict_s: float = 0.0,
) -> torch.Tensor:
    """
    Adjust the path by the APF: ``q + clip(f + tangential (f_y, -f_x), max_shift)``, f = sum f_rep.

    :param max_shift: [m] cap on the displacement of each point.
    :param tangential: [-] weight of the clockwise perpendicular of the displacement (module doc).
    :param goal: (B, 2) robot-frame goal [m], for ``goal_radius``.
    :param goal_radius: [m] > 0: ``f`` of a point within this of the goal is scaled by
        ``(rho_g / goal_radius)^2`` (module doc); 0 or no goal: off.
    :param velocities: (B, M, 2) obstacle velocities [m/s] (:func:`obstacle_velocities`), for
        ``predict_s``.
    :param v_max: [m/s] the robot's top speed, for ``predict_s``.
    :param predict_s: [s] > 0: each obstacle pushes each point from where it will be when the
        robot reaches the point, up to this far ahead (module doc); 0 or no velocities: off.
    :return: (B, n, 2) adjusted path [m].
    """
    moved = None
    if predict_s > 0.0 and velocities is not None:
        moved = (arrival_times(path, v_max, predict_s)[:, :, None, None]
                 * velocities[:, None, :, :])
    shift = repulsion(path, obstacles, mask, k_rep, r_safe, margin, moved=moved)
    if goal_radius > 0.0 and goal is not None:
        rho = torch.linalg.vector_norm(path - goal[:, None, :], dim=-1, keepdim=True)
        shift = shift * (rho / goal_radius).clamp(max=1.0).square()
    if tangential:
        shift = shift + tangential * torch.stack((shift[..., 1], -shift[..., 0]), dim=-1)
    norm = torch.linalg.vector_norm(shift, dim=-1, keepdim=True)
    shift = shift * (max_shift / norm.clamp_min(max_shift)).clamp(max=1.0)
    return path + shift
