"""
The ``fake_robot`` node in ``replay`` mode: plays a rosbag2 bag over DDS.

``ros2 run gnn_rl_nav fake_robot --ros-args -p mode:=replay -p bag:=bags/circle4``

It plays a bag (a directory with ``metadata.yaml`` and ``.mcap`` files, or a bare ``.mcap``
file; see :mod:`gnn_rl_nav.ros.bag`): every selected topic is republished as the recorded CDR
bytes, so any installed message type plays, with the recorded timing scaled by ``rate``,
optionally looped, optionally with ``/clock`` (for ``use_sim_time``), with the QoS the bag says
its publishers offered, and with namespaces remapped (``remap_namespaces:=['/tb3_0=/robot_a']``).
The node ends (exit status 0) at the end of the bag unless it loops; a broken bag ends it at
start-up (exit status 1) with an error naming the file and the fault, and so does a topic whose
message type is not installed here (leave it out with ``exclude_topics`` or choose ``topics``).
``wait_for_subscribers`` holds the playback until the named topics have readers, and then
``DISCOVERY_SETTLE_S`` more: a writer sees a reader before that reader has matched the writer,
and a best-effort sample sent in between is lost (so nothing is lost to discovery).

Parameters: :data:`PARAMETERS` (the names of the single-table node before the split, without
their ``replay:`` prefix in the descriptions).
"""

from __future__ import annotations

from dataclasses import dataclass
import threading
import time

from rclpy.duration import Duration
from rclpy.parameter import Parameter

from gnn_rl_nav.ros.bag import BagError, BagReader, playback_qos, qos_name
from gnn_rl_nav.ros.fake_common import FakeRobotNode
from gnn_rl_nav.ros.params import ParamSpec
from gnn_rl_nav.ros.qos import CLOCK_QOS

# [s] after every waited-for topic has a reader: time for those readers to match the writers
DISCOVERY_SETTLE_S = 0.5

PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec('bag', '', 'bag directory (metadata.yaml + .mcap) or a bare .mcap file'),
    ParamSpec('rate', 1.0, 'playback rate factor [-] (2.0 plays twice as fast)',
              0.01, 100.0),
    ParamSpec('loop', False, 'start again at the end of the bag'),
    ParamSpec('publish_clock', False, 'publish /clock with the bag time'),
    ParamSpec('clock_rate_hz', 40.0, '/clock publishing rate [Hz]', 1.0, 1000.0),
    ParamSpec('topics', Parameter.Type.STRING_ARRAY,
              'the topics to play (as recorded); unset = every topic'),
    ParamSpec('exclude_topics', Parameter.Type.STRING_ARRAY,
              'topics (as recorded) not to play'),
    ParamSpec('remap_namespaces', Parameter.Type.STRING_ARRAY,
              "namespace remaps 'FROM=TO' (or 'FROM:=TO'), e.g. '/tb3_0=/robot_a'"),
    ParamSpec('wait_for_subscribers', Parameter.Type.STRING_ARRAY,
              'topics (after remapping) that need a subscriber before playing'),
    ParamSpec('wait_timeout_s', 30.0, 'longest wait for those subscribers [s]',
              0.0, 3600.0),
    ParamSpec('start_delay_s', 0.0, 'delay before the first message [s]', 0.0, 3600.0),
)


@dataclass(frozen=True)
class ReplaySettings:
    """What the replay parameters decide."""

    bag: str
    rate: float  # [-]
    loop: bool
    publish_clock: bool
    clock_rate_hz: float  # [Hz]
    topics: tuple[str, ...]  # () = all
    exclude_topics: tuple[str, ...]
    remap_namespaces: tuple[tuple[str, str], ...]
    wait_for_subscribers: tuple[str, ...]
    wait_timeout_s: float  # [s]
    start_delay_s: float  # [s]


def _namespace_rule(text: str) -> tuple[str, str]:
    sep = ':=' if ':=' in text else '='
    src, _, dst = text.partition(sep)
    src, dst = '/' + src.strip().strip('/'), '/' + dst.strip().strip('/')
    if not _ or src == '/' and dst == '/':
        raise ValueError(f"remap_namespaces entry {text!r} is not 'FROM=TO'")
    return (src.rstrip('/') or '/', dst.rstrip('/') or '/')


def remap_topic(topic: str, rules: tuple[tuple[str, str], ...]) -> str:
    """Apply the first namespace rule whose prefix (whole name components) matches ``topic``."""
    for src, dst in rules:
        if src == '/':
            return (dst.rstrip('/') + topic) if dst != '/' else topic
        if topic == src or topic.startswith(src + '/'):
            return (dst if dst != '/' else '') + topic[len(src):] or '/'
    return topic


def replay_settings(values: dict) -> ReplaySettings:
    """
    Build and validate the replay settings from the parameter values.

    :raises ValueError: naming the value that is wrong.
    """
    if not values['bag']:
        raise ValueError("mode 'replay' needs the parameter bag (a bag directory or .mcap)")
    if not values['rate'] > 0:
        raise ValueError(f"rate must be > 0, got {values['rate']}")
    return ReplaySettings(
        bag=values['bag'], rate=float(values['rate']), loop=bool(values['loop']),
        publish_clock=bool(values['publish_clock']),
        clock_rate_hz=float(values['clock_rate_hz']),
        topics=tuple(values['topics'] or ()),
        exclude_topics=tuple(values['exclude_topics'] or ()),
        remap_namespaces=tuple(_namespace_rule(r) for r in values['remap_namespaces'] or ()),
        wait_for_subscribers=tuple(values['wait_for_subscribers'] or ()),
        wait_timeout_s=float(values['wait_timeout_s']),
        start_delay_s=float(values['start_delay_s']))


class ReplayEngine:
    """Plays a bag from a background thread (see the module docstring)."""

    def __init__(self, node: FakeRobotNode, s: ReplaySettings):
        self.node = node
        self.s = s
        self.finished = False
        self.exit_code = 0
        self.played = 0
        self.reader = BagReader(s.bag)
        missing = [t for t in s.topics + s.exclude_topics if t not in self.reader.topics]
        if missing:
            raise BagError(self.reader.path, f'topic(s) {missing} not in the bag (it has '
                                             f'{sorted(self.reader.topics)})')
        self.topics = [t for t in sorted(self.reader.topics)
                       if (not s.topics or t in s.topics) and t not in s.exclude_topics]
        if not self.topics:
            raise BagError(self.reader.path, 'no topic left to play (topics / exclude_topics)')
        classes = self.reader.message_classes(self.topics)
        self.players = {}
        for topic in self.topics:
            info = self.reader.topics[topic]
            qos = playback_qos(info.offered_qos)
            name = remap_topic(topic, s.remap_namespaces)
            self.players[topic] = node.create_publisher(classes[topic], name, qos)
            node.get_logger().info(f'{topic} -> {name}: {info.type}, {info.message_count} '
                                   f'messages, {qos_name(qos)}')
        self._clock_pub = None
        if s.publish_clock:
            from rosgraph_msgs.msg import Clock as ClockMsg

            self._clock_msg = ClockMsg
            self._clock_pub = node.create_publisher(ClockMsg, '/clock', CLOCK_QOS)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='replay', daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def _publish_clock(self, bag_ns: int) -> None:
        msg = self._clock_msg()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), 1_000_000_000)
        self._clock_pub.publish(msg)

    def _wait_until(self, due: float, bag_at) -> bool:
        """Wait until monotonic ``due``, publishing /clock meanwhile; False when stopping."""
        period = 1.0 / self.s.clock_rate_hz
        while True:
            now = time.monotonic()
            if self._clock_pub is not None and now >= self._next_clock:
                self._publish_clock(bag_at(now))
                self._next_clock = max(self._next_clock + period, now)
            if now >= due:
                return not self._stop.is_set()
            wake = due if self._clock_pub is None else min(due, self._next_clock)
            if self._stop.wait(max(0.0, wake - now)):
                return False

    def _wait_for_subscribers(self) -> None:
        names = {remap_topic(t, self.s.remap_namespaces): t for t in self.topics}
        pubs = {}
        for topic in self.s.wait_for_subscribers:
            if topic not in names:
                raise BagError(self.reader.path, f'wait_for_subscribers: {topic!r} is not a '
                                                 f'played topic ({sorted(names)})')
            pubs[topic] = self.players[names[topic]]
        deadline = time.monotonic() + self.s.wait_timeout_s
        while True:
            waiting = [t for t, p in pubs.items() if p.get_subscription_count() == 0]
            if not waiting:
                self._stop.wait(DISCOVERY_SETTLE_S)  # the readers match the writers too
                return
            if time.monotonic() > deadline:
                raise TimeoutError(f'no subscriber on {waiting} after '
                                   f'{self.s.wait_timeout_s:g} s (wait_for_subscribers)')
            if self._stop.wait(0.01):
                return

    def _run(self) -> None:
        log = self.node.get_logger()
        try:
            self._wait_for_subscribers()
            if self.s.start_delay_s and self._stop.wait(self.s.start_delay_s):
                return
            while not self._stop.is_set():
                if not self._play_once():
                    break
                if not self.s.loop:
                    break
                log.info('end of the bag: looping')
            for pub in self.players.values():
                pub.wait_for_all_acked(Duration(seconds=1.0))
            log.info(f'played {self.played} messages')
        except (BagError, TimeoutError) as exc:
            log.fatal(str(exc))
            self.exit_code = 1
        except Exception as exc:  # noqa: BLE001 - report, end the node
            if not self._stop.is_set():
                log.fatal(f'replay failed: {exc!r}')
                self.exit_code = 1
        finally:
            self.finished = True

    def _play_once(self) -> bool:
        t0 = time.monotonic()
        bag_t0 = None
        self._next_clock = t0
        rate = self.s.rate

        def bag_at(now: float) -> int:
            return (bag_t0 or 0) + int((now - t0) * rate * 1e9)

        for msg in self.reader.messages(self.topics):
            if bag_t0 is None:
                bag_t0 = msg.log_time
            due = t0 + (msg.log_time - bag_t0) * 1e-9 / rate
            if not self._wait_until(due, bag_at):
                return False
            self.players[msg.topic].publish(msg.data)
            self.played += 1
        return True


class ReplayNode(FakeRobotNode):
    """The replay node: its parameters, then a :class:`ReplayEngine` playing the bag."""

    mode = 'replay'

    def __init__(self) -> None:
        super().__init__(PARAMETERS)
        self.engine = ReplayEngine(self, replay_settings(self.values))
