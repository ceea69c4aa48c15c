"""
``gnn-rl-nav ship``: copy a run's policy into ``gnn_rl_nav/policies/`` with its model card.

The card is written from what the run recorded (settings, counters, wall-clock time, commit,
training history) plus the evaluation JSON files given with ``--eval`` (written by
``gnn-rl-nav eval --json``); nothing in it is typed by hand.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import re
import shutil

from gnn_rl_nav.core.export import export_onnx
from gnn_rl_nav.core.policy import GnnPolicy
from gnn_rl_nav.train.ppo import COMMAND_FILE

POLICY_DIR = Path(__file__).resolve().parent.parent / 'policies'


def _eval_table(paths: list[Path]) -> list[str]:
    rows = [json.loads(p.read_text()) for p in paths]
    if not rows:
        return ['(no evaluation attached)']
    lines = ['| scenario | robots | method | episodes | seed | success % | collision % | '
             'timeout % | avg length (m) | avg steps |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append(
            f"| {r['scenario']} | {r['robots']} | {r['method']} | {r['episodes']} | "
            f"{r['seed']} | {100 * r['success_rate']:.2f} | {100 * r['collision_rate']:.2f} | "
            f"{100 * r['timeout_rate']:.2f} | {r['avg_trajectory_length_m']:.2f} | "
            f"{r['avg_time_steps']:.0f} |")
    return lines


def _earlier_stages(shipped: Path | None) -> dict | None:
    """
    Read the training commands, stage lines and total of the card beside a shipped policy.

    A run that starts from a shipped policy has no run folder behind its start; that policy's
    card (written by an earlier ``ship``) is where its stages are.
    """
    card = shipped.with_suffix('.md') if shipped is not None else None
    if card is None or not card.is_file():
        return None
    commands, stages, total = [], [], None
    for line in card.read_text().splitlines():
        if (m := re.match(r'^  \d+\. `(.*)`$', line)) and not m[1].startswith(
                'gnn-rl-nav ship '):
            commands.append(m[1])
        elif m := re.match(r'^- \*\*Stage \d+\*\* \((.*)$', line):
            stages.append(m[1])
        elif m := re.match(r'^- \*\*Total:\*\* ([\d,]+) robot-steps, ([\d.]+) h', line):
            total = (int(m[1].replace(',', '')), float(m[2]))
    if not (commands and stages and total):
        return None
    return {'commands': commands, 'stages': stages, 'steps': total[0], 'hours': total[1]}


def _teacher_lines(settings: dict) -> list[str]:
    """Return the card's line on the teacher settings of the last stage that are not default."""
    from dataclasses import asdict

    from gnn_rl_nav.train.expert import ExpertSettings

    default = asdict(ExpertSettings())
    changed = {k: v for k, v in (settings.get('expert') or {}).items() if default.get(k) != v}
    if not changed:
        return []
    return ['- Teacher of the last stage (`ExpertSettings`), changed from the defaults: '
            + ', '.join(f'{k} {v} (default {default[k]})' for k, v in changed.items()) + '.']


def write_card(run: Path, name: str, evals: list[Path], dest: Path,
               notes: list[str] | None = None) -> Path:
    """Write ``<dest>/<name>.md`` for the policy of ``run``; returns its path."""
    policy = GnnPolicy.load(run / 'policy.pt')
    meta = policy.meta
    settings = json.loads((run / 'settings.json').read_text())
    history = []
    hist_file = run / 'history.json'
    if hist_file.exists():
        history = json.loads(hist_file.read_text())
    elif (run / 'checkpoint.pt').exists():
        import torch

        ckpt = torch.load(str(run / 'checkpoint.pt'), map_location='cpu', weights_only=False)
        history = ckpt['state']['history']
    reward = settings['reward']
    last_bc = next((h for h in reversed(history) if h['phase'] == 'bc'), None)
    last_ppo = next((h for h in reversed(history) if h['phase'] == 'ppo'), None)
    stages = [(run, settings, meta)]
    shipped_start = None  # a run that started from a shipped policy (no run folder behind it)
    while stages[0][1].get('init_policy'):  # the earlier stages this run started from
        prev_file = Path(stages[0][1]['init_policy'])
        if not (prev_file.parent / 'settings.json').exists():
            shipped_start = prev_file
            stages.insert(0, (prev_file, {}, GnnPolicy.load(prev_file).meta))
            break
        prev_settings = json.loads((prev_file.parent / 'settings.json').read_text())
        stages.insert(0, (prev_file.parent, prev_settings, GnnPolicy.load(prev_file).meta))

    def command(i: int, folder: Path) -> str:
        if folder == shipped_start:
            return (f'(the policy shipped as {folder}: its own stages are in its model card, '
                    f'`git log -p -- {folder.with_suffix(".md")}`)')
        recorded = Path(folder) / COMMAND_FILE
        if recorded.exists():
            return recorded.read_text().strip()
        return (f'gnn-rl-nav train --config config/train/{name}'
                + ('' if i == 0 else f'-stage{i + 1}') + f'.yaml --out {folder}')

    commands = [command(i, r) for i, (r, _, _) in enumerate(stages)]
    stage_lines = [
        f'{r}): seed {m.get("seed")}, {m.get("robot_steps", 0):,} robot-steps, '
        f'{m.get("bc_iterations")} DAgger + {m.get("ppo_iterations")} PPO iterations, '
        f'{m.get("wall_clock_h")} h, trainer commit `{m.get("commit")}`'
        for r, _, m in stages]
    earlier = _earlier_stages(shipped_start)
    if earlier is not None:  # the shipped start's own stages, from its card, replace it
        commands = earlier['commands'] + commands[1:]
        stage_lines = earlier['stages'] + stage_lines[1:]
    commands.append(f'gnn-rl-nav ship --run {run} --name {name} --eval <eval JSON files>')
    counted = stages if earlier is None else stages[1:]
    total_steps = sum(m.get('robot_steps', 0) for _, _, m in counted)
    total_hours = sum(m.get('wall_clock_h', 0.0) for _, _, m in counted)
    if earlier is not None:
        total_steps, total_hours = total_steps + earlier['steps'], total_hours + earlier['hours']
    lines = [
        f'# Model card: `{name}`',
        '',
        f'- **Method in the training loop:** `{meta.get("method")}`'
        + (' (APF applied to the policy path, k_rep from the policy)'
           if meta.get('method') == 'gnn-rl-apf' else ' (policy path followed as is)'),
        '- **Training commands** (in order; a stage starts from the one before):',
        *[f'  {i + 1}. `{c}`' for i, c in enumerate(commands)],
        *[f'- **Stage {i + 1}** ({line}' for i, line in enumerate(stage_lines)],
        f'- **Total:** {total_steps:,} robot-steps, {total_hours:.2f} h wall-clock on a 2-core '
        'CPU machine (shared with other work while it trained)',
        f'- **Observation spec:** {json.dumps(policy.config.to_dict()["obs"])}',
        f'- **Path:** {policy.config.path_points} points, rho_max {policy.config.rho_max} m, '
        f'k_rep_max {policy.config.k_rep_max} m^3',
        '',
        '## Training',
        '',
        '- Warm start: DAgger-style behaviour cloning from the scripted expert of '
        '`gnn_rl_nav/train/expert.py` ('
        + ('privileged in the last stage: where a wall hides the goal it measures progress '
           'along the shortest path around the true walls, which the policy never sees; '
           if settings.get('expert_geodesic') else 'it sees only the policy observation; ')
        + f'the expert acts with a probability decayed from {settings["bc_beta_start"]} to '
        f'{settings["bc_beta_final"]}, every visited state is labelled by it).',
        *_teacher_lines(settings),
        '- Then PPO on the reward of Eq. 5-8 with the terms: '
        f'r_c = {reward["collision"]} on collision and {reward["path_collision"]} for a path '
        f'within R_s of a scan point (Eq. 6); r_g x {reward["goal_weight"]} (Eq. 7); '
        f'w_s = {reward["smooth_weight"]} (Eq. 8); **added terms (not in the paper):** '
        f'arrival bonus {reward["arrival_bonus"]}, step penalty {reward["step_penalty"]}; '
        f'PPO sees reward x {settings["reward_scale"]}.',
        f'- Maps of the last stage: {", ".join(settings.get("maps", []))} with weights '
        f'{settings["map_weights"]}; robot-count groups {settings["robots"]} with '
        f'{settings["worlds"]} worlds each (groups > 4 robots after '
        f'{settings["curriculum_steps"]:,} robot-steps).',
        '- Realism of the last stage (per group, cycled; `config/realism/`): '
        f'{", ".join(settings.get("realism") or ["ideal"])}.',
    ]
    if last_bc:
        lines.append(f'- Last DAgger iteration: loss {last_bc["loss"]:.4f}, success in the '
                     f'rollouts {100 * last_bc["success"]:.1f}% (beta {last_bc["beta"]:.2f}).')
    if last_ppo:
        lines.append(f'- Last PPO iteration: success in the rollouts '
                     f'{100 * last_ppo["success_rate"]:.1f}%, episode return '
                     f'{last_ppo["episode_return"]:.1f}, {last_ppo["SPS"]:.0f} robot-steps/s.')
    lines += [f'- Note: {n}' for n in notes or []]
    lines += ['', '## Evaluation', '', *_eval_table(evals), '',
              'The full tables (50 episodes a row, beside the paper) are in docs/results.md '
              '(`gnn-rl-nav reproduce`).', '',
              'Each row: `gnn-rl-nav eval --scenario S --robots N --method M --episodes E '
              '--seed K --policy <this file> --json OUT`.', '',
              '## On the robot', '',
              f'The navigator node runs `{name}.onnx` (the actor of this policy exported with '
              f'`gnn-rl-nav export --policy gnn_rl_nav/policies/{name}.pt`; no torch needed, '
              'onnxruntime only; parameter `inference: auto` picks it whenever it sits beside '
              f'the `.pt`). `{name}.pt` is the training checkpoint (actor and critic), for '
              'training, evaluation and the simulator, and for the node with '
              '`inference: torch`.', '']
    card = dest / f'{name}.md'
    card.write_text('\n'.join(lines))
    return card


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog='gnn-rl-nav ship', description=__doc__)
    p.add_argument('--run', type=Path, required=True, help='training run folder')
    p.add_argument('--name', required=True, choices=('gnn-rl', 'gnn-rl-apf'))
    p.add_argument('--eval', type=Path, nargs='*', default=[], help='eval JSON files')
    p.add_argument('--dest', type=Path, default=POLICY_DIR)
    p.add_argument('--note', action='append', default=[], help='a fact for the card')
    a = p.parse_args(argv)
    src = a.run / 'policy.pt'
    if not src.is_file():
        raise FileNotFoundError(f'{src} does not exist (train first)')
    for e in a.eval:
        if not e.is_file():
            raise FileNotFoundError(f'evaluation file {e} does not exist')
    a.dest.mkdir(parents=True, exist_ok=True)
    shipped = a.dest / f'{a.name}.pt'
    # The card first: a run started from the policy shipped here reads its card and meta.
    card = write_card(a.run, a.name, a.eval, a.dest, a.note)
    shutil.copyfile(src, shipped)
    # The robot runs the exported actor: re-export it, or the node would refuse a stale .onnx.
    onnx_file = export_onnx(GnnPolicy.load(shipped), a.dest / f'{a.name}.onnx', source=shipped)
    print(f'shipped {shipped} and {onnx_file} with {card}')
    return 0
