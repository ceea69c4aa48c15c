"""
Deployment realism for the batched simulator: named profiles plus per-knob overrides.

A :class:`RealismSettings` says how far the simulated fleet departs from the synchronous world
of the paper (every robot scans, decides and moves in lock-step at 10 Hz, sees every neighbour's
true state at once). Profiles live in ``config/realism/<name>.yaml`` (every knob written there,
with its source); :func:`load_realism` reads one, applies overrides and validates (unknown and
missing keys are refused). The knobs:

* ``physics_hz``: simulator steps per second; control, scan and delay periods are whole
  multiples of the physics step;
* ``control_hz`` / ``async_ticks``: each robot decides every ``1 / control_hz`` seconds, at its
  own random phase of that period when ``async_ticks`` (in lock-step otherwise); between its
  ticks a robot holds its last command;
* ``scan_hz`` / ``async_scans``: a new LiDAR scan arrives every ``1 / scan_hz`` seconds (own
  random phase when ``async_scans``); only then does the robot's frame stack advance;
* ``neighbour_delay_s`` / ``neighbour_loss``: every robot publishes its state (what it believes
  its pose is, and its velocity) at each of its control ticks; a receiver gets each message
  ``neighbour_delay_s`` later, or never with probability ``neighbour_loss`` (drawn per message
  and receiver); it keeps the newest state it got from each sender and forgets states older than
  ``neighbour_timeout_s`` (the navigator's ``fleet_timeout_s``);
* ``odom_trans_noise`` / ``odom_rot_noise`` / ``odom_rot_per_m_noise``: odometry as a random
  walk on the true motion increments (the odometry motion model of Thrun et al., Probabilistic
  Robotics, Sec. 5.4): each physics step the believed distance gets noise of standard
  deviation ``odom_trans_noise * sqrt(ds)`` and the believed turn
  ``sqrt(odom_rot_noise^2 |dtheta| + odom_rot_per_m_noise^2 ds)``; the robot uses (and shares)
  its belief, the scan is cast from the truth, collisions are judged on the truth and arrival on
  the belief (where a real robot's navigator stops and reports arrival);
* ``lidar_noise_std`` / ``lidar_dropout``: Gaussian range noise and beam dropout
  (:class:`~gnn_rl_nav.sim.world.LidarSpec`);
* ``command_latency_s``: a command reaches the wheels this long after the decision.

``ideal`` (every knob at its synchronous value) is the world of the paper and of the
simulator before realism existed: :class:`~gnn_rl_nav.sim.fleet.FleetEnv` then runs exactly the
old code path, bit for bit.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
import functools
import math
import typing
from typing import Any

import yaml

from gnn_rl_nav.resources import config_path

PROFILES = ('ideal', 'tb3', 'train')
_EPS = 1e-6


def _whole(ratio: float) -> int | None:
    """``ratio`` as an int when it is one (within 1e-6), else None."""
    r = round(ratio)
    return r if r >= 1 and abs(ratio - r) < _EPS * max(1.0, ratio) else None


@dataclass(frozen=True)
class RealismSettings:
    """The realism knobs (see the module docstring); defaults are the ``ideal`` profile."""

    physics_hz: float = 10.0  # [Hz] simulator steps per second
    control_hz: float = 10.0  # [Hz] decisions per robot and second
    async_ticks: bool = False  # each robot decides at its own phase of the control period
    scan_hz: float = 10.0  # [Hz] LiDAR scans per robot and second
    async_scans: bool = False  # each robot's scans at its own phase
    neighbour_delay_s: float = 0.0  # [s] from a neighbour's publication to its delivery
    neighbour_loss: float = 0.0  # probability that one message is lost for one receiver
    neighbour_timeout_s: float = 1.0  # [s] older neighbour states are forgotten
    odom_trans_noise: float = 0.0  # [m / sqrt(m)] odometry distance random walk
    odom_rot_noise: float = 0.0  # [rad / sqrt(rad)] odometry heading random walk per turn
    odom_rot_per_m_noise: float = 0.0  # [rad / sqrt(m)] heading random walk per metre
    lidar_noise_std: float = 0.0  # [m] Gaussian range noise on returns
    lidar_dropout: float = 0.0  # probability that a beam reads no return
    command_latency_s: float = 0.0  # [s] from a decision to the wheels

    def __post_init__(self) -> None:
        for name in ('physics_hz', 'control_hz', 'scan_hz', 'neighbour_timeout_s'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'realism.{name} must be a finite number > 0, got {value!r}')
        for name in ('neighbour_delay_s', 'odom_trans_noise', 'odom_rot_noise',
                     'odom_rot_per_m_noise', 'lidar_noise_std', 'command_latency_s'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f'realism.{name} must be a finite number >= 0, got {value!r}')
        for name in ('neighbour_loss', 'lidar_dropout'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 <= value < 1.0):
                raise ValueError(f'realism.{name} must be in [0, 1), got {value!r}')
        for name in ('control_hz', 'scan_hz'):
            if _whole(self.physics_hz / getattr(self, name)) is None:
                raise ValueError(
                    f'realism.physics_hz ({self.physics_hz}) must be a whole multiple of '
                    f'{name} ({getattr(self, name)})')
        for name in ('neighbour_delay_s', 'command_latency_s'):
            steps = getattr(self, name) * self.physics_hz
            if abs(steps - round(steps)) > 1e-6:
                raise ValueError(
                    f'realism.{name} ({getattr(self, name)} s) must be a whole number of physics '
                    f'steps (1 / physics_hz = {1 / self.physics_hz} s)')

    # ------------------------------------------------------------------ derived
    @property
    def physics_dt(self) -> float:
        """[s] one physics step."""
        return 1.0 / self.physics_hz

    @property
    def control_period(self) -> int:
        """Physics steps per control period."""
        return _whole(self.physics_hz / self.control_hz)

    @property
    def scan_period(self) -> int:
        """Physics steps between two scans of one robot."""
        return _whole(self.physics_hz / self.scan_hz)

    @property
    def delay_steps(self) -> int:
        """Physics steps from a neighbour's publication to its delivery."""
        return round(self.neighbour_delay_s * self.physics_hz)

    @property
    def latency_steps(self) -> int:
        """Physics steps from a decision to the wheels."""
        return round(self.command_latency_s * self.physics_hz)

    @property
    def odometry_noise(self) -> bool:
        """True when the belief may drift from the truth."""
        return (self.odom_trans_noise > 0 or self.odom_rot_noise > 0
                or self.odom_rot_per_m_noise > 0)

    def is_ideal(self) -> bool:
        """Tell whether these are the synchronous world's settings (the old code path runs)."""
        return (self.physics_hz == self.control_hz == self.scan_hz == 10.0
                and not self.async_ticks and not self.async_scans
                and self.neighbour_delay_s == 0 and self.neighbour_loss == 0
                and not self.odometry_noise and self.lidar_noise_std == 0
                and self.lidar_dropout == 0 and self.command_latency_s == 0)

    def as_dict(self) -> dict[str, Any]:
        """Return the knobs as a plain dict (for the eval JSON)."""
        return asdict(self)


KNOBS = tuple(f.name for f in fields(RealismSettings))


def _convert(name: str, value: Any, tp: Any) -> Any:
    if tp is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ('true', 'false', '1', '0', 'yes', 'no'):
            return value.lower() in ('true', '1', 'yes')
        raise ValueError(f'realism.{name} must be true or false, got {value!r}')
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise ValueError(f'realism.{name} must be a number, got {value!r}') from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'realism.{name} must be a number, got {value!r}')
    return float(value)


def realism_from_mapping(mapping: Any, where: str = 'realism', partial: bool = False
                         ) -> dict[str, Any]:
    """
    Check a mapping of knobs (unknown keys refused; all keys required unless ``partial``).

    :return: the knobs converted to their types.
    """
    if not isinstance(mapping, dict):
        raise ValueError(f'{where} must be a mapping, got {type(mapping).__name__}')
    unknown = sorted(set(mapping) - set(KNOBS))
    if unknown:
        raise ValueError(f'{where}: unknown knob(s) {unknown}; valid knobs: {list(KNOBS)}')
    if not partial:
        missing = [k for k in KNOBS if k not in mapping]
        if missing:
            raise ValueError(f'{where}: missing knob(s) {missing}')
    hints = typing.get_type_hints(RealismSettings)
    return {k: _convert(k, v, hints[k]) for k, v in mapping.items()}


@functools.lru_cache(maxsize=None)
def _read_profile(name: str) -> dict:
    if name not in PROFILES:
        raise ValueError(f'unknown realism profile {name!r}; choose one of: {", ".join(PROFILES)}')
    path = config_path(f'realism/{name}.yaml')
    with open(path, encoding='utf-8') as f:
        data = yaml.safe_load(f)
    return realism_from_mapping(data, f'realism/{name}.yaml')


def load_realism(profile: str | RealismSettings = 'ideal', **overrides: Any) -> RealismSettings:
    """
    Return a profile's settings with per-knob overrides.

    :param profile: a name of :data:`PROFILES` (``config/realism/<name>.yaml``) or settings.
    :param overrides: knob values replacing the profile's (unknown knobs refused).
    :raises ValueError: unknown profile or knob, invalid value.
    """
    base = profile.as_dict() if isinstance(profile, RealismSettings) else _read_profile(profile)
    return RealismSettings(**{**base, **realism_from_mapping(overrides, 'realism override',
                                                               partial=True)})


def parse_overrides(items: list[str] | tuple[str, ...]) -> dict[str, Any]:
    """``['scan_hz=5', ...]`` as a dict (the CLI's ``--realism-set``); values checked later."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition('=')
        key = key.strip().replace('-', '_')
        if not sep or not key:
            raise ValueError(f'a realism override must read KNOB=VALUE, got {item!r}')
        if key not in KNOBS:
            raise ValueError(f'unknown realism knob {key!r}; valid knobs: {list(KNOBS)}')
        out[key] = value.strip()
    return out


def parse_profile(spec: str) -> RealismSettings:
    """
    Read ``PROFILE`` or ``PROFILE:KNOB=VALUE,KNOB=VALUE`` (a training group's realism).

    :raises ValueError: unknown profile or knob, invalid value.
    """
    name, _, rest = spec.partition(':')
    items = [item for item in rest.split(',') if item.strip()]
    return load_realism(name.strip(), **parse_overrides(items))


def profile_label(settings: RealismSettings) -> str:
    """Return the profile's name when the settings equal a profile, else ``custom``."""
    for name in PROFILES:
        if load_realism(name) == settings:
            return name
    return 'custom'
