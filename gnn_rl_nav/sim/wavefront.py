"""
Shortest paths around the true static obstacles of a world: grid wavefronts from the goals.

:func:`free_grid` marks the cells of ``cell`` metres whose centre keeps ``clearance`` from every
static surface (walls, circles, boxes); :func:`goal_fields` spreads, from every robot's goal, the
length of the shortest 8-connected grid path (steps of ``cell`` and ``sqrt(2) cell``) through
free cells: at most ~8 % longer than the true shortest path (the octile metric's worst case),
never shorter. Other robots are not obstacles here. Numpy on the grid (torch only for the
surface distances), batched over the robots of a world (no per-cell Python loop).

Used by the arena's solvability line (:mod:`gnn_rl_nav.eval.solvable`) and by the trainer's
privileged teacher (:class:`gnn_rl_nav.train.expert.GoalDistance`), never by a navigator.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import torch

from gnn_rl_nav.sim.world import box_signed_distance, Scenario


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


@dataclass(frozen=True)
class GoalFields:
    """Distance-to-goal fields of one world's robots."""

    dist: np.ndarray  # (N, ny, nx) shortest grid path from each cell to robot i's goal [m]
    free: np.ndarray  # (ny, nx) cells that keep the clearance
    cell: float  # [m]

    def index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cell (row, column) of (..., 2) world points [m], clipped to the grid."""
        return cell_index(xy, self.cell, self.free.shape)


def cell_index(xy: np.ndarray, cell: float, shape: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Cell (row, column) of (..., 2) world points [m] on a grid of ``shape``, clipped to it."""
    ij = np.floor(xy / cell).astype(np.int64)
    return np.clip(ij[..., 1], 0, shape[0] - 1), np.clip(ij[..., 0], 0, shape[1] - 1)


def free_grid(sc: Scenario, b: int, clearance: float, cell: float) -> np.ndarray:
    """(ny, nx) cells of world ``b`` whose centre keeps ``clearance`` [m] from every surface."""
    w, h = (float(v) for v in sc.map_size[b])
    nx, ny = max(1, math.ceil(w / cell)), max(1, math.ceil(h / cell))
    ys, xs = np.meshgrid((np.arange(ny) + 0.5) * cell, (np.arange(nx) + 0.5) * cell,
                         indexing='ij')
    centres = torch.from_numpy(np.stack((xs.ravel(), ys.ravel()), -1)).to(sc.map_size.dtype)
    return (surface_distance(sc, b, centres) > clearance).numpy().reshape(ny, nx)


def goal_fields(sc: Scenario, b: int, clearance: float, cell: float = 0.1) -> GoalFields:
    """
    Wavefronts from every robot's goal in world ``b``.

    :param clearance: the paths' cells keep this much from every static surface [m].
    :param cell: grid resolution [m].
    :return: the fields; ``inf`` in cells no free path joins to the goal. The goal and start
        cells count as free for their own robot.
    """
    free = free_grid(sc, b, clearance, cell)
    ny, nx = free.shape
    fields = GoalFields(np.empty(0), free, cell)
    goal_y, goal_x = fields.index(sc.goal[b].double().numpy())
    start_y, start_x = fields.index(sc.start[b, :, :2].double().numpy())
    n = len(goal_y)
    passable = np.broadcast_to(free, (n, ny, nx)).copy()
    rows = np.arange(n)
    passable[rows, goal_y, goal_x] = True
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
    return GoalFields(dist, free, cell)
