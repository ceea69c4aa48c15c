"""
The ``sqp`` backend: a feasible SQP on the QP solver DAQP, one robot at a time, numpy only.

It needs neither torch nor CasADi, so it is the navigator node's refinement on a robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import math

import daqp
import numpy as np

from gnn_rl_nav.core.refine import kernels
from gnn_rl_nav.core.refine.common import RefineSettings, validate
from gnn_rl_nav.core.refine.geometry import norms, required, segment_distances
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
    :param kernel: the inner loops (:mod:`~gnn_rl_nav.core.refine.kernels`): ``'auto'`` (C
        where the extension was built, else numpy), ``'c'`` or ``'numpy'``; the same answers,
        bit for bit (a speed setting).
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
    kernel: str = 'auto'

    def __post_init__(self):
        validate(self, ints=('max_iter', 'repair_iter', 'segment_points'),
                 positive=('trust', 'step_tol', 'elastic', 'hessian_floor'), flags=('curvature',),
                 choices={'kernel': kernels.KERNELS},
                 non_negative=('start_inflation', 'inflation', 'cost_tol'),
                 units={'start_inflation': 'm', 'inflation': 'm', 'trust': 'm',
                        'step_tol': 'm'})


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
       segment are linearised (``linearise`` of :mod:`~gnn_rl_nav.core.refine.kernels`;
       ``r_aim = min(r + inflation, max(d(x), r))``, so ``x`` satisfies its own
       linearisation); DAQP solves ``min ||x' - Q_ref||^2``
       over that polytope, the box ``|x' - Q_ref| <= max_shift`` and a trust region. The step
       is taken if ``x'`` keeps the clearance from *every* point and costs no more, else the
       half and quarter step are tried, else the trust radius halves.
    3. It stops when a step moves less than ``step_tol``, lowers the cost by less than
       ``cost_tol`` of it, or after ``max_iter`` QPs; the last accepted iterate is returned,
       so the result costs no more than the start and is verified.

    Why: Ipopt spends 0.2-0.5 ms per iteration here on MUMPS and CasADi overhead; a dense
    dual active-set QP of 10 variables and ~40 constraints takes microseconds. The distances,
    the linearisation and the start searches run in the kernels
    (:mod:`~gnn_rl_nav.core.refine.kernels`, ``settings.kernel``): C where the extension was
    built, else numpy (on a robot's ~100 points numpy's cost is its calls, not their
    arithmetic), with the same answers bit for bit; the searches leave out candidates by bounds
    that cannot change their answer (``test/fixtures/sqp_golden.json`` holds the backend to its
    answers).

    ``last_stats``: ``'used'`` (``'sqp'``, ``'start'``, ``'warm_start'``, ``'repair'``,
    ``'failed'`` or ``'unchanged'``), ``'iterations'``, ``'qp_failures'``.
    """

    name = 'sqp'

    def __init__(self, problem: RefineSettings | None = None,
                 settings: SqpSettings | None = None):
        """:param problem: the shared problem settings; ``settings``: the SQP's own."""
        self.problem = problem or RefineSettings()
        self.settings = settings or SqpSettings()
        self.kernels = kernels.get(self.settings.kernel)  # (raises where 'c' is not built)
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
        x, found = feasible_start(ref, pts, start_req, p.max_shift, cand, ref_dist,
                                  self.kernels)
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
            ``a`` then already holds the column ``-1`` of ``e`` (``linearise(elastic=True)``).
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
        step, _, flag, info = daqp.solve(h, f, a, bu, bl)  # (a: C-contiguous, as DAQP needs)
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
        pp, req = self.kernels.prepared(pts), np.ascontiguousarray(req)
        # (req[:, near] can come out in Fortran order: the C kernels take C order)
        starts = self.kernels.largest_slack(cand, pts[near], np.ascontiguousarray(req[:, near]),
                                            REPAIR_STARTS)
        for k in starts:
            x = self._repair_from(cand[k], ref, pp, req)
            if x is not None:
                return x
        return None

    def _repair_from(self, x: np.ndarray, ref: np.ndarray, pp: np.ndarray,
                     req: np.ndarray) -> np.ndarray | None:
        p, s, kern = self.problem, self.settings, self.kernels
        n = ref.shape[0]
        ev, low, merit = kern.violation(x, pp, req)  # [m], [m^2]
        if low >= -p.feas_tol:  # (a start search with an inflated clearance)
            return x
        zero = np.zeros(2 * n)
        rf = ref.reshape(-1)
        rlo, rhi = rf - p.max_shift, rf + p.max_shift
        slow = 0  # steps in a row that removed less than REPAIR_SLOW of the violation
        for _ in range(s.repair_iter):
            self.last_stats['iterations'] += 1
            a, b, _ = kern.linearise(ev, x, pp, req, s.segment_points, s.inflation,
                                     keep=False, elastic=True)
            xf = x.reshape(-1)
            lo, hi = np.maximum(-p.max_shift, rlo - xf), np.minimum(p.max_shift, rhi - xf)
            step = self._qp(zero, a, b, lo, hi, elastic=s.elastic)
            if step is None:
                return None
            step = step.reshape(n, 2)
            for frac in (1.0, 0.5, 0.25):
                c = x + step if frac == 1.0 else x + frac * step
                ev_c, low_c, merit_c = kern.violation(c, pp, req)
                if merit_c < merit:  # less squared violation over all pairs
                    slow = slow + 1 if merit_c > (1.0 - REPAIR_SLOW) * merit else 0
                    x, ev, low, merit = c, ev_c, low_c, merit_c
                    break
            else:
                return None
            if low >= -p.feas_tol:
                return x
            if slow >= REPAIR_SLOW_STEPS:  # stalled: the next start, or the row fails
                return None
        return None

    def _iterate(self, ref, pts, req, x, cost, used):
        p, s, kern = self.problem, self.settings, self.kernels
        n = ref.shape[0]
        trust = s.trust
        pp, req = kern.prepared(pts), np.ascontiguousarray(req)  # (C order for the C kernels)
        ev = kern.evaluate(x, pp, req)
        rf = ref.reshape(-1)
        rlo, rhi = rf - p.max_shift, rf + p.max_shift
        lin = None  # the linearisation at x, kept while a rejected step leaves x where it is
        for _ in range(s.max_iter):
            self.last_stats['iterations'] += 1
            if lin is None:
                lin = kern.linearise(ev, x, pp, req, s.segment_points, s.inflation,
                                     keep=True, want_curv=s.curvature)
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
                ev_c = kern.evaluate(c, pp, req)
                if kern.lowest(ev_c) >= -p.feas_tol:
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
