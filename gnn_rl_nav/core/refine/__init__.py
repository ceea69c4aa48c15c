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
the ``segment_points`` pool points nearest to it (a backend setting). Every result is verified
against *all* real points.

Backends (one module each, one :class:`~gnn_rl_nav.core.refine.common.Refiner` protocol, each
with its own settings dataclass beside the shared :class:`RefineSettings`):

* ``'sqp'`` (:class:`~gnn_rl_nav.core.refine.sqp.SqpRefiner`, numpy + DAQP, **torch-free**):
  from a verified start, a feasible SQP whose every iterate keeps the clearance from every
  point; the navigator's default.
* ``'ipopt'`` (:class:`~gnn_rl_nav.core.refine.ipopt.IpoptRefiner`, CasADi): the same start,
  then Ipopt capped at ``max_iter`` iterations and backed off to a verified path; the reference.
* ``'dual'`` (:class:`~gnn_rl_nav.core.refine.dual.DualRefiner`, torch): the paper's
  alternation (Eq. 13-15) batched over robots.

Modules: :mod:`~.geometry` (numpy: clearances, distances, the choice of pairs), :mod:`~.start`
(numpy: verified starts, back-off), :mod:`~.common` (numpy: settings, protocol, input checks,
result assembly of one row), :mod:`~.row` (numpy: ``RowRefiner``, the base of the two
single-robot backends), :mod:`~.batch` (torch: the batched entry and its result), :mod:`~.sqp`,
:mod:`~.ipopt`, :mod:`~.dual`.

Torch-free use (the navigator node on a robot): nothing here imports torch until a torch name
(:func:`refine`, :class:`RefineResult`, :class:`DualRefiner`, :func:`constraint_clearance`) is
used. The numpy entry is::

    from gnn_rl_nav.core.refine import make_refiner
    refiner = make_refiner('sqp')            # build once, keep (the Navigator owns one)
    res = refiner.refine(path_ref, points, margin, d_safe)
    # path_ref: (n, 2) float robot-frame reference path [m]
    # points:   (M, 2) float robot-frame obstacle points, all real (scan points, neighbours) [m]
    # margin:   (M,) float extra clearance per point [m] (R_s for neighbours, 0 for scan points),
    #           or None
    # d_safe:   float required clearance [m]; may change every call (no rebuild)
    # res: RowResult(path (n, 2) [m], status REFINE_*, clearance [m], feasible bool)

A failed solve never raises: it returns :data:`REFINE_FAILED` with the reference path (the caller
then stops the robot). Malformed input (wrong shapes, NaN/inf in the path or in a real obstacle
point) is a caller bug and raises ``ValueError``.
"""

from __future__ import annotations

from gnn_rl_nav.core.refine.common import (
    check_d_safe,
    D_SAFE,
    REFINE_FAILED,
    REFINE_OK_UNCHANGED,
    REFINE_SOLVED,
    Refiner,
    RefineSettings,
    RowResult,
)
from gnn_rl_nav.core.refine.geometry import FIRST_SEGMENT_SLACK

BACKENDS = ('sqp', 'ipopt', 'dual')
DEFAULT_BACKEND = 'sqp'

__all__ = ['BACKENDS', 'constraint_clearance', 'D_SAFE', 'DEFAULT_BACKEND', 'DualRefiner',
           'DualSettings', 'FIRST_SEGMENT_SLACK', 'IpoptRefiner', 'IpoptSettings', 'make_refiner',
           'refine', 'REFINE_FAILED', 'REFINE_OK_UNCHANGED', 'REFINE_SOLVED', 'RefineResult',
           'RefineSettings', 'Refiner', 'RowResult', 'SqpRefiner', 'SqpSettings']

# names resolved on first use, so that importing this package loads neither torch nor casadi
_LAZY = {
    'RefineResult': 'batch', 'constraint_clearance': 'batch',
    'DualRefiner': 'dual', 'DualSettings': 'dual',
    'IpoptRefiner': 'ipopt', 'IpoptSettings': 'ipopt',
    'SqpRefiner': 'sqp', 'SqpSettings': 'sqp',
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f'{__name__}.{_LAZY[name]}'), name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def make_refiner(backend: str = DEFAULT_BACKEND, problem: RefineSettings | None = None,
                 settings=None) -> Refiner:
    """
    Build a backend (see the module docstring); keep it for repeated calls.

    :param backend: one of :data:`BACKENDS`.
    :param problem: the shared problem settings (default :class:`RefineSettings`).
    :param settings: the backend's own (``SqpSettings``, ``IpoptSettings``, ``DualSettings``;
        default: that class's defaults).
    :raises ValueError: on an unknown backend, settings of another backend, or a backend whose
        solver package (daqp, casadi) is not installed (the message names it).
    """
    if backend not in BACKENDS:
        raise ValueError(f'backend must be one of {BACKENDS}, got {backend!r}')
    import importlib

    try:
        module = importlib.import_module(f'{__name__}.{backend}')
    except ImportError as exc:  # a robot install without the backend's solver package
        need = {'sqp': 'daqp', 'ipopt': 'casadi'}.get(backend, exc.name)
        raise ValueError(
            f'refine_solver {backend!r} needs the Python package {need!r}, which is not '
            f'installed ({exc}); pip install {need} (requirements-robot.txt installs both), or '
            f'choose another refine_solver of {BACKENDS}') from None
    refiner_cls, settings_cls = {
        'sqp': ('SqpRefiner', 'SqpSettings'), 'ipopt': ('IpoptRefiner', 'IpoptSettings'),
        'dual': ('DualRefiner', 'DualSettings')}[backend]
    settings_cls = getattr(module, settings_cls)
    if settings is None:
        settings = settings_cls()
    elif not isinstance(settings, settings_cls):
        raise ValueError(f'settings of backend {backend!r} must be a {settings_cls.__name__}, '
                         f'got {type(settings).__name__}')
    return getattr(module, refiner_cls)(problem or RefineSettings(), settings)


def refine(path_ref, obstacles, mask, margin=None, settings: RefineSettings | None = None,
           backend: str = 'dual', x0=None, d_safe: float | None = None,
           backend_settings=None):
    """
    Refine reference paths (Eq. 11): smallest move that keeps the required clearance (torch).

    Builds the backend for this one call; hold a :func:`make_refiner` for repeated calls (the
    ``ipopt`` NLP takes tens of milliseconds to build).

    :param path_ref: (B, n, 2) robot-frame reference paths [m].
    :param obstacles: (B, M, 2) robot-frame obstacle points (scan points, neighbours) [m].
    :param mask: (B, M) bool, True where the point is real.
    :param margin: optional (B, M) extra clearance per point [m] (R_s for neighbours, 0 else).
    :param settings: the shared problem settings.
    :param backend: one of :data:`BACKENDS`.
    :param x0: optional (B, n, 2) warm start, e.g. each robot's previous path moved into its
        current frame [m]: a start candidate of ``'sqp'`` and ``'ipopt'`` (used where it keeps
        the clearance), the first iterate of ``'dual'``.
    :param d_safe: required clearance from a scan point [m] (default ``settings.d_safe``).
    :param backend_settings: the backend's own settings (see :func:`make_refiner`).
    :return: :class:`RefineResult`; never raises on a failed solve.
    :raises ValueError: on malformed input or an unknown backend.
    """
    if backend not in BACKENDS:
        raise ValueError(f'backend must be one of {BACKENDS}, got {backend!r}')
    settings = settings or RefineSettings()
    refiner = make_refiner(backend, settings, backend_settings)
    d_safe = settings.d_safe if d_safe is None else check_d_safe(d_safe)
    return refiner.refine_batch(path_ref, obstacles, mask, margin, d_safe, x0)
