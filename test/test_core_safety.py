"""ROS-free safety checks: scan memory and blind sensor, fleet-state filter, goals, odometry."""

import math

import numpy as np
import pytest

from gnn_rl_nav.core.fleet_filter import Claim, FleetFilter, FleetFilterSettings, phantom_mask
from gnn_rl_nav.core.goal_check import (
    check_goal,
    OdometryCheck,
    OdometryLimits,
    ProgressMonitor,
)
from gnn_rl_nav.core.observation import ObservationSpec
from gnn_rl_nav.core.robot import BURGER
from gnn_rl_nav.core.scan_memory import ScanMemory, ScanMemorySettings

SPEC = ObservationSpec()
EMPTY = np.full(SPEC.beams, SPEC.range_max, dtype=np.float32)


def wall_ahead(distance: float) -> np.ndarray:
    """Beams of a robot facing a wall ``distance`` [m] ahead (beams within +-60 deg)."""
    ang = SPEC.beam_angles()
    r = np.where(np.cos(ang) > 0.5, distance / np.maximum(np.cos(ang), 1e-9), SPEC.range_max)
    return np.minimum(r, SPEC.range_max).astype(np.float32)


# -- scan memory and the blind sensor ---------------------------------------------------------
def test_scan_memory__every_return_lost_after_a_near_wall_is_a_fault_until_returns_come_back():
    mem = ScanMemory(SPEC)
    assert not mem.observe(wall_ahead(0.65), (0.0, 0.0, 0.0), 0.0).fault
    check = mem.observe(EMPTY, (0.0, 0.0, 0.0), 0.2)
    assert check.fault and '0.65' in check.reason
    assert mem.observe(EMPTY, (0.0, 0.0, 0.0), 0.4).fault  # latched while it stays blind
    assert mem.observe(EMPTY, (0.0, 0.0, 0.0), 10.0).fault  # even once the memory aged out
    assert not mem.observe(wall_ahead(0.65), (0.0, 0.0, 0.0), 10.2).fault


def test_scan_memory__off_it_remembers_nothing_and_still_latches_a_blind_sensor():
    """``scan_memory_s`` 0 (the node's default): the blind check only, no point kept."""
    mem = ScanMemory(SPEC, ScanMemorySettings(memory_s=0.0))
    assert not mem.observe(wall_ahead(0.65), (0.0, 0.0, 0.0), 0.0).fault
    assert len(mem) == 0
    filled, n = mem.fill(EMPTY, (0.3, 0.0, math.pi / 2), 0.0)  # even at the same instant
    assert n == 0 and np.array_equal(filled, EMPTY)
    check = mem.observe(EMPTY, (0.0, 0.0, 0.0), 0.2)
    assert check.fault and '0.65' in check.reason and len(mem) == 0
    assert not mem.observe(wall_ahead(0.65), (0.0, 0.0, 0.0), 0.4).fault


def test_scan_memory__empty_room_and_returns_leaving_the_range_are_not_faults():
    mem = ScanMemory(SPEC, ScanMemorySettings(require_first_return=False))
    for i in range(10):  # the middle of an empty 15 m room, from start-up
        assert not mem.observe(EMPTY, (0.02 * i, 0.0, 0.0), 0.2 * i).fault
    far = wall_ahead(SPEC.range_max - 0.05)  # a wall at the edge of the reach, driving away
    assert not mem.observe(far, (2.0, 0.0, 0.0), 3.0).fault
    assert not mem.observe(EMPTY, (1.95, 0.0, 0.0), 3.2).fault
    mem = ScanMemory(SPEC)  # the default: the same once the sensor has returned something
    assert not mem.observe(far, (2.0, 0.0, 0.0), 0.0).fault
    for i in range(5):
        assert not mem.observe(EMPTY, (1.95 - 0.02 * i, 0.0, 0.0), 0.2 * (i + 1)).fault


def test_scan_memory__a_lidar_empty_from_start_up_is_blind_until_its_first_return():
    mem = ScanMemory(SPEC)  # require_first_return: the default
    for i in range(3):  # dead, unplugged or covered before the node started
        check = mem.observe(EMPTY, (0.0, 0.0, 0.0), 0.2 * i)
        assert check.fault and 'since start-up' in check.reason, check
    assert not mem.observe(wall_ahead(3.0), (0.0, 0.0, 0.0), 0.6).fault  # it returned
    assert not mem.observe(EMPTY, (0.0, 0.0, 0.0), 0.8).fault  # 3 m: beyond fault_range
    mem.reset()  # forget everything: the sensor has to return something again
    assert mem.observe(EMPTY, (0.0, 0.0, 0.0), 1.0).fault
    # switched off while latched (a robot in the open): the next empty scan releases it
    mem.settings = ScanMemorySettings(require_first_return=False)
    check = mem.observe(EMPTY, (0.0, 0.0, 0.0), 1.2)
    assert not check.fault and check.reason == ''
    with pytest.raises(ValueError, match='require_first_return'):
        ScanMemorySettings(require_first_return='yes')


def test_scan_memory__fills_no_return_beams_with_remembered_points_in_the_odometry_frame():
    mem = ScanMemory(SPEC, ScanMemorySettings(memory_s=3.0))
    mem.observe(wall_ahead(1.0), (0.0, 0.0, 0.0), 0.0)
    # 0.3 m closer and turned a quarter left: the wall is now 0.7 m along beam -90 deg.
    filled, n = mem.fill(EMPTY, (0.3, 0.0, math.pi / 2), 0.5)
    k = 3 * SPEC.beams // 4
    assert n > 0 and filled[k] == pytest.approx(0.7, abs=0.01)
    assert filled[0] == SPEC.range_max  # nothing remembered straight ahead now
    with_return = EMPTY.copy()
    with_return[k] = 0.5  # beams with a return keep it
    assert mem.fill(with_return, (0.3, 0.0, math.pi / 2), 0.5)[0][k] == 0.5
    assert mem.fill(EMPTY, (0.3, 0.0, math.pi / 2), 3.5)[1] == 0  # aged out


def test_scan_memory__a_neighbours_returns_are_not_remembered_so_it_leaves_no_ghost():
    # A neighbour 1.0 m ahead: the scan's returns there are its body (a disc of R 0.105 m).
    ang = SPEC.beam_angles()
    scan = EMPTY.copy()
    body = np.abs(np.remainder(ang + math.pi, 2 * math.pi) - math.pi) < 0.1
    scan[body] = 1.0 - 0.105
    ghosting = ScanMemory(SPEC, ScanMemorySettings(memory_s=3.0))
    ghosting.observe(scan, (0.0, 0.0, 0.0), 0.0)
    aware = ScanMemory(SPEC, ScanMemorySettings(memory_s=3.0))
    aware.observe(scan, (0.0, 0.0, 0.0), 0.0, neighbours=[(1.0, 0.0)])
    # It drove away: the next scan has no return there. Without the fleet's state its body
    # stays as a ghost wall; with it nothing is filled in.
    assert ghosting.fill(EMPTY, (0.0, 0.0, 0.0), 0.2)[1] > 0
    assert aware.fill(EMPTY, (0.0, 0.0, 0.0), 0.2)[1] == 0 and len(aware) == 0
    # a wall beside a neighbour is still remembered
    both = np.minimum(scan, wall_ahead(2.0))
    aware.observe(both, (0.0, 0.0, 0.0), 0.3, neighbours=[(1.0, 0.0)])
    assert len(aware) > 0 and aware.fill(EMPTY, (0.0, 0.0, 0.0), 0.4)[1] > 0


def test_scan_memory__a_newer_return_beyond_a_point_clears_it_and_no_return_does_not():
    mem = ScanMemory(SPEC)
    mem.observe(wall_ahead(1.0), (0.0, 0.0, 0.0), 0.0)
    mem.observe(EMPTY, (0.0, 0.0, 0.0), 0.2)  # no return: clears nothing
    assert mem.fill(EMPTY, (0.0, 0.0, 0.0), 0.3)[0][0] == pytest.approx(1.0, abs=1e-3)
    mem.observe(wall_ahead(2.0), (0.0, 0.0, 0.0), 0.4)  # the obstacle moved away
    assert mem.fill(EMPTY, (0.0, 0.0, 0.0), 0.5)[0][0] == pytest.approx(2.0, abs=1e-3)


# -- fleet filter -----------------------------------------------------------------------------
def claim(name, x, y=0.0, stamp=0.0):
    return Claim(name, stamp, (x, y, 0.0), (0.0, 0.0), 0.0)


def test_fleet_filter__its_own_name_from_afar_is_another_robot_with_the_same_name():
    f = FleetFilter('me')  # name_clash_distance 1 m
    assert f.offer(claim('me', 3.0, stamp=10.0), 10.0) == 'own_name'  # own position unknown
    f.set_own_position((0.0, 0.0))
    assert f.offer(claim('me', 0.03, stamp=10.0), 10.0) == 'own_name'  # its echo
    assert f.last_clash is None
    assert f.offer(claim('me', 3.0, 4.0, stamp=10.1), 10.1) == 'name_clash'
    assert f.last_clash == (3.0, 4.0, 5.0)
    assert f.refused['name_clash'] == 1 and f.refused['own_name'] == 2
    assert f.neighbours((0.0, 0.0), 10.1) == []  # refused either way: never a neighbour


def test_fleet_filter__refuses_stale_future_fast_and_jumping_claims():
    f = FleetFilter('me', FleetFilterSettings(timeout_s=1.0, future_s=0.25, max_rate_hz=20.0,
                                              max_speed=0.6))
    f.set_own_position((0.0, 0.0))
    assert f.offer(claim('me', 1.0, stamp=10.0), 10.0) == 'own_name'
    assert f.offer(claim('a', 1.0, stamp=8.5), 10.0) == 'stale'
    assert f.offer(claim('a', 1.0, stamp=10.5), 10.0) == 'future'
    assert f.offer(claim('a', 1.0, stamp=10.0), 10.0) == ''
    assert f.offer(claim('r', 1.0, stamp=10.0), 10.0) == ''
    for i in range(1, 20):  # 20 a second are fine, in bursts too
        assert f.offer(claim('r', 1.0, stamp=10.0 + i * 1e-3), 10.0 + i * 1e-3) == ''
    assert f.offer(claim('r', 1.0, stamp=10.03), 10.03) == 'rate'
    assert f.offer(claim('b', 1.0, stamp=10.0), 10.0) == ''
    assert f.offer(claim('b', 1.05, stamp=10.1), 10.1) == ''  # 0.5 m/s
    assert f.offer(claim('a', 1.5, stamp=10.1), 10.1) == 'jump'  # 5 m/s
    assert f.offer(claim('a', 1.0, stamp=10.2), 10.2) == 'jump'  # dropped for timeout_s
    assert [c.name for c in f.neighbours((0.0, 0.0), 10.2)] == ['r', 'b']  # nearest first
    assert f.offer(claim('a', 1.0, stamp=11.2), 11.2) == ''
    assert f.neighbours((0.0, 0.0), 12.5) == []  # gone stale


def test_fleet_filter__a_flood_of_names_neither_grows_it_nor_crowds_out_the_nearest():
    f = FleetFilter('me', FleetFilterSettings(max_names=32, comm_radius=3.5, keep_radius=5.0))
    f.set_own_position((0.0, 0.0))
    assert f.offer(claim('real', 1.5, stamp=0.0), 0.0) == ''
    rng = np.random.default_rng(0)
    for i in range(5000):
        r = rng.uniform(2.0, 20.0)
        f.offer(claim(f'flood{i}', r, stamp=0.0), 0.0)
    assert len(f) <= 32
    assert f.neighbours((0.0, 0.0), 0.1)[0].name == 'real'


def test_fleet_filter__a_large_fleet_keeps_its_nearest_within_comm_radius():
    f = FleetFilter('me', FleetFilterSettings(max_names=64, comm_radius=3.5, keep_radius=5.0))
    f.set_own_position((0.0, 0.0))
    rng = np.random.default_rng(1)
    xy = rng.uniform(-20.0, 20.0, size=(1000, 2))
    for i, (x, y) in enumerate(xy):
        f.offer(claim(f'r{i}', x, y), 0.0)
    dist = np.hypot(xy[:, 0], xy[:, 1])
    want = [f'r{i}' for i in np.argsort(dist) if dist[i] <= 3.5]
    assert want and [c.name for c in f.neighbours((0.0, 0.0), 0.0)] == want


def test_phantom_mask__clear_line_of_sight_without_a_return_is_a_phantom_occluded_is_not():
    beams = EMPTY.copy()
    phantom = np.array([[0.4, 0.0]])
    assert phantom_mask(phantom, beams, BURGER.radius, SPEC.range_min, SPEC.range_max).all()
    seen = beams.copy()
    seen[[179, 0, 1]] = 0.3  # the neighbour's near side
    assert not phantom_mask(phantom, seen, BURGER.radius, SPEC.range_min, SPEC.range_max).any()
    through = beams.copy()
    through[np.r_[172:180, 0:9]] = 1.0  # the beams reach a wall behind where it claims to be
    assert phantom_mask(phantom, through, BURGER.radius, SPEC.range_min, SPEC.range_max).all()
    far = np.array([[2.0, 0.0]])
    wall = beams.copy()
    wall[[178, 179, 0, 1, 2]] = 1.0  # a wall in front of a neighbour 2 m away: occluded
    assert not phantom_mask(far, wall, BURGER.radius, SPEC.range_min, SPEC.range_max).any()
    out_of_reach = np.array([[3.45, 0.0]])
    assert not phantom_mask(out_of_reach, beams, BURGER.radius, SPEC.range_min,
                            SPEC.range_max).any()


# -- goals and odometry -----------------------------------------------------------------------
def test_check_goal__refuses_a_goal_beyond_max_goal_distance():
    assert check_goal((3.0, 4.0), (0.0, 0.0, 0.0), 50.0) == ''
    assert 'max_goal_distance' in check_goal((1e6, 0.0), (0.0, 0.0, 0.0), 50.0)
    assert check_goal((60.0, 0.0), (20.0, 0.0, 0.0), 50.0) == ''
    assert check_goal((math.nan, 0.0), None, 50.0)


def test_progress_monitor__says_stuck_after_the_timeout_without_progress():
    mon = ProgressMonitor(stuck_timeout_s=5.0, progress_m=0.1)
    mon.reset(0.0)
    for t in range(5):
        assert mon.update(3.0 - 0.2 * t, float(t)) == ''
    assert mon.update(2.2, 8.9) == ''
    assert 'no progress' in mon.update(2.21, 9.1)
    mon.reset(10.0)
    assert mon.update(2.2, 10.0) == ''


def test_progress_monitor__a_detour_plan_longer_than_the_straight_way_is_progress_from_its_start():
    mon = ProgressMonitor(stuck_timeout_s=5.0, progress_m=0.1)
    mon.reset(0.0)
    assert mon.update(1.0, 0.0) == ''
    mon.rebase(6.0)  # a detour starts: its plan is 6 m long
    for t in range(1, 30):  # driving along the plan is progress, however long it takes
        assert mon.update(6.0 - 0.2 * t, float(t)) == ''
    mon.rebase(0.5)  # the detour ended; the clock still runs: rebasing alone is no progress
    for t in range(30, 36):
        mon.rebase(1.0 if t % 2 else 0.5)
        last = mon.update(1.0 if t % 2 else 0.5, float(t))
    assert 'no progress' in last


def test_odometry_check__a_jump_stops_until_odometry_is_back_near_the_trusted_pose():
    odo = OdometryCheck(OdometryLimits(BURGER.max_lin_vel, BURGER.max_ang_vel))
    assert odo.update((0.0, 0.0, 0.0), 0.0) == ''
    assert odo.update((0.01, 0.0, 0.0), 0.05) == ''
    assert 'jumped' in odo.update((100.0, 0.0, 0.0), 0.1)
    assert odo.update((100.0, 0.0, 0.0), 500.0)  # a long wait does not make it plausible
    assert odo.update((0.02, 0.0, 0.0), 500.05) == ''


# -- the command gate -------------------------------------------------------------------------
def _gate(timeout=0.5):
    from gnn_rl_nav.core.command_gate import CommandGate

    sent = []
    gate = CommandGate(lambda v, w, stamp: sent.append((v, w)), BURGER.max_lin_vel,
                       BURGER.max_ang_vel, timeout)
    return gate, sent


def test_command_gate__clamps_to_the_robot_model_whatever_the_pipeline_says():
    gate, sent = _gate()
    gate.mark('scan', 0.0)
    gate.mark('odom', 0.0)
    assert gate.send(1.5, -10.0, 0.1) == (BURGER.max_lin_vel, -BURGER.max_ang_vel)
    assert gate.send(math.nan, 0.5, 0.1) == (0.0, 0.0)
    assert sent == [(BURGER.max_lin_vel, -BURGER.max_ang_vel), (0.0, 0.0)]


def test_command_gate__expired_readings_and_holds_send_zero_and_the_watchdog_stops_a_mover():
    gate, sent = _gate(timeout=0.5)
    gate.mark('scan', 0.0)
    gate.mark('odom', 0.0)
    assert gate.send(0.2, 0.0, 0.4) == (0.2, 0.0)
    assert not gate.watchdog(0.45)
    assert gate.watchdog(0.5) and sent[-1] == (0.0, 0.0)  # expired: the watchdog stops it
    assert not gate.watchdog(0.6)  # already stopped: nothing more to send
    assert gate.send(0.2, 0.0, 0.6) == (0.0, 0.0)  # a slow tick's late command goes out as 0
    gate.mark('scan', 0.6)
    gate.mark('odom', 0.6)
    assert gate.send(0.2, 0.0, 0.7) == (0.2, 0.0)
    gate.hold('blind', 'LiDAR blind')
    assert sent[-1] == (0.0, 0.0) and gate.send(0.2, 0.0, 0.7) == (0.0, 0.0)
    gate.release('blind')
    assert gate.send(0.2, 0.0, 0.7) == (0.2, 0.0)


def test_command_gate__a_bad_reading_stops_a_moving_robot_at_once_until_a_good_one():
    gate, sent = _gate(timeout=0.5)
    gate.mark('scan', 0.0)
    gate.mark('odom', 0.0)
    assert gate.send(0.2, 0.1, 0.1) == (0.2, 0.1)
    gate.invalidate('scan')  # (the watchdog need not look: the zero goes out now)
    assert sent[-1] == (0.0, 0.0) and not gate.moving
    n = len(sent)
    gate.invalidate('odom')  # standing: nothing more to send
    assert len(sent) == n
    assert gate.send(0.2, 0.0, 0.2) == (0.0, 0.0)
    assert 'no valid scan' in gate.stale(0.2)
    gate.mark('scan', 0.2)
    gate.mark('odom', 0.2)
    assert gate.send(0.2, 0.0, 0.25) == (0.2, 0.0)


def test_reading_time__uses_a_plausible_stamp_and_ignores_an_implausible_one():
    from gnn_rl_nav.core.command_gate import reading_time

    assert reading_time(100.0, 5000.0, 4999.7) == pytest.approx(99.7)
    assert reading_time(100.0, 5000.0, 0.0) == 100.0  # unset stamp
    assert reading_time(100.0, 5000.0, 5030.0) == 100.0  # a clock far ahead


def test_reading_time__before_a_simulated_clock_starts_is_the_stamp():
    from gnn_rl_nav.core.command_gate import reading_time

    # under use_sim_time the clock reads 0 until the first /clock: only the stamp says when
    assert reading_time(0.0, 0.0, 3.9, clock_started=False) == 3.9
    assert reading_time(0.0, 0.0, 0.0, clock_started=False) == 0.0  # unset: the arrival
    assert reading_time(0.0, 0.0, math.nan, clock_started=False) == 0.0


def test_command_gate__a_scan_stamped_just_before_the_first_clock_is_fresh_at_it():
    from gnn_rl_nav.core.command_gate import CommandGate

    sent = []
    gate = CommandGate(lambda v, w, stamp: sent.append((v, w)), 0.22, 2.84, 0.5)
    gate.mark('scan', 3.9)  # a scan and odometry that came before /clock started
    gate.mark('odom', 3.95)
    assert gate.stale(4.0) == []
    assert gate.send(0.2, 0.0, 4.0) == (0.2, 0.0)


def test_command_gate__a_reading_far_ahead_of_the_clock_stops_and_the_next_replaces_it():
    from gnn_rl_nav.core.command_gate import CommandGate

    sent = []
    gate = CommandGate(lambda v, w, stamp: sent.append((v, w)), 0.22, 2.84, 0.5)
    gate.mark('scan', 1e9)  # a rogue stamp before the simulated clock started
    gate.mark('odom', 4.0)
    reasons = gate.stale(4.0)
    assert len(reasons) == 1 and 'scan stamped' in reasons[0] and 'ahead' in reasons[0]
    assert gate.send(0.2, 0.0, 4.0) == (0.0, 0.0)
    gate.mark('scan', 4.05)  # a good one: fresh again, not kept stale by the rogue one
    assert gate.stale(4.1) == [] and gate.send(0.2, 0.0, 4.1) == (0.2, 0.0)
