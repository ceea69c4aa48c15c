"""
Verified-feasible start paths and the back-off of an unverified result (numpy, torch-free).

Shared by the single-robot backends (``sqp``, ``ipopt``).
"""

from __future__ import annotations

from functools import lru_cache
import math

import numpy as np

from gnn_rl_nav.core.refine import kernels
from gnn_rl_nav.core.refine.geometry import min_slack, norms, segment_distances, slack

# Start candidates: Q_ref turned about the robot, its tail (after q_2) turned about q_2, by
# these angles [rad], and Q_ref moved sideways by START_OFFSETS; each also pulled towards the
# robot by these factors.
START_ANGLES = tuple(math.radians(a) for a in (0, 8, -8, 16, -16, 25, -25, 35, -35, 50, -50,
                                                70, -70, 90, -90))
START_SCALES = (1.0, 0.7, 0.45, 0.25, 0.1)
START_OFFSETS = (0.1, -0.1, 0.2, -0.2, 0.3, -0.3, 0.45, -0.45, 0.6, -0.6)  # [m] sideways
# fractions of the way from the start to a solver's path that failed the verification
BACK_OFF = (0.875, 0.75, 0.625, 0.5, 0.375, 0.25, 0.125)


_ANG = np.asarray(START_ANGLES)
_ROT_T = np.stack((np.stack((np.cos(_ANG), np.sin(_ANG)), -1),
                   np.stack((-np.sin(_ANG), np.cos(_ANG)), -1)), -2)  # (A, 2, 2) transposed


_OFFS = np.asarray(START_OFFSETS)[:, None, None]  # (O, 1, 1) [m]
_SCALES = np.asarray(START_SCALES)[:, None, None, None]  # (S, 1, 1, 1)


@lru_cache(maxsize=16)
def _offset_ramp(n: int) -> np.ndarray:
    """(O, n, 1): offset [m] times each point's share ``min(1, 2 i / n)`` of it (read-only)."""
    ramp = np.minimum(2.0 * np.arange(1, n + 1) / n, 1.0)
    out = _OFFS * ramp[None, :, None]
    out.setflags(write=False)
    return out


def candidates(q_ref: np.ndarray) -> np.ndarray:
    """(C, n, 2) candidates from one (n, 2) reference: START_ANGLES, _OFFSETS, _SCALES."""
    n, a = q_ref.shape[0], len(START_ANGLES)
    # turned (A), tail bent about q_2 (A, when n > 2), moved sideways (O); written in place
    # (each numpy call costs more than its arithmetic here)
    bent = a if n > 2 else 0
    base = np.empty((a + bent + len(START_OFFSETS), n, 2))
    np.matmul(q_ref, _ROT_T, out=base[:a])  # each point turned by each angle
    if bent:
        pivot = q_ref[1]
        base[a:a + bent, :2] = q_ref[:2]
        base[a:a + bent, 2:] = (q_ref[2:] - pivot) @ _ROT_T + pivot
    # sideways: point i moves by min(1, 2 i / n) * offset across the reference's heading
    end = q_ref[-1] / max(float(np.linalg.norm(q_ref[-1])), 1e-9)
    np.add(q_ref, _offset_ramp(n) * np.array((-end[1], end[0])), out=base[a + bent:])
    return (_SCALES * base[None]).reshape(-1, *q_ref.shape)


def verified(paths: np.ndarray, points: np.ndarray, req: np.ndarray,
             feas_tol: float) -> np.ndarray:
    """(C,) bool: which paths (C, n, 2) keep ``req`` (n, M) from every point (M, 2)."""
    return min_slack(slack(paths, points, req)) >= -feas_tol


def feasible_start(q_ref: np.ndarray, points: np.ndarray, req: np.ndarray,
                   max_shift: float, cand: np.ndarray | None = None,
                   ref_dist: np.ndarray | None = None,
                   kern: kernels.NumpyKernels | None = None) -> tuple[np.ndarray, bool]:
    """
    Find the candidate path closest to Q_ref that keeps ``req`` from every point, if any.

    Candidates: Q_ref turned, bent, moved sideways and pulled in (:data:`START_ANGLES`,
    :data:`START_OFFSETS`, :data:`START_SCALES`; one is Q_ref itself), less those outside the
    box ``|q - q_ref| <= max_shift``; checked cheapest first against every point
    (``first_feasible`` of the kernels, :mod:`~gnn_rl_nav.core.refine.kernels`: the points
    that block Q_ref, then those that made a cheaper candidate fail, are checked first; that
    changes only the time, never the answer).

    :param q_ref: (n, 2) [m]; ``points``: (M, 2) real points [m]; ``req``: (n, M) [m].
    :param cand: the candidates inside the box, if the caller has them already (C, n, 2) [m].
    :param ref_dist: Q_ref's segment distances from ``points`` (n, M), if the caller has them
        already [m].
    :param kern: the kernels (default: C where built, else numpy; the same answer).
    :return: ``(path (n, 2), found)``; ``path`` is Q_ref when nothing was found.
    """
    kern = kern or kernels.get()
    if cand is None:
        cand = candidates(q_ref)
        cand = cand[np.abs(cand - q_ref).max((-2, -1)) <= max_shift]
    cand = cand[np.argsort(((cand - q_ref) ** 2).sum((-2, -1)), kind='stable')]  # cheapest first
    if points.shape[0] > 0:
        # a point farther than the longest candidate reaches plus its clearance cannot matter
        reach = math.sqrt(float((cand * cand).sum(-1).max())) + req.max()
        near = norms(points) <= reach
        points, req = points[near], req[:, near]
        if ref_dist is not None:
            ref_dist = ref_dist[:, near]
    if points.shape[0] == 0:
        return cand[0], True
    if ref_dist is None:
        ref_dist = segment_distances(q_ref, points)
    ref_clear = ref_dist - req  # (n, M): slack(q_ref, points, req)
    block = ref_clear.argmin(1)  # the point each segment of Q_ref violates most (if it does)
    block = block[ref_clear[:, block].min(0) < 0.0]
    # (req[:, near] can come out in Fortran order: the C kernels take C order)
    first = kern.first_feasible(cand, points, np.ascontiguousarray(req), block)
    return (cand[first], True) if first >= 0 else (q_ref, False)


def back_off(start: np.ndarray, q: np.ndarray, points: np.ndarray, req: np.ndarray,
             feas_tol: float) -> np.ndarray | None:
    """Return the farthest of :data:`BACK_OFF` on the way ``start -> q`` that verifies, or None."""
    tries = np.stack([start + a * (q - start) for a in BACK_OFF])
    ok = verified(tries, points, req, feas_tol)
    return tries[int(ok.argmax())] if ok.any() else None
