"""The robot's torch-free pipeline (onnxruntime + numpy) decides what the torch one decides."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest
from sim_obs import rollout
import torch

from gnn_rl_nav.core import apf, follower, observation
from gnn_rl_nav.core import runtime as rt
from gnn_rl_nav.core.navigator import Navigator, NavigatorSettings
from gnn_rl_nav.core.observation import ObservationSpec
from gnn_rl_nav.core.onnx_policy import OnnxPolicy
from gnn_rl_nav.core.policy import GnnPolicy, PolicyFileError
from gnn_rl_nav.core.settings import FollowerSettings
from gnn_rl_nav.resources import policy_path

SPEC = ObservationSpec()
CMD_TOLERANCE = 1e-5  # [m/s], [rad/s]


@pytest.fixture(scope='module')
def policies():
    pt = policy_path('gnn-rl-apf.pt')
    return GnnPolicy.load(pt), OnnxPolicy.load(pt.with_suffix('.onnx'))


def _random_world(b: int, m: int, seed: int):
    g = np.random.default_rng(seed)
    scan = g.uniform(SPEC.range_min, SPEC.range_max, (b, SPEC.frames, SPEC.beams))
    scan[g.random(scan.shape) < 0.4] = SPEC.range_max
    pose = np.concatenate((g.uniform(-8, 8, (b, 2)), g.uniform(-np.pi, np.pi, (b, 1))), 1)
    vel = np.stack((g.uniform(0, 0.22, b), g.uniform(-2.84, 2.84, b)), 1)
    goal = g.uniform(-10, 10, (b, 2))
    other_pos = pose[:, None, :2] + g.uniform(-4.5, 4.5, (b, m, 2))
    other_vel = g.uniform(-0.22, 0.22, (b, m, 2))
    other_mask = g.random((b, m)) < 0.7
    return tuple(x.astype(np.float32) for x in (scan, pose, vel, goal, other_pos, other_vel)) \
        + (other_mask,)


def _close(a, b, tol=1e-5):
    a = a.numpy() if torch.is_tensor(a) else a
    b = b.numpy() if torch.is_tensor(b) else b
    assert a.shape == b.shape and a.dtype == b.dtype, (a.shape, b.shape, a.dtype, b.dtype)
    if a.dtype == bool:
        assert (a == b).all()
    else:
        assert float(np.abs(a.astype(np.float64) - b.astype(np.float64)).max()) <= tol


@pytest.mark.parametrize('m', [0, 3, 12])
def test_build_observation__numpy_is_the_torch_observation(m):
    world = _random_world(64, m, seed=m)
    ours = rt.build_observation(*world, SPEC)
    theirs = observation.build_observation(*(torch.from_numpy(x) for x in world), SPEC)
    for field in ('scan', 'goal', 'vel', 'nbr', 'nbr_mask'):
        _close(getattr(ours, field), getattr(theirs, field), 2e-6)


def test_apf_and_follower__numpy_is_the_torch_code():
    g = np.random.default_rng(1)
    world = _random_world(128, 6, seed=2)
    obs = rt.build_observation(*world, SPEC)
    path = np.cumsum(g.uniform(-0.25, 0.25, (128, 5, 2)), 1).astype(np.float32)
    k_rep = g.uniform(0, 0.01, 128).astype(np.float32)
    points, mask, margin = rt.obstacles(obs, SPEC, 0.105)
    t = [torch.from_numpy(x) for x in (path, points, mask, k_rep, margin)]
    t_pts, t_mask = observation.scan_points(torch.from_numpy(obs.scan), SPEC)
    _close(points[:, :SPEC.beams], t_pts)
    _close(mask[:, :SPEC.beams], t_mask)
    ours = rt.apply_apf(path, points, mask, k_rep, 0.5, margin, 0.3)
    _close(ours, apf.apply_apf(t[0], t[1], t[2], t[3], 0.5, t[4], 0.3))
    for tangential in (0.5, 1.0):  # the clockwise term (apf_tangential)
        turned = rt.apply_apf(path, points, mask, k_rep, 0.5, margin, 0.3, tangential)
        assert np.abs(turned - ours).max() > 1e-3  # the term moved something
        _close(turned, apf.apply_apf(t[0], t[1], t[2], t[3], 0.5, t[4], 0.3, tangential))
    # the goal factor (apf_goal_radius): goals at the path points' scale, some on a point
    goal = (path[:, -1] + g.uniform(-0.3, 0.3, (128, 2))).astype(np.float32)
    goal[:8] = path[:8, 2]
    faded = rt.apply_apf(path, points, mask, k_rep, 0.5, margin, 0.3, 0.5, goal, 0.6)
    assert np.abs(faded - rt.apply_apf(path, points, mask, k_rep, 0.5, margin, 0.3, 0.5)).max() \
        > 1e-3  # the factor moved something
    np.testing.assert_array_equal(faded[:8, 2], path[:8, 2])  # a point on its goal stays
    _close(faded, apf.apply_apf(t[0], t[1], t[2], t[3], 0.5, t[4], 0.3, 0.5,
                                torch.from_numpy(goal), 0.6))
    # the prediction (apf_predict_s): neighbour velocities, scan points on their bodies
    t_nbr, t_nmask = torch.from_numpy(obs.nbr), torch.from_numpy(obs.nbr_mask)
    vel = rt.obstacle_velocities(points, mask, obs.nbr, obs.nbr_mask, 0.105)
    _close(vel, apf.obstacle_velocities(t[1], t[2], t_nbr, t_nmask, 0.105))
    assert (np.abs(vel[:, :SPEC.beams]).sum(-1) > 0).sum() >= 20  # scan points on a body
    for horizon in (1.0, 2.0):
        ahead = rt.apply_apf(path, points, mask, k_rep, 0.5, margin, 0.3, 0.5, goal, 0.6, vel,
                             0.22, horizon)
        assert np.abs(ahead - faded).max() > 1e-3  # the prediction moved something
        _close(ahead, apf.apply_apf(t[0], t[1], t[2], t[3], 0.5, t[4], 0.3, 0.5,
                                    torch.from_numpy(goal), 0.6, torch.from_numpy(vel), 0.22,
                                    horizon))
    short, longer = FollowerSettings(max_lookahead=0.3), FollowerSettings(max_lookahead=0.8)
    for settings in (short, longer, FollowerSettings.waffle()):
        for p in (path, ours, path[:, :1] * 0.1, np.zeros_like(path)):
            _close(rt.follow(p, settings), follower.follow(torch.from_numpy(p), settings))
    # the longer lookahead's chord check (max_lookahead): the same choice on both sides
    required = margin + 0.2
    sparse = mask.copy()
    sparse[:64, :SPEC.beams] = False  # half the rows see only their neighbours: clear chords
    chords = (points, sparse, required)
    t_chords = (t[1], torch.from_numpy(sparse), torch.from_numpy(required))
    for p in (path, ours):
        got = rt.follow(p, longer, chords)
        _close(got, follower.follow(torch.from_numpy(p), longer, t_chords))
        assert np.abs(got - rt.follow(p, short, chords)).max() > 1e-3  # it chose a farther point
    # the creep guard (guard_horizon): rows inside d_safe of a near point are cut alike
    near = points * 0.25  # every obstacle point four times nearer: many rows inside d_safe
    t_near = (torch.from_numpy(near), torch.from_numpy(mask), torch.from_numpy(required))
    for p in (path, ours):
        got = rt.follow(p, longer, (near, mask, required))
        _close(got, follower.follow(torch.from_numpy(p), longer, t_near))
        unguarded = rt.follow(p, FollowerSettings(guard_horizon=0.0), (near, mask, required))
        assert (got[:, 0] < unguarded[:, 0] - 1e-3).sum() >= 5  # the guard cut some speeds
    # the escape: held and stopped (refinement failed) rows inside d_safe leave alike
    out, valid = rt.escape(near, mask, required, longer)
    t_out, t_valid = follower.escape(*t_near, longer)
    _close(out, t_out)
    np.testing.assert_array_equal(valid, t_valid.numpy())
    assert valid.sum() >= 5 and (~valid).sum() >= 5 and (out[valid, 0] > 1e-3).sum() >= 5
    stopped = g.random(128) < 0.3
    for p in (path, ours):
        got = rt.follow(p, longer, (near, mask, required), stopped)
        t_got = follower.follow(torch.from_numpy(p), longer, t_near, torch.from_numpy(stopped))
        _close(got, t_got)


@pytest.mark.parametrize('method, solver', [('gnn-rl', 'sqp'), ('gnn-rl-apf', 'sqp'),
                                            ('gnn-rl-apf-lagrangian', 'sqp'),
                                            ('gnn-rl-apf-lagrangian', 'ipopt')])
def test_pipeline__same_commands_as_torch_over_simulator_episodes(policies, method, solver):
    policy, onnx = policies
    # d_safe 0.3 m: the refinement has work in many of these rows, not only near obstacles
    # The clockwise APF term on the APF-only variant (with it on, these 30 steps need no
    # refinement, and the refined variant's case would prove nothing).
    # The follower's longer lookahead off (max_lookahead 0.3): with it these episodes' 30 steps
    # need no refinement (the cluttered-scan cases below run the default follower).
    settings = NavigatorSettings(method=method, refine_solver=solver, d_safe=0.3,
                                 apf_tangential=0.5 if method == 'gnn-rl-apf' else 0.0,
                                 follower=FollowerSettings(max_lookahead=0.3))
    torch_nav, onnx_nav = Navigator(policy, settings), rt.OnnxNavigator(onnx, settings)
    # Ipopt is capped at 10 iterations (not converged): float32 rounding in the APF stage moves
    # its answer (2e-5 here, 0.02 rad/s on another machine in one row); the others agree to
    # CMD_TOLERANCE on every row.
    capped = solver == 'ipopt' and method == 'gnn-rl-apf-lagrangian'
    tolerance = 1e-4 if capped else CMD_TOLERANCE
    rows, refined, agree, same = 0, 0, 0, 0
    for inputs in rollout(torch_nav, 'sparse', 2, 8, 30, seed=4):
        t_obs = inputs.torch_observation(SPEC)
        n_obs = rt.build_observation(inputs.scan, inputs.pose, inputs.vel, inputs.goal,
                                     inputs.other_pos, inputs.other_vel, inputs.other_mask, SPEC)
        want, full = torch_nav.act(t_obs), onnx_nav.act(n_obs)
        # The exported network gives the torch network's path (export parity, 1e-5) ...
        _close(full.path_rl, want.path_rl, 1e-5)
        _close(full.k_rep, want.k_rep, 1e-5)
        # ... and on the torch network's output the numpy APF, refinement and follower give
        # the torch pipeline's path and command. (Fed the ONNX output instead, the refinement
        # can stop a small step elsewhere, or at a tie between two start candidates pick the
        # other: counted below, not hidden.)
        got = onnx_nav.act(n_obs, (want.raw_action.numpy(), want.path_rl.numpy(),
                                   want.k_rep.numpy()))
        assert (got.status == want.status.numpy()).all()
        points, mask, margin = rt.obstacles(n_obs, SPEC, settings.robot_radius)
        if capped:  # the same decisions, verified paths, the same commands on most rows
            same += int((np.abs(got.cmd - want.cmd.numpy()).max(1) <= tolerance).sum())
            _verified(got, want, (points, mask, margin), settings.d_safe)
        else:
            _close(got.cmd, want.cmd, tolerance)
            _close(got.path, want.path, tolerance)
            same += len(got.cmd)
        agree += int((np.abs(full.cmd - want.cmd.numpy()).max(1) <= tolerance).sum())
        rows += len(got.cmd)
        apf_path = onnx_nav.apf(got.path_rl, got.k_rep, n_obs, points, mask, margin)
        refined += int((np.abs(got.path - apf_path).max((1, 2)) > 1e-4).sum())
    assert rows >= 300
    assert same >= 0.97 * rows, f'the numpy downstream agreed on {same} of {rows} rows'
    assert agree >= 0.97 * rows, f'the whole ONNX pipeline agreed on {agree} of {rows} rows'
    if method == 'gnn-rl-apf-lagrangian':
        assert refined > 0, 'no row needed the refinement: the case proves nothing'


def _cluttered(policies, solver):
    """60 rows of cluttered random scans: the torch and the numpy decision, and who refined."""
    policy, onnx = policies
    settings = NavigatorSettings(refine_solver=solver)
    world = list(_random_world(60, 6, seed=7))
    world[0] = np.maximum(world[0], 0.45)  # clutter, but not on top of the robot
    n_obs = rt.build_observation(*world, SPEC)
    t_obs = observation.build_observation(*(torch.from_numpy(x) for x in world), SPEC)
    want = Navigator(policy, settings).act(t_obs)
    onnx_nav = rt.OnnxNavigator(onnx, settings)
    full = onnx_nav.act(n_obs)
    _close(full.path_rl, want.path_rl, 1e-5)  # the exported network (see the episodes test)
    got = onnx_nav.act(n_obs, (
        want.raw_action.numpy(), want.path_rl.numpy(), want.k_rep.numpy()))
    assert (np.abs(full.path - want.path.numpy()).max((1, 2)) <= 1e-3).mean() >= 0.95
    points, mask, margin = rt.obstacles(n_obs, SPEC, settings.robot_radius)
    apf_path = onnx_nav.apf(got.path_rl, got.k_rep, n_obs, points, mask, margin)
    moved = np.abs(got.path - apf_path).max((1, 2)) > 1e-4
    assert moved.sum() >= 5, 'too few rows refined: the case proves nothing'
    assert (got.status == want.status.numpy()).all()
    return got, want, (points, mask, margin, settings.d_safe)


def _verified(got, want, obstacles, d_safe) -> None:
    """Both sides' paths keep d_safe wherever the refinement did not fail."""
    from gnn_rl_nav.core.refine import constraint_clearance, RefineSettings

    points, mask, margin = (torch.from_numpy(x) for x in obstacles)
    ok = torch.from_numpy(got.status != rt.REFINE_FAILED_STOP)
    for path in (torch.from_numpy(got.path), want.path):
        clear = constraint_clearance(path, points, mask, margin, d_safe)
        assert bool((clear[ok] >= -RefineSettings().feas_tol).all())


def test_pipeline__same_sqp_refined_paths_as_torch_in_cluttered_scans(policies):
    from gnn_rl_nav.core.refine import SqpSettings

    got, want, _ = _cluttered(policies, 'sqp')
    # The SQP stops when a step moves no coordinate by more than step_tol; inputs that differ
    # by float32 rounding can stop it one small step apart.
    tolerance = 10 * SqpSettings().step_tol
    _close(got.path, want.path, tolerance)
    _close(got.cmd, want.cmd, tolerance)


def test_pipeline__ipopt_refined_paths_keep_d_safe_like_torch_in_cluttered_scans(policies):
    from gnn_rl_nav.core.refine import constraint_clearance, RefineSettings

    # Ipopt is capped at 10 iterations, so its answer is not converged and moves with the
    # inputs' rounding: the same decisions (status) and a verified path on both sides.
    got, want, (points, mask, margin, d_safe) = _cluttered(policies, 'ipopt')
    ok = got.status != rt.REFINE_FAILED_STOP
    tol = RefineSettings().feas_tol
    for path in (torch.from_numpy(got.path), want.path):
        clear = constraint_clearance(path, torch.from_numpy(points), torch.from_numpy(mask),
                                     torch.from_numpy(margin), d_safe)
        assert bool((clear[torch.from_numpy(ok)] >= -tol).all())


def test_pipeline__bad_rows_stop_and_good_rows_drive(policies):
    _, onnx = policies
    world = list(_random_world(3, 2, seed=5))
    world[3] = np.array([[3.0, 0.0], [3.0, 0.0], [0.05, 0.0]], dtype=np.float32)
    world[1][:, :] = 0.0
    world[0][1, 0, 5] = np.nan
    nav = rt.OnnxNavigator(onnx, NavigatorSettings(method='gnn-rl-apf'))
    d = nav.act(rt.build_observation(*world, SPEC))
    assert list(d.status) == [rt.OK, rt.INVALID_INPUT, rt.AT_GOAL]
    assert (d.cmd[1:] == 0).all() and np.isfinite(d.cmd).all() and d.cmd[0, 0] > 0


def test_load_navigator__picks_onnx_beside_the_pt_and_refuses_a_stale_one(tmp_path, policies):
    policy, _ = policies
    nav, used = rt.load_navigator(policy_path('gnn-rl-apf.pt'))
    assert nav.backend == 'onnx' and used.suffix == '.onnx'
    nav, used = rt.load_navigator(policy_path('gnn-rl-apf.pt'), inference='torch')
    assert nav.backend == 'torch' and used.suffix == '.pt'
    pt = tmp_path / 'p.pt'
    policy.save(pt, meta=policy.meta)
    nav, used = rt.load_navigator(pt)  # auto without an .onnx: torch
    assert nav.backend == 'torch'
    with pytest.raises(PolicyFileError, match='does not exist.*gnn-rl-nav export'):
        rt.load_navigator(pt, inference='onnx')
    (tmp_path / 'p.onnx').write_bytes(policy_path('gnn-rl-apf.onnx').read_bytes())
    GnnPolicy(policy.config).save(pt)  # other weights: the .onnx beside it is stale
    with pytest.raises(PolicyFileError, match='stale'):
        rt.load_navigator(pt)
    with pytest.raises(ValueError, match='inference must be one of'):
        rt.load_navigator(pt, inference='tpu')


def test_backends__answer_the_same_through_the_node_interface(policies):
    settings = NavigatorSettings(refine_solver='sqp')
    onnx_nav, _ = rt.load_navigator(policy_path('gnn-rl-apf.pt'), settings, 'onnx')
    torch_nav, _ = rt.load_navigator(policy_path('gnn-rl-apf.pt'), settings, 'torch')
    a, b = rt.warm_up(onnx_nav, SPEC), rt.warm_up(torch_nav, SPEC)
    _close(a.cmd, b.cmd, CMD_TOLERANCE)
    assert a.status[0] == b.status[0] and a.neighbours_used[0] == 0
    changed = onnx_nav.with_settings(settings.with_changes(method='gnn-rl-apf'))
    assert changed.policy is onnx_nav.policy and changed.settings.method == 'gnn-rl-apf'


def test_runtime__decides_with_torch_unimportable():
    code = textwrap.dedent("""
        import sys
        sys.modules['torch'] = None
        from gnn_rl_nav.core.navigator import NavigatorSettings
        from gnn_rl_nav.core.observation import ObservationSpec
        from gnn_rl_nav.core.runtime import load_navigator, warm_up
        from gnn_rl_nav.resources import policy_path
        nav, used = load_navigator(policy_path('gnn-rl-apf.pt'),
                                   NavigatorSettings(refine_solver='sqp'))
        d = warm_up(nav, ObservationSpec())
        print(nav.backend, used.name, int(d.status[0]), float(d.cmd[0, 1]),
              'casadi' in sys.modules)
    """)
    # core.navigator holds the torch Navigator: the settings come from core.settings instead
    code = code.replace('core.navigator import', 'core.settings import')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    backend, name, status, w, casadi = done.stdout.split()
    assert (backend, name, casadi) == ('onnx', 'gnn-rl-apf.onnx', 'False')
    assert int(status) in (rt.OK, rt.REFINE_FAILED_STOP) and np.isfinite(float(w))


def test_navigator_node__does_not_load_torch_or_casadi_where_they_are_installed():
    # A torch import anywhere in the node's imports costs ~240 MB of RSS and a second of CPU.
    code = ('import sys; import gnn_rl_nav.ros.navigator_node; '
            'print(sorted(m for m in ("torch", "casadi") if m in sys.modules))')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ['[]'], done.stdout


def test_bench_latency__times_the_torch_and_the_onnx_pipeline():
    from gnn_rl_nav.apps.bench import latency

    out = latency(samples=2, configs=1, neighbours=(3,), solvers=('sqp',), progress=False,
                  refine_rows=False)
    got = {(r['method'], r['inference']) for r in out['rows']}
    assert got == {(m, b) for m in ('gnn-rl', 'gnn-rl-apf', 'gnn-rl-apf-lagrangian')
                   for b in ('torch', 'onnx')}
    assert all(r['p50_ms'] > 0 for r in out['rows'])
