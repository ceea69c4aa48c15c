"""
Lagrangian path refinement (Section 4.5, Eq. 11-15).

The reference path ``Q_ref`` (``n`` robot-frame points; the path starts at the robot, so its
segments are origin->q1, q1->q2, ..., q_{n-1}->q_n) is moved as little as possible so that every
segment keeps a required clearance from every obstacle point (Eq. 11)::

    min_Q ||Q - Q_ref||^2   s.t.   dist(segment_j(Q), o_m) >= r_jm   for all j, m

with ``r_jm = d_safe + margin_m`` (``margin = R_s`` for neighbour robots, which are discs, 0 for
scan points). The first segment starts at the robot, which cannot move, so it only has to keep
the clearance the robot already has: ``r_0m = min(r_m, ||o_m|| - FIRST_SEGMENT_SLACK)``. The
paper's penalty ``f_c`` (Eq. 12) is the squared violation of these constraints; here every
(segment, point) pair is a constraint of its own, with its own multiplier.

Which points enter the problem: a point farther than ``max_i ||q_ref_i|| + sqrt(2) max_shift +
r_m`` from the robot cannot be reached by any path inside the box bounds, so it is dropped; of the
rest, the ``max_points`` nearest to the path form a pool, and each segment is constrained against
the ``segment_points`` (``ipopt_segment_points`` for Ipopt) pool points nearest to it
(``segment_points >= max_points`` gives the full ``n x max_points`` pairs). Every result is
verified against *all* real points.

Two backends solve the same problem:

* ``'ipopt'`` (:class:`IpoptRefiner`): CasADi ``nlpsol('ipopt')``, one robot at a time, started
  from the verified-feasible candidate path closest to Q_ref (or the caller's warm start) and
  capped at ``ipopt_max_iter`` iterations; a result that fails the verification is backed off
  towards that start, so every row with a feasible start is solved.
* ``'dual'`` (:class:`DualRefiner`): the paper's alternation (Eq. 13-15) batched in torch:
  minimise the (augmented) Lagrangian over ``Q``, then ascend the multipliers ``lambda >= 0`` on
  the constraint violations, and repeat. If a solved path comes too close to a point that was
  left out, the points are selected again around that path and the problem is solved once more
  (``max_rounds``), warm-started from it.

A failed solve never raises: it returns :data:`REFINE_FAILED` with the reference path (the caller
then stops the robot). Malformed input (wrong shapes, NaN/inf in the path or in a real obstacle
point) is a caller bug and raises ``ValueError``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
import math
import signal
import threading
from typing import Callable

import casadi
import numpy as np
import torch

REFINE_OK_UNCHANGED = 0  # Q_ref already feasible: returned as is, no solve
REFINE_SOLVED = 1  # solved and verified feasible
REFINE_FAILED = 2  # solver failed or result infeasible: path = Q_ref (fallback), feasible False

FIRST_SEGMENT_SLACK = 1e-3  # [m] the first segment may not come closer than ||o|| - this
_FAR = 1.0e3  # [m] where padding (inactive) points are parked
_EPS_LEN2 = 1e-12  # [m^2] guards the projection onto a zero-length segment
_EPS_DIST2 = 1e-12  # [m^2] smooths sqrt(d^2) at d = 0 in the CasADi constraint


@dataclass(frozen=True)
class RefineSettings:
    """
    Settings of the refinement (validated on construction).

    :param d_safe: required clearance between the path and a scan point [m].
    :param max_points: size of the pool of obstacle points nearest to the path.
    :param segment_points: pool points each segment is constrained against (its nearest).
    :param select_cell: grid cell [m]: of the points in one cell only the one nearest to the
        path is a candidate (dense scan points near the robot would otherwise fill the pool
        with near-duplicates); 0 disables the thinning. Every point is still verified.
    :param max_shift: box bound on ``|q_i - q_ref_i|`` per coordinate [m].
    :param feas_tol: tolerance when verifying feasibility [m].
    :param max_rounds: dual backend: solves per row (the later ones select points around the
        last result).
    :param ipopt_max_iter: Ipopt iteration limit of the one solve per row (from a feasible
        start it polishes; an unverified result is backed off, see :class:`IpoptRefiner`).
    :param ipopt_segment_points: pool points each segment is constrained against in the Ipopt
        problem (its nearest to the start path).
    :param start_inflation: a start path of the Ipopt backend keeps ``d_safe`` plus this from
        every point, so that it lies strictly inside the feasible set [m].
    :param ipopt_tol: Ipopt's ``tol`` and ``constr_viol_tol`` (constraints are in [m]).
    :param dual_outer_iters: multiplier (lambda) ascent steps of the dual backend.
    :param dual_inner_iters: Gauss-Newton steps on the Lagrangian between two ascent steps.
    :param dual_lr: damping of the Gauss-Newton step (1 = full step).
    :param dual_rho: initial penalty weight rho of the augmented Lagrangian [1].
    :param dual_rho_growth: factor on rho when a row's violation did not halve.
    :param dual_rho_max: upper bound on rho.
    :param dual_step: largest move of one coordinate per Gauss-Newton step (trust radius) [m].
    :param dual_inflation: the dual backend aims at ``r + dual_inflation`` so that its
        approximately converged result verifies [m].
    """

    d_safe: float = 0.2
    max_points: int = 48
    segment_points: int = 16
    select_cell: float = 0.025
    max_shift: float = 1.0
    feas_tol: float = 1e-3
    max_rounds: int = 2
    ipopt_max_iter: int = 10
    ipopt_tol: float = 1e-6
    ipopt_segment_points: int = 8
    start_inflation: float = 0.01
    dual_outer_iters: int = 8
    dual_inner_iters: int = 3
    dual_lr: float = 1.0
    dual_rho: float = 10.0
    dual_rho_growth: float = 3.0
    dual_rho_max: float = 1.0e3
    dual_step: float = 0.1
    dual_inflation: float = 5e-3

    def __post_init__(self):
        ints = ('max_points', 'segment_points', 'max_rounds', 'ipopt_max_iter',
                'ipopt_segment_points', 'dual_outer_iters', 'dual_inner_iters')
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ints:
                if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                    raise ValueError(f'RefineSettings.{f.name} must be an int >= 1, got {value!r}')
            elif (isinstance(value, bool) or not isinstance(value, (int, float))
                  or not math.isfinite(value)):
                raise ValueError(f'RefineSettings.{f.name} must be a finite number, got {value!r}')
        positive = ('d_safe', 'max_shift', 'feas_tol', 'ipopt_tol', 'dual_rho', 'dual_step')
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f'RefineSettings.{name} must be > 0, got {getattr(self, name)}')
        if not 0.0 < self.dual_lr <= 1.0:
            raise ValueError(f'RefineSettings.dual_lr must be in (0, 1], got {self.dual_lr}')
        if self.dual_rho_growth < 1.0:
            raise ValueError(f'RefineSettings.dual_rho_growth must be >= 1, got '
                             f'{self.dual_rho_growth}')
        if self.dual_rho_max < self.dual_rho:
            raise ValueError(f'RefineSettings.dual_rho_max ({self.dual_rho_max}) must be >= '
                             f'dual_rho ({self.dual_rho})')
        if self.select_cell < 0.0:
            raise ValueError(f'RefineSettings.select_cell must be >= 0, got {self.select_cell}')
        if self.start_inflation < 0.0:
            raise ValueError(f'RefineSettings.start_inflation must be >= 0, got '
                             f'{self.start_inflation}')
        if self.dual_inflation < 0.0:
            raise ValueError(f'RefineSettings.dual_inflation must be >= 0, got '
                             f'{self.dual_inflation}')


@dataclass
class RefineResult:
    """
    Batched result of :func:`refine`.

    :param path: (B, n, 2) refined path, or the reference where the status is FAILED [m].
    :param status: (B,) int64 codes ``REFINE_*``.
    :param clearance: (B,) of the returned path: min over segments and points of (distance -
        required clearance) [m] (``inf`` without points); ``>= -feas_tol`` means feasible.
    :param feasible: (B,) bool.
    """

    path: torch.Tensor
    status: torch.Tensor
    clearance: torch.Tensor
    feasible: torch.Tensor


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


# ----------------------------------------------------------------------------------------------
# Inputs, required clearances, verification, point selection (shared by both backends)


def _check_inputs(path_ref: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor,
                  margin: torch.Tensor | None):
    """
    Check shapes and values; return (path, obstacles, mask, margin) ready for use.

    Masked-out obstacle entries may hold anything (NaN included): they are replaced by far-away
    points. Raises ``ValueError`` naming the problem.
    """
    if not torch.is_tensor(path_ref) or path_ref.dim() != 3 or path_ref.shape[-1] != 2:
        raise ValueError(f'path_ref must be a (B, n, 2) tensor, got {_shape(path_ref)}')
    if not path_ref.is_floating_point():
        raise ValueError(f'path_ref must be floating point, got {path_ref.dtype}')
    b, n, _ = path_ref.shape
    if n < 1:
        raise ValueError('path_ref must hold at least one point (n >= 1)')
    if not torch.is_tensor(obstacles) or obstacles.dim() != 3 or obstacles.shape[0] != b \
            or obstacles.shape[-1] != 2:
        raise ValueError(f'obstacles must be a ({b}, M, 2) tensor, got {_shape(obstacles)}')
    m = obstacles.shape[1]
    if not torch.is_tensor(mask) or tuple(mask.shape) != (b, m) or mask.dtype != torch.bool:
        raise ValueError(f'mask must be a ({b}, {m}) bool tensor, got {_shape(mask)}'
                         f'{"" if not torch.is_tensor(mask) else " " + str(mask.dtype)}')
    if margin is not None and (not torch.is_tensor(margin) or tuple(margin.shape) != (b, m)):
        raise ValueError(f'margin must be None or a ({b}, {m}) tensor, got {_shape(margin)}')
    if not bool(torch.isfinite(path_ref).all()):
        raise ValueError('path_ref holds NaN or inf')
    dtype, device = path_ref.dtype, path_ref.device
    obstacles = obstacles.to(dtype=dtype, device=device)
    mask = mask.to(device)
    if not bool(torch.isfinite(obstacles).all(-1)[mask].all()):
        raise ValueError('obstacles holds NaN or inf in a point whose mask is True')
    obstacles = torch.where(mask.unsqueeze(-1), obstacles, torch.full_like(obstacles, _FAR))
    if margin is None:
        margin = torch.zeros(b, m, dtype=dtype, device=device)
    else:
        margin = margin.to(dtype=dtype, device=device)
        real = margin[mask]
        if not bool(torch.isfinite(real).all()) or bool((real < 0.0).any()):
            raise ValueError('margin must be finite and >= 0 where the mask is True')
        margin = torch.where(mask, margin, torch.zeros_like(margin))
    return path_ref, obstacles, mask, margin


def _check_x0(x0, path_ref: torch.Tensor) -> torch.Tensor | None:
    """Return a warm start as a tensor like ``path_ref``; raise ``ValueError`` if malformed."""
    if x0 is None:
        return None
    x0 = torch.as_tensor(x0).to(path_ref)
    if x0.shape != path_ref.shape or not bool(torch.isfinite(x0).all()):
        raise ValueError(f'x0 must be a finite {tuple(path_ref.shape)} tensor')
    return x0


def _shape(x) -> str:
    return str(tuple(x.shape)) if hasattr(x, 'shape') else type(x).__name__


def _required(obstacles: torch.Tensor, margin: torch.Tensor, clearance: float, n: int,
              first_slack: float = FIRST_SEGMENT_SLACK) -> torch.Tensor:
    """
    Return the required clearance of every segment from every point, (B, n, M) [m].

    ``r_m = clearance + margin_m``; the first segment gets ``min(r_m, ||o_m|| - first_slack)``,
    never below 0.
    """
    r = clearance + margin  # (B, M)
    r0 = torch.minimum(r, torch.linalg.vector_norm(obstacles, dim=-1) - first_slack)
    return torch.cat((r0.clamp_min(0.0).unsqueeze(1), r.unsqueeze(1).expand(-1, n - 1, -1)), 1)


def _closest(qx: torch.Tensor, qy: torch.Tensor, px: torch.Tensor, py: torch.Tensor):
    """
    Closest points of the path's segments (origin->q_1, ..., q_{n-1}->q_n) to points.

    Component-wise (x and y in separate contiguous tensors): about 3x faster on CPU than the
    (..., 2) layout of :func:`geometry.point_segment_distance`, which it equals (tested).

    :param qx: (B, n) path x [m]; ``qy`` likewise.
    :param px: (B, n or 1, K) point x [m]; ``py`` likewise.
    :return: ``t`` (B, n, K) clamped projection parameter, ``wx``, ``wy`` (B, n, K) point minus
        its closest segment point [m], ``ex``, ``ey`` (B, n, 1) segment vectors [m], ``len2``
        (B, n, 1) squared segment lengths (>= _EPS_LEN2) [m^2].
    """
    zero = torch.zeros_like(qx[:, :1])
    ax = torch.cat((zero, qx[:, :-1]), 1).unsqueeze(-1)
    ay = torch.cat((zero, qy[:, :-1]), 1).unsqueeze(-1)
    ex = qx.unsqueeze(-1) - ax
    ey = qy.unsqueeze(-1) - ay
    len2 = (ex * ex + ey * ey).clamp_min(_EPS_LEN2)
    apx = px - ax
    apy = py - ay
    t = ((apx * ex + apy * ey) / len2).clamp(0.0, 1.0)
    return t, apx - t * ex, apy - t * ey, ex, ey, len2


def _segment_distances(path: torch.Tensor, obstacles: torch.Tensor) -> torch.Tensor:
    """(B, n, M) distance from every segment of ``path`` (B, n, 2) to every point [m]."""
    _, wx, wy, _, _, _ = _closest(path[..., 0], path[..., 1], obstacles[..., 0].unsqueeze(1),
                                  obstacles[..., 1].unsqueeze(1))
    return torch.sqrt(wx * wx + wy * wy)


def _slack(path: torch.Tensor, obstacles: torch.Tensor, req: torch.Tensor,
           mask: torch.Tensor) -> torch.Tensor:
    """(B, n, M) distance - required clearance [m]; ``inf`` for masked-out points."""
    d = _segment_distances(path, obstacles)
    return torch.where(mask.unsqueeze(1), d - req, torch.full_like(d, math.inf))


def _min_slack(slack: torch.Tensor) -> torch.Tensor:
    if slack.shape[-1] == 0:
        return torch.full(slack.shape[:1], math.inf, dtype=slack.dtype, device=slack.device)
    return slack.amin(dim=(-2, -1))


def constraint_clearance(path: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor,
                         margin: torch.Tensor | None = None, d_safe: float = 0.2) -> torch.Tensor:
    """
    Min over segments and real points of (distance - required clearance), (B,) [m].

    The quantity :class:`RefineResult` reports as ``clearance``; ``>= -feas_tol`` is feasible.

    :param path: (B, n, 2) robot-frame path [m].
    :param obstacles: (B, M, 2) robot-frame points [m].
    :param mask: (B, M) bool, True where the point is real.
    :param margin: optional (B, M) extra clearance per point [m] (R_s for neighbours).
    :param d_safe: required clearance from a scan point [m].
    """
    path, obstacles, mask, margin = _check_inputs(path, obstacles, mask, margin)
    req = _required(obstacles, margin, d_safe, path.shape[1])
    return _min_slack(_slack(path, obstacles, req, mask))


def _thin(score: torch.Tensor, obstacles: torch.Tensor, cell: float) -> torch.Tensor:
    """(B, M) bool: the point of best (lowest) score in each grid cell of size ``cell``."""
    order = score.argsort(-1)
    ij = torch.floor(obstacles / cell).clamp(-2.0**20, 2.0**20).to(torch.int64) + 2**20
    key = (ij[..., 0] * 2**21 + ij[..., 1]).gather(-1, order)
    key_sorted, perm = key.sort(dim=-1, stable=True)
    first = torch.ones_like(key_sorted, dtype=torch.bool)
    first[:, 1:] = key_sorted[:, 1:] != key_sorted[:, :-1]
    keep = torch.zeros_like(first)
    keep.scatter_(-1, order.gather(-1, perm), first)
    return keep


def _select(path: torch.Tensor, path_ref: torch.Tensor, obstacles: torch.Tensor,
            req: torch.Tensor, mask: torch.Tensor, settings: RefineSettings,
            slack: torch.Tensor | None = None, thin: bool = True,
            need: torch.Tensor | None = None) -> _Pairs:
    """
    Choose the constraint pairs around ``path`` (see the module docstring).

    :param path: (B, n, 2) path the points are chosen around [m].
    :param path_ref: (B, n, 2) reference path (its box bounds the reach) [m].
    :param obstacles: (B, M, 2) [m]; ``req``: (B, n, M) [m]; ``mask``: (B, M) bool.
    :param slack: optional precomputed ``_slack(path, obstacles, req, mask)``.
    :param thin: apply the ``select_cell`` thinning.
    :param need: (B, n, M) clearance the verification asks for (default ``req``) [m].
    """
    bsz, n, _ = path.shape
    reach = (torch.linalg.vector_norm(path_ref, dim=-1).amax(-1)
             + math.sqrt(2.0) * settings.max_shift)  # [m] farthest reachable path point
    if slack is None:
        slack = _slack(path, obstacles, req, mask)  # (B, n, M)
    far = torch.linalg.vector_norm(obstacles, dim=-1) - req.amax(1) > reach.unsqueeze(-1)
    score = slack.amin(1).masked_fill(far, math.inf)  # (B, M)
    if thin and settings.select_cell > 0.0:
        score = score.masked_fill(~_thin(score, obstacles, settings.select_cell), math.inf)
    slack = slack.masked_fill(~torch.isfinite(score).unsqueeze(1), math.inf)
    pool_k = min(settings.max_points, obstacles.shape[1])
    _, pool = score.topk(pool_k, dim=-1, largest=False)  # (B, P)
    pool_slack = slack.gather(2, pool.unsqueeze(1).expand(-1, n, -1))  # (B, n, P)
    seg_k = min(settings.segment_points, pool_k)
    seg_slack, seg_idx = pool_slack.topk(seg_k, dim=-1, largest=False)  # (B, n, k)
    idx = pool.unsqueeze(1).expand(-1, n, -1).gather(2, seg_idx)  # (B, n, k) into M
    active = torch.isfinite(seg_slack)
    pts = obstacles.unsqueeze(1).expand(-1, n, -1, -1).gather(
        2, idx.unsqueeze(-1).expand(-1, -1, -1, 2))
    pts = torch.where(active.unsqueeze(-1), pts, torch.full_like(pts, _FAR))
    req_sel = torch.where(active, req.gather(2, idx), torch.zeros_like(seg_slack))
    need_sel = req_sel if need is None else torch.where(active, need.gather(2, idx), req_sel)
    pad = min(settings.segment_points, settings.max_points) - seg_k  # fewer points than slots
    if pad > 0:
        pts = torch.cat((pts, torch.full((bsz, n, pad, 2), _FAR).to(pts)), 2)
        req_sel = torch.cat((req_sel, req_sel.new_zeros(bsz, n, pad)), 2)
        need_sel = torch.cat((need_sel, need_sel.new_zeros(bsz, n, pad)), 2)
        active = torch.cat((active, active.new_zeros(bsz, n, pad)), 2)
    return _Pairs(pts[..., 0], pts[..., 1], req_sel, active, need_sel)


def _deferring_sigint(fn: Callable, *args, **kwargs):
    """
    Call ``fn`` with Ctrl-C held back until it returns, then deliver it.

    CasADi polls Python's signal handlers during a solve and turns a KeyboardInterrupt into a
    failed solve ('NonIpopt_Exception_Thrown'), so the program never sees the Ctrl-C. While the
    solver runs, SIGINT is only recorded; afterwards it is raised again for the handler the
    program installed (the default one raises KeyboardInterrupt, a ROS node's stops it).
    Outside the main thread, or when the handler was not set from Python, ``fn`` runs as is.
    """
    previous = signal.getsignal(signal.SIGINT)
    if threading.current_thread() is not threading.main_thread() or previous is None:
        return fn(*args, **kwargs)
    caught: list[int] = []
    signal.signal(signal.SIGINT, lambda signum, _frame: caught.append(signum))
    try:
        return fn(*args, **kwargs)
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            signal.raise_signal(signal.SIGINT)


SolveRows = Callable[[torch.Tensor, torch.Tensor, _Pairs, int], torch.Tensor]
# (rows, req (B, n, M), slack of Q_ref (B, n, M)) -> (paths, solved, clearance) of those rows
SolveNeeded = Callable[[torch.Tensor, torch.Tensor, torch.Tensor],
                       tuple[torch.Tensor, torch.Tensor, torch.Tensor]]


def _refine_needed(path_ref: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor,
                   margin: torch.Tensor, settings: RefineSettings,
                   solve_needed: SolveNeeded) -> RefineResult:
    """
    Check Q_ref, hand the rows that violate the clearance to ``solve_needed``, assemble.

    Shared by the backends: a row ``solve_needed`` reports unsolved keeps Q_ref and its
    clearance and gets :data:`REFINE_FAILED`.
    """
    bsz, n, _ = path_ref.shape
    req = _required(obstacles, margin, settings.d_safe, n)
    slack_ref = _slack(path_ref, obstacles, req, mask)
    clearance = _min_slack(slack_ref)
    path = path_ref.clone()
    status = torch.full((bsz,), REFINE_OK_UNCHANGED, dtype=torch.int64, device=path_ref.device)
    rows = (clearance < -settings.feas_tol).nonzero().flatten()
    if rows.numel() > 0:
        q, solved, clearance_rows = solve_needed(rows, req, slack_ref)
        path[rows] = torch.where(solved[:, None, None], q, path_ref[rows])
        clearance = clearance.clone()
        clearance[rows] = torch.where(solved, clearance_rows, clearance[rows])
        status[rows] = torch.where(solved, REFINE_SOLVED, REFINE_FAILED)
    return RefineResult(path, status, clearance, clearance >= -settings.feas_tol)


def _pipeline(path_ref: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor,
              margin: torch.Tensor, settings: RefineSettings, solve_rows: SolveRows,
              target_extra: float = 0.0, start: torch.Tensor | None = None) -> RefineResult:
    """
    Solve the rows that need it in rounds, re-selecting the points around each unverified result.

    :param solve_rows: ``(path_ref_rows, start_rows, pairs, round) -> path_rows``; may return
        NaN.
    :param target_extra: inflation of the clearance the solver aims at [m].
    :param start: optional (B, n, 2) initial guess of the first round (default Q_ref) [m].
    """
    n = path_ref.shape[1]

    def rounds(rows: torch.Tensor, req: torch.Tensor, slack_ref: torch.Tensor):
        # the inflated target; the first segment cannot get farther than ||o||, so there the
        # target only eats up to half of the first-segment slack
        target = req if target_extra == 0.0 else _required(
            obstacles, margin, settings.d_safe + target_extra, n,
            FIRST_SEGMENT_SLACK - min(target_extra, 0.5 * FIRST_SEGMENT_SLACK))
        q_ref, obs, msk = path_ref[rows], obstacles[rows], mask[rows]
        req_r, target_r = req[rows], target[rows]
        q = q_ref if start is None else start[rows]
        solved = torch.zeros(rows.numel(), dtype=torch.bool, device=path_ref.device)
        slack_r = _min_slack(slack_ref[rows])
        todo = torch.arange(rows.numel(), device=path_ref.device)
        for rnd in range(settings.max_rounds):
            # only the ranking matters for the selection: Q_ref's slack serves the first round
            reuse = slack_ref[rows] if rnd == 0 and start is None else None
            # a later round keeps every point (no thinning): the thinned-out ones are the
            # usual reason the first round's result fails the verification
            pairs = _select(q[todo], q_ref[todo], obs[todo], target_r[todo], msk[todo],
                            settings, reuse, thin=rnd == 0, need=req_r[todo])
            q_new = solve_rows(q_ref[todo], q[todo], pairs, rnd)
            finite = torch.isfinite(q_new).all(-1).all(-1)
            q_new = torch.where(finite[:, None, None], q_new, q_ref[todo])
            s_new = _min_slack(_slack(q_new, obs[todo], req_r[todo], msk[todo]))
            ok = finite & (s_new >= -settings.feas_tol)
            q = q.clone()
            q[todo] = q_new
            slack_r = slack_r.clone()
            slack_r[todo] = torch.where(ok, s_new, slack_r[todo])
            solved[todo] = ok
            todo = todo[~ok & finite]
            if todo.numel() == 0:
                break
        return q, solved, slack_r

    return _refine_needed(path_ref, obstacles, mask, margin, settings, rounds)


# ----------------------------------------------------------------------------------------------
# Ipopt backend

# Start candidates of the Ipopt backend: Q_ref turned about the robot, its tail (after q_2)
# turned about q_2, by these angles [rad], and Q_ref moved sideways by START_OFFSETS; each also
# pulled towards the robot by these factors.
START_ANGLES = tuple(math.radians(a) for a in (0, 8, -8, 16, -16, 25, -25, 35, -35, 50, -50,
                                                70, -70, 90, -90))
START_SCALES = (1.0, 0.7, 0.45, 0.25, 0.1)
START_OFFSETS = (0.1, -0.1, 0.2, -0.2, 0.3, -0.3, 0.45, -0.45, 0.6, -0.6)  # [m] sideways
START_CHUNK = 48  # candidates checked at once, cheapest first
# fractions of the way from the start to an Ipopt path that failed the verification
BACK_OFF = (0.875, 0.75, 0.625, 0.5, 0.375, 0.25, 0.125)


def _turned_and_pulled(q_ref: torch.Tensor) -> torch.Tensor:
    """(C, n, 2) candidates from one (n, 2) reference: START_ANGLES, _OFFSETS, _SCALES."""
    ang = torch.tensor(START_ANGLES, dtype=q_ref.dtype, device=q_ref.device)
    c, s = ang.cos(), ang.sin()
    rot = torch.stack((torch.stack((c, -s), -1), torch.stack((s, c), -1)), -2)  # (A, 2, 2)
    paths = [torch.einsum('aij,nj->ani', rot, q_ref)]
    n = q_ref.shape[0]
    if n > 2:
        pivot = q_ref[1]
        tail = torch.einsum('aij,nj->ani', rot, q_ref[2:] - pivot) + pivot
        paths.append(torch.cat((q_ref[:2].expand(len(START_ANGLES), -1, -1), tail), 1))
    # sideways: point i moves by min(1, 2 i / n) * offset across the reference's heading
    end = q_ref[-1] / torch.linalg.vector_norm(q_ref[-1]).clamp_min(1e-9)
    side = torch.stack((-end[1], end[0]))
    offs = torch.tensor(START_OFFSETS, dtype=q_ref.dtype, device=q_ref.device)
    ramp = (2.0 * torch.arange(1, n + 1, dtype=q_ref.dtype, device=q_ref.device) / n).clamp_max(
        1.0)
    paths.append(q_ref + offs[:, None, None] * ramp[None, :, None] * side)
    scales = torch.tensor(START_SCALES, dtype=q_ref.dtype, device=q_ref.device)
    return (scales[:, None, None, None] * torch.cat(paths)[None]).reshape(-1, *q_ref.shape)


def _verified(paths: torch.Tensor, obstacles: torch.Tensor, req: torch.Tensor,
              mask: torch.Tensor, feas_tol: float) -> torch.Tensor:
    """(C,) bool: which paths (C, n, 2) of one row keep ``req`` (1, n, M) within ``feas_tol``."""
    c = paths.shape[0]
    slack = _slack(paths, obstacles.expand(c, -1, -1), req.expand(c, -1, -1),
                   mask.expand(c, -1))
    return _min_slack(slack) >= -feas_tol


def feasible_start(q_ref: torch.Tensor, points: torch.Tensor, req: torch.Tensor,
                   settings: RefineSettings):
    """
    Find the candidate path closest to Q_ref that keeps ``req`` from every point, if any.

    Candidates: Q_ref turned, bent, moved sideways and pulled in (:data:`START_ANGLES`,
    :data:`START_OFFSETS`, :data:`START_SCALES`; one is Q_ref itself), less those outside the
    box ``|q - q_ref| <= max_shift``; checked cheapest first against every real point.

    :param q_ref: (n, 2) [m]; ``points``: (M, 2) real points [m]; ``req``: (n, M) [m].
    :return: ``(path (n, 2), found)``; ``path`` is Q_ref when nothing was found.
    """
    cand = _turned_and_pulled(q_ref)
    cand = cand[(cand - q_ref).abs().amax((-2, -1)) <= settings.max_shift]
    cand = cand[((cand - q_ref) ** 2).sum((-2, -1)).argsort()]  # cheapest first
    if points.shape[0] > 0:
        # a point farther than the longest candidate reaches plus its clearance cannot matter
        reach = torch.linalg.vector_norm(cand, dim=-1).max() + req.max()
        near = torch.linalg.vector_norm(points, dim=-1) <= reach
        points, req = points[near], req[:, near]
    if points.shape[0] == 0:
        return cand[0], True
    for chunk in cand.split(START_CHUNK):  # the first feasible one is the closest
        _, wx, wy, _, _, _ = _closest(chunk[..., 0], chunk[..., 1], points[:, 0], points[:, 1])
        ok = (torch.sqrt(wx * wx + wy * wy) - req).amin((-2, -1)) >= 0.0  # (C,)
        if bool(ok.any()):
            return chunk[int(ok.to(torch.int8).argmax())], True
    return q_ref, False


class IpoptRefiner:
    """
    CasADi/Ipopt solver of Eq. 11 for one robot, built once per ``(n, ipopt_segment_points)``.

    Formulation: decision variables ``Q`` (2n), parameters ``(Q_ref, points, required
    clearances)``; the constraint of segment ``j`` and point ``p`` is
    ``sqrt(|p - a - t (b - a)|^2 + eps) - r >= 0`` with the projection parameter clamped,
    ``t = fmin(fmax(<p - a, b - a> / |b - a|^2, 0), 1)``. The squared distance is C1 in the
    segment end points (Danskin: the minimiser over ``t`` is unique), so only the second
    derivative jumps at the clamp. We constrain the distance, not its square: the gradient of
    ``d^2`` is ``2 d``, which vanishes when the reference passes through a point. ``eps = 1e-12
    m^2`` only guards ``d = 0``. Padding slots get ``lbg = -inf``.

    Each row that needs a solve goes through three steps:

    1. *Start*: the *fresh* start (:func:`feasible_start`), the candidate closest to Q_ref
       that keeps ``d_safe + start_inflation`` from every real point; or the caller's ``x0``
       (such as the previous tick's solution moved into the current frame) where it keeps
       ``d_safe`` and is closer to Q_ref.
    2. *Ipopt* from that start, warm-start options (``mu_init 1e-4``, bound pushes ``1e-6``),
       on the ``ipopt_segment_points`` points nearest to each segment of the start, at most
       ``ipopt_max_iter`` iterations. Without a feasible start it starts from Q_ref.
    3. *Verification* against every real point: Ipopt's path if it keeps the clearance and
       costs no more than the fresh start; else the farthest of :data:`BACK_OFF` on the way
       from the start to Ipopt's path that verifies (the cost is convex, so that costs no more
       than the start); else the fresh start. ``x0`` itself is never returned while a fresh
       start exists: a robot that kept its previous path whenever the capped solve did not
       verify would stop following the policy. Without a fresh start ``x0`` is kept for the
       tick (it keeps ``d_safe``); without either the row fails.

    The navigator node passes no ``x0``: in the 4-robot DDS demo, starting from each robot's
    previous path kept robots on their earlier side choices (one of two runs timed out with a
    32 m path for a 9 m crossing; without it three of three runs finished in 49 s).

    Why this shape: an Ipopt iteration costs 0.2-0.5 ms here (MUMPS and CasADi overhead on a
    problem of 10 variables), and from Q_ref, which passes through an obstacle, Ipopt needed a
    median of 44 iterations (restoration phases) and failed on a quarter of the cluttered
    cases; from a feasible start it needs about a dozen, and the verified start bounds what a
    capped solve can lose. ``sqpmethod`` + qpOASES was tried and is *not* used: from a start
    inside an obstacle its linearised QP is infeasible (4 of 40 cases solved).

    ``last_stats`` after a solve: Ipopt's statistics plus ``'used'``: ``'ipopt'``,
    ``'back_off'``, ``'start'``, ``'warm_start'`` or ``'failed'``.
    """

    def __init__(self, n: int, settings: RefineSettings = RefineSettings()):
        """
        Build the NLP once.

        :param n: path points.
        :param settings: refinement settings (``ipopt_segment_points`` fixes the problem size).
        """
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f'n must be an int >= 1, got {n!r}')
        self.n = n
        self.settings = settings
        self.k = min(settings.ipopt_segment_points, settings.max_points)
        self._select_settings = replace(settings, segment_points=self.k)
        k = self.k
        x = casadi.SX.sym('q', 2 * n)
        q_ref = casadi.SX.sym('q_ref', 2 * n)
        pts = casadi.SX.sym('pts', 2 * n * k)
        req = casadi.SX.sym('req', n * k)
        g = []
        for j in range(n):
            a = casadi.vertcat(0.0, 0.0) if j == 0 else x[2 * j - 2:2 * j]
            b = x[2 * j:2 * j + 2]
            ab = b - a
            inv_len2 = 1.0 / (casadi.dot(ab, ab) + _EPS_LEN2)
            for m in range(k):
                i = j * k + m
                ap = pts[2 * i:2 * i + 2] - a
                t = casadi.fmin(casadi.fmax(casadi.dot(ap, ab) * inv_len2, 0.0), 1.0)
                w = ap - t * ab
                g.append(casadi.sqrt(casadi.dot(w, w) + _EPS_DIST2) - req[i])
        nlp = {'x': x, 'p': casadi.vertcat(q_ref, pts, req), 'f': casadi.sumsqr(x - q_ref),
               'g': casadi.vertcat(*g)}
        opts = {
            'print_time': 0,
            'ipopt.print_level': 0,
            'ipopt.sb': 'yes',
            'ipopt.max_iter': settings.ipopt_max_iter,
            'ipopt.tol': settings.ipopt_tol,
            'ipopt.constr_viol_tol': settings.ipopt_tol,
            'ipopt.mu_strategy': 'adaptive',
            # the start is (nearly always) strictly feasible: keep it where it is
            'ipopt.mu_init': 1e-4,
            'ipopt.warm_start_init_point': 'yes',
            'ipopt.warm_start_bound_push': 1e-6,
            'ipopt.warm_start_slack_bound_push': 1e-6,
            'ipopt.warm_start_mult_bound_push': 1e-6,
        }
        self._solver = casadi.nlpsol('refine', 'ipopt', nlp, opts)
        self.last_path: np.ndarray | None = None
        self.last_stats: dict = {}

    def solve_pairs(self, path_ref: np.ndarray, x0: np.ndarray, pts: np.ndarray,
                    req: np.ndarray, active: np.ndarray) -> np.ndarray:
        """
        One NLP solve on given pairs; NaN path when Ipopt throws.

        :param path_ref: (n, 2) [m]; ``x0``: (n, 2) start [m].
        :param pts: (n, k, 2) [m]; ``req``: (n, k) [m]; ``active``: (n, k) bool.
        :return: (n, 2) [m].
        """
        s = self.settings
        ref = np.asarray(path_ref, dtype=float).reshape(-1)
        p = np.concatenate((ref, np.asarray(pts, dtype=float).reshape(-1),
                            np.asarray(req, dtype=float).reshape(-1)))
        lbg = np.where(np.asarray(active).reshape(-1), 0.0, -np.inf)
        try:
            sol = _deferring_sigint(
                self._solver, x0=np.asarray(x0, dtype=float).reshape(-1), p=p, lbg=lbg,
                ubg=np.inf, lbx=ref - s.max_shift, ubx=ref + s.max_shift)
            self.last_stats = dict(self._solver.stats())
            q = np.array(sol['x'], dtype=float).reshape(self.n, 2)
        except RuntimeError:  # CasADi raises on evaluation errors: report a failed solve
            self.last_stats = {'success': False, 'return_status': 'exception'}
            q = np.full((self.n, 2), np.nan)
        self.last_path = q
        return q

    def _solve_rows(self, q_ref: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor,
                    req: torch.Tensor, start_req: torch.Tensor,
                    x0: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """
        Run steps 1-3 of the class docstring for every row; return (paths, solved).

        :param req: (R, n, M) clearances to verify [m]; ``start_req``: inflated ones [m].
        :param x0: optional (R, n, 2) extra start candidates [m].
        """
        s = self.settings
        out = q_ref.clone()
        solved = torch.zeros(q_ref.shape[0], dtype=torch.bool, device=q_ref.device)
        for i in range(q_ref.shape[0]):
            real = mask[i]
            pts, ref = obstacles[i, real], q_ref[i]
            row = (obstacles[i:i + 1], req[i:i + 1], mask[i:i + 1], s.feas_tol)
            fresh, found = feasible_start(ref, pts, start_req[i][:, real], s)
            warm = None
            if x0 is not None and bool((x0[i] - ref).abs().max() <= s.max_shift) \
                    and bool(_verified(x0[i:i + 1], *row)[0]):
                warm = x0[i]
            cost = {'fresh': float(((fresh - ref) ** 2).sum()) if found else math.inf,
                    'warm': math.inf if warm is None else float(((warm - ref) ** 2).sum())}
            start = warm if cost['warm'] < cost['fresh'] else fresh
            pairs = _select(start[None], ref[None], obstacles[i:i + 1], req[i:i + 1],
                            mask[i:i + 1], self._select_settings, need=req[i:i + 1])
            q = self.solve_pairs(
                ref.detach().cpu().double().numpy(), start.detach().cpu().double().numpy(),
                torch.stack((pairs.px, pairs.py), -1)[0].detach().cpu().double().numpy(),
                pairs.req[0].detach().cpu().double().numpy(), pairs.active[0].cpu().numpy())
            q = torch.from_numpy(q).to(ref)
            finite = bool(torch.isfinite(q).all())
            if finite and _verified(q[None], *row)[0] and (
                    float(((q - ref) ** 2).sum()) <= cost['fresh']):
                out[i], solved[i], used = q, True, 'ipopt'
            else:  # a verified point on the way from the start to q, else the fresh start
                used = 'failed'
                if found:
                    out[i], solved[i], used = fresh, True, 'start'
                elif warm is not None:  # no fresh candidate: keep the last safe path this tick
                    out[i], solved[i], used = warm, True, 'warm_start'
                if finite and used != 'failed':
                    tries = torch.stack([start + a * (q - start) for a in BACK_OFF])
                    ok = _verified(tries, *row)
                    if bool(ok.any()):
                        out[i], used = tries[int(ok.to(torch.int8).argmax())], 'back_off'
            self.last_stats['used'] = used
        return out, solved

    def solve_batch(self, path_ref: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor,
                    margin: torch.Tensor | None = None,
                    x0: torch.Tensor | None = None) -> RefineResult:
        """
        Batched entry point (:func:`refine` with ``backend='ipopt'``): loops over the rows.

        :param x0: optional (B, n, 2) further start candidates, e.g. each robot's previous
            solution moved into its current frame [m]; used only where it keeps the clearance.
        """
        path_ref, obstacles, mask, margin = _check_inputs(path_ref, obstacles, mask, margin)
        if path_ref.shape[1] != self.n:
            raise ValueError(f'this IpoptRefiner was built for n = {self.n}, got '
                             f'{path_ref.shape[1]}')
        x0 = _check_x0(x0, path_ref)
        s = self.settings
        n = path_ref.shape[1]

        def solve_needed(rows: torch.Tensor, req: torch.Tensor, _slack_ref: torch.Tensor):
            start_req = _required(obstacles[rows], margin[rows], s.d_safe + s.start_inflation,
                                  n)
            q, solved = self._solve_rows(path_ref[rows], obstacles[rows], mask[rows], req[rows],
                                         start_req, None if x0 is None else x0[rows])
            return q, solved, _min_slack(_slack(q, obstacles[rows], req[rows], mask[rows]))

        return _refine_needed(path_ref, obstacles, mask, margin, s, solve_needed)

    def solve(self, path_ref: np.ndarray, points: np.ndarray, margin: np.ndarray | None = None,
              x0: np.ndarray | None = None) -> tuple[np.ndarray, int, float]:
        """
        Refine one robot's path.

        :param path_ref: (n, 2) robot-frame reference path [m].
        :param points: (M, 2) robot-frame obstacle points, all real [m].
        :param margin: optional (M,) extra clearance per point [m].
        :param x0: optional (n, 2) initial guess [m], e.g. this robot's previous solution moved
            into the current robot frame; default Q_ref. Only used when Q_ref is infeasible.
        :return: (path (n, 2) [m], status ``REFINE_*``, clearance [m]).
        """
        path_t = torch.as_tensor(np.asarray(path_ref, dtype=float)).unsqueeze(0)
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[-1] != 2:
            raise ValueError(f'points must be (M, 2), got {pts.shape}')
        pts_t = torch.as_tensor(pts).unsqueeze(0)
        mask = torch.ones(pts_t.shape[:2], dtype=torch.bool)
        marg = None if margin is None else torch.as_tensor(
            np.asarray(margin, dtype=float)).unsqueeze(0)
        start = None if x0 is None else torch.as_tensor(np.asarray(x0, dtype=float))[None]
        res = self.solve_batch(path_t, pts_t, mask, marg, start)
        return res.path[0].numpy(), int(res.status[0]), float(res.clearance[0])


_IPOPT_CACHE: dict[tuple[int, RefineSettings], IpoptRefiner] = {}


def _ipopt_refiner(n: int, settings: RefineSettings) -> IpoptRefiner:
    key = (n, settings)
    if key not in _IPOPT_CACHE:
        _IPOPT_CACHE[key] = IpoptRefiner(n, settings)
    return _IPOPT_CACHE[key]


# ----------------------------------------------------------------------------------------------
# Dual (augmented Lagrangian) backend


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
    two ascent steps L is minimised over Q (Eq. 14) by ``dual_inner_iters`` Gauss-Newton steps
    built from the closed-form gradients of the distances (no autograd), the Hessian
    ``2 I + rho J^T J`` over the active pairs (block tridiagonal, solved by a batched Cholesky),
    a per-row trust radius (``dual_step``, halved on a rejected step, doubled on an accepted
    one) and the box bounds as a projection. ``rho`` grows per row when its violation did not
    halve. The solver aims at ``r + dual_inflation`` so that its approximately converged result
    verifies; rows that have converged leave the batch. Rows with a feasible Q_ref are returned
    unchanged.
    """

    def __init__(self, settings: RefineSettings = RefineSettings()):
        """:param settings: refinement settings (``dual_*`` fields)."""
        self.settings = settings

    def solve(self, path_ref: torch.Tensor, points: torch.Tensor, mask: torch.Tensor,
              margin: torch.Tensor | None = None,
              x0: torch.Tensor | None = None) -> RefineResult:
        """
        Refine a batch of paths.

        :param path_ref: (B, n, 2) robot-frame reference paths [m].
        :param points: (B, M, 2) robot-frame obstacle points [m].
        :param mask: (B, M) bool, True where the point is real.
        :param margin: optional (B, M) extra clearance per point [m].
        :param x0: optional (B, n, 2) first iterate (default Q_ref) [m].
        """
        path_ref, points, mask, margin = _check_inputs(path_ref, points, mask, margin)
        return _pipeline(path_ref, points, mask, margin, self.settings, self._solve_rows,
                         target_extra=self.settings.dual_inflation,
                         start=_check_x0(x0, path_ref))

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
        s = self.settings
        bsz = q_ref.shape[0]
        dtype, device = q_ref.dtype, q_ref.device
        out = start.clone()
        # a row stops as soon as all its pairs keep the clearance the verification asks for,
        # plus a hair: approached from the infeasible side, that first feasible iterate is
        # within about dual_inflation of the constrained optimum
        hair = min(1e-4, 0.1 * s.feas_tol)  # [m]
        live = torch.arange(bsz, device=device)
        # a later round starts next to a feasible path: a stiffer penalty keeps it there
        rho0 = s.dual_rho if rnd == 0 else min(s.dual_rho_max, s.dual_rho * s.dual_rho_growth**2)
        st = {
            'rx': q_ref[..., 0].contiguous(), 'ry': q_ref[..., 1].contiguous(),
            'qx': start[..., 0].contiguous(), 'qy': start[..., 1].contiguous(),
            'px': pairs.px, 'py': pairs.py, 'req': pairs.req,
            'act': pairs.active.to(dtype), 'lam': torch.zeros_like(pairs.req),
            'extra': (pairs.req - pairs.need) * pairs.active.to(dtype),
            'rho': torch.full((bsz, 1, 1), rho0, dtype=dtype, device=device),
            'radius': torch.full((bsz, 1), s.dual_step, dtype=dtype, device=device),
            'prev_viol': torch.full((bsz,), math.inf, dtype=dtype, device=device),
        }

        def evaluate():
            p = _Pairs(st['px'], st['py'], st['req'], st['act'], st['req'])
            return self._evaluate(st['qx'], st['qy'], st['rx'], st['ry'], p, st['act'],
                                  st['lam'], st['rho'])

        for _ in range(s.dual_outer_iters):
            # Eq. 14: minimise the Lagrangian over Q (Gauss-Newton, trust radius, box)
            st['value'], st['grad'], st['h'], st['g'] = evaluate()
            for _ in range(s.dual_inner_iters):
                step = _block_solve(st['h'], st['grad']) * s.dual_lr
                biggest = step.abs().amax(-1).amax(-1, keepdim=True).clamp_min(1e-12)
                step = step * (st['radius'] / biggest).clamp_max(1.0).unsqueeze(-1)
                qx, qy, rx, ry = st['qx'], st['qy'], st['rx'], st['ry']
                tx = torch.minimum(torch.maximum(qx - step[..., 0], rx - s.max_shift),
                                   rx + s.max_shift)
                ty = torch.minimum(torch.maximum(qy - step[..., 1], ry - s.max_shift),
                                   ry + s.max_shift)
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
                st['radius'] = (st['radius'] * (0.5 + 1.5 * a1)).clamp_max(s.max_shift)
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
            st['rho'] = (st['rho'] * (1.0 + grow * (s.dual_rho_growth - 1.0))).clamp_max(
                s.dual_rho_max)
            st['prev_viol'] = viol
        out[live] = torch.stack((st['qx'], st['qy']), -1)
        return out


# ----------------------------------------------------------------------------------------------


def refine(path_ref: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor,
           margin: torch.Tensor | None = None, settings: RefineSettings = RefineSettings(),
           backend: str = 'dual', x0: torch.Tensor | None = None) -> RefineResult:
    """
    Refine reference paths (Eq. 11): smallest move that keeps the required clearance.

    :param path_ref: (B, n, 2) robot-frame reference paths [m].
    :param obstacles: (B, M, 2) robot-frame obstacle points (scan points, neighbours) [m].
    :param mask: (B, M) bool, True where the point is real.
    :param margin: optional (B, M) extra clearance per point [m] (R_s for neighbours, 0 else).
    :param settings: refinement settings.
    :param backend: ``'dual'`` (batched torch) or ``'ipopt'`` (CasADi, loops over the rows that
        need a solve).
    :param x0: optional (B, n, 2) warm start, e.g. each robot's previous path moved into its
        current frame [m]: a start candidate of ``'ipopt'`` (used where it keeps the
        clearance), the first iterate of ``'dual'``.
    :return: :class:`RefineResult`; never raises on a failed solve.
    :raises ValueError: on malformed input or an unknown backend.
    """
    if backend == 'dual':
        return DualRefiner(settings).solve(path_ref, obstacles, mask, margin, x0)
    if backend == 'ipopt':
        if not torch.is_tensor(path_ref) or path_ref.dim() != 3:
            raise ValueError(f'path_ref must be a (B, n, 2) tensor, got {_shape(path_ref)}')
        return _ipopt_refiner(path_ref.shape[1], settings).solve_batch(
            path_ref, obstacles, mask, margin, x0)
    raise ValueError(f"backend must be 'dual' or 'ipopt', got {backend!r}")
