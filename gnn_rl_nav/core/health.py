"""
A navigator's health, judged from plain numbers: what ``/diagnostics`` reports for one robot.

* :class:`HealthCounters`: the node's cumulative counters at one moment (ticks, overruns,
  refinement failures, fleet-state rejects, bad messages);
* :class:`HealthWindow`: turns two snapshots of the counters into rates over the window between
  them (the node publishes diagnostics at about 1 Hz, so the levels reflect the last second,
  not the whole run);
* :class:`HealthSummary`: everything one robot's diagnostic status shows, with
  :meth:`HealthSummary.key_values` (the key/value pairs rqt_robot_monitor lists);
* :func:`assess`: the level (:class:`Level`, the numbers of ``diagnostic_msgs/DiagnosticStatus``)
  and the message, from :class:`HealthThresholds`.

Levels: STALE while a sensor has never been heard (nothing to judge yet); ERROR while the robot
cannot drive (a sensor older than ``sensor_timeout_s``, a fault the node holds the robot for: a
blind LiDAR, an odometry jump, a stalled simulated clock, an internal error; a stale
localization, a control rate below half its target, most ticks overrunning); WARN for degraded
operation (waiting for a first localization fix, the rate below ``rate_warn_fraction`` of its
target, overruns, frequent refinement failures, fleet states refused at more than
``fleet_reject_warn_hz``, other messages refused in the window); else OK.

Pure Python: no ROS, no torch.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
import enum
import math

#: Fleet-filter refusals (``core.fleet_filter.REFUSALS``) that are the filter working as meant on
#: a healthy fleet, not a fault: the robot's own state echoed back on ``/fleet/states``, a second
#: state of one robot within ``1 / max_rate_hz`` (a tick on the timer and one on a scan, back to
#: back), a robot beyond ``keep_radius``.
ROUTINE_FLEET_REFUSALS = frozenset({'own_name', 'rate', 'far'})


class Level(enum.IntEnum):
    """Diagnostic levels, numbered as ``diagnostic_msgs/DiagnosticStatus`` numbers them."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


@dataclass(frozen=True)
class HealthThresholds:
    """
    Where the levels change; validated on construction.

    :param control_rate_hz: the control loop's target rate [Hz], > 0.
    :param sensor_timeout_s: a scan or odometry older than this stops the robot [s], > 0.
    :param rate_warn_fraction: WARN when the measured rate is below this fraction of the
        target [-], in (0, 1]; ERROR below half of it.
    :param overrun_warn_fraction: WARN when more than this fraction of the window's ticks
        overran the control period [-]; ERROR above half.
    :param refine_fail_warn_fraction: WARN when more than this fraction of the window's ticks
        could not refine a path that keeps d_safe [-].
    :param fleet_reject_warn_hz: WARN when more fleet states than this per second were refused
        as suspect (stale, from the future, jumping, ...) [1/s], > 0: a neighbour sends about
        10 a second, so a late packet now and then is no warning, a robot whose states are
        refused is.
    """

    control_rate_hz: float = 10.0  # [Hz]
    sensor_timeout_s: float = 0.5  # [s]
    rate_warn_fraction: float = 0.8  # [-]
    overrun_warn_fraction: float = 0.05  # [-]
    refine_fail_warn_fraction: float = 0.25  # [-]
    fleet_reject_warn_hz: float = 1.0  # [1/s]

    def __post_init__(self) -> None:
        for name, unit in (('control_rate_hz', 'Hz'), ('sensor_timeout_s', 's'),
                           ('fleet_reject_warn_hz', '1/s')):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0 [{unit}], got {value!r}')
        for name in ('rate_warn_fraction', 'overrun_warn_fraction', 'refine_fail_warn_fraction'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 < value <= 1.0):
                raise ValueError(f'{name} must be in (0, 1] [-], got {value!r}')


@dataclass(frozen=True)
class HealthCounters:
    """The node's cumulative counters at time ``stamp`` [s] (steady or ROS clock, one of)."""

    stamp: float  # [s]
    ticks: int = 0
    overruns: int = 0  # ticks longer than the control period
    refine_failures: int = 0  # ticks whose refinement could not keep d_safe
    fleet_rejects: int = 0  # fleet states refused as suspect (see fleet_rejects())
    bad_messages: int = 0  # messages of any topic refused
    name_clashes: int = 0  # fleet states under the robot's own name from another robot


@dataclass(frozen=True)
class WindowStats:
    """Counter increments over a window of ``duration_s`` [s]."""

    duration_s: float  # [s]
    ticks: int = 0
    overruns: int = 0
    refine_failures: int = 0
    fleet_rejects: int = 0
    bad_messages: int = 0
    name_clashes: int = 0

    @property
    def tick_rate_hz(self) -> float | None:
        """Ticks per second over the window [Hz]; ``None`` for an empty window."""
        return self.ticks / self.duration_s if self.duration_s > 0 else None


class HealthWindow:
    """
    Rates over the last ``min_window_s`` or more of :class:`HealthCounters` snapshots.

    The window reaches back to the newest snapshot at least ``min_window_s`` old (the oldest
    one while there is none that old): a rate from two snapshots 0.25 s apart counts 2 or 3
    ticks of a 10 Hz loop, 8 or 12 Hz, and would call a healthy loop slow.
    """

    COUNTERS = ('ticks', 'overruns', 'refine_failures', 'fleet_rejects', 'bad_messages',
                'name_clashes')

    def __init__(self, start: HealthCounters, min_window_s: float = 1.0) -> None:
        self.min_window_s = min_window_s  # [s]
        self._history: deque[HealthCounters] = deque([start])

    def update(self, now: HealthCounters) -> WindowStats:
        """
        Return the increments over the window ending at ``now``, and keep ``now``.

        Counters that went down (a restart of the counting) count from zero, from the newest
        snapshot on.
        """
        newest = self._history[-1]
        if any(getattr(now, name) < getattr(newest, name) for name in self.COUNTERS):
            self._history = deque([newest])
        while len(self._history) > 1 and \
                now.stamp - self._history[1].stamp >= self.min_window_s:
            self._history.popleft()
        prev = self._history[0]
        self._history.append(now)

        def delta(name: str) -> int:
            a, b = getattr(prev, name), getattr(now, name)
            return b - a if b >= a else b

        return WindowStats(max(0.0, now.stamp - prev.stamp), delta('ticks'), delta('overruns'),
                           delta('refine_failures'), delta('fleet_rejects'),
                           delta('bad_messages'), delta('name_clashes'))


@dataclass(frozen=True)
class HealthSummary:
    """One robot's health, as ``/diagnostics`` shows it."""

    robot: str
    state: str  # idle / navigating / reached / stopped
    reason: str  # the node's reason for the state
    scan_age_s: float | None  # [s] since the newest valid scan; None: none yet
    odom_age_s: float | None  # [s] since the newest valid odometry; None: none yet
    window: WindowStats
    counters: HealthCounters  # the totals
    tick_ms: float = 0.0  # [ms] last tick's compute time
    tick_ms_max: float = 0.0  # [ms]
    neighbours: tuple[str, ...] = ()  # robots heard within fleet_timeout_s
    pose_source: str = 'odom'
    localization_ok: bool = True  # localized and not stale (always true for odom)
    localization_reason: str = ''  # why not
    fix_age_s: float | None = None  # [s] since the last localization fix
    # why the node holds the robot for a fault of its own (blind LiDAR, odometry jump, ...);
    # an operator's hold (pause, fleet stop, lifecycle) is not one
    faults: tuple[str, ...] = ()
    extra: tuple[tuple[str, str], ...] = field(default_factory=tuple)  # more key/values

    def key_values(self) -> list[tuple[str, str]]:
        """Return the (key, value) pairs rqt_robot_monitor lists under the robot's status."""
        w, c = self.window, self.counters
        rate = w.tick_rate_hz
        pairs = [
            ('State', self.state),
            ('Reason', self.reason),
            ('Scan age (s)', _fmt(self.scan_age_s)),
            ('Odometry age (s)', _fmt(self.odom_age_s)),
            ('Control rate (Hz)', _fmt(rate, 1, '-')),
            ('Tick time (ms)', _fmt(self.tick_ms, 1)),
            ('Tick time max (ms)', _fmt(self.tick_ms_max, 1)),
            ('Ticks', str(c.ticks)),
            ('Overruns', f'{c.overruns} ({w.overruns} in the last {w.duration_s:.1f} s)'),
            ('Refinement failures',
             f'{c.refine_failures} ({w.refine_failures} in the last {w.duration_s:.1f} s)'),
            ('Neighbours heard', str(len(self.neighbours))),
            ('Neighbours', ', '.join(self.neighbours) or '-'),
            ('Fleet-state rejects',
             f'{c.fleet_rejects} ({w.fleet_rejects} in the last {w.duration_s:.1f} s)'),
            ('Bad messages', str(c.bad_messages)),
            ('Pose source', self.pose_source),
        ]
        if self.pose_source != 'odom':
            pairs += [('Localization', 'ok' if self.localization_ok
                       else self.localization_reason or 'not localized'),
                      ('Fix age (s)', _fmt(self.fix_age_s))]
        return pairs + list(self.extra)


def fleet_rejects(refused: Mapping[str, int]) -> int:
    """
    Count the fleet-state refusals worth a warning as suspect states.

    All but :data:`ROUTINE_FLEET_REFUSALS` and ``name_clash`` (a robot's own name in use by
    another: counted in :attr:`HealthCounters.name_clashes`, a warning of its own).
    """
    return sum(n for reason, n in refused.items()
               if reason not in ROUTINE_FLEET_REFUSALS and reason != 'name_clash')


def _fmt(x: float | None, digits: int = 3, none: str = 'never') -> str:
    if x is None:
        return none
    if not math.isfinite(x):
        return str(x)
    return f'{x:.{digits}f}'


def assess(summary: HealthSummary, thresholds: HealthThresholds) -> tuple[Level, str]:
    """
    Judge a summary (see the module docstring for the levels).

    :return: (the worst level found, a message: the findings of that level joined by '; ',
        or the state when all is well).
    """
    findings: list[tuple[Level, str]] = []
    t = thresholds
    for name, age in (('scan', summary.scan_age_s), ('odometry', summary.odom_age_s)):
        if age is None:
            findings.append((Level.STALE, f'no {name} received'))
        elif age >= t.sensor_timeout_s:
            findings.append((Level.ERROR, f'{name} stale ({age:.2f} s old, '
                                          f'sensor_timeout_s {t.sensor_timeout_s:g})'))
    findings += [(Level.ERROR, reason) for reason in summary.faults]
    if not summary.localization_ok:
        reason = summary.localization_reason or 'not localized'
        waiting = reason.startswith('waiting')
        findings.append((Level.WARN if waiting else Level.ERROR, reason))
    w = summary.window
    rate = w.tick_rate_hz
    if rate is not None and w.duration_s >= 2.0 / t.control_rate_hz:
        if rate < 0.5 * t.control_rate_hz:
            findings.append((Level.ERROR, f'control rate {rate:.1f} Hz, target '
                                          f'{t.control_rate_hz:g} Hz'))
        elif rate < t.rate_warn_fraction * t.control_rate_hz:
            findings.append((Level.WARN, f'control rate {rate:.1f} Hz, target '
                                         f'{t.control_rate_hz:g} Hz'))
    if w.ticks:
        overrun = w.overruns / w.ticks
        if overrun > 0.5:
            findings.append((Level.ERROR, f'{overrun:.0%} of ticks overran the period'))
        elif overrun > t.overrun_warn_fraction:
            findings.append((Level.WARN, f'{overrun:.0%} of ticks overran the period'))
        failed = w.refine_failures / w.ticks
        if failed > t.refine_fail_warn_fraction:
            findings.append((Level.WARN, f'refinement failed in {failed:.0%} of ticks'))
    if w.fleet_rejects and w.fleet_rejects > t.fleet_reject_warn_hz * w.duration_s:
        findings.append((Level.WARN, f'{w.fleet_rejects} fleet states refused in '
                                     f'{w.duration_s:.1f} s'))
    if w.bad_messages:
        findings.append((Level.WARN, f'{w.bad_messages} bad messages'))
    if w.name_clashes:  # each of the two robots ignores the other's states
        findings.append((Level.WARN, f"{w.name_clashes} fleet states under this robot's own "
                                     f'name from elsewhere in {w.duration_s:.1f} s: another '
                                     'robot has the same name (robot names must be unique)'))
    if not findings:
        return Level.OK, summary.state
    worst = max(level for level, _ in findings)
    return worst, '; '.join(text for level, text in findings if level == worst)
