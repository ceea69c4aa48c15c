"""
The base of the single-robot backends (``sqp``, ``ipopt``): one row at a time, numpy.

:class:`RowRefiner` checks the inputs, returns a feasible Q_ref unchanged and hands the rest to
the backend's ``_solve_row`` (through :func:`~gnn_rl_nav.core.refine.common.refine_row`); its
``refine_batch`` loops over the rows of a batch (torch is imported only there).
"""

from __future__ import annotations

import numpy as np

from gnn_rl_nav.core.refine.common import (
    check_d_safe,
    check_row,
    D_SAFE,
    refine_row,
    RefineSettings,
    RowResult,
)


class RowRefiner:
    """
    One robot at a time: a subclass sets ``problem`` and writes ``_start_row`` and ``_solve_row``.

    ``_start_row(n)`` prepares a row of ``n`` points (``last_stats`` as for an unchanged
    Q_ref); ``_solve_row(ref, pts, margin, req, d_safe, x0, ref_dist)`` returns the path, or
    None when the row fails (``ref_dist``: Q_ref's segment distances (n, M) [m]).
    """

    problem: RefineSettings
    last_stats: dict

    def refine(self, path_ref: np.ndarray, points: np.ndarray, margin: np.ndarray | None = None,
               d_safe: float = D_SAFE, x0: np.ndarray | None = None) -> RowResult:
        """
        Refine one robot's path (numpy, torch-free).

        :param path_ref: (n, 2) robot-frame reference path [m].
        :param points: (M, 2) robot-frame obstacle points, all real [m].
        :param margin: optional (M,) extra clearance per point [m] (R_s for neighbours).
        :param d_safe: required clearance from a scan point [m].
        :param x0: optional (n, 2) further start candidate [m], e.g. this robot's previous
            solution moved into the current robot frame; used only where it keeps the
            clearance.
        :return: :class:`~gnn_rl_nav.core.refine.common.RowResult`.
        """
        path_ref, points, margin, x0 = check_row(path_ref, points, margin, x0)
        d_safe = check_d_safe(d_safe)
        self._start_row(path_ref.shape[0])
        return refine_row(path_ref, points, margin, d_safe, self.problem.feas_tol,
                          lambda req, ref_dist: self._solve_row(path_ref, points, margin, req,
                                                                d_safe, x0, ref_dist))

    def refine_batch(self, path_ref, obstacles, mask, margin=None, d_safe: float = D_SAFE,
                     x0=None):
        """Batched torch entry (:func:`~gnn_rl_nav.core.refine.refine`): loops over the rows."""
        from gnn_rl_nav.core.refine.batch import refine_rows

        return refine_rows(self, path_ref, obstacles, mask, margin, d_safe, x0)

    def _start_row(self, n: int) -> None:
        raise NotImplementedError

    def _solve_row(self, ref: np.ndarray, pts: np.ndarray, margin: np.ndarray, req: np.ndarray,
                   d_safe: float, x0: np.ndarray | None,
                   ref_dist: np.ndarray | None = None) -> np.ndarray | None:
        raise NotImplementedError
