"""
Fleet-state hygiene: which claims on ``/fleet/states`` a robot lets push it.

Anyone on the DDS domain can publish there, so every claimed neighbour is checked before the
policy, the APF or the refinement sees it:

* :meth:`FleetFilter.offer` (cheap, called for every message as it arrives): a state under the
  robot's own name is its own echo, refused; one farther than ``name_clash_distance`` from where
  the robot is comes from another robot with the same name (or someone publishing as it):
  refused too, as ``name_clash`` (each of the two would ignore the other; the node warns that
  names must be unique); a stamp older than ``timeout_s`` or more than ``future_s`` ahead of
  the reader's clock is refused; one name is taken at most ``max_rate_hz`` times a second; a
  position that moved faster than ``max_speed`` since the name's last accepted state is
  refused, and the name dropped for ``timeout_s``; states farther than ``keep_radius`` from
  the robot are not kept; at most ``max_names`` names are kept, a nearer newcomer evicting the
  farthest, so a flood of far or rotating names cannot crowd out the real neighbours and a
  large fleet keeps its nearest, not its first.
* :meth:`FleetFilter.neighbours`: the fresh states within ``comm_radius``, nearest first.
* :func:`phantom_mask`: a claimed neighbour in the LiDAR's clear line of sight, within its
  range, with no return near where its disc should be, is a phantom; one behind a nearer
  return (occluded), too close or too far to be seen still counts.

Times: ``now`` arguments are the reader's clock [s] in the same time base as the stamps (ROS
time); the rate limit uses the same clock. Positions are world-frame [m]. numpy and the standard
library only.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import NamedTuple

import numpy as np


class Claim(NamedTuple):
    """One robot's state as claimed on the fleet topic (world frame)."""

    name: str
    stamp: float  # [s] header stamp
    pose: tuple[float, float, float]  # (x [m], y [m], yaw [rad])
    velocity: tuple[float, float]  # (vx, vy) [m/s]
    yaw_rate: float  # [rad/s]


@dataclass(frozen=True)
class FleetFilterSettings:
    """Limits of :class:`FleetFilter` (see the module docstring)."""

    timeout_s: float = 1.0  # [s] older stamps are refused, and kept states drop out after it
    future_s: float = 0.25  # [s] stamps further ahead of the reader's clock are refused
    max_rate_hz: float = 50.0  # [Hz] most states of one name taken per second
    max_names: int = 256  # most names kept at once
    max_speed: float = 0.6  # [m/s] a claim that moved faster than this is refused
    jump_slack: float = 0.1  # [m] allowed on top of max_speed * dt (noise, localisation)
    comm_radius: float = 3.5  # [m] neighbours farther away are not used
    keep_radius: float = 5.0  # [m] states farther away are not kept (>= comm_radius)
    # [m] a state under the robot's own name this far from it is another robot's (its own
    # echo is ~0.1 s old: a few cm; a relocalisation jump of more than this reads as one too)
    name_clash_distance: float = 1.0

    def __post_init__(self) -> None:
        for name in ('timeout_s', 'future_s', 'max_speed', 'jump_slack', 'comm_radius',
                     'keep_radius', 'name_clash_distance'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be a finite number >= 0, got {value}')
        if not (math.isfinite(self.max_rate_hz) and self.max_rate_hz > 0):
            raise ValueError(f'max_rate_hz must be > 0 [Hz], got {self.max_rate_hz}')
        if self.max_names < 1:
            raise ValueError(f'max_names must be >= 1, got {self.max_names}')
        if self.keep_radius < self.comm_radius:
            raise ValueError(f'keep_radius ({self.keep_radius}) must be >= comm_radius '
                             f'({self.comm_radius})')


REFUSALS = ('own_name', 'name_clash', 'stale', 'future', 'rate', 'jump', 'far', 'full')


class FleetFilter:
    """The fleet states a robot keeps (see the module docstring)."""

    def __init__(self, own_name: str, settings: FleetFilterSettings = FleetFilterSettings()):
        self.own_name = own_name
        self.settings = settings
        self._states: dict[str, tuple[float, Claim]] = {}  # name -> (accept time, claim)
        self._own: tuple[float, float] | None = None  # own world position [m]
        self._quarantine: dict[str, float] = {}  # name -> until when its claims are refused
        self._window: dict[str, list] = {}  # name -> [start of this second [s], claims taken]
        self.refused = dict.fromkeys(REFUSALS, 0)
        self.last_clash: tuple[float, float, float] | None = None  # (x, y, distance) [m]

    def __len__(self) -> int:
        return len(self._states)

    def set_own_position(self, xy) -> None:
        """Set the robot's own world position [m] for the distance bound (None: unknown)."""
        self._own = None if xy is None else (float(xy[0]), float(xy[1]))

    def _distance(self, claim: Claim) -> float:
        if self._own is None:
            return 0.0
        return math.hypot(claim.pose[0] - self._own[0], claim.pose[1] - self._own[1])

    def offer(self, claim: Claim, now: float) -> str:
        """
        Take or refuse one claim; return '' when taken, else the reason (one of REFUSALS).

        :param now: the reader's clock [s], same time base as ``claim.stamp``.
        """
        reason = self._check(claim, now)
        if reason:
            self.refused[reason] += 1
        return reason

    def _check(self, claim: Claim, now: float) -> str:
        s = self.settings
        if claim.name == self.own_name:
            dist = self._distance(claim)  # (0 while the robot's own position is unknown)
            if dist > s.name_clash_distance:
                self.last_clash = (claim.pose[0], claim.pose[1], dist)
                return 'name_clash'
            return 'own_name'
        age = now - claim.stamp
        if age > s.timeout_s:
            return 'stale'
        if age < -s.future_s:
            return 'future'
        if claim.name in self._quarantine:
            if now < self._quarantine[claim.name]:
                return 'jump'
            del self._quarantine[claim.name]
        old = self._states.get(claim.name)
        if old is not None:
            t_old, prev = old
            window = self._window.setdefault(claim.name, [now, 0])
            if now - window[0] >= 1.0:
                window[:] = [now, 0]
            if window[1] >= s.max_rate_hz:  # a burst of a few is fine, a stream is not
                return 'rate'
            if now - t_old <= s.timeout_s:  # a fresh previous state: the claim must follow it
                # stamps say how long it had; never more than the reader saw pass
                dt = min(max(claim.stamp - prev.stamp, 0.0), now - t_old + s.future_s)
                moved = math.hypot(claim.pose[0] - prev.pose[0], claim.pose[1] - prev.pose[1])
                if moved > s.max_speed * dt + s.jump_slack:
                    # neither position can be trusted: drop the name for a timeout
                    del self._states[claim.name]
                    if len(self._quarantine) >= s.max_names:
                        self._quarantine.clear()
                    self._quarantine[claim.name] = now + s.timeout_s
                    return 'jump'
        dist = self._distance(claim)
        if dist > s.keep_radius:
            self._states.pop(claim.name, None)
            return 'far'
        if old is None and len(self._states) >= s.max_names:
            self._expire(now)
            if len(self._states) >= s.max_names:
                far_name, far_dist = max(
                    ((n, self._distance(c)) for n, (_, c) in self._states.items()),
                    key=lambda item: item[1])
                if far_dist <= dist:
                    return 'full'
                del self._states[far_name]
        self._states[claim.name] = (now, claim)
        window = self._window.setdefault(claim.name, [now, 0])
        window[1] += 1
        return ''

    def _expire(self, now: float) -> None:
        timeout = self.settings.timeout_s
        for name in [n for n, (t, c) in self._states.items()
                     if now - t > timeout or now - c.stamp > timeout]:
            del self._states[name]
        if len(self._window) > 2 * len(self._states) + 64:
            self._window = {n: w for n, w in self._window.items() if n in self._states}

    def neighbours(self, xy, now: float) -> list[Claim]:
        """Fresh claims within ``comm_radius`` of ``xy`` (world [m]), nearest first."""
        self._expire(now)
        x, y = float(xy[0]), float(xy[1])
        near = []
        for _, claim in self._states.values():
            d = math.hypot(claim.pose[0] - x, claim.pose[1] - y)
            if d <= self.settings.comm_radius:
                near.append((d, claim))
        near.sort(key=lambda item: item[0])
        return [claim for _, claim in near]


def phantom_mask(rel: np.ndarray, beams: np.ndarray, radius: float, range_min: float,
                 range_max: float, tolerance: float = 0.3) -> np.ndarray:
    """
    Mark each claimed neighbour the robot's own scan contradicts (a phantom).

    :param rel: (M, 2) claimed neighbour centres in the robot frame [m].
    :param beams: (beams,) the newest scan, policy convention (beam k at ``2*pi*k/beams``,
        "no return" = ``range_max``) [m].
    :param radius: the neighbour's disc radius [m].
    :param tolerance: [m] how far the nearest return may be from where the disc's near side
        should be (pose delay, localisation error).
    :return: (M,) bool. A neighbour is a phantom when its whole disc is within the LiDAR's
        reach and every beam across it reads farther than the disc's far side plus
        ``tolerance`` ("no return" included): the beams passed through where it claims to be.
        A return nearer than that on any beam across it (the neighbour itself, or something
        occluding it) keeps it, as does a disc nearer than ``range_min`` or reaching beyond
        ``range_max``.
    """
    rel = np.asarray(rel, dtype=np.float64).reshape(-1, 2)
    # plain Python floats: a disc spans a few beams, and a numpy call per neighbour cost more
    # than the comparisons (~0.15 ms of a tick at 10 neighbours)
    ranges = np.asarray(beams, dtype=np.float64).tolist()
    n = len(ranges)
    out = np.zeros(len(rel), dtype=bool)
    step = 2.0 * math.pi / n
    for i, (x, y) in enumerate(rel.tolist()):
        d = math.hypot(x, y)
        if d - radius < range_min or d + radius + tolerance >= range_max:
            continue  # the LiDAR cannot see it (too close, or out of reach): keep it
        half = math.asin(min(1.0, radius / d))
        centre = math.atan2(y, x)
        k0 = math.ceil((centre - half) / step)
        k1 = math.floor((centre + half) / step)
        ks = range(k0, k1 + 1) if k1 >= k0 else (round(centre / step),)
        far = d + radius + tolerance
        out[i] = all(ranges[k % n] > far for k in ks)
    return out
