"""
The ``fake_robot`` node: Turtlebot3s without the robots, to test navigators headless.

``ros2 run gnn_rl_nav fake_robot --ros-args -p mode:=replay -p bag:=bags/circle4`` or
``... -p mode:=sim -p world:=circle4 -p send_goals:=true``

Two modes (parameter ``mode``):

* ``replay`` plays a rosbag2 bag (a directory with ``metadata.yaml`` and ``.mcap`` files, or a
  bare ``.mcap`` file; see :mod:`gnn_rl_nav.ros.bag`): every selected topic is republished as
  the recorded CDR bytes, so any installed message type plays, with the recorded timing scaled
  by ``rate``, optionally looped, optionally with ``/clock`` (for ``use_sim_time``), with the QoS
  the bag says its publishers offered, and with namespaces remapped (``remap_namespaces:=
  ['/tb3_0=/robot_a']``). The node ends (exit status 0) at the end of the bag unless it loops;
  a broken bag ends it at start-up (exit status 1) with an error naming the file and the fault,
  and so does a topic whose message type is not installed here (leave it out with
  ``exclude_topics`` or choose ``topics``). ``wait_for_subscribers`` holds the playback until
  the named topics have readers (so nothing is lost to discovery).
* ``sim`` closes the loop without Gazebo: one process hosts a whole fleet in a world file
  (``config/worlds/*.yaml``, see :mod:`gnn_rl_nav.sim.world_file`) and integrates each robot's
  ``cmd_vel`` with the simulator's unicycle kinematics
  (:class:`gnn_rl_nav.sim.world.BatchedWorld`, one world of N robots, stepped in wall-clock
  time). Each robot ``tb3_i`` has its own topics:
  ``/tb3_i/cmd_vel`` in (TwistStamped, or Twist when ``cmd_vel_stamped`` is false; the last
  command holds, as on a Turtlebot3), ``/tb3_i/odom`` out (Odometry in the robot's odom frame,
  whose origin is its start pose, reliable, 20 Hz) and ``/tb3_i/scan`` out (LDS-01 style
  LaserScan: 360 beams from 0 to 2 pi, 0.0 where nothing returns, best effort, 5 Hz), ray-cast
  against the walls, the obstacles and the other robots. Robots' scans are staggered over the
  scan period (unsynchronised lidars), and a robot's scan goes out one physics step after an
  odometry message, so a navigator ticking on the scan sees a well-defined pose. With
  ``send_goals`` (at start, or set live) it publishes each robot's goal on ``/tb3_i/goal_pose``
  (transient local, depth 1); it also takes goals that others publish there. It reports on
  ``/fake_world/status`` (std_msgs/String, JSON, ``status_rate_hz`` and at every event): each
  robot's world pose, goal, state (``active`` / ``reached`` / ``collided``), path length,
  arrival or collision time and what it hit, and ``done`` once every robot with a goal has
  arrived (within ``goal_tolerance`` and commanded to stop) or collided. A collided robot stops
  and stays where it is (Eq. 6 of the paper, as in training).
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass
import json
import math
import sys
import threading
import time

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (
    SetParametersResult,
)
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    qos_profile_sensor_data,
    QoSProfile,
    ReliabilityPolicy,
)
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from gnn_rl_nav.core.robot import BURGER, GOAL_TOLERANCE
from gnn_rl_nav.ros.bag import BagError, BagReader, playback_qos, qos_name
from gnn_rl_nav.ros.params import describe, ParamSpec
from gnn_rl_nav.sim.world_file import load_world

NODE_NAME = 'fake_robot'
MODES = ('sim', 'replay')
STATUS_TOPIC = '/fake_world/status'

# QoS, as a Turtlebot3 offers them: scans best effort, odometry reliable depth 10; cmd_vel read
# reliable depth 10 (turtlebot3_node); goals latched depth 1; the world status reliable.
SCAN_QOS = qos_profile_sensor_data
ODOM_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
CMD_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
GOAL_LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)
GOAL_VOLATILE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
STATUS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
# The simulated fleet's many endpoints go without rclpy's default event handlers (one waitable
# each, rebuilt into every wait set: most of the node's CPU with 10 robots); a node on the
# other end of a QoS mismatch still reports it.
QUIET_PUB = PublisherEventCallbacks(use_default_callbacks=False)
QUIET_SUB = SubscriptionEventCallbacks(use_default_callbacks=False)

STOPPED = 1e-3  # [m/s], [rad/s] a command this small is a stop
MAX_STEP_S = 0.1  # [s] longest physics step (a stalled process slows the world down)
LDS01_RANGE = (0.12, 3.5)  # [m] LDS-01 range_min, range_max


# -- parameters ------------------------------------------------------------------------------
PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec('mode', 'sim', "'sim' (a simulated fleet) or 'replay' (a bag)", choices=MODES),
    # replay
    ParamSpec('bag', '', 'replay: bag directory (metadata.yaml + .mcap) or a bare .mcap file'),
    ParamSpec('rate', 1.0, 'replay: playback rate factor [-] (2.0 plays twice as fast)',
              0.01, 100.0),
    ParamSpec('loop', False, 'replay: start again at the end of the bag'),
    ParamSpec('publish_clock', False, 'replay: publish /clock with the bag time'),
    ParamSpec('clock_rate_hz', 40.0, 'replay: /clock publishing rate [Hz]', 1.0, 1000.0),
    ParamSpec('topics', Parameter.Type.STRING_ARRAY,
              'replay: the topics to play (as recorded); unset = every topic'),
    ParamSpec('exclude_topics', Parameter.Type.STRING_ARRAY,
              'replay: topics (as recorded) not to play'),
    ParamSpec('remap_namespaces', Parameter.Type.STRING_ARRAY,
              "replay: namespace remaps 'FROM=TO' (or 'FROM:=TO'), e.g. '/tb3_0=/robot_a'"),
    ParamSpec('wait_for_subscribers', Parameter.Type.STRING_ARRAY,
              'replay: topics (after remapping) that need a subscriber before playing'),
    ParamSpec('wait_timeout_s', 30.0, 'replay: longest wait for those subscribers [s]',
              0.0, 3600.0),
    ParamSpec('start_delay_s', 0.0, 'replay: delay before the first message [s]', 0.0, 3600.0),
    # sim
    ParamSpec('world', 'circle4', 'sim: world file, or the name of one in config/worlds/'),
    ParamSpec('robots', 0, "sim: robot count (a scenario world); 0 = the world's", 0, 64),
    ParamSpec('seed', -1, "sim: scenario seed; -1 = the world's", -1, 2 ** 31 - 1),
    ParamSpec('cmd_vel_stamped', True,
              'sim: read cmd_vel as geometry_msgs/TwistStamped (Jazzy Turtlebot3); false: Twist'),
    ParamSpec('cmd_timeout_s', 0.0,
              'sim: a command older than this is replaced by zero [s]; 0 = it holds', 0.0, 60.0),
    ParamSpec('scan_rate_hz', 5.0, 'sim: LaserScan rate per robot [Hz] (LDS-01: 5)', 0.5, 50.0),
    ParamSpec('scan_beams', 360, 'sim: beams per scan over 360 degrees [-] (LDS-01: 360)',
              8, 4096),
    ParamSpec('scan_noise_std', 0.0, 'sim: Gaussian range noise on returns [m]', 0.0, 0.5),
    ParamSpec('scan_stagger', True, "sim: spread the robots' scans over the scan period"),
    ParamSpec('odom_rate_hz', 20.0, 'sim: odometry rate per robot [Hz]', 1.0, 200.0),
    ParamSpec('physics_rate_hz', 60.0, 'sim: integration rate of the kinematics [Hz]',
              5.0, 1000.0),
    ParamSpec('status_rate_hz', 10.0, 'sim: /fake_world/status rate [Hz]', 0.1, 100.0),
    ParamSpec('send_goals', False,
              "sim: publish every robot's goal (latched) now; settable live to start a run"),
    ParamSpec('goal_tolerance', GOAL_TOLERANCE,
              'sim: a robot within this of its goal [m] and told to stop has arrived', 0.01, 5.0),
    ParamSpec('world_frame', 'map', 'sim: frame of the goals and of the world poses'),
    ParamSpec('status_topic', STATUS_TOPIC, 'sim: topic of the world status (JSON)'),
)
LIVE = ('send_goals',)  # the parameters that may change while running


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


@dataclass(frozen=True)
class SimSettings:
    """What the sim parameters decide."""

    world: str
    robots: int | None
    seed: int | None
    cmd_vel_stamped: bool
    cmd_timeout_s: float  # [s], 0 = none
    scan_rate_hz: float  # [Hz]
    scan_beams: int
    scan_noise_std: float  # [m]
    scan_stagger: bool
    odom_rate_hz: float  # [Hz]
    physics_rate_hz: float  # [Hz]
    status_rate_hz: float  # [Hz]
    send_goals: bool
    goal_tolerance: float  # [m]
    world_frame: str
    status_topic: str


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


def settings_from_values(values: dict) -> ReplaySettings | SimSettings:
    """
    Build and validate the settings of the mode the values select.

    :raises ValueError: naming the value that is wrong.
    """
    mode = values['mode']
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    if mode == 'replay':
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
    for name in ('scan_rate_hz', 'odom_rate_hz', 'physics_rate_hz', 'status_rate_hz',
                 'goal_tolerance'):
        if not (math.isfinite(values[name]) and values[name] > 0):
            raise ValueError(f'{name} must be > 0, got {values[name]}')
    if values['scan_beams'] < 8:
        raise ValueError(f"scan_beams must be >= 8, got {values['scan_beams']}")
    return SimSettings(
        world=values['world'], robots=values['robots'] or None,
        seed=None if values['seed'] < 0 else values['seed'],
        cmd_vel_stamped=bool(values['cmd_vel_stamped']),
        cmd_timeout_s=float(values['cmd_timeout_s']),
        scan_rate_hz=float(values['scan_rate_hz']), scan_beams=int(values['scan_beams']),
        scan_noise_std=float(values['scan_noise_std']),
        scan_stagger=bool(values['scan_stagger']), odom_rate_hz=float(values['odom_rate_hz']),
        physics_rate_hz=float(values['physics_rate_hz']),
        status_rate_hz=float(values['status_rate_hz']), send_goals=bool(values['send_goals']),
        goal_tolerance=float(values['goal_tolerance']),
        world_frame=values['world_frame'] or 'map', status_topic=values['status_topic'])


def odom_pose(start: tuple[float, float, float], pose) -> tuple[float, float, float]:
    """World pose -> pose in the odom frame that starts at ``start``: ``start^-1 ∘ pose``."""
    c, s = math.cos(start[2]), math.sin(start[2])
    dx, dy = pose[0] - start[0], pose[1] - start[1]
    return (c * dx + s * dy, -s * dx + c * dy, math.remainder(pose[2] - start[2], 2 * math.pi))


def _quaternion(msg_q, yaw: float) -> None:
    msg_q.x, msg_q.y = 0.0, 0.0
    msg_q.z, msg_q.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def _r(x: float, digits: int = 4) -> float | None:
    return round(float(x), digits) if math.isfinite(x) else None


# -- replay ----------------------------------------------------------------------------------
class ReplayEngine:
    """Plays a bag from a background thread (see the module docstring)."""

    def __init__(self, node: Node, s: ReplaySettings):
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
        self.publishers = {}
        for topic in self.topics:
            info = self.reader.topics[topic]
            qos = playback_qos(info.offered_qos)
            name = remap_topic(topic, s.remap_namespaces)
            self.publishers[topic] = node.create_publisher(classes[topic], name, qos)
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
            pubs[topic] = self.publishers[names[topic]]
        deadline = time.monotonic() + self.s.wait_timeout_s
        while True:
            waiting = [t for t, p in pubs.items() if p.get_subscription_count() == 0]
            if not waiting:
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
            for pub in self.publishers.values():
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
            self.publishers[msg.topic].publish(msg.data)
            self.played += 1
        return True


# -- sim -------------------------------------------------------------------------------------
class Robot:
    """One simulated robot's ROS side and bookkeeping."""

    def __init__(self, name: str, start, goal):
        self.name = name
        self.start = tuple(start)
        self.goal = tuple(goal) if goal is not None else None
        self.cmd = (0.0, 0.0)
        self.cmd_time = -math.inf
        self.state = 'active'
        self.reached_t: float | None = None
        self.collided_t: float | None = None
        self.collision: str | None = None
        self.min_clearance = math.inf  # [m] centre to the nearest static surface
        self.next_odom = 0.0
        self.next_scan = 0.0
        self.odom_step = -1  # the physics step of the last odometry message
        self.scan_pub = self.odom_pub = self.goal_pub = None
        self.scan_msg: LaserScan | None = None


class SimEngine:
    """The simulated fleet (see the module docstring)."""

    def __init__(self, node: Node, s: SimSettings):
        import torch

        from gnn_rl_nav.sim.world import BatchedWorld, LidarSpec

        self._torch = torch
        torch.set_num_threads(1)
        self.node = node
        self.s = s
        self.finished = False
        self.exit_code = 0
        self.world_spec = load_world(s.world, s.robots, s.seed)
        spec = self.world_spec
        self.robot_spec = BURGER
        lidar = LidarSpec(beams=s.scan_beams, range_min=LDS01_RANGE[0], range_max=LDS01_RANGE[1],
                          noise_std=s.scan_noise_std, no_return=0.0)
        self.world = BatchedWorld(spec.scenario(), robot=self.robot_spec, lidar=lidar,
                                  dt=1.0 / s.physics_rate_hz, seed=0)
        self.robots = [Robot(n, st, g) for n, st, g in
                       zip(spec.names, spec.starts, spec.goals, strict=True)]
        self.t0 = time.monotonic()
        self._last = self.t0
        self._step_count = 0
        self.goals_sent_t: float | None = None
        self.min_separation = math.inf  # [m] smallest centre distance between two robots
        self._events: list[str] = []
        scan_period = 1.0 / s.scan_rate_hz
        physics_period = 1.0 / s.physics_rate_hz
        cmd_type = TwistStamped if s.cmd_vel_stamped else Twist
        for i, r in enumerate(self.robots):
            phase = scan_period * i / len(self.robots) if s.scan_stagger else 0.0
            r.next_odom = self.t0 + 0.1 + phase
            r.next_scan = r.next_odom + physics_period
            ns = '/' + r.name
            r.scan_pub = node.create_publisher(LaserScan, f'{ns}/scan', SCAN_QOS,
                                               event_callbacks=QUIET_PUB)
            r.odom_pub = node.create_publisher(Odometry, f'{ns}/odom', ODOM_QOS,
                                               event_callbacks=QUIET_PUB)
            r.goal_pub = node.create_publisher(PoseStamped, f'{ns}/goal_pose', GOAL_LATCHED_QOS,
                                               event_callbacks=QUIET_PUB)
            node.create_subscription(cmd_type, f'{ns}/cmd_vel',
                                     lambda m, r=r: self._on_cmd(r, m), CMD_QOS,
                                     event_callbacks=QUIET_SUB)
            # Goals from others too: a latched reader (goals published before the world
            # started) and a volatile one (RViz's writer does not match a latched reader).
            for qos in (GOAL_LATCHED_QOS, GOAL_VOLATILE_QOS):
                node.create_subscription(PoseStamped, f'{ns}/goal_pose',
                                         lambda m, r=r: self._on_goal(r, m), qos,
                                         event_callbacks=QUIET_SUB)
            r.scan_msg = self._scan_template(r.name)
        self._status_pub = node.create_publisher(String, s.status_topic, STATUS_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        node.create_timer(physics_period, self._step, clock=steady)
        node.create_timer(1.0 / s.status_rate_hz, self._publish_status, clock=steady)
        node.add_on_set_parameters_callback(self._on_set_parameters)
        node.get_logger().info(
            f'world {spec.name!r} ({spec.source}): {spec.robots} robots '
            f"({', '.join(spec.names)}), {len(spec.circles)} circles, {len(spec.boxes)} boxes, "
            f'{spec.map_size[0]:g} x {spec.map_size[1]:g} m')
        if s.send_goals:
            self.send_goals()

    def close(self) -> None:
        pass

    # -- inputs --------------------------------------------------------------------------------
    def _on_cmd(self, robot: Robot, msg) -> None:
        twist = msg.twist if isinstance(msg, TwistStamped) else msg
        v, w = float(twist.linear.x), float(twist.angular.z)
        if not (math.isfinite(v) and math.isfinite(w)):
            self.node.get_logger().warning(f'{robot.name}: non-finite cmd_vel ignored',
                                           throttle_duration_sec=5.0)
            return
        robot.cmd, robot.cmd_time = (v, w), time.monotonic()

    def _on_goal(self, robot: Robot, msg: PoseStamped) -> None:
        goal = (float(msg.pose.position.x), float(msg.pose.position.y))
        frame = msg.header.frame_id.lstrip('/')
        if not all(map(math.isfinite, goal)) or frame and frame != self.s.world_frame:
            self.node.get_logger().warning(
                f'{robot.name}: goal ignored (frame {msg.header.frame_id!r}, expected '
                f'{self.s.world_frame!r}, or not finite)', throttle_duration_sec=5.0)
            return
        if self.goals_sent_t is None:  # goals from elsewhere (RViz, a script) start the run too
            self.goals_sent_t = time.monotonic() - self.t0
        if robot.goal == goal:
            return
        robot.goal = goal
        if robot.state == 'reached':
            robot.state, robot.reached_t = 'active', None
        self._events.append(f'{robot.name} goal ({goal[0]:.2f}, {goal[1]:.2f})')

    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name not in LIVE:
                return SetParametersResult(
                    successful=False, reason=f'{p.name} cannot change while running')
        for p in params:
            if p.name == 'send_goals' and p.value:
                self.send_goals()
        return SetParametersResult(successful=True)

    def send_goals(self) -> None:
        """Publish every robot's goal (latched) and start the run's clock."""
        stamp = self.node.get_clock().now().to_msg()
        for r in self.robots:
            if r.goal is None:
                continue
            msg = PoseStamped()
            msg.header.stamp = stamp
            msg.header.frame_id = self.s.world_frame
            msg.pose.position.x, msg.pose.position.y = r.goal
            msg.pose.orientation.w = 1.0
            r.goal_pub.publish(msg)
            if r.state == 'reached':
                r.state, r.reached_t = 'active', None
        self.goals_sent_t = time.monotonic() - self.t0
        self._events.append('goals sent')
        self.node.get_logger().info(f'goals sent at t = {self.goals_sent_t:.2f} s')
        self._publish_status()

    # -- physics -------------------------------------------------------------------------------
    def _step(self) -> None:
        torch = self._torch
        now = time.monotonic()
        dt = min(now - self._last, MAX_STEP_S)
        self._last = now
        if dt <= 0:
            return
        self._step_count += 1
        timeout = self.s.cmd_timeout_s
        cmds = [r.cmd if not timeout or now - r.cmd_time < timeout else (0.0, 0.0)
                for r in self.robots]
        w = self.world
        w.dt = dt
        out = w.step(torch.tensor([cmds], dtype=w.dtype))
        t = now - self.t0
        clearance = w.obstacle_distance()[0].tolist()
        if len(self.robots) > 1:
            dist = w.robot_distances()[0]
            self.min_separation = min(self.min_separation, float(dist.min()))
        collided = out['newly_collided'][0].tolist()
        for i, r in enumerate(self.robots):
            r.min_clearance = min(r.min_clearance, clearance[i])
            if collided[i]:
                r.state, r.collided_t = 'collided', t
                r.collision = self._what_hit(i, clearance[i])
                self._events.append(f'{r.name} collided with {r.collision}')
                self.node.get_logger().error(f'{r.name} collided with {r.collision} at '
                                             f't = {t:.2f} s')
            elif r.state == 'active' and r.goal is not None and self._arrived(i, cmds[i]):
                r.state, r.reached_t = 'reached', t
                self._events.append(f'{r.name} reached its goal')
                self.node.get_logger().info(f'{r.name} reached its goal at t = {t:.2f} s')
        self._publish_sensors(now)
        if self._events:
            self._publish_status()

    def _arrived(self, i: int, cmd) -> bool:
        x, y = self.world.pos[0, i].tolist()
        g = self.robots[i].goal
        return (math.hypot(x - g[0], y - g[1]) <= self.s.goal_tolerance
                and abs(cmd[0]) < STOPPED and abs(cmd[1]) < STOPPED)

    def _what_hit(self, i: int, clearance: float) -> str:
        w = self.world
        radius = self.robot_spec.radius
        if clearance < radius:
            x, y = w.pos[0, i].tolist()
            width, height = self.world_spec.map_size
            return 'wall' if min(x, y, width - x, height - y) < radius else 'obstacle'
        j = int(w.robot_distances()[0, i].argmin())
        return self.robots[j].name

    # -- outputs -------------------------------------------------------------------------------
    def _scan_template(self, name: str) -> LaserScan:
        n = self.s.scan_beams
        msg = LaserScan()
        msg.header.frame_id = f'{name}/base_scan'
        # hls_lfcd_lds_driver (LDS-01): angle_min 0, angle_max 2 pi, 360 readings, CCW
        msg.angle_min, msg.angle_max = 0.0, 2.0 * math.pi
        msg.angle_increment = 2.0 * math.pi / n
        msg.time_increment = 0.0
        msg.scan_time = 1.0 / self.s.scan_rate_hz
        msg.range_min, msg.range_max = LDS01_RANGE
        msg.intensities = array('f', bytes(4 * n))
        return msg

    def _publish_sensors(self, now: float) -> None:
        """Odometry first; a scan due in the step that sent its robot's odometry waits a step."""
        stamp = None
        odom_period = 1.0 / self.s.odom_rate_hz
        scan_period = 1.0 / self.s.scan_rate_hz
        pose = self.world.pose[0].tolist()
        vel = self.world.vel[0].tolist()
        for i, r in enumerate(self.robots):
            if now < r.next_odom:
                continue
            stamp = stamp or self.node.get_clock().now().to_msg()
            x, y, yaw = odom_pose(r.start, pose[i])
            msg = Odometry()
            msg.header.stamp = stamp
            msg.header.frame_id = f'{r.name}/odom'
            msg.child_frame_id = f'{r.name}/base_footprint'
            msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
            _quaternion(msg.pose.pose.orientation, yaw)
            msg.twist.twist.linear.x, msg.twist.twist.angular.z = vel[i]
            r.odom_pub.publish(msg)
            r.odom_step = self._step_count
            r.next_odom += odom_period * max(1, math.ceil((now - r.next_odom) / odom_period))
        due = [i for i, r in enumerate(self.robots)
               if now >= r.next_scan and r.odom_step < self._step_count]
        if not due:
            return
        stamp = stamp or self.node.get_clock().now().to_msg()
        ranges = self.world.scan()[0].numpy().astype('float32')
        for i in due:
            r = self.robots[i]
            msg = r.scan_msg
            msg.header.stamp = stamp
            msg.ranges = array('f', ranges[i].tobytes())
            r.scan_pub.publish(msg)
            r.next_scan += scan_period * max(1, math.ceil((now - r.next_scan) / scan_period))

    def status(self) -> dict:
        """Return the world status (what ``/fake_world/status`` carries)."""
        w = self.world
        pose = w.pose[0].tolist()
        length = w.path_length[0].tolist()
        robots = []
        for i, r in enumerate(self.robots):
            robots.append({
                'name': r.name, 'pose': [_r(v) for v in pose[i]],
                'goal': None if r.goal is None else [_r(v) for v in r.goal],
                'goal_distance': None if r.goal is None else _r(math.hypot(
                    pose[i][0] - r.goal[0], pose[i][1] - r.goal[1])),
                'state': r.state, 'path_length': _r(length[i]),
                'reached_t': None if r.reached_t is None else _r(r.reached_t, 3),
                'collided_t': None if r.collided_t is None else _r(r.collided_t, 3),
                'collision': r.collision, 'min_clearance': _r(r.min_clearance),
                'cmd': [_r(v) for v in r.cmd]})
        with_goal = [r for r in self.robots if r.goal is not None]
        return {
            'world': self.world_spec.name, 't': _r(time.monotonic() - self.t0, 3),
            'goals_sent_t': None if self.goals_sent_t is None else _r(self.goals_sent_t, 3),
            'robots': robots, 'reached': sum(r.state == 'reached' for r in self.robots),
            'collided': sum(r.state == 'collided' for r in self.robots),
            'min_separation': _r(self.min_separation),
            'done': bool(with_goal) and self.goals_sent_t is not None
            and all(r.state != 'active' for r in with_goal),
            'events': list(self._events)}

    def _publish_status(self) -> None:
        self._status_pub.publish(String(data=json.dumps(self.status(), separators=(',', ':'))))
        self._events.clear()


# -- the node --------------------------------------------------------------------------------
class FakeRobotNode(Node):
    """Replays a bag or simulates a fleet, as the parameter ``mode`` says."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        for spec in PARAMETERS:
            self.declare_parameter(spec.name, spec.default,
                                   describe(spec, read_only=spec.name not in LIVE))
        values = {}
        for spec in PARAMETERS:
            try:
                values[spec.name] = self.get_parameter(spec.name).value
            except ParameterUninitializedException:
                values[spec.name] = ()
        settings = settings_from_values(values)
        if isinstance(settings, ReplaySettings):
            self.engine = ReplayEngine(self, settings)
        else:
            self.engine = SimEngine(self, settings)

    @property
    def finished(self) -> bool:
        return self.engine.finished

    @property
    def exit_code(self) -> int:
        return self.engine.exit_code

    def close(self) -> None:
        self.engine.close()


def main(args=None) -> int:
    """Entry point of ``ros2 run gnn_rl_nav fake_robot``; returns the exit status."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        try:
            node = FakeRobotNode()
        except (BagError, ValueError, FileNotFoundError) as exc:
            rclpy.logging.get_logger(NODE_NAME).fatal(f'cannot start: {exc}')
            return 1
        while rclpy.ok() and not node.finished:
            rclpy.spin_once(node, timeout_sec=0.1)
        code = node.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
