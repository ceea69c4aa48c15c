"""
The last line before a velocity command leaves the navigator: freshness, holds, hard limits.

:class:`CommandGate` is shared by the control tick and a watchdog running on another thread:

* every scan and odometry reading marks its sensor fresh at the time it was taken
  (:func:`reading_time`: the header stamp where the clock is plausible, else the arrival;
  the stamp alone while a simulated clock has not started); a reading time more than
  ``PLAUSIBLE_DELAY_S[1]`` ahead of the clock does not count as fresh, and the next reading
  replaces it;
* a *hold* (a blind LiDAR, an odometry jump, shutdown) forces zero until it is released, and
  so does a bad reading (:meth:`CommandGate.invalidate`) until the next good one; both send the
  zero at once when the robot moves;
* :meth:`CommandGate.send` publishes, under one lock, zero when a sensor is older than
  ``sensor_timeout_s`` or a hold is set, else the command clamped to the robot model's limits,
  whatever the pipeline computed; so a tick that started with fresh data and took a second
  cannot send a moving command once the data have expired;
* :meth:`CommandGate.watchdog` (called on its own timer) sends the zero as soon as a moving
  robot's reading expires, without waiting for the tick.

Times are ``time.monotonic()`` [s]; ROS-free (the publisher is a callable).
"""

from __future__ import annotations

import math
import threading
from typing import Any, Callable

SENSORS = ('scan', 'odom')
PLAUSIBLE_DELAY_S = (-0.05, 1.0)  # [s] a stamp this far behind our clock (or ahead) is trusted


def reading_time(arrival: float, clock_now: float, stamp: float,
                 clock_started: bool = True) -> float:
    """
    When a reading was taken, on the clock of ``arrival`` [s].

    :param arrival: time it arrived on the gate's clock [s]; ``clock_now``: the ROS clock then
        [s]; ``stamp``: its header stamp [s] on the ROS clock.
    :param clock_started: False while a simulated clock (``use_sim_time``, where the gate's
        clock is the ROS clock) has not received its first ``/clock``: it reads 0 then, so
        ``arrival`` says nothing and the stamp (when set) is the only time there is (a scan
        stamped 3.9 s that came just before the first ``/clock`` is not 3.9 s old at it).
    :return: ``arrival`` less the delay the stamp shows, when that delay is plausible (a
        synchronised clock); else ``arrival`` (an unset or unsynchronised stamp says nothing).
    """
    if not clock_started:
        return stamp if math.isfinite(stamp) and stamp > 0.0 else arrival
    delay = clock_now - stamp
    if math.isfinite(delay) and PLAUSIBLE_DELAY_S[0] <= delay <= PLAUSIBLE_DELAY_S[1]:
        return arrival - max(delay, 0.0)
    return arrival


class CommandGate:
    """See the module docstring."""

    def __init__(self, send: Callable[[float, float, Any], None], max_lin_vel: float,
                 max_ang_vel: float, sensor_timeout_s: float) -> None:
        self._send = send  # publishes (v [m/s], w [rad/s], stamp: the tick's, or None: now)
        self._lock = threading.RLock()
        self.max_lin_vel = max_lin_vel  # [m/s] the robot model's hard limit
        self.max_ang_vel = max_ang_vel  # [rad/s]
        self.sensor_timeout_s = sensor_timeout_s  # [s]
        self._fresh: dict[str, float | None] = dict.fromkeys(SENSORS)
        self._holds: dict[str, str] = {}
        self.moving = False  # the last command sent was not zero
        self.sent = 0
        self.watchdog_stops = 0

    # -- inputs -----------------------------------------------------------------------------
    def mark(self, sensor: str, taken: float) -> None:
        """Record a good reading of ``sensor`` taken at ``taken`` (monotonic [s])."""
        with self._lock:
            old = self._fresh[sensor]
            # the newest reading counts, unless the kept one is implausibly far ahead of this
            # (a stamp from before a simulated clock started; it is not fresh, see stale)
            if old is None or taken > old or old - taken > PLAUSIBLE_DELAY_S[1]:
                self._fresh[sensor] = taken

    def invalidate(self, sensor: str) -> None:
        """
        Record a bad reading: ``sensor`` counts as missing from now on.

        A moving robot gets its zero now (as for a hold), not when the watchdog next looks.
        """
        with self._lock:
            self._fresh[sensor] = None
            if self.moving:
                self._publish(0.0, 0.0)

    def age(self, sensor: str, now: float) -> float | None:
        with self._lock:
            taken = self._fresh[sensor]
        return None if taken is None else now - taken

    def stale(self, now: float) -> list[str]:
        """Why the sensors do not allow driving now (empty: they do)."""
        reasons = []
        for sensor in SENSORS:
            age = self.age(sensor, now)
            if age is None:
                reasons.append(f'no valid {sensor}')
            elif age < -PLAUSIBLE_DELAY_S[1]:
                reasons.append(f'{sensor} stamped {-age:.2f} s ahead of the clock')
            elif age >= self.sensor_timeout_s:
                reasons.append(f'{sensor} stale ({age:.2f} s old, sensor_timeout_s '
                               f'{self.sensor_timeout_s:g})')
        return reasons

    def hold(self, key: str, reason: str) -> None:
        """Force zero until :meth:`release` (sends the zero now if the robot was moving)."""
        with self._lock:
            self._holds[key] = reason
            if self.moving:
                self._publish(0.0, 0.0)

    def release(self, key: str) -> None:
        with self._lock:
            self._holds.pop(key, None)

    def holds(self, keys=None) -> list[str]:
        """Return the reasons of the holds in force (of those under ``keys`` when given)."""
        with self._lock:
            if keys is None:
                return list(self._holds.values())
            return [r for k, r in self._holds.items() if k in keys]

    # -- output -----------------------------------------------------------------------------
    def _publish(self, v: float, w: float, stamp: Any = None) -> None:
        self._send(v, w, stamp)
        self.moving = v != 0.0 or w != 0.0
        self.sent += 1

    def send(self, v: float, w: float, now: float, stamp: Any = None) -> tuple[float, float]:
        """
        Publish the command the gate allows (see the module docstring); return it.

        ``stamp`` (opaque to the gate) is handed to the publisher: a control tick passes its
        own, so cmd_vel, plan and status of one tick carry the same stamp; ``None`` (the
        watchdog's and the holds' zeros) means the time of sending.
        """
        with self._lock:
            if self._holds or self.stale(now) or not (math.isfinite(v) and math.isfinite(w)):
                v = w = 0.0
            v = min(max(v, -self.max_lin_vel), self.max_lin_vel)
            w = min(max(w, -self.max_ang_vel), self.max_ang_vel)
            self._publish(v, w, stamp)
            return v, w

    def stop(self) -> None:
        """Publish zero whatever the state."""
        with self._lock:
            self._publish(0.0, 0.0)

    def watchdog(self, now: float) -> bool:
        """Send zero if the robot is moving and may not; return whether it did."""
        with self._lock:
            if self.moving and (self._holds or self.stale(now)):
                self._publish(0.0, 0.0)
                self.watchdog_stops += 1
                return True
        return False
