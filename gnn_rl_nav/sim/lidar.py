"""
Vectorised 2-D lidar: rays against discs, axis-aligned boxes and the map walls.

Every robot casts ``beams`` rays; beam ``k`` leaves the robot's centre at ``2*pi*k/beams`` [rad]
counter-clockwise from its heading (index 0 straight ahead, ``docs/design.md``). A ray reports the
distance [m] to the first surface it meets:

* circles (static obstacles) and the *other* robots are discs; ray-disc intersection;
* boxes ``(xmin, ymin, xmax, ymax)`` are axis-aligned in the world frame; slab method;
* the walls are the inside of the map box ``[0, W] x [0, H]``: every ray from inside the map ends
  on a wall.

A robot whose centre lies inside a solid (a disc, a box, or outside the map) gets range 0 on every
beam: a real scanner inside an object sees nothing beyond ``range_min``.

Work is proportional to the (robot, obstacle, beam) triples that can matter. The obstacles whose
nearest surface point is within ``max_range`` of a robot are gathered into a flat list of pairs
(farther ones cannot produce a return inside the range, so this culling is exact for every range
``<= max_range``); each pair is intersected only with the window of beams that its angular extent
covers, and the results are reduced into the scan with a scatter-min. The four walls are
half-planes handled the same way (only robots within ``max_range`` of a wall cast at it).
Windows are padded to a common width within a few width buckets; a padding slot is simply one
more beam, intersected exactly, so padding never changes a result.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable

import torch

INF = float('inf')
_BUCKETS = (8, 24)  # beam-window widths that split the pairs; wider windows form a last bucket


@dataclass(frozen=True)
class BeamTable:
    """
    Beam angles and their cosines, computed once per world.

    :ivar angles: (beams,) beam angles in the robot frame [rad].
    :ivar cos: (beams,) ``cos(angles)``.
    :ivar sin: (beams,) ``sin(angles)``.
    """

    angles: torch.Tensor
    cos: torch.Tensor
    sin: torch.Tensor

    @property
    def beams(self) -> int:
        return self.angles.shape[0]


def make_beam_table(
    beams: int, dtype: torch.dtype = torch.float32, device: torch.device | str = 'cpu'
) -> BeamTable:
    """Beam ``k`` at ``2*pi*k/beams`` [rad] CCW from the heading (computed in float64)."""
    angles = torch.arange(beams, dtype=torch.float64) * (2.0 * math.pi / beams)
    return BeamTable(
        angles=angles.to(dtype=dtype, device=device),
        cos=torch.cos(angles).to(dtype=dtype, device=device),
        sin=torch.sin(angles).to(dtype=dtype, device=device),
    )


def others_index(n: int, device: torch.device | str = 'cpu') -> torch.Tensor:
    """(n, n-1) index table: row ``i`` lists every robot but ``i``, in increasing order."""
    full = torch.arange(n, device=device).expand(n, n)
    keep = ~torch.eye(n, dtype=torch.bool, device=device)
    return full[keep].view(n, max(n - 1, 0))


# kernel(feats (Pb, F), first (Pb, 1) angle of the window's first beam [rad], cos (W,), sin (W,)
# of the window's beam offsets) -> (Pb, W) distance to the obstacle along each beam, inf on a miss.
Kernel = Callable[[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]


def _cast(
    table: BeamTable,
    ranges: torch.Tensor,
    row: torch.Tensor,
    lo: torch.Tensor,
    hi: torch.Tensor,
    feats: torch.Tensor,
    kernel: Kernel,
) -> None:
    """
    Cast the beams of each pair's angular window and scatter-min them into ``ranges``.

    Beam ``first + j`` of a window is at angle ``a_first + a_j``: the kernel rotates its
    per-pair features by ``a_first`` once and then broadcasts against the constant offsets
    ``(cos a_j, sin a_j)``, so no per-beam table lookups are needed.

    :param ranges: flat (R * beams) ranges [m], updated in place.
    :param row: (P,) flat robot index of each (robot, obstacle) pair.
    :param lo: (P,) start of the pair's window, robot-frame angle [rad] (any real value).
    :param hi: (P,) end of the window [rad], ``lo <= hi``.
    :param feats: (P, F) per-pair features handed to the kernel.
    :param kernel: see :data:`Kernel`.
    """
    beams = table.beams
    step = 2.0 * math.pi / beams
    first = torch.floor(lo / step).long()
    count = (torch.ceil(hi / step).long() - first + 1).clamp_max(beams)
    first = torch.remainder(first, beams)
    low = 0
    for cap in (*_BUCKETS, beams):
        sel = ((count > low) & (count <= cap)).nonzero().squeeze(1)
        low = cap
        if not sel.numel():
            continue
        width = int(count.index_select(0, sel).max())
        start = first.index_select(0, sel)
        angle = table.angles.index_select(0, start)[:, None]
        t = kernel(feats.index_select(0, sel), angle, table.cos[:width], table.sin[:width])
        k = start[:, None] + torch.arange(width, device=row.device)
        k -= (k >= beams) * beams  # beam index modulo beams
        k += row.index_select(0, sel)[:, None] * beams
        ranges.scatter_reduce_(0, k.view(-1), t.view(-1), 'amin')


def _wall_kernel(
    f: torch.Tensor, first: torch.Tensor, cj: torch.Tensor, sj: torch.Tensor
) -> torch.Tensor:
    """Distance to a wall; feats: robot-frame bearing of the outward normal [rad], distance [m]."""
    normal = f[:, 0:1] - first  # the normal relative to the window's first beam
    cos = cj * torch.cos(normal) + sj * torch.sin(normal)  # cos(beam - normal)
    return torch.where(cos > 0, f[:, 1:2] / cos, INF)


def _disc_kernel(
    f: torch.Tensor, first: torch.Tensor, cj: torch.Tensor, sj: torch.Tensor
) -> torch.Tensor:
    """Entry distance into a disc; feats: robot-frame centre x, y [m], radius squared [m^2]."""
    c, s = torch.cos(first), torch.sin(first)
    x = c * f[:, 0:1] + s * f[:, 1:2]  # centre in the frame of the first beam [m]
    y = c * f[:, 1:2] - s * f[:, 0:1]
    along = x * cj + y * sj  # the centre's offset along each beam [m]
    perp = x * sj - y * cj  # and across it [m]
    disc = f[:, 2:3] - perp * perp
    t = along - disc.clamp_min(0.0).sqrt_()
    return torch.where((disc >= 0) & (t > 0), t, INF)


def _box_kernel(
    f: torch.Tensor, first: torch.Tensor, cj: torch.Tensor, sj: torch.Tensor
) -> torch.Tensor:
    """
    Entry distance into a box (slab method).

    Feats: robot heading [rad]; box min corner x, y and max corner x, y relative to the robot,
    world frame [m].
    """
    heading = f[:, 0:1] + first  # world-frame direction of the window's first beam
    c, s = torch.cos(heading), torch.sin(heading)
    dx = c * cj - s * sj  # world-frame beam directions
    dy = s * cj + c * sj
    tiny = 1e-12
    inv_x = 1.0 / torch.where(dx.abs() < tiny, tiny, dx)
    inv_y = 1.0 / torch.where(dy.abs() < tiny, tiny, dy)
    ax, bx = f[:, 1:2] * inv_x, f[:, 3:4] * inv_x
    ay, by = f[:, 2:3] * inv_y, f[:, 4:5] * inv_y
    near = torch.maximum(torch.minimum(ax, bx), torch.minimum(ay, by)).clamp_min_(0.0)
    far = torch.minimum(torch.maximum(ax, bx), torch.maximum(ay, by))
    return near.masked_fill_(near > far, INF)


def cast_rays(
    table: BeamTable,
    pos: torch.Tensor,
    yaw: torch.Tensor,
    map_size: torch.Tensor,
    circles: torch.Tensor,
    circle_mask: torch.Tensor,
    boxes: torch.Tensor,
    box_mask: torch.Tensor,
    robot_radius: float,
    max_range: float,
    origin: torch.Tensor | None = None,
) -> torch.Tensor:
    """
    Distance from each robot along each beam to the first surface.

    :param table: beam table (``beams`` rays per robot).
    :param pos: (B, N, 2) robot centres, world frame [m].
    :param yaw: (B, N) headings [rad].
    :param map_size: (B, 2) map width and height [m]; the walls bound ``[0, W] x [0, H]``.
    :param circles: (B, C, 3) circle obstacles x, y, r [m].
    :param circle_mask: (B, C) bool, True for real circles.
    :param boxes: (B, K, 4) box obstacles xmin, ymin, xmax, ymax [m].
    :param box_mask: (B, K) bool, True for real boxes.
    :param robot_radius: radius of every robot's disc [m] (the others are seen as discs).
    :param max_range: obstacles whose surface is farther than this are skipped [m].
    :param origin: (B, N, 2) where each robot's rays start, world frame [m] (a LiDAR off the
        robot's centre; ``yaw`` is then the LiDAR's heading); None: at ``pos``. The other
        robots' discs stay at ``pos``.
    :return: (B, N, beams) ranges [m]: exact wherever ``<= max_range``, some value
        ``> max_range`` (often ``inf``) otherwise; 0 on every beam of a robot whose centre is
        inside a solid.
    """
    b, n = yaw.shape
    beams = table.beams
    assert pos.shape == (b, n, 2), f'pos must be (B, N, 2) = ({b}, {n}, 2), got {tuple(pos.shape)}'
    assert map_size.shape == (b, 2), f'map_size must be ({b}, 2), got {tuple(map_size.shape)}'
    assert circles.shape[0] == b and circles.shape[2:] == (3,), (
        f'circles must be (B, C, 3) with B = {b}, got {tuple(circles.shape)}'
    )
    assert boxes.shape[0] == b and boxes.shape[2:] == (4,), (
        f'boxes must be (B, K, 4) with B = {b}, got {tuple(boxes.shape)}'
    )
    flat_yaw = yaw.reshape(-1)
    eye = pos if origin is None else origin  # (B, N, 2) where the rays start [m]
    px, py = eye[..., 0], eye[..., 1]
    width, height = map_size[:, 0, None], map_size[:, 1, None]  # (B, 1) [m]
    ranges = pos.new_full((b * n * beams,), INF)
    inside = (px < 0) | (px > width) | (py < 0) | (py > height)  # (B, N)

    # Walls: east, north, west, south half-planes; (B, N, 4) distances [m].
    wall_dist = torch.stack((width - px, height - py, px, py), dim=-1)
    idx = (wall_dist <= max_range).view(-1).nonzero().squeeze(1)
    if idx.numel():
        row = idx // 4
        dist = wall_dist.view(-1).index_select(0, idx).clamp_min(0.0)
        normal = (idx % 4).to(pos.dtype) * (0.5 * math.pi) - flat_yaw.index_select(0, row)
        half = torch.acos((dist / max_range).clamp(0.0, 1.0))  # beams reaching within range
        feats = torch.stack((normal, dist), dim=1)
        _cast(table, ranges, row, normal - half, normal + half, feats, _wall_kernel)

    # Discs: circle obstacles and the other robots, centres in each robot's frame (B, N, D).
    cos_y, sin_y = torch.cos(yaw)[..., None], torch.sin(yaw)[..., None]
    centre_x, centre_y = circles[:, None, :, 0], circles[:, None, :, 1]
    rad = circles[:, None, :, 2].expand(b, n, -1)
    valid = circle_mask[:, None, :].expand(b, n, -1)
    if n > 1:
        others = pos[:, others_index(n, pos.device)]  # (B, N, N - 1, 2)
        centre_x = torch.cat((centre_x.expand(b, n, -1), others[..., 0]), dim=2)
        centre_y = torch.cat((centre_y.expand(b, n, -1), others[..., 1]), dim=2)
        rad = torch.cat((rad, rad.new_full((b, n, n - 1), robot_radius)), dim=2)
        valid = torch.cat((valid, valid.new_ones((b, n, n - 1))), dim=2)
    mx, my = centre_x - px[..., None], centre_y - py[..., None]
    fx, fy = cos_y * mx + sin_y * my, cos_y * my - sin_y * mx
    dist = torch.hypot(fx, fy)
    inside |= (valid & (dist < rad)).any(dim=-1)
    near = valid & (dist >= rad) & (dist - rad <= max_range)
    idx = near.reshape(-1).nonzero().squeeze(1)
    if idx.numel():
        d = near.shape[-1]
        fx, fy = fx.reshape(-1).index_select(0, idx), fy.reshape(-1).index_select(0, idx)
        r = rad.reshape(-1).index_select(0, idx)
        dist = dist.reshape(-1).index_select(0, idx)
        bearing = torch.atan2(fy, fx)
        half = torch.asin((r / dist).clamp_max(1.0))  # half the angle the disc subtends [rad]
        feats = torch.stack((fx, fy, r * r), dim=1)
        _cast(table, ranges, idx // d, bearing - half, bearing + half, feats, _disc_kernel)

    # Boxes: axis-aligned in the world frame; the window spans the corners' bearings.
    lo = boxes[:, None, :, :2] - eye[:, :, None, :]  # (B, N, K, 2) min corner - robot [m]
    hi = boxes[:, None, :, 2:] - eye[:, :, None, :]
    box_dist = torch.linalg.vector_norm(torch.maximum(lo, -hi).clamp_min(0.0), dim=-1)
    box_valid = box_mask[:, None, :].expand_as(box_dist)
    in_box = box_valid & (lo < 0).all(dim=-1) & (hi > 0).all(dim=-1)
    inside |= in_box.any(dim=-1)
    near = box_valid & ~in_box & (box_dist <= max_range)
    idx = near.reshape(-1).nonzero().squeeze(1)
    if idx.numel():
        row = idx // near.shape[-1]
        lo, hi = lo.reshape(-1, 2).index_select(0, idx), hi.reshape(-1, 2).index_select(0, idx)
        centre = 0.5 * (lo + hi)
        bearing = torch.atan2(centre[:, 1], centre[:, 0])
        cx = torch.stack((lo[:, 0], hi[:, 0], lo[:, 0], hi[:, 0]), dim=1)
        cy = torch.stack((lo[:, 1], lo[:, 1], hi[:, 1], hi[:, 1]), dim=1)
        # Corner bearings relative to the centre's: a box the robot is outside spans <= pi.
        rel = torch.atan2(cy, cx) - bearing[:, None]
        rel = torch.remainder(rel + math.pi, 2 * math.pi) - math.pi
        heading = flat_yaw.index_select(0, row)
        bearing = bearing - heading
        feats = torch.cat((heading[:, None], lo, hi), dim=1)
        _cast(table, ranges, row, bearing + rel.amin(1), bearing + rel.amax(1), feats, _box_kernel)

    ranges = ranges.view(b, n, beams)
    return ranges.masked_fill_(inside[..., None], 0.0)
