"""The ``ipopt`` backend: CasADi's ``nlpsol('ipopt')``, one robot at a time (the reference)."""

from __future__ import annotations

from dataclasses import dataclass
import math
import signal
import threading

import numpy as np

from gnn_rl_nav.core.refine.common import RefineSettings, validate
from gnn_rl_nav.core.refine.geometry import EPS_LEN2, required, select_pairs
from gnn_rl_nav.core.refine.row import RowRefiner
from gnn_rl_nav.core.refine.start import back_off, feasible_start, verified

_EPS_DIST2 = 1e-12  # [m^2] smooths sqrt(d^2) at d = 0 in the CasADi constraint


@dataclass(frozen=True)
class IpoptSettings:
    """
    Settings of the ``ipopt`` backend (validated on construction).

    :param max_iter: Ipopt iteration limit of the one solve per row (from a feasible start it
        polishes; an unverified result is backed off, see :class:`IpoptRefiner`).
    :param tol: Ipopt's ``tol`` and ``constr_viol_tol`` (constraints are in [m]).
    :param segment_points: pool points each segment is constrained against in the problem
        (its nearest to the start path).
    :param start_inflation: a start path keeps ``d_safe`` plus this from every point, so that
        it lies strictly inside the feasible set [m].
    """

    max_iter: int = 10
    tol: float = 1e-6
    segment_points: int = 8
    start_inflation: float = 0.01

    def __post_init__(self):
        validate(self, ints=('max_iter', 'segment_points'), positive=('tol',),
                 non_negative=('start_inflation',),
                 units={'tol': 'm', 'start_inflation': 'm'})


class _DeferredSigint:
    """
    Ctrl-C held back during a CasADi solve and delivered after it; installed once per process.

    CasADi polls Python's signal handlers during a solve and turns a KeyboardInterrupt into a
    failed solve ('NonIpopt_Exception_Thrown'), so the program would never see the Ctrl-C. The
    first solve in the main thread wraps the program's SIGINT handler once: outside a solve the
    wrapper calls it, during one it only records the signal, which is delivered to that handler
    when the solve returns (the default one raises KeyboardInterrupt, a ROS node's stops it).
    If the program installs another handler later, the next solve wraps that one (once). Outside
    the main thread, or when the handler was not set from Python, solves run as they are.
    """

    def __init__(self):
        self._wrapped = None  # the program's handler
        self._solving = False
        self._caught = False

    def _handler(self, signum, frame):
        if self._solving:
            self._caught = True
        elif callable(self._wrapped):
            self._wrapped(signum, frame)
        elif self._wrapped == signal.SIG_DFL:  # re-raise with the default disposition
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            signal.raise_signal(signal.SIGINT)

    def call(self, fn, *args, **kwargs):
        """Call ``fn`` with Ctrl-C deferred until it returns (see the class docstring)."""
        if threading.current_thread() is not threading.main_thread():
            return fn(*args, **kwargs)
        current = signal.getsignal(signal.SIGINT)
        if current != self._handler:  # first solve, or the program set a new handler
            if current is None or current == signal.SIG_IGN:
                return fn(*args, **kwargs)
            self._wrapped = current
            signal.signal(signal.SIGINT, self._handler)
        self._solving, self._caught = True, False
        try:
            return fn(*args, **kwargs)
        finally:
            self._solving = False
            if self._caught:
                self._caught = False
                self._handler(signal.SIGINT, None)


DEFERRED_SIGINT = _DeferredSigint()


class IpoptRefiner(RowRefiner):
    """
    CasADi/Ipopt solver of Eq. 11 for one robot.

    The NLP is built once per number of path points ``n`` (on first use) with ``Q_ref``, the
    points and their required clearances as parameters, so a new ``d_safe`` needs no new NLP.

    Formulation: decision variables ``Q`` (2n); the constraint of segment ``j`` and point ``p``
    is ``sqrt(|p - a - t (b - a)|^2 + eps) - r >= 0`` with the projection parameter clamped,
    ``t = fmin(fmax(<p - a, b - a> / |b - a|^2, 0), 1)``. The squared distance is C1 in the
    segment end points (Danskin: the minimiser over ``t`` is unique), so only the second
    derivative jumps at the clamp. We constrain the distance, not its square: the gradient of
    ``d^2`` is ``2 d``, which vanishes when the reference passes through a point. ``eps = 1e-12
    m^2`` only guards ``d = 0``. Padding slots get ``lbg = -inf``.

    Each row that needs a solve goes through three steps:

    1. *Start*: the *fresh* start (:func:`~gnn_rl_nav.core.refine.start.feasible_start`), the
       candidate closest to Q_ref that keeps ``d_safe + start_inflation`` from every real
       point; or the caller's ``x0`` (such as the previous tick's solution moved into the
       current frame) where it keeps ``d_safe`` and is closer to Q_ref.
    2. *Ipopt* from that start, warm-start options (``mu_init 1e-4``, bound pushes ``1e-6``),
       on the ``segment_points`` points nearest to each segment of the start, at most
       ``max_iter`` iterations. Without a feasible start it starts from Q_ref.
    3. *Verification* against every real point: Ipopt's path if it keeps the clearance and
       costs no more than the fresh start; else the farthest of
       :data:`~gnn_rl_nav.core.refine.start.BACK_OFF` on the way from the start to Ipopt's
       path that verifies (the cost is convex, so that costs no more than the start); else the
       fresh start. ``x0`` itself is never returned while a fresh start exists: a robot that
       kept its previous path whenever the capped solve did not verify would stop following
       the policy. Without a fresh start ``x0`` is kept for the tick (it keeps ``d_safe``);
       without either the row fails.

    The navigator node passes no ``x0``: in the 4-robot DDS demo, starting from each robot's
    previous path kept robots on their earlier side choices (one of two runs timed out with a
    32 m path for a 9 m crossing; without it three of three runs finished in 49 s).

    Why this shape: an Ipopt iteration costs 0.2-0.5 ms here (MUMPS and CasADi overhead on a
    problem of 10 variables), and from Q_ref, which passes through an obstacle, Ipopt needed a
    median of 44 iterations (restoration phases) and failed on a quarter of the cluttered
    cases; from a feasible start it needs about a dozen, and the verified start bounds what a
    capped solve can lose. CasADi's ``sqpmethod`` + qpOASES from a start inside an obstacle
    has an infeasible linearised QP (4 of 40 cases solved); the ``sqp`` backend
    (:class:`~gnn_rl_nav.core.refine.sqp.SqpRefiner`) starts from the same verified start.

    ``last_stats`` after a solve: Ipopt's statistics plus ``'used'``: ``'ipopt'``,
    ``'back_off'``, ``'start'``, ``'warm_start'`` or ``'failed'`` (``'unchanged'`` when Q_ref
    was feasible).
    """

    name = 'ipopt'

    def __init__(self, problem: RefineSettings | None = None,
                 settings: IpoptSettings | None = None):
        """:param problem: the shared problem settings; ``settings``: Ipopt's own."""
        self.problem = problem or RefineSettings()
        self.settings = settings or IpoptSettings()
        self.k = min(self.settings.segment_points, self.problem.max_points)
        self._solvers: dict = {}  # n -> casadi Function, built on first use
        self.last_path: np.ndarray | None = None
        self.last_stats: dict = {}

    def solver(self, n: int):
        """Return the NLP for paths of ``n`` points (built on first use)."""
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f'n must be an int >= 1, got {n!r}')
        if n not in self._solvers:
            self._solvers[n] = self._build(n)
        return self._solvers[n]

    def _build(self, n: int):
        import casadi  # only the ipopt backend needs it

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
            inv_len2 = 1.0 / (casadi.dot(ab, ab) + EPS_LEN2)
            for m in range(k):
                i = j * k + m
                ap = pts[2 * i:2 * i + 2] - a
                t = casadi.fmin(casadi.fmax(casadi.dot(ap, ab) * inv_len2, 0.0), 1.0)
                w = ap - t * ab
                g.append(casadi.sqrt(casadi.dot(w, w) + _EPS_DIST2) - req[i])
        nlp = {'x': x, 'p': casadi.vertcat(q_ref, pts, req), 'f': casadi.sumsqr(x - q_ref),
               'g': casadi.vertcat(*g)}
        s = self.settings
        opts = {
            'print_time': 0,
            'ipopt.print_level': 0,
            'ipopt.sb': 'yes',
            'ipopt.max_iter': s.max_iter,
            'ipopt.tol': s.tol,
            'ipopt.constr_viol_tol': s.tol,
            'ipopt.mu_strategy': 'adaptive',
            # the start is (nearly always) strictly feasible: keep it where it is
            'ipopt.mu_init': 1e-4,
            'ipopt.warm_start_init_point': 'yes',
            'ipopt.warm_start_bound_push': 1e-6,
            'ipopt.warm_start_slack_bound_push': 1e-6,
            'ipopt.warm_start_mult_bound_push': 1e-6,
        }
        return casadi.nlpsol('refine', 'ipopt', nlp, opts)

    def solve_pairs(self, path_ref: np.ndarray, x0: np.ndarray, pts: np.ndarray,
                    req: np.ndarray, active: np.ndarray) -> np.ndarray:
        """
        One NLP solve on given pairs; NaN path when Ipopt throws.

        :param path_ref: (n, 2) [m]; ``x0``: (n, 2) start [m].
        :param pts: (n, k, 2) [m]; ``req``: (n, k) [m]; ``active``: (n, k) bool.
        :return: (n, 2) [m].
        """
        n = path_ref.shape[0]
        solver = self.solver(n)
        shift = self.problem.max_shift
        ref = np.asarray(path_ref, dtype=float).reshape(-1)
        p = np.concatenate((ref, np.asarray(pts, dtype=float).reshape(-1),
                            np.asarray(req, dtype=float).reshape(-1)))
        lbg = np.where(np.asarray(active).reshape(-1), 0.0, -np.inf)
        try:
            sol = DEFERRED_SIGINT.call(
                solver, x0=np.asarray(x0, dtype=float).reshape(-1), p=p, lbg=lbg,
                ubg=np.inf, lbx=ref - shift, ubx=ref + shift)
            self.last_stats = dict(solver.stats())
            q = np.array(sol['x'], dtype=float).reshape(n, 2)
        except RuntimeError:  # CasADi raises on evaluation errors: report a failed solve
            self.last_stats = {'success': False, 'return_status': 'exception'}
            q = np.full((n, 2), np.nan)
        self.last_path = q
        return q

    def _start_row(self, n: int) -> None:
        self.solver(n)
        self.last_stats = {'used': 'unchanged'}

    def _solve_row(self, ref: np.ndarray, pts: np.ndarray, margin: np.ndarray, req: np.ndarray,
                   d_safe: float, x0: np.ndarray | None,
                   ref_dist: np.ndarray | None = None) -> np.ndarray | None:
        """Run steps 1-3 of the class docstring; the path, or None when the row fails."""
        p, s = self.problem, self.settings
        n = ref.shape[0]
        start_req = required(pts, margin, d_safe + s.start_inflation, n)
        fresh, found = feasible_start(ref, pts, start_req, p.max_shift, None, ref_dist)
        warm = None
        if x0 is not None and np.abs(x0 - ref).max() <= p.max_shift \
                and verified(x0[None], pts, req, p.feas_tol)[0]:
            warm = x0
        cost = {'fresh': float(((fresh - ref) ** 2).sum()) if found else math.inf,
                'warm': math.inf if warm is None else float(((warm - ref) ** 2).sum())}
        start = warm if cost['warm'] < cost['fresh'] else fresh
        pairs = select_pairs(start, ref, pts, req, p.max_points, self.k, p.select_cell,
                             p.max_shift, need=req)
        q = self.solve_pairs(ref, start, pairs.pts, pairs.req, pairs.active)
        finite = bool(np.isfinite(q).all())
        out, used = None, 'failed'
        if finite and verified(q[None], pts, req, p.feas_tol)[0] and (
                float(((q - ref) ** 2).sum()) <= cost['fresh']):
            out, used = q, 'ipopt'
        else:  # a verified point on the way from the start to q, else the fresh start
            if found:
                out, used = fresh, 'start'
            elif warm is not None:  # no fresh candidate: keep the last safe path this tick
                out, used = warm, 'warm_start'
            if finite and used != 'failed':
                backed = back_off(start, q, pts, req, p.feas_tol)
                if backed is not None:
                    out, used = backed, 'back_off'
        self.last_stats['used'] = used
        return out
