"""
Verified-feasible start paths and the back-off of an unverified result (numpy, torch-free).

Shared by the single-robot backends (``sqp``, ``ipopt``).
"""

from __future__ import annotations

import math

import numpy as np

from gnn_rl_nav.core.refine.geometry import closest, min_slack, slack

# Start candidates: Q_ref turned about the robot, its tail (after q_2) turned about q_2, by
# these angles [rad], and Q_ref moved sideways by START_OFFSETS; each also pulled towards the
# robot by these factors.
START_ANGLES = tuple(math.radians(a) for a in (0, 8, -8, 16, -16, 25, -25, 35, -35, 50, -50,
                                                70, -70, 90, -90))
START_SCALES = (1.0, 0.7, 0.45, 0.25, 0.1)
START_OFFSETS = (0.1, -0.1, 0.2, -0.2, 0.3, -0.3, 0.45, -0.45, 0.6, -0.6)  # [m] sideways
START_CHUNK = 48  # candidates checked at once, cheapest first
# fractions of the way from the start to a solver's path that failed the verification
BACK_OFF = (0.875, 0.75, 0.625, 0.5, 0.375, 0.25, 0.125)


def candidates(q_ref: np.ndarray) -> np.ndarray:
    """(C, n, 2) candidates from one (n, 2) reference: START_ANGLES, _OFFSETS, _SCALES."""
    ang = np.asarray(START_ANGLES)
    c, s = np.cos(ang), np.sin(ang)
    rot = np.stack((np.stack((c, -s), -1), np.stack((s, c), -1)), -2)  # (A, 2, 2)
    paths = [np.einsum('aij,nj->ani', rot, q_ref)]
    n = q_ref.shape[0]
    if n > 2:
        pivot = q_ref[1]
        tail = np.einsum('aij,nj->ani', rot, q_ref[2:] - pivot) + pivot
        head = np.broadcast_to(q_ref[:2], (len(START_ANGLES), 2, 2))
        paths.append(np.concatenate((head, tail), 1))
    # sideways: point i moves by min(1, 2 i / n) * offset across the reference's heading
    end = q_ref[-1] / max(float(np.linalg.norm(q_ref[-1])), 1e-9)
    side = np.array((-end[1], end[0]))
    offs = np.asarray(START_OFFSETS)
    ramp = np.minimum(2.0 * np.arange(1, n + 1) / n, 1.0)
    paths.append(q_ref + offs[:, None, None] * ramp[None, :, None] * side)
    scales = np.asarray(START_SCALES)
    return (scales[:, None, None, None] * np.concatenate(paths)[None]).reshape(-1, *q_ref.shape)


def verified(paths: np.ndarray, points: np.ndarray, req: np.ndarray,
             feas_tol: float) -> np.ndarray:
    """(C,) bool: which paths (C, n, 2) keep ``req`` (n, M) from every point (M, 2)."""
    return min_slack(slack(paths, points, req)) >= -feas_tol


def feasible_start(q_ref: np.ndarray, points: np.ndarray, req: np.ndarray,
                   max_shift: float) -> tuple[np.ndarray, bool]:
    """
    Find the candidate path closest to Q_ref that keeps ``req`` from every point, if any.

    Candidates: Q_ref turned, bent, moved sideways and pulled in (:data:`START_ANGLES`,
    :data:`START_OFFSETS`, :data:`START_SCALES`; one is Q_ref itself), less those outside the
    box ``|q - q_ref| <= max_shift``; checked cheapest first against every point.

    :param q_ref: (n, 2) [m]; ``points``: (M, 2) real points [m]; ``req``: (n, M) [m].
    :return: ``(path (n, 2), found)``; ``path`` is Q_ref when nothing was found.
    """
    cand = candidates(q_ref)
    cand = cand[np.abs(cand - q_ref).max((-2, -1)) <= max_shift]
    cand = cand[np.argsort(((cand - q_ref) ** 2).sum((-2, -1)), kind='stable')]  # cheapest first
    if points.shape[0] > 0:
        # a point farther than the longest candidate reaches plus its clearance cannot matter
        reach = np.linalg.norm(cand, axis=-1).max() + req.max()
        near = np.linalg.norm(points, axis=-1) <= reach
        points, req = points[near], req[:, near]
    if points.shape[0] == 0:
        return cand[0], True
    px, py = points[:, 0], points[:, 1]
    for first in range(0, cand.shape[0], START_CHUNK):  # the first feasible one is the closest
        chunk = cand[first:first + START_CHUNK]
        _, wx, wy, _, _, _ = closest(chunk[..., 0], chunk[..., 1], px, py)
        ok = (np.sqrt(wx * wx + wy * wy) - req).min((-2, -1)) >= 0.0  # (C,)
        if ok.any():
            return chunk[int(ok.argmax())], True
    return q_ref, False


def back_off(start: np.ndarray, q: np.ndarray, points: np.ndarray, req: np.ndarray,
             feas_tol: float) -> np.ndarray | None:
    """Return the farthest of :data:`BACK_OFF` on the way ``start -> q`` that verifies, or None."""
    tries = np.stack([start + a * (q - start) for a in BACK_OFF])
    ok = verified(tries, points, req, feas_tol)
    return tries[int(ok.argmax())] if ok.any() else None
