"""
``gnn-rl-nav arena``: the hard benchmark, scenario x robots x realism profile x method.

The grid (:data:`GRID`) crosses the arena's scenarios (``config/scenarios``: circle up to 32
robots, swap, doorway, corridor, trap, dense and random crowds) with the realism profiles
``ideal`` and ``tb3`` (``config/realism``) and the five methods (our three pipeline variants,
ORCA, classic APF). Every row is :func:`gnn_rl_nav.eval.harness.run_eval` with the same seed,
so the methods of a row meet the very same episodes. Each row's result is cached as JSON under
``--rows-dir`` (default ``docs/arena/rows``) with the trajectories of its episode 0 beside it
(``.npz``, sampled every 0.5 s); a later run reuses every row whose settings match (seed,
episodes, policy hash, solver, realism, step limit), so an interrupted grid continues where it
stopped. ``--jobs`` runs rows in parallel processes (one torch thread each).

It writes ``docs/arena.md``: one table per scenario (success / collision / timeout %, extra
distance, time to goal over the straight line at full speed, angular roughness of the motion,
closest approach to robots and to obstacles, near-miss share, decision time per robot as a
ratio to ORCA's on the same row), a summary (our best variant vs ORCA vs APF under ``tb3``), and
one figure per scenario (episode 0 of the best and of the worst method, ``tb3``, most robots);
it prints the grid's wall time.

What each method sees (the same episodes, the same realism):

* ``gnn-rl``, ``gnn-rl-apf``, ``gnn-rl-apf-lagrangian``: the 3-frame LiDAR stack (a frame per
  scan that arrived), the goal and the K nearest neighbours' states as they reached the robot,
  all in the frame of the pose it believes it has;
* ``apf``: the same observation (newest scan frame and the neighbours);
* ``orca``: its believed pose, the neighbours' states as they reached it, and the *true*
  obstacle polygons (no LiDAR); see :mod:`gnn_rl_nav.eval.baselines`.
"""

from __future__ import annotations

import argparse
from concurrent.futures import as_completed, ProcessPoolExecutor
from dataclasses import dataclass
import datetime
import json
import math
import multiprocessing
import os
from pathlib import Path
import sys
import time

import numpy as np

from gnn_rl_nav.core.robot import BURGER
from gnn_rl_nav.core.settings import DEFAULT_REFINE_SOLVER
from gnn_rl_nav.eval.harness import (
    ALL_METHODS,
    file_sha256,
    pipeline_defaults,
    REFINE_SOLVERS,
    repo_relative,
    resolve_policy,
    run_eval,
    UsageError,
)
from gnn_rl_nav.eval.output import save_json
from gnn_rl_nav.eval.solvable import solvability, SOLVABILITY_SCENARIOS
from gnn_rl_nav.eval.trace import load_trace, save_trace
from gnn_rl_nav.sim.realism import load_realism, PROFILES

#: (scenario, robot counts) of the arena, in the order of ``docs/arena.md``.
GRID: tuple[tuple[str, tuple[int, ...]], ...] = (
    ('circle', (8, 16, 32)),
    ('swap', (8,)),
    ('doorway', (4,)),
    ('corridor', (6,)),
    ('trap', (1, 4)),
    ('dense', (8, 12)),
    ('random', (50, 80)),
)
METHODS = ALL_METHODS
ARENA_PROFILES = ('ideal', 'tb3')  # the grid's (`train` is the trainer's lock-step tb3)
PIPELINE = ALL_METHODS[:3]
METHOD_LABELS = {'gnn-rl': 'GNN-RL', 'gnn-rl-apf': 'GNN-RL-APF',
                 'gnn-rl-apf-lagrangian': 'GNN-RL-APF-Lagrangian', 'orca': 'ORCA (RVO2)',
                 'apf': 'APF (classic)'}
SCENARIO_NOTES = {
    'circle': 'robots on a circle (random rotation, radius and spacing jitter) cross to the '
              'antipode; 15 m x 15 m, open',
    'swap': 'two columns of robots 7 m apart exchange sides head-on; 12 m x 12 m, open',
    'doorway': 'two rooms joined by one 0.8-1.2 m door, robots crossing both ways; 10 m x 8 m',
    'corridor': 'a 6 m long, 1.2-1.6 m wide corridor, robots entering from both ends; '
                '14 m x 8 m',
    'trap': 'a 1-3 m wall or U-shaped cul-de-sac between starts and goals; 10 m x 8 m',
    'dense': '30 random obstacles, robots crossing the 20 m x 20 m map',
    'random': 'random starts and goals >= 10 m apart on an open 20 m x 20 m map',
}
SOLVABLE_MARGIN = 0.05  # [m] beyond R_s that the solvability paths keep from static surfaces
TRACE_EVERY = 5  # keep one trajectory sample in 5 (0.5 s) in the cached traces
DEFAULT_SEED = 2026
# Episodes a row by default: what fits the grid's 45 min on this 2-core machine with --jobs 2.
# 7 took 30.2 min with the sqp refinement (docs/arena/rows/full_run.json; 8 took 49.4 min with
# Ipopt); the 30 would take ~2 h: shrink episodes, not rows.
DEFAULT_EPISODES = 7


@dataclass
class Row:
    """One cell of the grid and its result (None until computed or reused)."""

    scenario: str
    robots: int
    profile: str
    method: str
    result: dict | None = None
    skipped: str | None = None
    cached: bool = False

    @property
    def key(self) -> str:
        return f'{self.profile}/{self.scenario}_n{self.robots}_{self.method}'


def plan_rows(scenarios: list[str] | None, profiles: list[str], methods: list[str],
              robots: dict[str, tuple[int, ...]] | None = None) -> list[Row]:
    """
    List the grid's rows in the order they are run.

    ``tb3`` first (the headline profile); within a profile the slow Lagrangian variant comes
    after every other method, and every scenario's first robot count comes before the second,
    so a grid cut short still covers every scenario in the summary.
    """
    rows = []
    order = sorted(profiles, key=lambda p: (p != 'tb3', p))
    grid = dict(GRID)
    names = scenarios or [name for name, _ in GRID]
    for profile in order:
        for late in (False, True):
            for rank in range(max(len((robots or {}).get(n, grid.get(n, ()))) for n in names)):
                for name in names:
                    counts = (robots or {}).get(name, grid.get(name, ()))
                    if rank < len(counts):
                        rows += [Row(name, counts[rank], profile, m) for m in methods
                                 if (m == 'gnn-rl-apf-lagrangian') == late]
    return rows


def _display_order(rows: list[Row]) -> list[Row]:
    """Rows of one scenario as tabulated: by robots, tb3 first, methods in METHODS order."""
    return sorted(rows, key=lambda r: (r.robots, r.profile != 'tb3', r.profile,
                                       METHODS.index(r.method)))


def _trace_file(rows_dir: Path, row: Row) -> Path:
    return rows_dir / f'{row.key}.npz'


def _wanted(row: Row, args) -> dict:
    policy_file = resolve_policy(row.method, None)
    return {
        'episodes': args.episodes, 'seed': args.seed,
        'policy_sha256': file_sha256(policy_file) if policy_file else None,
        'refine_solver': args.refine_solver if row.method == 'gnn-rl-apf-lagrangian' else None,
        'arena_max_steps': args.max_steps,
        **pipeline_defaults(policy_file, row.method),  # the detour, APF, follower
        'realism': {'profile': row.profile, **load_realism(row.profile).as_dict()},
    }


def _cached(row: Row, args) -> dict | None:
    path = args.rows_dir / f'{row.key}.json'
    if args.fresh or not path.is_file() or not _trace_file(args.rows_dir, row).is_file():
        return None
    old = json.loads(path.read_text(encoding='utf-8'))
    want = _wanted(row, args)
    return old if all(old.get(k) == v for k, v in want.items()) else None


def compute_row(row: Row, args) -> tuple[Row, float]:
    """Run one row (in a worker process); saves its JSON and trace. Returns it and its time."""
    import torch

    torch.set_num_threads(1)
    t0, cpu0 = time.perf_counter(), time.process_time()
    try:
        want = _wanted(row, args)
        result = run_eval(row.scenario, row.robots, row.method, args.episodes, args.seed,
                          refine_solver=args.refine_solver, progress=False,
                          record_trajectories=1, threads=1, max_steps=args.max_steps,
                          realism=row.profile)
    except (FileNotFoundError, ValueError) as exc:  # a missing policy, solver or binding
        row.skipped = str(exc)
        return row, time.perf_counter() - t0
    traces = result.pop('trajectories', None)
    if traces:
        save_trace(traces[0], _trace_file(args.rows_dir, row), TRACE_EVERY, np.float16)
    result['arena_max_steps'] = want['arena_max_steps']
    result['policy'] = repo_relative(result.get('policy'))
    result['row_cpu_s'] = time.process_time() - cpu0  # [s] this row's CPU time
    save_json(result, args.rows_dir / f'{row.key}.json')
    row.result = result
    return row, time.perf_counter() - t0


# ---------------------------------------------------------------------------- markdown
def _f(x, spec: str, scale: float = 1.0) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return '-'
    return format(x * scale, spec)


def _rank(r: dict) -> tuple:
    """Sort key, best first: success, then fewer collisions, then a quicker arrival."""
    ttg = r.get('time_to_goal_ratio')
    return (-r['success_rate'], r['collision_rate'],
            ttg if ttg is not None and not math.isnan(ttg) else math.inf)


def paired_time_ratio(res: dict, base: dict) -> tuple[float, int] | None:
    """
    Time to goal over ``base``'s on the robots both brought in (same episode, same robot).

    :return: (mean of ``res``'s time ratios over mean of ``base``'s, on those robots; the
        number of robots), or None when a row has no ``robot_time_ratios`` (an older row), the
        two rows met other episodes, or no robot reached its goal under both.
    """
    a, b = res.get('robot_time_ratios'), base.get('robot_time_ratios')
    if a is None or b is None or res.get('seed') != base.get('seed') \
            or [len(e) for e in a] != [len(e) for e in b]:
        return None
    pairs = [(x, y) for ra, rb in zip(a, b, strict=True)
             for x, y in zip(ra, rb, strict=True) if x is not None and y is not None]
    if not pairs:
        return None
    return sum(x for x, _ in pairs) / sum(y for _, y in pairs), len(pairs)


def _paired_cell(res: dict, base: dict | None) -> str:
    paired = paired_time_ratio(res, base) if base else None
    return '-' if paired is None else f'{paired[0]:.2f} ({paired[1]})'


COLUMNS = ('Robots', 'Profile', 'Method', 'Success %', 'Collision %', 'Timeout %',
           'Extra distance %', 'Time to goal (x straight)',
           'Time to goal, both reached (x ORCA; robots)', 'Angular roughness (rad/s)',
           'Closest robot (m)', 'Closest obstacle (m)', 'Near misses %',
           'Decision time (x ORCA)', 'Episodes (distinct)')


def scenario_table(rows: list[Row]) -> str:
    """Return the markdown table of one scenario's rows."""
    lines = ['| ' + ' | '.join(COLUMNS) + ' |', '|' + '---|' * len(COLUMNS)]
    orca = {(r.robots, r.profile): r.result for r in rows if r.method == 'orca' and r.result}
    for r in rows:
        res = r.result
        if res is None:
            lines.append(f'| {r.robots} | {r.profile} | {METHOD_LABELS[r.method]} | '
                         f'not run: {r.skipped or "pending"} |' + ' |' * (len(COLUMNS) - 4))
            continue
        base = orca.get((r.robots, r.profile))
        ratio = (res['decision_ms_mean'] / base['decision_ms_mean']
                 if base and res.get('decision_ms_mean') and base.get('decision_ms_mean')
                 else None)
        cells = [str(r.robots), r.profile, METHOD_LABELS[r.method],
                 _f(res['success_rate'], '.1f', 100), _f(res['collision_rate'], '.1f', 100),
                 _f(res['timeout_rate'], '.1f', 100),
                 _f(res['extra_distance_ratio'], '.1f', 100),
                 _f(res.get('time_to_goal_ratio'), '.2f'), _paired_cell(res, base),
                 _f(res.get('angular_roughness'), '.3f'),
                 _f(res.get('closest_robot_m'), '.3f'), _f(res.get('closest_obstacle_m'), '.3f'),
                 _f(res.get('near_miss_share'), '.1f', 100), _f(ratio, '.2f'),
                 f'{res["episodes"]} ({res.get("distinct_episodes", "-")})']
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def summary_table(rows: list[Row], profile: str = 'tb3') -> str:
    """Our best pipeline variant vs ORCA vs APF per (scenario, robots) under ``profile``."""
    lines = ['| Scenario | Robots | Ours: best variant, success % (collision %) | ORCA % (coll.) '
             '| APF % (coll.) |', '|---|---|---|---|---|']
    keys = list(dict.fromkeys((r.scenario, r.robots) for r in rows if r.profile == profile))
    grid = [name for name, _ in GRID]
    keys.sort(key=lambda k: (grid.index(k[0]) if k[0] in grid else len(grid), k[1]))
    for scenario, n in keys:
        here = {r.method: r.result for r in rows
                if (r.scenario, r.robots, r.profile) == (scenario, n, profile) and r.result}
        ours = sorted((m for m in PIPELINE if m in here), key=lambda m: _rank(here[m]))

        def cell(res: dict | None) -> str:
            if res is None:
                return 'not run'
            succ, coll = _f(res['success_rate'], '.1f', 100), _f(res['collision_rate'], '.1f', 100)
            return f'{succ} ({coll})'

        best = f'{cell(here[ours[0]])} {METHOD_LABELS[ours[0]]}' if ours else 'not run'
        lines.append(f'| {scenario} | {n} | {best} | {cell(here.get("orca"))} | '
                     f'{cell(here.get("apf"))} |')
    return '\n'.join(lines)


def make_figures(rows: list[Row], args) -> dict[str, Path]:
    """One figure per scenario: episode 0 of its best and worst method (tb3, most robots)."""
    from gnn_rl_nav.eval.plot import plot_episodes

    out = {}
    for scenario in dict.fromkeys(r.scenario for r in rows):
        done = [r for r in rows if r.scenario == scenario and r.result
                and _trace_file(args.rows_dir, r).is_file()]
        if not done:
            continue
        profile = 'tb3' if any(r.profile == 'tb3' for r in done) else done[0].profile
        n = max(r.robots for r in done if r.profile == profile)
        cands = sorted((r for r in done if r.profile == profile and r.robots == n),
                       key=lambda r: _rank(r.result))
        picks = [cands[0]] if len(cands) == 1 else [cands[0], cands[-1]]
        panels = []
        for label, r in zip(('best', 'worst'), picks, strict=False):
            trace = load_trace(_trace_file(args.rows_dir, r), np.float64)
            ok = int((trace.status == 1).sum())
            panels.append((trace, f'{label}: {METHOD_LABELS[r.method]} '
                                  f'({100 * r.result["success_rate"]:.0f} % of the row), '
                                  f'episode 0: {ok}/{n} reached'))
        out[scenario] = plot_episodes(
            panels, args.figures_dir / f'arena_{scenario}.png', columns=len(panels),
            suptitle=f'{scenario}, {n} robots, realism {profile}')
    return out


def write_markdown(rows: list[Row], figures: dict[str, Path], args, command: str,
                   wall_s: float) -> Path:
    """Write ``docs/arena.md`` (``args.out``)."""
    from gnn_rl_nav.eval.report import _git_commit

    out = args.out
    done = [r for r in rows if r.result]
    computed = sum(1 for r in done if not r.cached)
    date = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d')
    tb3, ideal = load_realism('tb3'), load_realism('ideal')
    knobs = ', '.join(f'{k} {v}' for k, v in tb3.as_dict().items() if v != getattr(ideal, k))
    lines = [
        '# The arena: where the methods separate',
        '',
        f'Generated by `{command}` (commit {_git_commit()}, {date}): {len(done)} of '
        f'{len(rows)} rows ({computed} computed in this run, the rest reused); grid wall time '
        f'of this run {wall_s / 60:.1f} min.' + _last_run_text(args, this_run=computed > 0),
        '',
        f'- Seed {args.seed} for every row (every method of a row meets the same episodes); '
        f'{args.episodes} episodes a row' + (f', step limit {args.max_steps}'
                                             if args.max_steps else '') + '.',
        f"- Realism: `ideal` (the paper's synchronous world) and `tb3` ({knobs}; every value "
        'and its source in `config/realism/tb3.yaml`).',
        f'- GNN-RL-APF-Lagrangian refinement solver: `{args.refine_solver}`. Policies: the '
        'shipped ones (`gnn_rl_nav/policies/`).',
        '- What each method sees: the pipeline variants and APF the 3-frame LiDAR stack (a '
        "frame per arrived scan), the goal and the neighbours' states as they reached the "
        'robot, in the frame of the pose it believes it has; ORCA its believed pose, the same '
        'late and lossy neighbour states, and the true obstacle polygons (no LiDAR); one RVO2 '
        'query per robot on its own view (under `ideal`: one joint RVO2 step per world).',
        '- Raw rows: `arena/rows/<profile>/<scenario>_n<N>_<method>.json` (and `.npz`: '
        "episode 0's trajectories).",
        '',
        '## How to read the tables',
        '',
        '- **Success / collision / timeout %**: share of robots (Eq. 6 collisions: closer than '
        'R_s to an obstacle or 2 R_s to a robot; a collided robot stays as an obstacle).',
        '- **Extra distance %**: path length over the straight line, minus 1, successful '
        'robots. **Time to goal**: arrival time over the straight line at full speed '
        "(0.22 m/s), successful robots; **both reached (x ORCA)**: the same over ORCA's "
        'on the robots both brought in (same episode, same robot; how many), a comparison '
        'that does not favour the method that reaches only its easy goals.',
        '- **Angular roughness**: mean change of the angular velocity between consecutive '
        '0.1 s samples while moving [rad/s] (lower is smoother).',
        '- **Closest robot / obstacle**: per episode the smallest surface-to-surface gap to '
        'another robot / to a static obstacle or wall, averaged over the episodes [m] '
        '(negative: a collision). **Near misses %**: robots that came closer than d_safe = '
        '0.2 m (surface to surface) to anything without colliding.',
        "- **Decision time (x ORCA)**: mean decision time per robot over ORCA's on the same "
        'row (pipeline and APF: one batched call for every deciding robot, divided by their '
        'number; ORCA: a Python loop of RVO2 calls).',
        '- **Episodes (distinct)**: episodes, and how many had distinct start/goal layouts.',
        '',
        '## Summary (realism `tb3`)',
        '',
        summary_table(rows, 'tb3'),
        '',
        '## Summary (realism `ideal`)',
        '',
        summary_table(rows, 'ideal'),
        '',
    ]
    for scenario in sorted(dict.fromkeys(r.scenario for r in rows),
                           key=lambda s: [n for n, _ in GRID].index(s)):
        lines += [f'## {scenario}', '', f'{SCENARIO_NOTES.get(scenario, "")} '
                  f'(`config/scenarios/{scenario}.yaml`).', '']
        lines += [scenario_table(_display_order([r for r in rows if r.scenario == scenario])),
                  '']
        if scenario in SOLVABILITY_SCENARIOS:
            counts = sorted({r.robots for r in rows if r.scenario == scenario})
            lines += [solvability_line(scenario, counts, args), '']
        if scenario in figures:
            rel = os.path.relpath(figures[scenario], out.parent)
            lines += [f'![{scenario}]({rel})', '']
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text('\n'.join(lines), encoding='utf-8')
    return out


LAST_RUN = 'last_run.json'  # in the rows folder: the latest run that computed rows
FULL_RUN = 'full_run.json'  # ... and the latest that computed every row of its grid


def _last_run_text(args, this_run: bool = False) -> str:
    """
    Describe the latest runs that computed rows (a full run's wall time is the grid's).

    :param this_run: the run writing the report computed rows, so the latest record is its
        own (already stated) and is left out.
    """
    def load(name: str) -> dict | None:
        path = args.rows_dir / name
        return json.loads(path.read_text()) if path.exists() else None

    full, last = load(FULL_RUN), load(LAST_RUN)
    runs = [('The latest run that computed every row', full)]
    if last != full:  # a partial run after the full one
        runs.append(('The latest run that computed rows', last))
    if this_run:
        runs = [(what, run) for what, run in runs if run != last]
    return ''.join(f" {what}: `{run['command']}` (commit {run['commit']}, {run['date']}), "
                   f"{run['rows_run']} rows in {run['wall_s'] / 60:.1f} min with {run['jobs']} "
                   'jobs on this 2-core machine.' for what, run in runs if run)


def save_last_run(args, command: str, rows_run: int, rows_total: int, wall_s: float) -> None:
    """Record a run that computed rows (read by :func:`_last_run_text`)."""
    from gnn_rl_nav.eval.report import _git_commit

    date = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d')
    run = {'command': command, 'commit': _git_commit(), 'date': date, 'rows_run': rows_run,
           'wall_s': round(wall_s, 1), 'jobs': args.jobs}
    save_json(run, args.rows_dir / LAST_RUN)
    if rows_run == rows_total == full_grid_rows():
        save_json(run, args.rows_dir / FULL_RUN)


def full_grid_rows() -> int:
    """Rows of the whole grid: every scenario's robot counts x the profiles x the methods."""
    return sum(len(counts) for _, counts in GRID) * len(ARENA_PROFILES) * len(METHODS)


def solvability_line(scenario: str, counts: list[int], args) -> str:
    """Say what :func:`~gnn_rl_nav.eval.solvable.solvability` finds in the rows' episodes."""
    from gnn_rl_nav.sim.scenarios import make_scenario

    clearance = BURGER.radius + SOLVABLE_MARGIN
    parts = []
    for n in counts:
        overrides = {'max_steps': args.max_steps} if args.max_steps else {}
        sc = make_scenario(scenario, args.episodes, n, args.seed, **overrides)
        v = solvability(sc, clearance, BURGER.max_lin_vel)
        parts.append(f'{n} robots: shortest path p50 {v["ratio_p50"]:.2f}x / max '
                     f'{v["ratio_max"]:.2f}x the straight line, the longest '
                     f'{v["longest_m"]:.1f} m = {v["longest_s"]:.0f} s at '
                     f'{BURGER.max_lin_vel} m/s of the {v["limit_s"]:.0f} s step limit, '
                     f'{v["unreachable"]} of {v["robots"]} robots without a path')
    return ('**Solvable within the step limit?** A lone robot, around the true obstacles '
            f'with {clearance:.3f} m clearance (R_s + {SOLVABLE_MARGIN} m; grid wavefront, '
            '`gnn_rl_nav/eval/solvable.py`; robots coming the other way add waiting): '
            + '; '.join(parts) + '.')


# ---------------------------------------------------------------------------- CLI
class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # noqa: D401 - argparse's hook
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    """Command-line parser of ``gnn-rl-nav arena``."""
    p = _Parser(prog='gnn-rl-nav arena', description=__doc__.strip().splitlines()[0])
    p.add_argument('--seed', type=int, default=DEFAULT_SEED)
    p.add_argument('--episodes', type=int, default=DEFAULT_EPISODES,
                   help=f'episodes a row (default {DEFAULT_EPISODES}: the grid in ~45 min here)')
    p.add_argument('--jobs', type=int, default=1, help='rows run in parallel processes')
    p.add_argument('--scenarios', nargs='+', default=None,
                   help=f'only these scenarios (default all: {" ".join(n for n, _ in GRID)})')
    p.add_argument('--robots', nargs='+', default=None, metavar='SCENARIO=N[,N]',
                   help="robot counts instead of the grid's, e.g. circle=8,16")
    p.add_argument('--profiles', nargs='+', default=list(ARENA_PROFILES),
                   help=f'realism profiles (default: {" ".join(ARENA_PROFILES)})')
    p.add_argument('--methods', nargs='+', default=list(METHODS))
    p.add_argument('--refine-solver', default=DEFAULT_REFINE_SOLVER,
                   help=f"gnn-rl-apf-lagrangian refinement (default {DEFAULT_REFINE_SOLVER}, "
                        "the navigator's)")
    p.add_argument('--max-steps', type=int, default=None, help='step limit (smoke runs only)')
    p.add_argument('--out', type=Path, default=Path('docs/arena.md'))
    p.add_argument('--rows-dir', type=Path, default=None,
                   help='row cache (default: arena/rows next to --out)')
    p.add_argument('--figures-dir', type=Path, default=None,
                   help='figures (default: figures next to --out)')
    p.add_argument('--fresh', action='store_true', help='recompute every row')
    p.add_argument('--report-only', action='store_true',
                   help='run nothing: write docs/arena.md from the rows already cached')
    p.add_argument('--no-progress', action='store_true')
    return p


def _parse_robots(items: list[str] | None) -> dict[str, tuple[int, ...]] | None:
    if not items:
        return None
    out = {}
    for item in items:
        name, sep, counts = item.partition('=')
        try:
            out[name] = tuple(int(c) for c in counts.split(','))
        except ValueError:
            raise UsageError(f'--robots needs SCENARIO=N[,N], got {item!r}') from None
        if not sep or not out[name] or min(out[name]) < 1:
            raise UsageError(f'--robots needs SCENARIO=N[,N], got {item!r}')
    return out


def main(argv: list[str] | None = None) -> int:
    """Run ``gnn-rl-nav arena`` (see :func:`build_parser`)."""
    from tqdm import tqdm

    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    for name, value, low in (('seed', args.seed, 0), ('episodes', args.episodes, 1),
                             ('jobs', args.jobs, 1)):
        if value < low:
            raise UsageError(f'{name} must be >= {low}, got {value}')
    if args.max_steps is not None and args.max_steps < 1:
        raise UsageError(f'max-steps must be >= 1, got {args.max_steps}')
    known = [n for n, _ in GRID]
    for name in args.scenarios or []:
        if name not in known:
            raise UsageError(f'unknown arena scenario {name!r}; choose from {", ".join(known)}')
    for m in args.methods:
        if m not in METHODS:
            raise UsageError(f'unknown method {m!r}; choose from {", ".join(METHODS)}')
    for prof in args.profiles:
        if prof not in PROFILES:
            raise UsageError(f'unknown profile {prof!r}; choose from {", ".join(PROFILES)}')
    if args.refine_solver not in REFINE_SOLVERS:
        raise UsageError(f'unknown refine solver {args.refine_solver!r}')
    robots = _parse_robots(args.robots)
    args.rows_dir = args.rows_dir or args.out.parent / 'arena' / 'rows'
    args.figures_dir = args.figures_dir or args.out.parent / 'figures'
    command = 'gnn-rl-nav arena' + (' ' + ' '.join(argv) if argv else '')
    scenarios = args.scenarios or (list(robots) if robots else None)
    rows = plan_rows(scenarios, args.profiles, args.methods, robots)
    t0 = time.perf_counter()
    todo = []
    for row in rows:
        cached = _cached(row, args)
        if cached is not None:
            row.result, row.cached = cached, True
        else:
            todo.append(row)
    if args.report_only:
        todo = []
    print(f'arena: {len(rows)} rows, {len(rows) - len(todo)} reused, {len(todo)} to run '
          f'(seed {args.seed}, {args.episodes} episodes, {args.jobs} jobs)', flush=True)
    bar = tqdm(total=len(rows), initial=len(rows) - len(todo), unit='row', file=sys.stderr,
               disable=args.no_progress, dynamic_ncols=True)
    by_key = {r.key: r for r in rows}

    def finished(row: Row, seconds: float) -> None:
        by_key[row.key].result, by_key[row.key].skipped = row.result, row.skipped
        r = row.result
        what = (f'success {100 * r["success_rate"]:.1f} % (collision '
                f'{100 * r["collision_rate"]:.1f} %)' if r else f'not run: {row.skipped}')
        bar.write(f'{row.key}: {what}, {seconds:.1f} s')
        bar.update(1)

    try:
        if args.jobs == 1:
            for row in todo:
                finished(*compute_row(row, args))
        else:
            ctx = multiprocessing.get_context('spawn')
            with ProcessPoolExecutor(args.jobs, mp_context=ctx) as pool:
                futures = [pool.submit(compute_row, row, args) for row in todo]
                for fut in as_completed(futures):
                    finished(*fut.result())
    finally:
        bar.close()
        wall = time.perf_counter() - t0
        ran = sum(1 for r in todo if by_key[r.key].result is not None)
        if ran:
            save_last_run(args, command, ran, len(rows), wall)
        figures = make_figures(rows, args)
        path = write_markdown(rows, figures, args, command, wall)
        print(f'wrote {path} ({sum(r.result is not None for r in rows)} of {len(rows)} rows, '
              f'{len(figures)} figures)')
        print(f'grid wall time: {wall:.1f} s ({wall / 60:.1f} min) for {len(todo)} rows run '
              f'here with {args.jobs} jobs')
    return 0


if __name__ == '__main__':
    sys.exit(main())
