"""
``gnn-rl-nav reproduce``: Tables 2-5 and Figs. 6-8 of Bi et al. 2025 into ``docs/results.md``.

Every row of the paper's four tables is run with :func:`gnn_rl_nav.eval.harness.run_eval` on
the same protocol (``config/scenarios``), the ``orca`` and ``apf`` baselines added, and written
beside the paper's numbers (copied from the paper's tables: citations, not our results). Each
row's raw result goes to ``docs/results/<scenario>_n<N>_<method>.json``; a later run reuses a
row whose JSON matches its settings (episodes, seed, policy file hash, solver, step limit), so
an interrupted run continues where it stopped (``--fresh`` recomputes everything). Trajectories
of episode 0 of the figure rows are kept under ``--cache`` (default ``out/reproduce``) for the
figures ``docs/figures/fig6_circle.png``, ``fig7_random.png``, ``fig8_sparse.png`` and
``baselines.png``.

``--quick`` runs 2 episodes per row with an 80-step limit: a smoke test of the whole chain, not
results (the report says so at the top).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import datetime
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import time

from gnn_rl_nav.eval.harness import (
    DEFAULT_REFINE_SOLVER,
    file_sha256,
    pipeline_defaults,
    REFINE_SOLVERS,
    repo_relative,
    resolve_policy,
    run_eval,
    UsageError,
)
from gnn_rl_nav.eval.output import save_json
from gnn_rl_nav.eval.trace import load_trace, save_trace
from gnn_rl_nav.sim.realism import load_realism

PIPELINE = ('gnn-rl', 'gnn-rl-apf', 'gnn-rl-apf-lagrangian')
ALL = (*PIPELINE, 'orca', 'apf')
QUICK_EPISODES = 2
QUICK_MAX_STEPS = 80
SUMMARY_START = '<!-- results-summary:start -->'
SUMMARY_END = '<!-- results-summary:end -->'


@dataclass(frozen=True)
class TableSpec:
    """One of the paper's tables: a scenario, its robot counts and the methods we run."""

    number: int
    title: str
    scenario: str
    robots: tuple[int, ...]
    methods: tuple[str, ...]
    step_before_length: bool  # Tables 4 and 5 print the time step before the length


TABLES = (
    TableSpec(2, 'Mutual avoidance on an open map, robots on a circle (Section 5.2)', 'circle',
              (2, 3, 4, 6, 8), ('gnn-rl', 'gnn-rl-apf', 'orca', 'apf'), False),
    TableSpec(3, 'Random starts and goals on an open 20 m x 20 m map (Section 5.3)', 'random',
              (10, 20, 30), ('gnn-rl-apf', 'orca', 'apf'), False),
    TableSpec(4, 'Sparse random obstacles, 4 robots crossing (Section 5.4)', 'sparse', (4,),
              ALL, True),
    TableSpec(5, 'Dense random obstacles, 4 robots crossing (Section 5.4)', 'dense', (4,),
              ALL, True),
)

# The paper's Tables 2-5 (Bi et al. 2025), copied as printed: success rate [%], average
# trajectory length [m], average time step, average time cost (the paper's unit: "x10 s").
PAPER: dict[tuple[str, int, str], tuple[float, float, float, float]] = {
    ('circle', 2, 'gnn-rl'): (62.50, 16.422, 914, 21.458),
    ('circle', 2, 'gnn-rl-apf'): (100.00, 10.264, 583, 14.281),
    ('circle', 3, 'gnn-rl'): (71.67, 16.639, 915, 22.982),
    ('circle', 3, 'gnn-rl-apf'): (100.00, 9.178, 461, 12.356),
    ('circle', 4, 'gnn-rl'): (100.00, 15.979, 828, 23.318),
    ('circle', 4, 'gnn-rl-apf'): (100.00, 13.534, 658, 19.009),
    ('circle', 6, 'gnn-rl'): (85.00, 16.213, 802, 27.292),
    ('circle', 6, 'gnn-rl-apf'): (100.00, 10.281, 470, 16.578),
    ('circle', 8, 'gnn-rl'): (76.82, 16.162, 819, 32.216),
    ('circle', 8, 'gnn-rl-apf'): (100.00, 12.087, 555, 22.072),
    ('random', 10, 'gnn-rl-apf'): (95.38, 18.473, 918, 41.668),
    ('random', 20, 'gnn-rl-apf'): (86.67, 17.441, 646, 75.842),
    ('random', 30, 'gnn-rl-apf'): (68.33, 16.446, 562, 138.92),
    ('sparse', 4, 'gnn-rl'): (37.50, 13.664, 655, 23.434),
    ('sparse', 4, 'gnn-rl-apf'): (90.00, 15.054, 702, 24.430),
    ('sparse', 4, 'gnn-rl-apf-lagrangian'): (96.43, 15.308, 709, 100.795),
    ('dense', 4, 'gnn-rl'): (29.54, 20.680, 977, 38.792),
    ('dense', 4, 'gnn-rl-apf'): (84.09, 20.849, 1077, 30.068),
    ('dense', 4, 'gnn-rl-apf-lagrangian'): (89.77, 20.873, 1075, 104.578),
}

METHOD_LABELS = {'gnn-rl': 'GNN-RL', 'gnn-rl-apf': 'GNN-RL-APF',
                 'gnn-rl-apf-lagrangian': 'GNN-RL-APF-Lagrangian', 'orca': 'ORCA (RVO2)',
                 'apf': 'APF (classic)'}

# Figure rows: (scenario, robots, method) whose episode 0 is drawn.
FIGURES = {
    'fig6_circle.png': ('Fig. 6: circle crossing, (a) GNN-RL-APF (top), (b) GNN-RL (bottom)',
                        [('circle', n, m) for m in ('gnn-rl-apf', 'gnn-rl')
                         for n in (2, 3, 4, 6, 8)], 5),
    'fig7_random.png': ('Fig. 7: 20 robots from random positions, GNN-RL-APF',
                        [('random', 20, 'gnn-rl-apf')], 1),
    'fig8_sparse.png': ('Fig. 8: sparse obstacles, (a) GNN-RL-APF-Lagrangian, (b) GNN-RL-APF',
                        [('sparse', 4, 'gnn-rl-apf-lagrangian'), ('sparse', 4, 'gnn-rl-apf')],
                        2),
    'baselines.png': ('Baselines: ORCA (top) and classic APF (bottom)',
                      [(s, n, m) for m in ('orca', 'apf')
                       for s, n in (('circle', 8), ('random', 20), ('sparse', 4), ('dense', 4))],
                      4),
}
FIGURE_ROWS = {row for _, rows, _ in FIGURES.values() for row in rows}


@dataclass
class Row:
    """One (scenario, robots, method) cell of a table and what happened to it."""

    table: int
    scenario: str
    robots: int
    method: str
    result: dict | None = None
    skipped: str | None = None  # why it was not run
    cached: bool = False

    @property
    def key(self) -> str:
        return f'{self.scenario}_n{self.robots}_{self.method}'


def _git_commit() -> str:
    try:
        out = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], capture_output=True,
                             text=True, timeout=10, cwd=Path(__file__).resolve().parent)
        return out.stdout.strip() or 'unknown'
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


def _same_settings(old: dict, want: dict) -> bool:
    return all(old.get(k) == v for k, v in want.items())


def _trace_path(cache: Path, key: str) -> Path:
    return cache / 'traces' / f'{key}.npz'


# ---------------------------------------------------------------------------- markdown
def _fmt(x, spec: str, scale: float = 1.0) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return '-'
    return format(x * scale, spec)


def _paper_cells(row: Row) -> tuple[str, str, str, str]:
    p = PAPER.get((row.scenario, row.robots, row.method))
    if p is None:
        return ('n/a',) * 4
    return f'{p[0]:.2f}', f'{p[1]:.3f}', f'{p[2]:.0f}', f'{p[3]:g}'


def table_markdown(spec: TableSpec, rows: list[Row]) -> str:
    """One table in the paper's layout with our numbers beside the paper's."""
    length_h = ('Avg trajectory length (m) ours', 'paper')
    step_h = ('Avg time step ours', 'paper')
    pair = (step_h, length_h) if spec.step_before_length else (length_h, step_h)
    head = ['Robots', 'Method', 'Success % (collision %) ours', 'paper',
            *pair[0], *pair[1], 'Time cost ours (ms / decision)', 'paper ("x10 s")',
            'Timeout %', 'Episode success %', 'Extra distance %', 'Episodes']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for row in rows:
        p_succ, p_len, p_step, p_cost = _paper_cells(row)
        label = METHOD_LABELS[row.method]
        if row.result is None:
            cells = [str(row.robots), label, f'not run: {row.skipped}', p_succ]
            blanks = ['-', p_len, '-', p_step] if not spec.step_before_length else \
                ['-', p_step, '-', p_len]
            cells += blanks + ['-', p_cost, '-', '-', '-', '-']
        else:
            r = row.result
            ours_len = (_fmt(r['avg_trajectory_length_m'], '.3f'), p_len)
            ours_step = (_fmt(r['avg_time_steps'], '.0f'), p_step)
            a, b = (ours_step, ours_len) if spec.step_before_length else (ours_len, ours_step)
            cells = [str(row.robots), label,
                     f'{_fmt(r["success_rate"], ".2f", 100)} '
                     f'({_fmt(r["collision_rate"], ".2f", 100)})', p_succ, *a, *b,
                     _fmt(r['decision_ms_mean'], '.3f'), p_cost,
                     _fmt(r['timeout_rate'], '.2f', 100),
                     _fmt(r['episode_success_rate'], '.2f', 100),
                     _fmt(r['extra_distance_ratio'], '.1f', 100), str(r['episodes'])]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def summary_markdown(rows: list[Row]) -> str:
    """Build the block the README quotes: per protocol row, our best variant vs the paper."""
    lines = [SUMMARY_START,
             '| Protocol | Robots | Ours: best pipeline variant, success % | Paper: best, '
             'success % | ORCA % | APF % |', '|---|---|---|---|---|---|']
    groups: dict[tuple[int, str, int], list[Row]] = {}
    for row in rows:
        groups.setdefault((row.table, row.scenario, row.robots), []).append(row)
    for (table, scenario, robots), members in groups.items():
        by_method = {r.method: r for r in members}
        ours = [(r.result['success_rate'], r.method) for r in members
                if r.method in PIPELINE and r.result is not None]
        best = max(ours) if ours else None
        papers = [(v[0], m) for (s, n, m), v in PAPER.items() if s == scenario and n == robots]
        paper_best = max(papers) if papers else None

        def base(m: str, by_method: dict = by_method) -> str:
            r = by_method.get(m)
            return _fmt(r.result['success_rate'], '.2f', 100) if r and r.result else '-'

        lines.append(
            f'| Table {table} ({scenario}) | {robots} | '
            + (f'{100 * best[0]:.2f} ({METHOD_LABELS[best[1]]})' if best else 'not run')
            + ' | '
            + (f'{paper_best[0]:.2f} ({METHOD_LABELS[paper_best[1]]})' if paper_best else '-')
            + f' | {base("orca")} | {base("apf")} |')
    lines.append(SUMMARY_END)
    return '\n'.join(lines)


def _policy_lines(rows: list[Row]) -> list[str]:
    seen = {}
    for row in rows:
        r = row.result
        if r and r.get('policy'):
            seen[repo_relative(r['policy'])] = (r.get('policy_sha256', '')[:12],
                                                r.get('policy_meta') or {})
    if not seen:
        return ['- Policies: none used (no pipeline row ran).']
    out = ['- Policies:']
    for path, (sha, meta) in seen.items():
        info = ', '.join(f'{k} {meta[k]}' for k in ('method', 'seed', 'robot_steps',
                                                     'wall_clock_h', 'commit') if k in meta)
        out.append(f'  - `{path}` (sha256 {sha}){": " + info if info else ""}')
    return out


def write_markdown(path: Path, rows: list[Row], figures: dict[str, Path], args, command: str,
                   wall_s: float) -> Path:
    """Write the whole report."""
    done = [r for r in rows if r.result is not None]
    lines = ['# Results: reproducing Bi et al. 2025, Tables 2-5 and Figs. 6-8', '']
    if args.quick:
        lines += [f'> **QUICK RUN** ({args.episodes} episodes per row, {QUICK_MAX_STEPS}-step '
                  'limit): a smoke test of the pipeline, not results.', '']
    solver = args.refine_solver
    lines += [
        f'Generated by `{command}` (commit {_git_commit()}, '
        f'{datetime.date.today().isoformat()}, {wall_s / 60:.1f} min for the rows computed in '
        'that run).',
        '',
        f'- Episodes per row: {args.episodes}; scenario seed {args.seed} for every row (the same '
        'seed gives the same episodes for every method; rows differ only in the controller).',
        f'- GNN-RL-APF-Lagrangian refinement solver: `{solver}`.',
        "- Realism: `ideal`, the paper's synchronous world (10 Hz scans and decisions in "
        'lock-step, true neighbour states); the deployment-faithful `tb3` rows are in '
        '`arena.md`. Every episode has its own layout (circle: random rotation, radius and '
        'spacing jitter; sparse/dense: start and goal jitter; `distinct_episodes` in each JSON).',
        *_policy_lines(rows),
        '- Protocols: `config/scenarios/{circle,random,sparse,dense}.yaml` (map sizes, obstacle '
        'counts and step limits; where they differ from the paper or fill in what it leaves '
        'unsaid is written in each file).',
        f'- Raw results: one JSON per row in `{_rel(path, args.results_dir)}/`.',
        '',
        '## How to read the tables',
        '',
        '- **Success %**: share of robots that reached their goal (within 0.2 m) without '
        'colliding; in parentheses the share that collided (Eq. 6: closer than R_s to an '
        'obstacle or 2 R_s to another robot). The rest timed out. Our episodes do not stop at '
        "the first collision as the paper's do: the collided robot stops and stays as an "
        'obstacle, the others go on. **Episode success %**: share of episodes in which every '
        'robot succeeded.',
        '- **Avg trajectory length** [m] and **avg time step** (0.1 s steps): over successful '
        'robots only, as in the paper. **Extra distance %**: trajectory length over the '
        'straight start-goal line, minus 1, successful robots.',
        '- **Time cost**: ours is the mean decision time per robot [ms], one batched call for '
        'every active robot of the batch divided by their number (amortised; the single-robot '
        'latency is `gnn-rl-nav bench latency`). The paper\'s column is headed "Average Time '
        'Cost (x10 s)" and is copied as printed; the two are not comparable.',
        "- **paper** columns: the paper's Tables 2-5 as published (citations, not our runs); "
        'the paper has no ORCA or APF rows.',
        '- ORCA gets privileged information (true positions and velocities of the other robots '
        'and the obstacle polygons, no LiDAR); APF and the pipeline variants see the LiDAR scan '
        'and the neighbours of the observation.',
        '',
        '## Summary',
        '',
        summary_markdown(rows),
        '',
    ]
    for spec in TABLES:
        members = [r for r in rows if r.table == spec.number]
        if not members:
            continue
        lines += [f'## Table {spec.number}: {spec.title}', '', table_markdown(spec, members), '']
    if figures:
        lines += ['## Figures', '']
        for name, fig in figures.items():
            lines += [f'### {FIGURES[name][0]}', '', f'![{name}]({_rel(path, fig)})', '']
    skipped = [r for r in rows if r.result is None]
    if skipped:
        lines += ['## Rows not run', '']
        lines += [f'- {r.key}: {r.skipped}' for r in skipped]
        lines.append('')
    lines.append(f'{len(done)} of {len(rows)} rows computed or reused.')
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return path


def _rel(md: Path, target: Path) -> str:
    return Path(os.path.relpath(Path(target).resolve(), md.resolve().parent)).as_posix()


# ---------------------------------------------------------------------------- running
class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # noqa: D401 - argparse's hook
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    """Command-line parser of ``gnn-rl-nav reproduce``."""
    p = _Parser(prog='gnn-rl-nav reproduce', description=__doc__.strip().splitlines()[0])
    p.add_argument('--episodes', type=int, default=None,
                   help='episodes per row (default 50; --quick: 2)')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--out', type=Path, default=Path('docs/results.md'))
    p.add_argument('--results-dir', type=Path, default=None,
                   help='raw JSON per row (default: results/ next to --out)')
    p.add_argument('--figures-dir', type=Path, default=None,
                   help='figures (default: figures/ next to --out)')
    p.add_argument('--cache', type=Path, default=Path('out/reproduce'),
                   help='episode traces for the figures')
    p.add_argument('--tables', type=int, nargs='+', default=[2, 3, 4, 5],
                   help='which tables to run (2 3 4 5)')
    p.add_argument('--policy-gnn-rl', default=None, help='policy for gnn-rl (default: shipped)')
    p.add_argument('--policy-gnn-rl-apf', default=None,
                   help='policy for the two APF variants (default: shipped)')
    p.add_argument('--refine-solver', default=DEFAULT_REFINE_SOLVER,
                   help=f'{" | ".join(REFINE_SOLVERS)} (default {DEFAULT_REFINE_SOLVER})')
    p.add_argument('--batch', type=int, default=None, help='worlds stepped together')
    p.add_argument('--threads', type=int, default=1, help='torch threads (0: torch default)')
    p.add_argument('--quick', action='store_true',
                   help=f'{QUICK_EPISODES} episodes, {QUICK_MAX_STEPS}-step limit: smoke test')
    p.add_argument('--fresh', action='store_true', help='ignore the row JSONs already there')
    p.add_argument('--no-figures', action='store_true')
    p.add_argument('--no-progress', action='store_true')
    return p


def _policy_for(method: str, args) -> str | None:
    if method == 'gnn-rl':
        return args.policy_gnn_rl
    if method in PIPELINE:
        return args.policy_gnn_rl_apf
    return None


def plan_rows(tables: list[int]) -> list[Row]:
    """Every (table, scenario, robots, method) row of the chosen tables, in the paper's order."""
    rows = []
    for spec in TABLES:
        if spec.number in tables:
            rows += [Row(spec.number, spec.scenario, n, m) for n in spec.robots
                     for m in spec.methods]
    return rows


def run_row(row: Row, args, cache: Path) -> None:
    """Compute (or reuse) one row; a row that cannot run records why."""
    policy = _policy_for(row.method, args)
    try:
        policy_file = resolve_policy(row.method, policy)
    except (FileNotFoundError, UsageError) as exc:
        row.skipped = str(exc)
        return
    want = {'episodes': args.episodes, 'seed': args.seed,
            'policy_sha256': file_sha256(policy_file) if policy_file else None,
            'refine_solver': args.refine_solver if row.method == 'gnn-rl-apf-lagrangian'
            else None, 'quick': bool(args.quick),
            **pipeline_defaults(policy_file, row.method),  # the detour, APF, follower
            'realism': {'profile': 'ideal', **load_realism('ideal').as_dict()}}
    json_path = args.results_dir / f'{row.key}.json'
    figure = (row.scenario, row.robots, row.method) in FIGURE_ROWS and not args.no_figures
    trace_file = _trace_path(cache, row.key)
    if json_path.is_file() and not args.fresh:
        old = json.loads(json_path.read_text(encoding='utf-8'))
        if _same_settings(old, want) and (not figure or trace_file.is_file()):
            row.result, row.cached = old, True
            return
    try:
        result = run_eval(row.scenario, row.robots, row.method, args.episodes, args.seed,
                          policy=policy_file, batch=args.batch,
                          refine_solver=args.refine_solver, progress=not args.no_progress,
                          record_trajectories=figure, threads=args.threads or None,
                          max_steps=QUICK_MAX_STEPS if args.quick else None)
    except (FileNotFoundError, ValueError) as exc:  # a missing policy, solver or binding
        row.skipped = str(exc)
        return
    traces = result.pop('trajectories', None)
    if traces:
        save_trace(traces[0], trace_file)
    result['quick'] = bool(args.quick)
    result['policy'] = repo_relative(result.get('policy'))
    save_json(result, json_path)
    row.result = result


def make_figures(rows: list[Row], args, cache: Path) -> dict[str, Path]:
    """Draw the figures whose rows have traces; returns name -> path."""
    from gnn_rl_nav.eval.plot import plot_episodes

    have = {(r.scenario, r.robots, r.method) for r in rows if r.result is not None}
    out = {}
    for name, (title, members, cols) in FIGURES.items():
        panels = []
        for scenario, robots, method in members:
            trace_file = _trace_path(cache, f'{scenario}_n{robots}_{method}')
            if (scenario, robots, method) in have and trace_file.is_file():
                trace = load_trace(trace_file)
                ok = int((trace.status == 1).sum())
                panels.append((trace, f'{METHOD_LABELS[method]}, N={robots}: '
                                      f'{ok}/{robots} reached'))
        if panels:
            out[name] = plot_episodes(panels, args.figures_dir / name,
                                      columns=min(cols, len(panels)), suptitle=title)
    return out


def main(argv: list[str] | None = None) -> int:
    """Run ``gnn-rl-nav reproduce`` (see :func:`build_parser`)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    if args.episodes is None:
        args.episodes = QUICK_EPISODES if args.quick else 50
    if args.episodes < 1:
        raise UsageError(f'episodes must be >= 1, got {args.episodes}')
    if args.seed < 0:
        raise UsageError(f'seed must be >= 0, got {args.seed}')
    bad = sorted(set(args.tables) - {t.number for t in TABLES})
    if bad:
        raise UsageError(f'unknown table(s) {bad}; choose from 2 3 4 5')
    if args.refine_solver not in REFINE_SOLVERS:
        raise UsageError(f'unknown refine solver {args.refine_solver!r}; choose one of '
                         f'{", ".join(REFINE_SOLVERS)}')
    for name in ('policy_gnn_rl', 'policy_gnn_rl_apf'):
        value = getattr(args, name)
        if value is not None and not Path(value).is_file():
            raise FileNotFoundError(f'policy file {value} does not exist')
    args.results_dir = args.results_dir or args.out.parent / 'results'
    args.figures_dir = args.figures_dir or args.out.parent / 'figures'
    command = 'gnn-rl-nav reproduce' + (' ' + ' '.join(argv) if argv else '')
    rows = plan_rows(args.tables)
    t0 = time.perf_counter()
    for k, row in enumerate(rows, 1):
        t_row = time.perf_counter()
        print(f'[{k}/{len(rows)}] Table {row.table}: {row.scenario} N={row.robots} '
              f'{row.method} ...', flush=True)
        run_row(row, args, args.cache)
        if row.result is None:
            print(f'    not run: {row.skipped}', flush=True)
        else:
            r = row.result
            how = 'reused' if row.cached else f'{time.perf_counter() - t_row:.1f} s'
            print(f'    success {100 * r["success_rate"]:.2f} % (collision '
                  f'{100 * r["collision_rate"]:.2f} %), {how}', flush=True)
    figures = {} if args.no_figures else make_figures(rows, args, args.cache)
    path = write_markdown(args.out, rows, figures, args, command, time.perf_counter() - t0)
    print(f'wrote {path} ({sum(r.result is not None for r in rows)} of {len(rows)} rows; '
          f'{len(figures)} figures)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
