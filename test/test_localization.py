"""The ROS-free pose estimator: drifting odometry corrected by sparse, late fixes."""

from __future__ import annotations

import math
import random

import pytest

from gnn_rl_nav.core.localization import (
    compose,
    FixOutcome,
    interpolate,
    inverse,
    LocalizationSettings,
    PoseEstimator,
    PoseFix,
    wrap,
)

DT = 0.01  # [s] truth integration step
ODOM_EVERY = 4  # odometry every 4 steps: 25 Hz
SCALE_BIAS = 1.02  # the odometry reads 2 % more distance than driven
YAW_RATE_BIAS = 0.03  # [rad/s] the odometry turns this much more than the robot


def _drive_plan(duration: float) -> list[tuple[float, float]]:
    """(v [m/s], w [rad/s]) per truth step: straights, arcs both ways, a turn in place."""
    pattern = [(0.20, 0.0, 4.0), (0.18, 0.4, 5.0), (0.22, 0.0, 3.0), (0.0, 1.0, 2.0),
               (0.15, -0.5, 6.0), (0.22, 0.1, 4.0)]
    plan: list[tuple[float, float]] = []
    while len(plan) * DT < duration:
        for v, w, seconds in pattern:
            plan += [(v, w)] * round(seconds / DT)
    return plan[:round(duration / DT)]


def _step(pose, v, w, dt):
    """Integrate a unicycle exactly over dt (arc)."""
    x, y, th = pose
    if abs(w) < 1e-9:
        return (x + v * dt * math.cos(th), y + v * dt * math.sin(th), th)
    th2 = th + w * dt
    return (x + v / w * (math.sin(th2) - math.sin(th)),
            y - v / w * (math.cos(th2) - math.cos(th)), wrap(th2))


def _simulate(duration=60.0, seed=3, start=(1.0, -2.0, 0.7)):
    """Truth and biased odometry (odom frame starts at the origin) at every truth step."""
    truth, odom = [start], [(0.0, 0.0, 0.0)]
    for v, w in _drive_plan(duration):
        truth.append(_step(truth[-1], v, w, DT))
        odom.append(_step(odom[-1], SCALE_BIAS * v, w + YAW_RATE_BIAS, DT))
    return truth, odom


def _error(a, b) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _run(estimator: PoseEstimator, truth, odom, fixes: bool, seed: int = 7,
         noise_xy: float = 0.01, noise_yaw: float = 0.01):
    """
    Play the odometry at 25 Hz and, with ``fixes``, fixes at 1-2 Hz delivered 0.1-0.3 s late.

    :return: (largest position error [m] after the first fix, largest heading error [rad],
        fixes applied, the final position error [m]).
    """
    rng = random.Random(seed)
    pending: list[tuple[float, PoseFix]] = []  # (delivery time, fix)
    next_fix = 0.5
    worst = worst_yaw = 0.0
    applied = 0
    err = 0.0
    for i in range(len(truth)):
        t = i * DT
        if fixes and t >= next_fix - 1e-9:
            x, y, yaw = truth[i]
            pose = (x + rng.gauss(0, noise_xy), y + rng.gauss(0, noise_xy),
                    yaw + rng.gauss(0, noise_yaw))
            fix = PoseFix(t, pose, (noise_xy ** 2, noise_xy ** 2), noise_yaw ** 2)
            pending.append((t + rng.uniform(0.1, 0.3), fix))
            next_fix = t + rng.uniform(0.5, 1.0)
        if i % ODOM_EVERY:
            continue
        estimator.add_odometry(t, odom[i])
        for delivery, fix in [p for p in pending if p[0] <= t]:
            pending.remove((delivery, fix))
            assert estimator.add_fix(fix).applied
            applied += 1
        est = estimator.pose()
        if est is None:
            continue
        err = _error(est, truth[i])
        if applied or not fixes:
            worst = max(worst, err)
            worst_yaw = max(worst_yaw, abs(wrap(est[2] - truth[i][2])))
    return worst, worst_yaw, applied, err


def test_localization__late_sparse_fixes_keep_the_pose_within_5_cm_of_the_truth():
    truth, odom = _simulate()
    fused = PoseEstimator(LocalizationSettings(pose_source='localization'))
    worst, worst_yaw, applied, _ = _run(fused, truth, odom, fixes=True)
    assert applied >= 60  # 60 s at 1-2 Hz
    assert worst < 0.05, f'position error up to {worst:.3f} m with fixes'
    # Heading: the yaw-rate bias over the longest gap (1 s + 0.3 s late) plus 3 sigma of a
    # fix's heading noise: 0.03 * 1.3 + 0.03 = 0.069 rad.
    assert worst_yaw < 0.08, f'heading error up to {worst_yaw:.3f} rad with fixes'
    assert not fused.status().stale


def test_localization__odometry_alone_drifts_well_beyond_5_cm():
    truth, odom = _simulate()
    # The hand-measured initial pose is exact: all the error is the odometry's drift.
    alone = PoseEstimator(LocalizationSettings(pose_source='odom'), initial_pose=truth[0])
    worst, _, _, final = _run(alone, truth, odom, fixes=False)
    assert worst > 0.5 and final > 0.05, (worst, final)


def test_localization__every_fix_replacing_the_estimate_also_stays_within_5_cm():
    truth, odom = _simulate(duration=30.0)
    est = PoseEstimator(LocalizationSettings(pose_source='localization',
                                             use_fix_covariance=False))
    worst, _, applied, _ = _run(est, truth, odom, fixes=True)
    assert applied >= 30 and worst < 0.05, worst


def _straight(est: PoseEstimator, until: float, v: float = 0.2, rate: float = 25.0,
              t0: float = 0.0, x0: float = 0.0):
    """Odometry of a straight drive along odom x at v [m/s] from t0 to ``until`` [s]."""
    n = round((until - t0) * rate)
    for k in range(n + 1):
        t = t0 + k / rate
        est.add_odometry(t, (x0 + v * (t - t0), 0.0, 0.0))


def test_localization__a_late_fix_is_placed_at_its_stamp_not_at_arrival():
    est = PoseEstimator(LocalizationSettings(pose_source='localization'))
    _straight(est, 2.0)  # odom x = 0.2 t; the world is the odom frame shifted by (5, 1)
    stamp = 1.7  # 0.3 s late: the robot has driven 6 cm since
    result = est.add_fix(PoseFix(stamp, (5.0 + 0.2 * stamp, 1.0, 0.0)))
    assert result.applied
    x, y, yaw = est.pose()
    assert x == pytest.approx(5.0 + 0.2 * 2.0, abs=1e-9)
    assert y == pytest.approx(1.0, abs=1e-9) and yaw == pytest.approx(0.0, abs=1e-9)
    assert est.correction == pytest.approx((5.0, 1.0, 0.0), abs=1e-9)


def test_localization__interpolates_between_odometry_readings_and_wraps_yaw():
    mid = interpolate((0.0, 0.0, 3.1), (1.0, 2.0, -3.1), 0.5)  # the short way, through pi
    assert mid[:2] == pytest.approx((0.5, 1.0)) and abs(wrap(mid[2] - math.pi)) < 1e-9
    a = (1.0, 2.0, 0.5)
    assert compose(a, inverse(a)) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    est = PoseEstimator(LocalizationSettings(pose_source='localization'))
    est.add_odometry(0.0, (0.0, 0.0, 0.0))
    est.add_odometry(1.0, (0.4, 0.0, 0.0))
    assert est.add_fix(PoseFix(0.25, (10.1, 0.0, 0.0))).applied  # odom 0.1 at 0.25 s
    assert est.pose() == pytest.approx((10.4, 0.0, 0.0), abs=1e-9)


def test_localization__a_fix_older_than_the_history_is_refused_with_its_age():
    est = PoseEstimator(LocalizationSettings(pose_source='localization', history_s=1.0),
                        initial_pose=(1.0, 1.0, 0.0))
    _straight(est, 4.0)
    before = est.pose()
    result = est.add_fix(PoseFix(2.0, (0.0, 0.0, 0.0)))
    assert result.outcome is FixOutcome.TOO_OLD and not result.applied
    assert '2.000 s old' in result.reason and 'history_s 1' in result.reason
    assert est.pose() == before and est.rejected == 1 and est.fixes == 0


def test_localization__an_out_of_order_fix_is_refused_and_changes_nothing():
    est = PoseEstimator(LocalizationSettings(pose_source='localization'))
    _straight(est, 3.0)
    assert est.add_fix(PoseFix(2.5, (0.5, 0.0, 0.0))).applied
    before = est.pose()
    late = est.add_fix(PoseFix(2.4, (9.0, 9.0, 1.0)))  # older than the applied one
    assert late.outcome is FixOutcome.OUT_OF_ORDER and 'before the last applied' in late.reason
    assert est.pose() == before
    assert est.add_fix(PoseFix(2.9, (0.58, 0.0, 0.0))).applied  # newer ones still apply


def test_localization__a_fix_far_ahead_of_the_odometry_or_not_finite_is_refused():
    est = PoseEstimator(LocalizationSettings(pose_source='localization', max_fix_ahead_s=0.1,
                                             max_fix_wait_s=0.4))
    assert est.add_fix(PoseFix(0.0, (0.0, 0.0, 0.0))).outcome is FixOutcome.NO_ODOMETRY
    _straight(est, 1.0)
    far = est.add_fix(PoseFix(1.5, (0.0, 0.0, 0.0)))
    assert far.outcome is FixOutcome.AHEAD and 'max_fix_wait_s 0.4' in far.reason
    assert est.add_fix(PoseFix(0.5, (math.nan, 0.0, 0.0))).outcome is FixOutcome.INVALID
    assert est.add_fix(PoseFix(0.5, (0.0, 0.0, 0.0), (-1.0, 0.0))).outcome is FixOutcome.INVALID
    assert est.pose() is None and est.rejected == 4
    assert est.add_fix(PoseFix(1.05, (0.2, 0.0, 0.0))).applied  # within max_fix_ahead_s


def test_localization__a_fix_ahead_of_late_odometry_is_held_and_placed_when_it_arrives():
    est = PoseEstimator(LocalizationSettings(pose_source='localization', max_fix_wait_s=1.0))
    _straight(est, 1.0)  # the odometry of 1.0 - 1.6 s comes late
    held = est.add_fix(PoseFix(1.5, (5.3, 1.0, 0.0)))  # odom x is 0.3 at 1.5 s
    assert held.outcome is FixOutcome.HELD and not held.applied and est.pose() is None
    _straight(est, 1.48, t0=1.04, x0=0.208)
    assert est.pose() is None  # not there yet
    _straight(est, 1.6, t0=1.52, x0=0.304)
    assert est.fixes == 1 and est.rejected == 0
    assert est.pose() == pytest.approx((5.32, 1.0, 0.0), abs=1e-9)
    # A newer held fix replaces an older one; only the newer is applied.
    est.add_fix(PoseFix(1.9, (0.0, 0.0, 0.0)))
    est.add_fix(PoseFix(2.0, (5.4, 1.1, 0.0)))
    _straight(est, 2.0, t0=1.64, x0=0.328)
    assert est.fixes == 2 and est.rejected == 1
    assert est.pose() == pytest.approx((5.4, 1.1, 0.0), abs=1e-9)


def test_localization__an_odometry_reset_keeps_the_world_pose_and_refuses_older_fixes():
    est = PoseEstimator(LocalizationSettings(pose_source='localization', odom_jump_m=0.5))
    _straight(est, 3.0)  # odom x reaches 0.6
    assert est.add_fix(PoseFix(3.0, (3.6, 1.0, 0.0))).applied
    # The driver restarts: odometry starts again at the origin, 0.1 s later.
    assert est.add_odometry(3.1, (0.0, 0.0, 0.0)) is False
    assert est.odom_resets == 1 and 'jumped 0.60 m' in est.last_reset_reason
    assert est.pose() == pytest.approx((3.6, 1.0, 0.0), abs=1e-9)
    _straight(est, 4.1, t0=3.1)  # drives on 0.2 m in the new odom frame
    assert est.pose() == pytest.approx((3.8, 1.0, 0.0), abs=1e-9)
    assert est.add_fix(PoseFix(3.05, (0.0, 0.0, 0.0))).outcome is FixOutcome.TOO_OLD
    assert est.add_fix(PoseFix(4.0, (3.78, 1.01, 0.0))).applied


def test_localization__odometry_stamps_going_back_are_a_reset_too():
    est = PoseEstimator(LocalizationSettings(pose_source='odom'), initial_pose=(1.0, 0.0, 0.0))
    _straight(est, 5.0)  # a bag loops: stamps start over, odometry too
    assert est.pose() == pytest.approx((2.0, 0.0, 0.0))
    assert est.add_odometry(0.0, (0.0, 0.0, 0.0)) is False
    assert 'went back' in est.last_reset_reason
    assert est.pose() == pytest.approx((2.0, 0.0, 0.0))
    assert est.add_fix(PoseFix(0.0, (2.5, 0.0, 0.0))).applied  # fixes of the new timeline


def test_localization__stale_after_fix_timeout_of_motion_but_not_while_standing():
    s = LocalizationSettings(pose_source='localization', fix_timeout_s=2.0,
                             max_dead_reckoning_m=10.0)
    est = PoseEstimator(s)
    assert not est.status().localized
    assert 'waiting for the first localization fix' in est.status().reason
    for k in range(26):  # stands 1 s, gets a fix, then stands another 10 s: not stale
        est.add_odometry(k / 25, (0.0, 0.0, 0.0))
    assert est.add_fix(PoseFix(1.0, (0.0, 0.0, 0.0))).applied
    for k in range(250):
        est.add_odometry(1.0 + (k + 1) / 25, (0.0, 0.0, 0.0))
    status = est.status()
    assert status.localized and not status.stale and status.fix_age_s == pytest.approx(10.0)
    _straight(est, 12.88, t0=11.0)  # moving (past 1 cm) from 11.08 s: 1.8 s, still fresh
    assert not est.status().stale
    _straight(est, 13.2, t0=12.88, x0=0.2 * 1.88)
    status = est.status()
    assert status.stale and 'no fix for 2.1 s of motion' in status.reason
    assert est.odom_resets == 0
    assert est.add_fix(PoseFix(13.1, (0.42, 0.0, 0.0))).applied
    assert not est.status().stale


def test_localization__stale_after_max_dead_reckoning_m():
    s = LocalizationSettings(pose_source='localization', fix_timeout_s=100.0,
                             max_dead_reckoning_m=1.0)
    est = PoseEstimator(s)
    _straight(est, 1.0)
    assert est.add_fix(PoseFix(1.0, (0.2, 0.0, 0.0))).applied
    _straight(est, 6.0, t0=1.0, x0=0.2)  # 1.0 m since the fix
    assert not est.status().stale
    _straight(est, 6.2, t0=6.0, x0=1.2)
    status = est.status()
    assert status.stale and 'm dead-reckoned' in status.reason
    assert status.dead_reckoned_m == pytest.approx(1.04)


def test_localization__odom_source_is_never_stale_and_initialpose_replaces_initial_pose():
    est = PoseEstimator(LocalizationSettings(pose_source='odom'), initial_pose=(0.0, 0.0, 0.0))
    _straight(est, 30.0)  # 6 m without a fix
    assert not est.status().stale and est.pose() == pytest.approx((6.0, 0.0, 0.0))
    # RViz's 2D Pose Estimate: the robot is at (2, 3) heading +y, whatever the stamp says.
    result = est.set_pose((2.0, 3.0, math.pi / 2), stamp=0.0)
    assert result.applied
    assert est.pose() == pytest.approx((2.0, 3.0, math.pi / 2))
    _straight(est, 31.0, t0=30.0, x0=6.0)  # 0.2 m forward = +y in the world
    assert est.pose() == pytest.approx((2.0, 3.2, math.pi / 2), abs=1e-9)


def test_localization__initialpose_localizes_before_any_fix():
    est = PoseEstimator(LocalizationSettings(pose_source='localization'))
    assert est.set_pose((1.0, 1.0, 0.0)).outcome is FixOutcome.NO_ODOMETRY
    _straight(est, 1.0)
    assert est.pose() is None
    assert est.set_pose((1.0, 1.0, 0.0), stamp=0.5).applied  # placed at 0.5 s: odom 0.1
    assert est.pose() == pytest.approx((1.1, 1.0, 0.0), abs=1e-9)
    assert est.status().localized and not est.status().stale


def test_localization__a_loose_fix_moves_a_tight_estimate_only_partly():
    est = PoseEstimator(LocalizationSettings(pose_source='localization'))
    _straight(est, 1.0)
    assert est.add_fix(PoseFix(1.0, (0.2, 0.0, 0.0), (1e-4, 1e-4), 1e-4)).applied
    _straight(est, 1.2, t0=1.0, x0=0.2)
    # 4 cm driven: prior sd 1 cm + 5 % of 4 cm; a fix 10 cm off with sd 10 cm barely moves it.
    assert est.add_fix(PoseFix(1.2, (0.24, 0.10, 0.0), (1e-2, 1e-2), 1e-4)).applied
    assert 0.0 < est.pose()[1] < 0.02
    # An exact fix (variance 0) is taken as is.
    assert est.add_fix(PoseFix(1.2, (0.24, 0.10, 0.0))).applied
    assert est.pose()[1] == pytest.approx(0.10)


@pytest.mark.parametrize('field, value', [('pose_source', 'gps'), ('history_s', 0.0),
                                          ('fix_timeout_s', -1.0), ('odom_jump_m', math.nan),
                                          ('max_dead_reckoning_m', True)])
def test_localization__settings_refuse_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        LocalizationSettings(**{field: value})


def test_localization__refuses_a_non_finite_odometry_reading():
    est = PoseEstimator(LocalizationSettings())
    with pytest.raises(ValueError, match='non-finite odometry'):
        est.add_odometry(0.0, (math.inf, 0.0, 0.0))
    with pytest.raises(ValueError, match='stamp'):
        est.add_odometry(math.nan, (0.0, 0.0, 0.0))
