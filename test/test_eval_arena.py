"""
``gnn-rl-nav arena`` end to end on a tiny grid: the CI smoke of the arena.

Two one-robot and two-robot rows per profile and method, 2 episodes of 40 steps: well under a
minute.
"""

from __future__ import annotations

import json

import pytest

from gnn_rl_nav.eval.arena import GRID, main, METHODS, paired_time_ratio, plan_rows, summary_table
from gnn_rl_nav.eval.harness import run_eval, UsageError


def test_arena__tiny_grid_writes_tables_figures_and_reuses_its_rows(tmp_path, capsys):
    out = tmp_path / 'arena.md'
    argv = ['--robots', 'trap=1', 'swap=2', '--methods', 'gnn-rl-apf', 'orca', 'apf',
            '--episodes', '2', '--max-steps', '40', '--seed', '3', '--out', str(out),
            '--no-progress']
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert '12 to run' in printed and 'grid wall time:' in printed
    text = out.read_text()
    for heading in ('## Summary (realism `tb3`)', '## trap', '## swap'):
        assert heading in text
    assert text.count('| 1 | tb3 |') == 3 and text.count('| 2 | ideal |') == 3
    row = json.loads((tmp_path / 'arena' / 'rows' / 'tb3' / 'trap_n1_orca.json').read_text())
    assert row['realism']['profile'] == 'tb3' and row['episodes'] == 2
    assert row['distinct_episodes'] == 2 and row['seed'] == 3
    for key in ('time_to_goal_ratio', 'angular_roughness', 'closest_obstacle_m',
                'near_miss_share'):
        assert key in row
    ratios = row['robot_time_ratios']  # per episode and robot, None: not reached
    assert len(ratios) == 2 and all(len(r) == 1 for r in ratios)
    assert sum(r is not None for e in ratios for r in e) == row['robots_reached']
    assert 'Time to goal, both reached (x ORCA; robots)' in text
    for name in ('arena_trap.png', 'arena_swap.png'):
        png = tmp_path / 'figures' / name
        assert png.read_bytes()[:4] == b'\x89PNG'
    assert '](figures/arena_trap.png)' in text
    assert '**Solvable within the step limit?**' in text.split('## trap')[1]
    assert '1 robots: shortest path' in text and '0 of 2 robots without a path' in text
    # The run is recorded beside the rows and the report names it; a tiny grid is not the
    # whole grid, so it is no full run (that record is the grid's wall time).
    last = json.loads((tmp_path / 'arena' / 'rows' / 'last_run.json').read_text())
    assert last['rows_run'] == 12 and last['jobs'] == 1 and last['wall_s'] > 0
    assert not (tmp_path / 'arena' / 'rows' / 'full_run.json').exists()
    # ... once: this run is the latest that computed rows, so the header states it only once.
    assert 'computed in this run' in text and 'The latest run that computed rows' not in text
    # A second run reuses every row (resumable), writes the same tables and names the run
    # that computed them.
    assert main(argv) == 0
    assert '12 reused, 0 to run' in capsys.readouterr().out
    again = out.read_text()
    assert again.split('## How to read')[1] == text.split('## How to read')[1]
    assert 'The latest run that computed rows: `gnn-rl-nav arena --robots' in again
    assert json.loads((tmp_path / 'arena' / 'rows' / 'last_run.json').read_text()) == last


def test_arena__grid_puts_tb3_first_and_the_summary_compares_our_best_with_the_baselines():
    rows = plan_rows(['trap'], ['ideal', 'tb3'], ['gnn-rl', 'gnn-rl-apf', 'orca', 'apf'])
    assert [r.profile for r in rows[:8]] == ['tb3'] * 8
    assert {r.robots for r in rows} == {1, 4}
    for r, s in zip(rows, (0.5, 0.75, 0.9, 1.0) * 4, strict=True):
        r.result = {'success_rate': s, 'collision_rate': 0.0, 'time_to_goal_ratio': 1.2}
    table = summary_table(rows, 'tb3')
    assert '| trap | 1 | 75.0 (0.0) GNN-RL-APF | 90.0 (0.0) | 100.0 (0.0) |' in table


@pytest.mark.parametrize('argv, message', [
    (['--scenarios', 'moon'], 'unknown arena scenario'),
    (['--methods', 'teleport'], 'unknown method'),
    (['--profiles', 'mars'], 'unknown profile'),
    (['--episodes', '0'], 'episodes must be >= 1'),
    (['--robots', 'circle=many'], 'SCENARIO=N'),
])
def test_arena__user_mistakes_are_usage_errors(argv, message, tmp_path):
    with pytest.raises(UsageError, match=message):
        main([*argv, '--out', str(tmp_path / 'a.md')])


@pytest.mark.parametrize('scenario', [name for name, _ in GRID])
def test_arena__every_scenario_runs_every_method_under_tb3(scenario):
    n = min(dict(GRID)[scenario])
    for method in METHODS:
        r = run_eval(scenario, n, method, 1, 0, progress=False, max_steps=3, realism='tb3',
                     refine_solver='dual')
        assert r['robots_total'] == n and r['realism']['profile'] == 'tb3', method
        assert r['robot_steps'] > 0, method


def test_arena__time_against_orca_is_compared_on_the_robots_both_brought_in():
    # Two episodes of two robots; None: that robot did not reach its goal.
    ours = {'seed': 1, 'robot_time_ratios': [[1.2, 1.5], [None, 1.1]]}
    orca = {'seed': 1, 'robot_time_ratios': [[1.0, None], [1.3, 1.1]]}
    ratio, robots = paired_time_ratio(ours, orca)
    assert robots == 2 and ratio == pytest.approx((1.2 + 1.1) / (1.0 + 1.1))
    assert paired_time_ratio(ours, {'seed': 1}) is None  # a row from before the field
    assert paired_time_ratio(ours, {**orca, 'seed': 2}) is None  # other episodes
    assert paired_time_ratio(ours, {'seed': 1, 'robot_time_ratios': [[None, None]] * 2}) is None
