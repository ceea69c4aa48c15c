"""
A robot's world pose from wheel odometry and sparse, late localization fixes (map -> odom).

Frames (``docs/design.md``): the world frame (``map``) is shared by the fleet; a robot's
odometry lives in its ``odom`` frame. The estimate is ``correction ∘ odom_pose``, where the
correction is the pose of the odom frame in the world frame (what AMCL and slam_toolbox publish
as the ``map -> odom`` transform). With ``pose_source: odom`` the correction is the hand-measured
``initial_pose`` and never changes, unless an ``initialpose`` (RViz's "2D Pose Estimate") sets
it; with ``pose_source: localization`` it comes from the fixes.

A fix (``amcl_pose`` / slam_toolbox ``pose``: x, y, yaw, variances, stamp) arrives at 1-2 Hz
and late: its stamp is the scan it was computed from, 0.1-0.5 s in the past. The estimator keeps
a short odometry history, interpolates the odometry at the fix's stamp and blends the fix with
the prediction there (a scalar Kalman update per axis, the prior growing with the distance and
the turn dead-reckoned since the previous fix), so the correction is right for the moment the
fix describes, and the odometry since then carries it to now. Between fixes it dead-reckons.

Staleness: AMCL and slam_toolbox only publish after the robot has moved (``update_min_d``,
``minimum_travel_distance``), so a standing robot gets no fixes and needs none (wheel odometry
does not drift while standing). The localization is stale when the robot has been *moving* for
longer than ``fix_timeout_s`` without a fix, or has dead-reckoned more than
``max_dead_reckoning_m`` since the last one; the node stops and says so until a fix (or an
``initialpose``) arrives.

Odometry resets (a driver restart puts odom back at the origin; a replayed bag loops): a stamp
that goes backwards, or a jump larger than ``odom_jump_m`` between two readings, is taken as a
reset: the world pose is kept where it was (the robot did not move during the reset), the
correction is re-based on the new odometry and the history is dropped (fixes stamped before the
reset can no longer be placed and are refused).

Pure Python (math, bisect, collections): no ROS, no torch.
"""

from __future__ import annotations

import bisect
from collections import deque
from dataclasses import dataclass
import enum
import math
from typing import NamedTuple

Pose2D = tuple[float, float, float]  # (x [m], y [m], yaw [rad])

POSE_SOURCES = ('odom', 'localization')
TWO_PI = 2.0 * math.pi
MOTION_TOLERANCE_M = 0.01  # [m] travel since the fix below which the robot counts as standing
MOTION_TOLERANCE_RAD = 0.02  # [rad] turn since the fix below which the robot counts as standing


# -- SE(2) -----------------------------------------------------------------------------------
def wrap(a: float) -> float:
    """Wrap an angle to [-pi, pi] [rad]."""
    return math.remainder(a, TWO_PI)


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    """Compose ``a ∘ b``: the pose ``b``, given in frame ``a``, in ``a``'s parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap(a[2] + b[2]))


def inverse(a: Pose2D) -> Pose2D:
    """Invert a transform (composed with ``a`` it gives the identity)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], wrap(-a[2]))


def interpolate(a: Pose2D, b: Pose2D, f: float) -> Pose2D:
    """Pose a fraction ``f`` in [0, 1] of the way from ``a`` to ``b`` (yaw the short way)."""
    return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), wrap(a[2] + f * wrap(b[2] - a[2])))


# -- settings and messages -------------------------------------------------------------------
@dataclass(frozen=True)
class LocalizationSettings:
    """
    How the world pose is estimated; validated on construction (the error names the field).

    :param pose_source: ``odom`` (``initial_pose ∘ odometry``; fixes are not expected) or
        ``localization`` (fixes correct the odometry; no motion before the first fix).
    :param history_s: how much odometry is kept to place a late fix [s], > 0.
    :param fix_timeout_s: longest time of motion without a fix before the localization is
        stale [s], > 0 (time standing still does not count).
    :param max_dead_reckoning_m: longest distance dead-reckoned since the last fix before the
        localization is stale [m], > 0.
    :param max_fix_ahead_s: a fix stamped up to this much after the newest odometry is placed
        at the newest odometry [s], >= 0.
    :param max_fix_wait_s: a fix further ahead of the odometry than ``max_fix_ahead_s`` (the
        odometry came late, as on a loaded machine) is held until the odometry reaches its
        stamp, if it is at most this far ahead [s], >= 0; further ahead it is refused (a clock
        apart). One fix is held at a time: a newer one replaces it.
    :param odom_jump_m: a jump between two odometry readings larger than this is an odometry
        reset [m]; 0 disables the jump check (a stamp going backwards is always a reset).
    :param odom_noise_xy: standard deviation of the odometry's position error per metre driven
        [m/m], >= 0; the prior of a fix's blend grows by it.
    :param odom_noise_yaw: standard deviation of the odometry's heading error per radian turned
        and per metre driven [rad/rad, rad/m], >= 0.
    :param use_fix_covariance: blend a fix with the prediction by their variances; false: every
        fix replaces the estimate.
    """

    pose_source: str = 'odom'
    history_s: float = 5.0  # [s]
    fix_timeout_s: float = 5.0  # [s] of motion
    max_dead_reckoning_m: float = 2.0  # [m]
    max_fix_ahead_s: float = 0.1  # [s]
    max_fix_wait_s: float = 2.0  # [s]
    odom_jump_m: float = 0.5  # [m]
    odom_noise_xy: float = 0.05  # [m/m]
    odom_noise_yaw: float = 0.05  # [rad/rad], [rad/m]
    use_fix_covariance: bool = True

    def __post_init__(self) -> None:
        if self.pose_source not in POSE_SOURCES:
            raise ValueError(f'pose_source must be one of {", ".join(POSE_SOURCES)}, '
                             f'got {self.pose_source!r}')
        for name, unit, positive in (('history_s', 's', True), ('fix_timeout_s', 's', True),
                                     ('max_dead_reckoning_m', 'm', True),
                                     ('max_fix_ahead_s', 's', False),
                                     ('max_fix_wait_s', 's', False),
                                     ('odom_jump_m', 'm', False), ('odom_noise_xy', 'm/m', False),
                                     ('odom_noise_yaw', 'rad/rad', False)):
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) \
                and math.isfinite(value) and (value > 0 if positive else value >= 0)
            if not ok:
                raise ValueError(f'{name} must be a finite number {"> 0" if positive else ">= 0"}'
                                 f' [{unit}], got {value!r}')


class PoseFix(NamedTuple):
    """A world-frame pose measurement (``PoseWithCovarianceStamped`` as a localizer sends it)."""

    stamp: float  # [s] the time the pose describes
    pose: Pose2D  # world frame
    var_xy: tuple[float, float] = (0.0, 0.0)  # (var x, var y) [m^2]; 0 = exact
    var_yaw: float = 0.0  # [rad^2]; 0 = exact


class FixOutcome(enum.Enum):
    """What became of one fix."""

    APPLIED = 'applied'
    INVALID = 'invalid'  # non-finite pose or stamp, negative variance
    NO_ODOMETRY = 'no_odometry'  # nothing to place it on yet
    OUT_OF_ORDER = 'out_of_order'  # older than a fix already applied
    TOO_OLD = 'too_old'  # older than the odometry history
    HELD = 'held'  # ahead of the odometry: applied when the odometry reaches its stamp
    AHEAD = 'ahead'  # newer than the newest odometry by more than max_fix_wait_s


class FixResult(NamedTuple):
    """The outcome of :meth:`PoseEstimator.add_fix`, with a reason a person can read."""

    outcome: FixOutcome
    reason: str
    jump: float = 0.0  # [m] how far the current estimate moved

    @property
    def applied(self) -> bool:
        """Whether the fix changed the estimate."""
        return self.outcome is FixOutcome.APPLIED


class LocalizationStatus(NamedTuple):
    """The estimator's state, for the node's stop decision and its diagnostics."""

    localized: bool  # there is a correction (a fix, an initialpose or the initial_pose)
    stale: bool  # localized, but too long or too far without a fix (pose_source localization)
    reason: str  # '' when localized and fresh
    fix_age_s: float | None  # [s] newest odometry stamp minus the last fix's stamp
    dead_reckoned_m: float  # [m] distance driven since the last fix
    fixes: int  # applied fixes (initialpose included)
    rejected: int  # fixes refused
    odom_resets: int


class _Odom(NamedTuple):
    stamp: float  # [s]
    pose: Pose2D  # odom frame
    dist: float  # [m] distance driven since the history began (cumulative)
    turn: float  # [rad] absolute turn since the history began (cumulative)


# -- the estimator ---------------------------------------------------------------------------
class PoseEstimator:
    """
    World pose = correction ∘ odometry, the correction set by fixes placed at their stamps.

    :param settings: see :class:`LocalizationSettings`.
    :param initial_pose: the odom frame's pose in the world frame to start with (the
        ``initial_pose`` parameter); ``None``: not localized until the first fix.
    """

    def __init__(self, settings: LocalizationSettings,
                 initial_pose: Pose2D | None = None) -> None:
        self.settings = settings
        self._history: deque[_Odom] = deque()
        self._stamps: list[float] = []  # mirror of the history's stamps, for bisect
        self._correction: Pose2D | None = None
        self._var = [math.inf, math.inf, math.inf]  # variances of the pose at the last fix
        self._fix_stamp: float | None = None  # [s] stamp of the last applied fix
        self._fix_dist = 0.0  # [m] cumulative distance at the last fix
        self._fix_turn = 0.0  # [rad] cumulative turn at the last fix
        self._moving_since: float | None = None  # [s] first motion after the last fix
        self._held: PoseFix | None = None  # a fix waiting for the odometry to reach its stamp
        self.fixes = 0
        self.rejected = 0
        self.odom_resets = 0
        self.last_reset_reason = ''
        if initial_pose is not None:
            pose = _checked_pose(initial_pose, 'initial_pose')
            self._correction = pose
            self._var = [0.0, 0.0, 0.0]

    # -- odometry --------------------------------------------------------------------------
    def add_odometry(self, stamp: float, pose: Pose2D) -> bool:
        """
        Add an odometry reading (odom frame) at ``stamp`` [s].

        :return: ``False`` when the reading was taken as an odometry reset (see the module
            docstring; :attr:`last_reset_reason` says why).
        :raises ValueError: on a non-finite stamp or pose.
        """
        if not math.isfinite(stamp):
            raise ValueError(f'non-finite odometry stamp {stamp!r}')
        pose = _checked_pose(pose, 'odometry pose')
        if self._history:
            last = self._history[-1]
            if stamp < last.stamp:
                self._reset(stamp, pose, f'odometry stamp went back {last.stamp - stamp:.3f} s')
                return False
            jump = math.hypot(pose[0] - last.pose[0], pose[1] - last.pose[1])
            if self.settings.odom_jump_m > 0 and jump > self.settings.odom_jump_m:
                self._reset(stamp, pose, f'odometry jumped {jump:.2f} m '
                            f'(odom_jump_m {self.settings.odom_jump_m:g})')
                return False
            if stamp == last.stamp:  # a repeated stamp: the newer reading replaces the older
                self._history.pop()
                self._stamps.pop()
                if not self._history:
                    self._push(_Odom(stamp, pose, last.dist, last.turn))
                    return True
                last = self._history[-1]
                jump = math.hypot(pose[0] - last.pose[0], pose[1] - last.pose[1])
            entry = _Odom(stamp, pose, last.dist + jump,
                          last.turn + abs(wrap(pose[2] - last.pose[2])))
        else:
            entry = _Odom(stamp, pose, 0.0, 0.0)
        self._push(entry)
        self._trim()
        if self._moving_since is None and self._fix_stamp is not None \
                and (entry.dist - self._fix_dist > MOTION_TOLERANCE_M
                     or entry.turn - self._fix_turn > MOTION_TOLERANCE_RAD):
            self._moving_since = stamp
        if self._held is not None and stamp >= self._held.stamp:
            held, self._held = self._held, None
            self.add_fix(held)
        return True

    def _push(self, entry: _Odom) -> None:
        self._history.append(entry)
        self._stamps.append(entry.stamp)

    def _trim(self) -> None:
        horizon = self._history[-1].stamp - self.settings.history_s
        while len(self._history) > 2 and self._history[1].stamp <= horizon:
            self._history.popleft()
            self._stamps.pop(0)

    def _reset(self, stamp: float, pose: Pose2D, reason: str) -> None:
        world = self.pose()
        if self._held is not None:  # stamped on the odometry's old timeline
            self._held = None
            self.rejected += 1
        last = self._history[-1]
        dead, turned = last.dist - self._fix_dist, last.turn - self._fix_turn
        self._history.clear()
        self._stamps.clear()
        self._push(_Odom(stamp, pose, 0.0, 0.0))
        if world is not None:
            self._correction = compose(world, inverse(pose))
        # The distances are cumulative over the history, which restarts at 0: what was driven
        # since the last fix carries over (a reset is no fix), and so do the staleness clocks,
        # moved back to the new stamps when these went backwards.
        self._fix_dist, self._fix_turn = -dead, -turned
        if self._fix_stamp is not None:
            self._fix_stamp = min(self._fix_stamp, stamp)
        if self._moving_since is not None:
            self._moving_since = min(self._moving_since, stamp)
        self.odom_resets += 1
        self.last_reset_reason = reason

    def _odom_at(self, stamp: float) -> _Odom | None:
        """Interpolate the odometry at ``stamp``; ``None`` outside the history."""
        h = self._history
        if not h or stamp < h[0].stamp:
            return None
        if stamp >= h[-1].stamp:
            return h[-1] if stamp - h[-1].stamp <= self.settings.max_fix_ahead_s else None
        i = bisect.bisect_right(self._stamps, stamp)  # h[i - 1].stamp <= stamp < h[i].stamp
        a, b = h[i - 1], h[i]
        f = (stamp - a.stamp) / (b.stamp - a.stamp)
        return _Odom(stamp, interpolate(a.pose, b.pose, f), a.dist + f * (b.dist - a.dist),
                     a.turn + f * (b.turn - a.turn))

    # -- fixes -----------------------------------------------------------------------------
    def add_fix(self, fix: PoseFix) -> FixResult:
        """
        Apply a localization fix at its stamp (see the module docstring); never raises.

        A fix older than the last applied one (out of order), older than the odometry history,
        far ahead of the odometry, or with non-finite values is refused with a reason and
        changes nothing; one a little ahead is held (:attr:`FixOutcome.HELD`) and applied by the
        :meth:`add_odometry` that reaches its stamp.
        """
        try:
            pose = _checked_pose(fix.pose, 'fix pose')
            variances = (float(fix.var_xy[0]), float(fix.var_xy[1]), float(fix.var_yaw))
            if not math.isfinite(fix.stamp):
                raise ValueError(f'non-finite fix stamp {fix.stamp!r}')
            if not all(math.isfinite(v) and v >= 0 for v in variances):
                raise ValueError(f'fix variances must be finite and >= 0, got {variances}')
        except (ValueError, TypeError, IndexError) as exc:
            return self._refuse(FixOutcome.INVALID, str(exc))
        if not self._history:
            return self._refuse(FixOutcome.NO_ODOMETRY, 'no odometry yet to place the fix on')
        if self._fix_stamp is not None and fix.stamp < self._fix_stamp:
            return self._refuse(FixOutcome.OUT_OF_ORDER,
                                f'fix stamped {self._fix_stamp - fix.stamp:.3f} s before the '
                                'last applied one')
        odom = self._odom_at(fix.stamp)
        if odom is None:
            newest, oldest = self._history[-1].stamp, self._history[0].stamp
            if fix.stamp < oldest:
                return self._refuse(FixOutcome.TOO_OLD,
                                    f'fix is {newest - fix.stamp:.3f} s old, the odometry history '
                                    f'covers {newest - oldest:.3f} s (history_s '
                                    f'{self.settings.history_s:g})')
            ahead = fix.stamp - newest
            if ahead <= self.settings.max_fix_wait_s:
                if self._held is not None:
                    self.rejected += 1  # replaced by a newer one before it could be placed
                self._held = fix
                return FixResult(FixOutcome.HELD, f'fix is {ahead:.3f} s ahead of the newest '
                                 'odometry: held until the odometry reaches its stamp')
            return self._refuse(FixOutcome.AHEAD,
                                f'fix is {ahead:.3f} s ahead of the newest odometry '
                                f'(max_fix_wait_s {self.settings.max_fix_wait_s:g})')
        return self._apply(pose, variances, odom)

    def set_pose(self, pose: Pose2D, stamp: float | None = None) -> FixResult:
        """
        Set the world pose outright (``initialpose``, RViz's "2D Pose Estimate").

        Placed at ``stamp`` when the odometry history covers it (or is a little behind), else
        at the newest odometry (a person's click means "now"); works in either pose source and
        before any fix. Refuses (with a reason) only a non-finite pose or no odometry yet.
        """
        try:
            pose = _checked_pose(pose, 'initial pose')
        except (ValueError, TypeError, IndexError) as exc:
            return self._refuse(FixOutcome.INVALID, str(exc))
        if not self._history:
            return self._refuse(FixOutcome.NO_ODOMETRY, 'no odometry yet to place the pose on')
        odom = None
        if stamp is not None and math.isfinite(stamp) and stamp > 0:
            odom = self._odom_at(stamp)
        if odom is None:
            odom = self._history[-1]
        self._var = [math.inf, math.inf, math.inf]  # replace, do not blend
        result = self._apply(pose, (0.0, 0.0, 0.0), odom)
        return result

    def _refuse(self, outcome: FixOutcome, reason: str) -> FixResult:
        self.rejected += 1
        return FixResult(outcome, reason)

    def _apply(self, fix_pose: Pose2D, variances: tuple[float, float, float],
               odom: _Odom) -> FixResult:
        before = self.pose()
        if self._correction is None or not self.settings.use_fix_covariance:
            estimate, var = fix_pose, list(variances)
        else:
            predicted = compose(self._correction, odom.pose)
            d = odom.dist - self._fix_dist
            turn = odom.turn - self._fix_turn
            grow_xy = (self.settings.odom_noise_xy * d) ** 2
            grow_yaw = (self.settings.odom_noise_yaw * (turn + d)) ** 2
            prior = (self._var[0] + grow_xy, self._var[1] + grow_xy, self._var[2] + grow_yaw)
            innovation = (fix_pose[0] - predicted[0], fix_pose[1] - predicted[1],
                          wrap(fix_pose[2] - predicted[2]))
            gains = [_gain(p, r) for p, r in zip(prior, variances, strict=True)]
            estimate = (predicted[0] + gains[0] * innovation[0],
                        predicted[1] + gains[1] * innovation[1],
                        wrap(predicted[2] + gains[2] * innovation[2]))
            var = [(1.0 - k) * p if math.isfinite(p) else r
                   for k, p, r in zip(gains, prior, variances, strict=True)]
        self._correction = compose(estimate, inverse(odom.pose))
        self._var = var
        self._fix_stamp = odom.stamp
        self._fix_dist, self._fix_turn = odom.dist, odom.turn
        newest = self._history[-1]
        moved = (newest.dist - odom.dist > MOTION_TOLERANCE_M
                 or newest.turn - odom.turn > MOTION_TOLERANCE_RAD)
        self._moving_since = odom.stamp if moved else None
        self.fixes += 1
        after = self.pose()
        jump = 0.0 if before is None else math.hypot(after[0] - before[0], after[1] - before[1])
        return FixResult(FixOutcome.APPLIED, 'applied', jump)

    # -- outputs ---------------------------------------------------------------------------
    @property
    def newest_stamp(self) -> float | None:
        """Stamp of the newest odometry reading [s]; ``None`` before any."""
        return self._history[-1].stamp if self._history else None

    @property
    def correction(self) -> Pose2D | None:
        """The odom frame's pose in the world frame (``map -> odom``); ``None`` before any."""
        return self._correction

    def pose(self) -> Pose2D | None:
        """World pose at the newest odometry; ``None`` without odometry or a correction."""
        if self._correction is None or not self._history:
            return None
        return compose(self._correction, self._history[-1].pose)

    def status(self) -> LocalizationStatus:
        """Localized / stale and why, measured at the newest odometry's stamp."""
        s = self.settings
        newest = self._history[-1] if self._history else None
        age = None
        dead = 0.0
        if newest is not None and self._fix_stamp is not None:
            age = newest.stamp - self._fix_stamp
            dead = newest.dist - self._fix_dist
        reason = ''
        stale = False
        if self._correction is None:
            reason = 'waiting for the first localization fix (or an initialpose)'
        elif s.pose_source == 'localization' and newest is not None:
            moving = 0.0 if self._moving_since is None else newest.stamp - self._moving_since
            if moving > s.fix_timeout_s:
                stale = True
                reason = (f'localization stale: no fix for {moving:.1f} s of motion '
                          f'(fix_timeout_s {s.fix_timeout_s:g})')
            elif dead > s.max_dead_reckoning_m:
                stale = True
                reason = (f'localization stale: {dead:.2f} m dead-reckoned since the last fix '
                          f'(max_dead_reckoning_m {s.max_dead_reckoning_m:g})')
        return LocalizationStatus(self._correction is not None, stale, reason, age, dead,
                                  self.fixes, self.rejected, self.odom_resets)


def _gain(prior: float, measured: float) -> float:
    """Scalar Kalman gain of a measurement of variance ``measured`` against ``prior``."""
    if not math.isfinite(prior) or measured <= 0.0:
        return 1.0
    total = prior + measured
    return prior / total if total > 0 else 1.0


def _checked_pose(pose, what: str) -> Pose2D:
    x, y, yaw = (float(v) for v in pose)
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
        raise ValueError(f'non-finite {what} ({x}, {y}, {yaw})')
    return (x, y, wrap(yaw))
