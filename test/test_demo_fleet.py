"""
``gnn-rl-nav demo`` and ``gnn-rl-nav record``: headless fleets of real processes over DDS.

The demo runs in the test process (``demo.main``) on a domain held for the test; it starts the
installed ``fake_robot`` and ``navigator`` scripts, one navigator process per robot. The fleet
test that drives needs the shipped policy and skips until it exists; the plumbing test runs an
untrained policy, which does not reach its goals: the demo must say so and exit 1.
"""

import json

import pytest
from ros_helpers import isolated_domain

from gnn_rl_nav import cli
from gnn_rl_nav.apps import demo
from gnn_rl_nav.apps.fleet import file_sha256, FleetConfig, run_fleet, RUN_KEY
from gnn_rl_nav.ros.bag import BagReader

ROBOT_TOPICS = ('scan', 'odom', 'cmd_vel', 'goal_pose', 'plan', 'navigator/status')


@pytest.fixture
def domain(monkeypatch, tmp_path):
    """Hold an isolated domain for the demo run in this process."""
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path / 'ros_log'))
    with isolated_domain() as domain_id:
        monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
        yield domain_id


def read_outputs(out):
    metrics = json.loads((out / 'metrics.json').read_text())
    assert (out / 'trajectories.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    return metrics


@pytest.mark.slow
def test_demo__an_untrained_fleet_does_not_complete_exits_1_and_leaves_its_outputs(
        domain, tmp_path, untrained_policy, capsys):
    out = tmp_path / 'demo'
    code = demo.main(['--world', 'room2', '--policy', str(untrained_policy),
                      '--timeout', '30', '--out', str(out)])
    printed = capsys.readouterr().out
    assert code == 1, printed
    m = read_outputs(out)
    assert not m['completed'] and m['outcome'] in ('timeout', 'collision'), m['reason']
    assert m['outcome'].upper() in printed and 'reached' in printed
    assert m['domain_id'] == domain and m['robots'] == 2 and m['wall_s'] < 30.0
    assert [r['name'] for r in m['per_robot']] == ['tb3_0', 'tb3_1']
    assert all(r['path_length_m'] > 0 for r in m['per_robot']), 'the robots drove'
    assert all(n['ticks'] > 20 for n in m['navigators'].values())

    reader = BagReader(out / 'bag')
    for name in ('tb3_0', 'tb3_1'):
        for topic in ROBOT_TOPICS:
            info = reader.topics[f'/{name}/{topic}']
            assert info.message_count > 0 and info.offered_qos, info
    assert reader.topics['/tb3_0/scan'].offered_qos[0].reliability.name == 'BEST_EFFORT'
    assert reader.topics['/tb3_0/goal_pose'].offered_qos[0].durability.name == 'TRANSIENT_LOCAL'
    assert reader.topics['/fleet/states'].message_count > 0
    run = json.loads(reader.custom_data[RUN_KEY])
    assert run['policy_sha256'] == file_sha256(untrained_policy)
    assert [r['initial_pose'] for r in run['robots']] == [[1.0, 2.0, 0.0], [5.0, 2.0, 3.14159]]
    assert m['bag']['messages'] == reader.message_count


def _completed_circle4(out, capsys, *extra: str) -> dict:
    """Run the demo on circle4_small; assert all 4 reached without collision; its metrics."""
    code = demo.main(['--world', 'circle4_small', *extra, '--timeout', '150', '--out', str(out)])
    printed = capsys.readouterr().out
    print(printed)
    m = read_outputs(out)
    assert code == 0, printed
    assert (m['outcome'], m['reached'], m['collisions']) == ('completed', 4, 0)
    return m


@pytest.mark.slow
def test_demo__four_navigator_processes_cross_the_circle_all_reaching_without_collision(
        domain, tmp_path, shipped_policy, capsys):
    m = _completed_circle4(tmp_path / 'demo', capsys)
    # (a touch is a centre distance under 0.21 m, counted exactly above; rounded to 0.1 mm a
    # near touch can read 0.21)
    assert m['min_separation_m'] >= 0.21
    for r in m['per_robot']:
        assert r['goal_distance_m'] < 0.25 and r['path_length_m'] >= r['straight_line_m'] - 0.3
    assert all(n['overruns'] is not None for n in m['navigators'].values())


@pytest.mark.slow
def test_demo__a_waffle_pi_fleet_keeps_its_larger_body_clear(domain, tmp_path, shipped_policy,
                                                               capsys):
    # The world simulates waffle pis (R 0.22 m: two touch at 0.44 m) and every navigator is
    # told the model, so d_safe is 0.315 m from the centre (the burger's 0.2 m would let the
    # body reach past the clearance the refinement keeps). Their LiDARs sit where a waffle
    # pi's does, 6.4 cm behind the centre: the world casts from there, the navigators know it.
    m = _completed_circle4(tmp_path / 'demo', capsys, '--robot-model', 'waffle_pi',
                           '--scan-mount=-0.064,0,0')
    assert m['min_separation_m'] >= 0.44  # (as above: a touch is under 0.44 m, rounded)


def test_fleet__a_start_that_times_out_says_what_the_dds_graph_holds(domain, tmp_path,
                                                                      untrained_policy):
    # 0.3 s is too short for any process to import rclpy and torch: the start times out, and
    # the reason says which status topics have a publisher (none yet) and what did not parse,
    # so that a start-up fault in CI (a process up but not discovered) can be told apart.
    result = run_fleet(FleetConfig(world='room2', policy=untrained_policy, start_timeout_s=0.3,
                                   log_dir=tmp_path / 'logs', quiet=True))
    assert result.outcome == 'start failed', result.reason
    assert 'no status after' in result.reason
    assert 'of 3 status topics have a publisher in the DDS graph' in result.reason
    assert 'statuses did not parse' in result.reason


def test_demo_and_record__user_mistakes_are_one_line_and_exit_2(tmp_path, capsys):
    assert cli.main(['demo', '--scenario', 'nowhere', '--out', str(tmp_path / 'd')]) == 2
    assert "unknown scenario 'nowhere'" in capsys.readouterr().err
    (tmp_path / 'bag').mkdir()
    assert cli.main(['record', '--out', str(tmp_path / 'bag')]) == 2
    assert 'exists already' in capsys.readouterr().err
    assert cli.main(['demo', '--world', 'atlantis', '--out', str(tmp_path / 'd')]) == 2
    assert "world 'atlantis'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:  # (argparse's own exit)
        cli.main(['demo', '--scan-mount', '1,2', '--out', str(tmp_path / 'd')])
    assert stop.value.code == 2
    assert 'scan_mount must be [x, y, yaw]' in capsys.readouterr().err
