"""
The ``sqp`` backend: a feasible SQP on the QP solver DAQP, one robot at a time, numpy only.

It needs neither torch nor CasADi, so it is the navigator node's refinement on a robot.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import daqp
import numpy as np

from gnn_rl_nav.core.refine.common import (
    check_d_safe,
    check_row,
    D_SAFE,
    refine_row,
    RefineSettings,
    RowResult,
    validate,
)
from gnn_rl_nav.core.refine.geometry import closest, required, select_pairs, slack
from gnn_rl_nav.core.refine.start import feasible_start, verified


@dataclass(frozen=True)
class SqpSettings:
    """
    Settings of the ``sqp`` backend (validated on construction).

    :param max_iter: SQP iterations (one QP each) per row.
    :param segment_points: pool points each segment is constrained against in one QP (its
        nearest to the current iterate).
    :param start_inflation: the start path keeps ``d_safe`` plus this from every point [m].
    :param inflation: a QP aims at up to ``r + inflation`` so that its step verifies despite
        the curvature of the distances [m].
    :param trust: initial trust radius: largest move of one coordinate per step [m].
    :param step_tol: stop when a step moves no coordinate by more than this [m].
    """

    max_iter: int = 12
    segment_points: int = 8
    start_inflation: float = 0.01
    inflation: float = 2e-3
    trust: float = 0.2
    step_tol: float = 1e-5

    def __post_init__(self):
        validate(self, ints=('max_iter', 'segment_points'), positive=('trust', 'step_tol'),
                 non_negative=('start_inflation', 'inflation'),
                 units={'start_inflation': 'm', 'inflation': 'm', 'trust': 'm',
                        'step_tol': 'm'})


class SqpRefiner:
    """
    Feasible SQP for Eq. 11 on one robot: every iterate keeps the clearance from every point.

    1. *Start*: the verified candidate closest to Q_ref
       (:func:`~gnn_rl_nav.core.refine.start.feasible_start`, ``d_safe + start_inflation``), or
       the caller's ``x0`` where it keeps ``d_safe`` and is closer to Q_ref. Without either
       the row fails (the robot turns in place).
    2. *Steps*: around the iterate ``x`` the ``segment_points`` points nearest to each segment
       are linearised, ``d(x) + J (x' - x) >= r_aim`` with ``J`` the closed-form gradient of
       the distance (``dd/da = -(1 - t) u``, ``dd/db = -t u``) and ``r_aim = min(r +
       inflation, max(d(x), r))`` (so ``x`` itself satisfies the linearisation); DAQP solves
       ``min ||x' - Q_ref||^2`` over that polytope, the box ``|x' - Q_ref| <= max_shift`` and
       a trust region. The step is taken if ``x'`` keeps the clearance from *every* point,
       else the half and quarter step are tried, else the trust radius halves.
    3. It stops when a step moves less than ``step_tol`` or after ``max_iter`` QPs; the last
       accepted iterate is returned, so the result costs no more than the start and is
       verified.

    ``last_stats``: ``'used'`` (``'sqp'``, ``'start'``, ``'warm_start'``, ``'failed'`` or
    ``'unchanged'``), ``'iterations'``, ``'qp_failures'``.
    """

    name = 'sqp'

    def __init__(self, problem: RefineSettings | None = None,
                 settings: SqpSettings | None = None):
        """:param problem: the shared problem settings; ``settings``: the SQP's own."""
        self.problem = problem or RefineSettings()
        self.settings = settings or SqpSettings()
        self.last_stats: dict = {}

    def refine(self, path_ref: np.ndarray, points: np.ndarray, margin: np.ndarray | None = None,
               d_safe: float = D_SAFE, x0: np.ndarray | None = None) -> RowResult:
        """
        Refine one robot's path (numpy, torch-free).

        :param path_ref: (n, 2) robot-frame reference path [m].
        :param points: (M, 2) robot-frame obstacle points, all real [m].
        :param margin: optional (M,) extra clearance per point [m] (R_s for neighbours).
        :param d_safe: required clearance from a scan point [m].
        :param x0: optional (n, 2) further start candidate [m]; used only where it keeps the
            clearance.
        :return: :class:`~gnn_rl_nav.core.refine.common.RowResult`.
        """
        path_ref, points, margin, x0 = check_row(path_ref, points, margin, x0)
        d_safe = check_d_safe(d_safe)
        self.last_stats = {'used': 'unchanged', 'iterations': 0, 'qp_failures': 0}
        return refine_row(path_ref, points, margin, d_safe, self.problem.feas_tol,
                          lambda req: self._solve_row(path_ref, points, margin, req, d_safe, x0))

    def refine_batch(self, path_ref, obstacles, mask, margin=None, d_safe: float = D_SAFE,
                     x0=None):
        """Batched torch entry (:func:`~gnn_rl_nav.core.refine.refine`): loops over the rows."""
        from gnn_rl_nav.core.refine.batch import refine_rows

        return refine_rows(self, path_ref, obstacles, mask, margin, d_safe, x0)

    def _solve_row(self, ref: np.ndarray, pts: np.ndarray, margin: np.ndarray, req: np.ndarray,
                   d_safe: float, x0: np.ndarray | None) -> np.ndarray | None:
        p, s = self.problem, self.settings
        n = ref.shape[0]
        # a point out of reach of every path in the box can never be violated: drop it
        reach = float(np.linalg.norm(ref, axis=-1).max()) + math.sqrt(2.0) * p.max_shift
        near = np.linalg.norm(pts, axis=-1) - req.max(0) <= reach
        pts, margin, req = pts[near], margin[near], req[:, near]
        start_req = required(pts, margin, d_safe + s.start_inflation, n)
        x, found = feasible_start(ref, pts, start_req, p.max_shift)
        used = 'start' if found else 'failed'
        cost = float(((x - ref) ** 2).sum()) if found else math.inf
        if x0 is not None and np.abs(x0 - ref).max() <= p.max_shift \
                and verified(x0[None], pts, req, p.feas_tol)[0]:
            warm_cost = float(((x0 - ref) ** 2).sum())
            if warm_cost < cost:
                x, cost, used = x0.copy(), warm_cost, 'warm_start'
        if used == 'failed':
            self.last_stats['used'] = used
            return None
        x = self._iterate(ref, pts, req, x, cost, used)
        return x

    def _iterate(self, ref, pts, req, x, cost, used):
        p, s = self.problem, self.settings
        n = ref.shape[0]
        nv = 2 * n
        h = 2.0 * np.eye(nv)
        trust = s.trust
        sl = slack(x, pts, req)
        it = fails = 0
        for _ in range(s.max_iter):
            it += 1
            pairs = select_pairs(x, ref, pts, req, p.max_points, s.segment_points,
                                 p.select_cell, p.max_shift, slack_=sl, thin_out=False)
            act = pairs.active
            t, wx, wy, _, _, _ = closest(x[:, 0], x[:, 1], pairs.pts[..., 0], pairs.pts[..., 1])
            d = np.sqrt(wx * wx + wy * wy)
            inv = 1.0 / np.maximum(d, 1e-9)
            ux, uy = wx * inv, wy * inv
            aim = np.minimum(pairs.req + s.inflation, np.maximum(d, pairs.req))
            # row (j, m): (1 - t) u . da + t u . db <= d - aim
            k = act.shape[1]
            a = np.zeros((n, k, nv))
            j = np.arange(n)
            a[j, :, 2 * j] = t * ux
            a[j, :, 2 * j + 1] = t * uy
            a[j[1:], :, 2 * j[1:] - 2] = (1.0 - t[1:]) * ux[1:]
            a[j[1:], :, 2 * j[1:] - 1] = (1.0 - t[1:]) * uy[1:]
            a = a[act]
            b = (d - aim)[act]
            xf = x.reshape(-1)
            rf = ref.reshape(-1)
            lo = np.maximum(-trust, rf - p.max_shift - xf)
            hi = np.minimum(trust, rf + p.max_shift - xf)
            bu = np.concatenate((hi, b))
            bl = np.concatenate((lo, np.full(b.shape, -1e30)))
            step, _, flag, _ = daqp.solve(h, 2.0 * (xf - rf), a, bu, bl)
            if flag < 1:
                fails += 1
                break
            step = np.asarray(step).reshape(n, 2)
            moved = False
            for frac in (1.0, 0.5, 0.25):
                cand = x + frac * step
                sl_c = slack(cand, pts, req)
                c_cost = float(((cand - ref) ** 2).sum())
                if sl_c.min() >= -p.feas_tol and c_cost <= cost:
                    x, sl, cost, moved = cand, sl_c, c_cost, True
                    used = 'sqp'
                    break
            biggest = float(np.abs(step).max())
            if not moved:
                trust = 0.5 * biggest
                if trust < s.step_tol:
                    break
                continue
            if biggest < s.step_tol:
                break
        self.last_stats.update(used=used, iterations=it, qp_failures=fails)
        return x
