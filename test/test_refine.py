"""Lagrangian path refinement (core/refine/): feasibility, optimality, fallbacks, inputs."""

import math

import numpy as np
import pytest
import torch

from gnn_rl_nav.core.geometry import path_clearance, path_segments, point_segment_distance
import gnn_rl_nav.core.refine as rf
from gnn_rl_nav.core.refine import (
    constraint_clearance,
    DualRefiner,
    DualSettings,
    IpoptRefiner,
    IpoptSettings,
    make_refiner,
    refine,
    REFINE_FAILED,
    REFINE_OK_UNCHANGED,
    REFINE_SOLVED,
    RefineSettings,
    SqpRefiner,
    SqpSettings,
)
from gnn_rl_nav.core.refine.geometry import required, segment_distances
import gnn_rl_nav.core.refine.ipopt  # noqa: F401 - rf.ipopt
import gnn_rl_nav.core.refine.sqp  # noqa: F401 - rf.sqp
from gnn_rl_nav.core.refine.start import feasible_start

BACKENDS = ('ipopt', 'dual', 'sqp')
D_SAFE = RefineSettings().d_safe  # [m]
TOL = RefineSettings().feas_tol  # [m]
# the dual backend aims at r + dual_inflation and stops at its first feasible iterate
DUAL_EXTRA = DualSettings().inflation + TOL  # [m]
SQP_EXTRA = SqpSettings().inflation + TOL  # [m]


def straight_path(batch: int = 1) -> torch.Tensor:
    """(batch, 5, 2) path straight ahead, 0.25 m steps [m]."""
    x = 0.25 * torch.arange(1, 6, dtype=torch.float64)
    return torch.stack((x, torch.zeros_like(x)), -1).expand(batch, 5, 2).clone()


def cluster_cases(seed: int, count: int):
    """
    Straight 5-point paths through a random cluster that leaves a known feasible detour.

    10 points in a disc of radius 6 cm centred 0.5-0.9 m ahead and 2-10 cm to one side: the
    reference passes within d_safe (infeasible), while the parallel path 0.4 m to the other side
    keeps d_safe + 1 cm (so a feasible answer exists). The cluster is > 0.4 m from the robot, so
    the first-segment relaxation does not apply and the clearance is d_safe everywhere.
    """
    g = torch.Generator().manual_seed(seed)
    ref = straight_path()[0]
    points = []
    while len(points) < count:
        u = torch.rand(3, generator=g, dtype=torch.float64)
        side = 1.0 if u[0] < 0.5 else -1.0
        centre = torch.stack((0.5 + 0.4 * u[1], side * (0.02 + 0.08 * u[2])))
        ang = 2.0 * math.pi * torch.rand(10, generator=g, dtype=torch.float64)
        rad = 0.06 * torch.rand(10, generator=g, dtype=torch.float64).sqrt()
        p = centre + torch.stack((rad * ang.cos(), rad * ang.sin()), -1)
        detour = ref.clone()
        detour[:, 1] -= side * 0.4
        if path_clearance(detour, p) >= D_SAFE + 0.01 and path_clearance(ref, p) < D_SAFE - TOL:
            points.append(p)
    pts = torch.stack(points)
    return straight_path(count), pts, torch.ones(pts.shape[:2], dtype=torch.bool)


@pytest.fixture(scope='module')
def clusters():
    path, pts, mask = cluster_cases(seed=0, count=24)
    results = {b: refine(path, pts, mask, backend=b) for b in BACKENDS}
    return path, pts, mask, results


@pytest.mark.parametrize('backend', BACKENDS)
def test_refine__keeps_d_safe_from_every_scan_point(clusters, backend):
    path, pts, _, results = clusters
    res = results[backend]
    assert (res.status == REFINE_SOLVED).all(), res.status
    assert res.feasible.all()
    # checked independently of the module, with the geometry helper
    assert (path_clearance(res.path, pts) >= D_SAFE - TOL).all()
    assert torch.allclose(res.clearance, path_clearance(res.path, pts) - D_SAFE)


@pytest.mark.parametrize('other', ['dual', 'sqp'])
def test_refine__backends_agree_on_random_clusters(clusters, other):
    """
    Agree within 5 cm (largest vertex difference) on at least 90 % of the cases.

    Non-convex, so both are local solvers; the dual's cost is within 1.5x Ipopt's (1.1x at the
    median). The dual overshoots by up to dual_inflation (5 mm), hence no tighter tolerance.
    """
    path, _, _, results = clusters
    ip, du = results['ipopt'], results[other]
    diff = (ip.path - du.path).abs().amax((-2, -1))
    assert (diff <= 0.05).double().mean() >= 0.9, diff
    cost_ip = ((ip.path - path) ** 2).sum((-2, -1))
    cost_du = ((du.path - path) ** 2).sum((-2, -1))
    ratio = cost_du / cost_ip
    assert (ratio <= 1.5).all() and ratio.median() <= 1.1, ratio


@pytest.mark.parametrize('backend', BACKENDS)
def test_refine__returns_a_feasible_reference_unchanged(backend, monkeypatch):
    path = straight_path(2)
    pts = torch.tensor([[[0.5, 0.5], [1.0, -0.4]], [[2.0, 2.0], [0.0, 0.0]]], dtype=torch.float64)
    mask = torch.tensor([[True, True], [True, False]])  # a masked-out point at the robot

    def no_solve(*args, **kwargs):
        raise AssertionError('a feasible reference must not be solved')

    monkeypatch.setattr(DualRefiner, '_solve_rows', no_solve)
    monkeypatch.setattr(IpoptRefiner, '_solve_row', no_solve)
    monkeypatch.setattr(SqpRefiner, '_solve_row', no_solve)
    res = refine(path, pts, mask, backend=backend)
    assert torch.equal(res.path, path)
    assert (res.status == REFINE_OK_UNCHANGED).all() and res.feasible.all()
    assert res.status.dtype == torch.int64


@pytest.mark.parametrize('backend', BACKENDS)
def test_refine__moves_no_farther_than_the_analytic_minimal_shift(backend):
    """
    Move q5 by exactly 0.1 m for a point 0.1 m beyond the path's end, slightly off axis.

    q5 must leave the disc of radius d_safe around the point, so no path moves less than
    0.2 - 0.1 = 0.1 m, and moving q5 radially away achieves that with every segment clear.
    """
    theta = 0.3  # [rad]
    p = torch.tensor([1.25 + 0.1 * math.cos(theta), 0.1 * math.sin(theta)], dtype=torch.float64)
    path = straight_path()
    res = refine(path, p.view(1, 1, 2), torch.ones(1, 1, dtype=torch.bool), backend=backend)
    assert res.status.item() == REFINE_SOLVED
    shift = torch.linalg.vector_norm(res.path - path).item()
    extra = {'ipopt': 1e-4, 'sqp': SQP_EXTRA, 'dual': DUAL_EXTRA}[backend]
    assert 0.1 - TOL <= shift <= 0.1 + extra
    assert torch.linalg.vector_norm(res.path[0, :4] - path[0, :4]) <= extra  # q1..q4 stay
    radial = (path[0, 4] - p) / torch.linalg.vector_norm(path[0, 4] - p)
    assert torch.allclose(res.path[0, 4], p + (D_SAFE + (res.clearance[0])) * radial, atol=1e-3)


@pytest.mark.parametrize('backend', BACKENDS)
def test_refine__first_segment_only_keeps_the_clearance_the_robot_has(backend):
    # beside and a little behind the robot, 0.13 m away (< d_safe): straight ahead is fine
    behind = torch.tensor([[[-0.05, 0.12]]], dtype=torch.float64)
    mask = torch.ones(1, 1, dtype=torch.bool)
    res = refine(straight_path(), behind, mask, backend=backend)
    assert res.status.item() == REFINE_OK_UNCHANGED
    # ahead-left, 0.156 m away: no path can keep d_safe from it, but turning the first segment
    # away and moving the later points keeps the 0.155 m the robot already has
    ahead = torch.tensor([[[0.1, 0.12]]], dtype=torch.float64)
    res = refine(straight_path(), ahead, mask, backend=backend)
    assert res.status.item() == REFINE_SOLVED and res.feasible.item()
    a, b = path_segments(res.path)
    d = point_segment_distance(ahead, a, b)[0, :, 0]
    assert d[0] >= torch.linalg.vector_norm(ahead) - rf.FIRST_SEGMENT_SLACK - TOL
    assert (d[1:] >= D_SAFE - TOL).all()


@pytest.mark.parametrize('backend', BACKENDS)
def test_refine__fails_safe_when_the_robot_is_surrounded(backend):
    ang = torch.linspace(0.0, 2.0 * math.pi, 91, dtype=torch.float64)[:-1]
    ring = 0.15 * torch.stack((ang.cos(), ang.sin()), -1).unsqueeze(0)  # 0.15 m < d_safe
    path = straight_path()
    res = refine(path, ring, torch.ones(1, 90, dtype=torch.bool), backend=backend)
    assert res.status.item() == REFINE_FAILED
    assert torch.equal(res.path, path)
    assert not res.feasible.item() and res.clearance.item() < -TOL


@pytest.mark.parametrize('backend', BACKENDS)
def test_refine__keeps_d_safe_plus_radius_from_neighbours(backend):
    neighbour = torch.tensor([[[0.75, 0.2]]], dtype=torch.float64)  # 0.2 m beside the path
    mask = torch.ones(1, 1, dtype=torch.bool)
    margin = torch.full((1, 1), 0.105, dtype=torch.float64)  # R_s
    assert refine(straight_path(), neighbour, mask, backend=backend).status.item() == 0
    res = refine(straight_path(), neighbour, mask, margin, backend=backend)
    assert res.status.item() == REFINE_SOLVED
    assert path_clearance(res.path, neighbour).item() >= D_SAFE + 0.105 - TOL


@pytest.mark.parametrize('backend', BACKENDS)
def test_refine__verifies_against_points_left_out_of_the_problem(backend):
    """
    Keep the clearance from every point of a dense wall with only 3 points per problem.

    Whatever the status: a SOLVED path keeps it from all points, and FAILED returns Q_ref.
    """
    x = torch.linspace(0.0, 1.5, 76, dtype=torch.float64)
    wall = torch.stack((x, torch.full_like(x, 0.15)), -1).unsqueeze(0)
    mask = torch.ones(1, 76, dtype=torch.bool)
    own = {'ipopt': IpoptSettings, 'dual': DualSettings, 'sqp': SqpSettings}[backend]
    res = refine(straight_path(), wall, mask, settings=RefineSettings(max_points=3),
                 backend=backend, backend_settings=own(segment_points=3))
    full = constraint_clearance(res.path, wall, mask)
    if res.status.item() == REFINE_SOLVED:
        assert full.item() >= -TOL
    else:
        assert res.status.item() == REFINE_FAILED and torch.equal(res.path, straight_path())
    assert torch.allclose(res.clearance, full)


def test_refine__solves_a_mixed_batch_row_by_row():
    path, pts, _ = cluster_cases(seed=1, count=3)
    ang = torch.linspace(0.0, 2.0 * math.pi, 11, dtype=torch.float64)[:-1]
    ring = 0.15 * torch.stack((ang.cos(), ang.sin()), -1)
    far = torch.full((10, 2), 2.0, dtype=torch.float64)
    pts = torch.cat((pts, ring[None], far[None]))
    path = straight_path(5)
    res = refine(path, pts, torch.ones(5, 10, dtype=torch.bool), backend='dual')
    assert res.status.tolist() == [REFINE_SOLVED] * 3 + [REFINE_FAILED, REFINE_OK_UNCHANGED]
    assert torch.equal(res.path[3:], path[3:])
    single = refine(path[1:2], pts[1:2], torch.ones(1, 10, dtype=torch.bool), backend='dual')
    assert torch.allclose(single.path, res.path[1:2], atol=1e-9)


@pytest.mark.parametrize('backend', BACKENDS)
def test_refiner__solves_one_robot_from_numpy(backend):
    refiner = make_refiner(backend)
    path = straight_path()[0].numpy()
    q, status, clearance, feasible = refiner.refine(path, np.array([[0.6, 0.05]]), np.zeros(1))
    assert isinstance(q, np.ndarray) and q.shape == (5, 2)
    assert status == REFINE_SOLVED and isinstance(clearance, float) and clearance >= -TOL
    assert feasible is True
    again = refiner.refine(path, np.array([[0.6, 0.05]]), x0=q)  # warm start
    assert again.status == REFINE_SOLVED and np.allclose(again.path, q, atol=0.02)
    res = refiner.refine(path, np.zeros((0, 2)))
    assert res.status == REFINE_OK_UNCHANGED and np.array_equal(res.path, path)


@pytest.mark.parametrize('backend', BACKENDS)
def test_refiner__takes_d_safe_per_call_without_rebuilding(backend, monkeypatch):
    """A live d_safe change is an argument of the solve: nothing is built again."""
    refiner = make_refiner(backend)
    path = straight_path()[0].numpy()
    point = np.array([[0.6, 0.28]])  # 0.28 m beside the path
    assert refiner.refine(path, point, d_safe=0.2).status == REFINE_OK_UNCHANGED
    if backend == 'ipopt':
        built = refiner.solver(5)
        monkeypatch.setattr(IpoptRefiner, '_build', lambda *a: pytest.fail('rebuilt'))
    res = refiner.refine(path, point, d_safe=0.35)
    assert res.status == REFINE_SOLVED and res.feasible
    a, b = path_segments(torch.from_numpy(res.path)[None])
    assert point_segment_distance(torch.from_numpy(point)[None], a, b).min() >= 0.35 - TOL
    if backend == 'ipopt':
        assert refiner.solver(5) is built
    with pytest.raises(ValueError, match='d_safe'):
        refiner.refine(path, point, d_safe=0.0)


def test_segment_distances__match_the_geometry_reference():
    g = torch.Generator().manual_seed(3)
    path = torch.randn(4, 5, 2, generator=g, dtype=torch.float64)
    path[0, 2] = path[0, 1]  # a zero-length segment
    pts = torch.randn(4, 30, 2, generator=g, dtype=torch.float64)
    a, b = path_segments(path)
    assert torch.allclose(torch.from_numpy(segment_distances(path.numpy(), pts.numpy())),
                          point_segment_distance(pts, a, b))


@pytest.mark.parametrize('segment_points', [2, 3, 4, 5])
def test_select__batched_and_numpy_choose_the_same_pairs_on_ties(segment_points):
    # points mirrored about a straight path: every point ties with its mirror image, so the
    # choice between them is the sort's tie-break (lowest index in both: stable sorts)
    from gnn_rl_nav.core.refine.dual import _select, _SelectSettings
    from gnn_rl_nav.core.refine.geometry import select_pairs

    xs = torch.tensor([0.3, 0.6, 0.9, 1.2, 0.45, 0.75], dtype=torch.float64)
    pts = torch.cat([torch.stack((xs, torch.full_like(xs, y)), -1) for y in (0.25, -0.25)])
    path = straight_path()
    req = torch.from_numpy(required(pts.numpy(), np.zeros(len(pts)), D_SAFE, 5).copy())
    select = _SelectSettings(48, segment_points, 0.025, 1.0)
    batched = _select(path, path, pts[None], req[None], torch.ones(1, len(pts), dtype=torch.bool),
                      select)
    row = select_pairs(path[0].numpy(), path[0].numpy(), pts.numpy(), req.numpy(), *select)
    np.testing.assert_array_equal(torch.stack((batched.px, batched.py), -1)[0].numpy(), row.pts)


@pytest.mark.parametrize('cls, bad, unit', [
    (RefineSettings, {'d_safe': 0.0}, '[m]'), (RefineSettings, {'d_safe': float('nan')}, '[m]'),
    (RefineSettings, {'max_points': 0}, ''), (RefineSettings, {'max_points': 2.5}, ''),
    (RefineSettings, {'max_shift': -1.0}, '[m]'), (RefineSettings, {'feas_tol': 0.0}, '[m]'),
    (RefineSettings, {'select_cell': -0.1}, '[m]'),
    (IpoptSettings, {'max_iter': 0}, ''), (IpoptSettings, {'segment_points': True}, ''),
    (IpoptSettings, {'start_inflation': -0.01}, '[m]'),
    (DualSettings, {'lr': 1.5}, ''), (DualSettings, {'rho': 0.0}, ''),
    (DualSettings, {'rho_growth': 0.5}, ''), (DualSettings, {'rho_max': 1.0}, ''),
    (DualSettings, {'inflation': -1e-3}, '[m]'), (DualSettings, {'outer_iters': 0}, ''),
    (SqpSettings, {'max_iter': 0}, ''), (SqpSettings, {'trust': 0.0}, '[m]'),
    (SqpSettings, {'inflation': -1e-3}, '[m]'),
])
def test_refine_settings__refuse_bad_values_naming_the_field_and_unit(cls, bad, unit):
    with pytest.raises(ValueError, match=f'{cls.__name__}.{next(iter(bad))}') as err:
        cls(**bad)
    assert unit in str(err.value)


def test_make_refiner__refuses_settings_of_another_backend():
    with pytest.raises(ValueError, match='SqpSettings'):
        make_refiner('sqp', settings=IpoptSettings())
    assert isinstance(make_refiner('sqp'), rf.Refiner)


@pytest.mark.parametrize('backend', BACKENDS)
def test_refine__refuses_nan_and_wrong_shapes(backend):
    path, pts = straight_path(), torch.tensor([[[0.6, 0.05], [1.0, 1.0]]], dtype=torch.float64)
    mask = torch.ones(1, 2, dtype=torch.bool)
    with pytest.raises(ValueError, match='path_ref holds NaN'):
        refine(path.clone().fill_(math.nan), pts, mask, backend=backend)
    nan_pts = pts.clone()
    nan_pts[0, 1] = math.nan
    with pytest.raises(ValueError, match='obstacles holds NaN'):
        refine(path, nan_pts, mask, backend=backend)
    # a masked-out point may hold anything
    ok = refine(path, nan_pts, torch.tensor([[True, False]]), backend=backend)
    assert ok.status.item() == REFINE_SOLVED
    with pytest.raises(ValueError, match='path_ref must be'):
        refine(path[0], pts, mask, backend=backend)
    with pytest.raises(ValueError, match='mask must be'):
        refine(path, pts, mask.double(), backend=backend)
    with pytest.raises(ValueError, match='margin must be'):
        refine(path, pts, mask, torch.full((1, 2), -0.1, dtype=torch.float64), backend=backend)
    with pytest.raises(ValueError, match='obstacles must be'):
        refine(path, pts[0], mask, backend=backend)


def test_refine__refuses_an_unknown_backend():
    with pytest.raises(ValueError, match='backend'):
        refine(straight_path(), torch.zeros(1, 0, 2), torch.zeros(1, 0, dtype=torch.bool),
               backend='snopt')


def test_ipopt_refiner__ctrl_c_during_a_solve_still_interrupts_the_program():
    """CasADi swallows a KeyboardInterrupt raised inside a solve; the refiner hands it back."""
    import subprocess
    import sys

    # The child starts as a terminal's program would: SIGINT unblocked, Python's handler. A
    # blocked or ignored SIGINT is inherited across exec, and gives what the full suite showed
    # twice on 2026-12-22 (exit 3: the Ctrl-C never delivered) while the test alone passed.
    code = (
        'import os, signal, threading\n'
        'signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})\n'
        'signal.signal(signal.SIGINT, signal.default_int_handler)\n'
        'from gnn_rl_nav.apps.bench_refine import make_cases\n'
        'from gnn_rl_nav.core.refine import make_refiner\n'
        'path, points, mask, margin = make_cases(2000, 6, 0)\n'
        'r = make_refiner("ipopt")\n'
        'threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT)).start()\n'
        'try:\n'
        '    for i in range(2000):\n'
        '        r.refine_batch(path[i:i + 1], points[i:i + 1], mask[i:i + 1], margin[i:i + 1])\n'
        'except KeyboardInterrupt:\n'
        '    print("interrupted", i)\n'
        '    raise SystemExit(0)\n'
        'raise SystemExit(3)\n'
    )
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr[-2000:]
    assert 'interrupted' in done.stdout


def test_ipopt__falls_back_to_its_verified_start_when_the_solve_gives_nothing(monkeypatch):
    """A solve that returns no path (NaN) still yields a path keeping d_safe: the start."""
    path, pts, mask = cluster_cases(seed=2, count=6)
    monkeypatch.setattr(IpoptRefiner, 'solve_pairs',
                        lambda self, path_ref, *args: np.full(path_ref.shape, np.nan))
    refiner = make_refiner('ipopt')
    res = refiner.refine_batch(path, pts, mask)
    assert (res.status == REFINE_SOLVED).all() and res.feasible.all()
    assert refiner.last_stats['used'] == 'start'
    # the start keeps the inflated clearance from every point, checked independently
    inflation = IpoptSettings().start_inflation
    assert (path_clearance(res.path, pts) >= D_SAFE + inflation - 1e-9).all()


@pytest.mark.parametrize('backend', BACKENDS)
def test_refine__takes_a_warm_start_and_keeps_d_safe(backend):
    """A feasible previous path handed in as x0 gives a feasible answer; a bad x0 is refused."""
    path, pts, mask = cluster_cases(seed=3, count=4)
    first = refine(path, pts, mask, backend=backend)
    assert (first.status == REFINE_SOLVED).all()
    again = refine(path, pts, mask, backend=backend, x0=first.path)
    assert (again.status == REFINE_SOLVED).all() and again.feasible.all()
    cost = ((again.path - path) ** 2).sum((-2, -1))
    tol = 1e-6 if backend == 'ipopt' else 0.02
    assert (cost <= ((first.path - path) ** 2).sum((-2, -1)) + tol).all()
    with pytest.raises(ValueError, match='x0'):
        refine(path, pts, mask, backend=backend, x0=first.path[:, :3])
    with pytest.raises(ValueError, match='x0'):
        refine(path, pts, mask, backend=backend, x0=torch.full_like(path, math.nan))


def test_ipopt__starts_from_the_warm_start_when_it_is_closer_than_the_fresh_one(monkeypatch):
    """
    The caller's x0 (here the previous optimum, which touches d_safe) becomes Ipopt's start.

    With a stand-in solver that returns its start, the answer is x0; an x0 that does not keep
    d_safe is never a start.
    """
    path, pts, mask = cluster_cases(seed=4, count=3)
    x0 = refine(path, pts, mask, backend='ipopt').path
    assert (path_clearance(x0, pts) < D_SAFE + IpoptSettings().start_inflation).all()
    starts = []

    def returns_its_start(self, path_ref, start, *args):
        starts.append(torch.from_numpy(start))
        return start

    monkeypatch.setattr(IpoptRefiner, 'solve_pairs', returns_its_start)
    res = make_refiner('ipopt').refine_batch(path, pts, mask, x0=x0)
    assert (res.status == REFINE_SOLVED).all() and res.feasible.all()
    assert torch.equal(res.path, x0) and torch.equal(torch.stack(starts).to(x0), x0)
    starts.clear()
    make_refiner('ipopt').refine_batch(path, pts, mask, x0=path.clone())
    assert all(not torch.equal(st.to(path), path[i]) for i, st in enumerate(starts))


def test_ipopt__keeps_the_warm_start_only_when_no_fresh_start_exists(monkeypatch):
    """A failed solve returns the fresh start, never x0; without one, x0 for this tick."""
    path, pts, mask = cluster_cases(seed=6, count=2)
    x0 = refine(path, pts, mask, backend='ipopt').path
    monkeypatch.setattr(IpoptRefiner, 'solve_pairs',
                        lambda self, path_ref, *args: np.full(path_ref.shape, np.nan))
    refiner = make_refiner('ipopt')
    res = refiner.refine_batch(path, pts, mask, x0=x0)
    assert refiner.last_stats['used'] == 'start' and not torch.equal(res.path, x0)
    monkeypatch.setattr(rf.ipopt, 'feasible_start', lambda q_ref, *args: (q_ref, False))
    res = refiner.refine_batch(path, pts, mask, x0=x0)
    assert refiner.last_stats['used'] == 'warm_start' and torch.equal(res.path, x0)
    assert (res.status == REFINE_SOLVED).all()
    res = refiner.refine_batch(path, pts, mask)
    assert refiner.last_stats['used'] == 'failed' and (res.status == REFINE_FAILED).all()


def test_feasible_start__keeps_the_clearance_from_every_point_or_reports_none():
    from gnn_rl_nav.apps.bench_refine import make_cases

    path, pts, mask, margin = make_cases(40, 6, seed=5)
    s = RefineSettings()
    inflated = s.d_safe + IpoptSettings().start_inflation  # [m]
    found = 0
    for i in range(40):
        real = mask[i].numpy()
        q, p, m = path[i].numpy(), pts[i].numpy()[real], margin[i].numpy()[real]
        req = required(p, m, inflated, 5)
        start, ok = feasible_start(q, p, req, s.max_shift)
        if ok:
            found += 1
            # checked independently, with the torch geometry helper
            a, b = path_segments(torch.from_numpy(start)[None])
            d = point_segment_distance(torch.from_numpy(p)[None], a, b)[0].numpy()  # (n, M)
            assert (d - req).min() >= 0.0
            assert np.abs(start - q).max() <= s.max_shift
        else:
            assert np.array_equal(start, q)
    assert found >= 30  # these cases mostly leave room for one
    ang = np.linspace(0.0, 2.0 * math.pi, 91)[:-1]
    ring = 0.15 * np.stack((np.cos(ang), np.sin(ang)), -1)
    req = required(ring, np.zeros(90), 0.21, 5)
    start, ok = feasible_start(straight_path()[0].numpy(), ring, req, s.max_shift)
    assert not ok and np.array_equal(start, straight_path()[0].numpy())


def test_sqp__repairs_a_row_without_a_verified_start(monkeypatch):
    """
    Without any feasible candidate the repair phase still finds a path keeping d_safe.

    Here the only candidate is Q_ref moved 10 cm sideways, which still runs through the
    cluster: the repair's elastic QPs must push it out. It is a local method (a path through
    the middle of a cluster is pushed both ways), so it need not succeed everywhere; where it
    fails the row fails safely.
    """
    path, pts, mask = cluster_cases(seed=7, count=12)
    monkeypatch.setattr(rf.sqp, 'feasible_start', lambda q_ref, *args: (q_ref, False))
    monkeypatch.setattr(rf.sqp, 'candidates', lambda q_ref: q_ref[None] + [0.0, 0.1])
    refiner = make_refiner('sqp')
    repaired = 0
    for i in range(12):
        q = path[i].numpy()
        assert path_clearance(torch.from_numpy(q + [0.0, 0.1])[None], pts[i:i + 1]).item() \
            < D_SAFE - TOL  # the start does not keep d_safe
        res = refiner.refine(q, pts[i].numpy())
        if res.status == REFINE_SOLVED:
            repaired += 1
            assert res.feasible and refiner.last_stats['used'] == 'repair'
            assert path_clearance(torch.from_numpy(res.path)[None], pts[i:i + 1]).item() \
                >= D_SAFE - TOL
        else:
            assert res.status == REFINE_FAILED and np.array_equal(res.path, q)
    assert repaired >= 8, repaired


def test_sqp__gives_up_a_repair_start_whose_steps_stall(monkeypatch):
    """
    A repair whose steps each remove less than REPAIR_SLOW of the violation stops early.

    The QP steps are cut to 1 % (each removes ~2 % of the squared violation): after
    REPAIR_SLOW_STEPS of them the only start is given up and the row fails safely, instead of
    spending all ``repair_iter`` QPs.
    """
    path, pts, mask = cluster_cases(seed=7, count=1)
    monkeypatch.setattr(rf.sqp, 'feasible_start', lambda q_ref, *args: (q_ref, False))
    monkeypatch.setattr(rf.sqp, 'candidates', lambda q_ref: q_ref[None] + [0.0, 0.1])
    qp = SqpRefiner._qp

    def tiny_steps(self, *args, **kwargs):
        step = qp(self, *args, **kwargs)
        return None if step is None else 0.01 * step

    monkeypatch.setattr(SqpRefiner, '_qp', tiny_steps)
    refiner = make_refiner('sqp')
    q = path[0].numpy()
    res = refiner.refine(q, pts[0].numpy())
    assert res.status == REFINE_FAILED and np.array_equal(res.path, q)
    assert refiner.last_stats['iterations'] == rf.sqp.REPAIR_SLOW_STEPS
    assert rf.sqp.REPAIR_SLOW_STEPS < SqpSettings().repair_iter


def test_sqp__returns_its_verified_start_when_every_qp_fails(monkeypatch):
    """A QP solver that reports failure leaves the start path: verified, never worse."""
    path, pts, mask = cluster_cases(seed=8, count=4)
    monkeypatch.setattr(rf.sqp.daqp, 'solve', lambda *args, **kwargs: (None, 0.0, -1, {}))
    refiner = make_refiner('sqp')
    res = refiner.refine_batch(path, pts, mask)
    assert (res.status == REFINE_SOLVED).all() and res.feasible.all()
    assert refiner.last_stats['used'] == 'start' and refiner.last_stats['qp_failures'] >= 1
    assert (path_clearance(res.path, pts) >= D_SAFE - TOL).all()


def test_sqp__moves_the_start_towards_the_optimum():
    """The SQP's answer costs no more than its start, and less on these clusters."""
    path, pts, mask = cluster_cases(seed=9, count=8)
    refiner = make_refiner('sqp')
    for i in range(8):
        q, p = path[i].numpy(), pts[i].numpy()
        start, ok = feasible_start(q, p, required(p, np.zeros(len(p)), D_SAFE, 5), 1.0)
        res = refiner.refine(q, p)
        assert ok and res.status == REFINE_SOLVED
        assert ((res.path - q) ** 2).sum() < ((start - q) ** 2).sum()


def test_sqp__returns_the_golden_answers_of_the_backend_before_its_speed_up():
    """
    The speed-up of issue 14 changed no answer: the paths of ``test/fixtures/sqp_golden.json``.

    They were made by the backend before it (checked equal bit for bit after it); 1e-9 m
    leaves room only for a platform's last bits. Regenerate with ``make_sqp_golden.py`` only
    for a deliberate change of what the backend returns.
    """
    import json
    from pathlib import Path

    golden = json.loads((Path(__file__).resolve().parent / 'fixtures' / 'sqp_golden.json')
                        .read_text())
    refiner = make_refiner('sqp')
    assert {r['used'] for r in golden['rows']} >= {'sqp', 'repair'}
    for row in golden['rows']:
        res = refiner.refine(np.array(row['path_ref']), np.array(row['points']).reshape(-1, 2),
                             np.array(row['margin']), golden['d_safe'])
        assert res.status == row['status'] and refiner.last_stats['used'] == row['used']
        np.testing.assert_allclose(res.path, np.array(row['path']), rtol=0.0, atol=1e-9)
        assert res.feasible
