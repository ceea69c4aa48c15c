"""
What every backend shares (torch-free).

Status codes, the problem settings and their validation, the :class:`Refiner` protocol, the
input checks and the result assembly of one row.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math
from typing import Any, Callable, NamedTuple, Protocol, runtime_checkable

import numpy as np

from gnn_rl_nav.core.refine.geometry import min_slack, required, segment_distances, slack

REFINE_OK_UNCHANGED = 0  # Q_ref already feasible: returned as is, no solve
REFINE_SOLVED = 1  # solved and verified feasible
REFINE_FAILED = 2  # solver failed or result infeasible: path = Q_ref (fallback), feasible False

D_SAFE = 0.2  # [m] default required clearance from a scan point (the paper's d_safe)


def validate(obj: Any, ints: tuple[str, ...] = (), positive: tuple[str, ...] = (),
             non_negative: tuple[str, ...] = (), units: dict[str, str] | None = None,
             flags: tuple[str, ...] = (), choices: dict[str, tuple] | None = None) -> None:
    """
    Check a settings dataclass; raise ``ValueError`` naming the class, field and unit.

    Ints must be >= 1, every other field a finite number.

    :param positive: fields that must be > 0; ``non_negative``: fields that must be >= 0.
    :param units: unit of a field for the message, e.g. ``{'max_shift': 'm'}``.
    :param flags: fields that must be bools.
    :param choices: fields that must be one of the given values, e.g. ``{'kernel': (...)}``.
    """
    cls = type(obj).__name__
    units = units or {}

    def unit(name):
        return f' [{units[name]}]' if name in units else ''

    choices = choices or {}
    for f in fields(obj):
        value = getattr(obj, f.name)
        if f.name in choices:
            if value not in choices[f.name]:
                raise ValueError(f'{cls}.{f.name} must be one of {choices[f.name]}, got '
                                 f'{value!r}')
        elif f.name in flags:
            if not isinstance(value, bool):
                raise ValueError(f'{cls}.{f.name} must be a bool, got {value!r}')
        elif f.name in ints:
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f'{cls}.{f.name} must be an int >= 1, got {value!r}')
        elif (isinstance(value, bool) or not isinstance(value, (int, float))
              or not math.isfinite(value)):
            raise ValueError(f'{cls}.{f.name} must be a finite number{unit(f.name)}, got '
                             f'{value!r}')
    for name in positive:
        if getattr(obj, name) <= 0.0:
            raise ValueError(f'{cls}.{name} must be > 0{unit(name)}, got {getattr(obj, name)}')
    for name in non_negative:
        if getattr(obj, name) < 0.0:
            raise ValueError(f'{cls}.{name} must be >= 0{unit(name)}, got {getattr(obj, name)}')


@dataclass(frozen=True)
class RefineSettings:
    """
    Settings of the problem every backend solves (validated on construction).

    ``d_safe`` here is only the default of :func:`~gnn_rl_nav.core.refine.refine` (a one-call
    convenience); a :class:`Refiner` takes ``d_safe`` as an argument of every call, and nothing
    it builds depends on it, so a live change needs no new problem.

    :param d_safe: default required clearance between the path and a scan point [m].
    :param max_points: size of the pool of obstacle points nearest to the path.
    :param select_cell: grid cell [m]: of the points in one cell only the one nearest to the
        path is a candidate (dense scan points near the robot would otherwise fill the pool
        with near-duplicates); 0 disables the thinning. Every point is still verified.
    :param max_shift: box bound on ``|q_i - q_ref_i|`` per coordinate [m].
    :param feas_tol: tolerance when verifying feasibility [m].
    """

    d_safe: float = D_SAFE
    max_points: int = 48
    select_cell: float = 0.025
    max_shift: float = 1.0
    feas_tol: float = 1e-3

    def __post_init__(self):
        validate(self, ints=('max_points',), positive=('d_safe', 'max_shift', 'feas_tol'),
                 non_negative=('select_cell',),
                 units={'d_safe': 'm', 'select_cell': 'm', 'max_shift': 'm', 'feas_tol': 'm'})


def check_d_safe(d_safe: float) -> float:
    """Return ``d_safe`` as a float; raise ``ValueError`` unless finite and > 0 [m]."""
    if isinstance(d_safe, bool) or not isinstance(d_safe, (int, float, np.floating)) \
            or not math.isfinite(d_safe) or d_safe <= 0.0:
        raise ValueError(f'd_safe must be a finite number > 0 [m], got {d_safe!r}')
    return float(d_safe)


class RowResult(NamedTuple):
    """
    Result of one robot's refinement (numpy).

    :param path: (n, 2) refined path, or Q_ref where the status is FAILED [m].
    :param status: ``REFINE_*``.
    :param clearance: of the returned path: min over segments and points of (distance -
        required clearance) [m] (``inf`` without points); ``>= -feas_tol`` means feasible.
    :param feasible: whether the returned path keeps the clearance.
    """

    path: np.ndarray
    status: int
    clearance: float
    feasible: bool


@runtime_checkable
class Refiner(Protocol):
    """
    A refinement backend.

    ``refine`` is the single-robot numpy entry (the node's); ``refine_batch`` the batched torch
    one (the simulator's, :class:`~gnn_rl_nav.core.refine.batch.RefineResult`). Neither raises
    on a failed solve; both raise ``ValueError`` on malformed input. ``last_stats`` describes
    the last row solved (``'used'``: what was returned).
    """

    name: str
    problem: RefineSettings
    last_stats: dict

    def refine(self, path_ref: np.ndarray, points: np.ndarray,
               margin: np.ndarray | None = None, d_safe: float = D_SAFE,
               x0: np.ndarray | None = None) -> RowResult: ...

    def refine_batch(self, path_ref, obstacles, mask, margin=None, d_safe: float = D_SAFE,
                     x0=None): ...


def check_row(path_ref, points, margin=None, x0=None):
    """
    Check one robot's inputs; raise ``ValueError`` naming the problem.

    :return: float64 ``(path_ref (n, 2), points (M, 2), margin (M,), x0 (n, 2) or None)``.
    """
    path = np.asarray(path_ref, dtype=float)
    if path.ndim != 2 or path.shape[-1] != 2 or path.shape[0] < 1:
        raise ValueError(f'path_ref must be (n, 2) with n >= 1, got {path.shape}')
    if not np.isfinite(path).all():
        raise ValueError('path_ref holds NaN or inf')
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[-1] != 2:
        raise ValueError(f'points must be (M, 2), got {pts.shape}')
    if not np.isfinite(pts).all():
        raise ValueError('points holds NaN or inf')
    if margin is None:
        marg = np.zeros(pts.shape[0])
    else:
        marg = np.asarray(margin, dtype=float)
        if marg.shape != (pts.shape[0],):
            raise ValueError(f'margin must be None or ({pts.shape[0]},), got {marg.shape}')
        if not np.isfinite(marg).all() or (marg < 0.0).any():
            raise ValueError('margin must be finite and >= 0')
    if x0 is not None:
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != path.shape or not np.isfinite(x0).all():
            raise ValueError(f'x0 must be a finite {path.shape} array')
    return path, pts, marg, x0


# (req (n, M) of the row, Q_ref's segment distances (n, M) [m]) -> (path (n, 2) or None when
# unsolved)
SolveRow = Callable[[np.ndarray, np.ndarray], 'np.ndarray | None']


def refine_row(path_ref: np.ndarray, points: np.ndarray, margin: np.ndarray, d_safe: float,
               feas_tol: float, solve: SolveRow) -> RowResult:
    """
    Check Q_ref; where it violates the clearance, hand the row to ``solve``; assemble.

    A row ``solve`` leaves unsolved (``None``) keeps Q_ref and its clearance and gets
    :data:`REFINE_FAILED`. Inputs as returned by :func:`check_row`. ``solve`` also gets Q_ref's
    segment distances, which its start search needs again.
    """
    req = required(points, margin, d_safe, path_ref.shape[0])
    ref_dist = segment_distances(path_ref, points)  # (n, M) [m]
    clearance = float(min_slack(ref_dist - req))  # (= slack(path_ref, points, req))
    if clearance >= -feas_tol:
        return RowResult(path_ref.copy(), REFINE_OK_UNCHANGED, clearance, True)
    q = solve(req, ref_dist)
    if q is None:
        return RowResult(path_ref.copy(), REFINE_FAILED, clearance, False)
    clearance = float(min_slack(slack(q, points, req)))
    return RowResult(q, REFINE_SOLVED, clearance, clearance >= -feas_tol)
