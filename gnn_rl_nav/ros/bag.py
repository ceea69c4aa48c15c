"""
rosbag2 bags in MCAP storage: reading, writing, the QoS they record, and their errors.

A bag is what ``ros2 bag record -s mcap`` writes: a directory with ``metadata.yaml`` (rosbag2
metadata, version 8 with the offered QoS profiles as a YAML string or version 9 with a list)
and the ``.mcap`` files it lists; or a bare ``.mcap`` file, whose channels carry the topic names,
types and offered QoS profiles themselves. Messages stay serialized (CDR bytes) throughout, so
any message type is read, recorded and replayed without being decoded.

* :class:`BagReader` checks a bag when it opens it and yields its messages in log-time order;
  every problem raises :class:`BagError`, whose message names the file and what is wrong.
* :class:`BagWriter` writes a rosbag2 (version 9) MCAP bag with ``rosbags``' writer: the result
  reads with ``rosbags``, with ``mcap`` and with ``ros2 bag`` (Jazzy).
* :func:`playback_qos` turns the profiles a bag offers into the QoS to republish a topic with;
  :func:`offered_qos` and :func:`recording_qos` are the recorder's side (what the publishers
  offer, and a subscription that matches them all).
"""

from __future__ import annotations

from dataclasses import dataclass
import heapq
import importlib
from pathlib import Path
from typing import Iterable, Iterator

from mcap.exceptions import McapError
from mcap.reader import make_reader
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.metadata import parse_qos
import yaml

MCAP_MAGIC = b'\x89MCAP0\r\n'
METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9  # what rosbag2 on Jazzy writes (offered QoS profiles as a list)
DEFAULT_DEPTH = 10  # history depth of a republished topic when the bag names none


class BagError(ValueError):
    """A bag that cannot be read: the message names the file and says what is wrong."""

    def __init__(self, path: Path | str, what: str):
        super().__init__(f'{path}: {what}')
        self.path = Path(path)
        self.what = what


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: name, type (``pkg/msg/Name``), encoding and offered QoS profiles."""

    name: str
    type: str
    serialization_format: str
    offered_qos: tuple[Qos, ...]
    message_count: int


@dataclass(frozen=True)
class BagMessage:
    """One serialized message: topic, log time [ns since the epoch], CDR bytes."""

    topic: str
    log_time: int
    data: bytes


# -- message types ---------------------------------------------------------------------------
def message_class(type_name: str):
    """
    Return the Python class of a message type ``pkg/msg/Name`` (or ``pkg/Name``).

    :raises LookupError: when the type is malformed or its package is not installed here.
    """
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or parts[1] != 'msg' or not all(parts):
        raise LookupError(f'{type_name!r} is not a message type name (pkg/msg/Name)')
    package, _, name = parts
    try:
        module = importlib.import_module(f'{package}.msg')
    except ImportError as exc:
        raise LookupError(f'message package {package!r} is not installed ({exc})') from None
    cls = getattr(module, name, None)
    if cls is None:
        raise LookupError(f'package {package!r} has no message {name!r}')
    return cls


# -- QoS -------------------------------------------------------------------------------------
def _time(duration: Duration) -> QosTime:
    ns = duration.nanoseconds
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def offered_qos(profile: QoSProfile) -> Qos:
    """Convert a discovered publisher QoS (``get_publishers_info_by_topic``) to a bag ``Qos``."""
    return Qos(
        history=QosHistory(int(profile.history)), depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=_time(profile.deadline), lifespan=_time(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def recording_qos(offered: Iterable[Qos], depth: int = 100) -> QoSProfile:
    """
    Return a subscription QoS that matches every offered profile (as ``ros2 bag record`` does).

    Reliable only when every publisher is reliable, transient-local only when every publisher
    is (so latched messages are recorded), else best effort / volatile.
    """
    offered = list(offered)
    reliable = bool(offered) and all(q.reliability == QosReliability.RELIABLE for q in offered)
    latched = bool(offered) and all(
        q.durability == QosDurability.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def playback_qos(offered: Iterable[Qos]) -> QoSProfile:
    """
    Return the QoS to republish a topic with, from the profiles its publishers offered.

    One profile (or several that agree): its reliability, durability and depth. Profiles that
    disagree: the most compatible writer, reliable if any was and transient-local if any was
    (such a writer matches every reader). Unknown or system-default values, and a bag that names
    no profile: reliable, volatile, keep last ``DEFAULT_DEPTH``.
    """
    offered = list(offered)
    reliabilities = {q.reliability for q in offered}
    durabilities = {q.durability for q in offered}
    best_effort = reliabilities == {QosReliability.BEST_EFFORT}
    latched = QosDurability.TRANSIENT_LOCAL in durabilities
    depths = [q.depth for q in offered if q.history == QosHistory.KEEP_LAST and q.depth > 0]
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(depths, default=DEFAULT_DEPTH),
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        liveliness=LivelinessPolicy.AUTOMATIC)


def qos_name(profile: QoSProfile) -> str:
    """Short text of a QoS profile, for logs: ``reliable/transient_local/depth 1``."""
    return (f'{profile.reliability.name.lower()}/{profile.durability.name.lower()}/'
            f'depth {profile.depth}')


# -- reading ---------------------------------------------------------------------------------
def _check_mcap_file(path: Path) -> None:
    """Check the magic at both ends of an MCAP file (a truncated file has no closing magic)."""
    try:
        size = path.stat().st_size
        with open(path, 'rb') as f:
            head = f.read(len(MCAP_MAGIC))
            if size >= 2 * len(MCAP_MAGIC):
                f.seek(size - len(MCAP_MAGIC))
            tail = f.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise BagError(path, f'cannot read the file ({exc.strerror})') from None
    if head != MCAP_MAGIC:
        raise BagError(path, f'not an MCAP file (starts with {head!r}, expected {MCAP_MAGIC!r})')
    if tail != MCAP_MAGIC or size < 2 * len(MCAP_MAGIC):
        raise BagError(path, f'truncated MCAP file ({size} bytes, no closing magic: the '
                             'recording did not end cleanly; `mcap recover` can salvage it)')


def _parse_qos(where: Path, topic: str, raw) -> tuple[Qos, ...]:
    try:
        return tuple(parse_qos(raw))
    except (ReaderError, KeyError, TypeError, AttributeError, ValueError) as exc:
        raise BagError(where, f'bad offered_qos_profiles of topic {topic!r}: {exc}') from None


class BagReader:
    """
    An MCAP rosbag2 bag, checked when opened (see the module docstring).

    :param path: the bag directory (with ``metadata.yaml``) or a bare ``.mcap`` file.
    :raises BagError: naming the file and the problem: missing file or metadata, bad metadata,
        a listed file that is missing, another storage or compression, a file that is not MCAP
        or is truncated, a topic not in CDR, a type that differs between metadata and file.
    """

    def __init__(self, path: Path | str):
        self.path = Path(path).expanduser()
        if not self.path.exists():
            raise BagError(self.path, 'no such bag (neither a bag directory nor an .mcap file)')
        self.custom_data: dict[str, str] = {}
        if self.path.is_dir():
            self.files, topics = self._read_metadata(self.path / METADATA_FILE)
        else:
            self.files, topics = [self.path], {}
        for file in self.files:
            _check_mcap_file(file)
        self.topics = self._read_channels(topics)

    def _read_metadata(self, meta: Path) -> tuple[list[Path], dict[str, TopicInfo]]:
        if not meta.is_file():
            mcaps = sorted(p.name for p in meta.parent.glob('*.mcap'))
            hint = (f'; to play the storage file alone, give it directly ({mcaps[0]})'
                    if mcaps else '')
            raise BagError(meta, f'missing: a rosbag2 bag directory needs its {METADATA_FILE}'
                                 f'{hint}')
        try:
            data = yaml.safe_load(meta.read_text(encoding='utf-8'))
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
            raise BagError(meta, f'unreadable metadata ({exc})') from None
        info = data.get('rosbag2_bagfile_information') if isinstance(data, dict) else None
        if not isinstance(info, dict):
            raise BagError(meta, 'not rosbag2 metadata (no rosbag2_bagfile_information mapping)')
        storage = info.get('storage_identifier')
        if storage != 'mcap':
            raise BagError(meta, f'storage_identifier is {storage!r}: only mcap bags are read '
                                 '(convert with `rosbags-convert --src BAG --dst OUT '
                                 '--dst-storage mcap`)')
        if info.get('compression_mode') or info.get('compression_format'):
            raise BagError(meta, f"{info.get('compression_mode')} compression "
                                 f"({info.get('compression_format')}) is not supported: "
                                 'decompress it with rosbags-convert')
        names = info.get('relative_file_paths')
        if not isinstance(names, list) or not names:
            raise BagError(meta, 'relative_file_paths lists no storage file')
        files = [meta.parent / str(n) for n in names]
        for file in files:
            if not file.is_file():
                raise BagError(file, f'listed in {meta.name} but missing')
        custom = info.get('custom_data')
        if isinstance(custom, dict):
            self.custom_data = {str(k): str(v) for k, v in custom.items()}
        topics = {}
        for entry in info.get('topics_with_message_count') or []:
            try:
                t = entry['topic_metadata']
                name, type_name = str(t['name']), str(t['type'])
                fmt = str(t.get('serialization_format', 'cdr'))
                count = int(entry.get('message_count', 0))
            except (KeyError, TypeError, ValueError) as exc:
                raise BagError(meta, f'bad topics_with_message_count entry {entry!r} '
                                     f'({exc!r})') from None
            qos = _parse_qos(meta, name, t.get('offered_qos_profiles') or [])
            topics[name] = TopicInfo(name, type_name, fmt, qos, count)
        return files, topics

    def _read_channels(self, from_metadata: dict[str, TopicInfo]) -> dict[str, TopicInfo]:
        """Check every file's channels against the metadata; fill in what it does not name."""
        topics = dict(from_metadata)
        counts: dict[str, int] = {}
        for file in self.files:
            try:
                with open(file, 'rb') as f:
                    summary = make_reader(f).get_summary()
            except (McapError, OSError, ValueError, KeyError) as exc:
                raise BagError(file, f'unreadable MCAP summary ({exc})') from None
            if summary is None:
                raise BagError(file, 'MCAP file without a summary section (reindex it with '
                                     '`ros2 bag reindex` or `mcap recover`)')
            stats = summary.statistics.channel_message_counts if summary.statistics else {}
            for cid, channel in summary.channels.items():
                schema = summary.schemas.get(channel.schema_id)
                type_name = schema.name if schema else ''
                if channel.message_encoding != 'cdr':
                    raise BagError(file, f'topic {channel.topic!r} is encoded as '
                                         f'{channel.message_encoding!r}, not cdr')
                known = topics.get(channel.topic)
                if known is not None and type_name and known.type != type_name:
                    raise BagError(file, f'topic {channel.topic!r} has type {type_name!r} in '
                                         f'the file but {known.type!r} in the metadata')
                counts[channel.topic] = counts.get(channel.topic, 0) + stats.get(cid, 0)
                if known is None:
                    qos = _parse_qos(file, channel.topic,
                                     channel.metadata.get('offered_qos_profiles', ''))
                    topics[channel.topic] = TopicInfo(channel.topic, type_name, 'cdr', qos, 0)
        for name, info in topics.items():
            if info.serialization_format != 'cdr':
                raise BagError(self.files[0], f'topic {name!r} is serialized as '
                                              f'{info.serialization_format!r}, not cdr')
            if not info.type:
                raise BagError(self.files[0], f'topic {name!r} has no message type')
            topics[name] = TopicInfo(info.name, info.type, 'cdr', info.offered_qos,
                                     counts.get(name, info.message_count))
        return topics

    def message_classes(self, topics: Iterable[str]) -> dict[str, type]:
        """
        Return the message class of each topic.

        :raises BagError: naming the bag, the topic and its type, when the type is unknown here.
        """
        classes = {}
        for name in topics:
            info = self.topics[name]
            try:
                classes[name] = message_class(info.type)
            except LookupError as exc:
                raise BagError(self.files[0], f'topic {name!r} has unknown message type '
                                              f'{info.type!r}: {exc}; install its package or '
                                              'leave the topic out') from None
        return classes

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    def _file_messages(self, file: Path, topics: list[str] | None) -> Iterator[BagMessage]:
        try:
            with open(file, 'rb') as f:
                for _, channel, message in make_reader(f).iter_messages(
                        topics=topics, log_time_order=True):
                    yield BagMessage(channel.topic, message.log_time, bytes(message.data))
        except (McapError, OSError, ValueError, KeyError) as exc:
            raise BagError(file, f'corrupt MCAP data ({type(exc).__name__}: {exc})') from None

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Yield the messages (of ``topics``, default all) in log-time order, across files."""
        wanted = None if topics is None else list(topics)
        streams = [self._file_messages(f, wanted) for f in self.files]
        yield from heapq.merge(*streams, key=lambda m: m.log_time)

    def time_range(self) -> tuple[int, int]:
        """(first, last) log time [ns] over every file's statistics (0, 0 for an empty bag)."""
        start, end = None, None
        for file in self.files:
            with open(file, 'rb') as f:
                summary = make_reader(f).get_summary()
            s = summary.statistics if summary else None
            if s is not None and s.message_count:
                start = s.message_start_time if start is None else min(start,
                                                                        s.message_start_time)
                end = s.message_end_time if end is None else max(end, s.message_end_time)
        return (start or 0, end or 0)


# -- writing ---------------------------------------------------------------------------------
class BagWriter:
    """
    Write serialized messages into a new rosbag2 MCAP bag directory (``rosbags`` writer).

    Chunks are zstd-compressed inside the MCAP file (storage compression), which ``mcap`` and
    ``ros2 bag`` read natively; ``metadata.yaml`` records each topic's offered QoS profiles and
    the ``custom_data`` given.

    :param path: the bag directory to create (it must not exist).
    :param compress: zstd-compress the MCAP chunks.
    """

    def __init__(self, path: Path | str, compress: bool = True,
                 custom_data: dict[str, str] | None = None):
        from rosbags.typesys import get_typestore, Stores

        self.path = Path(path)
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(self.path, version=METADATA_VERSION,
                              storage_plugin=StoragePlugin.MCAP)
        if compress:
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(key, value)
        self._writer.open()
        self._connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}

    def add_topic(self, name: str, type_name: str, offered: Iterable[Qos] = ()) -> None:
        """Register a topic (its type ``pkg/msg/Name`` must be a Jazzy type rosbags knows)."""
        if name in self._connections:
            return
        if type_name not in self._typestore.types:
            raise ValueError(f'{self.path}: cannot record {name!r}: no message definition for '
                             f'{type_name!r} in the rosbags Jazzy typestore')
        self._connections[name] = self._writer.add_connection(
            name, type_name, typestore=self._typestore, offered_qos_profiles=list(offered))
        self.counts[name] = 0

    def write(self, topic: str, log_time: int, data: bytes) -> None:
        """Append one serialized message received at ``log_time`` [ns since the epoch]."""
        self._writer.write(self._connections[topic], int(log_time), data)
        self.counts[topic] += 1

    def close(self) -> None:
        """Finish the MCAP file and write ``metadata.yaml``."""
        self._writer.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self._writer.abort()
