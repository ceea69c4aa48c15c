"""
Is an arena episode solvable within its step limit: shortest paths around the true obstacles.

For the scenarios where a navigator may fairly be asked whether the map allows it at all
(``doorway``, ``corridor``, ``trap``), :func:`shortest_path_lengths` finds, for every robot of
an episode, the length of the shortest path from its start to its goal that keeps a disc of
``clearance`` clear of every static surface (walls, circles, boxes): the wavefront of
:func:`gnn_rl_nav.sim.wavefront.goal_fields` (a grid path, at most ~8 % longer than the true
shortest path, never shorter). Other robots are not obstacles here: this is the bound of
a lone robot; robots coming the other way add waiting to it.

:func:`solvability` turns it into what ``docs/arena.md`` states per scenario: the shortest path
over the straight line, and the time the longest one takes at full speed against the step
limit.
"""

from __future__ import annotations

import math

import numpy as np

from gnn_rl_nav.sim.wavefront import goal_fields
from gnn_rl_nav.sim.world import Scenario

#: Scenarios whose static obstacles could make an episode impossible (the others are open or
#: sparse maps; their generators keep starts and goals clear).
SOLVABILITY_SCENARIOS = ('doorway', 'corridor', 'trap')


def shortest_path_lengths(sc: Scenario, b: int, clearance: float, cell: float = 0.1
                          ) -> np.ndarray:
    """
    Shortest grid path [m] from every robot's start to its goal in world ``b``.

    :param clearance: the path's cells keep this much from every static surface [m].
    :param cell: grid resolution [m].
    :return: (N,) lengths [m]; ``inf`` where the goal cannot be reached.
    """
    fields = goal_fields(sc, b, clearance, cell)
    start_y, start_x = fields.index(sc.start[b, :, :2].double().numpy())
    return fields.dist[np.arange(len(start_y)), start_y, start_x]


def solvability(sc: Scenario, clearance: float, max_speed: float, dt: float = 0.1,
                cell: float = 0.1) -> dict:
    """
    Measure the shortest paths of every episode and robot against the straight line and limit.

    :param clearance: kept from the static surfaces [m] (a robot's radius plus a margin).
    :param max_speed: full speed [m/s], for the time of the longest path.
    :param dt: seconds per step of ``max_steps``.
    :return: ``ratio_p50`` / ``ratio_max`` (shortest over straight), ``longest_m``,
        ``longest_s`` (at ``max_speed``), ``limit_s`` (the smallest step limit),
        ``unreachable`` (robots whose goal no path reaches) and ``robots``.
    """
    ratios, lengths, unreachable = [], [], 0
    for b in range(sc.batch):
        length = shortest_path_lengths(sc, b, clearance, cell)
        straight = np.linalg.norm((sc.goal[b] - sc.start[b, :, :2]).double().numpy(), axis=-1)
        unreachable += int(np.isinf(length).sum())
        ok = np.isfinite(length)
        ratios.extend((length[ok] / np.maximum(straight[ok], 1e-9)).tolist())
        lengths.extend(length[ok].tolist())
    longest = max(lengths, default=math.nan)
    return {'ratio_p50': float(np.median(ratios)) if ratios else math.nan,
            'ratio_max': max(ratios, default=math.nan), 'longest_m': longest,
            'longest_s': longest / max_speed, 'limit_s': float(sc.max_steps.min()) * dt,
            'unreachable': unreachable, 'robots': sc.batch * sc.robots}
