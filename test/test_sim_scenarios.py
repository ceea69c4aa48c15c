"""The paper's scenarios: geometry, spacing, clearance, determinism and error messages."""

import math
import time

import pytest
import torch

from gnn_rl_nav.sim.scenarios import load_settings, make_scenario, SCENARIOS
from gnn_rl_nav.sim.world import ACTIVE, BatchedWorld, box_signed_distance, RobotSpec

R = RobotSpec().radius


def pairwise_min(points):
    d = torch.cdist(points, points)
    n = points.shape[1]
    return d.masked_fill(torch.eye(n, dtype=torch.bool), math.inf).amin(dim=(1, 2))


def surface_distance(sc, points):
    """(B, M) distance from points to the nearest circle or box surface [m]."""
    d = torch.full(points.shape[:2], math.inf)
    if sc.circles.shape[1]:
        dc = torch.cdist(points, sc.circles[..., :2]) - sc.circles[:, None, :, 2]
        d = torch.minimum(d, dc.masked_fill(~sc.circle_mask[:, None], math.inf).amin(-1))
    if sc.boxes.shape[1]:
        db = box_signed_distance(points, sc.boxes)
        d = torch.minimum(d, db.masked_fill(~sc.box_mask[:, None], math.inf).amin(-1))
    return d


@pytest.mark.parametrize('name', SCENARIOS)
def test_scenarios__every_scenario_builds_valid_worlds(name):
    sc = make_scenario(name, 16, None, seed=1)
    assert sc.batch == 16 and sc.name == name
    world = BatchedWorld(sc)
    # Nobody starts in collision or on its goal, and everything is inside the map.
    assert (world.obstacle_distance() >= R).all()
    if sc.robots > 1:
        assert (pairwise_min(sc.start[..., :2]) >= 2 * R).all()
    assert (world.goal_distance() > world.goal_tolerance).all()
    w, h = sc.map_size[:, None, 0], sc.map_size[:, None, 1]
    for pts in (sc.start[..., :2], sc.goal):
        assert ((pts > 0) & (pts < torch.stack((w, h), -1))).all()
    assert (surface_distance(sc, sc.goal) >= R).all()
    world.step(torch.zeros(16, sc.robots, 2))
    assert (world.status == ACTIVE).all()


def test_circle__starts_are_antipodal_to_goals_and_face_them():
    sc = make_scenario('circle', 2, 8, seed=0)
    centre = sc.map_size[:, None] / 2
    start = sc.start[..., :2]
    assert torch.allclose(start - centre, centre - sc.goal, atol=1e-5)
    radius = torch.linalg.vector_norm(start - centre, dim=-1)  # one radius per world, jittered
    assert torch.allclose(radius, radius[:, :1].expand(2, 8), atol=1e-5)
    assert ((radius - 4.5).abs() <= 0.2 + 1e-5).all()
    to_goal = sc.goal - start
    heading = torch.stack((torch.cos(sc.start[..., 2]), torch.sin(sc.start[..., 2])), -1)
    assert torch.allclose((heading * to_goal).sum(-1), 2 * radius, atol=1e-4)
    assert sc.map_size[0].tolist() == [15.0, 15.0]
    assert (pairwise_min(start) >= 1.0).all()


def test_circle__without_jitter_or_rotation_every_world_is_the_same_ring():
    sc = make_scenario('circle', 3, 8, seed=0, random_rotation=False, radius_jitter=0.0,
                       spacing_jitter=0.0)
    assert torch.equal(sc.start[0], sc.start[1]) and torch.equal(sc.start[0], sc.start[2])
    centre = sc.map_size[:, None] / 2
    radius = torch.linalg.vector_norm(sc.start[..., :2] - centre, dim=-1)
    assert torch.allclose(radius, torch.tensor(4.5))


@pytest.mark.parametrize('name', ['circle', 'swap', 'sparse', 'dense', 'doorway', 'corridor',
                                  'trap', 'random'])
def test_scenarios__every_episode_has_its_own_start_goal_layout(name):
    sc = make_scenario(name, 12, 4, seed=3)
    layouts = {tuple(torch.cat((sc.start[b, :, :2], sc.goal[b]), -1).flatten().tolist())
               for b in range(sc.batch)}
    assert len(layouts) == sc.batch


def test_circle__radius_grows_with_the_robot_count_as_the_spacing_needs():
    for n, radius in ((8, 4.5), (24, 4.5), (32, 5.866)):
        sc = make_scenario('circle', 4, n, seed=1)
        r = torch.linalg.vector_norm(sc.start[..., :2] - sc.map_size[:, None] / 2, dim=-1)
        assert ((r - radius).abs() <= 0.2 + 1e-3).all(), n
        assert (pairwise_min(sc.start[..., :2]) >= 1.0 - 1e-4).all(), n
    with pytest.raises(ValueError, match='too large for the 15.0 x 15.0 m map'):
        make_scenario('circle', 1, 40, seed=0)


def test_trap__the_wall_stands_across_every_robots_straight_line():
    sc = make_scenario('trap', 16, 4, seed=2)
    back = sc.boxes[:, 0]  # (B, 4) the wall (or the U's back)
    for t in torch.linspace(0, 1, 200):
        p = sc.start[..., :2] + t * (sc.goal - sc.start[..., :2])
        inside = ((p >= back[:, None, :2]) & (p <= back[:, None, 2:])).all(-1)
        if t == 0:
            hit = inside
        hit |= inside
    assert hit.all()


def test_doorway_and_corridor__one_gap_of_the_stated_width():
    for name, lo, hi in (('doorway', 0.8, 1.2), ('corridor', 1.2, 1.6)):
        sc = make_scenario(name, 16, 4, seed=0)
        assert sc.box_mask.sum(1).tolist() == [2] * 16
        a, b = sc.boxes[:, 0], sc.boxes[:, 1]  # the two wall pieces either side of the gap
        gap = torch.maximum(b[:, 1] - a[:, 3], b[:, 0] - a[:, 2])  # along y, or x when turned
        assert ((gap >= lo - 1e-5) & (gap <= hi + 1e-5)).all(), (name, gap)


def test_random__spacing_wall_clearance_and_trip_length():
    sc = make_scenario('random', 32, 20, seed=3)
    assert sc.map_size[0].tolist() == [20.0, 20.0]
    assert (pairwise_min(sc.start[..., :2]) >= 1.0).all()
    assert (pairwise_min(sc.goal) >= 1.0).all()
    for pts in (sc.start[..., :2], sc.goal):
        assert ((pts >= 0.5) & (pts <= 19.5)).all()
    settings = load_settings('random')[1]
    assert (
        torch.linalg.vector_norm(sc.goal - sc.start[..., :2], dim=-1) >= settings.min_start_goal
    ).all()


def test_sparse_and_dense__robots_cross_corner_to_corner_clear_of_obstacles():
    for name, size, inset, count in (('sparse', 15.0, 2.0, 10), ('dense', 20.0, 2.5, 30)):
        sc = make_scenario(name, 32, None, seed=4)
        corners = torch.tensor([(inset, inset), (size - inset, inset),
                                (size - inset, size - inset), (inset, size - inset)])
        jitter = load_settings(name)[1].jitter  # [m] per axis, starts and goals independently
        assert ((sc.start[..., :2] - corners).abs() <= jitter + 1e-5).all()
        assert ((sc.goal - (size - corners)).abs() <= jitter + 1e-5).all()
        obstacles = sc.circle_mask.sum(1) + sc.box_mask.sum(1)
        assert (obstacles == count).all(), name
        assert (surface_distance(sc, torch.cat((sc.start[..., :2], sc.goal), 1)) >= 1.0).all()
        radii = sc.circles[..., 2][sc.circle_mask]
        assert ((radii >= 0.1) & (radii <= 0.5)).all()
    sc = make_scenario('sparse', 4, 8, seed=0)
    assert (pairwise_min(sc.start[..., :2]) >= 1.0).all()


def test_training_maps__random_sizes_counts_and_sides():
    sc = make_scenario('train_obstacles', 64, 6, seed=2)
    counts = sc.circle_mask.sum(1) + sc.box_mask.sum(1)
    assert counts.min() < counts.max() <= 25
    assert ((sc.map_size >= 10.0) & (sc.map_size <= 14.0)).all()
    sc = make_scenario('train_open', 64, 3, seed=2)
    assert sc.map_size[:, 0].std() > 0.5 and sc.circles.shape[1] == 0
    sc = make_scenario('train_corridor', 64, 4, seed=2)
    assert sc.box_mask.any(1).all()
    # Every robot has the dividing wall between its start and its goal: the straight line
    # crosses a box (ray-box test on each start -> goal segment).
    d = sc.goal - sc.start[..., :2]
    lo = (sc.boxes[:, None, :, :2] - sc.start[..., None, :2]) / d[..., None, :]
    hi = (sc.boxes[:, None, :, 2:] - sc.start[..., None, :2]) / d[..., None, :]
    near = torch.minimum(lo, hi).amax(-1)
    far = torch.maximum(lo, hi).amin(-1)
    crosses = (near <= far) & (far >= 0) & (near <= 1) & sc.box_mask[:, None]
    assert crosses.any(-1).float().mean() > 0.5


def test_single__one_robot_one_obstacle_between_start_and_goal():
    sc = make_scenario('single', 2, None, seed=0)
    assert sc.robots == 1 and sc.circle_mask.tolist() == [[True], [True]]
    assert torch.linalg.vector_norm(sc.goal[0, 0] - sc.start[0, 0, :2]) == pytest.approx(4.0)
    assert sc.circles[0, 0, :2].tolist() == pytest.approx(
        ((sc.start[0, 0, :2] + sc.goal[0, 0]) / 2).tolist()
    )
    with pytest.raises(ValueError, match='exactly 1 robot'):
        make_scenario('single', 1, 2, seed=0)


@pytest.mark.parametrize('name', ['random', 'sparse', 'train_obstacles', 'train_corridor'])
def test_scenarios__same_seed_same_episode_different_seed_different(name):
    a = make_scenario(name, 8, 4, seed=10)
    b = make_scenario(name, 8, 4, seed=10)
    c = make_scenario(name, 8, 4, seed=11)
    for field in ('start', 'goal', 'circles', 'boxes', 'map_size'):
        assert torch.equal(getattr(a, field), getattr(b, field)), field
    assert not all(
        getattr(a, f).shape == getattr(c, f).shape and torch.equal(getattr(a, f), getattr(c, f))
        for f in ('start', 'goal', 'circles', 'boxes')
    )


def test_scenarios__do_not_touch_the_global_rng():
    state = torch.get_rng_state()
    make_scenario('train_obstacles', 4, 4, seed=0)
    assert torch.equal(torch.get_rng_state(), state)


def test_scenarios__errors_name_the_valid_choices():
    with pytest.raises(ValueError, match='choose one of: circle, random, sparse'):
        make_scenario('nope', 1, 2, seed=0)
    with pytest.raises(ValueError, match='positive int'):
        make_scenario('random', 1, -3, seed=0)
    with pytest.raises(ValueError, match='positive int'):
        make_scenario('random', 1, 0, seed=0)
    with pytest.raises(ValueError, match='batch'):
        make_scenario('random', 0, 2, seed=0)
    with pytest.raises(ValueError, match='use fewer robots'):
        make_scenario('circle', 1, 40, seed=0)
    with pytest.raises(ValueError, match='fewer'):
        make_scenario('sparse', 1, 60, seed=0)
    with pytest.raises(ValueError, match='too small|cannot fit'):
        make_scenario('train_open', 2, 80, seed=0)
    with pytest.raises(ValueError, match="unknown key.*'nope'.*valid keys"):
        make_scenario('random', 1, 2, seed=0, nope=1)
    with pytest.raises(ValueError, match=r"unknown key.*'colour'"):
        make_scenario('sparse', 1, 2, seed=0, obstacles={'colour': 'red'})
    with pytest.raises(ValueError, match='must be float'):
        make_scenario('random', 1, 2, seed=0, min_start_goal='far')


def test_scenarios__overrides_merge_into_the_yaml():
    sc = make_scenario('sparse', 4, None, seed=0, obstacles={'count': [3, 3]}, max_steps=50)
    assert (sc.circle_mask.sum(1) + sc.box_mask.sum(1) == 3).all()
    assert sc.max_steps.tolist() == [50] * 4


def test_scenarios__batch_256_samples_quickly():
    for name in ('random', 'dense', 'train_obstacles', 'train_corridor'):
        t0 = time.process_time()
        make_scenario(name, 256, 8, seed=0)
        assert time.process_time() - t0 < 2.0, name
