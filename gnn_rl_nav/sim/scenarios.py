"""
The paper's maps as batched scenarios, one YAML file each under ``config/scenarios/``.

``make_scenario(name, batch, robots, seed, **overrides)`` reads ``config/scenarios/<name>.yaml``
(every parameter is in the file; the loader refuses unknown and missing keys), applies the
overrides (same keys; nested mappings merge), validates, and samples ``batch`` worlds with the
scenario's own ``torch.Generator`` seeded with ``seed``: the result depends only on
(name, batch, robots, seed, overrides), never on the global RNG.

Generators (the YAML's ``generator`` key):

* ``circle``: robots evenly on a circle, each goal the antipode of its start (Table 2); by
  default each world rotates the formation at random and jitters its radius and the spacing, so
  no two episodes are the same; the radius grows with the robot count as the spacing needs;
* ``random``: random starts and goals with spacing, optional random obstacles (Table 3 and the
  ``train_open`` / ``train_obstacles`` training maps of Section 4.6);
* ``crossing``: robots on the perimeter of a square inset from the walls, each goal the
  start's reflection through the map centre (4 robots: corner to opposite corner, Fig. 8), with
  random obstacles (Tables 4 and 5);
* ``corridor``: box walls splitting the map into halves or four rooms joined by gaps, every
  robot crossing to the other half (``train_corridor``);
* ``single``: one robot, one obstacle halfway to the goal (node tests and bags);
* ``swap``: two groups in facing columns exchange sides head-on (the arena's ``swap``);
* ``trap``: a wall or a U-shaped cul-de-sac across the way from the starts to the goals (the
  arena's ``trap``: a local minimum for a potential field).

The arena's ``doorway`` and ``corridor`` use the ``corridor`` generator (one gap in the dividing
wall: a door in a thin wall, or a corridor through a thick one).

Sampling is vectorised over the batch; starts and goals are placed one robot at a time by
rejection (a bounded number of candidate draws per robot), obstacles one slot at a time. It runs
with one torch intra-op thread (set for the call, then restored): the tensors are small, and
extra threads only add overhead, badly so on a busy 2-core machine.

This module is the entry point and re-exports the public names of its two halves:
:mod:`gnn_rl_nav.sim.scenario_settings` (the settings dataclasses, the YAML loader and its
validation) and :mod:`gnn_rl_nav.sim.scenario_generators` (one sampler per generator).
"""

from __future__ import annotations

from typing import Any

import torch

from gnn_rl_nav.sim.scenario_generators import circle_radius, crossing_points, SAMPLERS
from gnn_rl_nav.sim.scenario_settings import (
    check_name,
    CircleSettings,
    CorridorSettings,
    CrossingSettings,
    GENERATORS,
    HEADINGS,
    load_settings,
    ObstacleSettings,
    RandomSettings,
    SCENARIOS,
    SingleSettings,
    SwapSettings,
    TrapSettings,
)
from gnn_rl_nav.sim.world import Scenario

__all__ = [
    'CircleSettings',
    'CorridorSettings',
    'CrossingSettings',
    'GENERATORS',
    'HEADINGS',
    'ObstacleSettings',
    'RandomSettings',
    'SCENARIOS',
    'SingleSettings',
    'SwapSettings',
    'TrapSettings',
    'circle_radius',
    'crossing_points',
    'load_settings',
    'make_scenario',
]


def make_scenario(
    name: str, batch: int, robots: int | None = None, seed: int = 0, **overrides: Any
) -> Scenario:
    """
    Sample ``batch`` worlds of scenario ``name`` (see the module docstring).

    :param name: one of :data:`SCENARIOS`.
    :param batch: number of worlds B (>= 1).
    :param robots: robots per world N; None takes the YAML's ``robots``.
    :param seed: seed of the scenario's own generator.
    :param overrides: YAML keys to replace (nested mappings such as ``obstacles`` merge).
    :raises ValueError: unknown name, bad batch or robot count, invalid override, or a map too
        small for the robots (starts and goals cannot be placed with the required spacing).
    """
    check_name(name)
    if not isinstance(batch, int) or isinstance(batch, bool) or batch < 1:
        raise ValueError(f'batch must be an int >= 1, got {batch!r}')
    if robots is not None:
        if not isinstance(robots, int) or isinstance(robots, bool) or robots < 1:
            raise ValueError(
                f'robots must be a positive int (or None for the default), got {robots!r}'
            )
        overrides = {**overrides, 'robots': robots}
    generator, settings = load_settings(name, **overrides)
    gen = torch.Generator().manual_seed(seed)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small tensors: intra-op threads only add overhead here
    try:
        return SAMPLERS[generator](name, settings, batch, settings.robots, gen)
    finally:
        torch.set_num_threads(threads)
