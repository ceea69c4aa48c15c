"""One episode's map and trajectories (:class:`EpisodeTrace`), for the figures and the reports."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class EpisodeTrace:
    """One episode's map and trajectories, for the figures (see :mod:`gnn_rl_nav.eval.plot`)."""

    scenario: str
    method: str
    robots: int
    episode: int  # index within the evaluation
    map_size: np.ndarray  # (2,) width, height [m]
    circles: np.ndarray  # (C, 3) x, y, r [m] (real obstacles only)
    boxes: np.ndarray  # (K, 4) xmin, ymin, xmax, ymax [m]
    start: np.ndarray  # (N, 3) x, y [m], yaw [rad]
    goal: np.ndarray  # (N, 2) [m]
    positions: np.ndarray  # (T+1, N, 2) [m], the start first
    status: np.ndarray  # (N,) final status codes
    goal_tolerance: float  # [m]
    robot_radius: float  # [m]
