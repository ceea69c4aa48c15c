"""The ORCA and APF baselines: unicycle conversion, field direction, and easy cases solved."""

import importlib.util
import math

import pytest
import torch

from gnn_rl_nav.core.observation import ObservationBatch, ObservationSpec
from gnn_rl_nav.eval.baselines import (
    apf_force,
    ApfSettings,
    circle_polygon,
    unicycle_command,
)
from gnn_rl_nav.eval.harness import run_eval

HAVE_RVO2 = importlib.util.find_spec('rvo2') is not None
needs_rvo2 = pytest.mark.skipif(
    not HAVE_RVO2, reason='orca baseline needs pyrvo2-danieldugas (import rvo2), not installed')


def one_robot_obs(goal, scan_range=None, beam=0, nbr=None):
    spec = ObservationSpec()
    scan = torch.full((1, spec.frames, spec.beams), spec.range_max)
    if scan_range is not None:
        scan[..., beam] = scan_range
    k = spec.max_neighbours
    nbr_feat, mask = torch.zeros(1, k, 4), torch.zeros(1, k, dtype=torch.bool)
    if nbr is not None:
        nbr_feat[0, 0, :2] = torch.tensor(nbr)
        mask[0, 0] = True
    return ObservationBatch(scan, torch.tensor([goal]), torch.zeros(1, 2), nbr_feat, mask), spec


def test_unicycle_command__turns_toward_the_velocity_and_never_reverses():
    cmd = unicycle_command(torch.tensor([[0.2, 0.0], [0.0, 0.2], [-0.2, 0.0], [0.0, 0.0]]),
                           heading_gain=10.0, max_lin_vel=0.22, max_ang_vel=2.84)
    assert cmd[0].tolist() == pytest.approx([0.2, 0.0])
    assert cmd[1, 0] == pytest.approx(0.0, abs=1e-7) and cmd[1, 1] == pytest.approx(2.84)
    assert cmd[2, 0] == 0.0 and abs(cmd[2, 1]) == pytest.approx(2.84)
    assert cmd[3].tolist() == [0.0, 0.0]


def test_apf_force__attraction_is_a_unit_vector_toward_the_goal():
    obs, spec = one_robot_obs([3.0, 4.0])
    force = apf_force(obs, ApfSettings(), spec)
    assert force[0].tolist() == pytest.approx([0.6, 0.8], abs=1e-6)


def test_apf_force__an_obstacle_ahead_pushes_back_and_to_the_left():
    obs, spec = one_robot_obs([5.0, 0.0], scan_range=0.3, beam=0)
    s = ApfSettings()
    force = apf_force(obs, s, spec)[0]
    rho = 0.3 - s.robot_radius
    push = s.k_rep * (2 * math.pi / spec.beams) * (1 / rho - 1 / s.influence) / rho**2
    assert force[0].item() == pytest.approx(1.0 - push, rel=1e-5)
    assert force[1].item() == pytest.approx(s.tangential * push, rel=1e-5)  # swerve left


def test_apf_force__a_neighbour_beyond_the_influence_radius_exerts_nothing():
    obs, spec = one_robot_obs([1.0, 0.0], nbr=[0.0, 1.0])  # clearance 1 - 2 R_s > 0.6 m
    assert apf_force(obs, ApfSettings(), spec)[0].tolist() == pytest.approx([1.0, 0.0])


def test_circle_polygon__circumscribes_the_circle_counter_clockwise():
    poly = circle_polygon(1.0, 2.0, 0.5, 8)
    edges = list(zip(poly, poly[1:] + poly[:1], strict=True))
    edge_mid = [((ax + bx) / 2, (ay + by) / 2) for (ax, ay), (bx, by) in edges]
    assert all(math.hypot(x - 1.0, y - 2.0) == pytest.approx(0.5) for x, y in edge_mid)
    area = sum(ax * by - bx * ay for (ax, ay), (bx, by) in edges)
    assert area > 0


@pytest.mark.parametrize('method', ['apf', pytest.param('orca', marks=needs_rvo2)])
def test_baseline__drives_around_the_single_obstacle_to_the_goal(method):
    r = run_eval('single', 1, method, 2, 0, progress=False)
    assert r['success_rate'] == 1.0 and r['collision_rate'] == 0.0
    # The path ends within the goal tolerance (0.2 m of the 4 m line), so a tight detour (ORCA
    # skims the circle at its agent radius) can come out a little under the straight line.
    assert -0.025 < r['extra_distance_ratio'] < 0.3


@pytest.mark.parametrize('method', ['apf', pytest.param('orca', marks=needs_rvo2)])
def test_baseline__two_robots_swap_places_on_the_open_circle_map(method):
    r = run_eval('circle', 2, method, 2, 0, progress=False)
    assert r['success_rate'] == 1.0 and r['episode_success_rate'] == 1.0
    assert r['avg_trajectory_length_m'] < 9.0 * 1.15


@needs_rvo2
def test_orca__stays_collision_free_with_eight_robots_crossing():
    r = run_eval('circle', 8, 'orca', 2, 1, progress=False)
    assert r['collision_rate'] == 0.0 and r['success_rate'] == 1.0


def test_orca__missing_binding_names_the_package(monkeypatch):
    import builtins

    from gnn_rl_nav.eval import baselines

    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name == 'rvo2':
            raise ImportError('No module named rvo2')
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, '__import__', fake_import)
    with pytest.raises(ValueError, match='pyrvo2-danieldugas'):
        baselines.import_rvo2()


def test_heading_speed__keeps_the_velocity_along_the_heading_inside_the_half_planes():
    from gnn_rl_nav.eval.baselines import heading_speed

    h = (math.cos(math.pi / 4), math.sin(math.pi / 4))  # heading 45 deg to the left
    wall = (0.0, 0.05, -1.0, 0.0)  # an obstacle's line: only velocities with v_y <= 0.05
    s = heading_speed([wall], 1, *h, target=0.2, max_speed=0.22)
    assert s == pytest.approx(0.05 / h[1], rel=1e-4)  # not 0.2: that would approach the wall
    assert heading_speed([wall], 1, 1.0, 0.0, target=0.2, max_speed=0.22) == 0.2  # along it
    away = (0.0, -0.05, 1.0, 0.0)  # an agent's line: only v_y >= -0.05 ...
    behind = (0.0, 0.0, 0.0, 1.0)  # an agent's line: only v_x <= 0: s = 0 along 45 deg
    back = (-0.02, 0.0, 0.0, 1.0)  # only v_x <= -0.02: no speed >= 0; the least violation: 0
    assert heading_speed([wall, away], 1, *h, 0.2, 0.22) == pytest.approx(0.05 / h[1], rel=1e-4)
    assert heading_speed([wall, behind], 1, *h, 0.2, 0.22) == pytest.approx(0.0, abs=1e-5)
    assert heading_speed([wall, back], 1, *h, 0.2, 0.22) == pytest.approx(0.0, abs=1e-5)
    assert heading_speed([(0.0, 0.0, -1.0, 0.0)], 1, 0.0, 1.0, 0.2, 0.22) < 1e-5  # turn in place


def wall_skimming_env(realism=None):
    """One robot 0.15 m from a thin wall's face, heading 80 deg into it; its goal lies along it."""
    from gnn_rl_nav.sim.fleet import FleetEnv
    from gnn_rl_nav.sim.world import Scenario

    sc = Scenario(name='skim', map_size=torch.tensor([[10.0, 10.0]]),
                  start=torch.tensor([[[2.0, 4.85, math.radians(80.0)]]]),
                  goal=torch.tensor([[[8.0, 4.85]]]),
                  circles=torch.zeros((1, 0, 3)),
                  circle_mask=torch.zeros((1, 0), dtype=torch.bool),
                  boxes=torch.tensor([[[1.0, 5.0, 9.0, 5.15]]]),
                  box_mask=torch.ones((1, 1), dtype=torch.bool), max_steps=400)
    return FleetEnv(lambda worlds, seed: sc, 1, auto_reset=False, realism=realism)


@needs_rvo2
@pytest.mark.parametrize('kinematic', [True, False])
def test_orca__a_unicycle_turning_away_from_a_wall_keeps_orca_clearance(kinematic):
    from gnn_rl_nav.eval.baselines import OrcaController, OrcaSettings
    from gnn_rl_nav.sim.world import REACHED

    settings = OrcaSettings(kinematic=kinematic, perturb=0.0)
    ctrl, env = OrcaController(settings), wall_skimming_env()
    ctrl.reset(env)
    closest = math.inf
    while not bool(env.world.done().all()):
        env.step(ctrl.act(env)[0])
        closest = min(closest, float(env.world.obstacle_distance().min()))
    orca_radius = settings.robot_radius + settings.margin
    if kinematic:  # the velocity driven stays in ORCA's permitted half-planes
        assert int(env.world.status[0, 0]) == int(REACHED)
        assert closest >= orca_radius - 2e-3
    else:  # |u| cos e along a heading into the wall: ORCA's margin is eaten up
        assert closest < orca_radius - 1e-2


@needs_rvo2
def test_orca__late_neighbour_states_do_not_deadlock_the_circle():
    from gnn_rl_nav.sim.realism import load_realism

    late = load_realism('ideal', neighbour_delay_s=0.1)  # only this knob off the ideal world
    r = run_eval('circle', 8, 'orca', 2, 1, progress=False, realism=late)
    assert r['collision_rate'] == 0.0 and r['success_rate'] == 1.0


@needs_rvo2
def test_orca__a_lone_robot_facing_its_goal_drives_straight_without_chattering():
    from gnn_rl_nav.eval.baselines import OrcaController

    ctrl, env = OrcaController(), wall_skimming_env()
    env.world.boxes = env.world.boxes + 3.0  # the wall out of the way, above the robot
    env.world.yaw[:] = 0.0  # facing its goal
    ctrl.reset(env)
    turns = []
    for _ in range(100):
        cmd = ctrl.act(env)[0]
        turns.append(abs(float(cmd[0, 1])))
        env.step(cmd)
    # A perturbation drawn anew every step made the heading chase noise (~0.5 rad/s of turning).
    assert max(turns[5:]) < 0.05
