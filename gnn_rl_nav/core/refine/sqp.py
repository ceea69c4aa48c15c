"""
The ``sqp`` backend: a feasible SQP on the QP solver DAQP, one robot at a time, numpy only.

It needs neither torch nor CasADi, so it is the navigator node's refinement on a robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import math
from typing import NamedTuple

import daqp
import numpy as np

from gnn_rl_nav.core.refine.common import RefineSettings, validate
from gnn_rl_nav.core.refine.geometry import (
    closest_xy,
    min_slack,
    norm_xy,
    norms,
    required,
    segment_distances,
    slack,
)
from gnn_rl_nav.core.refine.row import RowRefiner
from gnn_rl_nav.core.refine.start import candidates, feasible_start, verified

REPAIR_NEAR = 0.6  # [m] slack from Q_ref of the points that choose the repair's starts
REPAIR_STARTS = 2  # candidates the repair starts from, largest slack first
# a repair start is given up after REPAIR_SLOW_STEPS steps in a row that each removed less than
# REPAIR_SLOW of the squared violation: in 6,000 bench_refine cases (0, 6 and 20 neighbours)
# such a start was never repaired later, and a failing row spends most of its time there (one
# slow step alone is not enough: a start was repaired after a step that removed 6 %)
REPAIR_SLOW = 0.1
REPAIR_SLOW_STEPS = 2
# every k-th point (the scan's are in beam order) probes the candidates' slack in the repair's
# choice of starts: a speed setting only, the choice is the same for any
PROBE_STRIDE = 16
PROBE_CHUNK = 8  # candidates whose exact slack is computed at once


@dataclass(frozen=True)
class SqpSettings:
    """
    Settings of the ``sqp`` backend (validated on construction).

    :param max_iter: SQP iterations (one QP each) per row.
    :param repair_iter: iterations of the repair phase for a row without a verified start.
    :param segment_points: points each segment is constrained against in one QP (those of
        least slack at the current iterate).
    :param start_inflation: the start path keeps ``d_safe`` plus this from every point [m].
    :param inflation: a QP aims at up to ``r + inflation`` so that its step verifies despite
        the curvature of the distances [m].
    :param trust: initial trust radius: largest move of one coordinate per step [m].
    :param step_tol: stop when a step moves no coordinate by more than this, or when the trust
        radius of rejected steps falls below ten times this [m].
    :param cost_tol: stop when a step lowers the cost by less than this share of it.
    :param elastic: weight of the squared violation in the repair phase's QPs [1/m^2].
    :param curvature: re-solve each QP with the Lagrangian's curvature from its multipliers
        (:func:`_lagrangian_hessian`).
    :param hessian_floor: smallest eigenvalue that Hessian keeps.
    """

    max_iter: int = 8
    repair_iter: int = 8
    segment_points: int = 8
    # 1 cm as Ipopt's: with 0 (starts touching d_safe) robots timed out in 67.5 % of sparse
    # tb3 runs (seed 7, 20 episodes; ipopt 2.5 %), with 1 cm 2.5 %
    start_inflation: float = 0.01
    inflation: float = 0.0
    trust: float = 0.2
    step_tol: float = 1e-4
    cost_tol: float = 1e-4
    elastic: float = 1e4
    curvature: bool = False
    hessian_floor: float = 0.2

    def __post_init__(self):
        validate(self, ints=('max_iter', 'repair_iter', 'segment_points'),
                 positive=('trust', 'step_tol', 'elastic', 'hessian_floor'), flags=('curvature',),
                 non_negative=('start_inflation', 'inflation', 'cost_tol'),
                 units={'start_inflation': 'm', 'inflation': 'm', 'trust': 'm',
                        'step_tol': 'm'})


class _Eval(NamedTuple):
    """
    One path's segments against the row's points.

    What the check of a step and the next linearisation both need, so that an accepted step's
    evaluation is not computed again. The values are those of ``slack``, bit for bit
    (:func:`~gnn_rl_nav.core.refine.geometry.closest_xy`).

    ``sl``, ``t``, ``d``: (n, M) slack [m], projection parameter, distance [m]; ``w``: (2, n, M)
    point minus closest segment point [m]; ``e``: (2, n, 1) segment vectors [m]; ``len2``:
    (n, 1) squared segment lengths [m^2].
    """

    sl: np.ndarray
    t: np.ndarray
    w: np.ndarray
    d: np.ndarray
    e: np.ndarray
    len2: np.ndarray


def _evaluate(x: np.ndarray, pxy: np.ndarray, req: np.ndarray) -> _Eval:
    """Evaluate path ``x`` (n, 2) against points ``pxy`` (2, M) [m], ``req`` (n, M) [m]."""
    t, w, e, len2 = closest_xy(x, pxy)
    d = norm_xy(w)
    return _Eval(d - req, t, w, d, e, len2)


@lru_cache(maxsize=64)
def _layout(n: int, kk: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Where a row's coefficients go in a flat constraint matrix of ``n * kk`` rows, ``2n + 3`` wide.

    Columns ``0 .. 2n-1`` are the path's coordinates, ``2n`` the repair's elastic variable and
    the last two take the first segment's coefficients of the fixed robot (then dropped).

    :return: flat positions (2, n, kk) of ``t u`` and of ``(1 - t) u`` (x, then y), and the
        (n, 1) segment numbers.
    """
    width = 2 * n + 3
    j = np.arange(n)[:, None]
    row = (j * kk + np.arange(kk)[None]) * width
    xy = np.arange(2)[:, None, None]
    out = (row + 2 * j + xy, row + (2 * j - 2) % width + xy, j)
    for a in out:
        a.setflags(write=False)
    return out


def _linearised(ev: _Eval, req: np.ndarray, k: int, inflation: float, keep: bool,
                elastic: bool = False, want_curv: bool = False):
    """
    Linearised clearance constraints ``A dx <= b`` of the ``k`` pairs of least slack per segment.

    With ``t`` the projection parameter and ``u`` the unit vector from the closest segment point
    to the obstacle point, ``d(x + dx) ~ d + (1 - t) u . da + t u . db`` with a sign flip
    (``dd/da = -(1 - t) u``, ``dd/db = -t u``), so ``d + J dx >= aim`` reads
    ``(1 - t) u . da + t u . db <= d - aim``.

    :param ev: the iterate's evaluation (:func:`_evaluate`); ``req``: (n, M) [m].
    :param keep: aim at ``min(r + inflation, max(d, r))`` (``x`` satisfies its own
        linearisation); else at ``r + inflation`` (the repair phase).
    :param elastic: add the column ``-1`` of the repair's elastic variable.
    :param want_curv: also return what :func:`_lagrangian_hessian` needs (else None).
    :return: ``A`` (R, 2n or 2n + 1), ``b`` (R,), the curvature data or None.
    """
    n, m = ev.sl.shape
    if m > k:
        idx = ev.sl.argpartition(k - 1, axis=1)[:, :k]  # (n, k)
        kk = k
    else:
        idx = np.broadcast_to(np.arange(m), (n, m))
        kk = m
    pos_t, pos_rest, seg = _layout(n, kk)
    flat = idx + _row_starts(n, m)  # (n, kk) into the flattened (n, M) arrays
    t, d, r = ev.t.take(flat), ev.d.take(flat), req.take(flat)
    w = ev.w.reshape(2, n * m).take(flat, axis=1)  # (2, n, kk)
    if d.min() < 1e-9:
        # a point on the segment: push it off along the segment's left normal
        inv_len = 1.0 / np.sqrt(ev.len2)
        normal = np.stack((-ev.e[1] * inv_len, ev.e[0] * inv_len))
        u = np.where(d < 1e-9, normal, w * (1.0 / np.maximum(d, 1e-9)))
    else:
        u = w * (1.0 / d)  # (2, n, kk)
    if inflation == 0.0:
        aim = r  # (= min(r, max(d, r)), bit for bit)
    else:
        aim = np.minimum(r + inflation, np.maximum(d, r)) if keep else r + inflation
    a = np.zeros((n * kk, 2 * n + 3))
    flat_a = a.reshape(-1)
    flat_a[pos_t] = t * u
    flat_a[pos_rest] = (1.0 - t) * u
    if elastic:
        a[:, 2 * n] = -1.0
    curv = None
    if want_curv:
        curv = {'seg': np.broadcast_to(seg, (n, kk)).reshape(-1), 't': t.reshape(-1),
                'ux': u[0].reshape(-1), 'uy': u[1].reshape(-1), 'd': d.reshape(-1)}
    return a[:, :2 * n + int(elastic)], (d - aim).reshape(-1), curv


@lru_cache(maxsize=256)
def _row_starts(n: int, m: int) -> np.ndarray:
    """(n, 1) index of each segment's first entry in a flattened (n, m) array."""
    out = np.arange(n)[:, None] * m
    out.setflags(write=False)
    return out


@lru_cache(maxsize=64)
def _fixed(nv: int, rows: int, elastic: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the QP's Hessian (``2 I``, or with the elastic variable's ``2 elastic``), -inf bounds.

    Read-only: DAQP takes only writable buffers, so a caller passes a copy of ``h``.
    """
    h = 2.0 * np.eye(nv) if elastic <= 0.0 else np.diag(np.r_[np.full(nv, 2.0), 2.0 * elastic])
    low = np.full(rows, -1e30)
    h.setflags(write=False)
    low.setflags(write=False)
    return h, low


def _lagrangian_hessian(lam: np.ndarray, curv: dict, n: int, floor: float) -> np.ndarray:
    """
    ``2 I - sum_i lam_i d''_i`` of the pairs with a multiplier, kept positive definite.

    The distance of a pair with its closest point ``c = (1 - t) a + t b`` held fixed has the
    second derivative ``(w w^T) (x) (I - u u^T) / d`` over ``(a, b)``, ``w = (1 - t, t)``: its
    tangential curvature. Without it (``H = 2 I``) a step along an active constraint is about
    half as long as it should be and the iterates creep towards the optimum. Eigenvalues below
    ``floor`` are lifted to it (``d'' >= 0``, so the sum can make ``H`` indefinite).
    """
    h = 2.0 * np.eye(2 * n)
    for i in np.flatnonzero(lam > 1e-9):
        j, t, d = int(curv['seg'][i]), curv['t'][i], max(curv['d'][i], 1e-3)
        u = np.array((curv['ux'][i], curv['uy'][i]))
        pm = (np.eye(2) - np.outer(u, u)) * (lam[i] / d)
        h[2 * j:2 * j + 2, 2 * j:2 * j + 2] -= t * t * pm
        if j > 0:
            h[2 * j - 2:2 * j, 2 * j - 2:2 * j] -= (1.0 - t) ** 2 * pm
            h[2 * j - 2:2 * j, 2 * j:2 * j + 2] -= t * (1.0 - t) * pm
            h[2 * j:2 * j + 2, 2 * j - 2:2 * j] -= t * (1.0 - t) * pm
    low = float(np.linalg.eigvalsh(h)[0])
    if low < floor:
        h += (floor - low) * np.eye(2 * n)
    return h


def _largest_slack(cand: np.ndarray, pts: np.ndarray, req: np.ndarray,
                   count: int) -> np.ndarray:
    """
    Return the ``count`` candidates of largest min slack, largest first (ties: lower first).

    As ``argsort(-min_slack(slack(cand, pts, req[None])), kind='stable')[:count]``, without
    checking every candidate against every point: the slack from every
    :data:`PROBE_STRIDE`-th point bounds a candidate's from above, and candidates are checked
    exactly in the order of that bound, :data:`PROBE_CHUNK` at a time, while their bound
    reaches the ``count``-th largest exact slack so far. A candidate left out has a bound,
    hence a slack, below that, so it cannot be in the answer.

    :param cand: (C, n, 2) [m]; ``pts``: (M, 2) [m]; ``req``: (n, M) [m].
    """
    c = cand.shape[0]
    count = min(count, c)
    if c == 0 or pts.shape[0] == 0:
        return np.arange(count)
    probe = slice(None, None, PROBE_STRIDE)
    bound = min_slack(slack(cand, pts[probe], req[None, :, probe]))  # (C,) >= exact
    todo = np.argsort(-bound, kind='stable')
    bound = bound[todo]
    exact = np.full(c, -math.inf)
    done = 0
    while todo.size:
        if done >= count:  # only a candidate that can reach the count-th largest
            keep = bound >= np.partition(exact, c - count)[c - count]
            todo, bound = todo[keep], bound[keep]
            if not todo.size:
                break
        chunk = todo[:PROBE_CHUNK]
        exact[chunk] = min_slack(slack(cand[chunk], pts, req[None]))
        done += chunk.size
        todo, bound = todo[PROBE_CHUNK:], bound[PROBE_CHUNK:]
    return np.argsort(-exact, kind='stable')[:count]


class SqpRefiner(RowRefiner):
    """
    Feasible SQP for Eq. 11 on one robot: the path it returns keeps the clearance everywhere.

    1. *Start*: the verified candidate closest to Q_ref
       (:func:`~gnn_rl_nav.core.refine.start.feasible_start` with ``d_safe +
       start_inflation``), or the caller's ``x0`` where it keeps ``d_safe`` and is closer.
       Without either, a *repair* phase starts from the :data:`REPAIR_STARTS` candidates of
       largest slack (from the points within :data:`REPAIR_NEAR` of Q_ref's segments): QPs that
       move it least (``min ||dx||^2 + elastic e^2`` with the linearised constraints relaxed
       by ``e >= 0``, so always feasible) towards the clearance, each step taken if it lowers
       the sum of squared violations, until the path verifies (then step 2), or
       ``repair_iter`` QPs are spent or :data:`REPAIR_SLOW_STEPS` steps in a row each removed
       less than :data:`REPAIR_SLOW` of it (then the next start; after the last, the row fails:
       the robot turns in place).
    2. *Steps*: around the iterate ``x`` the ``segment_points`` points of least slack per
       segment are linearised (see :func:`_linearised`; ``r_aim = min(r + inflation, max(d(x),
       r))``, so ``x`` satisfies its own linearisation); DAQP solves ``min ||x' - Q_ref||^2``
       over that polytope, the box ``|x' - Q_ref| <= max_shift`` and a trust region. The step
       is taken if ``x'`` keeps the clearance from *every* point and costs no more, else the
       half and quarter step are tried, else the trust radius halves.
    3. It stops when a step moves less than ``step_tol``, lowers the cost by less than
       ``cost_tol`` of it, or after ``max_iter`` QPs; the last accepted iterate is returned,
       so the result costs no more than the start and is verified.

    Why: Ipopt spends 0.2-0.5 ms per iteration here on MUMPS and CasADi overhead; a dense
    dual active-set QP of 10 variables and ~40 constraints takes microseconds, and numpy does
    the rest. On a robot's ~100 points numpy's cost is its calls, not their arithmetic, so the
    evaluation of an accepted step is reused for the next linearisation (:class:`_Eval`), x
    and y are stacked (half the calls), and the start search and the repair's choice of starts
    leave out candidates by bounds that cannot change their answer: the backend returns what it
    returned before, bit for bit (``test/fixtures/sqp_golden.json``).

    ``last_stats``: ``'used'`` (``'sqp'``, ``'start'``, ``'warm_start'``, ``'repair'``,
    ``'failed'`` or ``'unchanged'``), ``'iterations'``, ``'qp_failures'``.
    """

    name = 'sqp'

    def __init__(self, problem: RefineSettings | None = None,
                 settings: SqpSettings | None = None):
        """:param problem: the shared problem settings; ``settings``: the SQP's own."""
        self.problem = problem or RefineSettings()
        self.settings = settings or SqpSettings()
        self.last_stats: dict = {}

    def _start_row(self, n: int) -> None:
        self.last_stats = {'used': 'unchanged', 'iterations': 0, 'qp_failures': 0}

    def _solve_row(self, ref: np.ndarray, pts: np.ndarray, margin: np.ndarray, req: np.ndarray,
                   d_safe: float, x0: np.ndarray | None,
                   ref_dist: np.ndarray | None = None) -> np.ndarray | None:
        p, s = self.problem, self.settings
        n = ref.shape[0]
        # a point out of reach of every path in the box can never be violated: drop it
        reach = float(norms(ref).max()) + math.sqrt(2.0) * p.max_shift
        near = norms(pts) - req.max(0) <= reach
        pts, margin, req = pts[near], margin[near], req[:, near]
        ref_dist = segment_distances(ref, pts) if ref_dist is None else ref_dist[:, near]
        start_req = required(pts, margin, d_safe + s.start_inflation, n) \
            if s.start_inflation > 0.0 else req
        cand = candidates(ref)
        cand = cand[np.abs(cand - ref).max((-2, -1)) <= p.max_shift]
        x, found = feasible_start(ref, pts, start_req, p.max_shift, cand, ref_dist)
        used = 'start' if found else 'failed'
        cost = float(((x - ref) ** 2).sum()) if found else math.inf
        if x0 is not None and np.abs(x0 - ref).max() <= p.max_shift \
                and verified(x0[None], pts, req, p.feas_tol)[0]:
            warm_cost = float(((x0 - ref) ** 2).sum())
            if warm_cost < cost:
                x, cost, used = x0.copy(), warm_cost, 'warm_start'
        ref_slack = ref_dist - req  # (= slack(ref, pts, req))
        if used == 'failed':
            x = self._repair(ref, pts, req, cand, ref_slack)
            if x is None:
                self.last_stats['used'] = 'failed'
                return None
            cost, used = float(((x - ref) ** 2).sum()), 'repair'
        # every later iterate costs no more, so its points lie within sqrt(cost) of Q_ref's:
        # a point farther than that plus its clearance from Q_ref's segments stays clear
        tube = math.sqrt(cost) + p.feas_tol
        keep = (ref_slack <= tube).any(0)
        return self._iterate(ref, pts[keep], req[:, keep], x, cost, used)

    def _qp(self, f: np.ndarray, a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray,
            elastic: float = 0.0, h: np.ndarray | None = None, lam_out: list | None = None):
        """
        Solve ``min dx^2 + f dx`` s.t. ``a dx <= b``, ``lo <= dx <= hi``; the step or None.

        :param elastic: > 0: the constraints become ``a dx <= b + e``, ``e >= 0``, with
            ``elastic * e^2`` added to the cost (always feasible: the least-violation step);
            ``a`` then already holds the column ``-1`` of ``e`` (``_linearised(elastic=True)``).
        """
        nv = f.shape[0]
        fixed_h, low = _fixed(nv, b.shape[0], elastic)
        if h is None:
            h = fixed_h.copy()
        if elastic > 0.0:
            f = np.concatenate((f, (0.0,)))
            lo, hi = np.concatenate((lo, (0.0,))), np.concatenate((hi, (1e30,)))
        bu = np.concatenate((hi, b))
        bl = np.concatenate((lo, low))
        # (a is a column slice: a copy, as older DAQP wrappers take only C-contiguous arrays)
        step, _, flag, info = daqp.solve(h, f, np.ascontiguousarray(a), bu, bl)
        if flag < 1:
            self.last_stats['qp_failures'] += 1
            return None
        if lam_out is not None:
            lam_out.append(np.asarray(info['lam'])[len(lo):])
        return np.asarray(step)[:nv]

    def _repair(self, ref: np.ndarray, pts: np.ndarray, req: np.ndarray, cand: np.ndarray,
                ref_slack: np.ndarray) -> np.ndarray | None:
        """
        Step 1's repair: a verified path from the candidates of largest slack, or None.

        :param cand: the start candidates inside the box; ``ref_slack``: Q_ref's slack (n, M).
        """
        # the starts are the candidates of largest slack from the points within REPAIR_NEAR of
        # Q_ref's segments (those that block it; the repair's steps see every point)
        near = (ref_slack <= REPAIR_NEAR).any(0)
        pxy = np.ascontiguousarray(pts.T)
        for k in _largest_slack(cand, pts[near], req[:, near], REPAIR_STARTS):
            x = self._repair_from(cand[k], ref, pxy, req)
            if x is not None:
                return x
        return None

    def _repair_from(self, x: np.ndarray, ref: np.ndarray, pxy: np.ndarray,
                     req: np.ndarray) -> np.ndarray | None:
        p, s = self.problem, self.settings
        n = ref.shape[0]
        ev = _evaluate(x, pxy, req)
        if float(ev.sl.min()) >= -p.feas_tol:  # (a start search with an inflated clearance)
            return x
        merit = float((np.minimum(ev.sl, 0.0) ** 2).sum())  # [m^2]
        zero = np.zeros(2 * n)
        rf = ref.reshape(-1)
        rlo, rhi = rf - p.max_shift, rf + p.max_shift
        slow = 0  # steps in a row that removed less than REPAIR_SLOW of the violation
        for _ in range(s.repair_iter):
            self.last_stats['iterations'] += 1
            a, b, _ = _linearised(ev, req, s.segment_points, s.inflation, keep=False,
                                  elastic=True)
            xf = x.reshape(-1)
            lo, hi = np.maximum(-p.max_shift, rlo - xf), np.minimum(p.max_shift, rhi - xf)
            step = self._qp(zero, a, b, lo, hi, elastic=s.elastic)
            if step is None:
                return None
            step = step.reshape(n, 2)
            for frac in (1.0, 0.5, 0.25):
                c = x + step if frac == 1.0 else x + frac * step
                ev_c = _evaluate(c, pxy, req)
                merit_c = float((np.minimum(ev_c.sl, 0.0) ** 2).sum())
                if merit_c < merit:  # less squared violation over all pairs
                    slow = slow + 1 if merit_c > (1.0 - REPAIR_SLOW) * merit else 0
                    x, ev, merit = c, ev_c, merit_c
                    break
            else:
                return None
            if float(ev.sl.min()) >= -p.feas_tol:
                return x
            if slow >= REPAIR_SLOW_STEPS:  # stalled: the next start, or the row fails
                return None
        return None

    def _iterate(self, ref, pts, req, x, cost, used):
        p, s = self.problem, self.settings
        n = ref.shape[0]
        trust = s.trust
        pxy = np.ascontiguousarray(pts.T)  # (2, M)
        ev = _evaluate(x, pxy, req)
        rf = ref.reshape(-1)
        rlo, rhi = rf - p.max_shift, rf + p.max_shift
        lin = None  # the linearisation at x, kept while a rejected step leaves x where it is
        for _ in range(s.max_iter):
            self.last_stats['iterations'] += 1
            if lin is None:
                lin = _linearised(ev, req, s.segment_points, s.inflation, keep=True,
                                  want_curv=s.curvature)
            a, b, curv = lin
            xf = x.reshape(-1)
            lo, hi = np.maximum(-trust, rlo - xf), np.minimum(trust, rhi - xf)
            f = 2.0 * (x - ref).reshape(-1)
            lam: list = []
            step = self._qp(f, a, b, lo, hi, lam_out=lam if s.curvature else None)
            if step is None:
                break
            if s.curvature and lam[0].max(initial=0.0) > 1e-9:
                # the same QP with the Lagrangian's curvature from its own multipliers
                h = _lagrangian_hessian(lam[0], curv, n, s.hessian_floor)
                better = self._qp(f, a, b, lo, hi, h=h)
                step = step if better is None else better
            step = step.reshape(n, 2)
            biggest = float(np.abs(step).max())
            moved = False
            for frac in (1.0, 0.5, 0.25):
                c = x + step if frac == 1.0 else x + frac * step
                c_cost = float(((c - ref) ** 2).sum())
                if c_cost > cost:
                    continue
                ev_c = _evaluate(c, pxy, req)
                if float(ev_c.sl.min()) >= -p.feas_tol:
                    gain = cost - c_cost
                    x, ev, cost, moved, lin = c, ev_c, c_cost, True, None
                    used = 'sqp' if used in ('start', 'warm_start') else used
                    break
            if not moved:
                trust = 0.5 * biggest
                if trust < 10.0 * s.step_tol:  # what is left to gain is below a millimetre
                    break
                continue
            if biggest < s.step_tol or gain < s.cost_tol * cost:
                break
            if frac == 1.0 and biggest >= 0.99 * trust:  # the trust region held it back
                trust = min(2.0 * trust, p.max_shift)
        self.last_stats['used'] = used
        return x
