"""Dynamics, Eq. 6 collisions, arrivals, timeouts and the bookkeeping of the batched world."""

import math
import sys

import pytest
import torch

from gnn_rl_nav.sim.world import (
    ACTIVE,
    BatchedWorld,
    COLLIDED,
    LidarSpec,
    REACHED,
    RobotSpec,
    Scenario,
    TIMEOUT,
)

R = RobotSpec().radius


def hand_scenario(robots, goals, size=(10.0, 10.0), circles=(), boxes=(), max_steps=100):
    """One world; robots as (x, y, yaw) tuples."""
    n = len(robots)
    return Scenario(
        name='hand',
        map_size=torch.tensor([size]),
        start=torch.tensor([robots], dtype=torch.float32),
        goal=torch.tensor([goals], dtype=torch.float32).view(1, n, 2),
        circles=torch.tensor([list(circles)], dtype=torch.float32).view(1, -1, 3),
        circle_mask=torch.ones((1, len(circles)), dtype=torch.bool),
        boxes=torch.tensor([list(boxes)], dtype=torch.float32).view(1, -1, 4),
        box_mask=torch.ones((1, len(boxes)), dtype=torch.bool),
        max_steps=max_steps,
    )


def drive(world, v=0.22, w=0.0, steps=1):
    cmd = torch.zeros((world.batch, world.num_robots, 2), dtype=world.dtype)
    cmd[..., 0], cmd[..., 1] = v, w
    out = None
    for _ in range(steps):
        out = world.step(cmd)
    return out


def test_step__integrates_the_unicycle_arc_exactly():
    world = BatchedWorld(hand_scenario([(5.0, 5.0, 0.0)], [(9.0, 9.0)]), dtype=torch.float64)
    v, w = 0.2, 1.0
    drive(world, v, w, steps=10)  # 1 s on a circle of radius v / w
    x = 5.0 + v / w * math.sin(w * 1.0)
    y = 5.0 + v / w * (1.0 - math.cos(w * 1.0))
    assert world.pos[0, 0].tolist() == pytest.approx([x, y], abs=1e-9)
    assert world.yaw[0, 0].item() == pytest.approx(1.0)
    chord = 2 * v / w * math.sin(w * 0.1 / 2)
    assert world.path_length[0, 0].item() == pytest.approx(10 * chord)


def test_step__clips_commands_and_never_reverses():
    world = BatchedWorld(hand_scenario([(5.0, 5.0, 0.0), (2.0, 2.0, 0.0)], [(9, 9), (8, 8)]))
    world.step(torch.tensor([[[1.0, 10.0], [-0.5, -10.0]]]))
    spec = world.robot
    expected = [spec.max_lin_vel, spec.max_ang_vel, 0.0, -spec.max_ang_vel]
    assert world.vel[0].flatten().tolist() == pytest.approx(expected)
    assert world.pos[0, 1].tolist() == pytest.approx([2.0, 2.0])
    world.step(torch.tensor([[[float('nan'), 0.0], [0.1, float('nan')]]]))
    assert torch.isfinite(world.pos).all() and torch.isfinite(world.yaw).all()


def test_step__robots_closer_than_two_radii_collide_and_stop():
    # Two robots 0.4 m apart driving at each other close 0.044 m per step.
    sc = hand_scenario([(4.8, 5.0, 0.0), (5.2, 5.0, math.pi)], [(9, 5), (1, 5)])
    world = BatchedWorld(sc)
    for _ in range(10):
        out = drive(world)
        if out['newly_collided'].any():
            break
    assert out['newly_collided'][0].tolist() == [True, True]
    gap = torch.linalg.vector_norm(world.pos[0, 0] - world.pos[0, 1]).item()
    assert 2 * R - 0.045 <= gap < 2 * R
    assert world.status[0].tolist() == [COLLIDED, COLLIDED]
    frozen = world.pos.clone()
    drive(world, steps=3)
    assert torch.equal(world.pos, frozen)
    assert (world.vel == 0).all()
    assert world.done().tolist() == [True]


def test_step__collision_with_wall_box_and_circle_at_the_robot_radius():
    for obstacle in ('wall', 'box', 'circle'):
        sc = hand_scenario(
            [(1.0, 5.0, 0.0)],
            [(9.0, 5.0)],
            size=(1.5, 10.0) if obstacle == 'wall' else (10.0, 10.0),
            boxes=[(1.6, 4.0, 2.0, 6.0)] if obstacle == 'box' else (),
            circles=[(1.9, 5.0, 0.3)] if obstacle == 'circle' else (),
        )
        world = BatchedWorld(sc)
        steps = 0
        while world.status[0, 0] == ACTIVE and steps < 100:
            drive(world)
            steps += 1
        assert world.status[0, 0] == COLLIDED, obstacle
        clearance = world.obstacle_distance()[0, 0].item()
        assert R - 0.023 < clearance < R, obstacle
        assert world.steps_to_finish[0, 0] == steps


def test_step__collided_robot_stays_an_obstacle_for_the_others():
    # Robot 1 is parked against a box (collided); robot 0 drives into it from behind.
    sc = hand_scenario(
        [(3.0, 5.0, 0.0), (5.0, 5.0, 0.0)], [(9, 5), (9, 5)], boxes=[(5.1, 4.0, 6.0, 6.0)]
    )
    world = BatchedWorld(sc)
    out = drive(world, 0.0)
    assert out['newly_collided'][0].tolist() == [False, True]
    hit_at = None
    for i in range(200):
        cmd = torch.tensor([[[0.22, 0.0], [0.0, 0.0]]])
        out = world.step(cmd)
        if out['newly_collided'][0, 0]:
            hit_at = i
            break
    assert hit_at is not None
    assert world.status[0].tolist() == [COLLIDED, COLLIDED]
    assert torch.linalg.vector_norm(world.pos[0, 0] - world.pos[0, 1]) < 2 * R


def test_step__arrival_within_tolerance_stops_the_robot_and_it_blocks_others():
    sc = hand_scenario([(5.0, 5.0, 0.0), (3.0, 5.0, 0.0)], [(6.0, 5.0), (9.0, 5.0)], max_steps=999)
    world = BatchedWorld(sc)
    reached_at = None
    for i in range(1, 100):
        out = world.step(torch.tensor([[[0.22, 0.0], [0.0, 0.0]]]))
        if out['newly_reached'][0, 0]:
            reached_at = i
            break
    assert world.status[0, 0] == REACHED
    assert world.goal_distance()[0, 0] < 0.2
    assert world.goal_distance()[0, 0] > 0.2 - 0.023
    assert world.steps_to_finish[0].tolist() == [reached_at, -1]
    parked = world.pos[0, 0].clone()
    # Robot 1 now drives into the parked robot 0 and collides; robot 0 stays REACHED.
    for _ in range(200):
        out = world.step(torch.tensor([[[0.22, 0.0], [0.22, 0.0]]]))
        if out['newly_collided'][0, 1]:
            break
    assert world.status[0].tolist() == [REACHED, COLLIDED]
    assert torch.equal(world.pos[0, 0], parked)


def test_step__timeout_after_max_steps_and_counters_freeze():
    sc = hand_scenario([(5.0, 5.0, 0.0), (2.0, 2.0, 0.0)], [(9, 9), (2.05, 2.0)], max_steps=5)
    world = BatchedWorld(sc)
    outs = [drive(world, 0.0) for _ in range(5)]
    assert outs[0]['newly_reached'][0].tolist() == [False, True]
    assert not any(o['newly_timeout'].any() for o in outs[:4])
    assert outs[4]['newly_timeout'][0].tolist() == [True, False]
    assert world.status[0].tolist() == [TIMEOUT, REACHED]
    assert world.steps_to_finish[0].tolist() == [-1, 1]
    drive(world, 0.0)
    assert world.steps.tolist() == [5]


def test_step__worlds_in_a_batch_are_independent():
    a = hand_scenario([(5.0, 5.0, 0.0)], [(5.1, 5.0)])
    b = hand_scenario([(5.0, 5.0, 0.0)], [(9.0, 5.0)])
    world = BatchedWorld(Scenario.cat([a, b]))
    out = drive(world, 0.0)
    assert out['newly_reached'].tolist() == [[True], [False]]
    assert world.done().tolist() == [True, False]
    drive(world, 0.1, steps=3)
    assert world.steps.tolist() == [1, 4]
    assert world.pos[0, 0, 0] == 5.0 and world.pos[1, 0, 0] > 5.0


def test_neighbours__k_nearest_within_radius_nearest_first_with_world_velocity():
    robots = [(0.5, 0.5, 0.0), (1.5, 0.5, math.pi / 2), (0.5, 3.0, 0.0), (9.0, 9.0, 0.0)]
    world = BatchedWorld(hand_scenario(robots, [(9, 1)] * 4), dtype=torch.float64)
    world.vel = torch.tensor(
        [[[0.1, 0.0], [0.2, 0.0], [0.0, 0.0], [0.0, 0.0]]], dtype=torch.float64
    )
    pos, vel, mask = world.neighbours(k=5, radius=3.0)
    assert pos.shape == (1, 4, 5, 2) and vel.shape == (1, 4, 5, 2) and mask.shape == (1, 4, 5)
    assert mask[0, 0].tolist() == [True, True, False, False, False]
    assert pos[0, 0, :2].tolist() == [[1.5, 0.5], [0.5, 3.0]]
    # Robot 1 heads +y at 0.2 m/s.
    assert vel[0, 0, 0].tolist() == pytest.approx([0.0, 0.2], abs=1e-6)
    assert (pos[0, 0, 2:] == 0).all() and (vel[0, 0, 2:] == 0).all()
    assert not mask[0, 3].any()
    pos, vel, mask = world.neighbours(k=1, radius=10.0)
    assert pos[0, 2, 0].tolist() == [0.5, 0.5]


def test_reset_worlds__replaces_only_the_given_worlds_and_pads_obstacles():
    a = hand_scenario([(5.0, 5.0, 0.0)], [(5.1, 5.0)])
    b = hand_scenario([(2.0, 2.0, 0.0)], [(9.0, 5.0)])
    world = BatchedWorld(Scenario.cat([a, b]))
    drive(world, 0.1, steps=2)
    old_pos, kept = world.pos, world.pos.clone()
    c = hand_scenario([(1.0, 1.0, 1.0)], [(3.0, 3.0)], circles=[(5, 5, 1), (7, 7, 1)])
    world.reset_worlds(torch.tensor([0]), c)
    assert world.status.tolist() == [[ACTIVE], [ACTIVE]]
    assert world.steps.tolist() == [0, 2]
    assert world.pos[0, 0].tolist() == [1.0, 1.0] and world.pos[1].tolist() == old_pos[1].tolist()
    assert world.circles.shape == (2, 2, 3)
    assert world.circle_mask.tolist() == [[True, True], [False, False]]
    assert world.path_length[0, 0] == 0 and world.path_length[1, 0] > 0
    assert torch.equal(old_pos, kept), 'state tensors must not be modified in place'
    with pytest.raises(ValueError, match='robots'):
        world.reset_worlds(torch.tensor([1]), hand_scenario([(1, 1, 0), (2, 2, 0)], [(3, 3)] * 2))


def test_scenario__cat_and_select_round_trip():
    a = hand_scenario([(5.0, 5.0, 0.0)], [(5.1, 5.0)], circles=[(1, 1, 0.2)], max_steps=7)
    b = hand_scenario([(2.0, 2.0, 0.0)], [(9.0, 5.0)], boxes=[(1, 1, 2, 2)], max_steps=9)
    both = Scenario.cat([a, b])
    assert both.batch == 2 and both.circles.shape == (2, 1, 3) and both.boxes.shape == (2, 1, 4)
    assert both.max_steps.tolist() == [7, 9]
    back = both.select([1])
    assert torch.equal(back.boxes, b.boxes) and back.box_mask.tolist() == [[True]]
    assert not back.circle_mask.any()
    with pytest.raises(ValueError, match='same robot count'):
        Scenario.cat([a, hand_scenario([(1, 1, 0), (2, 2, 0)], [(3, 3)] * 2)])


def test_specs__validate_and_presets():
    assert RobotSpec.burger() == RobotSpec()
    waffle = RobotSpec.waffle()
    assert (waffle.max_lin_vel, waffle.max_ang_vel) == (0.26, 1.82) and waffle.radius > 0.2
    with pytest.raises(ValueError):
        RobotSpec(radius=-1.0)
    with pytest.raises(ValueError):
        LidarSpec(range_min=4.0)
    with pytest.raises(ValueError):
        LidarSpec(dropout=1.5)
    assert LidarSpec(no_return=0.0).no_return_value == 0.0
    assert LidarSpec().no_return_value == 3.5


def test_sim__imports_without_rclpy(monkeypatch):
    monkeypatch.setitem(sys.modules, 'rclpy', None)
    for name in list(sys.modules):
        if name.startswith('gnn_rl_nav.sim'):
            monkeypatch.delitem(sys.modules, name)
    import importlib

    for module in ('world', 'lidar', 'lidar_reference', 'scenarios', 'realism', 'fleet',
                   'world_file'):
        importlib.import_module(f'gnn_rl_nav.sim.{module}')
    importlib.import_module('gnn_rl_nav.apps.bench_sim')  # the simulator's benchmark, ROS-free
