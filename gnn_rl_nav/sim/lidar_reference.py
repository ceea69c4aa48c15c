"""
Slow, obvious lidar: nested Python loops over worlds, robots, beams and obstacles.

Used only by the tests, to check :func:`gnn_rl_nav.sim.lidar.cast_rays` (VMAS checks its
vectorised lidar against a loop version the same way). Plain ``math`` in float64; the textbook
quadratic for circles and the slab method for boxes, written independently of the fast version.
Noise and dropout are not modelled: compare against a noiseless :class:`LidarSpec`.
"""

from __future__ import annotations

import math

import torch

from gnn_rl_nav.sim.world import BatchedWorld


def _ray_circle(ox: float, oy: float, dx: float, dy: float, cx: float, cy: float, r: float):
    """Entry distance of the ray o + t d (|d| = 1) into a circle, or None."""
    mx, my = ox - cx, oy - cy
    b = mx * dx + my * dy
    c = mx * mx + my * my - r * r
    disc = b * b - c
    if disc < 0.0:
        return None
    t = -b - math.sqrt(disc)
    return t if t > 0.0 else None


def _ray_box(ox: float, oy: float, dx: float, dy: float, box: list[float]):
    """Entry distance of the ray into an axis-aligned box (slab method), or None."""
    t_near, t_far = -math.inf, math.inf
    for o, d, lo, hi in ((ox, dx, box[0], box[2]), (oy, dy, box[1], box[3])):
        if d == 0.0:
            if o < lo or o > hi:
                return None
            continue
        t1, t2 = (lo - o) / d, (hi - o) / d
        t_near = max(t_near, min(t1, t2))
        t_far = min(t_far, max(t1, t2))
    if t_near > t_far or t_far < 0.0:
        return None
    return max(t_near, 0.0)


def _ray_walls(ox: float, oy: float, dx: float, dy: float, width: float, height: float):
    """Exit distance of a ray from inside the map box [0, W] x [0, H]."""
    t = math.inf
    if dx > 0.0:
        t = min(t, (width - ox) / dx)
    elif dx < 0.0:
        t = min(t, -ox / dx)
    if dy > 0.0:
        t = min(t, (height - oy) / dy)
    elif dy < 0.0:
        t = min(t, -oy / dy)
    return t


def reference_ranges(world: BatchedWorld) -> torch.Tensor:
    """(B, N, beams) noiseless distance to the first surface [m], 0 inside a solid, no filter."""
    b, n = world.status.shape
    beams = world.lidar.beams
    radius = world.robot.radius
    pos = world.pos.tolist()
    yaw = world.yaw.tolist()
    size = world.map_size.tolist()
    circles, circle_mask = world.circles.tolist(), world.circle_mask.tolist()
    boxes, box_mask = world.boxes.tolist(), world.box_mask.tolist()
    out = torch.zeros((b, n, beams), dtype=torch.float64)
    for w in range(b):
        width, height = size[w]
        discs = [c for c, m in zip(circles[w], circle_mask[w], strict=True) if m]
        solids = [bx for bx, m in zip(boxes[w], box_mask[w], strict=True) if m]
        for i in range(n):
            ox, oy = pos[w][i]
            others = [(*pos[w][j], radius) for j in range(n) if j != i]
            inside = not (0.0 <= ox <= width and 0.0 <= oy <= height)
            for cx, cy, r in discs + others:
                if math.hypot(ox - cx, oy - cy) < r:
                    inside = True
            for x0, y0, x1, y1 in solids:
                if x0 < ox < x1 and y0 < oy < y1:
                    inside = True
            if inside:
                continue  # every beam reads 0
            for k in range(beams):
                angle = yaw[w][i] + 2.0 * math.pi * k / beams
                dx, dy = math.cos(angle), math.sin(angle)
                best = _ray_walls(ox, oy, dx, dy, width, height)
                for cx, cy, r in discs + others:
                    t = _ray_circle(ox, oy, dx, dy, cx, cy, r)
                    if t is not None:
                        best = min(best, t)
                for box in solids:
                    t = _ray_box(ox, oy, dx, dy, box)
                    if t is not None:
                        best = min(best, t)
                out[w, i, k] = best
    return out


def reference_scan(world: BatchedWorld) -> torch.Tensor:
    """(B, N, beams) noiseless scan [m] with the world's range filter and no-return value."""
    spec = world.lidar
    ranges = reference_ranges(world)
    for w in range(ranges.shape[0]):
        for i in range(ranges.shape[1]):
            for k in range(ranges.shape[2]):
                r = float(ranges[w, i, k])
                if r < spec.range_min or r > spec.range_max:
                    ranges[w, i, k] = spec.no_return_value
    return ranges.to(world.dtype)
