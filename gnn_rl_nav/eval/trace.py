"""One episode's map and trajectories (:class:`EpisodeTrace`) and its npz file, for the figures."""

from __future__ import annotations

from dataclasses import dataclass
import json
from pathlib import Path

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


def save_trace(
    trace: EpisodeTrace, path: Path, every: int = 1, dtype: type = np.float32
) -> None:
    """
    Write a trace as a compressed npz (parent folders created).

    :param every: keep one position sample in ``every`` (and always the last one).
    :param dtype: the stored positions' dtype (the map and the rest keep theirs).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    pos = trace.positions
    if every > 1:
        pos = pos[np.unique(np.r_[np.arange(0, len(pos), every), len(pos) - 1])]
    np.savez_compressed(
        path, map_size=trace.map_size, circles=trace.circles, boxes=trace.boxes,
        start=trace.start, goal=trace.goal, positions=pos.astype(dtype),
        status=trace.status, meta=np.array(json.dumps({
            'scenario': trace.scenario, 'method': trace.method, 'robots': trace.robots,
            'episode': trace.episode, 'goal_tolerance': trace.goal_tolerance,
            'robot_radius': trace.robot_radius})))


def load_trace(path: Path, dtype: type | None = None) -> EpisodeTrace:
    """Read a trace written by :func:`save_trace`; positions as ``dtype`` (None: as stored)."""
    with np.load(path) as data:
        meta = json.loads(str(data['meta']))
        positions = data['positions']
        return EpisodeTrace(map_size=data['map_size'], circles=data['circles'],
                            boxes=data['boxes'], start=data['start'], goal=data['goal'],
                            positions=positions if dtype is None else positions.astype(dtype),
                            status=data['status'], **meta)
