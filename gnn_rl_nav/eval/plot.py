"""
Trajectory figures like Figs. 6-8 of the paper, from ``EpisodeTrace`` records.

Each panel shows the map (walls, circle and box obstacles in grey), every robot's start (a
filled square), its goal (a shaded circle in the robot's colour: the arrival tolerance, drawn
at least 2.5 % of the map wide), its path in the same colour, and an ``x`` where a robot
collided (a ``+`` where it timed out). matplotlib is imported only when a figure is drawn,
with the non-interactive Agg backend.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from gnn_rl_nav.sim.world import COLLIDED, TIMEOUT


def _pyplot():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def draw_episode(ax, trace, title: str | None = None) -> None:
    """
    Draw one episode on a matplotlib axis.

    :param ax: the axis.
    :param trace: an :class:`~gnn_rl_nav.eval.trace.EpisodeTrace`.
    :param title: panel title (default: method, scenario, robots and outcome).
    """
    from matplotlib.patches import Circle, Rectangle

    plt = _pyplot()
    w, h = (float(v) for v in trace.map_size)
    ax.add_patch(Rectangle((0, 0), w, h, fill=False, edgecolor='black', linewidth=1.5))
    for x, y, r in trace.circles:
        ax.add_patch(Circle((x, y), r, facecolor='0.55', edgecolor='0.3'))
    for x0, y0, x1, y1 in trace.boxes:
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor='0.55', edgecolor='0.3'))
    n = trace.start.shape[0]
    # The goal area drawn: the arrival tolerance, at least 2.5 % of the map so it shows.
    goal_radius = max(trace.goal_tolerance, 0.025 * max(w, h))  # [m]
    cmap = plt.get_cmap('tab10' if n <= 10 else 'tab20' if n <= 20 else 'hsv')
    for i in range(n):
        colour = cmap(i % cmap.N if n <= 20 else i / n)
        gx, gy = trace.goal[i]
        ax.add_patch(Circle((gx, gy), goal_radius, facecolor=colour, alpha=0.3,
                            edgecolor=colour))
        path = trace.positions[:, i]
        ax.plot(path[:, 0], path[:, 1], color=colour, linewidth=1.2)
        ax.plot(*trace.start[i, :2], 's', color=colour, markersize=4)
        if trace.status[i] == COLLIDED:
            ax.plot(*path[-1], 'x', color='red', markersize=9, markeredgewidth=2.5)
        elif trace.status[i] == TIMEOUT:
            ax.plot(*path[-1], '+', color='black', markersize=9, markeredgewidth=2)
    if title is None:
        ok = int((trace.status == 1).sum())
        title = f'{trace.method}, {trace.scenario}, N={n}: {ok}/{n} reached'
    ax.set_title(title, fontsize=9)
    ax.set_xlim(-0.2, w + 0.2)
    ax.set_ylim(-0.2, h + 0.2)
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]', fontsize=8)
    ax.set_ylabel('y [m]', fontsize=8)
    ax.tick_params(labelsize=7)


def plot_episodes(
    panels: Sequence[tuple[object, str | None]],
    path: str | Path,
    columns: int | None = None,
    suptitle: str | None = None,
) -> Path:
    """
    Draw several episodes side by side and save the figure.

    :param panels: (trace, title or None) pairs, one per panel.
    :param path: output PNG file (parent folders created).
    :param columns: panels per row (default: all in one row, at most 5).
    :param suptitle: figure title.
    :return: the path written.
    """
    if not panels:
        raise ValueError('plot_episodes needs at least one episode')
    plt = _pyplot()
    cols = columns or min(len(panels), 5)
    rows = (len(panels) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.6 * rows), squeeze=False)
    for ax, (trace, title) in zip(list(axes.flat)[: len(panels)], panels, strict=True):
        draw_episode(ax, trace, title)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis('off')
    if suptitle:
        fig.suptitle(suptitle, fontsize=11)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_episode_file(trace, path: str | Path, title: str | None = None) -> Path:
    """Draw one episode and save it as a PNG; returns the path written."""
    return plot_episodes([(trace, title)], path, columns=1)
