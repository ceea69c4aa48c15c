"""``gnn-rl-nav eval`` end to end: JSON keys, the plot, batching, and one-line user errors."""

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from gnn_rl_nav import cli
from gnn_rl_nav.core.policy import GnnPolicy
from gnn_rl_nav.eval.harness import run_eval, UsageError

REQUIRED_KEYS = {
    'scenario', 'robots', 'method', 'episodes', 'seed', 'success_rate', 'collision_rate',
    'timeout_rate', 'episode_success_rate', 'avg_trajectory_length_m', 'avg_time_steps',
    'extra_distance_ratio', 'decision_ms_p50', 'decision_ms_p99', 'policy', 'refine_solver',
    'decision_ms_basis',
}


@pytest.fixture(scope='module')
def policy_file(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp('policy') / 'p.pt'
    GnnPolicy().save(path)
    return path


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'gnn_rl_nav.cli', 'eval', *args],
                          capture_output=True, text=True, timeout=120)


def test_eval__pipeline_run_writes_the_json_keys_the_table_and_the_plot(tmp_path, policy_file,
                                                                        capsys):
    out, png = tmp_path / 'r.json', tmp_path / 'r.png'
    rc = cli.main(['eval', '--scenario', 'single', '--robots', '1', '--method', 'gnn-rl-apf',
                   '--episodes', '2', '--seed', '3', '--policy', str(policy_file),
                   '--json', str(out), '--plot', str(png), '--no-progress'])
    assert rc == 0
    data = json.loads(out.read_text())
    assert REQUIRED_KEYS <= set(data)
    assert (data['scenario'], data['robots'], data['method'], data['episodes'], data['seed']) \
        == ('single', 1, 'gnn-rl-apf', 2, 3)
    assert data['policy'] == str(policy_file)
    assert data['decision_ms_basis'] == 'batched-per-robot'
    assert data['success_rate'] + data['collision_rate'] + data['timeout_rate'] \
        == pytest.approx(1.0)
    assert data['decision_ms_p50'] > 0
    assert png.stat().st_size > 1000 and png.read_bytes()[:4] == b'\x89PNG'
    printed = capsys.readouterr().out
    header = printed.splitlines()[1]
    cols = ['Success Rate (%)', 'Average Trajectory Length (m)', 'Average Time Step',
            'Average Time Cost']
    assert [header.index(c) for c in cols] == sorted(header.index(c) for c in cols)


def test_eval__batch_size_changes_speed_not_results():
    whole = run_eval('circle', 3, 'apf', 3, 5, progress=False)
    chunked = run_eval('circle', 3, 'apf', 3, 5, batch=1, progress=False)
    for key in ('success_rate', 'collision_rate', 'avg_trajectory_length_m', 'avg_time_steps'):
        assert whole[key] == pytest.approx(chunked[key])


def test_eval__records_one_trajectory_per_episode_from_the_start():
    r = run_eval('circle', 2, 'apf', 2, 0, progress=False, record_trajectories=True)
    traces = r['trajectories']
    assert len(traces) == 2
    assert traces[0].positions.shape[1:] == (2, 2)
    assert traces[0].positions[0].ravel().tolist() == pytest.approx(
        traces[0].start[:, :2].ravel().tolist())
    for t in traces:  # to the end: every robot that reached ends on its goal
        reached = t.status == 1
        gap = np.linalg.norm(t.positions[-1] - t.goal, axis=-1)
        assert reached.all() and (gap[reached] < t.goal_tolerance).all()


@pytest.mark.parametrize('args, message', [
    (['--scenario', 'moon', '--method', 'apf'], "unknown scenario 'moon'"),
    (['--scenario', 'circle', '--method', 'teleport'], "unknown method 'teleport'"),
    (['--scenario', 'circle', '--method', 'apf', '--episodes', '-3'], 'episodes must be'),
])
def test_eval__user_mistakes_exit_2_with_one_line_and_no_traceback(args, message):
    done = run_cli(*args)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], done.stderr
    assert 'Traceback' not in done.stderr


def test_eval__too_many_robots_and_bad_policies_are_usage_errors(tmp_path, policy_file):
    with pytest.raises(ValueError, match='robots'):
        run_eval('circle', 100, 'apf', 1, 0, progress=False)
    with pytest.raises(FileNotFoundError, match='does not exist'):
        run_eval('circle', 2, 'gnn-rl', 1, 0, policy=tmp_path / 'missing.pt', progress=False)
    junk = tmp_path / 'junk.pt'
    junk.write_bytes(b'not a policy')
    with pytest.raises(UsageError, match='junk.pt'):
        run_eval('circle', 2, 'gnn-rl', 1, 0, policy=junk, progress=False)
    other = tmp_path / 'other.pt'
    GnnPolicy().save(other, meta={'method': 'gnn-rl'})
    with pytest.raises(UsageError, match="trained for method 'gnn-rl'"):
        run_eval('circle', 2, 'gnn-rl-apf', 1, 0, policy=other, progress=False)
    with pytest.raises(UsageError, match='takes no --policy'):
        run_eval('circle', 2, 'apf', 1, 0, policy=policy_file, progress=False)
