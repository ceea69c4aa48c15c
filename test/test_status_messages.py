"""The JSON status messages between processes: round trips, checks, and unknown fields kept."""

import json

import pytest

from gnn_rl_nav.core.status import NavigatorStatus, WorldRobot, WorldStatus


def navigator_status(**changes) -> NavigatorStatus:
    values = {
        'robot': 'tb3_0', 'state': 'navigating', 'reason': 'following the refined path',
        'policy': 'gnn-rl-apf.pt', 'goal': [4.0, 1.0], 'pose': [1.0, 1.0, 0.5],
        'fleet': ['tb3_1'], 'stamp': 12.5, 'scan_stamp': 12.4, 'tick_ms': 8.25,
        'tick_ms_max': 19.0, 'ticks': 42, 'overruns': 0, 'bad_messages': {'scan': 1},
        'cmd': [0.22, -0.1], 'k_rep': 0.002, 'core_ms': 7.5, 'neighbours_used': 1,
        'goal_distance': 3.0, 'extra': {'holds': [], 'watchdog_stops': 0}}
    values.update(changes)
    return NavigatorStatus(**values)


def world_status() -> WorldStatus:
    robot = WorldRobot(name='tb3_0', pose=[1.0, 1.0, 0.0], goal=[4.0, 1.0], goal_distance=3.0,
                       state='active', path_length=0.0, reached_t=None, collided_t=None,
                       collision=None, min_clearance=0.9, cmd=[0.0, 0.0])
    hit = WorldRobot(name='tb3_1', pose=[2.0, 1.0, 3.1], goal=None, goal_distance=None,
                     state='collided', path_length=1.5, reached_t=None, collided_t=3.25,
                     collision='wall', min_clearance=0.1, cmd=[0.1, 0.0])
    return WorldStatus(world='duel', t=4.0, goals_sent_t=0.5, robots=[robot, hit], reached=0,
                       collided=1, min_separation=0.8, done=False, events=['tb3_1 collided'])


def test_navigator_status__round_trips_through_json_with_unknown_fields_kept():
    status = navigator_status()
    text = status.to_json()
    assert NavigatorStatus.from_json(text) == status
    data = json.loads(text)
    assert data['holds'] == [] and data['cmd'] == [0.22, -0.1]  # extra fields on the wire


def test_navigator_status__tick_without_a_decision_has_no_decision_fields():
    idle = navigator_status(state='idle', reason='no goal', cmd=None, k_rep=None, core_ms=None,
                            neighbours_used=None, goal_distance=None, goal=None)
    data = json.loads(idle.to_json())
    assert 'cmd' not in data and 'core_ms' not in data and data['goal'] is None
    assert NavigatorStatus.from_json(idle.to_json()) == idle


def test_world_status__round_trips_through_json_with_its_robots():
    status = world_status()
    again = WorldStatus.from_json(status.to_json())
    assert again == status
    assert again.robot('tb3_1').collision == 'wall' and again.robots[0].goal == [4.0, 1.0]
    with pytest.raises(KeyError):
        again.robot('tb3_9')


@pytest.mark.parametrize('change, field', [
    (lambda d: d.pop('ticks'), "missing field 'ticks'"),
    (lambda d: d.update(ticks='many'), 'NavigatorStatus.ticks'),
    (lambda d: d.update(ticks=True), 'NavigatorStatus.ticks'),
    (lambda d: d.update(state=None), 'NavigatorStatus.state'),
])
def test_navigator_status__a_missing_or_mistyped_field_is_named(change, field):
    data = navigator_status().to_dict()
    change(data)
    with pytest.raises(ValueError, match=field):
        NavigatorStatus.from_dict(data)


def test_status__bad_json_nan_and_unknown_robot_state_are_refused():
    with pytest.raises(ValueError, match='not JSON'):
        WorldStatus.from_json('{"world": ')
    with pytest.raises(ValueError, match='non-finite'):
        navigator_status(tick_ms=float('nan')).to_json()
    data = world_status().to_dict()
    data['robots'][0]['state'] = 'flying'
    with pytest.raises(ValueError, match='WorldRobot.state'):
        WorldStatus.from_dict(data)
