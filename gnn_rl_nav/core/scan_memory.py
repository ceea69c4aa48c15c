"""
Scan memory and the blind-sensor check: never read a dead LiDAR as open space.

A scan without a single return is legitimate (the middle of an empty 15 m room is out of an
LDS-01's 3.5 m reach), so one scan cannot tell a dead, unplugged or covered sensor from open
space. Physics and memory can:

* :class:`ScanMemory` keeps the returns of recent scans as obstacle points in the odometry frame.
  A point is cleared only by a newer return along the same beam at or beyond it (the ray passed
  through it, or saw it again), never by "no return", and ages out after ``memory_s``. At each
  tick the remembered points fill the beams of the newest frame that read "no return"
  (:meth:`ScanMemory.fill`), so the APF and the refinement, which take their obstacle points from
  the newest frame, see them too. Beams with a return keep it. Returns within ``dynamic_radius``
  of a neighbour's position (the fleet's states at that scan) are not remembered: a robot
  drives on, and its returns would stay behind as a ghost.
* A scan that loses every return right after a scan with a return closer than ``fault_range``
  is a sensor fault (:attr:`ScanCheck.fault`): nothing within ``fault_range`` of a robot moving at
  a quarter metre per second can leave the sensor's reach in one scan period. The fault latches
  while scans stay empty and clears on the first scan with a return.
* Until the sensor has returned anything at all (since start-up, or since :meth:`reset`), a scan
  without a return is a fault too when ``require_first_return`` is set (the default): a LiDAR
  that is dead or covered from the start (its driver still publishing) has no earlier return to
  lose, and would otherwise read as open space. A robot that starts with nothing within the
  sensor's reach (outdoors, a hall wider than 7 m) waits for a return; ``require_first_return``
  off lets it drive.

Scans here are in the policy convention (:func:`gnn_rl_nav.core.observation.adapt_scan`):
``(beams,)`` ranges [m], beam k at ``2*pi*k/beams`` from the heading, "no return" =
``range_max``. Poses are odometry-frame ``(x [m], y [m], yaw [rad])``. numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from gnn_rl_nav.core.observation import ObservationSpec

NO_RETURN_EPS = 1e-6  # [m] a range this close to range_max is "no return"
MAX_POINTS = 20_000  # bound on remembered points (a few seconds of 180-beam scans)


@dataclass(frozen=True)
class ScanMemorySettings:
    """How long returns are remembered and what counts as a blind sensor."""

    memory_s: float = 3.0  # [s] a remembered return ages out after this
    fault_range: float = 2.5  # [m] every return lost right after one this close: sensor fault
    clear_margin: float = 0.05  # [m] a newer return this far behind a point still clears it
    # [m] returns this close to a neighbour's centre are its body, not remembered (a burger's
    # R 0.105 m, plus the neighbour's motion in a late state and the LiDAR's noise)
    dynamic_radius: float = 0.35
    # an empty scan before the sensor's first return is a fault (a LiDAR dead from start-up)
    require_first_return: bool = True

    def __post_init__(self) -> None:
        for name in ('memory_s', 'fault_range', 'clear_margin', 'dynamic_radius'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be a finite number >= 0, got {value}')
        if not isinstance(self.require_first_return, bool):
            raise ValueError('require_first_return must be a bool, got '
                             f'{self.require_first_return!r}')


@dataclass(frozen=True)
class ScanCheck:
    """The verdict on one scan."""

    returns: int  # beams with a return
    fault: bool  # the sensor is taken as blind: stop
    reason: str  # why (empty when not a fault)


class ScanMemory:
    """Recent returns in the odometry frame, and the blind-sensor latch (see the module doc)."""

    def __init__(self, spec: ObservationSpec = ObservationSpec(),
                 settings: ScanMemorySettings = ScanMemorySettings()) -> None:
        self.spec = spec
        self.settings = settings
        self._angles = spec.beam_angles()
        self._points = np.zeros((0, 2))  # odometry frame [m]
        self._times = np.zeros(0)  # [s] when each point was last seen
        self._last_nearest = math.inf  # [m] nearest return of the previous scan
        self.returned = False  # the sensor has returned something since start-up / reset
        self.fault = False
        self.reason = ''

    def __len__(self) -> int:
        return len(self._times)

    def clear(self) -> None:
        """Forget every point (odometry no longer consistent with them); the latch stays."""
        self._points = np.zeros((0, 2))
        self._times = np.zeros(0)

    def reset(self) -> None:
        """Forget everything, the blind-sensor latch and the first return included."""
        self.clear()
        self._last_nearest = math.inf
        self.returned = False
        self.fault, self.reason = False, ''

    # -- one scan in ------------------------------------------------------------------------
    def observe(self, beams: np.ndarray, pose, now: float, neighbours=None) -> ScanCheck:
        """
        Take one scan: check it for blindness, clear and add points (when ``pose`` is known).

        :param beams: (beams,) ranges [m], policy convention.
        :param pose: odometry-frame pose of the robot when the scan was taken, or None.
        :param now: its time [s] (any monotonic clock, the same for every call).
        :param neighbours: (M, 2) the neighbours' centres in the odometry frame [m] at that
            time, or None; returns within ``dynamic_radius`` of one are not remembered.
        """
        beams = np.asarray(beams, dtype=np.float64)
        hit = beams < self.spec.range_max - NO_RETURN_EPS
        count = int(hit.sum())
        if count == 0:
            if not self.returned:  # (only this rule can apply: no return to have lost)
                self.fault = self.settings.require_first_return
                self.reason = ('LiDAR has returned nothing since start-up: a dead or covered '
                               'sensor reads as open space, so the robot waits for a return '
                               '(require_first_return false lets a robot with nothing in '
                               'range drive)') if self.fault else ''
            elif not self.fault and self._last_nearest < self.settings.fault_range:
                self.fault = True
                self.reason = (f'LiDAR lost every return right after one {self._last_nearest:.2f} '
                               f'm away (fault_range {self.settings.fault_range:g} m): sensor '
                               'taken as blind until it returns something')
            self._last_nearest = math.inf
        else:
            self.fault, self.reason = False, ''
            self.returned = True
            self._last_nearest = float(beams[hit].min())
        self._age_out(now)
        if self.settings.memory_s <= 0.0:
            return ScanCheck(count, self.fault, self.reason)  # off: nothing to remember
        if pose is not None and count:
            self._clear_along(beams, hit, pose)
            x, y, yaw = (float(v) for v in pose)
            ang = self._angles[hit] + yaw
            r = beams[hit]
            new = np.stack((x + r * np.cos(ang), y + r * np.sin(ang)), -1)
            if neighbours is not None and len(neighbours):
                centres = np.asarray(neighbours, dtype=np.float64).reshape(-1, 2)
                near = np.hypot(*(new[:, None, :] - centres[None]).transpose(2, 0, 1))
                static = (near > self.settings.dynamic_radius).all(axis=1)
                new, count = new[static], int(static.sum())
            self._points = np.concatenate((self._points, new))[-MAX_POINTS:]
            self._times = np.concatenate((self._times, np.full(count, now)))[-MAX_POINTS:]
        return ScanCheck(count, self.fault, self.reason)

    def _age_out(self, now: float) -> None:
        keep = now - self._times <= self.settings.memory_s
        if not keep.all():
            self._points, self._times = self._points[keep], self._times[keep]

    def _polar(self, pose) -> tuple[np.ndarray, np.ndarray]:
        """Remembered points as (beam index, range [m]) seen from ``pose``."""
        x, y, yaw = (float(v) for v in pose)
        d = self._points - (x, y)
        dist = np.hypot(d[:, 0], d[:, 1])
        ang = np.arctan2(d[:, 1], d[:, 0]) - yaw
        step = 2.0 * math.pi / self.spec.beams
        k = np.rint(np.mod(ang, 2.0 * math.pi) / step).astype(np.int64) % self.spec.beams
        return k, dist

    def _clear_along(self, beams: np.ndarray, hit: np.ndarray, pose) -> None:
        """Drop points a return of this scan passed through or saw again."""
        if not len(self._times):
            return
        k, dist = self._polar(pose)
        seen = hit[k] & (dist <= beams[k] + self.settings.clear_margin)
        if seen.any():
            self._points, self._times = self._points[~seen], self._times[~seen]

    # -- the tick ---------------------------------------------------------------------------
    def points(self, pose, now: float) -> np.ndarray:
        """(P, 2) remembered points younger than ``memory_s`` in the robot frame at ``pose``."""
        self._age_out(now)
        x, y, yaw = (float(v) for v in pose)
        d = self._points - (x, y)
        c, s = math.cos(yaw), math.sin(yaw)
        return np.stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]), -1)

    def fill(self, beams: np.ndarray, pose, now: float) -> tuple[np.ndarray, int]:
        """
        Fill the "no return" beams of ``beams`` with the nearest remembered point along each.

        :param beams: (beams,) the newest frame [m], policy convention (not modified).
        :param pose: the robot's odometry-frame pose now.
        :return: the filled copy (float32) and how many beams were filled.
        """
        out = np.array(beams, dtype=np.float32)
        self._age_out(now)
        if not len(self._times):
            return out, 0
        k, dist = self._polar(pose)
        inside = dist < self.spec.range_max - NO_RETURN_EPS
        if not inside.any():
            return out, 0
        nearest = np.full(self.spec.beams, np.inf)
        np.minimum.at(nearest, k[inside], np.maximum(dist[inside], self.spec.range_min))
        empty = out >= self.spec.range_max - NO_RETURN_EPS
        fill = empty & np.isfinite(nearest)
        out[fill] = nearest[fill]
        return out, int(fill.sum())
