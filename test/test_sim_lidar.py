"""The vectorised lidar against the reference loops, and the scan conventions."""

import math

import pytest
import torch

from gnn_rl_nav.sim.lidar_reference import reference_ranges, reference_scan
from gnn_rl_nav.sim.world import BatchedWorld, COLLIDED, LidarSpec, REACHED, Scenario


def random_scenario(seed: int, b: int = 3, n: int = 6, c: int = 6, k: int = 5, size: float = 6.0):
    """Cluttered random worlds: overlapping circles and boxes, padding rows, robots anywhere."""
    g = torch.Generator().manual_seed(seed)

    def rand(*shape):
        return torch.rand(shape, generator=g, dtype=torch.float64)

    start = torch.cat((rand(b, n, 2) * (size - 0.4) + 0.2, rand(b, n, 1) * 2 * math.pi), -1)
    circles = torch.cat((rand(b, c, 2) * size, rand(b, c, 1) * 0.5 + 0.05), -1)
    lo = rand(b, k, 2) * (size - 1.0)
    boxes = torch.cat((lo, lo + rand(b, k, 2) * 1.2 + 0.05), -1)
    return Scenario(
        name='random-test',
        map_size=torch.full((b, 2), size, dtype=torch.float64),
        start=start,
        goal=rand(b, n, 2) * size,
        circles=circles,
        circle_mask=rand(b, c) < 0.8,
        boxes=boxes,
        box_mask=rand(b, k) < 0.8,
        max_steps=100,
    )


def one_robot(x=1.0, y=1.0, yaw=0.0, size=(4.0, 4.0), circles=(), boxes=(), others=()):
    pts = [(x, y, yaw)] + [(ox, oy, 0.0) for ox, oy in others]
    n = len(pts)
    return Scenario(
        name='hand',
        map_size=torch.tensor([size], dtype=torch.float64),
        start=torch.tensor([pts], dtype=torch.float64),
        goal=torch.zeros((1, n, 2), dtype=torch.float64),
        circles=torch.tensor([list(circles)], dtype=torch.float64).view(1, -1, 3),
        circle_mask=torch.ones((1, len(circles)), dtype=torch.bool),
        boxes=torch.tensor([list(boxes)], dtype=torch.float64).view(1, -1, 4),
        box_mask=torch.ones((1, len(boxes)), dtype=torch.bool),
        max_steps=10,
    )


@pytest.mark.parametrize('seed', range(4))
def test_lidar__vectorised_equals_reference_on_random_worlds(seed):
    world = BatchedWorld(
        random_scenario(seed), lidar=LidarSpec(range_max=20.0), dtype=torch.float64
    )
    fast, slow = world.raw_ranges(), reference_ranges(world)
    assert torch.isfinite(slow).all()
    assert torch.allclose(fast, slow, atol=1e-9, rtol=0.0)


def test_lidar__vectorised_scan_equals_reference_with_range_limits():
    sc = random_scenario(7, b=2, n=8, c=10, k=8, size=12.0)
    world = BatchedWorld(sc, lidar=LidarSpec(range_min=0.12, range_max=3.5), dtype=torch.float64)
    fast, slow = world.scan(), reference_scan(world)
    assert (slow == 3.5).any() and (slow < 3.5).any()
    assert torch.allclose(fast, slow, atol=1e-9, rtol=0.0)


def test_lidar__float32_matches_reference_up_to_rounding():
    world = BatchedWorld(random_scenario(11), lidar=LidarSpec(range_max=20.0))
    assert world.pos.dtype == torch.float32
    diff = (world.raw_ranges().double() - reference_ranges(world)).abs()
    # Grazing beams may flip between hit and miss in float32; everything else agrees closely.
    assert (diff > 1e-4).double().mean() < 2e-3
    assert torch.quantile(diff.flatten(), 0.99) < 1e-4


def test_lidar__beam_zero_is_ahead_and_angles_go_counter_clockwise():
    # Robot at (1, 1) facing +y (yaw pi/2) in a 4 x 4 map: ahead is the north wall at 3 m,
    # beam 45 (90 deg CCW) points west: 1 m; beam 90 south: 1 m; beam 135 east: 3 m.
    sc = one_robot(1.0, 1.0, math.pi / 2)
    world = BatchedWorld(sc, lidar=LidarSpec(range_max=3.5), dtype=torch.float64)
    scan = world.scan()[0, 0]
    assert scan.shape == (180,)
    assert scan[0] == pytest.approx(3.0)
    assert scan[45] == pytest.approx(1.0)
    assert scan[90] == pytest.approx(1.0)
    assert scan[135] == pytest.approx(3.0)


def test_lidar__sees_circles_boxes_and_other_robots_at_their_surfaces():
    sc = one_robot(
        2.0,
        2.0,
        0.0,
        size=(10.0, 10.0),
        circles=[(3.0, 2.0, 0.25)],  # ahead: surface at 0.75 m
        boxes=[(1.5, 2.6, 2.5, 3.0)],  # left: face at 0.6 m
        others=[(2.0, 1.0)],  # right: robot disc surface at 1 - 0.105 m
    )
    world = BatchedWorld(sc, dtype=torch.float64)
    scan = world.scan()[0, 0]
    assert scan[0] == pytest.approx(0.75)
    assert scan[45] == pytest.approx(0.6)
    assert scan[135] == pytest.approx(1.0 - world.robot.radius)
    assert scan[90] == pytest.approx(2.0)  # the west wall


def test_lidar__stopped_robots_are_still_seen():
    sc = one_robot(2.0, 2.0, 0.0, size=(10.0, 10.0), others=[(3.0, 2.0)])
    world = BatchedWorld(sc, dtype=torch.float64)
    for status in (REACHED, COLLIDED):
        world.status = torch.tensor([[0, status]])
        assert world.scan()[0, 0, 0] == pytest.approx(1.0 - world.robot.radius)


def test_lidar__ranges_outside_the_limits_read_no_return():
    # A circle 0.05 m from the robot centre's surface reading is below range_min: no return,
    # and it hides everything behind it; the east wall 8 m away is beyond range_max.
    sc = one_robot(2.0, 5.0, 0.0, size=(10.0, 10.0), circles=[(2.0, 5.2, 0.1)])
    for no_return, expect in ((None, 3.5), (0.0, 0.0)):
        world = BatchedWorld(sc, lidar=LidarSpec(no_return=no_return), dtype=torch.float64)
        scan = world.scan()[0, 0]
        assert scan[45] == expect  # the circle at 0.1 m < range_min
        assert scan[0] == expect  # the wall at 8 m > range_max
        assert scan[90] == pytest.approx(2.0)  # the west wall


def test_lidar__robot_inside_an_obstacle_gets_no_return_on_every_beam():
    sc = one_robot(2.0, 2.0, 0.0, size=(10.0, 10.0), boxes=[(1.0, 1.0, 3.0, 3.0)])
    world = BatchedWorld(sc, lidar=LidarSpec(no_return=0.0), dtype=torch.float64)
    assert (world.raw_ranges() == 0).all()
    assert (reference_ranges(world) == 0).all()


def test_lidar__noise_and_dropout_use_the_worlds_generator():
    sc = random_scenario(3)
    spec = LidarSpec(noise_std=0.05, dropout=0.1)
    clean = BatchedWorld(sc, dtype=torch.float64).scan()
    state = torch.get_rng_state()
    a = BatchedWorld(sc, lidar=spec, seed=5, dtype=torch.float64).scan()
    b = BatchedWorld(sc, lidar=spec, seed=5, dtype=torch.float64).scan()
    c = BatchedWorld(sc, lidar=spec, seed=6, dtype=torch.float64).scan()
    assert torch.equal(torch.get_rng_state(), state), 'the global torch RNG was used'
    assert torch.equal(a, b)
    assert not torch.equal(a, c)
    returns = clean < spec.range_max
    assert not torch.equal(a, clean)
    assert ((a >= spec.range_min) & (a <= spec.range_max)).all()
    dropped = returns & (a == spec.range_max)
    assert 0.05 < dropped.double().sum() / returns.double().sum() < 0.15


@pytest.mark.parametrize('beams', [7, 360])
def test_lidar__other_beam_counts_and_large_obstacles_match_the_reference(beams):
    sc = random_scenario(21, b=2, n=4, c=4, k=3)
    sc.circles[..., 2] *= 3.0  # radii up to 1.65 m: wide beam windows
    world = BatchedWorld(sc, lidar=LidarSpec(beams=beams, range_max=20.0), dtype=torch.float64)
    assert torch.allclose(world.raw_ranges(), reference_ranges(world), atol=1e-9, rtol=0.0)


@pytest.mark.parametrize('name', ['dense', 'train_corridor', 'circle'])
def test_lidar__matches_the_reference_on_scenario_maps_during_an_episode(name):
    from gnn_rl_nav.apps.bench_sim import goal_seeking_cmd
    from gnn_rl_nav.sim.scenarios import make_scenario

    world = BatchedWorld(make_scenario(name, 2, 4, seed=3), dtype=torch.float64)
    for _ in range(3):
        for _ in range(40):
            world.step(goal_seeking_cmd(world))
        assert torch.allclose(world.scan(), reference_scan(world), atol=1e-9, rtol=0.0)


def test_lidar__a_mounted_lidar_casts_from_its_mount_and_still_sees_the_others():
    # The fake world's scan_mount: rays start at the LiDAR (0.5 m behind the centre here,
    # turned round), the other robots' discs stay where those robots are.
    sc = one_robot(x=2.0, y=1.0, yaw=0.0, others=[(2.0, 3.0)], boxes=[(3.0, 0.5, 3.5, 1.5)])
    world = BatchedWorld(sc, lidar=LidarSpec(beams=360, range_max=10.0), dtype=torch.float64)
    plain = world.raw_ranges()[0, 0]
    world.lidar_mount = (-0.5, 0.0, math.pi)
    mounted = world.raw_ranges()[0, 0]
    assert plain[0] == pytest.approx(1.0)  # the box's face at x = 3 from x = 2
    assert plain[180] == pytest.approx(2.0)  # the west wall
    # from (1.5, 1.0), beam 0 looking west: the wall 1.5 m away; beam 180 east: the box at 1.5 m
    assert mounted[0] == pytest.approx(1.5) and mounted[180] == pytest.approx(1.5)
    # the other robot (radius R_s at (2, 3)) from (1.5, 1): its nearest beam reads the disc
    # (beam 90 of a LiDAR turned round looks along -y: the south wall 1 m away)
    towards = math.atan2(2.0, 0.5) - math.pi  # its bearing in the LiDAR's frame [rad]
    k = round(math.remainder(towards, 2 * math.pi) % (2 * math.pi) / (2 * math.pi / 360)) % 360
    assert mounted[k] == pytest.approx(math.hypot(0.5, 2.0) - world.robot.radius, abs=0.01)
    assert mounted[90] == pytest.approx(1.0)
