"""
Detours out of local minima: a remembered wall map and a planned way around it.

The policy sees 3.5 m of LiDAR and the straight direction to its goal. A wall between the robot
and the goal that is longer than the scan's reach (a dividing wall with its door out of sight,
the bottom of a U-shaped trap, the far side of a block) is a local minimum it cannot leave: it
drives up to the wall and dithers there. The detour is the navigator's way out, in every
pipeline variant (``NavigatorSettings.detour``; not in the paper):

1. **Stall.** Per robot, the goal distance must shrink by ``progress_m`` within ``stall_s``;
   a robot that fails that has stalled (crowds stall robots too, so a stall alone changes
   nothing).
2. **Memory.** From its first stall on, a robot remembers its scan returns in a grid of
   ``cell`` metres in the world (odometry) frame, each cell with the time it was last hit;
   cells not hit for ``memory_s`` are forgotten. Returns within ``dynamic_radius`` of a known
   robot (every fleet state it holds, not only the K the policy sees) are that robot's body
   and are not remembered; a remembered cell that a newer scan sees through (its beam and the
   two beside it reach ``clear_margin`` beyond it) is forgotten at once (a robot whose state
   was late or drifted, a person walking by). Each scan is remembered once, placed with the
   pose at its time (the tick's pose moved back by the robot's own velocity times the scan's
   age: a 5 Hz scan read while turning would otherwise smear walls by decimetres).
3. **Blocked.** A stalled robot whose straight segment to the goal passes within
   ``robot_radius + clearance`` of a remembered return starts a detour; otherwise (a crowd) its
   stall timer restarts.
4. **Plan.** A* over the grid, 8-connected, through the cells that keep ``robot_radius +
   clearance`` from every remembered return; cells never seen count as free (an optimistic
   plan: it goes round what the robot has seen and learns the rest on the way). Replanned
   every ``replan_s`` with what the robot saw since.
5. **Carrot.** The policy is given, instead of the goal, the point in the direction of the plan
   point ``lookahead`` metres ahead, at the plan's remaining length (so it keeps its cruising
   speed: the network's goal input saturates at 5 m). The rest of the pipeline (APF,
   refinement, follower) is unchanged.
6. **Leave.** The detour ends when the straight segment to the goal is clear again, or when no
   plan exists (the goal is walled in as far as the robot knows); the stall timer restarts.

Batched over R rows (robots) for the simulator, one row for the node. numpy only; the per-row
work (memory, planning) runs only for robots that have stalled. Positions are world-frame
``(x, y)`` [m], yaws [rad], times [s] on one clock per row.
"""

from __future__ import annotations

from dataclasses import dataclass
import heapq
import math

import numpy as np

from gnn_rl_nav.core.observation import ObservationSpec
from gnn_rl_nav.core.robot import BURGER

NO_RETURN_EPS = 1e-6  # [m] a range this close to range_max is "no return"
SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class DetourSettings:
    """When a robot detours and how its plan is built."""

    stall_s: float = 4.0  # [s] no progress this long: the robot has stalled
    progress_m: float = 0.25  # [m] progress = the goal distance shrank this much
    memory_s: float = 30.0  # [s] a remembered return not hit again for this long is forgotten
    cell: float = 0.15  # [m] grid cell
    clearance: float = 0.15  # [m] the plan keeps robot_radius + this from remembered returns
    robot_radius: float = BURGER.radius  # [m]
    # [m] returns this close to a known robot are its body: R 0.105 m plus its motion in a late
    # state plus the drift between two robots' odometry (~0.1 m a minute each under tb3)
    dynamic_radius: float = 0.6
    clear_margin: float = 0.3  # [m] a newer scan that reaches this far beyond a cell clears it
    lookahead: float = 1.2  # [m] carrot distance along the plan
    replan_s: float = 1.0  # [s] between plans of a detouring robot
    margin: float = 4.0  # [m] the grid reaches this far beyond the robot and the goal
    max_cells: int = 400  # cells per side at most (60 m at 0.15 m)
    max_expansions: int = 12_000  # A* gives up after this many cells (no plan: no detour)
    # [-] cost factor of the cells on the other side of the robot-goal line than the detour's:
    # a detour keeps to the side it took (the one the robot was heading to when it started)
    # unless the other way is this much shorter; without it, each newly seen stretch of wall
    # flips the plan to the other end and the robot shuttles between the two
    other_side_cost: float = 1.5

    def __post_init__(self) -> None:
        for name in ('stall_s', 'memory_s', 'cell', 'robot_radius', 'lookahead', 'replan_s',
                     'margin'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be > 0, got {value}')
        for name in ('progress_m', 'clearance', 'dynamic_radius', 'clear_margin'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f'{name} must be >= 0, got {value}')
        if not (math.isfinite(self.other_side_cost) and self.other_side_cost >= 1.0):
            raise ValueError(f'other_side_cost must be >= 1, got {self.other_side_cost}')
        if self.max_cells < 16 or self.max_expansions < 100:
            raise ValueError('max_cells must be >= 16 and max_expansions >= 100')

    @property
    def inflation(self) -> float:
        """[m] what the plan keeps from every remembered return (centre to return)."""
        return self.robot_radius + self.clearance


class WallMemory:
    """One robot's remembered returns: a grid of last-hit times around its start and goal."""

    def __init__(self, settings: DetourSettings, pos: np.ndarray, goal: np.ndarray) -> None:
        s = settings
        self.settings = s
        span = np.abs(goal - pos) + 2.0 * s.margin
        n = int(min(s.max_cells, max(32, math.ceil(float(span.max()) / s.cell))))
        self.n = n
        self.origin = (pos + goal) / 2.0 - n * s.cell / 2.0  # [m] corner of cell (0, 0)
        self.hit = np.full((n, n), -np.inf, dtype=np.float64)  # [s] last hit of each cell
        # cell centres within the inflation of a return's cell centre (a free centre keeps at
        # least the inflation less half a cell diagonal from the return itself: the plan is a
        # guide; the refinement keeps d_safe from every scan point)
        r = s.inflation / s.cell
        k = math.ceil(r)
        self._disc = [(dy, dx) for dy in range(-k, k + 1) for dx in range(-k, k + 1)
                      if dy * dy + dx * dx <= r * r]

    def cell_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(row, col, inside) of (..., 2) world points [m]."""
        ij = np.floor((np.asarray(xy, dtype=np.float64) - self.origin) / self.settings.cell)
        ij = ij.astype(np.int64)
        inside = (ij >= 0).all(-1) & (ij < self.n).all(-1)
        return ij[..., 1], ij[..., 0], inside

    def centre(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        """World (x, y) [m] of cell centres."""
        c = self.settings.cell
        return self.origin + (np.stack((col, row), -1) + 0.5) * c

    def add(self, now: float, points: np.ndarray, others: np.ndarray) -> None:
        """Remember (M, 2) world-frame returns, less those within dynamic_radius of others."""
        if not len(points):
            return
        if len(others):
            d2 = ((points[:, None, :] - others[None, :, :]) ** 2).sum(-1).min(-1)
            points = points[d2 > self.settings.dynamic_radius ** 2]
        row, col, inside = self.cell_of(points)
        self.hit[row[inside], col[inside]] = now

    def clear_seen_through(self, now: float, at: np.ndarray, yaw: float, scan: np.ndarray,
                           spec: ObservationSpec) -> int:
        """
        Forget remembered cells a newer scan sees through; return how many.

        A cell within the scan's reach whose beam, and the beams on either side of it, all
        reach ``clear_margin`` beyond it (or read no return) held something that has gone: a
        robot that drove on (its state was not known, or its odometry and ours drift apart
        more than ``dynamic_radius``), a person. The neighbouring beams keep a wall seen at a
        grazing angle. ``at``, ``yaw``: the pose of the scan's time; ``scan`` (beams,) [m].
        """
        s = self.settings
        rows, cols = np.nonzero(self.hit > now - s.memory_s)
        if not len(rows):
            return 0
        rel = self.centre(rows, cols) - at
        dist = np.linalg.norm(rel, axis=-1)
        near = (dist > spec.range_min) & (dist < spec.range_max - s.clear_margin)
        if not near.any():
            return 0
        rows, cols, rel, dist = rows[near], cols[near], rel[near], dist[near]
        beams = len(scan)
        k = np.rint((np.arctan2(rel[:, 1], rel[:, 0]) - yaw) * beams / (2.0 * math.pi))
        k = k.astype(np.int64) % beams
        reach = np.minimum(np.minimum(scan[k], scan[(k - 1) % beams]), scan[(k + 1) % beams])
        gone = reach > dist + s.clear_margin
        self.hit[rows[gone], cols[gone]] = -np.inf
        return int(gone.sum())

    def occupied(self, now: float) -> np.ndarray:
        """(n, n) bool: cells with a remembered (not forgotten) return."""
        return self.hit > now - self.settings.memory_s

    def blocked(self, occ: np.ndarray) -> np.ndarray:
        """(n, n) bool: cells within the inflation of the ``occupied`` cells."""
        out = np.zeros_like(occ)
        n = self.n
        for dy, dx in self._disc:
            out[max(dy, 0):n + min(dy, 0), max(dx, 0):n + min(dx, 0)] |= \
                occ[max(-dy, 0):n + min(-dy, 0), max(-dx, 0):n + min(-dx, 0)]
        return out

    def segment_clear(self, blocked: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
        """
        Whether the segment a -> b keeps the inflation from every remembered return.

        The parts within the inflation of either end are not checked: a robot beside a wall
        (or a goal next to one) is not blocked by it.
        """
        s = self.settings
        length = float(np.linalg.norm(b - a))
        skip = s.inflation + s.cell
        if length <= 2.0 * skip:
            return True
        t = np.arange(skip, length - skip, s.cell / 2.0) / length
        pts = a + t[:, None] * (b - a)
        row, col, inside = self.cell_of(pts)
        return not bool(blocked[row[inside], col[inside]].any())

    def plan(self, blocked: np.ndarray, start: np.ndarray, goal: np.ndarray,
             occupied: np.ndarray | None = None, side: int = 0) -> np.ndarray | None:
        """
        Plan with A* from ``start`` to ``goal`` (world [m]) through the free cells.

        Near either end the inflation is waived (the robot is already there; the goal is where
        it must go), but never a cell of a remembered return itself (``occupied``): a robot
        stalled 0.3 m from a wall must not be planned through it. An end outside the grid is
        moved onto its border. ``side`` (+1 left of the start-goal line, -1 right, 0 none)
        makes the cells on the other side cost ``other_side_cost`` times more.

        :return: (L, 2) world points from the start cell to the goal cell (the goal itself
            last), or None (no way through as far as the robot knows, or too many cells).
        """
        s = self.settings
        n = self.n
        ends = []
        for p in (start, goal):
            lo, hi = self.origin + 1e-6, self.origin + n * s.cell - 1e-6
            ends.append(np.clip(p, lo, hi))
        free = ~blocked
        k = math.ceil(s.inflation / s.cell) + 1
        for p in ends:
            r, c, _ = self.cell_of(p)
            free[max(int(r) - k, 0):int(r) + k + 1, max(int(c) - k, 0):int(c) + k + 1] = True
        if occupied is not None:
            free &= ~occupied
        sr, sc, _ = self.cell_of(ends[0])
        gr, gc, _ = self.cell_of(ends[1])
        free[sr, sc] = free[gr, gc] = True
        cost = None
        if side and s.other_side_cost > 1.0:
            rows_i, cols_i = np.indices(free.shape)
            c = self.centre(rows_i, cols_i) - start
            d = goal - start
            other = np.sign(d[0] * c[..., 1] - d[1] * c[..., 0]) == -side
            cost = np.where(other, s.other_side_cost, 1.0)
        cells = _astar(free, int(sr), int(sc), int(gr), int(gc), s.max_expansions, cost=cost)
        if cells is None:
            return None
        rows, cols = np.array(cells).T
        pts = self.centre(rows, cols)
        pts[0] = start
        pts[-1] = goal
        return pts


def _astar(free: np.ndarray, sr: int, sc: int, gr: int, gc: int, max_expansions: int,
           cost: np.ndarray | None = None) -> list[tuple[int, int]] | None:
    """
    8-connected A* on a bool grid (no corner cutting); cell path or None.

    ``cost`` (same shape, >= 1) multiplies the length of every step into a cell (the octile
    heuristic stays admissible).
    """
    n = free.shape[1]
    ok = free.ravel().tolist()
    factor = cost.ravel().tolist() if cost is not None else None
    start, goal = sr * n + sc, gr * n + gc
    steps = [(-1, -1, SQRT2), (-1, 0, 1.0), (-1, 1, SQRT2), (0, -1, 1.0), (0, 1, 1.0),
             (1, -1, SQRT2), (1, 0, 1.0), (1, 1, SQRT2)]
    size = n * free.shape[0]
    g = {start: 0.0}
    parent = {start: -1}
    closed = bytearray(size)
    heap = [(0.0, 0.0, start)]
    expansions = 0
    rows = free.shape[0]
    while heap:
        _, gcur, cur = heapq.heappop(heap)
        if closed[cur]:
            continue
        if cur == goal:
            out = []
            while cur != -1:
                out.append(divmod(cur, n))
                cur = parent[cur]
            return out[::-1]
        closed[cur] = 1
        expansions += 1
        if expansions > max_expansions:
            return None
        cr, cc = divmod(cur, n)
        for dr, dc, step in steps:
            r, c = cr + dr, cc + dc
            if r < 0 or c < 0 or r >= rows or c >= n:
                continue
            nxt = r * n + c
            if closed[nxt] or not ok[nxt]:
                continue
            if dr and dc and not (ok[cr * n + c] and ok[r * n + cc]):
                continue  # no diagonal step past a blocked corner
            ng = gcur + (step * factor[nxt] if factor is not None else step)
            if ng < g.get(nxt, math.inf):
                g[nxt] = ng
                parent[nxt] = cur
                ddr, ddc = abs(r - gr), abs(c - gc)
                h = ddr + ddc + (SQRT2 - 2.0) * min(ddr, ddc)
                heapq.heappush(heap, (ng + h, ng, nxt))
    return None


class Detours:
    """The detour state of R robots (see the module docstring); one row for the node."""

    def __init__(self, rows: int, settings: DetourSettings = DetourSettings(),
                 spec: ObservationSpec = ObservationSpec()) -> None:
        self.settings = settings
        self.spec = spec
        self.rows = rows
        self.goal = np.full((rows, 2), np.nan)  # [m] the goal each row's state belongs to
        self.ref = np.full(rows, np.inf)  # [m] goal distance when the stall timer last restarted
        self.t_ref = np.zeros(rows)  # [s] when it restarted
        self.last_t = np.full(rows, -np.inf)  # [s] latest call (a clock going back resets)
        self.active = np.zeros(rows, dtype=bool)
        self.memory: dict[int, WallMemory] = {}
        self.paths: dict[int, np.ndarray] = {}  # (L, 2) world plan of each detouring row
        self.t_plan = np.full(rows, -np.inf)  # [s] of the row's latest plan
        self.t_scan = np.full(rows, -np.inf)  # [s] time of the latest scan remembered
        self.along = np.zeros(rows)  # [m] where on its plan the row was last (the carrot's base)
        self.side = np.zeros(rows, dtype=np.int64)  # the detour's side of the robot-goal line
        self.switches = np.zeros(rows, dtype=np.int64)  # plans longer than the one they replaced
        self.detours = 0  # detours started (all rows)
        angles = spec.beam_angles()
        self._cos, self._sin = np.cos(angles), np.sin(angles)

    def reset(self, rows: np.ndarray | None = None) -> None:
        """Forget the state of some rows (all by default): a new goal, a new episode."""
        rows = np.arange(self.rows) if rows is None else np.asarray(rows, dtype=np.int64)
        self.goal[rows] = np.nan
        self.ref[rows] = np.inf
        self.active[rows] = False
        self.t_plan[rows] = -np.inf
        self.t_scan[rows] = -np.inf
        for r in rows.tolist():
            self.memory.pop(r, None)
            self.paths.pop(r, None)

    def goals(self, idx: np.ndarray, now: np.ndarray, pose: np.ndarray, scan: np.ndarray,
              goal: np.ndarray, others: np.ndarray, others_mask: np.ndarray,
              vel: np.ndarray | None = None, scan_age: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the goals the policy is given, for the rows ``idx``.

        :param idx: (R',) row indices; ``now`` (R',) [s]; ``pose`` (R', 3) world (x, y, yaw);
            ``scan`` (R', beams) the newest scan in the policy convention [m]; ``goal``
            (R', 2) world [m]; ``others`` (R', M, 2) world positions of every robot the row
            knows of, ``others_mask`` (R', M) which are valid; ``vel`` (R', 2) own (v [m/s],
            w [rad/s]) and ``scan_age`` (R',) [s] place the scan at its time (None: 0).
        :return: (R', 2) world goals (the goal itself, or the detour's carrot) and (R',) bool
            detouring.
        """
        s = self.settings
        idx = np.asarray(idx, dtype=np.int64)
        now = np.asarray(now, dtype=np.float64)
        pose = np.asarray(pose, dtype=np.float64)
        goal = np.asarray(goal, dtype=np.float64)
        out = goal.copy()
        new = ~(np.abs(self.goal[idx] - goal) <= 1e-6).all(-1) | (now < self.last_t[idx])
        if new.any():
            rows = idx[new]
            self.reset(rows)
            self.goal[rows] = goal[new]
            self.t_ref[rows] = now[new]
        self.last_t[idx] = now
        pos = pose[:, :2]
        dist = np.linalg.norm(goal - pos, axis=-1)
        moved = dist < self.ref[idx] - s.progress_m
        if moved.any():
            self.ref[idx[moved]] = dist[moved]
            self.t_ref[idx[moved]] = now[moved]
        stalled = ~self.active[idx] & (now - self.t_ref[idx] > s.stall_s)
        watched = stalled | self.active[idx] | np.fromiter(
            (int(r) in self.memory for r in idx), dtype=bool, count=len(idx))
        age = np.zeros(len(idx)) if scan_age is None else np.asarray(scan_age, np.float64)
        vel = np.zeros((len(idx), 2)) if vel is None else np.asarray(vel, np.float64)
        for j in np.flatnonzero(watched).tolist():
            out[j] = self._row(int(idx[j]), float(now[j]), pose[j], scan[j], goal[j],
                               others[j][others_mask[j]], bool(stalled[j]), float(dist[j]),
                               vel[j], float(age[j]))
        return out, self.active[idx].copy()

    def hold(self, now: float) -> None:
        """Restart every row's stall clock: the robot was held (paused, a sensor stop)."""
        self.t_ref[:] = now

    def goal_of(self, now: float, pose, scan: np.ndarray, goal, others, vel=(0.0, 0.0),
                scan_age: float = 0.0) -> tuple[tuple, bool]:
        """
        Row 0's goal for the policy (the node's one robot).

        :param pose: (x, y, yaw) world; ``scan`` (beams,) newest scan, policy convention [m];
            ``goal`` (x, y) world [m]; ``others`` a sequence of world (x, y) of known robots;
            ``vel`` own (v [m/s], w [rad/s]); ``scan_age`` [s] of the scan at ``now``.
        :return: ((x, y) world goal for the policy, detouring).
        """
        # The common case without goals()'s batched bookkeeping (~0.2 ms of a Pi tick saved;
        # ~0.25 ms of this machine's cold tick where the row remembers a wall, issue 14): the
        # same goal, not stalled, not detouring; a row that remembers walls only takes the new
        # scan in, as goals() would. The same bookkeeping as goals(), which repeats it
        # harmlessly (same now, same goal) when the row needs the full path.
        s = self.settings
        gx, gy = float(goal[0]), float(goal[1])
        if abs(self.goal[0, 0] - gx) <= 1e-6 and abs(self.goal[0, 1] - gy) <= 1e-6 \
                and not now < self.last_t[0]:
            self.last_t[0] = now
            dist = math.sqrt((gx - pose[0]) ** 2 + (gy - pose[1]) ** 2)
            if dist < self.ref[0] - s.progress_m:
                self.ref[0], self.t_ref[0] = dist, now
            if not self.active[0] and not now - self.t_ref[0] > s.stall_s:
                mem = self.memory.get(0)
                if mem is not None:
                    self._remember(0, mem, now, np.asarray(pose, dtype=np.float64)[:3], scan,
                                   np.asarray(others, dtype=np.float64).reshape(-1, 2),
                                   np.asarray(vel, dtype=np.float64)[:2], float(scan_age))
                return (gx, gy), False
        pts = np.asarray(others, dtype=np.float64).reshape(1, -1, 2)
        target, active = self.goals(
            np.zeros(1, dtype=np.int64), np.array([now], dtype=np.float64),
            np.asarray(pose, dtype=np.float64)[None, :3], np.asarray(scan)[None],
            np.asarray(goal, dtype=np.float64)[None, :2], pts,
            np.ones(pts.shape[:2], dtype=bool), np.asarray(vel, dtype=np.float64)[None, :2],
            np.array([scan_age], dtype=np.float64))
        return (float(target[0, 0]), float(target[0, 1])), bool(active[0])

    def _row(self, r: int, now: float, pose: np.ndarray, scan: np.ndarray, goal: np.ndarray,
             others: np.ndarray, stalled: bool, dist: float, vel: np.ndarray, age: float
             ) -> np.ndarray:
        """Remember the scan; start, continue or end row r's detour; its goal for the policy."""
        s = self.settings
        pos = pose[:2]
        mem = self.memory.get(r)
        if mem is None:
            mem = self.memory[r] = WallMemory(s, pos, goal)
        self._remember(r, mem, now, pose, scan, others, vel, age)
        if not (stalled or self.active[r]):
            return goal
        occupied = mem.occupied(now)
        blocked = mem.blocked(occupied)
        if mem.segment_clear(blocked, pos, goal):
            self._end(r, now, dist)
            return goal
        if stalled:
            self.active[r] = True
            self.detours += 1
            d = goal - pos  # the side the robot heads to (either side when straight at it)
            cross = d[0] * math.sin(pose[2]) - d[1] * math.cos(pose[2])
            self.side[r] = 1 if cross >= 0 else -1
        if now - self.t_plan[r] >= s.replan_s or r not in self.paths:
            path = mem.plan(blocked, pos, goal, occupied, int(self.side[r]))
            self.t_plan[r] = now
            if path is None:
                self._end(r, now, dist)
                return goal
            old = self.paths.get(r)
            if old is not None and _length(path) > self._remaining(r, old, pos) + 0.5:
                self.switches[r] += 1  # a longer way than the robot was on: the wall goes on
            self.side[r] = _side(path, pos, goal, s.lookahead) or self.side[r]
            self.paths[r] = path
            self.along[r] = 0.0
        return self._carrot(r, self.paths[r], pos)

    def _remember(self, r: int, mem: WallMemory, now: float, pose: np.ndarray, scan: np.ndarray,
                  others: np.ndarray, vel: np.ndarray, age: float) -> None:
        """Take row r's scan into its wall memory once, at the pose of the scan's time."""
        spec = self.spec
        t_scan = now - age
        if not t_scan > self.t_scan[r] + 1e-6:
            return  # remembered already
        self.t_scan[r] = t_scan
        yaw = pose[2] - vel[1] * age
        mid = (pose[2] + yaw) / 2.0
        at = pose[:2] - vel[0] * age * np.array([math.cos(mid), math.sin(mid)])
        scan = np.asarray(scan, dtype=np.float64)
        hit = (scan >= spec.range_min) & (scan < spec.range_max - NO_RETURN_EPS)
        c, sn = math.cos(yaw), math.sin(yaw)
        lc = c * self._cos - sn * self._sin
        ls = sn * self._cos + c * self._sin
        pts = at + np.stack((scan * lc, scan * ls), -1)[hit]
        mem.add(now, pts, np.asarray(others, dtype=np.float64).reshape(-1, 2))
        mem.clear_seen_through(now, at, yaw, scan, spec)

    def _remaining(self, r: int, path: np.ndarray, pos: np.ndarray) -> float:
        """[m] what is left of ``path`` from the robot's place on it."""
        along = _arclength(path)
        k = int(np.searchsorted(along, self.along[r]))
        k = min(k, len(path) - 1)
        return float(np.linalg.norm(path[k] - pos)) + float(along[-1] - along[k])

    def _end(self, r: int, now: float, dist: float) -> None:
        self.active[r] = False
        self.paths.pop(r, None)
        self.ref[r] = dist
        self.t_ref[r] = now

    def _carrot(self, r: int, path: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """
        Return the policy's goal on ``path``: toward the carrot, at the plan's length.

        The robot's place on the plan is its nearest plan point within a window ahead of
        where it was last (from 0.5 m behind to 2 m ahead), so on a route round a thin wall
        the far leg, nearer across the wall, is never taken for the robot's place.
        """
        s = self.settings
        along_all = _arclength(path)
        window = np.flatnonzero((along_all >= self.along[r] - 0.5)
                                & (along_all <= self.along[r] + 2.0))
        if not len(window):
            window = np.arange(len(path))
        near = int(window[np.argmin(np.linalg.norm(path[window] - pos, axis=-1))])
        self.along[r] = along_all[near]
        rest = path[near:]
        along = _arclength(rest)
        k = int(np.searchsorted(along, s.lookahead))
        carrot = rest[min(k, len(rest) - 1)]
        remaining = float(np.linalg.norm(rest[0] - pos)) + float(along[-1])
        v = carrot - pos
        d = float(np.linalg.norm(v))
        if d < 1e-6:
            return path[-1].copy()
        return pos + v / d * max(remaining, d)


def _arclength(path: np.ndarray) -> np.ndarray:
    """(L,) [m] distance along a (L, 2) polyline to each of its points (0 at the first)."""
    return np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=-1))))


def _length(path: np.ndarray) -> float:
    """[m] the length of a (L, 2) polyline."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=-1).sum())


def _side(path: np.ndarray, start: np.ndarray, goal: np.ndarray, ahead: float) -> int:
    """Side of the start-goal line (+1 left, -1 right, 0 on it) of the plan point ``ahead`` on."""
    along = _arclength(path)
    p = path[min(int(np.searchsorted(along, ahead)), len(path) - 1)] - start
    d = goal - start
    cross = d[0] * p[1] - d[1] * p[0]
    return 0 if abs(cross) < 1e-9 else (1 if cross > 0 else -1)
