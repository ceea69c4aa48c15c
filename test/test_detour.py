"""The detour (core/detour.py): stall, remembered wall, plan round it, carrot, leave."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gnn_rl_nav.core.detour import _astar, Detours, DetourSettings, WallMemory
from gnn_rl_nav.core.observation import ObservationSpec

SPEC = ObservationSpec()


def wall_scan(pose, x_wall: float, y_lo: float, y_hi: float) -> np.ndarray:
    """Ranges [m] of a robot at ``pose`` to the vertical wall x = x_wall, y in [y_lo, y_hi]."""
    ranges = np.full(SPEC.beams, SPEC.range_max)
    for k, a in enumerate(SPEC.beam_angles()):
        th = pose[2] + a
        c = math.cos(th)
        if abs(c) < 1e-9:
            continue
        t = (x_wall - pose[0]) / c
        y = pose[1] + t * math.sin(th)
        if 0 < t < SPEC.range_max and y_lo <= y <= y_hi and t >= SPEC.range_min:
            ranges[k] = t
    return ranges


def step(det: Detours, now: float, pose, scan, goal, others=()):
    return det.goal_of(now, pose, scan, goal, others)


def test_a_robot_stalled_at_a_wall_detours_toward_its_open_end():
    det = Detours(1, DetourSettings(stall_s=2.0), SPEC)
    pose, goal = (0.0, 0.0, 0.0), (3.0, 0.0)
    scan = wall_scan(pose, 0.6, -4.0, 1.2)  # the wall's open end is at y = 1.2 (to the left)
    for t in np.arange(0.0, 2.0, 0.1):  # not stalled yet: the goal itself
        target, active = step(det, float(t), pose, scan, goal)
        assert not active and target == goal
    target, active = step(det, 2.2, pose, scan, goal)
    assert active and det.detours == 1
    direction = math.atan2(target[1], target[0])
    assert 0.3 < direction < math.pi / 2  # round the top end, not into the wall (0) or down
    # the goal given is at the plan's length: longer than the straight 3 m
    assert math.hypot(*target) > 3.0 + 0.5


def test_a_stall_in_a_crowd_without_a_wall_changes_nothing():
    det = Detours(1, DetourSettings(stall_s=1.0), SPEC)
    pose, goal = (0.0, 0.0, 0.0), (3.0, 0.0)
    others = [(0.5, 0.0), (0.4, 0.4), (0.4, -0.4)]
    scan = np.full(SPEC.beams, SPEC.range_max)
    for k, a in enumerate(SPEC.beam_angles()):  # the neighbours' bodies in the scan
        for ox, oy in others:
            if abs(math.remainder(a - math.atan2(oy, ox), 2 * math.pi)) < 0.2:
                scan[k] = min(scan[k], math.hypot(ox, oy) - 0.1)
    for t in np.arange(0.0, 5.0, 0.1):
        target, active = step(det, float(t), pose, scan, goal, others)
        assert not active and target == goal
    assert det.detours == 0
    assert not (det.memory[0].hit > -np.inf).any()  # their bodies were not remembered


def test_the_detour_ends_when_a_newer_scan_sees_through_the_wall():
    det = Detours(1, DetourSettings(stall_s=1.0), SPEC)
    pose, goal = (0.0, 0.0, 0.0), (3.0, 0.0)
    scan = wall_scan(pose, 0.6, -4.0, 1.2)
    for t in np.arange(0.0, 1.3, 0.1):
        _, active = step(det, float(t), pose, scan, goal)
    assert active
    # a scan 0.05 s later still shows the wall: still detouring
    _, active = step(det, 1.35, pose, scan, goal)
    assert active
    empty = np.full(SPEC.beams, SPEC.range_max)  # it was a robot or a person: gone now
    target, active = step(det, 1.4, pose, empty, goal)
    assert not active and target == goal
    mem = det.memory[0]
    rows, cols = np.nonzero(mem.occupied(1.4))
    left = np.linalg.norm(mem.centre(rows, cols), axis=-1)
    assert len(left) and (left > SPEC.range_max - 0.3 - 0.15).all()  # only the unseen far end


def test_remembered_cells_out_of_the_scans_reach_are_forgotten_after_memory_s():
    s = DetourSettings(memory_s=2.0)
    mem = WallMemory(s, np.zeros(2), np.array((3.0, 0.0)))
    mem.add(0.0, np.array([[1.0, 0.0]]), np.zeros((0, 2)))
    far = np.array([6.0, 0.0])  # the robot moved 5 m away: the cell is out of its scan's reach
    assert mem.clear_seen_through(1.0, far, 0.0, np.full(SPEC.beams, SPEC.range_max), SPEC) == 0
    assert mem.occupied(1.9).any() and not mem.occupied(2.1).any()


def test_a_new_goal_or_a_clock_going_back_forgets_the_state():
    det = Detours(1, DetourSettings(stall_s=1.0), SPEC)
    pose = (0.0, 0.0, 0.0)
    scan = wall_scan(pose, 0.6, -4.0, 1.2)
    for t in np.arange(0.0, 1.3, 0.1):
        _, active = step(det, float(t), pose, scan, (3.0, 0.0))
    assert active
    target, active = step(det, 1.4, pose, scan, (3.0, 0.5))
    assert not active and target == (3.0, 0.5) and not det.memory.get(0)
    for t in np.arange(1.5, 2.8, 0.1):
        _, active = step(det, float(t), pose, scan, (3.0, 0.5))
    assert active
    _, active = step(det, 0.0, pose, scan, (3.0, 0.5))  # a new episode on the same goal
    assert not active


def test_a_goal_walled_in_as_far_as_the_robot_knows_gives_no_detour():
    s = DetourSettings(stall_s=1.0)
    det = Detours(1, s, SPEC)
    pose, goal = (0.0, 0.0, 0.0), (1.2, 0.0)
    mem = det.memory[0] = WallMemory(s, np.zeros(2), np.array(goal))
    ring = np.linspace(0, 2 * math.pi, 400)
    mem.add(0.0, np.stack((1.2 + 0.6 * np.cos(ring), 0.6 * np.sin(ring)), -1), np.zeros((0, 2)))
    scan = np.full(SPEC.beams, SPEC.range_max)
    det.goal[0] = goal
    det.t_ref[0] = det.last_t[0] = 0.0
    target, active = step(det, 1.5, pose, scan, goal)
    assert not active and target == goal


def test_astar_finds_the_gap_and_keeps_off_blocked_cells():
    free = np.ones((20, 20), dtype=bool)
    free[10, :] = False
    free[10, 17] = True  # one gap
    path = _astar(free, 2, 2, 18, 2, 10_000)
    assert path is not None and (10, 17) in path
    assert all(free[r, c] for r, c in path)
    free[10, 17] = False
    assert _astar(free, 2, 2, 18, 2, 10_000) is None


@pytest.mark.parametrize('name,value', [('stall_s', 0.0), ('cell', -1.0), ('clearance', -0.1),
                                        ('memory_s', math.nan), ('max_cells', 4)])
def test_bad_detour_settings_are_refused_with_the_name(name, value):
    with pytest.raises(ValueError, match=name):
        DetourSettings(**{name: value})


@pytest.mark.parametrize('x_wall', [0.3, 0.35, 0.4])
def test_a_robot_stalled_right_at_the_wall_is_not_planned_through_it(x_wall):
    det = Detours(1, DetourSettings(stall_s=1.0), SPEC)
    pose, goal = (0.0, 0.0, 0.0), (3.0, 0.0)
    scan = wall_scan(pose, x_wall, -4.0, 1.2)
    for t in np.arange(0.0, 1.3, 0.1):
        target, active = step(det, float(t), pose, scan, goal)
    assert active
    assert 0.3 < math.atan2(target[1], target[0]) < math.pi / 2 + 0.3
    path = det.paths[0]
    mem = det.memory[0]
    row, col, inside = mem.cell_of(path)
    assert not mem.occupied(1.2)[row[inside], col[inside]].any()
    assert (path[:, 0] < x_wall).any() and path[-1, 0] > x_wall
    crossing = path[np.flatnonzero(np.diff(np.sign(path[:, 0] - x_wall)))[0]]
    assert crossing[1] > 1.2, "it crosses the wall line beyond the wall's end"


def test_a_hold_is_not_a_stall():
    det = Detours(1, DetourSettings(stall_s=1.0), SPEC)
    pose, goal = (0.0, 0.0, 0.0), (3.0, 0.0)
    scan = wall_scan(pose, 0.6, -4.0, 1.2)
    step(det, 0.0, pose, scan, goal)
    det.hold(5.0)  # paused from 0 to 5 s
    _, active = step(det, 5.1, pose, scan, goal)
    assert not active
    _, active = step(det, 6.2, pose, scan, goal)
    assert active


def test_a_detour_keeps_to_the_side_it_took_as_more_of_the_wall_comes_into_sight():
    # Heading up (+y) along a wall x = 0.4 whose seen part is a bit longer downward: the plan
    # keeps to the upper end the robot heads to; with the side cost off it takes the lower one.
    goal = (3.0, 0.0)
    for cost, upward in ((1.5, True), (1.0, False)):
        det = Detours(1, DetourSettings(stall_s=1.0, other_side_cost=cost), SPEC)
        pose = (0.0, 0.0, math.pi / 2)
        scan = wall_scan(pose, 0.4, -1.4, 1.7)
        for t in np.arange(0.0, 1.3, 0.1):
            target, active = step(det, float(t), pose, scan, goal)
        assert active
        assert (target[1] > 0) == upward, (cost, target)


def test_the_single_row_entry_decides_as_the_batched_one():
    """goal_of's shortcut (no stall, no detour; a remembered wall) keeps goals()'s state."""
    settings = DetourSettings(stall_s=1.0)
    one, batched = Detours(1, settings, SPEC), Detours(1, settings, SPEC)
    rng = np.random.default_rng(3)
    goal, x, remembered = (3.0, 0.0), 0.0, 0
    for k in range(170):
        t = 0.1 * k if k != 80 else 0.5  # the clock goes back once
        if k == 60:
            goal = (3.0, 2.0)  # a new goal
        x = min(x + (0.05 if k < 20 or k > 90 else 0.0), 0.3)  # drives, stalls, drives
        pose = (x, 0.01 * rng.standard_normal(), 0.0)
        # the wall goes at step 120: the detour ends, the memory stays (and is seen through)
        scan = wall_scan(pose, 0.6, -4.0, 1.2 if k < 120 else -5.0)
        vel, age = (0.05 * (k % 3), 0.1 * (k % 2)), 0.02 * (k % 4)  # the scan placed at its time
        got = one.goal_of(t, pose, scan, goal, [(2.0, 2.0)], vel, age)
        want, active = batched.goals(
            np.zeros(1, dtype=np.int64), np.array([t]), np.array([pose]), scan[None],
            np.array([goal]), np.array([[(2.0, 2.0)]]), np.ones((1, 1), dtype=bool),
            np.array([vel]), np.array([age]))
        assert got == ((float(want[0, 0]), float(want[0, 1])), bool(active[0])), k
        for name in ('goal', 'ref', 't_ref', 'last_t', 'active', 't_scan'):
            np.testing.assert_allclose(getattr(one, name), getattr(batched, name),
                                       rtol=0, atol=1e-12, err_msg=f'{name} at step {k}')
        assert one.memory.keys() == batched.memory.keys(), k
        for r, mem in one.memory.items():  # the walls remembered, cell by cell
            assert np.array_equal(mem.hit, batched.memory[r].hit), k
            remembered += not one.active[0]
    assert one.detours == batched.detours >= 1
    assert remembered > 20  # the shortcut took scans into a wall memory
