"""
The ``sqp`` backend: a feasible SQP on the QP solver DAQP, one robot at a time, numpy only.

It needs neither torch nor CasADi, so it is the navigator node's refinement on a robot.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import daqp
import numpy as np

from gnn_rl_nav.core.refine.common import RefineSettings, validate
from gnn_rl_nav.core.refine.geometry import closest, min_slack, required, slack
from gnn_rl_nav.core.refine.row import RowRefiner
from gnn_rl_nav.core.refine.start import candidates, feasible_start, verified

REPAIR_NEAR = 0.6  # [m] slack from Q_ref of the points that choose the repair's starts
REPAIR_STARTS = 2  # candidates the repair starts from, largest slack first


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


def _linearised(x: np.ndarray, pts: np.ndarray, req: np.ndarray, sl: np.ndarray, k: int,
                inflation: float, keep: bool):
    """
    Linearised clearance constraints ``A dx <= b`` of the ``k`` pairs of least slack per segment.

    With ``t`` the projection parameter and ``u`` the unit vector from the closest segment point
    to the obstacle point, ``d(x + dx) ~ d + (1 - t) u . da + t u . db`` with a sign flip
    (``dd/da = -(1 - t) u``, ``dd/db = -t u``), so ``d + J dx >= aim`` reads
    ``(1 - t) u . da + t u . db <= d - aim``.

    :param x: (n, 2) iterate [m]; ``pts``: (M, 2); ``req``, ``sl``: (n, M) [m].
    :param keep: aim at ``min(r + inflation, max(d, r))`` (``x`` satisfies its own
        linearisation); else at ``r + inflation`` (the repair phase).
    :return: ``A`` (R, 2n), ``b`` (R,).
    """
    n, m = sl.shape
    if m > k:
        idx = np.argpartition(sl, k - 1, axis=1)[:, :k]  # (n, k)
    else:
        idx = np.broadcast_to(np.arange(m), (n, m))
    px, py = pts[idx, 0], pts[idx, 1]
    r = np.take_along_axis(req, idx, 1)
    t, wx, wy, ex, ey, len2 = closest(x[:, 0], x[:, 1], px, py)
    d = np.sqrt(wx * wx + wy * wy)
    # a point on the segment: push it off along the segment's left normal
    on = d < 1e-9
    inv = 1.0 / np.maximum(d, 1e-9)
    inv_len = 1.0 / np.sqrt(len2)
    ux = np.where(on, -ey * inv_len, wx * inv)
    uy = np.where(on, ex * inv_len, wy * inv)
    aim = np.minimum(r + inflation, np.maximum(d, r)) if keep else r + inflation
    kk = idx.shape[1]
    a = np.zeros((n, kk, 2 * n))
    j = np.arange(n)
    a[j, :, 2 * j] = t * ux
    a[j, :, 2 * j + 1] = t * uy
    a[j[1:], :, 2 * j[1:] - 2] = (1.0 - t[1:]) * ux[1:]
    a[j[1:], :, 2 * j[1:] - 1] = (1.0 - t[1:]) * uy[1:]
    curv = {'seg': np.broadcast_to(j[:, None], (n, kk)).reshape(-1), 't': t.reshape(-1),
            'ux': ux.reshape(-1), 'uy': uy.reshape(-1), 'd': d.reshape(-1)}
    return a.reshape(n * kk, 2 * n), (d - aim).reshape(-1), curv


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
       the sum of squared violations, until the path verifies (then step 2) or
       ``repair_iter`` QPs are spent (the row fails: the robot turns in place).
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
    the rest.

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
                   d_safe: float, x0: np.ndarray | None) -> np.ndarray | None:
        p, s = self.problem, self.settings
        n = ref.shape[0]
        # a point out of reach of every path in the box can never be violated: drop it
        reach = float(np.linalg.norm(ref, axis=-1).max()) + math.sqrt(2.0) * p.max_shift
        near = np.linalg.norm(pts, axis=-1) - req.max(0) <= reach
        pts, margin, req = pts[near], margin[near], req[:, near]
        start_req = required(pts, margin, d_safe + s.start_inflation, n) \
            if s.start_inflation > 0.0 else req
        x, found = feasible_start(ref, pts, start_req, p.max_shift)
        used = 'start' if found else 'failed'
        cost = float(((x - ref) ** 2).sum()) if found else math.inf
        if x0 is not None and np.abs(x0 - ref).max() <= p.max_shift \
                and verified(x0[None], pts, req, p.feas_tol)[0]:
            warm_cost = float(((x0 - ref) ** 2).sum())
            if warm_cost < cost:
                x, cost, used = x0.copy(), warm_cost, 'warm_start'
        if used == 'failed':
            x = self._repair(ref, pts, req)
            if x is None:
                self.last_stats['used'] = 'failed'
                return None
            cost, used = float(((x - ref) ** 2).sum()), 'repair'
        # every later iterate costs no more, so its points lie within sqrt(cost) of Q_ref's:
        # a point farther than that plus its clearance from Q_ref's segments stays clear
        tube = math.sqrt(cost) + p.feas_tol
        keep = (slack(ref, pts, req) <= tube).any(0)
        return self._iterate(ref, pts[keep], req[:, keep], x, cost, used)

    def _box(self, x: np.ndarray, ref: np.ndarray, trust: float):
        shift = self.problem.max_shift
        xf, rf = x.reshape(-1), ref.reshape(-1)
        return np.maximum(-trust, rf - shift - xf), np.minimum(trust, rf + shift - xf)

    def _qp(self, f: np.ndarray, a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray,
            elastic: float = 0.0, h: np.ndarray | None = None, lam_out: list | None = None):
        """
        Solve ``min dx^2 + f dx`` s.t. ``a dx <= b``, ``lo <= dx <= hi``; the step or None.

        :param elastic: > 0: the constraints become ``a dx <= b + e``, ``e >= 0``, with
            ``elastic * e^2`` added to the cost (always feasible: the least-violation step).
        """
        nv = f.shape[0]
        if h is None:
            h = 2.0 * np.eye(nv)
        if elastic > 0.0:
            h = np.diag(np.r_[np.full(nv, 2.0), 2.0 * elastic])
            f = np.r_[f, 0.0]
            a = np.c_[a, -np.ones(a.shape[0])]
            lo, hi = np.r_[lo, 0.0], np.r_[hi, 1e30]
        bu = np.concatenate((hi, b))
        bl = np.concatenate((lo, np.full(b.shape, -1e30)))
        step, _, flag, info = daqp.solve(h, f, a, bu, bl)
        if flag < 1:
            self.last_stats['qp_failures'] += 1
            return None
        if lam_out is not None:
            lam_out.append(np.asarray(info['lam'])[len(lo):])
        return np.asarray(step)[:nv]

    def _repair(self, ref: np.ndarray, pts: np.ndarray, req: np.ndarray) -> np.ndarray | None:
        """Step 1's repair: a verified path from the candidates of largest slack, or None."""
        p = self.problem
        cand = candidates(ref)
        cand = cand[np.abs(cand - ref).max((-2, -1)) <= p.max_shift]
        # the starts are the candidates of largest slack from the points within REPAIR_NEAR of
        # Q_ref's segments (those that block it; the repair's steps see every point)
        near = (slack(ref, pts, req) <= REPAIR_NEAR).any(0)
        worst = min_slack(slack(cand, pts[near], req[None, :, near]))
        for k in np.argsort(-worst, kind='stable')[:REPAIR_STARTS]:
            x = self._repair_from(cand[k], ref, pts, req)
            if x is not None:
                return x
        return None

    def _repair_from(self, x: np.ndarray, ref: np.ndarray, pts: np.ndarray,
                     req: np.ndarray) -> np.ndarray | None:
        p, s = self.problem, self.settings
        n = ref.shape[0]
        sl = slack(x, pts, req)
        if float(sl.min()) >= -p.feas_tol:  # (a start search with an inflated clearance)
            return x
        merit = float((np.minimum(sl, 0.0) ** 2).sum())  # [m^2]
        zero = np.zeros(2 * n)
        for _ in range(s.repair_iter):
            self.last_stats['iterations'] += 1
            a, b, _ = _linearised(x, pts, req, sl, s.segment_points, s.inflation, keep=False)
            lo, hi = self._box(x, ref, p.max_shift)
            step = self._qp(zero, a, b, lo, hi, elastic=s.elastic)
            if step is None:
                return None
            step = step.reshape(n, 2)
            for frac in (1.0, 0.5, 0.25):
                c = x + frac * step
                sl_c = slack(c, pts, req)
                merit_c = float((np.minimum(sl_c, 0.0) ** 2).sum())
                if merit_c < merit:  # less squared violation over all pairs
                    x, sl, merit = c, sl_c, merit_c
                    break
            else:
                return None
            if float(sl.min()) >= -p.feas_tol:
                return x
        return None

    def _iterate(self, ref, pts, req, x, cost, used):
        p, s = self.problem, self.settings
        n = ref.shape[0]
        trust = s.trust
        sl = slack(x, pts, req)
        for _ in range(s.max_iter):
            self.last_stats['iterations'] += 1
            a, b, curv = _linearised(x, pts, req, sl, s.segment_points, s.inflation, keep=True)
            lo, hi = self._box(x, ref, trust)
            f = 2.0 * (x - ref).reshape(-1)
            lam: list = []
            step = self._qp(f, a, b, lo, hi, lam_out=lam)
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
                c = x + frac * step
                c_cost = float(((c - ref) ** 2).sum())
                if c_cost > cost:
                    continue
                sl_c = slack(c, pts, req)
                if float(sl_c.min()) >= -p.feas_tol:
                    gain = cost - c_cost
                    x, sl, cost, moved = c, sl_c, c_cost, True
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
