"""
Train the shared GCN policy: behaviour-cloning warm start, then PPO (Section 4.6).

One file that reads top to bottom, in CleanRL's order (``ppo_continuous_action.py``): settings,
seeding, environments, warm start, storage, rollout, GAE, flatten, epochs, logging, save.

* Environments: groups of B worlds x N robots (a curriculum over robot counts), each world
  drawn from the three training map types of Section 4.6 / Fig. 5 (open, random obstacles,
  corridors) with random obstacle counts; finished worlds are replaced at once (auto-reset).
  Every robot of every world is one row of the PPO batch (shared parameters).
* The method in the loop: ``gnn-rl`` follows the policy's path as is; ``gnn-rl-apf`` pushes it
  with the APF (Eq. 9-10) using the policy's ``k_rep`` before following it. The Lagrangian
  refinement is only added at test time (``gnn-rl-apf-lagrangian``), as in the paper.
* Reward: Eq. 5-8 (:func:`gnn_rl_nav.train.env.reward`) plus the named extra terms of
  :class:`~gnn_rl_nav.train.env.RewardSettings`.
* Warm start (documented in every model card): DAgger-style behaviour cloning from the scripted
  expert of :mod:`gnn_rl_nav.train.expert`, which sees only the policy's observation; the
  policy's Gaussian means are regressed onto the expert's raw actions.
* Checkpoints every ``checkpoint_every`` iterations to ``<out>/checkpoint.pt`` (model,
  optimiser, counters, RNG states); ``--resume`` continues from it, on any machine.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
import json
import math
from pathlib import Path
import random
import subprocess
import sys
import time

import numpy as np
import torch
from torch import nn
import yaml

from gnn_rl_nav.core.navigator import Navigator, NavigatorSettings
from gnn_rl_nav.core.observation import ObservationBatch
from gnn_rl_nav.core.policy import GnnPolicy, PolicyConfig
from gnn_rl_nav.sim.fleet import FleetEnv
from gnn_rl_nav.sim.realism import parse_profile
from gnn_rl_nav.sim.scenarios import make_scenario
from gnn_rl_nav.train.env import reward, RewardSettings
from gnn_rl_nav.train.expert import Expert, ExpertSettings, GoalDistance


@dataclass(frozen=True)
class TrainSettings:
    """Every knob of a training run (also the YAML schema of ``config/train/*.yaml``)."""

    method: str = 'gnn-rl-apf'
    """Pipeline in the loop: ``gnn-rl`` (path followed as is) or ``gnn-rl-apf`` (APF on)."""
    seed: int = 1
    """Seeds torch, numpy, random and the scenario generators."""
    robots: tuple = (2, 4, 6, 8)
    """Robot counts of the environment groups (one group each)."""
    worlds: tuple = (24, 16, 10, 8)
    """Worlds per group, aligned with ``robots``."""
    curriculum_steps: int = 200_000
    """Robot-steps during which only the groups with <= 4 robots run (curriculum)."""
    maps: tuple = ('train_open', 'train_obstacles', 'train_corridor', 'train_swap')
    """Training map types (scenario names): the three of Section 4.6 plus our crossing map."""
    map_weights: tuple = (0.25, 0.3, 0.2, 0.25)
    """Probabilities of the training maps, aligned with ``maps``."""
    realism: tuple = ('ideal',)
    """
    Realism of the environment groups, cycled over them: ``PROFILE`` or
    ``PROFILE:KNOB=VALUE,...`` (:func:`~gnn_rl_nav.sim.realism.parse_profile`). Only lock-step
    profiles (``async_ticks: false``, one physics step per decision: ``ideal``, ``train``), so
    that one environment step is one decision of every robot.
    """
    init_policy: str = ''
    """Policy file whose weights start the run (e.g. an earlier warm start); '' = random init."""
    bc_iterations: int = 30
    """DAgger iterations of the warm start (0 disables it)."""
    expert_geodesic: bool = False
    """
    Privileged teacher: where a robot's straight line to its goal is blocked, the expert
    measures progress along the shortest path around the true walls
    (:class:`~gnn_rl_nav.train.expert.GoalDistance`); the policy never sees the map.
    """
    expert: ExpertSettings = field(default_factory=ExpertSettings)
    """The teacher's clearances and weights (:class:`~gnn_rl_nav.train.expert.ExpertSettings`)."""
    bc_rollout: int = 64
    """Steps collected per DAgger iteration."""
    bc_updates: int = 60
    """Minibatches (drawn at random from the aggregated dataset) per DAgger iteration."""
    bc_dataset: int = 400_000
    """Largest DAgger dataset (oldest samples are dropped)."""
    bc_beta_start: float = 1.0
    """Probability that the expert acts in the first DAgger iteration."""
    bc_beta_final: float = 0.1
    """Probability that the expert acts in the last DAgger iteration (linear decay)."""
    bc_lr: float = 1e-3
    """Adam learning rate of the warm start."""
    total_steps: int = 2_000_000
    """PPO robot-steps (rows of the PPO batch) after the warm start."""
    rollout: int = 64
    """Steps per PPO rollout."""
    lr: float = 1e-4
    """Adam learning rate of PPO (annealed linearly to 0)."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    epochs: int = 3
    """PPO epochs per rollout."""
    minibatch: int = 2048
    """Rows per PPO minibatch."""
    clip: float = 0.2
    """PPO ratio clip."""
    vf_coef: float = 0.5
    """Value loss weight."""
    reward_scale: float = 0.1
    """PPO learns from reward * reward_scale (returns of O(10) for the critic)."""
    ent_coef: float = 0.0
    """Entropy bonus weight."""
    max_grad_norm: float = 0.5
    """Gradient clipping."""
    target_kl: float = 0.05
    """Stop the epochs of an update early beyond this approximate KL."""
    log_std_start: float = -1.2
    """Log std of the Gaussian when PPO starts (after the warm start)."""
    critic_warmup: int = 3
    """First PPO iterations that train the critic only."""
    checkpoint_every: int = 5
    """Iterations (BC or PPO) between checkpoints."""
    threads: int = 2
    """torch intra-op threads."""
    reward: RewardSettings = field(default_factory=RewardSettings)
    """Reward weights (Eq. 5-8 and the named extra terms)."""
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    """Network and action-space configuration."""

    def __post_init__(self) -> None:
        if self.method not in ('gnn-rl', 'gnn-rl-apf'):
            raise ValueError(f"method must be 'gnn-rl' or 'gnn-rl-apf', got {self.method!r}")
        if len(self.robots) != len(self.worlds) or not self.robots:
            raise ValueError('robots and worlds must be non-empty lists of the same length')
        if len(self.map_weights) != len(self.maps) or abs(sum(self.map_weights) - 1) > 1e-6:
            raise ValueError(f'map_weights must be {len(self.maps)} numbers summing to 1')
        if isinstance(self.realism, str) or not 1 <= len(self.realism) <= len(self.robots):
            raise ValueError(f'realism must be a list of 1 to {len(self.robots)} profiles (one '
                             f'per environment group, cycled), got {self.realism!r}')
        for spec in self.realism:
            r = parse_profile(spec)
            if r.async_ticks or r.control_period != 1:
                raise ValueError(f'realism {spec!r}: training needs lock-step decisions, one '
                                 'physics step each (async_ticks false, physics_hz = control_hz)')
        for name in ('total_steps', 'rollout', 'epochs', 'minibatch', 'checkpoint_every'):
            if getattr(self, name) < 1:
                raise ValueError(f'{name} must be >= 1, got {getattr(self, name)}')

    @classmethod
    def from_yaml(cls, path: str | Path, **overrides) -> 'TrainSettings':
        """Read a YAML file (unknown keys are refused) and apply CLI overrides."""
        data = yaml.safe_load(Path(path).read_text()) or {}
        data.update({k: v for k, v in overrides.items() if v is not None})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f'{path}: unknown training settings {unknown}; known: '
                             f'{sorted(known)}')
        if 'reward' in data:
            data['reward'] = RewardSettings(**data['reward'])
        if 'policy' in data:
            data['policy'] = PolicyConfig(**data['policy'])
        if 'expert' in data:
            data['expert'] = ExpertSettings(**data['expert'])
        for key in ('robots', 'worlds', 'maps', 'map_weights', 'realism'):
            if key in data:
                data[key] = tuple(data[key])
        return cls(**data)

    def to_dict(self) -> dict:
        return asdict(self)


COMMAND_FILE = 'command.txt'  # in a run folder: the command that started the run (ship reads it)


# -- environments ----------------------------------------------------------------------------
def training_maker(robots: int, maps: tuple, weights: tuple, seed: int, probes: int = 8):
    """
    Scenario maker drawing one of the training map types per reset.

    A map that cannot host ``robots`` (its generator refuses the count on one of ``probes``
    seeds, or later on a draw, e.g. ``train_swap`` beyond 21 robots) is left out of this
    group's draws, said on stderr; the other maps keep their relative weights. No map fitting
    the group is an error.
    """
    choices = dict(zip(maps, weights, strict=True))

    def refuse(name: str, exc: ValueError) -> None:
        del choices[name]
        if not choices:
            raise ValueError(f'no training map fits a group of {robots} robots: {exc}')
        print(f'training group of {robots} robots: {name} left out of its maps: {exc}',
              file=sys.stderr, flush=True)

    for name in maps:
        for k in range(probes):
            try:
                make_scenario(name, 1, robots, seed + k)
            except ValueError as exc:
                refuse(name, exc)
                break
    rng = random.Random(seed)

    def make(worlds: int, s: int):
        while True:
            name = rng.choices(tuple(choices), weights=tuple(choices.values()))[0]
            try:
                return make_scenario(name, worlds, robots, s)
            except ValueError as exc:
                refuse(name, exc)

    return make


class Fleet:
    """Several :class:`FleetEnv` groups (different robot counts) seen as one batch of rows."""

    def __init__(self, st: TrainSettings):
        self.groups = [
            FleetEnv(training_maker(n, st.maps, st.map_weights, st.seed * 100 + i), w,
                     st.policy.obs, seed=st.seed * 100 + i,
                     realism=parse_profile(st.realism[i % len(st.realism)]))
            for i, (n, w) in enumerate(zip(st.robots, st.worlds, strict=True))
        ]
        self.enabled = [True] * len(self.groups)
        self.distances = [GoalDistance(g) for g in self.groups] if st.expert_geodesic else None

    def curriculum(self, st: TrainSettings, robot_steps: int) -> None:
        self.enabled = [n <= 4 or robot_steps >= st.curriculum_steps for n in st.robots]

    @property
    def active(self) -> list[FleetEnv]:
        return [g for g, on in zip(self.groups, self.enabled, strict=True) if on]

    def observe(self) -> ObservationBatch:
        parts = [g.observe() for g in self.active]
        return ObservationBatch(*(torch.cat([getattr(p, f) for p in parts]) for f in
                                  ('scan', 'goal', 'vel', 'nbr', 'nbr_mask')))

    def goal_distance(self):
        """Return the expert's privileged ``goal_distance`` over the active rows, or None."""
        if self.distances is None:
            return None
        active = [d for d, on in zip(self.distances, self.enabled, strict=True) if on]

        def lookup(ends: torch.Tensor):
            parts, start = [], 0
            for d in active:
                rows = d.env.rows
                parts.append(d(ends[start:start + rows]))
                start += rows
            return tuple(torch.cat(p) for p in zip(*parts, strict=True))

        return lookup

    def step(self, cmd: torch.Tensor) -> dict[str, torch.Tensor]:
        out: dict[str, list] = {}
        start = 0
        for g in self.active:
            info = g.step(cmd[start:start + g.rows])
            start += g.rows
            for k, v in info.items():
                out.setdefault(k, []).append(v)
        return {k: torch.cat(v) for k, v in out.items()}


def _obs_to(obs: ObservationBatch, dtype=torch.float32) -> ObservationBatch:
    return ObservationBatch(obs.scan.to(dtype), obs.goal.to(dtype), obs.vel.to(dtype),
                            obs.nbr.to(dtype), obs.nbr_mask)


def _git_commit() -> str:
    try:
        return subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], capture_output=True,
                              text=True, timeout=5, cwd=Path(__file__).parent).stdout.strip()
    except Exception:  # noqa: BLE001 - no git: no commit in the card
        return 'unknown'


def gae(rewards: torch.Tensor, values: torch.Tensor, dones: torch.Tensor,
        next_value: torch.Tensor, gamma: float, lam: float) -> torch.Tensor:
    """
    Generalised advantage estimates (T, R) of a rollout.

    ``dones[t]`` is 1 where the robot's episode ended at step t (no bootstrap through it).
    Steps where a robot was not active are masked out of the loss by the caller; a done step
    cuts the recursion, so they never leak into the advantages of valid steps.
    """
    adv = torch.zeros_like(rewards)
    last = torch.zeros_like(rewards[0])
    for t in reversed(range(rewards.shape[0])):
        nxt = next_value if t == rewards.shape[0] - 1 else values[t + 1]
        delta = rewards[t] + gamma * nxt * (1 - dones[t]) - values[t]
        last = delta + gamma * lam * (1 - dones[t]) * last
        adv[t] = last
    return adv


# -- the run ---------------------------------------------------------------------------------
@dataclass
class _Run:
    """What the two phases share: settings, model, optimiser, counters, environments, logs."""

    st: TrainSettings
    out: Path
    gen: torch.Generator
    policy: GnnPolicy
    optim: torch.optim.Optimizer
    state: dict  # phase, bc_iter, ppo_iter, robot_steps, wall_s, history (in the checkpoint)
    fleet: Fleet
    expert: Expert
    navigator: Navigator
    writer: object
    t_start: float  # time.time() at the start, minus the wall time of earlier sessions
    progress: bool

    @property
    def ckpt_path(self) -> Path:
        return self.out / 'checkpoint.pt'

    def save(self, tag: str) -> None:
        """Checkpoint (model, optimiser, counters, RNG states), the policy file, the history."""
        state = self.state
        state['wall_s'] = time.time() - self.t_start
        tmp = Path(str(self.ckpt_path) + '.tmp')
        torch.save({'policy': self.policy.state_dict(), 'optim': self.optim.state_dict(),
                    'state': state, 'torch_rng': torch.get_rng_state(),
                    'gen_rng': self.gen.get_state(), 'settings': self.st.to_dict()}, str(tmp))
        tmp.replace(self.ckpt_path)
        self.policy.save(self.out / 'policy.pt', meta=_meta(self.st, state, tag))
        (self.out / 'history.json').write_text(json.dumps(state['history'], indent=1))


def train(st: TrainSettings, out: str | Path, resume: bool = False,
          progress: bool = True) -> Path:
    """Run (or resume) a training run; returns the path of the exported policy."""
    run = _start(st, Path(out), resume, progress)
    warm_start(run)
    ppo(run)
    run.save('done')
    run.writer.close()
    return run.out / 'policy.pt'


def _start(st: TrainSettings, out: Path, resume: bool, progress: bool) -> _Run:
    """Seeding, the model and optimiser (or the checkpoint's), the environments, the logs."""
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / 'checkpoint.pt'

    # seeding
    torch.set_num_threads(st.threads)
    random.seed(st.seed)
    np.random.seed(st.seed)
    torch.manual_seed(st.seed)
    gen = torch.Generator().manual_seed(st.seed)

    # model, optimiser, counters
    policy = GnnPolicy(st.policy)
    if st.init_policy:
        start = GnnPolicy.load(st.init_policy, expect=st.policy.obs,
                               path_points=st.policy.path_points)
        policy.load_state_dict(start.state_dict())
    optim = torch.optim.Adam(policy.parameters(), lr=st.bc_lr, eps=1e-5)
    state = {'phase': 'bc', 'bc_iter': 0, 'ppo_iter': 0, 'robot_steps': 0,
             'wall_s': 0.0, 'history': []}
    if resume and ckpt_path.exists():
        ck = torch.load(str(ckpt_path), map_location='cpu', weights_only=False)
        policy.load_state_dict(ck['policy'])
        optim.load_state_dict(ck['optim'])
        state = ck['state']
        torch.set_rng_state(ck['torch_rng'])
        gen.set_state(ck['gen_rng'])
        print(f'resumed from {ckpt_path}: {state["phase"]} bc_iter={state["bc_iter"]} '
              f'ppo_iter={state["ppo_iter"]} robot_steps={state["robot_steps"]}')
    (out / 'settings.json').write_text(json.dumps(st.to_dict(), indent=2, default=str))

    # environments and logs
    fleet = Fleet(st)
    expert = Expert(st.policy, st.expert)
    navigator = Navigator(policy, NavigatorSettings(method=st.method, k_rep_mode='policy'))
    return _Run(st=st, out=out, gen=gen, policy=policy, optim=optim, state=state, fleet=fleet,
                expert=expert, navigator=navigator, writer=_writer(out),
                t_start=time.time() - state['wall_s'], progress=progress)


def warm_start(run: _Run) -> None:
    """
    DAgger from the scripted expert, ``bc_iterations`` times; then switch to PPO.

    Each iteration drives the fleet with the expert's raw action (probability ``beta``,
    falling linearly from ``bc_beta_start`` to ``bc_beta_final``) or the policy's own, adds
    the visited observations with the expert's labels to a bounded dataset, and regresses the
    policy's Gaussian means onto the labels. The switch resets ``log_std`` and the optimiser.
    """
    st, state, policy, gen = run.st, run.state, run.policy, run.gen
    fleet, navigator, writer = run.fleet, run.navigator, run.writer
    data: dict[str, torch.Tensor] = {}
    n_bc = st.bc_iterations
    bar = _bar(n_bc, 'bc', run.progress, state['bc_iter'])
    while state['phase'] == 'bc' and state['bc_iter'] < n_bc:
        fleet.curriculum(st, state['robot_steps'])
        beta = st.bc_beta_start - (st.bc_beta_start - st.bc_beta_final) * (
            state['bc_iter'] / max(1, n_bc - 1))
        batch = {'scan': [], 'goal': [], 'vel': [], 'nbr': [], 'nbr_mask': [], 'label': []}
        reached = collided = finished = 0
        for _ in range(st.bc_rollout):
            obs = fleet.observe()
            with torch.no_grad():
                label = run.expert(obs, fleet.goal_distance())
                mine, _ = policy.act(obs, deterministic=True)
            use_expert = torch.rand(obs.batch, generator=gen) < beta
            raw = torch.where(use_expert[:, None], label, mine)
            decision = navigator.act(obs, raw_action=raw)
            info = fleet.step(decision.cmd)
            keep = info['was_active']
            for k in ('scan', 'goal', 'vel', 'nbr', 'nbr_mask'):
                batch[k].append(getattr(obs, k)[keep])
            batch['label'].append(label[keep])
            reached += int(info['newly_reached'].sum())
            collided += int(info['newly_collided'].sum())
            finished += int(info['done'].sum())
            state['robot_steps'] += int(keep.sum())
        for k, v in batch.items():
            v = torch.cat(v)
            if k == 'scan':
                v = v.to(torch.float16)
            data[k] = torch.cat((data[k], v))[-st.bc_dataset:] if k in data else v
        size = data['label'].shape[0]
        losses = []
        policy.train()
        for _ in range(st.bc_updates):
            idx = torch.randint(size, (st.minibatch,), generator=gen)
            obs_mb = ObservationBatch(data['scan'][idx].float(), data['goal'][idx],
                                      data['vel'][idx], data['nbr'][idx], data['nbr_mask'][idx])
            target = data['label'][idx]
            err = (policy.means(obs_mb, target) - target).square()
            loss = err[:, :-1].mean() + 0.1 * err[:, -1].mean()
            run.optim.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(policy.parameters(), st.max_grad_norm)
            run.optim.step()
            losses.append(loss.item())
        policy.eval()
        state['bc_iter'] += 1
        it = state['bc_iter']
        rate = reached / max(1, finished)
        writer.add_scalar('losses/bc', float(np.mean(losses)), it)
        writer.add_scalar('charts/bc_success_rate', rate, it)
        writer.add_scalar('charts/bc_beta', beta, it)
        state['history'].append({'phase': 'bc', 'iter': it, 'loss': float(np.mean(losses)),
                                 'success': rate, 'collided': collided, 'finished': finished,
                                 'beta': beta, 'robot_steps': state['robot_steps']})
        bar.set_postfix(loss=f'{np.mean(losses):.3f}', success=f'{rate:.2f}', beta=f'{beta:.2f}')
        bar.update(1)
        if it % st.checkpoint_every == 0 or it == n_bc:
            run.save('bc')
    bar.close()
    del data
    if state['phase'] == 'bc':
        state['phase'] = 'ppo'
        with torch.no_grad():
            policy.log_std.fill_(st.log_std_start)
        run.optim = torch.optim.Adam(policy.parameters(), lr=st.lr, eps=1e-5)
        run.save('bc')


def ppo(run: _Run) -> None:
    """
    PPO until ``total_steps`` robot steps: rollout, GAE, flatten, epochs, logging, save.

    The learning rate anneals linearly to 0; the first ``critic_warmup`` iterations train the
    critic only; an iteration's epochs stop early once the approximate KL passes ``target_kl``.
    """
    st, state, policy, gen = run.st, run.state, run.policy, run.gen
    fleet, navigator, writer, optim = run.fleet, run.navigator, run.writer, run.optim
    radius = navigator.settings.robot_radius
    for group in optim.param_groups:
        group['lr'] = st.lr
    rows = sum(g.rows for g in fleet.groups)
    iterations = max(1, math.ceil(st.total_steps / (rows * st.rollout)))
    bar = _bar(iterations, 'ppo', run.progress, state['ppo_iter'])
    ep_returns = torch.zeros(rows)
    while state['ppo_iter'] < iterations:
        fleet.curriculum(st, state['robot_steps'])
        frac = 1.0 - state['ppo_iter'] / iterations
        for group in optim.param_groups:
            group['lr'] = st.lr * frac
        t_iter = time.time()

        # storage
        store: dict[str, list] = {k: [] for k in ('scan', 'goal', 'vel', 'nbr', 'nbr_mask', 'raw',
                                                  'logp', 'value', 'reward', 'done', 'valid')}
        finished_returns, reached, collided, finished = [], 0, 0, 0

        # rollout
        for _ in range(st.rollout):
            obs = fleet.observe()
            r_rows = obs.batch
            if ep_returns.shape[0] != r_rows:
                ep_returns = torch.zeros(r_rows)
            with torch.no_grad():
                raw, logp = policy.act(obs, deterministic=False, generator=gen)
                value = policy.value(obs)
            decision = navigator.act(obs, raw_action=raw)
            info = fleet.step(decision.cmd)
            phi = policy.decode(raw)['phi']
            r = reward(obs, decision, phi, info, st.reward, st.policy.obs, radius)
            ep_returns += r
            r = r * st.reward_scale
            for k in ('scan', 'goal', 'vel', 'nbr', 'nbr_mask'):
                store[k].append(getattr(obs, k))
            store['raw'].append(raw)
            store['logp'].append(logp)
            store['value'].append(value)
            store['reward'].append(r)
            store['done'].append(info['done'].float())
            store['valid'].append(info['was_active'])
            done = info['done']
            finished_returns += ep_returns[done].tolist()
            ep_returns[done] = 0.0
            reached += int(info['newly_reached'].sum())
            collided += int(info['newly_collided'].sum())
            finished += int(done.sum())
            state['robot_steps'] += int(info['was_active'].sum())
        with torch.no_grad():
            next_value = policy.value(fleet.observe())

        # GAE (rows can change between iterations, never within one)
        values = torch.stack(store['value'])
        adv = gae(torch.stack(store['reward']), values, torch.stack(store['done']), next_value,
                  st.gamma, st.gae_lambda)
        returns = adv + values

        # flatten
        valid = torch.stack(store['valid']).reshape(-1)
        b_obs = ObservationBatch(*(torch.cat(store[k])[valid] for k in
                                   ('scan', 'goal', 'vel', 'nbr', 'nbr_mask')))
        b_raw = torch.cat(store['raw'])[valid]
        b_logp = torch.cat(store['logp'])[valid]
        b_adv = adv.reshape(-1)[valid]
        b_ret = returns.reshape(-1)[valid]
        size = b_raw.shape[0]

        # epochs
        critic_only = state['ppo_iter'] < st.critic_warmup
        clipfracs, kls, pg_losses, v_losses = [], [], [], []
        policy.train()
        for _ in range(st.epochs):
            order = torch.randperm(size, generator=gen)
            for start in range(0, size, st.minibatch):
                idx = order[start:start + st.minibatch]
                mb_obs = b_obs.index(idx)
                new_logp, entropy, new_value = policy.evaluate(mb_obs, b_raw[idx])
                log_ratio = new_logp - b_logp[idx]
                ratio = log_ratio.exp()
                with torch.no_grad():
                    kls.append(((ratio - 1) - log_ratio).mean().item())
                    clipfracs.append(((ratio - 1.0).abs() > st.clip).float().mean().item())
                mb_adv = b_adv[idx]
                mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)
                pg_loss = torch.max(-mb_adv * ratio,
                                    -mb_adv * ratio.clamp(1 - st.clip, 1 + st.clip)).mean()
                v_loss = 0.5 * (new_value - b_ret[idx]).square().mean()
                loss = st.vf_coef * v_loss
                if not critic_only:
                    loss = loss + pg_loss - st.ent_coef * entropy.mean()
                optim.zero_grad()
                loss.backward()
                if critic_only:
                    for name, p in policy.named_parameters():
                        if not name.startswith('critic') and p.grad is not None:
                            p.grad = None
                nn.utils.clip_grad_norm_(policy.parameters(), st.max_grad_norm)
                optim.step()
                pg_losses.append(pg_loss.item())
                v_losses.append(v_loss.item())
            if not critic_only and np.mean(kls[-max(1, size // st.minibatch):]) > st.target_kl:
                break
        policy.eval()

        # logging
        state['ppo_iter'] += 1
        it = state['ppo_iter']
        sps = size / (time.time() - t_iter)
        success = reached / max(1, finished)
        mean_ret = float(np.mean(finished_returns)) if finished_returns else float('nan')
        scalars = {'charts/episode_return': mean_ret, 'charts/success_rate': success,
                   'charts/collision_rate': collided / max(1, finished), 'charts/SPS': sps,
                   'charts/learning_rate': optim.param_groups[0]['lr'],
                   'losses/policy': float(np.mean(pg_losses)),
                   'losses/value': float(np.mean(v_losses)),
                   'losses/approx_kl': float(np.mean(kls)),
                   'losses/clipfrac': float(np.mean(clipfracs)),
                   'charts/log_std': float(policy.log_std.detach().mean())}
        for k, v in scalars.items():
            writer.add_scalar(k, v, state['robot_steps'])
        state['history'].append({'phase': 'ppo', 'iter': it, 'robot_steps': state['robot_steps'],
                                 **{k.split('/')[1]: v for k, v in scalars.items()}})
        bar.set_postfix(ret=f'{mean_ret:.1f}', success=f'{success:.2f}', sps=f'{sps:.0f}')
        bar.update(1)

        # save
        if it % st.checkpoint_every == 0 or it == iterations:
            run.save('ppo')
    bar.close()


def _meta(st: TrainSettings, state: dict, tag: str) -> dict:
    return {'method': st.method, 'seed': st.seed, 'phase': tag,
            'robot_steps': state['robot_steps'], 'bc_iterations': state['bc_iter'],
            'ppo_iterations': state['ppo_iter'],
            'wall_clock_h': round(state['wall_s'] / 3600, 3), 'commit': _git_commit()}


def _bar(total: int, desc: str, enabled: bool, initial: int):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, initial=initial, disable=not enabled, dynamic_ncols=True)


class _NullWriter:
    def add_scalar(self, *args, **kwargs) -> None:
        pass

    def close(self) -> None:
        pass


def _writer(out: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is an optional extra: log to history.json only
        return _NullWriter()
    return SummaryWriter(str(out / 'tb'))
