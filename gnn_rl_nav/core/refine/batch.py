"""
The batched torch face of the refinement.

Input checks, :class:`RefineResult`, the loop that hands each row to a single-robot numpy
backend, and the Q_ref check and result assembly of the batched ``dual`` backend. The maths is
:mod:`~gnn_rl_nav.core.refine.geometry` (numpy); this module only converts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from gnn_rl_nav.core.refine.common import (
    check_d_safe,
    D_SAFE,
    REFINE_FAILED,
    REFINE_OK_UNCHANGED,
    REFINE_SOLVED,
    RefineSettings,
)
from gnn_rl_nav.core.refine.geometry import FAR, min_slack, required, slack


@dataclass
class RefineResult:
    """
    Batched result of :func:`~gnn_rl_nav.core.refine.refine`.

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


def shape(x) -> str:
    return str(tuple(x.shape)) if hasattr(x, 'shape') else type(x).__name__


def check_shapes(path_ref: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor,
                 margin: torch.Tensor | None) -> None:
    """Check the types and shapes of :func:`check_inputs`; raise ``ValueError`` naming them."""
    if not torch.is_tensor(path_ref) or path_ref.dim() != 3 or path_ref.shape[-1] != 2:
        raise ValueError(f'path_ref must be a (B, n, 2) tensor, got {shape(path_ref)}')
    if not path_ref.is_floating_point():
        raise ValueError(f'path_ref must be floating point, got {path_ref.dtype}')
    b, n, _ = path_ref.shape
    if n < 1:
        raise ValueError('path_ref must hold at least one point (n >= 1)')
    if not torch.is_tensor(obstacles) or obstacles.dim() != 3 or obstacles.shape[0] != b \
            or obstacles.shape[-1] != 2:
        raise ValueError(f'obstacles must be a ({b}, M, 2) tensor, got {shape(obstacles)}')
    m = obstacles.shape[1]
    if not torch.is_tensor(mask) or tuple(mask.shape) != (b, m) or mask.dtype != torch.bool:
        raise ValueError(f'mask must be a ({b}, {m}) bool tensor, got {shape(mask)}'
                         f'{"" if not torch.is_tensor(mask) else " " + str(mask.dtype)}')
    if margin is not None and (not torch.is_tensor(margin) or tuple(margin.shape) != (b, m)):
        raise ValueError(f'margin must be None or a ({b}, {m}) tensor, got {shape(margin)}')


def check_inputs(path_ref: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor,
                 margin: torch.Tensor | None):
    """
    Check shapes and values; return (path, obstacles, mask, margin) ready for use.

    Masked-out obstacle entries may hold anything (NaN included): they are replaced by far-away
    points. Raises ``ValueError`` naming the problem.
    """
    check_shapes(path_ref, obstacles, mask, margin)
    b, m = mask.shape
    if not bool(torch.isfinite(path_ref).all()):
        raise ValueError('path_ref holds NaN or inf')
    dtype, device = path_ref.dtype, path_ref.device
    obstacles = obstacles.to(dtype=dtype, device=device)
    mask = mask.to(device)
    if not bool(torch.isfinite(obstacles).all(-1)[mask].all()):
        raise ValueError('obstacles holds NaN or inf in a point whose mask is True')
    obstacles = torch.where(mask.unsqueeze(-1), obstacles, torch.full_like(obstacles, FAR))
    if margin is None:
        margin = torch.zeros(b, m, dtype=dtype, device=device)
    else:
        margin = margin.to(dtype=dtype, device=device)
        real = margin[mask]
        if not bool(torch.isfinite(real).all()) or bool((real < 0.0).any()):
            raise ValueError('margin must be finite and >= 0 where the mask is True')
        margin = torch.where(mask, margin, torch.zeros_like(margin))
    return path_ref, obstacles, mask, margin


def check_x0(x0, path_ref: torch.Tensor) -> torch.Tensor | None:
    """Return a warm start as a tensor like ``path_ref``; raise ``ValueError`` if malformed."""
    if x0 is None:
        return None
    x0 = torch.as_tensor(x0).to(path_ref)
    if x0.shape != path_ref.shape or not bool(torch.isfinite(x0).all()):
        raise ValueError(f'x0 must be a finite {tuple(path_ref.shape)} tensor')
    return x0


def _np(x: torch.Tensor) -> np.ndarray:
    return x.detach().cpu().numpy()


def refine_rows(refiner, path_ref, obstacles, mask, margin=None, d_safe: float = D_SAFE,
                x0=None) -> RefineResult:
    """
    Batched entry of a single-robot backend: each row's real points go to ``refiner.refine``.

    :param refiner: a backend with the numpy ``refine`` of
        :class:`~gnn_rl_nav.core.refine.common.Refiner`.
    """
    # the checks of check_inputs, with its messages, on numpy arrays: for one robot the torch
    # calls cost more than the solve (the rows only ever see their real points)
    check_shapes(path_ref, obstacles, mask, margin)
    ref_np = _np(path_ref)
    if not np.isfinite(ref_np).all():
        raise ValueError('path_ref holds NaN or inf')
    obs_np = _np(obstacles).astype(ref_np.dtype, copy=False)
    mask_np = _np(mask)
    if not np.isfinite(obs_np[mask_np]).all():
        raise ValueError('obstacles holds NaN or inf in a point whose mask is True')
    marg_np = None
    if margin is not None:
        marg_np = _np(margin).astype(ref_np.dtype, copy=False)
        real = marg_np[mask_np]
        if not np.isfinite(real).all() or (real < 0.0).any():
            raise ValueError('margin must be finite and >= 0 where the mask is True')
    x0 = check_x0(x0, path_ref)
    d_safe = check_d_safe(d_safe)
    bsz = path_ref.shape[0]
    paths, status, clearance = [], [], []
    for i in range(bsz):
        real = mask_np[i]
        res = refiner.refine(ref_np[i], obs_np[i][real],
                             None if marg_np is None else marg_np[i][real], d_safe,
                             None if x0 is None else _np(x0[i]))
        paths.append(res.path)
        status.append(res.status)
        clearance.append(res.clearance)
    dtype, device = path_ref.dtype, path_ref.device
    path = torch.from_numpy(np.stack(paths)).to(dtype=dtype, device=device) if bsz else \
        path_ref.clone()
    # (through numpy: torch.tensor of a list costs ~15 us, a tenth of a one-robot call's rest)
    clear = torch.from_numpy(np.array(clearance, dtype=np.float64)).to(dtype=dtype, device=device)
    status_t = torch.from_numpy(np.array(status, dtype=np.int64)).to(device=device)
    return RefineResult(path, status_t, clear, clear >= -refiner.problem.feas_tol)


def slack_t(path: torch.Tensor, obstacles: torch.Tensor, req: torch.Tensor,
            mask: torch.Tensor) -> torch.Tensor:
    """:func:`~gnn_rl_nav.core.refine.geometry.slack` on tensors (B, n, M) [m]."""
    return torch.from_numpy(slack(_np(path), _np(obstacles), _np(req), _np(mask))).to(path)


def min_slack_t(slack_: torch.Tensor) -> torch.Tensor:
    return torch.from_numpy(np.asarray(min_slack(_np(slack_)))).to(slack_)


def required_t(obstacles: torch.Tensor, margin: torch.Tensor, clearance: float, n: int,
               first_slack: float | None = None) -> torch.Tensor:
    """:func:`~gnn_rl_nav.core.refine.geometry.required` on tensors, (B, n, M) [m]."""
    extra = {} if first_slack is None else {'first_slack': first_slack}
    return torch.from_numpy(np.ascontiguousarray(
        required(_np(obstacles), _np(margin), clearance, n, **extra))).to(obstacles)


def constraint_clearance(path: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor,
                         margin: torch.Tensor | None = None,
                         d_safe: float = D_SAFE) -> torch.Tensor:
    """
    Min over segments and real points of (distance - required clearance), (B,) [m].

    The quantity :class:`RefineResult` reports as ``clearance``; ``>= -feas_tol`` is feasible.

    :param path: (B, n, 2) robot-frame path [m].
    :param obstacles: (B, M, 2) robot-frame points [m].
    :param mask: (B, M) bool, True where the point is real.
    :param margin: optional (B, M) extra clearance per point [m] (R_s for neighbours).
    :param d_safe: required clearance from a scan point [m].
    """
    path, obstacles, mask, margin = check_inputs(path, obstacles, mask, margin)
    req = required_t(obstacles, margin, d_safe, path.shape[1])
    return min_slack_t(slack_t(path, obstacles, req, mask))


# (rows, req (B, n, M), slack of Q_ref (B, n, M)) -> (paths, solved, clearance) of those rows
SolveNeeded = Callable[[torch.Tensor, torch.Tensor, torch.Tensor],
                       tuple[torch.Tensor, torch.Tensor, torch.Tensor]]


def refine_needed(path_ref: torch.Tensor, obstacles: torch.Tensor, mask: torch.Tensor,
                  margin: torch.Tensor, d_safe: float, problem: RefineSettings,
                  solve_needed: SolveNeeded) -> RefineResult:
    """
    Check Q_ref, hand the rows that violate the clearance to ``solve_needed``, assemble.

    The batched twin of :func:`~gnn_rl_nav.core.refine.common.refine_row`.

    A row ``solve_needed`` reports unsolved keeps Q_ref and its clearance and gets
    :data:`REFINE_FAILED`.
    """
    bsz, n, _ = path_ref.shape
    req = required_t(obstacles, margin, d_safe, n)
    slack_ref = slack_t(path_ref, obstacles, req, mask)
    clearance = min_slack_t(slack_ref)
    path = path_ref.clone()
    status = torch.full((bsz,), REFINE_OK_UNCHANGED, dtype=torch.int64, device=path_ref.device)
    rows = (clearance < -problem.feas_tol).nonzero().flatten()
    if rows.numel() > 0:
        q, solved, clearance_rows = solve_needed(rows, req, slack_ref)
        path[rows] = torch.where(solved[:, None, None], q, path_ref[rows])
        clearance = clearance.clone()
        clearance[rows] = torch.where(solved, clearance_rows, clearance[rows])
        status[rows] = torch.where(solved, REFINE_SOLVED, REFINE_FAILED)
    return RefineResult(path, status, clearance, clearance >= -problem.feas_tol)


