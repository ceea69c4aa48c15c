"""
Bag reading and writing (``gnn_rl_nav/ros/bag.py``), without DDS.

Bags are the rosbag2 MCAP layout ``ros2 bag record -s mcap`` writes; what the project writes
must read with ``rosbags`` and with ``mcap``; a broken bag fails with an error naming the file
and the fault. The fixtures are made by ``test/fixtures/make_fixtures.py``.
"""

import json
from pathlib import Path
import shutil
import sys

from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import LaserScan
import yaml

from gnn_rl_nav.ros.bag import (
    BagError,
    BagReader,
    BagWriter,
    message_class,
    playback_qos,
    recording_qos,
)
from gnn_rl_nav.ros.replay_node import remap_topic

FIXTURES = Path(__file__).resolve().parent / 'fixtures'
sys.path.insert(0, str(FIXTURES))
from make_fixtures import qos, write_tb3_bag  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
BAGS = sorted(p for p in (REPO / 'bags').glob('*') if (p / 'metadata.yaml').is_file())
BAG_SIZE_LIMIT = 5_000_000  # [bytes] "a few MB at most"
TB3_SHORT = FIXTURES / 'tb3_short'


def read_with_rosbags(path: Path) -> list[tuple[str, object]]:
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        return [(c.topic, reader.deserialize(raw, c.msgtype))
                for c, _, raw in reader.messages()]


def read_with_mcap(path: Path) -> list[tuple[str, object]]:
    out = []
    for file in sorted(path.glob('*.mcap')) if path.is_dir() else [path]:
        with open(file, 'rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            out += [(c.topic, m) for _, c, _, m in reader.iter_decoded_messages()]
    return out


def test_bag_writer__writes_a_bag_that_rosbags_and_mcap_read_with_offered_qos(tmp_path):
    scan = LaserScan(range_min=0.12, range_max=3.5)
    scan.ranges = [0.0, 1.5, 3.0]
    goal = PoseStamped()
    goal.header.frame_id = 'map'
    goal.pose.position.x = 2.0
    best_effort = qos(QosReliability.BEST_EFFORT, QosDurability.VOLATILE, 5)
    latched = qos(QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, 1)
    with BagWriter(tmp_path / 'bag', custom_data={'k': 'v'}) as writer:
        writer.add_topic('/tb3_0/scan', 'sensor_msgs/msg/LaserScan', [best_effort])
        writer.add_topic('/tb3_0/goal_pose', 'geometry_msgs/msg/PoseStamped', [latched])
        writer.write('/tb3_0/goal_pose', 1_000, serialize_message(goal))
        for i in range(3):
            writer.write('/tb3_0/scan', 2_000 + i, serialize_message(scan))

    meta = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert info['storage_identifier'] == 'mcap' and info['version'] == 9
    assert info['custom_data'] == {'k': 'v'}
    offered = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles'][0]
               for t in info['topics_with_message_count']}
    assert offered['/tb3_0/scan']['reliability'] == 'best_effort'
    assert offered['/tb3_0/goal_pose']['durability'] == 'transient_local'
    for read in (read_with_rosbags, read_with_mcap):
        messages = read(tmp_path / 'bag')
        assert [t for t, _ in messages] == ['/tb3_0/goal_pose'] + ['/tb3_0/scan'] * 3, read
        assert list(messages[1][1].ranges) == pytest.approx([0.0, 1.5, 3.0])
        assert messages[0][1].pose.position.x == 2.0
    reader = BagReader(tmp_path / 'bag')
    assert reader.custom_data == {'k': 'v'}
    assert reader.topics['/tb3_0/goal_pose'].offered_qos[0].durability == \
        QosDurability.TRANSIENT_LOCAL


def test_bag_reader__reads_a_directory_bag_and_its_bare_mcap_in_log_time_order():
    for path in (TB3_SHORT, TB3_SHORT / 'tb3_short.mcap'):
        reader = BagReader(path)
        assert sorted(reader.topics) == ['/tb3_0/goal_pose', '/tb3_0/odom', '/tb3_0/scan']
        assert reader.topics['/tb3_0/scan'].type == 'sensor_msgs/msg/LaserScan'
        assert reader.topics['/tb3_0/scan'].message_count == 10
        scan_qos = reader.topics['/tb3_0/scan'].offered_qos[0]
        assert scan_qos.reliability == QosReliability.BEST_EFFORT
        messages = list(reader.messages())
        assert len(messages) == reader.message_count == 51
        times = [m.log_time for m in messages]
        assert times == sorted(times)
        scans = [m for m in messages if m.topic == '/tb3_0/scan']
        scan = deserialize_message(scans[0].data, LaserScan)
        assert len(scan.ranges) == 360 and scan.ranges[0] == pytest.approx(1.5, abs=0.01)
        assert reader.time_range() == (times[0], times[-1])


def test_bag_reader__reads_metadata_v8_qos_strings_as_well_as_v9_lists(tmp_path):
    bag = write_tb3_bag(tmp_path / 'v8', version=8)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert isinstance(info['topics_with_message_count'][0]['topic_metadata'][
        'offered_qos_profiles'], str)
    reader = BagReader(bag)
    assert reader.topics['/tb3_0/goal_pose'].offered_qos[0].durability == \
        QosDurability.TRANSIENT_LOCAL
    assert reader.topics['/tb3_0/scan'].offered_qos[0].reliability == QosReliability.BEST_EFFORT


def _truncated(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(TB3_SHORT, bag)
    data = (bag / 'tb3_short.mcap').read_bytes()
    (bag / 'tb3_short.mcap').write_bytes(data[: len(data) // 2])
    return bag, bag / 'tb3_short.mcap', 'truncated MCAP file'


def _missing_metadata(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(TB3_SHORT, bag)
    (bag / 'metadata.yaml').unlink()
    return bag, bag / 'metadata.yaml', 'missing: a rosbag2 bag directory needs its metadata.yaml'


def _missing_file(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(TB3_SHORT, bag)
    (bag / 'tb3_short.mcap').unlink()
    return bag, bag / 'tb3_short.mcap', 'listed in metadata.yaml but missing'


def _not_mcap(tmp_path):
    path = tmp_path / 'scan.mcap'
    path.write_bytes(b'SQLite format 3\x00' + bytes(100))
    return path, path, 'not an MCAP file'


def _sqlite_storage(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(TB3_SHORT, bag)
    meta = bag / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('storage_identifier: mcap',
                                             'storage_identifier: sqlite3'))
    return bag, meta, "storage_identifier is 'sqlite3'"


def _bad_yaml(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(TB3_SHORT, bag)
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [unclosed\n')
    return bag, bag / 'metadata.yaml', 'unreadable metadata'


@pytest.mark.parametrize('make', [_truncated, _missing_metadata, _missing_file, _not_mcap,
                                  _sqlite_storage, _bad_yaml],
                         ids=lambda f: f.__name__.strip('_'))
def test_bag_reader__broken_bag_names_the_file_and_the_fault(tmp_path, make):
    bag, culprit, fault = make(tmp_path)
    with pytest.raises(BagError) as info:
        BagReader(bag)
    assert str(info.value).startswith(f'{culprit}: '), str(info.value)
    assert fault in str(info.value)
    assert info.value.path == culprit


def test_bag_reader__unknown_message_type_names_the_bag_the_topic_and_the_type():
    reader = BagReader(FIXTURES / 'unknown_type.mcap')
    with pytest.raises(BagError, match=r"unknown_type\.mcap: topic '/widget' has unknown "
                                       r"message type 'acme_msgs/msg/Widget'"):
        reader.message_classes(['/widget'])
    with pytest.raises(LookupError, match='not a message type name'):
        message_class('LaserScan')
    assert message_class('sensor_msgs/LaserScan') is LaserScan


def test_playback_qos__republishes_as_offered_and_recording_qos_matches_every_writer():
    best_effort = qos(QosReliability.BEST_EFFORT, QosDurability.VOLATILE, 5)
    latched = qos(QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, 1)
    reliable = qos(QosReliability.RELIABLE, QosDurability.VOLATILE, 10)
    p = playback_qos([best_effort])
    assert (p.reliability, p.durability, p.depth) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, 5)
    p = playback_qos([latched])
    assert (p.reliability, p.durability, p.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 1)
    p = playback_qos([best_effort, latched])  # mixed: the writer that matches every reader
    assert (p.reliability, p.durability) == (ReliabilityPolicy.RELIABLE,
                                             DurabilityPolicy.TRANSIENT_LOCAL)
    p = playback_qos([])  # the bag names none
    assert (p.reliability, p.durability, p.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, 10)
    r = recording_qos([reliable, best_effort])
    assert r.reliability == ReliabilityPolicy.BEST_EFFORT
    r = recording_qos([latched])
    assert (r.reliability, r.durability) == (ReliabilityPolicy.RELIABLE,
                                             DurabilityPolicy.TRANSIENT_LOCAL)


def test_remap_topic__moves_whole_namespaces_only():
    rules = (('/tb3_0', '/robot_a'), ('/', '/ns'))
    assert remap_topic('/tb3_0/scan', rules) == '/robot_a/scan'
    assert remap_topic('/tb3_0', rules) == '/robot_a'
    assert remap_topic('/tb3_01/scan', rules) == '/ns/tb3_01/scan'
    assert remap_topic('/scan', (('/', '/tb3_0'),)) == '/tb3_0/scan'
    assert remap_topic('/tb3_0/scan', (('/tb3_0', '/'),)) == '/scan'
    assert remap_topic('/fleet/states', (('/tb3_0', '/x'),)) == '/fleet/states'


@pytest.mark.skipif(not BAGS, reason='no bags recorded in bags/ yet (no shipped policy yet)')
@pytest.mark.parametrize('bag', BAGS, ids=lambda p: p.name)
def test_shipped_bags__are_small_and_read_with_rosbags_and_mcap(bag):
    size = sum(p.stat().st_size for p in bag.rglob('*') if p.is_file())
    assert size < BAG_SIZE_LIMIT, f'{bag}: {size / 1e6:.1f} MB'
    reader = BagReader(bag)
    run = json.loads(reader.custom_data['gnn_rl_nav'])
    for robot in run['robots']:
        for topic in ('scan', 'odom', 'cmd_vel', 'goal_pose', 'plan', 'navigator/status'):
            assert f"/{robot['name']}/{topic}" in reader.topics, topic
            assert reader.topics[f"/{robot['name']}/{topic}"].offered_qos, topic
    assert '/fleet/states' in reader.topics
    n = reader.message_count
    assert len(read_with_rosbags(bag)) == n
    assert len(read_with_mcap(bag)) == n


def test_bag_reader__merges_the_files_of_a_split_bag_in_log_time_order(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(TB3_SHORT, bag)
    shutil.copy(bag / 'tb3_short.mcap', bag / 'tb3_short_1.mcap')
    meta = bag / 'metadata.yaml'
    data = yaml.safe_load(meta.read_text())
    data['rosbag2_bagfile_information']['relative_file_paths'].append('tb3_short_1.mcap')
    meta.write_text(yaml.safe_dump(data))
    reader = BagReader(bag)
    assert reader.topics['/tb3_0/scan'].message_count == 20
    times = [m.log_time for m in reader.messages()]
    assert len(times) == 102 and times == sorted(times)
