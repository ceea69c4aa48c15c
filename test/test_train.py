"""Trainer: GAE against hand values, reward terms against Eq. 5-8, the real CLI smoke run."""

import json
import math
from pathlib import Path
import subprocess
import sys

import pytest
import torch

from gnn_rl_nav.core.navigator import Decision
from gnn_rl_nav.core.observation import ObservationBatch, ObservationSpec
from gnn_rl_nav.core.policy import GnnPolicy
from gnn_rl_nav.core.robot import BURGER
from gnn_rl_nav.train.env import reward, RewardSettings
from gnn_rl_nav.train.expert import Expert, to_raw
from gnn_rl_nav.train.ppo import gae, TrainSettings

ROOT = Path(__file__).resolve().parent.parent


def test_gae__matches_hand_computed_values_with_a_done_in_the_middle():
    gamma, lam = 0.9, 0.5
    r = torch.tensor([[1.0], [2.0], [3.0]])
    v = torch.tensor([[0.5], [1.0], [1.5]])
    d = torch.tensor([[0.0], [1.0], [0.0]])
    nv = torch.tensor([2.0])
    adv = gae(r, v, d, nv, gamma, lam)
    d2 = 3.0 + gamma * 2.0 - 1.5  # bootstrap from next_value
    d1 = 2.0 - 1.0  # episode ended at t=1: no bootstrap
    d0 = 1.0 + gamma * 1.0 - 0.5
    a1 = d1
    a0 = d0 + gamma * lam * a1
    assert adv[:, 0].tolist() == pytest.approx([a0, a1, d2])


def _case(path, goal, scan_value=3.5, collided=False, reached=False, active=True):
    spec = ObservationSpec()
    scan = torch.full((1, 3, 180), scan_value)
    obs = ObservationBatch(scan, torch.tensor([goal]), torch.zeros(1, 2), torch.zeros(1, 6, 4),
                           torch.zeros(1, 6, dtype=torch.bool))
    p = torch.tensor([path])
    dec = Decision(cmd=torch.zeros(1, 2), path=p, path_rl=p, k_rep=torch.zeros(1),
                   status=torch.zeros(1, dtype=torch.int64), raw_action=torch.zeros(1, 11),
                   compute_ms=0.0)
    info = {'was_active': torch.tensor([active]), 'newly_collided': torch.tensor([collided]),
            'newly_reached': torch.tensor([reached])}
    return obs, dec, info, spec


def test_reward__goal_term_is_eq_7_and_smoothness_is_eq_8():
    path = [[0.2, 0.0], [0.4, 0.0]]
    obs, dec, info, spec = _case(path, [1.0, 0.0])
    phi = torch.tensor([[0.1, -0.2]])
    st = RewardSettings(arrival_bonus=0.0)
    r = reward(obs, dec, phi, info, st, spec, BURGER.radius)
    r_g = (1.0 - 0.8) / 1 + (1.0 - 0.6) / 2  # Eq. 7
    r_s = -5e-4 * (0.1**2 + 0.2**2)  # Eq. 8
    assert r.item() == pytest.approx(r_g + r_s, rel=1e-5)


def test_reward__collision_and_path_through_scan_points_cost_30_each():
    path = [[0.2, 0.0], [0.4, 0.0]]
    st = RewardSettings(arrival_bonus=0.0, goal_weight=0.0, smooth_weight=0.0)
    phi = torch.zeros(1, 2)
    obs, dec, info, spec = _case(path, [1.0, 0.0], collided=True)
    assert reward(obs, dec, phi, info, st, spec, BURGER.radius).item() == pytest.approx(-30.0)
    # every beam at 0.3 m: the path (which reaches 0.4 m ahead) passes through the ring
    obs, dec, info, spec = _case(path, [1.0, 0.0], scan_value=0.3)
    assert reward(obs, dec, phi, info, st, spec, BURGER.radius).item() == pytest.approx(-30.0)
    obs, dec, info, spec = _case(path, [1.0, 0.0], active=False, collided=True)
    assert reward(obs, dec, phi, info, st, spec, BURGER.radius).item() == 0.0


def test_reward__arrival_bonus_is_a_named_extra_term():
    obs, dec, info, spec = _case([[0.1, 0.0]], [0.1, 0.0], reached=True)
    st = RewardSettings(arrival_bonus=10.0, goal_weight=0.0)
    assert reward(obs, dec, torch.zeros(1, 1), info, st, spec, BURGER.radius).item() == 10.0


def test_expert__raw_actions_decode_back_to_its_path():
    policy = GnnPolicy()
    cfg = policy.config
    rho = torch.full((2, 5), 0.2)
    phi = torch.tensor([[0.5, 0.1, 0.0, -0.1, 0.0], [-2.0, 0.0, 0.2, 0.0, 0.0]])
    out = policy.decode(to_raw(rho, phi, torch.full((2,), 0.5), cfg))
    assert torch.allclose(out['rho'], rho, atol=1e-5)
    assert torch.allclose(out['phi'], phi, atol=1e-5)
    assert torch.allclose(out['k_rep'], torch.full((2,), 0.5 * cfg.k_rep_max))


def test_expert__heads_for_the_goal_in_the_open_and_around_a_wall():
    policy = GnnPolicy()
    expert = Expert(policy.config)
    scan = torch.full((2, 3, 180), 3.5)
    scan[1, :, 170:] = 0.5  # a wall ahead-right..ahead
    scan[1, :, :10] = 0.5
    obs = ObservationBatch(scan, torch.tensor([[3.0, 1.0], [3.0, 0.0]]), torch.zeros(2, 2),
                           torch.zeros(2, 6, 4), torch.zeros(2, 6, dtype=torch.bool))
    path = policy.decode(expert(obs))['path']
    first = torch.atan2(path[:, 0, 1], path[:, 0, 0])
    assert first[0].item() == pytest.approx(math.atan2(1.0, 3.0), abs=0.3)
    assert abs(first[1].item()) > 0.3  # it does not drive straight into the wall


def test_settings__unknown_yaml_keys_are_refused(tmp_path):
    cfg = tmp_path / 'bad.yaml'
    cfg.write_text('method: gnn-rl\nlearning_rate: 0.1\n')
    with pytest.raises(ValueError, match='unknown training settings'):
        TrainSettings.from_yaml(cfg)
    for name in ('gnn-rl', 'gnn-rl-apf'):
        assert TrainSettings.from_yaml(ROOT / 'config' / 'train' / f'{name}.yaml').method == name


@pytest.mark.slow
def test_train_cli__tiny_run_writes_a_policy_and_resumes_from_its_checkpoint(tmp_path):
    cfg = tmp_path / 'tiny.yaml'
    cfg.write_text(
        'robots: [2, 3]\nworlds: [2, 1]\nbc_iterations: 2\nbc_rollout: 6\nbc_updates: 2\n'
        'total_steps: 60\nrollout: 6\nminibatch: 32\nepochs: 1\ncheckpoint_every: 1\n'
        'critic_warmup: 1\nthreads: 1\n')
    out = tmp_path / 'run'
    cmd = [sys.executable, '-m', 'gnn_rl_nav.cli', 'train', '--config', str(cfg), '--out',
           str(out), '--no-progress']
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    policy = GnnPolicy.load(out / 'policy.pt', expect=ObservationSpec())
    assert policy.meta['phase'] == 'done'
    steps = policy.meta['robot_steps']
    history = json.loads((out / 'history.json').read_text())
    assert [h['phase'] for h in history].count('bc') == 2
    # a longer budget continues from the checkpoint instead of starting over
    done = subprocess.run(cmd + ['--resume', '--total-steps', '120'], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert 'resumed from' in done.stdout
    resumed = GnnPolicy.load(out / 'policy.pt')
    assert resumed.meta['robot_steps'] > steps
    assert resumed.meta['bc_iterations'] == 2
    # shipping writes the card and re-exports the actor the robot runs (never a stale .onnx)
    dest = tmp_path / 'policies'
    done = subprocess.run([sys.executable, '-m', 'gnn_rl_nav.cli', 'ship', '--run', str(out),
                           '--name', 'gnn-rl-apf', '--dest', str(dest)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    from gnn_rl_nav.core.runtime import load_navigator

    _, used = load_navigator(dest / 'gnn-rl-apf.pt', inference='onnx')  # refuses a stale one
    assert used == dest / 'gnn-rl-apf.onnx'
    assert 'gnn-rl-apf.onnx' in (dest / 'gnn-rl-apf.md').read_text()


def test_train_cli__missing_config_is_a_one_line_error(tmp_path):
    done = subprocess.run([sys.executable, '-m', 'gnn_rl_nav.cli', 'train', '--config',
                           str(tmp_path / 'nope.yaml'), '--out', str(tmp_path / 'o')],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert 'nope.yaml does not exist' in done.stderr and 'Traceback' not in done.stderr


def test_fleet_env__finished_worlds_restart_with_their_first_scan_in_every_frame():
    from gnn_rl_nav.sim.fleet import FleetEnv
    from gnn_rl_nav.sim.scenarios import make_scenario

    env = FleetEnv(lambda w, s: make_scenario('train_open', w, 2, s, max_steps=15), 3, seed=0)
    first_goals = env.world.goal.clone()
    for _ in range(15):
        info = env.step(torch.zeros(env.rows, 2))
    assert info['world_done'].all() and info['done'].all()  # every robot timed out
    assert not torch.equal(env.world.goal, first_goals)  # new episodes
    assert (env.world.status == 0).all() and (env.world.steps == 0).all()
    fresh = env.world.scan()
    for k in range(env.spec.frames):
        assert torch.equal(env.stack[:, :, k], fresh)


def test_train_realism__groups_run_their_lock_step_profile_and_async_ticks_are_refused():
    from gnn_rl_nav.train.ppo import Fleet

    st = TrainSettings(robots=(2, 3), worlds=(2, 1), threads=1,
                       realism=('train', 'train:scan_hz=10.0'))
    fleet = Fleet(st)
    assert [g.realism.scan_hz for g in fleet.groups] == [5.0, 10.0]
    assert all(g.steps_per_control == 1 and not g.ideal for g in fleet.groups)
    stamps = []
    for _ in range(6):  # every step is one decision of every robot: rows never change
        obs = fleet.observe()
        assert obs.batch == 2 * 2 + 3
        info = fleet.step(torch.zeros(obs.batch, 2))
        assert info['was_active'].shape == (obs.batch,)
        stamps.append(fleet.groups[0].stack_time[0, 0].clone())
    gaps = stamps[-1][1:] - stamps[-1][:-1]  # the 5 Hz group's frames are 0.2 s apart
    assert torch.allclose(gaps, torch.full_like(gaps, 0.2), atol=1e-6)
    assert TrainSettings(realism=('ideal',)).realism == ('ideal',)
    with pytest.raises(ValueError, match='lock-step'):
        TrainSettings(realism=('tb3',))
    with pytest.raises(ValueError, match='unknown realism knob'):
        TrainSettings(realism=('train:scan_rate=5',))


def test_ship_card__a_run_started_from_a_shipped_policy_names_it_and_its_command(tmp_path):
    from gnn_rl_nav.core.policy import PolicyConfig
    from gnn_rl_nav.train.ship import write_card

    shipped = tmp_path / 'policies' / 'gnn-rl-apf.pt'  # no run folder (settings.json) beside it
    shipped.parent.mkdir()
    meta = {'method': 'gnn-rl-apf', 'seed': 2, 'robot_steps': 1000, 'wall_clock_h': 0.5,
            'bc_iterations': 20, 'ppo_iterations': 10, 'commit': 'abc'}
    GnnPolicy(PolicyConfig()).save(shipped, meta=meta)
    run = tmp_path / 'run'
    run.mkdir()
    GnnPolicy(PolicyConfig()).save(run / 'policy.pt', meta={**meta, 'seed': 3, 'robot_steps': 50})
    st = TrainSettings(init_policy=str(shipped), realism=('train', 'train:scan_hz=10.0'))
    (run / 'settings.json').write_text(json.dumps(st.to_dict(), default=str))
    (run / 'command.txt').write_text(
        'gnn-rl-nav train --config config/train/x-tb3.yaml --out run\n')
    (tmp_path / 'dest').mkdir()
    card = write_card(run, 'gnn-rl-apf', [], tmp_path / 'dest').read_text()
    assert '1. `(the policy shipped as ' in card and 'gnn-rl-apf.md' in card
    assert '2. `gnn-rl-nav train --config config/train/x-tb3.yaml --out run`' in card
    assert '**Total:** 1,050 robot-steps' in card
    assert 'Realism of the last stage' in card and 'train:scan_hz=10.0' in card


def _door_room(wall: bool):
    """One 6 m x 4 m world, a robot at (1, 2) facing +x, goal (5, 2), a door at y 3.0-3.8."""
    from gnn_rl_nav.sim.world import Scenario

    boxes = torch.tensor([[[2.9, 0.0, 3.1, 3.0]]]) if wall else torch.zeros(1, 0, 4)
    return Scenario(name='room', map_size=torch.tensor([[6.0, 4.0]]),
                    start=torch.tensor([[[1.0, 2.0, 0.0]]]), goal=torch.tensor([[[5.0, 2.0]]]),
                    circles=torch.zeros(1, 0, 3), circle_mask=torch.zeros(1, 0, dtype=torch.bool),
                    boxes=boxes, box_mask=torch.ones(boxes.shape[:2], dtype=torch.bool),
                    max_steps=600)


def test_privileged_expert__heads_for_the_door_when_a_wall_hides_the_goal():
    from gnn_rl_nav.sim.fleet import FleetEnv
    from gnn_rl_nav.train.expert import GoalDistance

    policy = GnnPolicy()
    expert = Expert(policy.config)
    for wall in (True, False):
        env = FleetEnv(lambda w, s, wall=wall: _door_room(wall), 1, seed=0)
        distance = GoalDistance(env)
        ends = torch.tensor([[[1.0, 0.0], [0.7, 0.7]]])  # straight at the wall, toward the door
        blocked, now, far = distance(ends)
        if not wall:  # the goal in sight: the teacher keeps the straight-line progress
            assert not blocked.any()
            continue
        assert blocked.all()
        around = 2 * math.hypot(2.0, 1.4)  # via the door's centre
        assert around * 0.95 < now[0].item() < around * 1.1
        assert (now[0] - far[0, 1]).item() > (now[0] - far[0, 0]).item() + 0.2
        obs = env.observe()
        path = policy.decode(expert(obs, distance))['path']
        assert math.atan2(path[0, 0, 1].item(), path[0, 0, 0].item()) > 0.3  # to the door
        plain = policy.decode(expert(obs))['path']  # the straight-line teacher: the wall
        assert abs(math.atan2(plain[0, 0, 1].item(), plain[0, 0, 0].item())) < 0.3


def test_train_fleet__privileged_teacher_answers_for_the_active_groups_rows():
    from gnn_rl_nav.train.ppo import Fleet

    fleet = Fleet(TrainSettings(robots=(2, 3), worlds=(2, 1), threads=1, curriculum_steps=10,
                                maps=('doorway',), map_weights=(1.0,), expert_geodesic=True))
    assert TrainSettings().expert_geodesic is False and Fleet(TrainSettings(
        robots=(2,), worlds=(1,), threads=1)).goal_distance() is None
    for enabled, rows in (([True, True], 7), ([True, False], 4)):
        fleet.enabled = enabled
        obs = fleet.observe()
        assert obs.batch == rows
        blocked, now, far = fleet.goal_distance()(torch.zeros(rows, 4, 2))
        assert blocked.shape == now.shape == (rows,) and far.shape == (rows, 4)
        assert torch.all(far[blocked] == now[blocked][:, None])  # ends at the robot: no gain


def test_ship_card__a_shipped_start_with_a_card_keeps_its_stages_and_total(tmp_path):
    from gnn_rl_nav.core.policy import PolicyConfig
    from gnn_rl_nav.train.ship import write_card

    shipped = tmp_path / 'policies' / 'gnn-rl-apf.pt'
    shipped.parent.mkdir()
    meta = {'method': 'gnn-rl-apf', 'seed': 2, 'robot_steps': 1000, 'wall_clock_h': 0.5,
            'bc_iterations': 20, 'ppo_iterations': 10, 'commit': 'abc'}
    GnnPolicy(PolicyConfig()).save(shipped, meta=meta)
    shipped.with_suffix('.md').write_text('\n'.join([
        '# Model card: `gnn-rl-apf`', '- **Training commands** (in order):',
        '  1. `gnn-rl-nav train --config config/train/a.yaml --out runs/a`',
        '  2. `gnn-rl-nav train --config config/train/b.yaml --out runs/b`',
        '  3. `gnn-rl-nav ship --run runs/b --name gnn-rl-apf --eval <eval JSON files>`',
        '- **Stage 1** (runs/a): seed 1, 300 robot-steps, first',
        '- **Stage 2** (runs/b): seed 2, 1,000 robot-steps, second',
        '- **Total:** 1,300 robot-steps, 0.70 h wall-clock on a 2-core CPU machine']))
    run = tmp_path / 'run'
    run.mkdir()
    GnnPolicy(PolicyConfig()).save(run / 'policy.pt', meta={**meta, 'seed': 6, 'robot_steps': 50,
                                                            'wall_clock_h': 0.25})
    st = TrainSettings(init_policy=str(shipped), expert_geodesic=True)
    (run / 'settings.json').write_text(json.dumps(st.to_dict(), default=str))
    (run / 'command.txt').write_text('gnn-rl-nav train --config config/train/c.yaml --out run\n')
    (tmp_path / 'dest').mkdir()
    card = write_card(run, 'gnn-rl-apf', [], tmp_path / 'dest').read_text()
    assert '1. `gnn-rl-nav train --config config/train/a.yaml --out runs/a`' in card
    assert '3. `gnn-rl-nav train --config config/train/c.yaml --out run`' in card
    assert '4. `gnn-rl-nav ship --run' in card and 'ship --run runs/b' not in card
    assert '- **Stage 2** (runs/b): seed 2, 1,000 robot-steps, second' in card
    assert f'- **Stage 3** ({run}): seed 6, 50 robot-steps' in card
    assert '**Total:** 1,350 robot-steps, 0.95 h' in card and 'privileged' in card


def test_training_maker__a_map_too_small_for_the_group_is_left_out_and_said(capsys):
    from gnn_rl_nav.train.ppo import training_maker

    make = training_maker(32, ('train_swap', 'circle'), (0.9, 0.1), seed=7)
    assert 'train_swap left out' in capsys.readouterr().err  # 32 robots on its 3.5 m circle
    for s in range(5):
        sc = make(1, s)
        assert sc.name == 'circle' and sc.start.shape[1] == 32  # the map that fits
    with pytest.raises(ValueError, match='no training map fits a group of 32 robots'):
        training_maker(32, ('train_swap',), (1.0,), seed=7)


def test_settings__teacher_clearances_come_from_the_yaml(tmp_path):
    cfg = tmp_path / 'c.yaml'
    cfg.write_text('expert:\n  robot_soft: 0.4\n')
    assert TrainSettings.from_yaml(cfg).expert.robot_soft == 0.4
    cfg.write_text('expert:\n  robot_sof: 0.4\n')
    with pytest.raises(TypeError, match='robot_sof'):
        TrainSettings.from_yaml(cfg)
