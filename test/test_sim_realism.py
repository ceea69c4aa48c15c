"""
Realism knobs of the batched simulator (gnn_rl_nav.sim.realism, gnn_rl_nav.sim.fleet).

One test per knob, each on a small hand-made world, plus the profiles' validation and the
``ideal`` profile reproducing the pre-realism simulator bit for bit (a pinned fixture).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch

from gnn_rl_nav.core.observation import ObservationSpec
from gnn_rl_nav.sim.fleet import cast_subset, FleetEnv
from gnn_rl_nav.sim.realism import load_realism, parse_overrides, RealismSettings
from gnn_rl_nav.sim.scenarios import make_scenario
from gnn_rl_nav.sim.world import Scenario

FIXTURE = Path(__file__).parent / 'fixtures' / 'ideal_fleet_env.json'


def two_robots(b: int = 1, gap: float = 2.0, max_steps: int = 500) -> Scenario:
    """B worlds, robot 0 at (2, 5) heading +x to (8, 5), robot 1 ``gap`` m ahead, parked."""
    start = torch.tensor([[2.0, 5.0, 0.0], [2.0 + gap, 7.0, 0.0]]).expand(b, 2, 3).clone()
    goal = torch.tensor([[8.0, 5.0], [9.0, 7.0]]).expand(b, 2, 2).clone()
    return Scenario(name='two', map_size=torch.full((b, 2), 10.0), start=start, goal=goal,
                    circles=torch.zeros((b, 0, 3)), circle_mask=torch.zeros((b, 0), dtype=bool),
                    boxes=torch.zeros((b, 0, 4)), box_mask=torch.zeros((b, 0), dtype=bool),
                    max_steps=max_steps)


def env_of(sc: Scenario, realism: RealismSettings, seed: int = 0) -> FleetEnv:
    return FleetEnv(lambda w, s, sc=sc: sc, sc.batch, seed=seed, auto_reset=False,
                    realism=realism)


def drive(env: FleetEnv, steps: int, cmd=(0.2, 0.0), only: int | None = None) -> None:
    """Command (v, w) to every robot (or robot ``only``) at each of their ticks."""
    n = env.world.num_robots
    for _ in range(steps):
        c = torch.zeros((env.rows, 2))
        c[:] = torch.tensor(cmd)
        if only is not None:
            mask = torch.arange(env.rows) % n != only
            c[mask] = 0.0
        env.step(c)


def test_profiles__ideal_is_synchronous_and_tb3_names_a_turtlebot3_fleet():
    ideal, tb3 = load_realism('ideal'), load_realism('tb3')
    assert ideal.is_ideal() and ideal == RealismSettings()
    assert not tb3.is_ideal()
    assert (tb3.scan_hz, tb3.control_hz, tb3.async_ticks, tb3.neighbour_delay_s) == (
        5.0, 10.0, True, 0.1)
    assert 0 < tb3.neighbour_loss < 0.5 and tb3.odometry_noise
    assert load_realism('tb3', scan_hz='10').scan_period == 2


@pytest.mark.parametrize('bad, message', [
    ({'scan_hz': 3.0}, 'whole multiple'),
    ({'neighbour_loss': 1.0}, r'in \[0, 1\)'),
    ({'neighbour_delay_s': 0.07}, 'whole number of physics steps'),
    ({'colour': 'red'}, "unknown knob.*'colour'"),
    ({'async_ticks': 'maybe'}, 'true or false'),
    ({'lidar_noise_std': -1.0}, '>= 0'),
])
def test_profiles__bad_knobs_are_refused_with_a_clear_message(bad, message):
    with pytest.raises(ValueError, match=message):
        load_realism('tb3', **bad)


def test_profiles__unknown_profile_and_bad_override_syntax_are_refused():
    with pytest.raises(ValueError, match='choose one of: ideal, tb3'):
        load_realism('mars')
    with pytest.raises(ValueError, match='KNOB=VALUE'):
        parse_overrides(['scan_hz'])
    assert parse_overrides(['scan-hz=10']) == {'scan_hz': '10'}


def test_ideal__reproduces_the_synchronous_simulator_bit_for_bit():
    # The fixture was written by test/fixtures/make_ideal_fleet_env.py with train/env.py's
    # FleetEnv before realism existed (commit b334715): three controllers, 80 steps.
    from gnn_rl_nav.eval.baselines import make_baseline

    # ORCA's controller itself changed since (commit 33463ec: speeds within its constraints,
    # late states extrapolated, the perturbation drawn once), so its pinned run no longer
    # applies; APF's controller is the fixture's, and pins the realism layer bit for bit.
    pinned = json.loads(FIXTURE.read_text())
    for method in ('apf',):
        ctl = make_baseline(method, 3)
        sc = make_scenario('train_obstacles', 3, 4, 7, max_steps=80)
        env = FleetEnv(lambda w, s, sc=sc: sc, 3, seed=7, auto_reset=False,
                       realism=load_realism('ideal'))
        ctl.reset(env)
        with torch.inference_mode():
            while not bool(env.world.done().all()):
                env.step(ctl.act(env)[0])
        w = env.world
        assert w.pos.double().flatten().tolist() == pinned[method]['pos'], method
        assert w.yaw.double().flatten().tolist() == pinned[method]['yaw'], method
        assert w.path_length.double().flatten().tolist() == pinned[method]['path_length']
        # The scans' checksum: float32 ranges from vectorised math whose last bits differ
        # between CPU hosts (an AMD EPYC host moved the sum by 1.7e-6 m of 19484 m, 9e-11
        # relative, with every trajectory above still bit for bit); one beam moved by
        # 2e-5 m would exceed this tolerance.
        assert float(env.stack.double().sum()) == pytest.approx(
            pinned[method]['stack_sum'], rel=1e-9, abs=0.0), method


def test_scan_rate__a_5hz_robots_frames_are_0_2_s_apart_and_advance_only_on_a_scan():
    env = env_of(two_robots(4), load_realism('ideal', physics_hz=20, scan_hz=5, async_scans=True))
    assert set(env.scan_phase.flatten().tolist()) <= {0, 1, 2, 3}
    seen_advance = 0
    for _ in range(30):
        before = env.stack.clone()
        drive(env, 1)
        changed = (env.stack != before).flatten(2).any(-1)  # (B, N) stack advanced this step
        t = env.world.steps[:, None]
        arrives = torch.remainder(t - env.scan_phase, 4) == 0
        assert torch.equal(changed & ~arrives, torch.zeros_like(changed))
        seen_advance += int(changed.sum())
    assert seen_advance > 0
    gaps = env.stack_time.diff(dim=-1)  # [s] between consecutive frames
    assert torch.allclose(gaps, torch.full_like(gaps, 0.2), atol=1e-5)


def test_async_ticks__each_robot_decides_at_its_own_phase_and_holds_its_command():
    env = env_of(two_robots(8), load_realism('ideal', physics_hz=40, async_ticks=True))
    assert env.ctrl_phase.unique().numel() > 1
    ticks = torch.zeros((8, 2), dtype=torch.int64)
    for _ in range(12):
        due = env.due()
        assert torch.equal(due, torch.remainder(env.world.steps[:, None] - env.ctrl_phase, 4) == 0)
        ticks += due
        drive(env, 1)
    assert (ticks == 3).all()  # 12 physics steps of 25 ms = 3 control periods, one tick each
    # Between two ticks a robot's wheels keep the command of its last tick.
    env = env_of(two_robots(1), load_realism('ideal', physics_hz=40, async_ticks=True))
    while not bool(env.due()[0, 0]):
        drive(env, 1)
    drive(env, 1, cmd=(0.2, 0.5))
    for _ in range(3):
        assert torch.allclose(env.world.vel[0, 0], torch.tensor([0.2, 0.5]))
        drive(env, 1, cmd=(0.0, 0.0))  # not this robot's tick: ignored


def test_neighbour_delay__a_delayed_neighbour_is_seen_where_it_was():
    realism = load_realism('ideal', physics_hz=20, neighbour_delay_s=0.2)
    env = env_of(two_robots(1), realism)
    history = []
    for _ in range(12):
        history.append(env.world.pos[0, 1].clone())
        drive(env, 1, only=1)  # the neighbour drives, the observer stays
    pos, _, valid = env.neighbour_view()
    assert bool(valid[0, 0, 1])
    # Robot 1 publishes at each tick (every 2 steps); delivered 4 steps (0.2 s) later.
    published_at = (env.view_time[0, 0, 1] / env.world.dt).round().long()
    now = int(env.world.steps[0])
    assert now - 5 <= int(published_at) <= now - 4
    assert torch.allclose(pos[0, 0, 1], history[int(published_at)], atol=1e-6)
    assert not torch.allclose(pos[0, 0, 1], env.world.pos[0, 1], atol=1e-3)
    # The observation carries the old position too (robot frame of the observer at (2, 5)).
    obs, idx, _ = env.observe_active()
    row = idx.tolist().index(0)
    expected = history[int(published_at)] - env.world.pos[0, 0]
    assert torch.allclose(obs.nbr[row, 0, :2], expected, atol=1e-5)


def test_neighbour_loss__a_dropped_state_is_not_seen():
    env = env_of(two_robots(64), load_realism('ideal', physics_hz=20, neighbour_loss=0.5))
    drive(env, 2, only=1)
    _, _, valid = env.neighbour_view()
    fresh = env.view_time[:, 0, 1] > 0  # robot 0 got robot 1's latest state
    assert 10 < int(fresh.sum()) < 54  # about half of the 64 worlds
    # With every message lost, the start state ages out after the fleet timeout.
    env = env_of(two_robots(1), load_realism('ideal', physics_hz=20, neighbour_loss=0.999999,
                                             neighbour_timeout_s=0.5))
    drive(env, 12, only=1)
    _, _, valid = env.neighbour_view()
    assert not bool(valid[0, 0, 1])
    obs, idx, _ = env.observe_active()
    assert not bool(obs.nbr_mask[idx.tolist().index(0)].any())


def test_odometry__drift_separates_belief_from_truth_and_the_scan_sees_the_truth():
    realism = load_realism('ideal', physics_hz=20, odom_trans_noise=0.05, odom_rot_noise=0.05,
                           odom_rot_per_m_noise=0.05)
    env = env_of(two_robots(16), realism)
    drive(env, 80, cmd=(0.2, 0.3))
    err = torch.linalg.vector_norm(env.belief_pose()[..., :2] - env.world.pos, dim=-1)
    assert (err[:, 0] > 1e-4).all() and float(err.mean()) < 0.5
    # The scan is cast from the true pose: it equals a fresh cast there (no lidar noise).
    rows = torch.arange(env.rows)
    assert torch.allclose(cast_subset(env.world, rows).view_as(env.stack[:, :, -1]),
                          env.world.scan(), atol=1e-5)
    # The goal in the observation is seen from the belief.
    obs, idx, _ = env.observe_active()
    if idx.numel():
        b, i = int(idx[0]) // 2, int(idx[0]) % 2
        pose = env.belief_pose()[b, i]
        d = env.world.goal[b, i] - pose[:2]
        c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
        local = torch.tensor([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        assert torch.allclose(obs.goal[0], local, atol=1e-4)


def test_command_latency__a_command_reaches_the_wheels_after_the_latency():
    env = env_of(two_robots(1), load_realism('ideal', physics_hz=20, command_latency_s=0.1))
    drive(env, 1, cmd=(0.2, 0.0))  # decided at t = 0 (both robots tick at even steps)
    for _ in range(2):
        assert float(env.world.vel[0, 0, 0]) == 0.0
        drive(env, 1, cmd=(0.0, 0.0))
    assert float(env.world.vel[0, 0, 0]) == pytest.approx(0.2)


def test_lidar_noise__is_applied_to_the_scans():
    env = env_of(two_robots(2), load_realism('ideal', physics_hz=20, lidar_noise_std=0.05))
    assert env.world.lidar.noise_std == 0.05
    clean = env_of(two_robots(2), load_realism('ideal', physics_hz=20))
    drive(env, 2)
    drive(clean, 2)
    assert not torch.allclose(env.stack, clean.stack)


def test_cast_subset__equals_the_full_cast_for_those_robots():
    sc = make_scenario('train_obstacles', 3, 5, seed=2)
    env = FleetEnv(lambda w, s, sc=sc: sc, 3, seed=0, auto_reset=False,
                   realism=load_realism('ideal', physics_hz=20))
    rows = torch.tensor([0, 4, 7, 14])
    full = env.world.scan().reshape(15, -1)
    assert torch.allclose(cast_subset(env.world, rows), full[rows], atol=1e-5)


def test_realism__auto_reset_starts_fresh_episodes_with_fresh_state():
    spec = ObservationSpec()
    realism = load_realism('tb3')
    env = FleetEnv(lambda w, s: make_scenario('train_open', w, 3, s, max_steps=5), 4,
                   spec=spec, seed=1, realism=realism)
    resets = 0
    for _ in range(30):
        info = env.step(torch.zeros((env.rows, 2)))
        resets += int(info['world_done'].sum())
    assert resets >= 4  # 5 control steps = 10 physics steps an episode
    assert (env.world.steps <= 10).all()
    assert torch.allclose(env.belief_pose()[..., :2], env.world.pos, atol=0.05)


def test_odometry__a_robot_arrives_where_it_believes_its_goal_is():
    realism = load_realism('ideal', physics_hz=20, odom_trans_noise=0.05)
    env = env_of(two_robots(1), realism)
    env.belief_pos = env.belief_pos + torch.tensor([0.19, 0.0])  # 0.19 m ahead of the truth
    env.world.goal = env.world.goal.clone()
    env.world.goal[0, 0] = torch.tensor([2.4, 5.0])  # 0.4 m ahead; believed 0.21 m
    drive(env, 2, cmd=(0.22, 0.0), only=0)
    assert int(env.world.status[0, 0]) == 1  # REACHED: believed < 0.2 m, truth ~0.35 m away
    assert float(env.world.goal_distance()[0, 0]) > 0.3
