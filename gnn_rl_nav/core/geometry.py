"""
Frames, polar paths and distances shared by the core, the simulator and the trainer.

Conventions (used everywhere in the package):

* world frame: x, y [m], yaw [rad] counter-clockwise from +x;
* robot frame: x forward, y to the left, origin at the robot's centre;
* a path is ``n`` points in the robot frame, shape ``(..., n, 2)`` [m]; in polar form each point
  ``q_i = (rho_i, phi_i)`` is relative to the previous one (Section 3.1, Fig. 2): ``rho_i`` [m] is
  the step length and ``phi_i`` [rad] the turn relative to the previous step's heading, the first
  step starting at the origin with heading 0 (the robot's heading).

All functions are pure and batched over any leading dimensions; torch in, torch out.
"""

from __future__ import annotations

import math

import torch

TWO_PI = 2.0 * math.pi


def wrap_angle(a: torch.Tensor) -> torch.Tensor:
    """Wrap angles to [-pi, pi) [rad]."""
    return torch.remainder(a + math.pi, TWO_PI) - math.pi


def world_to_robot(points: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """
    Express world points in a robot's frame.

    :param points: (..., M, 2) world positions [m].
    :param pose: (..., 3) robot pose (x [m], y [m], yaw [rad]).
    :return: (..., M, 2) positions in the robot frame [m].
    """
    c = torch.cos(pose[..., 2]).unsqueeze(-1)
    s = torch.sin(pose[..., 2]).unsqueeze(-1)
    d = points - pose[..., None, :2]
    return torch.stack((c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]), dim=-1)


def robot_to_world(points: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`world_to_robot`: (..., M, 2) robot-frame points -> world [m]."""
    c = torch.cos(pose[..., 2]).unsqueeze(-1)
    s = torch.sin(pose[..., 2]).unsqueeze(-1)
    x = c * points[..., 0] - s * points[..., 1] + pose[..., None, 0]
    y = s * points[..., 0] + c * points[..., 1] + pose[..., None, 1]
    return torch.stack((x, y), dim=-1)


def rotate_vectors(vec: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rotate (..., M, 2) vectors by (...,) angles [rad] counter-clockwise."""
    c = torch.cos(angle).unsqueeze(-1)
    s = torch.sin(angle).unsqueeze(-1)
    return torch.stack((c * vec[..., 0] - s * vec[..., 1], s * vec[..., 0] + c * vec[..., 1]), -1)


def polar_to_path(rho: torch.Tensor, phi: torch.Tensor) -> torch.Tensor:
    """
    Chain relative polar steps into Cartesian path points (Section 3.1).

    :param rho: (..., n) step lengths [m].
    :param phi: (..., n) turns relative to the previous step's heading [rad].
    :return: (..., n, 2) points in the robot frame [m].
    """
    heading = torch.cumsum(phi, dim=-1)
    steps = torch.stack((rho * torch.cos(heading), rho * torch.sin(heading)), dim=-1)
    return torch.cumsum(steps, dim=-2)


def path_to_polar(path: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Inverse of :func:`polar_to_path`: (..., n, 2) points -> (rho, phi), each (..., n)."""
    prev = torch.cat((torch.zeros_like(path[..., :1, :]), path[..., :-1, :]), dim=-2)
    steps = path - prev
    rho = torch.linalg.vector_norm(steps, dim=-1)
    heading = torch.atan2(steps[..., 1], steps[..., 0])
    prev_heading = torch.cat((torch.zeros_like(heading[..., :1]), heading[..., :-1]), dim=-1)
    return rho, wrap_angle(heading - prev_heading)


def path_segments(path: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """
    Segments of a path that starts at the robot: origin->q1, q1->q2, ...

    :param path: (..., n, 2) [m].
    :return: (start, end), each (..., n, 2) [m].
    """
    start = torch.cat((torch.zeros_like(path[..., :1, :]), path[..., :-1, :]), dim=-2)
    return start, path


def point_segment_distance(
    points: torch.Tensor, seg_a: torch.Tensor, seg_b: torch.Tensor
) -> torch.Tensor:
    """
    Euclidean distance from every point to every segment.

    :param points: (..., M, 2) [m].
    :param seg_a: (..., S, 2) segment starts [m].
    :param seg_b: (..., S, 2) segment ends [m].
    :return: (..., S, M) distances [m].
    """
    ab = (seg_b - seg_a).unsqueeze(-2)  # (..., S, 1, 2)
    ap = points.unsqueeze(-3) - seg_a.unsqueeze(-2)  # (..., S, M, 2)
    denom = (ab * ab).sum(-1).clamp_min(1e-12)
    t = ((ap * ab).sum(-1) / denom).clamp(0.0, 1.0)
    closest = ap - t.unsqueeze(-1) * ab
    return torch.linalg.vector_norm(closest, dim=-1)


def path_clearance(path: torch.Tensor, points: torch.Tensor, mask: torch.Tensor | None = None):
    """
    Smallest distance between a path (from the origin) and a set of obstacle points.

    :param path: (..., n, 2) robot-frame path [m].
    :param points: (..., M, 2) robot-frame obstacle points [m].
    :param mask: optional (..., M) bool, True where the point is real.
    :return: (...,) minimum distance [m] (``inf`` when no point is real).
    """
    a, b = path_segments(path)
    d = point_segment_distance(points, a, b)  # (..., n, M)
    if mask is not None:
        d = d.masked_fill(~mask.unsqueeze(-2), float('inf'))
    if d.shape[-1] == 0:
        return torch.full(d.shape[:-2], float('inf'), dtype=path.dtype, device=path.device)
    return d.amin(dim=(-2, -1))
