"""
Is an arena episode solvable within its step limit: shortest paths around the true obstacles.

For the scenarios where a navigator may fairly be asked whether the map allows it at all
(``doorway``, ``corridor``, ``trap``), :func:`shortest_path_lengths` finds, for every robot of
an episode, the length of the shortest path from its start to its goal that keeps a disc of
``clearance`` clear of every static surface (walls, circles, boxes). It is a wavefront on a
grid of ``cell`` metres with 8 neighbours (steps of ``cell`` and ``sqrt(2) cell``), so the
length is that of a grid path: at most ~8 % longer than the true shortest path (the octile
metric's worst case), never shorter. Other robots are not obstacles here: this is the bound of
a lone robot; robots coming the other way add waiting to it.

:func:`solvability` turns it into what ``docs/arena.md`` states per scenario: the shortest path
over the straight line, and the time the longest one takes at full speed against the step
limit. Numpy on the grid (torch only for the surface distances), batched over the robots of an
episode (no per-cell Python loop).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from gnn_rl_nav.sim.world import box_signed_distance, Scenario

#: Scenarios whose static obstacles could make an episode impossible (the others are open or
#: sparse maps; their generators keep starts and goals clear).
SOLVABILITY_SCENARIOS = ('doorway', 'corridor', 'trap')


def surface_distance(sc: Scenario, b: int, points: torch.Tensor) -> torch.Tensor:
    """Signed distance [m] from (M, 2) points to the static surfaces of world ``b``."""
    w, h = (float(v) for v in sc.map_size[b])
    px, py = points[:, 0], points[:, 1]
    dist = torch.minimum(torch.minimum(px, w - px), torch.minimum(py, h - py))
    circles = sc.circles[b][sc.circle_mask[b]]
    if len(circles):
        d = torch.linalg.vector_norm(points[:, None] - circles[None, :, :2], dim=-1)
        dist = torch.minimum(dist, (d - circles[None, :, 2]).amin(-1))
    boxes = sc.boxes[b][sc.box_mask[b]]
    if len(boxes):
        dist = torch.minimum(dist, box_signed_distance(points, boxes).amin(-1))
    return dist


def _shifted(a: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """Move ``a`` by (dy, dx) cells along its last two axes, shifting ``inf`` in."""
    out = np.full_like(a, np.inf)
    ny, nx = a.shape[-2:]
    out[..., max(dy, 0):ny + min(dy, 0), max(dx, 0):nx + min(dx, 0)] = \
        a[..., max(-dy, 0):ny + min(-dy, 0), max(-dx, 0):nx + min(-dx, 0)]
    return out


def shortest_path_lengths(sc: Scenario, b: int, clearance: float, cell: float = 0.1
                          ) -> np.ndarray:
    """
    Shortest grid path [m] from every robot's start to its goal in world ``b``.

    :param clearance: the path's cells keep this much from every static surface [m].
    :param cell: grid resolution [m].
    :return: (N,) lengths [m]; ``inf`` where the goal cannot be reached.
    """
    w, h = (float(v) for v in sc.map_size[b])
    nx, ny = max(1, math.ceil(w / cell)), max(1, math.ceil(h / cell))
    ys, xs = np.meshgrid((np.arange(ny) + 0.5) * cell, (np.arange(nx) + 0.5) * cell,
                         indexing='ij')
    centres = torch.from_numpy(np.stack((xs.ravel(), ys.ravel()), -1)).to(sc.map_size.dtype)
    free = (surface_distance(sc, b, centres) > clearance).numpy().reshape(ny, nx)

    def index(xy: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        ij = (xy.double().numpy() / cell).astype(np.int64)
        return np.clip(ij[:, 1], 0, ny - 1), np.clip(ij[:, 0], 0, nx - 1)

    goal_y, goal_x = index(sc.goal[b])
    start_y, start_x = index(sc.start[b, :, :2])
    n = len(goal_y)
    passable = np.broadcast_to(free, (n, ny, nx)).copy()
    rows = np.arange(n)
    passable[rows, goal_y, goal_x] = True  # the goal and the start count as reachable cells
    passable[rows, start_y, start_x] = True
    dist = np.full((n, ny, nx), np.inf)
    dist[rows, goal_y, goal_x] = 0.0
    steps = [(dy, dx, cell * math.hypot(dy, dx)) for dy in (-1, 0, 1) for dx in (-1, 0, 1)
             if dy or dx]
    for _ in range(nx * ny):  # a wavefront: at most one sweep per cell of the longest path
        best = dist
        for dy, dx, cost in steps:
            best = np.minimum(best, _shifted(dist, dy, dx) + cost)
        best = np.where(passable, best, np.inf)
        if np.array_equal(best, dist):
            break
        dist = best
    return dist[rows, start_y, start_x]


def solvability(sc: Scenario, clearance: float, max_speed: float, dt: float = 0.1,
                cell: float = 0.1) -> dict:
    """
    Measure the shortest paths of every episode and robot against the straight line and limit.

    :param clearance: kept from the static surfaces [m] (a robot's radius plus a margin).
    :param max_speed: full speed [m/s], for the time of the longest path.
    :param dt: seconds per step of ``max_steps``.
    :return: ``ratio_p50`` / ``ratio_max`` (shortest over straight), ``longest_m``,
        ``longest_s`` (at ``max_speed``), ``limit_s`` (the smallest step limit),
        ``unreachable`` (robots whose goal no path reaches) and ``robots``.
    """
    ratios, lengths, unreachable = [], [], 0
    for b in range(sc.batch):
        length = shortest_path_lengths(sc, b, clearance, cell)
        straight = np.linalg.norm((sc.goal[b] - sc.start[b, :, :2]).double().numpy(), axis=-1)
        unreachable += int(np.isinf(length).sum())
        ok = np.isfinite(length)
        ratios.extend((length[ok] / np.maximum(straight[ok], 1e-9)).tolist())
        lengths.extend(length[ok].tolist())
    longest = max(lengths, default=math.nan)
    return {'ratio_p50': float(np.median(ratios)) if ratios else math.nan,
            'ratio_max': max(ratios, default=math.nan), 'longest_m': longest,
            'longest_s': longest / max_speed, 'limit_s': float(sc.max_steps.min()) * dt,
            'unreachable': unreachable, 'robots': sc.batch * sc.robots}
