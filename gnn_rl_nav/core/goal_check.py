"""
Checks on goals and odometry that a robot's navigator applies before it drives.

* :func:`check_goal`: a goal farther than ``max_goal_distance`` from the robot is refused.
* :class:`ProgressMonitor`: no progress toward the goal (its distance not ``progress_m``
  smaller than the best so far) for ``stuck_timeout_s`` means the robot is stuck: a goal inside
  an obstacle, a dead end, a deadlock.
* :class:`OdometryCheck`: odometry that moves farther or turns faster between two messages
  than the robot can (its speed limits, with slack for noise) is a jump: the navigator stops
  until odometry comes back within reach of the last pose it trusted.
* :func:`heading_command`: the turn in place to a goal's heading once the robot is there
  (``align_goal_heading``).

Poses are ``(x [m], y [m], yaw [rad])``; times [s] on one monotonic clock. Standard library only.
"""

from __future__ import annotations

from dataclasses import dataclass
import math


def check_goal(goal, pose, max_goal_distance: float) -> str:
    """
    Return '' when the goal may be driven to, else why not.

    :param goal: world (x, y) [m]; ``pose``: the robot's world pose, or None (then the
        distance is taken from the world origin: the robot's own position is not known yet).
    """
    x, y = (0.0, 0.0) if pose is None else (pose[0], pose[1])
    dist = math.hypot(goal[0] - x, goal[1] - y)
    if not dist <= max_goal_distance:
        where = 'the world origin' if pose is None else 'the robot'
        return (f'goal ({goal[0]:.6g}, {goal[1]:.6g}) is {dist:.6g} m from {where}, more than '
                f'max_goal_distance {max_goal_distance:g} m')
    return ''


class ProgressMonitor:
    """Says a robot is stuck when its goal distance stops shrinking (see the module doc)."""

    def __init__(self, stuck_timeout_s: float, progress_m: float) -> None:
        self.stuck_timeout_s = stuck_timeout_s  # [s]
        self.progress_m = progress_m  # [m]
        self._best = math.inf
        self._since = 0.0

    def reset(self, now: float) -> None:
        """Start over: a new goal."""
        self._best = math.inf
        self._since = now

    def hold(self, now: float) -> None:
        """Restart the clock: the robot was held (sensor stop, ...), not stuck."""
        self._since = now

    def rebase(self, distance: float) -> None:
        """
        Measure progress from ``distance`` [m] on, keeping the clock.

        For a goal distance that changed its meaning: a detour (core/detour.py) gives the plan's
        length, longer than the straight one. The clock runs on, so a robot that only switches
        between the two without moving is still found stuck.
        """
        self._best = distance

    def update(self, distance: float, now: float) -> str:
        """Take this tick's goal distance [m]; return '' or why the robot is stuck."""
        if distance < self._best - self.progress_m:
            self._best, self._since = distance, now
            return ''
        if now - self._since >= self.stuck_timeout_s:
            return (f'no progress toward the goal for {now - self._since:.1f} s (stuck_timeout_s '
                    f'{self.stuck_timeout_s:g}; closest {self._best:.2f} m, now {distance:.2f} m)')
        return ''


@dataclass(frozen=True)
class OdometryLimits:
    """What the robot can do between two odometry messages."""

    max_lin_vel: float  # [m/s]
    max_ang_vel: float  # [rad/s]
    speed_factor: float = 2.0  # [-] allowance over the limits (wheel slip, timing jitter)
    slack_m: float = 0.05  # [m] on top of the distance bound
    slack_rad: float = 0.2  # [rad] on top of the turn bound


class OdometryCheck:
    """Refuses odometry that jumps (see the module doc)."""

    def __init__(self, limits: OdometryLimits) -> None:
        self.limits = limits
        self._trusted: tuple[tuple[float, float, float], float] | None = None  # pose, time
        self.jumped = ''  # why odometry is not trusted now ('' when it is)

    def reset(self) -> None:
        self._trusted, self.jumped = None, ''

    def update(self, pose, now: float) -> str:
        """Take one odometry pose; return '' when consistent, else why not (and keep stopping)."""
        if self._trusted is None:
            self._trusted = (tuple(pose), now)
            return ''
        (x, y, yaw), t = self._trusted
        lim = self.limits
        # While stopped after a jump the robot cannot get farther than its stopping distance.
        dt = max(now - t, 0.0) if not self.jumped else min(max(now - t, 0.0), 1.0)
        moved = math.hypot(pose[0] - x, pose[1] - y)
        turned = abs(math.remainder(pose[2] - yaw, 2.0 * math.pi))
        reach = lim.max_lin_vel * lim.speed_factor * dt + lim.slack_m
        turn = lim.max_ang_vel * lim.speed_factor * dt + lim.slack_rad
        if moved <= reach and turned <= turn:
            self._trusted, self.jumped = (tuple(pose), now), ''
            return ''
        if not self.jumped:
            self.jumped = (f'odometry jumped {moved:.3g} m / {turned:.2f} rad in {dt:.2f} s (the '
                           f'robot does at most {lim.max_lin_vel:g} m/s, {lim.max_ang_vel:g} '
                           'rad/s): stopped until odometry is back near the last trusted pose')
        return self.jumped


def heading_command(yaw: float, goal_yaw: float, tolerance: float, max_ang_vel: float,
                    gain: float = 1.5, min_ang_vel: float = 0.3) -> float | None:
    """
    Turn rate that turns the robot in place to the goal's heading, or None once it is there.

    :param yaw: the robot's heading, ``goal_yaw``: the goal's, in one frame [rad];
        ``tolerance``: heading error [rad] that counts as aligned; ``max_ang_vel``: the turn
        rate limit [rad/s].
    :return: w [rad/s]: ``gain`` x the heading error [1/s], at least ``min_ang_vel`` (so the
        last degrees do not take forever) and at most ``max_ang_vel``; None when the error is
        within ``tolerance``.
    """
    error = math.remainder(goal_yaw - yaw, 2.0 * math.pi)
    if abs(error) <= tolerance:
        return None
    rate = min(max(gain * abs(error), min(min_ang_vel, max_ang_vel)), max_ang_vel)
    return math.copysign(rate, error)
