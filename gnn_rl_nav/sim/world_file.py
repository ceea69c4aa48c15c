"""
World files of the fake fleet (``config/worlds/*.yaml``): read, validate, build the scenario.

ROS-free: the fake world node, the fleet programs and the tests read worlds here.

A world is either a simulator scenario (``scenario``, ``robots``, ``seed``, ``overrides``) or an
explicit map (``map_size``, ``obstacles``, ``robots``), see :func:`world_from_dict`; the name
pattern of the robots' namespaces is ``namespace`` (default ``tb3_{i}``).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path

import yaml

FAR_AWAY = 1.0e6  # [m] the simulator's own goal: the fake world judges arrivals itself


@dataclass(frozen=True)
class WorldSpec:
    """
    A world for the fake fleet: the map [0, W] x [0, H] with walls, obstacles, robots.

    :ivar circles: (x, y, r) [m]. :ivar boxes: (xmin, ymin, xmax, ymax) [m].
    :ivar starts: (x, y, yaw) [m, m, rad] per robot. :ivar goals: (x, y) [m] per robot.
    """

    name: str
    map_size: tuple[float, float]
    names: tuple[str, ...]
    starts: tuple[tuple[float, float, float], ...]
    goals: tuple[tuple[float, float], ...]
    circles: tuple[tuple[float, float, float], ...] = ()
    boxes: tuple[tuple[float, float, float, float], ...] = ()
    source: str = ''

    @property
    def robots(self) -> int:
        return len(self.names)

    def to_dict(self) -> dict:
        """JSON-able form (for metrics and bag metadata)."""
        return {'name': self.name, 'map_size': list(self.map_size), 'robots': [
            {'name': n, 'start': list(s), 'goal': list(g)}
            for n, s, g in zip(self.names, self.starts, self.goals, strict=True)],
            'circles': [list(c) for c in self.circles], 'boxes': [list(b) for b in self.boxes]}

    def scenario(self):
        """One-world :class:`gnn_rl_nav.sim.world.Scenario`; the goals are placed far away."""
        import torch

        from gnn_rl_nav.sim.world import Scenario

        n, c, k = self.robots, len(self.circles), len(self.boxes)
        return Scenario(
            name=self.name, map_size=torch.tensor([self.map_size], dtype=torch.float32),
            start=torch.tensor([self.starts], dtype=torch.float32).reshape(1, n, 3),
            goal=torch.full((1, n, 2), FAR_AWAY),
            circles=torch.tensor(self.circles, dtype=torch.float32).reshape(1, c, 3),
            circle_mask=torch.ones(1, c, dtype=torch.bool),
            boxes=torch.tensor(self.boxes, dtype=torch.float32).reshape(1, k, 4),
            box_mask=torch.ones(1, k, dtype=torch.bool), max_steps=2 ** 62)


_SCENARIO_KEYS = {'scenario', 'robots', 'seed', 'overrides', 'namespace', 'name'}
_EXPLICIT_KEYS = {'map_size', 'obstacles', 'robots', 'namespace', 'name'}


def world_file(world: str) -> Path:
    """
    Resolve a world: an existing file, or the name of a file in ``config/worlds/``.

    :raises ValueError: when neither exists (listing the shipped worlds).
    """
    path = Path(world).expanduser()
    if path.is_file():
        return path
    from gnn_rl_nav.resources import config_path

    name = world[:-5] if world.endswith('.yaml') else world
    try:
        return config_path(f'worlds/{name}.yaml')
    except FileNotFoundError:
        try:
            shipped = sorted(p.stem for p in config_path('worlds').glob('*.yaml'))
        except FileNotFoundError:
            shipped = []
        raise ValueError(f'world {world!r}: no such file, and no config/worlds/{name}.yaml '
                         f"(shipped worlds: {', '.join(shipped) or 'none'})") from None


def _floats(value, n: int, where: str) -> tuple[float, ...]:
    if not (isinstance(value, (list, tuple)) and len(value) == n and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in value)):
        raise ValueError(f'{where} must be a list of {n} numbers, got {value!r}')
    return tuple(float(v) for v in value)


def world_from_dict(data: dict, where: str = 'world', robots: int | None = None,
                    seed: int | None = None) -> WorldSpec:
    """
    Build a world from a world file's mapping (see the comments of ``config/worlds/*.yaml``).

    Either ``scenario`` (a simulator scenario, ``robots``, ``seed``, ``overrides``) or
    ``map_size`` with ``obstacles`` (``circles``: [x, y, r], ``boxes``: [xmin, ymin, xmax,
    ymax]) and ``robots`` (a list of ``{start: [x, y, yaw], goal: [x, y]}``); ``namespace`` is
    the robots' name pattern (default ``tb3_{i}``).

    :param robots: replaces the robot count of a scenario world (or keeps the first robots of
        an explicit one).
    :param seed: replaces a scenario world's seed.
    :raises ValueError: naming the key that is wrong.
    """
    if not isinstance(data, dict):
        raise ValueError(f'{where}: a world file is a mapping, got {type(data).__name__}')
    keys = _SCENARIO_KEYS if 'scenario' in data else _EXPLICIT_KEYS
    unknown = sorted(set(data) - keys)
    if unknown:
        raise ValueError(f'{where}: unknown key(s) {unknown}; valid keys: {sorted(keys)}')
    pattern = str(data.get('namespace', 'tb3_{i}'))
    name = str(data.get('name', where))
    if 'scenario' in data:
        from gnn_rl_nav.sim.scenarios import make_scenario

        overrides = data.get('overrides') or {}
        if not isinstance(overrides, dict):
            raise ValueError(f'{where}: overrides must be a mapping of scenario keys')
        count = robots if robots is not None else data.get('robots')
        sc = make_scenario(str(data['scenario']), 1, robots=count,
                           seed=int(seed if seed is not None else data.get('seed', 0)),
                           **overrides)
        circles = tuple(tuple(round(v, 6) for v in c) for c, m in
                        zip(sc.circles[0].tolist(), sc.circle_mask[0].tolist(), strict=True) if m)
        boxes = tuple(tuple(round(v, 6) for v in b) for b, m in
                      zip(sc.boxes[0].tolist(), sc.box_mask[0].tolist(), strict=True) if m)
        starts = tuple((round(x, 6), round(y, 6), round(math.remainder(yaw, 2 * math.pi), 6))
                       for x, y, yaw in sc.start[0].tolist())
        goals = tuple((round(x, 6), round(y, 6)) for x, y in sc.goal[0].tolist())
        size = tuple(round(v, 6) for v in sc.map_size[0].tolist())
    else:
        if 'map_size' not in data or 'robots' not in data:
            raise ValueError(f'{where}: a world needs either scenario, or map_size and robots')
        size = _floats(data['map_size'], 2, f'{where}.map_size')
        if not (size[0] > 0 and size[1] > 0):
            raise ValueError(f'{where}.map_size must be > 0 [m], got {list(size)}')
        obstacles = data.get('obstacles') or {}
        bad = sorted(set(obstacles) - {'circles', 'boxes'})
        if bad:
            raise ValueError(f'{where}.obstacles: unknown key(s) {bad} (circles, boxes)')
        circles = tuple(_floats(c, 3, f'{where}.obstacles.circles[{i}]')
                        for i, c in enumerate(obstacles.get('circles') or []))
        boxes = tuple(_floats(b, 4, f'{where}.obstacles.boxes[{i}]')
                      for i, b in enumerate(obstacles.get('boxes') or []))
        entries = data['robots']
        if not isinstance(entries, list) or not entries:
            raise ValueError(f'{where}.robots must be a list of {{start, goal}} mappings')
        if robots is not None:
            if robots > len(entries):
                raise ValueError(f'{where} has {len(entries)} robots, {robots} asked for')
            entries = entries[:robots]
        starts, goals = [], []
        for i, r in enumerate(entries):
            if not isinstance(r, dict) or set(r) - {'start', 'goal'}:
                raise ValueError(f'{where}.robots[{i}] must be {{start: [x, y, yaw], goal: '
                                 f'[x, y]}}, got {r!r}')
            starts.append(_floats(r.get('start'), 3, f'{where}.robots[{i}].start'))
            goals.append(_floats(r.get('goal'), 2, f'{where}.robots[{i}].goal'))
        starts, goals = tuple(starts), tuple(goals)
    try:
        names = tuple(pattern.format(i=i) for i in range(len(starts)))
    except (KeyError, IndexError, ValueError) as exc:
        raise ValueError(f"{where}.namespace {pattern!r} must use '{{i}}' ({exc})") from None
    if len(set(names)) != len(names):
        raise ValueError(f'{where}.namespace {pattern!r} gives the robots the same name')
    return WorldSpec(name, size, names, starts, goals, circles, boxes, where)


def load_world(world: str, robots: int | None = None, seed: int | None = None) -> WorldSpec:
    """Read a world file (a path, or a name in ``config/worlds/``); see :func:`world_from_dict`."""
    path = world_file(world)
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f'{path}: unreadable world file ({exc})') from None
    if isinstance(data, dict):
        data.setdefault('name', path.stem)
    return world_from_dict(data, str(path), robots, seed)
