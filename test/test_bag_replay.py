"""
The ``fake_robot`` node in ``replay`` mode over real DDS, and the replay regression of bags/.

* the fixture bag (``test/fixtures/tb3_short``) plays byte for byte with its recorded timing
  (scaled), its offered QoS, remapped namespaces and ``/clock``; a broken bag ends the node
  with an error naming the file and the fault;
* a bag written by ``rosbags`` from outside the project (sqlite3, converted to MCAP with
  ``rosbags-convert``, the root topics of a single Gazebo Turtlebot3) drives a navigator;
* replay regression: each bag in ``bags/`` replayed into a navigator with the policy and
  parameters it was recorded with reproduces the recorded commands (tolerance below).
"""

import contextlib
import json
import math
from pathlib import Path
import shutil
import signal
import statistics
import subprocess
import sys
import time

from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.qos import (
    DurabilityPolicy,
    qos_profile_sensor_data,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.serialization import deserialize_message
from ros_helpers import PLUMBING_METHOD, wait_until
from rosbags.rosbag2 import StoragePlugin
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from gnn_rl_nav.apps.fleet import file_sha256, RUN_KEY, shipped_policy
from gnn_rl_nav.core.status import NavigatorStatus
from gnn_rl_nav.ros import conversions as conv
from gnn_rl_nav.ros.bag import BagReader

FIXTURES = Path(__file__).resolve().parent / 'fixtures'
sys.path.insert(0, str(FIXTURES))
from make_fixtures import write_tb3_bag  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
FAKE_ROBOT = BIN / 'fake_robot'
TB3_SHORT = FIXTURES / 'tb3_short'
BAGS = sorted(p for p in (REPO / 'bags').glob('*') if (p / 'metadata.yaml').is_file())
START_TIMEOUT = 90.0  # [s] a navigator's start (torch) on a busy 2-core machine
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Replay regression tolerance: over the scan ticks whose inputs were the same in the recording
# and in the replay (same scan, same pose to the status's 1 mm, the same neighbour states), the
# replayed command equals the recorded one within TOL_V [m/s] and TOL_W [rad/s] on at least
# MATCH_FRACTION of them.
TOL_V, TOL_W = 0.005, 0.02
MATCH_FRACTION = 0.95
SAME_INPUT_FRACTION = 0.8  # of the recorded navigating scan ticks found with the same inputs


def replay(ros, ns: str, **params):
    """Start ``fake_robot`` in replay mode (lists are string arrays)."""
    params = {k: '[' + ','.join(f"'{v}'" for v in value) + ']' if isinstance(value, list)
              else value for k, value in params.items()}
    return ros.navigator(ns, {'mode': 'replay', **params}, executable=FAKE_ROBOT)


def interrupt(proc, timeout: float = 10.0) -> None:
    """Ctrl-C a navigator, again after a while: an interrupt inside Ipopt may be swallowed."""
    for _ in range(2):
        if proc.alive():
            proc.proc.send_signal(signal.SIGINT)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=timeout / 2)


def raw_recorder(ros, msg_type, topic, qos):
    """Record the serialized bytes of a topic with their arrival time."""
    items = []
    ros.session.node.create_subscription(msg_type, topic,
                                         lambda b: items.append((time.monotonic(), b)), qos,
                                         raw=True)
    return items


def test_replay__plays_the_bytes_with_recorded_timing_offered_qos_remap_and_clock(ros):
    reader = BagReader(TB3_SHORT)
    recorded = {t: [m.data for m in reader.messages([t])] for t in reader.topics}
    scans = raw_recorder(ros, LaserScan, '/robot_a/scan', qos_profile_sensor_data)
    odoms = raw_recorder(ros, Odometry, '/robot_a/odom', RELIABLE)
    clock = ros.session.record(Clock, '/clock', QoSProfile(
        depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    proc = replay(ros, '/replay', bag=str(TB3_SHORT), rate=2.0, publish_clock=True,
                  remap_namespaces=['/tb3_0=/robot_a'],
                  wait_for_subscribers=['/robot_a/scan', '/robot_a/odom'])
    wait_until(lambda: len(scans) >= 2 or not proc.alive(), 30.0, 'replayed scans')
    # A late transient-local reader still gets the latched goal: the bag's QoS is kept.
    goals = ros.session.record(PoseStamped, '/robot_a/goal_pose', LATCHED)
    assert proc.wait(timeout=30.0) == 0, proc.output()
    _, goal = goals.wait_for(timeout=5.0)
    assert goal.pose.position.x == 1.0
    try:
        wait_until(lambda: len(scans) == 10 and len(odoms) == 40, 5.0, 'every message')
    except AssertionError as exc:
        raise AssertionError(f'{exc}: {len(scans)} of 10 scans, {len(odoms)} of 40 odometry '
                             'messages') from None
    assert [b for _, b in scans] == recorded['/tb3_0/scan']
    assert [b for _, b in odoms] == recorded['/tb3_0/odom']
    # Median arrival gaps: one late wake of this busy process moves a mean or a span, not them.
    gaps = [b[0] - a[0] for a, b in zip(scans[:-1], scans[1:], strict=True)]
    assert statistics.median(gaps) == pytest.approx(0.1, abs=0.01), 'recorded 0.2 s at rate 2'
    gaps = [b[0] - a[0] for a, b in zip(odoms[:-1], odoms[1:], strict=True)]
    assert statistics.median(gaps) == pytest.approx(0.025, abs=0.005), 'recorded 50 ms, rate 2'
    assert scans[-1][0] - scans[0][0] < 1.5  # (0.9 s at rate 2; rate 1 would take 1.8 s)
    out = proc.output()
    assert '/tb3_0/scan -> /robot_a/scan' in out and 'best_effort/volatile/depth 5' in out
    assert 'reliable/transient_local/depth 1' in out
    stamps = [conv.stamp_to_sec(m.clock) for m in clock.messages()]
    start, end = (t * 1e-9 for t in reader.time_range())
    assert len(stamps) > 10 and stamps == sorted(stamps)
    assert start - 0.01 <= stamps[0] and stamps[-1] <= end + 0.2


def test_replay__loops_when_asked_and_plays_only_the_chosen_topics(ros):
    scans = raw_recorder(ros, LaserScan, '/tb3_0/scan', qos_profile_sensor_data)
    odoms = raw_recorder(ros, Odometry, '/tb3_0/odom', RELIABLE)
    proc = replay(ros, '/replay', bag=str(TB3_SHORT / 'tb3_short.mcap'), rate=4.0, loop=True,
                  topics=['/tb3_0/scan'], wait_for_subscribers=['/tb3_0/scan'])
    wait_until(lambda: len(scans) > 12 or not proc.alive(), 30.0, 'a second pass')
    assert proc.alive(), proc.output()
    assert 'end of the bag: looping' in proc.output()
    assert not odoms


def _truncated(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(TB3_SHORT, bag)
    data = (bag / 'tb3_short.mcap').read_bytes()
    (bag / 'tb3_short.mcap').write_bytes(data[:-100])
    return bag, f'{bag / "tb3_short.mcap"}: truncated MCAP file'


def _missing_metadata(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(TB3_SHORT, bag)
    (bag / 'metadata.yaml').unlink()
    return bag, f'{bag / "metadata.yaml"}: missing'


def _unknown_type(tmp_path):
    return (FIXTURES / 'unknown_type.mcap',
            f"{FIXTURES / 'unknown_type.mcap'}: topic '/widget' has unknown message type "
            "'acme_msgs/msg/Widget'")


@pytest.mark.parametrize('make', [_truncated, _missing_metadata, _unknown_type],
                         ids=lambda f: f.__name__.strip('_'))
def test_replay__broken_bag_ends_the_node_with_an_error_naming_the_file(ros, tmp_path, make):
    bag, message = make(tmp_path)
    proc = replay(ros, '/replay', bag=str(bag))
    assert proc.wait(timeout=30.0) == 1
    assert message in proc.output(), proc.output()


@pytest.mark.slow
def test_replay__a_rosbags_sqlite3_bag_converted_to_mcap_drives_a_navigator(
        ros, tmp_path, untrained_policy):
    # A single Gazebo-style Turtlebot3 (root topics /scan and /odom), written by rosbags in
    # sqlite3 storage, converted with rosbags-convert, replayed into the /tb3_0 namespace.
    sqlite = write_tb3_bag(tmp_path / 'sqlite3', StoragePlugin.SQLITE3, version=8, ns='',
                           seconds=6.0, goal=False)
    converted = tmp_path / 'mcap'
    subprocess.run([str(BIN / 'rosbags-convert'), '--src', str(sqlite), '--dst',
                    str(converted), '--dst-storage', 'mcap'], check=True, timeout=60)
    assert sorted(BagReader(converted).topics) == ['/odom', '/scan']
    status = ros.session.status('/tb3_0')
    cmds = ros.session.record(TwistStamped, '/tb3_0/cmd_vel', RELIABLE)
    nav = ros.navigator('/tb3_0', {'policy': str(untrained_policy), 'method': PLUMBING_METHOD})
    wait_until(lambda: status.last() is not None or not nav.alive(), START_TIMEOUT,
               'the navigator')
    assert nav.alive(), nav.output()
    goal = ros.session.node.create_publisher(PoseStamped, '/tb3_0/goal_pose', LATCHED)
    msg = PoseStamped()
    msg.header.frame_id = 'map'
    msg.pose.position.x, msg.pose.position.y = 1.0, 0.5
    goal.publish(msg)
    proc = replay(ros, '/replay', bag=str(converted), remap_namespaces=['/=/tb3_0'],
                  wait_for_subscribers=['/tb3_0/scan', '/tb3_0/odom'])
    t, first = status.wait_for(lambda s: s['state'] == 'navigating', timeout=20.0,
                               what='the navigator navigating on the replayed scans')
    wait_until(lambda: len([m for m in cmds.messages() if m.twist.linear.x > 0
                            or m.twist.angular.z != 0]) >= 5, 10.0, 'its commands')
    assert first['pose'][0] == pytest.approx(0.0, abs=0.2), 'odometry from the bag'
    assert proc.wait(timeout=30.0) == 0, proc.output()
    assert nav.alive()
    interrupt(nav)


# -- replay regression -----------------------------------------------------------------------
def _ticks(statuses: list, cmds: list) -> dict:
    """
    First status per scan (its scan-triggered tick) with the cmd_vel sent in that tick.

    :param statuses: (time [s], status dict) in arrival order.
    :param cmds: (header stamp [s], (v, w)): a tick's cmd_vel carries the tick's stamp, the
        status's ``stamp`` (pairing by arrival time picked a neighbouring tick's command on a
        loaded machine).
    :return: scan stamp -> (status, (v, w)).
    """
    by_stamp = {round(stamp, 6): cmd for stamp, cmd in cmds}
    out = {}
    for _, s in statuses:
        stamp = s.get('scan_stamp')
        if s.get('cmd') is None or stamp is None or stamp in out or s.get('stamp') is None:
            continue
        cmd = by_stamp.get(round(s['stamp'], 6))
        if cmd is not None:
            out[stamp] = (s, cmd)
    return out


def _stamped_cmd(msg: TwistStamped) -> tuple:
    return conv.stamp_to_sec(msg.header.stamp), conv.twist_from_msg(msg)


def _bag_topic(reader, topic: str, msg_type):
    return [(m.log_time * 1e-9, deserialize_message(m.data, msg_type))
            for m in reader.messages([topic])]


@pytest.mark.slow
@pytest.mark.skipif(not BAGS, reason='no bags recorded in bags/ yet (no shipped policy yet)')
@pytest.mark.parametrize('bag', BAGS, ids=lambda p: p.name)
def test_replay_regression__bag_replayed_into_a_navigator_reproduces_its_cmd_vel(ros, bag):
    policy = shipped_policy()
    if policy is None:
        pytest.skip('no shipped policy yet')
    replay_regression(ros, bag, policy)


def replay_regression(ros, bag: Path, policy: Path, robot_index: int = 0) -> dict:
    """
    Replay a recorded robot's inputs into a new navigator and compare its commands.

    The inputs are the robot's scan, odom and goal_pose and ``/fleet/states`` (the other robots'
    states; its own recorded echo is ignored by name); the navigator gets the recorded
    parameters, ``initial_pose`` and ``policy``, which must be the recorded one.
    """
    reader = BagReader(bag)
    run = json.loads(reader.custom_data[RUN_KEY])
    assert file_sha256(policy) == run['policy_sha256'], (
        f'{bag} was recorded with another policy than {policy}: re-record it with the command '
        'in bags/README.md')
    robot = run['robots'][robot_index]
    ns = f"/{robot['name']}"
    rec_status = [(t, NavigatorStatus.from_json(m.data).to_dict()) for t, m in
                  _bag_topic(reader, f'{ns}/navigator/status', String)]
    rec_cmds = [_stamped_cmd(m) for _, m in
                _bag_topic(reader, f'{ns}/cmd_vel', TwistStamped)]
    recorded = _ticks(rec_status, rec_cmds)
    assert len(recorded) > 20, 'the bag has navigating ticks'

    status = ros.session.status(ns)
    cmds = ros.session.record(TwistStamped, f'{ns}/cmd_vel', RELIABLE, convert=_stamped_cmd)
    # On the bag's clock: the recorded fleet states carry the recording's stamps, which the
    # navigator's fleet filter refuses as stale on the wall clock.
    nav = ros.navigator(ns, {**run['navigator_params'], 'policy': str(policy),
                             'initial_pose': robot['initial_pose'], 'use_sim_time': True})
    wait_until(lambda: status.last() is not None or not nav.alive(), START_TIMEOUT,
               'the navigator')
    assert nav.alive(), nav.output()
    inputs = [f'{ns}/scan', f'{ns}/odom', f'{ns}/goal_pose', '/fleet/states']
    proc = replay(ros, '/replay', bag=str(bag), topics=inputs, publish_clock=True,
                  wait_for_subscribers=[f'{ns}/scan', f'{ns}/odom', f'{ns}/goal_pose'])
    assert proc.wait(timeout=180.0) == 0, proc.output()
    wait_until(lambda: status.last()['state'] in ('reached', 'stopped'), 5.0, 'the end')
    replayed = _ticks(status.items(), cmds.messages())
    interrupt(nav)

    same, diffs = [], []
    for stamp, (s, (v, w)) in recorded.items():
        if stamp not in replayed:
            continue
        r, (rv, rw) = replayed[stamp]
        # The same neighbour states (their stamps): which one had arrived before a scan is up
        # to the DDS timing of the run, and the commands near a neighbour follow it.
        if all(abs(a - b) <= 0.0015 for a, b in zip(s['pose'], r['pose'], strict=True)) \
                and s['fleet'] == r['fleet'] and s['fleet_stamps'] == r['fleet_stamps']:
            same.append(stamp)
            diffs.append((abs(rv - v), abs(math.remainder(rw - w, 2 * math.pi))))
    within = [d for d in diffs if d[0] <= TOL_V and d[1] <= TOL_W]
    for stamp, d in zip(same, diffs, strict=True):
        if d[0] > TOL_V or d[1] > TOL_W:
            print(f'  off at scan {stamp:.3f}: recorded {recorded[stamp][1]}, '
                  f'replayed {replayed[stamp][1]}')
    print(f'{bag.name} {ns}: {len(recorded)} recorded scan ticks, {len(replayed)} replayed, '
          f'{len(same)} with the same inputs, {len(within)} within tolerance; worst '
          f'dv {max((d[0] for d in diffs), default=0):.4f} m/s, '
          f'dw {max((d[1] for d in diffs), default=0):.4f} rad/s')
    assert len(same) >= SAME_INPUT_FRACTION * len(recorded)
    assert len(within) >= MATCH_FRACTION * len(same)
    return {'recorded': len(recorded), 'replayed': len(replayed), 'same_inputs': len(same),
            'within': len(within), 'diffs': diffs}
