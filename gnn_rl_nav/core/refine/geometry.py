"""
The refinement's geometry in numpy (torch-free).

Required clearances, segment distances, slacks and the choice of constraint pairs (see
:mod:`gnn_rl_nav.core.refine`).

One implementation for every backend: the single-robot backends (``sqp``, ``ipopt``) call it on
one row, the batched callers on ``(B, ...)`` arrays (every function broadcasts over leading
dimensions), the ``dual`` backend converts its tensors to and from it for the check of Q_ref
and the verification of its results.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

FIRST_SEGMENT_SLACK = 1e-3  # [m] the first segment may not come closer than ||o|| - this
FAR = 1.0e3  # [m] where padding (inactive) points are parked
EPS_LEN2 = 1e-12  # [m^2] guards the projection onto a zero-length segment


def required(points: np.ndarray, margin: np.ndarray, clearance: float, n: int,
             first_slack: float = FIRST_SEGMENT_SLACK) -> np.ndarray:
    """
    Return the required clearance of every segment from every point, (..., n, M) [m].

    ``r_m = clearance + margin_m``; the first segment gets ``min(r_m, ||o_m|| - first_slack)``,
    never below 0.

    :param points: (..., M, 2) [m]; ``margin``: (..., M) [m]; ``clearance``: d_safe [m].
    """
    r = clearance + margin  # (..., M)
    dist = norms(points)
    out = np.empty(r.shape[:-1] + (n, r.shape[-1]))  # written in place: fewer numpy calls
    out[...] = r[..., None, :]
    np.maximum(np.minimum(r, dist - first_slack), 0.0, out=out[..., 0, :])
    return out


_XY_FIRST: dict[int, tuple[int, ...]] = {}  # ndim -> axes of xy_first


def norms(a: np.ndarray) -> np.ndarray:
    """(...) lengths of (..., 2) vectors, ``np.linalg.norm(a, axis=-1)`` bit for bit, faster."""
    sq = a * a
    return np.sqrt(sq[..., 0] + sq[..., 1])


def xy_first(a: np.ndarray) -> np.ndarray:
    """Return a (..., 2) array's view with its last axis first, (2, ...) (``np.moveaxis``)."""
    nd = a.ndim
    axes = _XY_FIRST.get(nd)
    if axes is None:
        axes = _XY_FIRST.setdefault(nd, (nd - 1,) + tuple(range(nd - 1)))
    return a.transpose(axes)


def closest_xy(paths: np.ndarray, points_xy: np.ndarray):
    """
    Closest points of the path's segments (origin->q_1, ..., q_{n-1}->q_n) to points.

    x and y are stacked on a leading axis: on a robot's row of ~100 points the overhead of a
    numpy call, not the arithmetic, is the cost, and this halves the calls. The values are
    those of the plain formulas (``t = clip((p - a) . e / |e|^2, 0, 1)``, ``w = p - a - t e``),
    bit for bit.

    :param paths: (..., n, 2) paths [m].
    :param points_xy: (2, ..., K) point x and y [m]; its middle dimensions broadcast against
        the paths' leading ones.
    :return: ``t`` (..., n, K) clamped projection parameter, ``w`` (2, ..., n, K) point minus
        its closest segment point [m], ``e`` (2, ..., n, 1) segment vectors [m], ``len2``
        (..., n, 1) squared segment lengths (>= EPS_LEN2) [m^2].
    """
    q_lead, p_lead = paths.shape[:-2], points_xy.shape[1:-1]
    dims = max(len(q_lead), len(p_lead))  # both get as many leading dimensions
    q = xy_first(paths).reshape((2,) + (1,) * (dims - len(q_lead)) + paths.shape[:-1])
    a = np.zeros(q.shape + (1,), dtype=paths.dtype)  # (2, ..., n, 1) segment starts
    a[..., 1:, 0] = q[..., :-1]
    e = q[..., None] - a
    ee = e * e
    len2 = ee[0] + ee[1]
    np.maximum(len2, EPS_LEN2, out=len2)
    p = points_xy.reshape((2,) + (1,) * (dims - len(p_lead)) + p_lead + (1, points_xy.shape[-1]))
    ap = p - a  # (2, ..., n, K)
    t = ap * e
    t = t[0] + t[1]
    t /= len2
    np.maximum(t, 0.0, out=t)  # clip to [0, 1]
    np.minimum(t, 1.0, out=t)
    w = t * e
    np.subtract(ap, w, out=w)
    return t, w, e, len2


def norm_xy(w: np.ndarray) -> np.ndarray:
    """``sqrt(w_x^2 + w_y^2)`` of a stacked (2, ...) array, as written (not ``hypot``) [m]."""
    d = w * w
    d = d[0] + d[1]
    return np.sqrt(d, out=d)


def segment_distances(path: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(..., n, M) distance from every segment of ``path`` (..., n, 2) to every point [m]."""
    return norm_xy(closest_xy(path, xy_first(points))[1])


def slack(path: np.ndarray, points: np.ndarray, req: np.ndarray,
          mask: np.ndarray | None = None) -> np.ndarray:
    """(..., n, M) distance - required clearance [m]; ``inf`` where ``mask`` (..., M) is False."""
    d = segment_distances(path, points) - req
    if mask is None:
        return d
    return np.where(mask[..., None, :], d, math.inf)


def min_slack(slack_: np.ndarray) -> np.ndarray:
    """(...) min over segments and points of a slack (..., n, M) [m]; ``inf`` without points."""
    if slack_.shape[-1] == 0:
        return np.full(slack_.shape[:-2], math.inf, dtype=slack_.dtype)
    return slack_.min(axis=(-2, -1))


def row_clearance(path: np.ndarray, points: np.ndarray, req: np.ndarray) -> float:
    """Min of (distance - required clearance) of one path (n, 2) over all points (M, 2) [m]."""
    return float(min_slack(slack(path, points, req)))


def thin(score: np.ndarray, points: np.ndarray, cell: float) -> np.ndarray:
    """(M,) bool: the point of best (lowest) score in each grid cell of size ``cell``."""
    order = np.argsort(score, kind='stable')
    ij = np.clip(np.floor(points / cell), -2.0**20, 2.0**20).astype(np.int64) + 2**20
    key = (ij[:, 0] * 2**21 + ij[:, 1])[order]
    perm = np.argsort(key, kind='stable')
    key_sorted = key[perm]
    first = np.ones(key_sorted.shape, dtype=bool)
    first[1:] = key_sorted[1:] != key_sorted[:-1]
    keep = np.zeros(score.shape, dtype=bool)
    keep[order[perm]] = first
    return keep


@dataclass
class Pairs:
    """
    The constraint pairs of one row: segment j against k points.

    ``pts``: (n, k, 2) point coordinates [m]; ``req``: (n, k) clearance the solver aims at [m];
    ``active``: (n, k) bool, False for padding (parked at :data:`FAR`, ``req`` 0); ``need``:
    (n, k) clearance the verification asks for (``<= req``) [m]; ``index``: (n, k) index of
    the point in the row's points (-1 for padding).
    """

    pts: np.ndarray
    req: np.ndarray
    active: np.ndarray
    need: np.ndarray
    index: np.ndarray


def select_pairs(path: np.ndarray, path_ref: np.ndarray, points: np.ndarray, req: np.ndarray,
                 max_points: int, segment_points: int, select_cell: float, max_shift: float,
                 slack_: np.ndarray | None = None, thin_out: bool = True,
                 need: np.ndarray | None = None) -> Pairs:
    """
    Choose one row's constraint pairs around ``path`` (see :mod:`gnn_rl_nav.core.refine`).

    Points out of reach of any path in the box are dropped; of the rest (one per
    ``select_cell`` cell when ``thin_out``), the ``max_points`` nearest to ``path`` form a
    pool; each segment gets the ``segment_points`` pool points nearest to it.

    :param path: (n, 2) path the points are chosen around [m].
    :param path_ref: (n, 2) reference path (its box bounds the reach) [m].
    :param points: (M, 2) real points [m]; ``req``: (n, M) [m].
    :param slack_: optional precomputed ``slack(path, points, req)``.
    :param need: (n, M) clearance the verification asks for (default ``req``) [m].
    """
    n = path.shape[0]
    m = points.shape[0]
    reach = float(norms(path_ref).max()) + math.sqrt(2.0) * max_shift
    if slack_ is None:
        slack_ = slack(path, points, req)  # (n, M)
    far = norms(points) - req.max(0) > reach
    score = np.where(far, math.inf, slack_.min(0))  # (M,)
    if thin_out and select_cell > 0.0 and m > 0:
        score = np.where(thin(score, points, select_cell), score, math.inf)
    slack_ = np.where(np.isfinite(score)[None], slack_, math.inf)
    pool_k = min(max_points, m)
    pool = np.argsort(score, kind='stable')[:pool_k]  # (P,)
    pool_slack = slack_[:, pool]  # (n, P)
    seg_k = min(segment_points, pool_k)
    seg_idx = np.argsort(pool_slack, axis=-1, kind='stable')[:, :seg_k]  # (n, k)
    seg_slack = np.take_along_axis(pool_slack, seg_idx, -1)
    idx = pool[seg_idx]  # (n, k) into M
    active = np.isfinite(seg_slack)
    pts = np.where(active[..., None], points[idx], FAR)
    req_sel = np.where(active, np.take_along_axis(req, idx, -1), 0.0)
    need_sel = req_sel if need is None else np.where(active, np.take_along_axis(need, idx, -1),
                                                    req_sel)
    index = np.where(active, idx, -1)
    pad = min(segment_points, max_points) - seg_k  # fewer points than slots
    if pad > 0:
        pts = np.concatenate((pts, np.full((n, pad, 2), FAR)), 1)
        req_sel = np.concatenate((req_sel, np.zeros((n, pad))), 1)
        need_sel = np.concatenate((need_sel, np.zeros((n, pad))), 1)
        active = np.concatenate((active, np.zeros((n, pad), dtype=bool)), 1)
        index = np.concatenate((index, np.full((n, pad), -1)), 1)
    return Pairs(pts, req_sel, active, need_sel, index)
