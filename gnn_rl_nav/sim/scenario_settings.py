"""
The scenarios' settings: one frozen dataclass per generator, read from ``config/scenarios/``.

``load_settings(name, **overrides)`` reads ``config/scenarios/<name>.yaml``, merges the
overrides (nested mappings merge), refuses unknown and missing keys and values of the wrong
type (naming the field), and validates on construction (naming the field and its unit). The
samplers that turn settings into worlds are in :mod:`gnn_rl_nav.sim.scenario_generators`;
:mod:`gnn_rl_nav.sim.scenarios` is the entry point.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, is_dataclass
import functools
import math
import types
import typing
from typing import Any

import yaml

from gnn_rl_nav.resources import config_path

SCENARIOS = (
    'circle',
    'random',
    'sparse',
    'dense',
    'train_open',
    'train_obstacles',
    'train_corridor',
    'train_swap',
    'single',
    'swap',
    'doorway',
    'corridor',
    'trap',
)
HEADINGS = ('random', 'goal')


# ---------------------------------------------------------------------------- settings
def _require(cond: bool, what: str) -> None:
    if not cond:
        raise ValueError(what)


def _check_range(where: str, lo: float, hi: float, minimum: float = 0.0) -> None:
    _require(minimum <= lo <= hi, f'{where} must be a range [lo, hi] with {minimum} <= lo <= hi')


def _check_map(where: str, size: tuple[float, float]) -> None:
    _require(size[0] > 0 and size[1] > 0, f'{where}.map_size must be > 0 [m], got {size}')


def _check_common(s: Any) -> None:
    where = type(s).__name__
    _check_map(where, s.map_size)
    _require(s.robots >= 1, f'{where}.robots must be >= 1, got {s.robots}')
    _require(s.max_steps >= 1, f'{where}.max_steps must be >= 1, got {s.max_steps}')


@dataclass(frozen=True)
class ObstacleSettings:
    """Random obstacles: circles and axis-aligned boxes, placed one slot at a time."""

    count: tuple[int, int]  # inclusive range of obstacles per world (uniform)
    circle_fraction: float  # probability that an obstacle is a circle (else a box)
    size: tuple[float, float]  # [m] range of a circle's diameter and of each box side
    clearance: float  # [m] from every start and goal point to an obstacle's surface
    gap: float  # [m] between the bounding circles of two obstacles
    wall_clearance: float  # [m] between an obstacle and the walls

    def __post_init__(self) -> None:
        _check_range('obstacles.count', *self.count)
        _require(0.0 <= self.circle_fraction <= 1.0, 'obstacles.circle_fraction must be in [0, 1]')
        _check_range('obstacles.size', *self.size)
        _require(self.size[0] > 0, 'obstacles.size must be > 0 [m]')
        for name in ('clearance', 'gap', 'wall_clearance'):
            _require(getattr(self, name) >= 0, f'obstacles.{name} must be >= 0 [m]')


@dataclass(frozen=True)
class CircleSettings:
    """Robots evenly on a circle around the map centre, goals antipodal, facing the goal."""

    map_size: tuple[float, float]  # [m] width, height
    robots: int  # default robot count
    radius: float  # [m] of the start circle (the smallest; see grow_radius)
    min_spacing: float  # [m] smallest allowed distance between neighbouring starts
    random_rotation: bool  # rotate each world's formation by a random angle
    radius_jitter: float  # [m] each world's radius is radius + U(-j, j)
    spacing_jitter: float  # [-] each robot's angle moves by U(-j/2, j/2) of the even spacing
    grow_radius: bool  # enlarge the radius when the robots would be closer than min_spacing
    max_steps: int  # episode length limit

    def __post_init__(self) -> None:
        _check_common(self)
        _require(
            0 < self.radius < min(self.map_size) / 2,
            f'circle radius must be in (0, {min(self.map_size) / 2}) [m], got {self.radius}',
        )
        _require(self.min_spacing >= 0, 'min_spacing must be >= 0 [m]')
        _require(0 <= self.radius_jitter < self.radius, 'radius_jitter must be in [0, radius)')
        _require(0 <= self.spacing_jitter < 1, 'spacing_jitter must be in [0, 1)')


@dataclass(frozen=True)
class RandomSettings:
    """Random starts and goals (and optional random obstacles) on a rectangular map."""

    map_size: tuple[float, float]  # [m] width, height (the smallest map)
    map_size_max: tuple[float, float] | None  # [m] largest map; each world scales uniformly
    robots: int  # default robot count
    start_spacing: float  # [m] between any two starts
    goal_spacing: float  # [m] between any two goals
    wall_clearance: float  # [m] from starts and goals to the walls
    min_start_goal: float  # [m] between a robot's start and its goal
    heading: str  # 'random' or 'goal' (facing the goal)
    obstacles: ObstacleSettings
    max_steps: int

    def __post_init__(self) -> None:
        _check_common(self)
        if self.map_size_max is not None:
            _require(
                all(a <= b for a, b in zip(self.map_size, self.map_size_max, strict=True)),
                'map_size_max must be >= map_size',
            )
        for name in ('start_spacing', 'goal_spacing', 'wall_clearance', 'min_start_goal'):
            _require(getattr(self, name) >= 0, f'{name} must be >= 0 [m]')
        _require(self.heading in HEADINGS, f'heading must be one of {HEADINGS}')


@dataclass(frozen=True)
class CrossingSettings:
    """Robots on an inset square's perimeter crossing to the reflected point, random obstacles."""

    map_size: tuple[float, float]  # [m]
    robots: int  # default robot count (4: the corners)
    inset: float  # [m] from the walls to the square of starts and goals
    min_spacing: float  # [m] smallest allowed distance between two starts
    jitter: float  # [m] uniform offset of each start and each goal (each axis), per world
    obstacles: ObstacleSettings
    max_steps: int

    def __post_init__(self) -> None:
        _check_common(self)
        _require(
            0 < self.inset < min(self.map_size) / 2,
            f'inset must be in (0, {min(self.map_size) / 2}) [m], got {self.inset}',
        )
        _require(self.min_spacing >= 0, 'min_spacing must be >= 0 [m]')
        _require(0 <= self.jitter < min(self.inset, 1.0),
                 'jitter must be in [0, min(inset, 1)) [m]')


@dataclass(frozen=True)
class CorridorSettings:
    """A dividing box wall with gaps (optionally a cross wall: four rooms); robots cross it."""

    map_size: tuple[float, float]  # [m] (the smallest map)
    map_size_max: tuple[float, float] | None  # [m] largest map; each world scales uniformly
    robots: int
    wall_thickness: float  # [m]
    wall_shift: float  # [m] largest offset of a wall from the map's centre line
    gaps: tuple[int, int]  # range of gaps in the dividing wall without a cross wall
    gap_width: tuple[float, float]  # [m]
    gap_margin: float  # [m] from a gap to a wall end or junction
    cross_wall_probability: float  # probability of a cross wall (four rooms, one gap per wall)
    start_spacing: float  # [m]
    goal_spacing: float  # [m]
    wall_clearance: float  # [m] from starts and goals to any wall
    heading: str  # 'random' or 'goal'
    max_steps: int

    def __post_init__(self) -> None:
        _check_common(self)
        _require(self.wall_thickness > 0, 'wall_thickness must be > 0 [m]')
        _require(self.wall_shift >= 0, 'wall_shift must be >= 0 [m]')
        _check_range('gaps', *self.gaps, minimum=1)
        _check_range('gap_width', *self.gap_width)
        _require(self.gap_margin >= 0, 'gap_margin must be >= 0 [m]')
        _require(0 <= self.cross_wall_probability <= 1, 'cross_wall_probability must be in [0, 1]')
        _require(self.heading in HEADINGS, f'heading must be one of {HEADINGS}')
        if self.map_size_max is not None:
            _require(
                all(a <= b for a, b in zip(self.map_size, self.map_size_max, strict=True)),
                'map_size_max must be >= map_size',
            )


@dataclass(frozen=True)
class SingleSettings:
    """One robot, one circle obstacle halfway between its start and goal."""

    map_size: tuple[float, float]  # [m]
    robots: int  # must be 1
    start: tuple[float, float, float]  # x [m], y [m], yaw [rad]
    goal: tuple[float, float]  # [m]
    obstacle_radius: float  # [m]
    obstacle_jitter: float  # [m] uniform offset of the obstacle across the start-goal line
    max_steps: int

    def __post_init__(self) -> None:
        _check_common(self)
        _require(self.robots == 1, f'single has exactly 1 robot, got robots={self.robots}')
        _require(self.obstacle_radius > 0, 'obstacle_radius must be > 0 [m]')
        _require(self.obstacle_jitter >= 0, 'obstacle_jitter must be >= 0 [m]')


@dataclass(frozen=True)
class SwapSettings:
    """Two groups in facing columns; every robot's goal is the facing robot's start."""

    map_size: tuple[float, float]  # [m]
    robots: int  # default robot count (the left group takes the odd one)
    distance: float  # [m] between the two columns
    spacing: float  # [m] between neighbours in a column
    jitter: float  # [m] uniform offset of each start and goal (each axis)
    random_rotation: bool  # rotate each world's formation about the map centre
    max_steps: int

    def __post_init__(self) -> None:
        _check_common(self)
        _require(self.distance > 0 and self.spacing > 0, 'distance and spacing must be > 0 [m]')
        _require(0 <= self.jitter < self.spacing / 4, 'jitter must be in [0, spacing / 4)')


@dataclass(frozen=True)
class TrapSettings:
    """A wall or a U (opening toward the starts) across the way from the starts to the goals."""

    map_size: tuple[float, float]  # [m]
    robots: int  # default robot count
    wall_length: tuple[float, float]  # [m] range of the wall's (or the U's) width, uniform
    u_probability: float  # probability that the obstacle is a U (else a straight wall)
    u_depth: float  # [m] length of the U's arms, toward the starts
    wall_thickness: float  # [m]
    centre_shift: float  # [m] largest offset of the obstacle from the map's centre line
    start_x: tuple[float, float]  # [m] range of the starts' x
    goal_x: tuple[float, float]  # [m] range of the goals' x
    spacing: float  # [m] between two starts and between two goals
    max_steps: int

    def __post_init__(self) -> None:
        _check_common(self)
        _check_range('wall_length', *self.wall_length)
        _require(self.wall_length[0] > 0, 'wall_length must be > 0 [m]')
        _require(0 <= self.u_probability <= 1, 'u_probability must be in [0, 1]')
        for name in ('u_depth', 'wall_thickness', 'spacing'):
            _require(getattr(self, name) > 0, f'{name} must be > 0 [m]')
        _require(self.centre_shift >= 0, 'centre_shift must be >= 0 [m]')
        _check_range('start_x', *self.start_x)
        _check_range('goal_x', *self.goal_x)
        x_wall = self.map_size[0] / 2
        _require(self.start_x[1] < x_wall - self.u_depth - self.wall_thickness
                 and self.goal_x[0] > x_wall + self.wall_thickness,
                 'starts must lie before the trap (and its arms) and goals behind it')


GENERATORS: dict[str, type] = {
    'circle': CircleSettings,
    'random': RandomSettings,
    'crossing': CrossingSettings,
    'corridor': CorridorSettings,
    'single': SingleSettings,
    'swap': SwapSettings,
    'trap': TrapSettings,
}


def _convert(value: Any, tp: Any, where: str) -> Any:
    """Check a YAML value against a field's type hint; lists become tuples."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _convert(value, inner, where)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)) or len(value) != len(args):
            raise ValueError(f'{where} must be a list of {len(args)} values, got {value!r}')
        return tuple(
            _convert(v, a, f'{where}[{i}]')
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if is_dataclass(tp):
        return _build(tp, value, where)
    if tp is bool:
        ok = isinstance(value, bool)
    elif tp is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif tp is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        ok = ok and math.isfinite(value)
        value = float(value) if ok else value
    elif tp is str:
        ok = isinstance(value, str)
    else:  # pragma: no cover - a settings field of an unsupported type
        raise TypeError(f'{where}: unsupported settings type {tp!r}')
    if not ok:
        raise ValueError(f'{where} must be {tp.__name__}, got {value!r}')
    return value


def _build(cls: type, mapping: Any, where: str) -> Any:
    """Build a settings dataclass from a mapping; unknown and missing keys are refused."""
    if not isinstance(mapping, dict):
        raise ValueError(f'{where} must be a mapping, got {type(mapping).__name__}')
    names = [f.name for f in fields(cls)]
    unknown = sorted(set(mapping) - set(names))
    if unknown:
        raise ValueError(f'{where}: unknown key(s) {unknown}; valid keys: {names}')
    missing = [n for n in names if n not in mapping]
    if missing:
        raise ValueError(f'{where}: missing key(s) {missing}')
    hints = typing.get_type_hints(cls)
    return cls(**{k: _convert(mapping[k], hints[k], f'{where}.{k}') for k in names})


def _merge(base: dict, overrides: dict) -> dict:
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def check_name(name: str) -> None:
    if name not in SCENARIOS:
        raise ValueError(f'unknown scenario {name!r}; choose one of: {", ".join(SCENARIOS)}')


@functools.lru_cache(maxsize=None)
def _read_yaml(name: str) -> dict:
    path = config_path(f'scenarios/{name}.yaml')
    with open(path, encoding='utf-8') as f:
        data = yaml.safe_load(f)
    if not isinstance(data, dict):
        raise ValueError(f'{path}: expected a mapping')
    return data


def load_settings(name: str, **overrides: Any) -> tuple[str, Any]:
    """
    Return the (generator, settings) of a scenario: its YAML merged with ``overrides``.

    :raises ValueError: unknown scenario, unknown or missing key, or an invalid value.
    """
    check_name(name)
    data = _merge(_read_yaml(name), overrides)
    generator = data.pop('generator', None)
    if generator not in GENERATORS:
        raise ValueError(
            f'scenarios/{name}.yaml: generator must be one of {sorted(GENERATORS)}, '
            f'got {generator!r}'
        )
    return generator, _build(GENERATORS[generator], data, name)

