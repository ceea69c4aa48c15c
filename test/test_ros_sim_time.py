"""
``use_sim_time``: a navigator on the fake world's simulated clock, slower and faster than real.

The fake world (``publish_clock:=true``, ``time_scale`` 0.3 and 2.0) stamps its scans and
odometry with its own clock and publishes it on ``/clock``; the navigator runs with
``use_sim_time:=true``. Its control tick and its sensor timeouts must follow that clock: no
"stale" stop at 0.3x (a 5 Hz scan comes every 0.67 s of real time, longer than the 0.5 s
timeout), and no missed ticks at 2x (10 Hz of simulated time is 20 Hz of real time). Issue 15.
"""

from pathlib import Path
import sys

import pytest
from ros_helpers import ParamClient, PLUMBING_METHOD, wait_until
from std_msgs.msg import String
import yaml

from gnn_rl_nav.core.status import WorldStatus

pytestmark = pytest.mark.slow

FAKE_ROBOT = Path(sys.executable).parent / 'fake_robot'
START_TIMEOUT = 120.0  # [s]
CONTROL_RATE_HZ = 10.0  # [Hz] the navigator's default
START, GOAL = (1.0, 2.0, 0.0), (3.0, 2.0)  # [m] 2 m straight ahead in an empty room


def run_on_sim_clock(ros, tmp_path, time_scale: float, sim_seconds: float) -> tuple:
    """
    Run one robot on a ``time_scale`` world clock for ``sim_seconds`` of it (or to its goal).

    :return: (the navigator's statuses while it had the goal, the world's last status).
    """
    world = tmp_path / f'line_{time_scale:g}.yaml'
    world.write_text(yaml.safe_dump({
        'map_size': [5.0, 4.0], 'namespace': 'tb3_{i}',
        'robots': [{'start': list(START), 'goal': list(GOAL)}]}))
    world_status = ros.session.record(String, '/fake_world/status',
                                      convert=lambda m: WorldStatus.from_json(m.data).to_dict())
    sim = ros.navigator('/sim', {'mode': 'sim', 'world': str(world), 'publish_clock': True,
                                 'time_scale': time_scale}, executable=FAKE_ROBOT)
    wait_until(lambda: world_status.last() is not None or not sim.alive(), START_TIMEOUT,
               'the world')
    assert sim.alive(), sim.output()
    status = ros.session.status('/tb3_0')
    # At 2x the default 0.5 s of sensor timeout is 0.25 s of wall time, which one stall of a
    # loaded machine can pass; 1 s of simulated time still tells the two clocks apart (sim
    # time starts at 0, the wall clock at ~1.8e9 s).
    nav = ros.navigator('/tb3_0', {'method': PLUMBING_METHOD, 'use_sim_time': True,
                                   'initial_pose': list(START),
                                   'sensor_timeout_s': 1.0 if time_scale > 1.0 else 0.5})
    wait_until(lambda: (status.last() or {}).get('lifecycle') == 'active' or not nav.alive(),
               START_TIMEOUT, 'the navigator')
    assert nav.alive(), nav.output()
    t_goals = world_status.last()['t']  # [s] of the world's clock
    ParamClient(ros.session.node, '/sim/fake_robot').set(send_goals=True)
    wait_until(lambda: (world_status.last()['robots'][0]['state'] == 'reached'
                        or world_status.last()['t'] > t_goals + sim_seconds),
               sim_seconds / time_scale + 60.0, f'{sim_seconds} s of simulated time')
    driving = [m for m in status.messages() if m['goal'] is not None or m['state'] == 'reached']
    return driving, world_status.last()


def tick_rate(statuses: list) -> float:
    """
    Ticks per second of simulated time (the statuses' stamps are sim time).

    The median over consecutive statuses: a stall of a shared machine is not the timer's rate.
    """
    rates = sorted((b['ticks'] - a['ticks']) / (b['stamp'] - a['stamp'])
                   for a, b in zip(statuses[:-1], statuses[1:], strict=True)
                   if b['stamp'] > a['stamp'])
    return rates[len(rates) // 2]


@pytest.mark.parametrize('time_scale, sim_seconds', [(0.3, 6.0), (2.0, 30.0)])
def test_sim_time__ticks_and_timeouts_follow_the_simulated_clock(
        ros, tmp_path, time_scale, sim_seconds):
    statuses, world = run_on_sim_clock(ros, tmp_path, time_scale, sim_seconds)
    assert len(statuses) > 10, statuses
    # From the first odometry on: a goal can reach the node before the world's first clock and
    # odometry do (a start-up race on a loaded machine: 'odom stale', pose None), not a timeout
    # that ran on the wrong clock.
    first = next(i for i, m in enumerate(statuses) if m['pose'] is not None)
    stale = [m for m in statuses[first:] if 'stale' in m['reason'] or 'clock' in m['reason']]
    assert not stale, f'{len(stale)} stale stops, first: {stale[0]}'
    navigating = [m for m in statuses if m['state'] == 'navigating']
    rate = tick_rate(navigating)
    print(f'time_scale {time_scale}: {rate:.2f} ticks per simulated second, '
          f'{len(statuses)} statuses, robot {world["robots"][0]["state"]}')
    assert rate >= 0.9 * CONTROL_RATE_HZ, rate
    if time_scale > 1.0:  # the whole run: it arrives, on the simulated clock
        assert world['robots'][0]['state'] == 'reached', world
