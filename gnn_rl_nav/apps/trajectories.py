"""
A fleet run's trajectories in the look of the paper's figures (``eval/plot.py``).

:func:`plot` draws them from a run's ``/fake_world/status`` history, :func:`plot_bag` from a bag
that ``gnn-rl-nav record`` or the demo recorded.
"""

from __future__ import annotations

import json
from pathlib import Path

from gnn_rl_nav.apps.fleet import RUN_KEY
from gnn_rl_nav.core.robot import BURGER, GOAL_TOLERANCE, RobotState
from gnn_rl_nav.core.status import WorldStatus


def world_history_from_bag(bag: Path) -> list[WorldStatus]:
    """Return every ``/fake_world/status`` of a bag, decoded, in order."""
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String

    from gnn_rl_nav.ros.bag import BagReader

    reader = BagReader(bag)
    if '/fake_world/status' not in reader.topics:
        return []
    return [WorldStatus.from_json(deserialize_message(m.data, String).data)
            for m in reader.messages(['/fake_world/status'])]


def plot(world: dict, method: str, history: list[WorldStatus], path: Path, title: str) -> Path:
    """
    Draw a run's trajectories (the look of the paper's figures, ``eval/plot.py``).

    :param world: :meth:`gnn_rl_nav.sim.world_file.WorldSpec.to_dict`.
    :param history: the run's ``/fake_world/status`` messages, in order.
    """
    import numpy as np

    from gnn_rl_nav.eval.plot import plot_episode_file
    from gnn_rl_nav.eval.trace import EpisodeTrace

    n = len(world['robots'])
    start = np.array([r['start'] for r in world['robots']], dtype=float).reshape(n, 3)
    positions = [start[:, :2]]
    for status in history:
        if status.goals_sent_t is not None and len(status.robots) == n:
            positions.append(np.array([r.pose[:2] for r in status.robots], dtype=float))
    final = history[-1].robots if history else []
    # A robot still 'active' when the run ended timed out.
    final_state = {'reached': RobotState.REACHED, 'collided': RobotState.COLLIDED}
    codes = np.array([int(final_state.get(r.state, RobotState.TIMEOUT)) for r in final]
                     or [int(RobotState.TIMEOUT)] * n)
    trace = EpisodeTrace(
        scenario=world['name'], method=method, robots=n, episode=0,
        map_size=np.array(world['map_size'], dtype=float),
        circles=np.array(world['circles'], dtype=float).reshape(-1, 3),
        boxes=np.array(world['boxes'], dtype=float).reshape(-1, 4), start=start,
        goal=np.array([r['goal'] for r in world['robots']], dtype=float).reshape(n, 2),
        positions=np.stack(positions), status=codes, goal_tolerance=GOAL_TOLERANCE,
        robot_radius=BURGER.radius)
    return plot_episode_file(trace, path, title=title)


def plot_bag(bag: Path, path: Path) -> Path:
    """Draw the trajectories of a bag recorded by ``gnn-rl-nav record`` (or the demo)."""
    from gnn_rl_nav.ros.bag import BagReader

    run = json.loads(BagReader(bag).custom_data[RUN_KEY])
    history = world_history_from_bag(bag)
    reached, collided = (history[-1].reached, history[-1].collided) if history else (0, 0)
    n = len(run['world']['robots'])
    return plot(run['world'], run['method'], history, path,
                f'{Path(bag).name}: {reached}/{n} reached, {collided} collided')
