"""
The status messages that cross process boundaries, as rclpy-free dataclasses.

* :class:`NavigatorStatus`: what a navigator publishes on ``navigator/status`` every tick;
* :class:`WorldStatus` (with one :class:`WorldRobot` per robot): what the fake world publishes
  on ``/fake_world/status``.

Both travel as JSON in a ``std_msgs/String``: the producer builds the dataclass and sends
:meth:`to_json`; every reader (the fleet runner, the demo, the benchmarks, the tests) parses
with :meth:`from_json`, which checks the fields it knows (a missing one, or one of the wrong type,
is a ``ValueError`` naming it). Fields a newer producer adds and this module does not know yet
ride along in ``extra`` and come out of :meth:`to_json` unchanged, so a reader never drops them.
Non-finite numbers are refused (JSON has no NaN): producers write ``None`` instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
import json
import math

_JSON = {'separators': (',', ':'), 'allow_nan': False}


def _check(cls_name: str, name: str, value, kinds: tuple, optional: bool) -> None:
    if value is None and optional:
        return
    if isinstance(value, bool) and bool not in kinds:
        raise ValueError(f'{cls_name}.{name}: expected {_kind_text(kinds)}, got {value!r}')
    if not isinstance(value, kinds):
        raise ValueError(f'{cls_name}.{name}: expected {_kind_text(kinds)}'
                         f'{" or null" if optional else ""}, got {value!r}')
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f'{cls_name}.{name}: non-finite number {value!r}')


def _kind_text(kinds: tuple) -> str:
    return ' or '.join(k.__name__ for k in kinds)


class _Message:
    """Shared JSON plumbing: known fields typed by ``_KINDS``, the rest in ``extra``."""

    # field name -> (accepted types, optional, emitted only when not None)
    _KINDS: dict[str, tuple[tuple, bool, bool]] = {}

    @classmethod
    def from_dict(cls, data: dict):
        """Build from a decoded message; ``ValueError`` names a missing or mistyped field."""
        if not isinstance(data, dict):
            raise ValueError(f'{cls.__name__}: expected a JSON object, got {type(data).__name__}')
        values = {}
        for name, (kinds, optional, omitted) in cls._KINDS.items():
            if name not in data:
                if optional and omitted:
                    values[name] = None
                    continue
                raise ValueError(f'{cls.__name__}: missing field {name!r}')
            _check(cls.__name__, name, data[name], kinds, optional)
            values[name] = data[name]
        values.update(cls._nested(values))
        extra = {k: v for k, v in data.items() if k not in cls._KINDS}
        return cls(**values, extra=extra)

    @classmethod
    def _nested(cls, values: dict) -> dict:
        return {}

    @classmethod
    def from_json(cls, text: str):
        """Parse one message; ``ValueError`` for bad JSON or a missing or mistyped field."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f'{cls.__name__}: not JSON ({exc})') from None
        return cls.from_dict(data)

    @classmethod
    def _plan(cls) -> tuple[tuple[str, bool], ...]:
        """(field, omitted when None) in declaration order, computed once per class."""
        plan = cls.__dict__.get('_PLAN')
        if plan is None:
            plan = tuple((f.name, cls._KINDS[f.name][2]) for f in fields(cls)
                         if f.name != 'extra')
            cls._PLAN = plan
        return plan

    def to_dict(self) -> dict:
        """Return the message as JSON-able data (the known fields, then ``extra``)."""
        out = {}
        for name, omitted in self._plan():
            value = getattr(self, name)
            if value is None and omitted:
                continue
            out[name] = value.to_dict() if isinstance(value, _Message) else (
                [v.to_dict() for v in value] if isinstance(value, list) and value
                and isinstance(value[0], _Message) else value)
        out.update(self.extra)
        return out

    def to_json(self) -> str:
        """Compact JSON; ``ValueError`` for a non-finite number."""
        try:
            return json.dumps(self.to_dict(), **_JSON)
        except ValueError as exc:
            raise ValueError(f'{type(self).__name__}: a non-finite number ({exc})') from None


_NUM = (int, float)


@dataclass
class NavigatorStatus(_Message):
    """
    One tick of a navigator (``navigator/status``).

    ``state`` is ``navigating`` / ``reached`` / ``stopped`` / ``idle`` / ... and ``reason`` says
    why in words. The decision fields (``cmd`` ... ``goal_distance``) exist only for a tick that
    ran the pipeline (``None``, and absent from the JSON, otherwise). Times are ROS times [s]
    (``stamp``: the header stamp of the command sent; ``scan_stamp``: the newest scan used).
    """

    robot: str
    state: str
    reason: str
    policy: str
    goal: list | None  # [x, y] world [m]
    pose: list | None  # [x, y, yaw] world [m, m, rad]
    fleet: list  # names of the neighbours heard
    stamp: float | None  # [s]
    scan_stamp: float | None  # [s]
    tick_ms: float | None  # [ms] this tick's compute time
    tick_ms_max: float | None  # [ms]
    ticks: int
    overruns: int
    bad_messages: dict  # topic -> messages refused
    cmd: list | None = None  # [v [m/s], w [rad/s]] sent
    k_rep: float | None = None  # [m^3] APF coefficient used
    core_ms: float | None = None  # [ms] the core's decision time
    neighbours_used: int | None = None
    goal_distance: float | None = None  # [m]
    extra: dict = field(default_factory=dict)  # fields this module does not know

    _KINDS = {
        'robot': ((str,), False, False), 'state': ((str,), False, False),
        'reason': ((str,), False, False), 'policy': ((str,), False, False),
        'goal': ((list,), True, False), 'pose': ((list,), True, False),
        'fleet': ((list,), False, False), 'stamp': (_NUM, True, False),
        'scan_stamp': (_NUM, True, False), 'tick_ms': (_NUM, True, False),
        'tick_ms_max': (_NUM, True, False), 'ticks': ((int,), False, False),
        'overruns': ((int,), False, False), 'bad_messages': ((dict,), False, False),
        'cmd': ((list,), True, True), 'k_rep': (_NUM, True, True),
        'core_ms': (_NUM, True, True), 'neighbours_used': ((int,), True, True),
        'goal_distance': (_NUM, True, True)}


# The fields only a tick that ran the pipeline has (absent from the JSON otherwise).
DECISION_FIELDS = tuple(name for name, (_, _, omitted) in NavigatorStatus._KINDS.items()
                        if omitted)


@dataclass
class WorldRobot(_Message):
    """One robot in a :class:`WorldStatus` (world frame; times [s] since the world started)."""

    name: str
    pose: list  # [x, y, yaw] [m, m, rad]
    goal: list | None  # [x, y] [m]
    goal_distance: float | None  # [m]
    state: str  # active | reached | collided
    path_length: float | None  # [m]
    reached_t: float | None  # [s]
    collided_t: float | None  # [s]
    collision: str | None  # wall | obstacle | the other robot's name
    min_clearance: float | None  # [m] centre to the nearest static surface
    cmd: list  # [v, w] the command it is driving [m/s, rad/s]
    extra: dict = field(default_factory=dict)

    _KINDS = {
        'name': ((str,), False, False), 'pose': ((list,), False, False),
        'goal': ((list,), True, False), 'goal_distance': (_NUM, True, False),
        'state': ((str,), False, False), 'path_length': (_NUM, True, False),
        'reached_t': (_NUM, True, False), 'collided_t': (_NUM, True, False),
        'collision': ((str,), True, False), 'min_clearance': (_NUM, True, False),
        'cmd': ((list,), False, False)}

    STATES = ('active', 'reached', 'collided')

    def __post_init__(self) -> None:
        if self.state not in self.STATES:
            raise ValueError(f'WorldRobot.state must be one of {self.STATES}, got {self.state!r}')


@dataclass
class WorldStatus(_Message):
    """The fake world (``/fake_world/status``): every robot, the counts, the events since last."""

    world: str
    t: float | None  # [s] since the world started
    goals_sent_t: float | None  # [s] None until the goals are out
    robots: list  # [WorldRobot, ...]
    reached: int
    collided: int
    min_separation: float | None  # [m] smallest centre distance between two robots so far
    done: bool  # every robot with a goal has arrived or collided
    events: list  # [str, ...] what happened since the last status
    extra: dict = field(default_factory=dict)

    _KINDS = {
        'world': ((str,), False, False), 't': (_NUM, True, False),
        'goals_sent_t': (_NUM, True, False), 'robots': ((list,), False, False),
        'reached': ((int,), False, False), 'collided': ((int,), False, False),
        'min_separation': (_NUM, True, False), 'done': ((bool,), False, False),
        'events': ((list,), False, False)}

    @classmethod
    def _nested(cls, values: dict) -> dict:
        return {'robots': [r if isinstance(r, WorldRobot) else WorldRobot.from_dict(r)
                           for r in values['robots']]}

    def robot(self, name: str) -> WorldRobot:
        """Return the robot called ``name``; KeyError if there is none."""
        for r in self.robots:
            if r.name == name:
                return r
        raise KeyError(name)
