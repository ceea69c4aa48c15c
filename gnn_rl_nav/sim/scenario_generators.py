"""
The scenario samplers: settings (:mod:`gnn_rl_nav.sim.scenario_settings`) -> a batch of worlds.

One ``_gen_<generator>(name, settings, batch, robots, gen)`` per generator, listed in
:data:`SAMPLERS`; each draws only from ``gen``. Starts and goals are placed one robot at a time
by rejection (a bounded number of candidate draws per robot), obstacles one slot at a time.
:func:`gnn_rl_nav.sim.scenarios.make_scenario` is the entry point.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import torch

from gnn_rl_nav.sim.scenario_settings import (
    CircleSettings,
    CorridorSettings,
    CrossingSettings,
    ObstacleSettings,
    RandomSettings,
    SingleSettings,
    SwapSettings,
    TrapSettings,
)
from gnn_rl_nav.sim.world import box_signed_distance, Scenario

_CANDIDATES = 64  # candidate positions drawn per world and try (starts and goals)
_OBSTACLE_CANDIDATES = 16  # per world and try, for an obstacle slot
_TRIES = 32  # tries per robot (or obstacle slot) before giving up
_PACKING = 0.9069  # densest packing of equal discs in the plane (hexagonal)


def _uniform(gen: torch.Generator, shape: tuple[int, ...], lo: Any, hi: Any) -> torch.Tensor:
    return lo + (hi - lo) * torch.rand(shape, generator=gen)


def _map_sizes(gen: torch.Generator, batch: int, lo: tuple, hi: tuple | None) -> torch.Tensor:
    """(B, 2) map sizes: ``lo``, or ``lo + u (hi - lo)`` with one u ~ U[0, 1] per world."""
    low = torch.tensor(lo, dtype=torch.float32).expand(batch, 2)
    if hi is None:
        return low.clone()
    high = torch.tensor(hi, dtype=torch.float32)
    return low + torch.rand((batch, 1), generator=gen) * (high - low)


def _place_points(
    gen: torch.Generator,
    n: int,
    low: torch.Tensor,
    high: torch.Tensor,
    spacing: float,
    valid: Callable[[int, torch.Tensor], torch.Tensor] | None,
    what: str,
) -> torch.Tensor:
    """
    Place n points per world by rejection, one at a time, pairwise ``>= spacing`` apart.

    :param low: (B, 2) lower corner of the sampling box [m].
    :param high: (B, 2) upper corner [m].
    :param valid: optional ``valid(i, candidates (B, M, 2)) -> (B, M) bool`` extra test.
    :raises ValueError: when some world cannot place a point after the bounded tries.
    """
    b = low.shape[0]
    area = ((high - low).clamp_min(0.0).prod(-1) + math.pi * spacing**2 / 4).amin().item()
    if n > 1 and n * math.pi * spacing**2 / 4 > _PACKING * area:
        raise ValueError(f'{what}: {n} points {spacing} m apart cannot fit in the map; use fewer')
    pts = low.new_zeros((b, n, 2))
    for i in range(n):
        placed = torch.zeros(b, dtype=torch.bool)
        for _ in range(_TRIES):
            cand = (
                low[:, None]
                + torch.rand((b, _CANDIDATES, 2), generator=gen) * (high - low)[:, None]
            )
            ok = torch.ones((b, _CANDIDATES), dtype=torch.bool)
            if i > 0 and spacing > 0:
                ok &= torch.cdist(cand, pts[:, :i]).amin(-1) >= spacing
            if valid is not None:
                ok &= valid(i, cand)
            has = ok.any(-1) & ~placed
            first = ok.to(torch.int8).argmax(-1)
            chosen = cand[torch.arange(b), first]
            pts[:, i] = torch.where(has[:, None], chosen, pts[:, i])
            placed |= has
            if bool(placed.all()):
                break
        else:
            raise ValueError(
                f'{what}: could not place point {i + 1} of {n} ({spacing} m apart) after '
                f'{_TRIES * _CANDIDATES} candidates; the map is too small for {n} robots'
            )
    return pts


def _compact(values: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Move the real rows first and drop columns that are padding in every world."""
    order = torch.argsort((~mask).to(torch.int8), dim=1, stable=True)
    width = int(mask.sum(1).max().item()) if mask.numel() else 0
    order = order[:, :width]
    values = values.gather(1, order[..., None].expand(-1, -1, values.shape[-1]))
    return values, mask.gather(1, order)


def _place_obstacles(
    gen: torch.Generator,
    s: ObstacleSettings,
    map_size: torch.Tensor,
    keep_clear: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """
    Random circles and boxes clear of ``keep_clear`` (B, P, 2) points, apart from each other.

    A slot that finds no valid position within the bounded tries is left empty.
    :return: circles (B, C, 3), circle_mask (B, C), boxes (B, K, 4), box_mask (B, K).
    """
    b = map_size.shape[0]
    slots = s.count[1]
    counts = torch.randint(s.count[0], s.count[1] + 1, (b,), generator=gen)
    is_circle = torch.rand((b, slots), generator=gen) < s.circle_fraction
    diameter = _uniform(gen, (b, slots), *s.size)
    sides = _uniform(gen, (b, slots, 2), *s.size)
    half = torch.where(is_circle[..., None], diameter[..., None].expand(-1, -1, 2), sides) / 2
    bound = torch.where(is_circle, half[..., 0], torch.linalg.vector_norm(half, dim=-1))
    centre = map_size.new_zeros((b, slots, 2))
    placed = torch.zeros((b, slots), dtype=torch.bool)
    rows = torch.arange(b)
    for j in range(slots):
        want = counts > j
        h, rb, circ = half[:, j], bound[:, j], is_circle[:, j]
        low = s.wall_clearance + h
        high = map_size - s.wall_clearance - h
        done = ~want | (high <= low).any(-1)
        for _ in range(_TRIES):
            if bool(done.all()):
                break
            cand = (
                low[:, None]
                + torch.rand((b, _OBSTACLE_CANDIDATES, 2), generator=gen)
                * (high - low).clamp_min(0.0)[:, None]
            )
            # Surface distance from every keep-clear point to the candidate obstacle.
            rel = keep_clear[:, None, :, :] - cand[:, :, None, :]  # (B, M, P, 2)
            q = rel.abs() - h[:, None, None, :]
            box_d = torch.linalg.vector_norm(q.clamp_min(0), dim=-1) + q.amax(-1).clamp_max(0)
            circ_d = torch.linalg.vector_norm(rel, dim=-1) - h[:, None, None, 0]
            surf = torch.where(circ[:, None, None], circ_d, box_d)
            ok = (surf >= s.clearance).all(-1)  # True when there is nothing to keep clear
            if j > 0:
                d = torch.cdist(cand, centre[:, :j]) - rb[:, None, None] - bound[:, None, :j]
                ok &= ((d >= s.gap) | ~placed[:, None, :j]).all(-1)
            has = ok.any(-1) & ~done
            first = ok.to(torch.int8).argmax(-1)
            centre[:, j] = torch.where(has[:, None], cand[rows, first], centre[:, j])
            placed[:, j] |= has
            done |= has
    circles = torch.cat((centre, half[..., :1]), dim=-1)
    boxes = torch.cat((centre - half, centre + half), dim=-1)
    circles, circle_mask = _compact(circles, placed & is_circle)
    boxes, box_mask = _compact(boxes, placed & ~is_circle)
    return circles, circle_mask, boxes, box_mask


def _headings(gen: torch.Generator, mode: str, start: torch.Tensor, goal: torch.Tensor):
    if mode == 'goal':
        d = goal - start
        return torch.atan2(d[..., 1], d[..., 0])
    return _uniform(gen, start.shape[:-1], -math.pi, math.pi)


def _no_obstacles(b: int) -> dict[str, torch.Tensor]:
    return {
        'circles': torch.zeros((b, 0, 3)),
        'circle_mask': torch.zeros((b, 0), dtype=torch.bool),
        'boxes': torch.zeros((b, 0, 4)),
        'box_mask': torch.zeros((b, 0), dtype=torch.bool),
    }


def _obstacle_dict(parts: tuple) -> dict[str, torch.Tensor]:
    return dict(zip(('circles', 'circle_mask', 'boxes', 'box_mask'), parts, strict=True))


def _scenario(
    name: str,
    map_size: torch.Tensor,
    start: torch.Tensor,
    yaw: torch.Tensor,
    goal: torch.Tensor,
    max_steps: int,
    **obstacles: torch.Tensor,
) -> Scenario:
    """
    Assemble a Scenario from (B, N, 2) starts [m] and their (B, N) headings [rad].

    :param obstacles: ``circles`` / ``circle_mask`` / ``boxes`` / ``box_mask``; those left out
        are empty (no obstacles of that kind).
    """
    return Scenario(
        name=name,
        map_size=map_size,
        start=torch.cat((start, yaw[..., None]), dim=-1),
        goal=goal,
        max_steps=max_steps,
        **{**_no_obstacles(map_size.shape[0]), **obstacles},
    )


def circle_radius(s: CircleSettings, n: int) -> float:
    """
    Return the formation's nominal radius for n robots [m] (before the per-world jitter).

    With ``grow_radius`` it is the smallest radius >= ``s.radius`` at which the closest two
    neighbours (jittered angles, the smallest jittered radius) stay ``min_spacing`` apart.
    """
    if n < 2 or not s.grow_radius:
        return s.radius
    half_angle = math.pi * (1.0 - s.spacing_jitter) / n
    need = s.min_spacing / (2.0 * math.sin(half_angle)) if half_angle < math.pi / 2 else 0.0
    return max(s.radius, need + s.radius_jitter)


def _gen_circle(name: str, s: CircleSettings, b: int, n: int, gen: torch.Generator) -> Scenario:
    radius = circle_radius(s, n)
    lowest = radius - s.radius_jitter  # [m] the smallest radius a world may draw
    if n > 1:
        chord = 2 * lowest * math.sin(math.pi * (1.0 - s.spacing_jitter) / n)
        if chord < s.min_spacing - 1e-6:
            ratio = s.min_spacing / (2 * lowest)
            most = int(math.pi * (1.0 - s.spacing_jitter) / math.asin(ratio) + 1e-9) \
                if ratio < 1 else 1
            raise ValueError(
                f'{name}: {n} robots on a {lowest} m circle are {chord:.2f} m apart, below '
                f'min_spacing {s.min_spacing} m; use 1 to {most} robots'
            )
    margin = 0.3  # [m] from the outermost start to the walls
    if radius + s.radius_jitter > min(s.map_size) / 2 - margin:
        raise ValueError(
            f'{name}: {n} robots need a {radius:.2f} m circle, too large for the '
            f'{s.map_size[0]} x {s.map_size[1]} m map; use fewer robots')
    offset = _uniform(gen, (b, 1), 0.0, 2 * math.pi) if s.random_rotation else torch.zeros(b, 1)
    even = 2 * math.pi / n
    angle = offset + torch.arange(n, dtype=torch.float32) * even  # (B, N)
    if s.spacing_jitter > 0:
        angle = angle + _uniform(gen, (b, n), -0.5, 0.5) * (s.spacing_jitter * even)
    rad = torch.full((b, 1), radius)
    if s.radius_jitter > 0:
        rad = rad + _uniform(gen, (b, 1), -s.radius_jitter, s.radius_jitter)
    centre = torch.tensor(s.map_size, dtype=torch.float32) / 2
    ring = torch.stack((torch.cos(angle), torch.sin(angle)), dim=-1) * rad[..., None]
    start, goal = centre + ring, centre - ring
    yaw = angle + math.pi  # facing the centre, hence the goal
    return _scenario(name, _map_sizes(gen, b, s.map_size, None), start, yaw, goal, s.max_steps)


def _gen_random(name: str, s: RandomSettings, b: int, n: int, gen: torch.Generator) -> Scenario:
    size = _map_sizes(gen, b, s.map_size, s.map_size_max)
    low = torch.full((b, 2), s.wall_clearance)
    high = size - s.wall_clearance
    start = _place_points(gen, n, low, high, s.start_spacing, None, f'{name} starts')

    def far_from_start(i: int, cand: torch.Tensor) -> torch.Tensor:
        return torch.linalg.vector_norm(cand - start[:, i, None], dim=-1) >= s.min_start_goal

    goal = _place_points(gen, n, low, high, s.goal_spacing, far_from_start, f'{name} goals')
    if s.obstacles.count[1] > 0:
        obstacles = _obstacle_dict(
            _place_obstacles(gen, s.obstacles, size, torch.cat((start, goal), dim=1))
        )
    else:
        obstacles = _no_obstacles(b)
    yaw = _headings(gen, s.heading, start, goal)
    return _scenario(name, size, start, yaw, goal, s.max_steps, **obstacles)


def crossing_points(map_size: tuple[float, float], inset: float, n: int) -> torch.Tensor:
    """
    (n, 2) points evenly spaced along the perimeter of the inset square, from a corner.

    4 points are the corners; 8 the corners and the side midpoints (on a square map).
    """
    x0, y0 = inset, inset
    x1, y1 = map_size[0] - inset, map_size[1] - inset
    w, h = x1 - x0, y1 - y0
    perimeter = 2 * (w + h)
    pts = []
    for i in range(n):
        s = i * perimeter / n
        if s < w:
            pts.append((x0 + s, y0))
        elif s < w + h:
            pts.append((x1, y0 + s - w))
        elif s < 2 * w + h:
            pts.append((x1 - (s - w - h), y1))
        else:
            pts.append((x0, y1 - (s - 2 * w - h)))
    return torch.tensor(pts, dtype=torch.float32)


def _gen_crossing(
    name: str, s: CrossingSettings, b: int, n: int, gen: torch.Generator
) -> Scenario:
    start = crossing_points(s.map_size, s.inset, n)
    goal = torch.tensor(s.map_size, dtype=torch.float32) - start  # reflection through the centre
    if n > 1:
        spacing = torch.pdist(start).min().item()
        if spacing < s.min_spacing:
            raise ValueError(
                f'{name}: {n} robots on the {s.inset} m inset square are {spacing:.2f} m apart, '
                f'below min_spacing {s.min_spacing} m; use fewer robots'
            )
    start, goal = start.expand(b, n, 2).clone(), goal.expand(b, n, 2).clone()
    if s.jitter > 0:
        start = start + _uniform(gen, (b, n, 2), -s.jitter, s.jitter)
        goal = goal + _uniform(gen, (b, n, 2), -s.jitter, s.jitter)
    size = _map_sizes(gen, b, s.map_size, None)
    obstacles = _obstacle_dict(
        _place_obstacles(gen, s.obstacles, size, torch.cat((start, goal), dim=1))
    )
    yaw = _headings(gen, 'goal', start, goal)
    return _scenario(name, size, start, yaw, goal, s.max_steps, **obstacles)


def _wall_segments(lo: float, hi: float, gaps: list[tuple[float, float]]) -> list[tuple]:
    """Solid pieces of the interval [lo, hi] around the (centre, width) gaps."""
    pieces, at = [], lo
    for centre, width in sorted(gaps):
        pieces.append((at, centre - width / 2))
        at = centre + width / 2
    pieces.append((at, hi))
    return [(a, c) for a, c in pieces if c - a > 1e-6]


def _corridor_walls(s: CorridorSettings, width: float, height: float, u: list[float]) -> tuple:
    """Box walls of one corridor world (dividing wall at x = x_w) from uniform numbers ``u``."""
    t, m = s.wall_thickness, s.gap_margin
    draw = iter(u)

    def uni(lo: float, hi: float) -> float:
        return lo + (hi - lo) * next(draw)

    def gap_in(lo: float, hi: float) -> tuple[float, float]:
        w = uni(*s.gap_width)
        return uni(lo + m + w / 2, max(lo + m + w / 2, hi - m - w / 2)), w

    x_w = width / 2 + uni(-s.wall_shift, s.wall_shift)
    boxes = []
    if next(draw) < s.cross_wall_probability:
        y_c = height / 2 + uni(-s.wall_shift, s.wall_shift)
        main_gaps = [gap_in(0.0, y_c - t / 2), gap_in(y_c + t / 2, height)]
        for a, c in _wall_segments(0.0, x_w - t / 2, [gap_in(0.0, x_w - t / 2)]):
            boxes.append((a, y_c - t / 2, c, y_c + t / 2))
        for a, c in _wall_segments(x_w + t / 2, width, [gap_in(x_w + t / 2, width)]):
            boxes.append((a, y_c - t / 2, c, y_c + t / 2))
    else:
        count = min(int(uni(s.gaps[0], s.gaps[1] + 1)), s.gaps[1])
        section = height / count
        main_gaps = [gap_in(i * section, (i + 1) * section) for i in range(count)]
    for a, c in _wall_segments(0.0, height, main_gaps):
        boxes.append((x_w - t / 2, a, x_w + t / 2, c))
    return x_w, boxes


def _gen_corridor(
    name: str, s: CorridorSettings, b: int, n: int, gen: torch.Generator
) -> Scenario:
    size = _map_sizes(gen, b, s.map_size, s.map_size_max)
    draws = torch.rand((b, 4 + 2 * max(s.gaps[1], 4)), generator=gen).tolist()
    x_walls, box_lists = [], []
    for (width, height), u in zip(size.tolist(), draws, strict=True):
        x_w, boxes = _corridor_walls(s, width, height, u)
        x_walls.append(x_w)
        box_lists.append(boxes)
    k = max(len(bl) for bl in box_lists)
    boxes = torch.zeros((b, k, 4))
    box_mask = torch.zeros((b, k), dtype=torch.bool)
    for i, bl in enumerate(box_lists):
        boxes[i, : len(bl)] = torch.tensor(bl, dtype=torch.float32).view(-1, 4)
        box_mask[i, : len(bl)] = True
    x_wall = torch.tensor(x_walls, dtype=torch.float32)[:, None]  # (B, 1)
    left = torch.rand((b, n), generator=gen) < 0.5  # start side of each robot

    def clear_of_walls(cand: torch.Tensor) -> torch.Tensor:
        d = box_signed_distance(cand, boxes).masked_fill(~box_mask[:, None], math.inf)
        return d.amin(-1) >= s.wall_clearance if k else torch.ones(cand.shape[:2], dtype=bool)

    def start_ok(i: int, cand: torch.Tensor) -> torch.Tensor:
        side = (cand[..., 0] < x_wall) == left[:, i, None]
        return side & clear_of_walls(cand)

    def goal_ok(i: int, cand: torch.Tensor) -> torch.Tensor:
        side = (cand[..., 0] < x_wall) != left[:, i, None]
        return side & clear_of_walls(cand)

    low = torch.full((b, 2), s.wall_clearance)
    high = size - s.wall_clearance
    start = _place_points(gen, n, low, high, s.start_spacing, start_ok, f'{name} starts')
    goal = _place_points(gen, n, low, high, s.goal_spacing, goal_ok, f'{name} goals')
    # Turn half of the worlds by 90 degrees (swap x and y) so walls run both ways.
    swap = (torch.rand(b, generator=gen) < 0.5)[:, None]
    start = torch.where(swap[..., None], start.flip(-1), start)
    goal = torch.where(swap[..., None], goal.flip(-1), goal)
    size = torch.where(swap, size.flip(-1), size)
    flipped = boxes[..., [1, 0, 3, 2]]
    boxes = torch.where(swap[..., None], flipped, boxes)
    yaw = _headings(gen, s.heading, start, goal)
    return _scenario(name, size, start, yaw, goal, s.max_steps, boxes=boxes, box_mask=box_mask)


def _gen_single(name: str, s: SingleSettings, b: int, n: int, gen: torch.Generator) -> Scenario:
    start = torch.tensor(s.start, dtype=torch.float32).expand(b, 1, 3).clone()
    goal = torch.tensor(s.goal, dtype=torch.float32).expand(b, 1, 2).clone()
    d = goal[:, 0] - start[:, 0, :2]
    normal = torch.stack((-d[:, 1], d[:, 0]), -1) / torch.linalg.vector_norm(d, dim=-1)[:, None]
    offset = _uniform(gen, (b, 1), -s.obstacle_jitter, s.obstacle_jitter)
    centre = (start[:, 0, :2] + goal[:, 0]) / 2 + offset * normal
    radius = torch.full((b, 1), s.obstacle_radius)
    return Scenario(
        name=name,
        map_size=_map_sizes(gen, b, s.map_size, None),
        start=start,
        goal=goal,
        circles=torch.cat((centre, radius), -1)[:, None],
        circle_mask=torch.ones((b, 1), dtype=torch.bool),
        boxes=torch.zeros((b, 0, 4)),
        box_mask=torch.zeros((b, 0), dtype=torch.bool),
        max_steps=s.max_steps,
    )


def _gen_swap(name: str, s: SwapSettings, b: int, n: int, gen: torch.Generator) -> Scenario:
    left = (n + 1) // 2
    rows = torch.cat((torch.arange(left), torch.arange(n - left))).to(torch.float32)
    counts = torch.tensor([left] * left + [n - left] * (n - left), dtype=torch.float32)
    y = (rows - (counts - 1) / 2) * s.spacing  # column offsets about the centre line [m]
    x = torch.tensor([-s.distance / 2] * left + [s.distance / 2] * (n - left))
    start = torch.stack((x, y), -1).expand(b, n, 2).clone()
    goal = torch.stack((-x, y), -1).expand(b, n, 2).clone()
    reach = math.hypot(s.distance / 2, (left - 1) * s.spacing / 2) + s.jitter + 0.5
    if (reach > min(s.map_size) / 2 if s.random_rotation
            else s.distance / 2 + 0.5 > s.map_size[0] / 2
            or (left - 1) * s.spacing / 2 + 0.5 > s.map_size[1] / 2):
        raise ValueError(f'{name}: {n} robots do not fit the {s.map_size} m map; use fewer')
    if s.jitter > 0:
        start = start + _uniform(gen, (b, n, 2), -s.jitter, s.jitter)
        goal = goal + _uniform(gen, (b, n, 2), -s.jitter, s.jitter)
    if s.random_rotation:
        a = _uniform(gen, (b, 1), 0.0, 2 * math.pi)
        c, sn = torch.cos(a), torch.sin(a)

        def turn(p: torch.Tensor) -> torch.Tensor:
            px, py = p[..., 0], p[..., 1]
            return torch.stack((c * px - sn * py, sn * px + c * py), -1)

        start, goal = turn(start), turn(goal)
    centre = torch.tensor(s.map_size, dtype=torch.float32) / 2
    start, goal = start + centre, goal + centre
    yaw = _headings(gen, 'goal', start, goal)
    return _scenario(name, _map_sizes(gen, b, s.map_size, None), start, yaw, goal, s.max_steps)


def _gen_trap(name: str, s: TrapSettings, b: int, n: int, gen: torch.Generator) -> Scenario:
    width, height = s.map_size
    x_t = width / 2  # [m] the face of the wall (or the U's back) toward the starts
    t = s.wall_thickness
    length = _uniform(gen, (b,), *s.wall_length)
    y_c = height / 2 + _uniform(gen, (b,), -s.centre_shift, s.centre_shift)
    is_u = torch.rand(b, generator=gen) < s.u_probability
    y0, y1 = y_c - length / 2, y_c + length / 2
    back = torch.stack((torch.full_like(y0, x_t), y0 - t, torch.full_like(y0, x_t + t), y1 + t),
                       -1)
    arm_lo = torch.stack((torch.full_like(y0, x_t - s.u_depth), y0 - t, torch.full_like(y0, x_t),
                          y0), -1)
    arm_hi = torch.stack((torch.full_like(y0, x_t - s.u_depth), y1, torch.full_like(y0, x_t),
                          y1 + t), -1)
    boxes = torch.stack((back, arm_lo, arm_hi), 1)  # (B, 3, 4)
    box_mask = torch.stack((torch.ones(b, dtype=torch.bool), is_u, is_u), 1)
    # Starts and goals in the band the obstacle covers (at least 1 m wide), so it is in the way.
    half = (length / 2 - 0.15).clamp_min(0.5)[:, None]  # [m]
    low_s = torch.stack((torch.full((b,), s.start_x[0]), y_c), -1)
    low_s[:, 1:] -= half
    high_s = torch.stack((torch.full((b,), s.start_x[1]), y_c), -1)
    high_s[:, 1:] += half
    low_g, high_g = low_s.clone(), high_s.clone()
    low_g[:, 0], high_g[:, 0] = s.goal_x[0], s.goal_x[1]
    start = _place_points(gen, n, low_s, high_s, s.spacing, None, f'{name} starts')
    goal = _place_points(gen, n, low_g, high_g, s.spacing, None, f'{name} goals')
    yaw = _headings(gen, 'goal', start, goal)
    return _scenario(name, _map_sizes(gen, b, s.map_size, None), start, yaw, goal, s.max_steps,
                     boxes=boxes, box_mask=box_mask)


SAMPLERS = {
    'circle': _gen_circle,
    'random': _gen_random,
    'crossing': _gen_crossing,
    'corridor': _gen_corridor,
    'single': _gen_single,
    'swap': _gen_swap,
    'trap': _gen_trap,
}
