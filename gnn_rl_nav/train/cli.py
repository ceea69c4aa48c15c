"""``gnn-rl-nav train``: one training run from a YAML settings file, resumable."""

from __future__ import annotations

import argparse
from pathlib import Path

from gnn_rl_nav.train.ppo import COMMAND_FILE, train, TrainSettings


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog='gnn-rl-nav train', description=__doc__)
    p.add_argument('--config', type=Path, help='YAML of TrainSettings fields '
                   '(e.g. config/train/gnn-rl-apf.yaml); defaults are used without it')
    p.add_argument('--out', type=Path, required=True, help='run folder (checkpoint, policy.pt)')
    p.add_argument('--resume', action='store_true', help='continue from <out>/checkpoint.pt')
    p.add_argument('--seed', type=int, help='override the seed')
    p.add_argument('--method', choices=('gnn-rl', 'gnn-rl-apf'), help='override the method')
    p.add_argument('--total-steps', type=int, help='override the PPO robot-steps')
    p.add_argument('--bc-iterations', type=int, help='override the DAgger iterations')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    a = p.parse_args(argv)
    overrides = {'seed': a.seed, 'method': a.method, 'total_steps': a.total_steps,
                 'bc_iterations': a.bc_iterations}
    if a.config is not None:
        if not a.config.is_file():
            raise FileNotFoundError(f'training config {a.config} does not exist')
        st = TrainSettings.from_yaml(a.config, **overrides)
    else:
        st = TrainSettings(**{k: v for k, v in overrides.items() if v is not None})
    a.out.mkdir(parents=True, exist_ok=True)
    if not a.resume or not (a.out / COMMAND_FILE).exists():  # the card's training command
        (a.out / COMMAND_FILE).write_text('gnn-rl-nav train ' + ' '.join(argv) + '\n')
    path = train(st, a.out, resume=a.resume, progress=not a.no_progress)
    print(f'policy written to {path}')
    return 0
