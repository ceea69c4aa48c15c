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
    assert 0.0 < r['extra_distance_ratio'] < 0.3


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
