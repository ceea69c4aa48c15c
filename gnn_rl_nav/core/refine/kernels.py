"""
The inner loops of the ``sqp`` refinement and its start search: numpy, and the same in C.

A robot's row is 5 segments against ~100 points; there numpy's cost is its calls (~1 us each),
not their arithmetic, and one SQP iteration makes about a hundred. :class:`CKernels` does each
loop in one call of the extension ``_ckernels`` (``_ckernels.c``, built by ``setup.py`` where
a C compiler is; optional). :class:`NumpyKernels` is the reference and the fallback where the
extension was not built: the same values bit for bit (the C code follows numpy's order of
operations and is built without fused multiply-add; ``test/test_refine_kernels.py`` compares
every function and whole refinements), so a robot without the extension drives exactly as one
with it, only slower.

Why not one implementation: numpy alone misses the refinement's 2 ms p99 on this size (issue
14: every numpy trick measured), and C alone would leave a robot whose install could not
compile it without a refinement. The numpy functions stay the definition; the C loops are
tested against them, not the other way round.

The functions (``pts`` (M, 2) points [m], ``req`` (n, M) required clearances [m], paths
(n, 2) or (C, n, 2) [m], every array C-contiguous float64):

* ``prepared(pts)``: the points in the kernel's own layout (numpy: x and y stacked, (2, M)).
* ``evaluate(x, pp, req)``: what the check of a step and the next linearisation need
  (numpy: :class:`Eval`; C: the min slack, the linearisation recomputes the rest);
  ``lowest(ev)``: its min slack [m].
* ``violation(x, pp, req)``: ``(ev, min slack, sum of squared violations [m^2])``.
* ``linearise(ev, x, pp, req, k, inflation, keep, elastic, want_curv)``: ``(A, b, curv)``
  (:meth:`NumpyKernels.linearise`).
* ``first_feasible(cand, pts, req, block)``: the first path of ``cand`` that keeps ``req``
  from every point, or -1.
* ``largest_slack(cand, pts, req, count)``: the ``count`` paths of largest min slack.
"""

from __future__ import annotations

from functools import lru_cache
import math
from typing import NamedTuple

import numpy as np

from gnn_rl_nav.core.refine.geometry import closest_xy, min_slack, norm_xy, slack

try:
    from gnn_rl_nav.core.refine import _ckernels
    C_MISSING = ''
except ImportError as exc:  # not built (no compiler at install): the numpy kernels
    _ckernels = None
    C_MISSING = f'{exc}'

KERNELS = ('auto', 'c', 'numpy')
# every k-th point (the scan's are in beam order) probes the candidates' slack in the numpy
# largest_slack: a speed setting only, the choice is the same for any
PROBE_STRIDE = 16
PROBE_CHUNK = 8  # candidates whose exact slack is computed at once
# (numpy first_feasible: candidates checked against the blocking points at once, cheapest
# first; half of the starts are found among the ~40 cheapest of ~190)
START_WINDOW = 96
START_FULL = 8  # (numpy first_feasible: the cheapest survivors checked against every point)


class Eval(NamedTuple):
    """
    One path's segments against the row's points (the numpy kernels' evaluation).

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


@lru_cache(maxsize=256)
def _row_starts(n: int, m: int) -> np.ndarray:
    """(n, 1) index of each segment's first entry in a flattened (n, m) array."""
    out = np.arange(n)[:, None] * m
    out.setflags(write=False)
    return out


class NumpyKernels:
    """The reference kernels (numpy only); see the module docstring."""

    name = 'numpy'

    @staticmethod
    def prepared(pts: np.ndarray) -> np.ndarray:
        """(2, M) x and y of points (M, 2) [m]."""
        return np.ascontiguousarray(pts.T)

    @staticmethod
    def evaluate(x: np.ndarray, pxy: np.ndarray, req: np.ndarray) -> Eval:
        """Evaluate path ``x`` (n, 2) against points ``pxy`` (2, M) [m], ``req`` (n, M) [m]."""
        t, w, e, len2 = closest_xy(x, pxy)
        d = norm_xy(w)
        return Eval(d - req, t, w, d, e, len2)

    @staticmethod
    def lowest(ev: Eval) -> float:
        """Min slack of an evaluation [m]."""
        return float(ev.sl.min())

    @classmethod
    def violation(cls, x: np.ndarray, pxy: np.ndarray, req: np.ndarray):
        """Return ``(evaluation, min slack [m], sum of squared violations [m^2])`` of ``x``."""
        ev = cls.evaluate(x, pxy, req)
        return ev, float(ev.sl.min()), float((np.minimum(ev.sl, 0.0) ** 2).sum())

    @staticmethod
    def linearise(ev: Eval, x: np.ndarray, pxy: np.ndarray, req: np.ndarray, k: int,
                  inflation: float, keep: bool, elastic: bool = False,
                  want_curv: bool = False):
        """
        Return the linearised clearance constraints ``A dx <= b`` of ``k`` pairs per segment.

        With ``t`` the projection parameter and ``u`` the unit vector from the closest segment
        point to the obstacle point, ``d(x + dx) ~ d + (1 - t) u . da + t u . db`` with a sign
        flip (``dd/da = -(1 - t) u``, ``dd/db = -t u``), so ``d + J dx >= aim`` reads
        ``(1 - t) u . da + t u . db <= d - aim``; the ``k`` pairs are those of least slack.
        A segment's pairs come by slack, ties by
        point (all of them in point order when there are no more than ``k``): the rows'
        order is defined, so the C kernel writes the same matrix.

        :param ev: the iterate's evaluation (:meth:`evaluate` of ``x``); ``req``: (n, M) [m].
        :param keep: aim at ``min(r + inflation, max(d, r))`` (``x`` satisfies its own
            linearisation); else at ``r + inflation`` (the repair phase).
        :param elastic: add the column ``-1`` of the repair's elastic variable.
        :param want_curv: also return what the Lagrangian's Hessian needs (else None).
        :return: ``A`` (R, 2n or 2n + 1), ``b`` (R,), the curvature data or None.
        """
        n, m = ev.sl.shape
        if m > k:
            idx = ev.sl.argsort(axis=1, kind='stable')[:, :k]  # (n, k)
            kk = k
        else:
            idx = np.broadcast_to(np.arange(m), (n, m))
            kk = m
        pos_t, pos_rest, seg = _layout(n, kk)
        flat = idx + _row_starts(n, m)  # (n, kk) into the flattened (n, M) arrays
        t, d, r = ev.t.take(flat), ev.d.take(flat), req.take(flat)
        w = ev.w.reshape(2, n * m).take(flat, axis=1)  # (2, n, kk)
        if d.size and d.min() < 1e-9:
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
        return np.ascontiguousarray(a[:, :2 * n + int(elastic)]), (d - aim).reshape(-1), curv

    @staticmethod
    def first_feasible(cand: np.ndarray, points: np.ndarray, req: np.ndarray,
                       block: np.ndarray) -> int:
        """
        Index of the first path of ``cand`` (C, n, 2) whose slack is >= 0 everywhere, or -1.

        Exact but cheap: the live candidates (:data:`START_WINDOW` at a time, in order) are
        first checked against a small *blocking* set of points (``block``, then each point that
        made an earlier candidate fail), and only the first survivors against all points. A
        candidate the blocking set removes violates a real point, so the set changes only the
        time, never the answer.
        """
        for low in range(0, cand.shape[0], START_WINDOW):
            live = np.arange(low, min(low + START_WINDOW, cand.shape[0]))
            fresh = block
            while live.size:
                if fresh.size:  # the live candidates passed every earlier blocking point
                    ok = slack(cand[live], points[fresh], req[:, fresh]).min((-2, -1)) >= 0.0
                    live = live[ok]
                first = live[:START_FULL]  # the first survivors, against every point
                if not first.size:
                    break
                slack_ = slack(cand[first], points, req)  # (F, n, M)
                ok = slack_.min((-2, -1)) >= 0.0
                if ok.any():  # every earlier candidate failed: this one is the first
                    return int(first[int(ok.argmax())])
                # what made each of them fail (not yet a blocking point: they passed those)
                fresh = slack_.min(1).argmin(-1)
                block = np.concatenate((block, fresh))
                live = live[first.size:]
        return -1

    @staticmethod
    def largest_slack(cand: np.ndarray, pts: np.ndarray, req: np.ndarray,
                      count: int) -> np.ndarray:
        """
        Return the ``count`` candidates of largest min slack, largest first (ties: lower first).

        As ``argsort(-min_slack(slack(cand, pts, req[None])), kind='stable')[:count]``,
        without checking every candidate against every point: the slack from every
        :data:`PROBE_STRIDE`-th point bounds a candidate's from above, and candidates are
        checked exactly in the order of that bound, :data:`PROBE_CHUNK` at a time, while their
        bound reaches the ``count``-th largest exact slack so far. A candidate left out has a
        bound, hence a slack, below that, so it cannot be in the answer.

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


class CKernels(NumpyKernels):
    """The same kernels in C (``_ckernels``); see the module docstring."""

    name = 'c'

    @staticmethod
    def prepared(pts: np.ndarray) -> np.ndarray:
        """Return the points (M, 2) as they are, C-contiguous [m]."""
        return np.ascontiguousarray(pts)

    @staticmethod
    def evaluate(x: np.ndarray, pts: np.ndarray, req: np.ndarray) -> float:
        """Return the min slack of ``x`` (the linearisation recomputes the rest in C) [m]."""
        return _ckernels.min_slack(x, pts, req)

    @staticmethod
    def lowest(ev: float) -> float:
        return ev

    @staticmethod
    def violation(x: np.ndarray, pts: np.ndarray, req: np.ndarray):
        low, merit = _ckernels.violation(x, pts, req)
        return low, low, merit

    @staticmethod
    def linearise(ev, x: np.ndarray, pts: np.ndarray, req: np.ndarray, k: int,
                  inflation: float, keep: bool, elastic: bool = False,
                  want_curv: bool = False):
        """As :meth:`NumpyKernels.linearise`; the curvature data come from the numpy kernel."""
        if want_curv:
            pxy = NumpyKernels.prepared(pts)
            return NumpyKernels.linearise(NumpyKernels.evaluate(x, pxy, req), x, pxy, req, k,
                                          inflation, keep, elastic, want_curv)
        n, m = req.shape
        rows = n * min(k, m)
        a = np.empty((rows, 2 * n + int(elastic)))
        b = np.empty(rows)
        _ckernels.linearise(x, pts, req, k, inflation, keep, elastic, a, b)
        return a, b, None

    @staticmethod
    def first_feasible(cand: np.ndarray, points: np.ndarray, req: np.ndarray,
                       block: np.ndarray) -> int:
        return _ckernels.first_feasible(cand, points, req, block)

    @staticmethod
    def largest_slack(cand: np.ndarray, pts: np.ndarray, req: np.ndarray,
                      count: int) -> tuple:
        return _ckernels.largest_slack(cand, pts, req, count)


NUMPY = NumpyKernels()
C = CKernels() if _ckernels is not None else None


def get(name: str = 'auto') -> NumpyKernels:
    """
    Return the kernels ``name`` (``'auto'``: C where built, else numpy; ``'c'``; ``'numpy'``).

    :raises ValueError: an unknown name, or ``'c'`` where the extension was not built (with
        why).
    """
    if name not in KERNELS:
        raise ValueError(f'unknown refinement kernels {name!r}; choose one of {KERNELS}')
    if name == 'numpy' or (name == 'auto' and C is None):
        return NUMPY
    if C is None:
        raise ValueError('the C refinement kernels (gnn_rl_nav.core.refine._ckernels) are not '
                         f'built: {C_MISSING} (reinstall the package where a C compiler and '
                         "the Python headers are, or use kernel='numpy')")
    return C


def refinement_summary(backend: str) -> str:
    """Name a refinement backend for a log line: ``'sqp (C kernels)'``, ``'ipopt'``, ..."""
    if backend != 'sqp':
        return backend
    return f'sqp ({"C" if get().name == "c" else "numpy"} kernels)'
