"""``gnn-rl-nav reproduce --quick`` and ``gnn-rl-nav bench latency`` on tiny budgets."""

import json

import pytest
import torch

from gnn_rl_nav import cli
from gnn_rl_nav.apps.bench import main as bench_main
from gnn_rl_nav.core.policy import GnnPolicy
from gnn_rl_nav.eval.report import main as report_main
from gnn_rl_nav.eval.report import PAPER, SUMMARY_END, SUMMARY_START


@pytest.fixture(scope='module')
def policy_file(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp('policy') / 'p.pt'
    GnnPolicy().save(path)
    return path


def test_reproduce_quick__writes_tables_beside_the_paper_json_rows_and_figures(
        tmp_path, policy_file, capsys):
    out = tmp_path / 'docs' / 'results.md'
    args = ['reproduce', '--quick', '--tables', '2', '4', '--out', str(out), '--cache',
            str(tmp_path / 'cache'), '--policy-gnn-rl', str(policy_file),
            '--policy-gnn-rl-apf', str(policy_file), '--no-progress']
    assert cli.main(args) == 0
    text = out.read_text()
    assert 'QUICK RUN' in text and 'gnn-rl-nav reproduce --quick' in text
    assert '## Table 2' in text and '## Table 4' in text and '## Table 3' not in text
    assert 'Success % (collision %) ours | paper' in text
    assert f'{PAPER[("circle", 8, "gnn-rl-apf")][1]:.3f}' in text  # the paper's 12.087 m
    assert SUMMARY_START in text and SUMMARY_END in text
    rows = sorted(p.name for p in (tmp_path / 'docs' / 'results').glob('*.json'))
    assert 'circle_n2_gnn-rl.json' in rows and 'sparse_n4_apf.json' in rows
    data = json.loads((tmp_path / 'docs' / 'results' / 'circle_n4_apf.json').read_text())
    assert data['episodes'] == 2 and data['quick'] is True
    figures = tmp_path / 'docs' / 'figures'
    assert (figures / 'fig6_circle.png').stat().st_size > 1000
    assert (figures / 'fig8_sparse.png').is_file()
    assert '](figures/fig6_circle.png)' in text
    # A second run reuses every row whose JSON matches.
    capsys.readouterr()
    assert cli.main(args) == 0
    printed = capsys.readouterr().out
    assert printed.count('reused') >= len(rows) - 2  # rows not run (no binding) are retried


def test_reproduce__unknown_table_is_a_usage_error(tmp_path):
    with pytest.raises(ValueError, match='unknown table'):
        report_main(['--tables', '7', '--out', str(tmp_path / 'r.md')])


@pytest.mark.slow  # the longest unmarked test: minutes of decisions on a busy machine
def test_bench_latency__rows_for_every_variant_and_neighbour_count(tmp_path):
    out = tmp_path / 'latency.json'
    assert cli.main(['bench', 'latency', '--samples', '3', '--configs', '2', '--json',
                     str(out)]) == 0
    data = json.loads(out.read_text())
    rows = data['rows']
    assert {r['neighbours'] for r in rows} == {0, 5, 10, 20}
    assert {'gnn-rl', 'gnn-rl-apf'} <= {r['method'] for r in rows}
    for r in rows:
        assert {'method', 'neighbours', 'p50_ms', 'p99_ms', 'samples'} <= set(r)
        assert r['samples'] == 3 and 0 < r['p50_ms'] <= r['p99_ms']
        assert r['neighbours_in_observation'] <= 6
    assert 'gnn-rl' in data['policies']


def test_bench_sim__saves_the_simulator_rows(tmp_path):
    out = tmp_path / 'sim.json'
    assert cli.main(['bench', 'sim', '--batch-sizes', '2', '--robots', '2', '--steps', '2',
                     '--json', str(out)]) == 0
    rows = json.loads(out.read_text())['rows']
    assert rows[0]['batch'] == 2 and rows[0]['robot_steps_per_s'] > 0
    assert 'lidar_speedup' in rows[-1]


def test_bench__unknown_kind_is_a_usage_error():
    with pytest.raises(ValueError, match="unknown benchmark 'gpu'"):
        bench_main(['gpu'])
