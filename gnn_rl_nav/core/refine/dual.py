"""
The ``dual`` backend: the paper's Lagrangian alternation (Eq. 13-15), batched in torch.

If a solved path comes too close to a point that was left out, the points are selected again
around that path and the problem is solved once more (``max_rounds``), warm-started from it.
Its check of Q_ref and verification of results are the shared numpy ones
(:mod:`~gnn_rl_nav.core.refine.geometry`, through :mod:`~gnn_rl_nav.core.refine.batch`); the
selection of pairs and the solver's own distances and gradients are batched torch.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable, NamedTuple

import numpy as np
import torch

from gnn_rl_nav.core.refine.batch import (
    check_inputs,
    check_x0,
    min_slack_t,
    refine_needed,
    RefineResult,
    required_t,
    slack_t,
)
from gnn_rl_nav.core.refine.common import (
    check_d_safe,
    check_row,
    D_SAFE,
    RefineSettings,
    RowResult,
    validate,
)
from gnn_rl_nav.core.refine.geometry import EPS_LEN2, FAR, FIRST_SEGMENT_SLACK


@dataclass(frozen=True)
class DualSettings:
    """
    Settings of the ``dual`` backend (validated on construction).

    :param segment_points: pool points each segment is constrained against (its nearest).
    :param max_rounds: solves per row (the later ones select points around the last result).
    :param outer_iters: multiplier (lambda) ascent steps.
    :param inner_iters: Gauss-Newton steps on the Lagrangian between two ascent steps.
    :param lr: damping of the Gauss-Newton step (1 = full step).
    :param rho: initial penalty weight rho of the augmented Lagrangian [1].
    :param rho_growth: factor on rho when a row's violation did not halve.
    :param rho_max: upper bound on rho.
    :param step: largest move of one coordinate per Gauss-Newton step (trust radius) [m].
    :param inflation: the solver aims at ``r + inflation`` so that its approximately converged
        result verifies [m].
    """

    segment_points: int = 16
    max_rounds: int = 2
    outer_iters: int = 8
    inner_iters: int = 3
    lr: float = 1.0
    rho: float = 10.0
    rho_growth: float = 3.0
    rho_max: float = 1.0e3
    step: float = 0.1
    inflation: float = 5e-3

    def __post_init__(self):
        validate(self, ints=('segment_points', 'max_rounds', 'outer_iters', 'inner_iters'),
                 positive=('rho', 'step'), non_negative=('inflation',),
                 units={'step': 'm', 'inflation': 'm'})
        if not 0.0 < self.lr <= 1.0:
            raise ValueError(f'DualSettings.lr must be in (0, 1], got {self.lr}')
        if self.rho_growth < 1.0:
            raise ValueError(f'DualSettings.rho_growth must be >= 1, got {self.rho_growth}')
        if self.rho_max < self.rho:
            raise ValueError(f'DualSettings.rho_max ({self.rho_max}) must be >= rho '
                             f'({self.rho})')


class _SelectSettings(NamedTuple):
    """What :func:`_select` reads."""

    max_points: int
    segment_points: int
    select_cell: float
    max_shift: float


@dataclass
class _Pairs:
    """
    The constraint pairs of the rows being solved: segment j of row b against k points.

    ``px``, ``py``: (B, n, k) point coordinates [m]; ``req``: (B, n, k) clearance the solver aims
    at [m]; ``active``: (B, n, k) bool, False for padding; ``need``: (B, n, k) clearance the
    verification asks for (``<= req``) [m].
    """

    px: torch.Tensor
    py: torch.Tensor
    req: torch.Tensor
    active: torch.Tensor
    need: torch.Tensor


SolveRows = Callable[[torch.Tensor, torch.Tensor, _Pairs, int], torch.Tensor]


def _closest(qx: torch.Tensor, qy: torch.Tensor, px: torch.Tensor, py: torch.Tensor):
    """
    Closest points of the path's segments (origin->q_1, ..., q_{n-1}->q_n) to points.

    Component-wise (x and y in separate contiguous tensors): about 3x faster on CPU than the
    (..., 2) layout of :func:`geometry.point_segment_distance`, which it equals (tested).

    :param qx: (B, n) path x [m]; ``qy`` likewise.
    :param px: (B, n or 1, K) point x [m]; ``py`` likewise.
    :return: ``t`` (B, n, K) clamped projection parameter, ``wx``, ``wy`` (B, n, K) point minus
        its closest segment point [m], ``ex``, ``ey`` (B, n, 1) segment vectors [m], ``len2``
        (B, n, 1) squared segment lengths (>= EPS_LEN2) [m^2].
    """
    zero = torch.zeros_like(qx[:, :1])
    ax = torch.cat((zero, qx[:, :-1]), 1).unsqueeze(-1)
    ay = torch.cat((zero, qy[:, :-1]), 1).unsqueeze(-1)
    ex = qx.unsqueeze(-1) - ax
    ey = qy.unsqueeze(-1) - ay
    len2 = (ex * ex + ey * ey).clamp_min(EPS_LEN2)
    apx = px - ax
    apy = py - ay
    t = ((apx * ex + apy * ey) / len2).clamp(0.0, 1.0)
    return t, apx - t * ex, apy - t * ey, ex, ey, len2



def _thin(score: torch.Tensor, obstacles: torch.Tensor, cell: float) -> torch.Tensor:
    """(B, M) bool: the point of best (lowest) score in each grid cell of size ``cell``."""
    order = score.argsort(dim=-1, stable=True)  # ties: lowest index, as geometry.thin
    ij = torch.floor(obstacles / cell).clamp(-2.0**20, 2.0**20).to(torch.int64) + 2**20
    key = (ij[..., 0] * 2**21 + ij[..., 1]).gather(-1, order)
    key_sorted, perm = key.sort(dim=-1, stable=True)
    first = torch.ones_like(key_sorted, dtype=torch.bool)
    first[:, 1:] = key_sorted[:, 1:] != key_sorted[:, :-1]
    keep = torch.zeros_like(first)
    keep.scatter_(-1, order.gather(-1, perm), first)
    return keep



def _select(path: torch.Tensor, path_ref: torch.Tensor, obstacles: torch.Tensor,
            req: torch.Tensor, mask: torch.Tensor, settings: _SelectSettings,
            slack: torch.Tensor | None = None, thin: bool = True,
            need: torch.Tensor | None = None) -> _Pairs:
    """
    Choose the constraint pairs around ``path`` (see the module docstring).

    :param path: (B, n, 2) path the points are chosen around [m].
    :param path_ref: (B, n, 2) reference path (its box bounds the reach) [m].
    :param obstacles: (B, M, 2) [m]; ``req``: (B, n, M) [m]; ``mask``: (B, M) bool.
    :param slack: optional precomputed ``slack_t(path, obstacles, req, mask)``.
    :param thin: apply the ``select_cell`` thinning.
    :param need: (B, n, M) clearance the verification asks for (default ``req``) [m].
    """
    bsz, n, _ = path.shape
    reach = (torch.linalg.vector_norm(path_ref, dim=-1).amax(-1)
             + math.sqrt(2.0) * settings.max_shift)  # [m] farthest reachable path point
    if slack is None:
        slack = slack_t(path, obstacles, req, mask)  # (B, n, M)
    far = torch.linalg.vector_norm(obstacles, dim=-1) - req.amax(1) > reach.unsqueeze(-1)
    score = slack.amin(1).masked_fill(far, math.inf)  # (B, M)
    if thin and settings.select_cell > 0.0:
        score = score.masked_fill(~_thin(score, obstacles, settings.select_cell), math.inf)
    slack = slack.masked_fill(~torch.isfinite(score).unsqueeze(1), math.inf)
    pool_k = min(settings.max_points, obstacles.shape[1])
    # stable sorts, not topk: ties go to the lowest index, as in geometry.select_pairs
    pool = score.argsort(dim=-1, stable=True)[:, :pool_k]  # (B, P)
    pool_slack = slack.gather(2, pool.unsqueeze(1).expand(-1, n, -1))  # (B, n, P)
    seg_k = min(settings.segment_points, pool_k)
    seg_idx = pool_slack.argsort(dim=-1, stable=True)[..., :seg_k]  # (B, n, k)
    seg_slack = pool_slack.gather(-1, seg_idx)
    idx = pool.unsqueeze(1).expand(-1, n, -1).gather(2, seg_idx)  # (B, n, k) into M
    active = torch.isfinite(seg_slack)
    pts = obstacles.unsqueeze(1).expand(-1, n, -1, -1).gather(
        2, idx.unsqueeze(-1).expand(-1, -1, -1, 2))
    pts = torch.where(active.unsqueeze(-1), pts, torch.full_like(pts, FAR))
    req_sel = torch.where(active, req.gather(2, idx), torch.zeros_like(seg_slack))
    need_sel = req_sel if need is None else torch.where(active, need.gather(2, idx), req_sel)
    pad = min(settings.segment_points, settings.max_points) - seg_k  # fewer points than slots
    if pad > 0:
        pts = torch.cat((pts, torch.full((bsz, n, pad, 2), FAR).to(pts)), 2)
        req_sel = torch.cat((req_sel, req_sel.new_zeros(bsz, n, pad)), 2)
        need_sel = torch.cat((need_sel, need_sel.new_zeros(bsz, n, pad)), 2)
        active = torch.cat((active, active.new_zeros(bsz, n, pad)), 2)
    return _Pairs(pts[..., 0], pts[..., 1], req_sel, active, need_sel)



def _pipeline(path_ref: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor,
              margin: torch.Tensor, d_safe: float, problem: RefineSettings,
              select: _SelectSettings, max_rounds: int, solve_rows: SolveRows,
              target_extra: float = 0.0, start: torch.Tensor | None = None) -> RefineResult:
    """
    Solve the rows that need it in rounds, re-selecting the points around each unverified result.

    :param select: the point selection's settings; ``max_rounds``: solves per row.
    :param solve_rows: ``(path_ref_rows, start_rows, pairs, round) -> path_rows``; may return
        NaN.
    :param target_extra: inflation of the clearance the solver aims at [m].
    :param start: optional (B, n, 2) initial guess of the first round (default Q_ref) [m].
    """
    n = path_ref.shape[1]

    def rounds(rows: torch.Tensor, req: torch.Tensor, slack_ref: torch.Tensor):
        # the inflated target; the first segment cannot get farther than ||o||, so there the
        # target only eats up to half of the first-segment slack
        target = req if target_extra == 0.0 else required_t(
            obstacles, margin, d_safe + target_extra, n,
            FIRST_SEGMENT_SLACK - min(target_extra, 0.5 * FIRST_SEGMENT_SLACK))
        q_ref, obs, msk = path_ref[rows], obstacles[rows], mask[rows]
        req_r, target_r = req[rows], target[rows]
        q = q_ref if start is None else start[rows]
        solved = torch.zeros(rows.numel(), dtype=torch.bool, device=path_ref.device)
        slack_r = min_slack_t(slack_ref[rows])
        todo = torch.arange(rows.numel(), device=path_ref.device)
        for rnd in range(max_rounds):
            # only the ranking matters for the selection: Q_ref's slack serves the first round
            reuse = slack_ref[rows] if rnd == 0 and start is None else None
            # a later round keeps every point (no thinning): the thinned-out ones are the
            # usual reason the first round's result fails the verification
            pairs = _select(q[todo], q_ref[todo], obs[todo], target_r[todo], msk[todo],
                            select, reuse, thin=rnd == 0, need=req_r[todo])
            q_new = solve_rows(q_ref[todo], q[todo], pairs, rnd)
            finite = torch.isfinite(q_new).all(-1).all(-1)
            q_new = torch.where(finite[:, None, None], q_new, q_ref[todo])
            s_new = min_slack_t(slack_t(q_new, obs[todo], req_r[todo], msk[todo]))
            ok = finite & (s_new >= -problem.feas_tol)
            q = q.clone()
            q[todo] = q_new
            slack_r = slack_r.clone()
            slack_r[todo] = torch.where(ok, s_new, slack_r[todo])
            solved[todo] = ok
            todo = todo[~ok & finite]
            if todo.numel() == 0:
                break
        return q, solved, slack_r

    return refine_needed(path_ref, obstacles, mask, margin, d_safe, problem, rounds)


def _pair_terms(qx: torch.Tensor, qy: torch.Tensor, pairs: _Pairs):
    """
    Distances of the pairs and their closed-form gradients.

    :param qx: (B, n) path x [m]; ``qy`` likewise.
    :return: ``d`` (B, n, k) [m], ``t`` (B, n, k) clamped projection parameter, ``ux``, ``uy``
        (B, n, k) unit vector from the closest segment point to the obstacle point. For the
        segment ``a -> b``: ``dd/da = -(1 - t) u``, ``dd/db = -t u`` (Danskin: ``t`` is the
        unique minimiser, so it is held fixed).
    """
    t, wx, wy, ex, ey, len2 = _closest(qx, qy, pairs.px, pairs.py)
    d = torch.sqrt(wx * wx + wy * wy)
    # a point on the segment: push it off along the segment's left normal
    on_seg = (d < 1e-9).to(qx.dtype)
    inv_len = len2.rsqrt()
    inv_d = 1.0 / d.clamp_min(1e-9)
    ux = (1.0 - on_seg) * wx * inv_d - on_seg * ey * inv_len
    uy = (1.0 - on_seg) * wy * inv_d + on_seg * ex * inv_len
    return d, t, ux, uy


def _block_solve(h_seg: torch.Tensor, grad: torch.Tensor) -> torch.Tensor:
    """
    Solve (2 I + sum of segment blocks) x = grad for every row.

    :param h_seg: (B, n, 4, 4) Gauss-Newton block of segment j over (q_{j-1}, q_j).
    :param grad: (B, n, 2).
    :return: (B, n, 2).
    """
    bsz, n = grad.shape[:2]
    h = torch.zeros(bsz, 2 * n + 2, 2 * n + 2, dtype=grad.dtype, device=grad.device)
    for j in range(n):
        h[:, 2 * j:2 * j + 4, 2 * j:2 * j + 4] += h_seg[:, j]
    h = h[:, 2:, 2:] + 2.0 * torch.eye(2 * n, dtype=grad.dtype, device=grad.device)
    chol, _ = torch.linalg.cholesky_ex(h)
    return torch.cholesky_solve(grad.reshape(bsz, 2 * n, 1), chol).reshape(bsz, n, 2)


class DualRefiner:
    """
    Batched torch solver of Eq. 11 by the paper's Lagrangian alternation (Eq. 13-15).

    With one multiplier per (segment, point) pair and the violation ``g = r - d``, the augmented
    Lagrangian (Eq. 13 plus a quadratic term that makes it well posed on a non-convex problem) is
    ``L(Q, lambda) = ||Q - Q_ref||^2 + sum (max(0, lambda + rho g)^2 - lambda^2) / (2 rho)``.
    The outer loop is the dual ascent of Eq. 15, ``lambda <- max(0, lambda + rho g)``; between
    two ascent steps L is minimised over Q (Eq. 14) by ``inner_iters`` Gauss-Newton steps
    built from the closed-form gradients of the distances (no autograd), the Hessian
    ``2 I + rho J^T J`` over the active pairs (block tridiagonal, solved by a batched Cholesky),
    a per-row trust radius (``step``, halved on a rejected step, doubled on an accepted
    one) and the box bounds as a projection. ``rho`` grows per row when its violation did not
    halve. The solver aims at ``r + inflation`` so that its approximately converged result
    verifies; rows that have converged leave the batch. Rows with a feasible Q_ref are returned
    unchanged.
    """

    name = 'dual'

    def __init__(self, problem: RefineSettings | None = None,
                 settings: DualSettings | None = None):
        """:param problem: the shared problem settings; ``settings``: the dual's own."""
        self.problem = problem or RefineSettings()
        self.settings = settings or DualSettings()
        self._select = _SelectSettings(self.problem.max_points, self.settings.segment_points,
                                       self.problem.select_cell, self.problem.max_shift)
        self.last_stats: dict = {}

    def refine_batch(self, path_ref: torch.Tensor, points: torch.Tensor, mask: torch.Tensor,
                     margin: torch.Tensor | None = None, d_safe: float = D_SAFE,
                     x0: torch.Tensor | None = None) -> RefineResult:
        """
        Refine a batch of paths.

        :param path_ref: (B, n, 2) robot-frame reference paths [m].
        :param points: (B, M, 2) robot-frame obstacle points [m].
        :param mask: (B, M) bool, True where the point is real.
        :param margin: optional (B, M) extra clearance per point [m].
        :param d_safe: required clearance from a scan point [m].
        :param x0: optional (B, n, 2) first iterate (default Q_ref) [m].
        """
        path_ref, points, mask, margin = check_inputs(path_ref, points, mask, margin)
        return _pipeline(path_ref, points, mask, margin, check_d_safe(d_safe), self.problem,
                         self._select, self.settings.max_rounds, self._solve_rows,
                         target_extra=self.settings.inflation, start=check_x0(x0, path_ref))

    def refine(self, path_ref: np.ndarray, points: np.ndarray, margin: np.ndarray | None = None,
               d_safe: float = D_SAFE, x0: np.ndarray | None = None) -> RowResult:
        """One robot (numpy in and out; the solve runs in torch): see :meth:`refine_batch`."""
        path_ref, points, margin, x0 = check_row(path_ref, points, margin, x0)
        q, pts, marg = (torch.from_numpy(x)[None] for x in (path_ref, points, margin))
        res = self.refine_batch(q, pts, torch.ones(pts.shape[:2], dtype=torch.bool), marg,
                                d_safe, None if x0 is None else torch.from_numpy(x0)[None])
        return RowResult(res.path[0].numpy(), int(res.status[0]), float(res.clearance[0]),
                         bool(res.feasible[0]))

    def _evaluate(self, qx, qy, rx, ry, pairs: _Pairs, act, lam, rho):
        """Lagrangian value (B,), gradient (B, n, 2), GN blocks (B, n, 4, 4), violations g."""
        d, t, ux, uy = _pair_terms(qx, qy, pairs)
        g = (pairs.req - d) * act  # > 0: violated [m]
        mu = torch.relu(lam + rho * g) * act
        value = ((qx - rx) ** 2 + (qy - ry) ** 2).sum(-1) + (
            (mu * mu - lam * lam) / (2.0 * rho)).sum((-2, -1))
        s = 1.0 - t
        jac = torch.stack((s * ux, s * uy, t * ux, t * uy), -1)  # (B, n, k, 4): dg/d(a, b)
        g_seg = (mu.unsqueeze(-1) * jac).sum(2)  # (B, n, 4)
        grad = torch.stack((2.0 * (qx - rx), 2.0 * (qy - ry)), -1) + g_seg[..., 2:]
        grad[:, :-1] += g_seg[:, 1:, :2]
        w = (rho * (mu > 0.0).to(qx.dtype)).unsqueeze(-1) * jac
        bsz, n, k, _ = jac.shape
        h_seg = torch.bmm(w.reshape(bsz * n, k, 4).transpose(1, 2),
                          jac.reshape(bsz * n, k, 4)).reshape(bsz, n, 4, 4)
        return value, grad, h_seg, g

    def _solve_rows(self, q_ref: torch.Tensor, start: torch.Tensor, pairs: _Pairs,
                    rnd: int = 0) -> torch.Tensor:
        s, prob = self.settings, self.problem
        bsz = q_ref.shape[0]
        dtype, device = q_ref.dtype, q_ref.device
        out = start.clone()
        # a row stops as soon as all its pairs keep the clearance the verification asks for,
        # plus a hair: approached from the infeasible side, that first feasible iterate is
        # within about inflation of the constrained optimum
        hair = min(1e-4, 0.1 * prob.feas_tol)  # [m]
        live = torch.arange(bsz, device=device)
        # a later round starts next to a feasible path: a stiffer penalty keeps it there
        rho0 = s.rho if rnd == 0 else min(s.rho_max, s.rho * s.rho_growth**2)
        st = {
            'rx': q_ref[..., 0].contiguous(), 'ry': q_ref[..., 1].contiguous(),
            'qx': start[..., 0].contiguous(), 'qy': start[..., 1].contiguous(),
            'px': pairs.px, 'py': pairs.py, 'req': pairs.req,
            'act': pairs.active.to(dtype), 'lam': torch.zeros_like(pairs.req),
            'extra': (pairs.req - pairs.need) * pairs.active.to(dtype),
            'rho': torch.full((bsz, 1, 1), rho0, dtype=dtype, device=device),
            'radius': torch.full((bsz, 1), s.step, dtype=dtype, device=device),
            'prev_viol': torch.full((bsz,), math.inf, dtype=dtype, device=device),
        }

        def evaluate():
            p = _Pairs(st['px'], st['py'], st['req'], st['act'], st['req'])
            return self._evaluate(st['qx'], st['qy'], st['rx'], st['ry'], p, st['act'],
                                  st['lam'], st['rho'])

        for _ in range(s.outer_iters):
            # Eq. 14: minimise the Lagrangian over Q (Gauss-Newton, trust radius, box)
            st['value'], st['grad'], st['h'], st['g'] = evaluate()
            for _ in range(s.inner_iters):
                step = _block_solve(st['h'], st['grad']) * s.lr
                biggest = step.abs().amax(-1).amax(-1, keepdim=True).clamp_min(1e-12)
                step = step * (st['radius'] / biggest).clamp_max(1.0).unsqueeze(-1)
                qx, qy, rx, ry = st['qx'], st['qy'], st['rx'], st['ry']
                tx = torch.minimum(torch.maximum(qx - step[..., 0], rx - prob.max_shift),
                                   rx + prob.max_shift)
                ty = torch.minimum(torch.maximum(qy - step[..., 1], ry - prob.max_shift),
                                   ry + prob.max_shift)
                p = _Pairs(st['px'], st['py'], st['req'], st['act'], st['req'])
                t_value, t_grad, t_h, t_g = self._evaluate(tx, ty, rx, ry, p, st['act'],
                                                           st['lam'], st['rho'])
                acc = (t_value <= st['value']).to(dtype)  # (B,)
                keep = 1.0 - acc
                a1 = acc.unsqueeze(-1)
                st['qx'] = keep.unsqueeze(-1) * qx + a1 * tx
                st['qy'] = keep.unsqueeze(-1) * qy + a1 * ty
                st['value'] = keep * st['value'] + acc * t_value
                st['grad'] = keep[:, None, None] * st['grad'] + acc[:, None, None] * t_grad
                st['h'] = keep[:, None, None, None] * st['h'] + acc[:, None, None, None] * t_h
                st['g'] = keep[:, None, None] * st['g'] + acc[:, None, None] * t_g
                st['radius'] = (st['radius'] * (0.5 + 1.5 * a1)).clamp_max(prob.max_shift)
                done = (st['g'] - st['extra']).amax(-1).amax(-1) <= -hair
                if bool(done.any()):
                    out[live[done]] = torch.stack((st['qx'][done], st['qy'][done]), -1)
                    rest = (~done).nonzero().flatten()
                    if rest.numel() == 0:
                        return out
                    live = live[rest]
                    st = {key: val[rest] for key, val in st.items()}
            # Eq. 15: ascend the multipliers on the violations
            g = st['g']
            st['lam'] = torch.relu(st['lam'] + st['rho'] * g) * st['act']
            viol = g.clamp_min(0.0).amax(-1).amax(-1)
            grow = (viol > 0.5 * st['prev_viol']).to(dtype)[:, None, None]
            st['rho'] = (st['rho'] * (1.0 + grow * (s.rho_growth - 1.0))).clamp_max(
                s.rho_max)
            st['prev_viol'] = viol
        out[live] = torch.stack((st['qx'], st['qy']), -1)
        return out
