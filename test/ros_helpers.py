"""
Shared utilities of the ROS tests: isolated DDS, navigator processes, a Turtlebot3 stand-in.

* :func:`isolated_domain` hands out a ROS domain id no other test of any run on this machine
  holds (a lock file per id, plus a check that Fast DDS's discovery port of the id is free), and
  :func:`ros_env` the environment of a process on it (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``,
  ``ROS_DOMAIN_ID``, ``ROS_LOG_DIR`` in a temp dir).
* :class:`RosSession` is the pytest process's own rclpy context on that domain, spun by a
  background thread; :class:`Recorder` keeps the messages of a topic and waits on them with a
  timeout.
* :class:`NavigatorProcess` runs the installed console script ``navigator`` (what
  ``ros2 run gnn_rl_nav navigator`` starts) as a real process.
* :class:`Tb3StandIn` plays a Turtlebot3 burger: LDS-01 scans (360 beams over [0, 2*pi), 0.0
  where nothing returns, 5 Hz, best effort) ray-cast in a :class:`World` of wall segments and of
  the other stand-ins' discs, and odometry that integrates the commanded velocity.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
import importlib.util
import math
import os
from pathlib import Path
import sys
import tempfile
import threading
import time

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
import rclpy
from rclpy.context import Context
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import LaserScan

from gnn_rl_nav.apps.launch import Process, ros_args, ros_domain, ros_env
from gnn_rl_nav.core.robot import BURGER
from gnn_rl_nav.core.status import NavigatorStatus
from gnn_rl_nav.ros import conversions as conv

REPO = Path(__file__).resolve().parents[1]
NAVIGATOR = Path(sys.executable).parent / 'navigator'
SHIPPED_POLICY = REPO / 'gnn_rl_nav' / 'policies' / 'gnn-rl-apf.pt'
ROBOT_RADIUS = BURGER.radius  # [m]
MAX_LIN_VEL = BURGER.max_lin_vel  # [m/s]
MAX_ANG_VEL = BURGER.max_ang_vel  # [rad/s]
# The node's default method refines with core/refine.py; until that module exists the plumbing
# tests run the APF-only variant, and the tests of the refinement itself skip.
HAVE_REFINE = importlib.util.find_spec('gnn_rl_nav.core.refine') is not None
PLUMBING_METHOD = 'gnn-rl-apf-lagrangian' if HAVE_REFINE else 'gnn-rl-apf'
needs_refine = pytest.mark.skipif(not HAVE_REFINE, reason='core/refine.py is not there yet')
CMD_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
RELIABLE_10 = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

# The pytest process logs (rclpy) into a temp dir, not ~/.ros.
os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='gnn_rl_nav_roslog_'))


# -- isolation -------------------------------------------------------------------------------
@contextlib.contextmanager
def isolated_domain():
    """Yield a domain id held for the duration of the block (the package's lock files)."""
    with ros_domain(os.getpid() * 7919 + time.monotonic_ns() // 1000) as domain_id:
        yield domain_id


def wait_until(predicate, timeout: float, what: str, poll: float = 0.01):
    """Poll ``predicate`` until it returns a truthy value; AssertionError naming ``what``."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout:.1f} s waiting for {what}')
        time.sleep(poll)


# -- the test process's own ROS --------------------------------------------------------------
def moving(cmd) -> bool:
    """Whether a recorded command ``(arrival, v, w)`` moves the robot."""
    return cmd[1] != 0.0 or cmd[2] != 0.0


def first_zero_after(robot, t: float, timeout: float = 5.0) -> float:
    """
    Return when the first zero command after ``t`` reached ``robot`` (monotonic [s]).

    A stop is then checked as "nothing but zeros from this one on" (the navigator is the one
    writer of ``cmd_vel`` and DDS keeps its order), and its latency as a bound of its own.
    """
    cmd = wait_until(lambda: next((c for c in robot.cmds_since(t) if not moving(c)), None),
                     timeout, f'a zero command to {robot.name}')
    return cmd[0]


def median_period(items, stamped: bool = False) -> float:
    """
    Median time between consecutive messages [s] of recorded ``(arrival time, msg)`` items.

    :param stamped: by the messages' ``header.stamp`` (what the publisher's timer did, whatever
        a stall of this test process did to the arrivals), else by the arrival times.
    """
    if stamped:
        times = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in items]
    else:
        times = [t for t, _ in items]
    gaps = sorted(b - a for a, b in zip(times[:-1], times[1:], strict=True))
    assert gaps, 'fewer than two messages'
    return gaps[len(gaps) // 2]


class Recorder:
    """Every message of one topic with its arrival time (time.monotonic() [s])."""

    def __init__(self, node: Node, msg_type, topic: str, qos, convert=None):
        self._lock = threading.Lock()
        self._items: list[tuple[float, object]] = []
        self._convert = convert
        self.topic = topic
        self.sub = node.create_subscription(msg_type, topic, self._on_msg, qos)

    def _on_msg(self, msg) -> None:
        item = (time.monotonic(), self._convert(msg) if self._convert else msg)
        with self._lock:
            self._items.append(item)

    def items(self, since: float = -math.inf) -> list[tuple[float, object]]:
        with self._lock:
            return [it for it in self._items if it[0] >= since]

    def messages(self, since: float = -math.inf) -> list:
        return [m for _, m in self.items(since)]

    def last(self):
        with self._lock:
            return self._items[-1][1] if self._items else None

    def wait_for(self, predicate=lambda m: True, timeout: float = 10.0, since: float = -math.inf,
                 what: str = ''):
        """Return (arrival time, message) of the first message since ``since`` that matches."""
        def find():
            for t, m in self.items(since):
                if predicate(m):
                    return (t, m)
            return None
        return wait_until(find, timeout, what or f'a matching message on {self.topic}')


class RosSession:
    """An rclpy context of the pytest process on one domain, spun in a background thread."""

    def __init__(self, domain_id: int):
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.context = Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.node = rclpy.create_node('test_probe', context=self.context)
        self.executor.add_node(self.node)
        self._nodes: list[Node] = [self.node]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.02)

    def add(self, node: Node) -> Node:
        self._nodes.append(node)
        self.executor.add_node(node)
        return node

    def record(self, msg_type, topic: str, qos=RELIABLE_10, convert=None) -> Recorder:
        return Recorder(self.node, msg_type, topic, qos, convert)

    def status(self, namespace: str) -> Recorder:
        """Record a navigator's status topic, parsed (and checked) by NavigatorStatus."""
        return self.record(conv.String, f'{namespace}/navigator/status',
                           convert=lambda m: NavigatorStatus.from_json(m.data).to_dict())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        for node in self._nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


class ParamClient:
    """The parameter services of one node (what ``ros2 param set`` uses)."""

    def __init__(self, node: Node, target: str, timeout: float = 20.0):
        self.timeout = timeout
        self._set = node.create_client(SetParameters, f'{target}/set_parameters')
        self._atomic = node.create_client(SetParametersAtomically,
                                          f'{target}/set_parameters_atomically')
        self._get = node.create_client(GetParameters, f'{target}/get_parameters')
        for client in (self._set, self._atomic, self._get):
            wait_until(client.service_is_ready, timeout, f'service {client.srv_name}')

    def _call(self, client, request):
        future = client.call_async(request)
        wait_until(future.done, self.timeout, f'an answer from {client.srv_name}')
        return future.result()

    def set(self, **values) -> list:
        """Set each parameter (one result per parameter, as ``ros2 param set``)."""
        request = SetParameters.Request(parameters=[
            Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        return list(self._call(self._set, request).results)

    def set_atomically(self, **values):
        request = SetParametersAtomically.Request(parameters=[
            Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        return self._call(self._atomic, request).result

    def get(self, *names) -> list:
        response = self._call(self._get, GetParameters.Request(names=list(names)))
        return [parameter_value_to_python(v) for v in response.values]


# -- navigator processes ---------------------------------------------------------------------
class NavigatorProcess(Process):
    """One ``navigator`` process: ``--ros-args -r __ns:=NS --params-file ... -p k:=v ...``."""

    def __init__(self, env: dict, namespace: str, params: dict, work_dir: Path,
                 executable: Path | str = NAVIGATOR, params_file: Path | None = None,
                 extra_env: dict | None = None):
        self.namespace = namespace
        args = [str(executable)] + ros_args(namespace=namespace, params_file=params_file,
                                            params=params)
        super().__init__(namespace.strip('/') or 'root', args, {**env, **(extra_env or {})},
                         work_dir, split_output=True)

    def stop(self, timeout: float = 15.0) -> int:
        """SIGINT, as Ctrl-C in ``ros2 run`` does (once); SIGKILL if it does not end in time."""
        return super().stop(timeout, resend=False)


# -- a world and a Turtlebot3 stand-in -------------------------------------------------------
def box_segments(xmin: float, ymin: float, xmax: float, ymax: float) -> list:
    """Return the four sides of an axis-aligned box [m]."""
    c = [(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)]
    return [(c[i], c[(i + 1) % 4]) for i in range(4)]


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance [m] from point(s) ``p`` (..., 2) to each segment a-b (S, 2): (..., S)."""
    p = np.asarray(p, dtype=np.float64)[..., None, :]
    ab = b - a
    t = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


class World:
    """Static wall segments plus the discs of the robots standing in it (thread-safe)."""

    def __init__(self, segments: list):
        seg = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
        self.a, self.b = seg[:, 0], seg[:, 1]
        self._lock = threading.Lock()
        self._robots: dict[str, np.ndarray] = {}

    @classmethod
    def room(cls, half: float = 3.0, extra: tuple = ()) -> 'World':
        """Build a square room of side 2*half [m] centred on the origin, plus extra segments."""
        return cls(box_segments(-half, -half, half, half) + list(extra))

    def set_robot(self, name: str, pose) -> None:
        with self._lock:
            self._robots[name] = np.array(pose[:2], dtype=np.float64)

    def others(self, name: str) -> np.ndarray:
        with self._lock:
            pts = [p for n, p in self._robots.items() if n != name]
        return np.array(pts, dtype=np.float64).reshape(-1, 2)

    def wall_clearance(self, xy) -> float:
        """Distance [m] from a point to the nearest wall segment."""
        return float(point_segment_distance(xy, self.a, self.b).min())

    def ray_cast(self, origin, angles: np.ndarray, exclude: str) -> np.ndarray:
        """Range [m] of each ray to the first wall or other robot (inf when none)."""
        o = np.asarray(origin, dtype=np.float64)
        d = np.stack((np.cos(angles), np.sin(angles)), -1)  # (K, 2)
        e = self.b - self.a  # (S, 2)
        ao = self.a - o  # (S, 2)
        denom = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]  # (K, S)
        with np.errstate(divide='ignore', invalid='ignore'):
            t = (ao[None, :, 0] * e[None, :, 1] - ao[None, :, 1] * e[None, :, 0]) / denom
            u = (ao[None, :, 0] * d[:, None, 1] - ao[None, :, 1] * d[:, None, 0]) / denom
        hit = (np.abs(denom) > 1e-12) & (t >= 0) & (u >= 0) & (u <= 1)
        ranges = np.where(hit, t, np.inf).min(axis=1)
        discs = self.others(exclude)
        if len(discs):
            co = discs - o  # (D, 2)
            proj = d @ co.T  # (K, D)
            disc = proj ** 2 - ((co ** 2).sum(-1) - ROBOT_RADIUS ** 2)[None]
            with np.errstate(invalid='ignore'):
                t_disc = proj - np.sqrt(disc)
            t_disc = np.where((disc >= 0) & (t_disc >= 0), t_disc, np.inf)
            ranges = np.minimum(ranges, t_disc.min(axis=1))
        return ranges


@dataclass
class Trace:
    """What happened to a stand-in: poses over time, clearances, collision."""

    times: list = field(default_factory=list)
    poses: list = field(default_factory=list)
    min_wall_clearance: float = math.inf  # [m] centre to wall
    collided: bool = False
    collision_reason: str = ''


class Tb3StandIn(Node):
    """
    A Turtlebot3 burger in a :class:`World`: LDS-01 scans, odometry, cmd_vel in.

    The robot keeps its last command (as the real one does) and integrates it as a unicycle
    within the burger's limits; touching a wall or another robot freezes it and is recorded.
    """

    def __init__(self, context: Context, world: World, namespace: str, start_pose,
                 stamped: bool = True, scan_hz: float = 5.0, odom_hz: float = 20.0,
                 physics_hz: float = 50.0, drive: bool = True,
                 scan_mount: tuple[float, float, float] = (0.0, 0.0, 0.0)):
        super().__init__('tb3_stand_in', namespace=namespace, context=context)
        self.scan_mount = scan_mount  # [m, m, rad] where its LiDAR sits in its base frame
        self.world = world
        self.name = namespace.strip('/')
        self.start = tuple(float(v) for v in start_pose)
        self._lock = threading.Lock()
        self._pose = np.array(self.start, dtype=np.float64)  # world frame
        self._cmd = (0.0, 0.0)
        self._vel = (0.0, 0.0)
        self.drive = drive
        self.scan_enabled = True
        self.odom_enabled = True
        self.cmds: list[tuple[float, float, float]] = []  # (arrival time, v, w)
        self.scans_sent: list[float] = []  # publish times
        self.trace = Trace()
        self._angles = np.arange(360) * (2.0 * math.pi / 360)
        world.set_robot(self.name, self._pose)
        msg_type = TwistStamped if stamped else Twist
        self.create_subscription(msg_type, 'cmd_vel', self._on_cmd, CMD_QOS)
        self._scan_pub = self.create_publisher(LaserScan, 'scan', qos_profile_sensor_data)
        self._odom_pub = self.create_publisher(Odometry, 'odom', RELIABLE_10)
        # Volatile, as RViz's "2D Goal Pose": it cannot match the navigator's latched reader
        # (expected, the navigator's volatile reader takes it), so do not warn about that.
        self.goal_pub = self.create_publisher(
            PoseStamped, 'goal_pose', 1,
            event_callbacks=PublisherEventCallbacks(incompatible_qos=lambda _: None))
        self._last_step = time.monotonic()
        self.create_timer(1.0 / physics_hz, self._step)
        self.create_timer(1.0 / scan_hz, self._publish_scan)
        self.create_timer(1.0 / odom_hz, self._publish_odom)

    # -- state ------------------------------------------------------------------------------
    @property
    def pose(self) -> np.ndarray:
        with self._lock:
            return self._pose.copy()

    def last_cmd(self) -> tuple[float, float]:
        with self._lock:
            return self._cmd

    def cmds_since(self, t: float) -> list[tuple[float, float, float]]:
        with self._lock:
            return [c for c in self.cmds if c[0] >= t]

    def send_goal(self, x: float, y: float, frame: str = 'map', timeout: float = 10.0) -> None:
        """Publish a goal once, as RViz's "2D Goal Pose" does (volatile), once a reader matched."""
        wait_until(lambda: self.goal_pub.get_subscription_count() > 0, timeout,
                   f'a goal_pose subscriber for {self.name}')
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.pose.position.x = float(x)
        msg.pose.position.y = float(y)
        msg.pose.orientation.w = 1.0
        self.goal_pub.publish(msg)

    # -- callbacks --------------------------------------------------------------------------
    def _on_cmd(self, msg) -> None:
        v, w = conv.twist_from_msg(msg)
        with self._lock:
            self._cmd = (v, w)
            self.cmds.append((time.monotonic(), v, w))

    def _step(self) -> None:
        now = time.monotonic()
        dt = min(now - self._last_step, 0.1)
        self._last_step = now
        with self._lock:
            if self.trace.collided or not self.drive:
                self._vel = (0.0, 0.0)
                return
            v = float(np.clip(self._cmd[0], -MAX_LIN_VEL, MAX_LIN_VEL))
            w = float(np.clip(self._cmd[1], -MAX_ANG_VEL, MAX_ANG_VEL))
            x, y, yaw = self._pose
            if abs(w) > 1e-6:
                x += v / w * (math.sin(yaw + w * dt) - math.sin(yaw))
                y -= v / w * (math.cos(yaw + w * dt) - math.cos(yaw))
            else:
                x += v * dt * math.cos(yaw)
                y += v * dt * math.sin(yaw)
            self._pose = np.array((x, y, math.remainder(yaw + w * dt, 2 * math.pi)))
            self._vel = (v, w)
            pose = self._pose.copy()
        self.world.set_robot(self.name, pose)
        clearance = self.world.wall_clearance(pose[:2])
        others = self.world.others(self.name)
        robot_gap = (np.linalg.norm(others - pose[:2], axis=1).min() if len(others)
                     else math.inf)
        with self._lock:
            self.trace.times.append(now)
            self.trace.poses.append(pose)
            self.trace.min_wall_clearance = min(self.trace.min_wall_clearance, clearance)
            if clearance < ROBOT_RADIUS:
                self.trace.collided = True
                self.trace.collision_reason = f'wall at {clearance:.3f} m from the centre'
            elif robot_gap < 2 * ROBOT_RADIUS:
                self.trace.collided = True
                self.trace.collision_reason = f'robot at {robot_gap:.3f} m centre to centre'

    def _publish_scan(self) -> None:
        if not self.scan_enabled:
            return
        pose = self.pose
        mx, my, myaw = self.scan_mount
        c, s = math.cos(pose[2]), math.sin(pose[2])
        origin = pose[:2] + np.array((c * mx - s * my, s * mx + c * my))
        ranges = self.world.ray_cast(origin, self._angles + pose[2] + myaw, exclude=self.name)
        ranges = np.where((ranges >= 0.12) & (ranges <= 3.5), ranges, 0.0)  # LDS-01: 0 = none
        msg = LaserScan()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = 'base_scan'
        # hls_lfcd_lds_driver: angle_max is 2*pi with 360 readings
        msg.angle_min, msg.angle_max = 0.0, 2.0 * math.pi
        msg.angle_increment = 2.0 * math.pi / 360
        msg.time_increment = 0.0
        msg.scan_time = 0.2
        msg.range_min, msg.range_max = 0.12, 3.5
        msg.ranges = ranges.astype(np.float32).tolist()
        msg.intensities = [0.0] * 360
        self.scans_sent.append(time.monotonic())
        self._scan_pub.publish(msg)

    def publish_raw_scan(self, msg: LaserScan) -> None:
        self._scan_pub.publish(msg)

    def publish_raw_odom(self, msg: Odometry) -> None:
        self._odom_pub.publish(msg)

    def _publish_odom(self) -> None:
        if not self.odom_enabled:
            return
        with self._lock:
            pose = self._pose.copy()
            v, w = self._vel
        # The odom frame starts at the start pose: odom pose = start^-1 ∘ world pose.
        sx, sy, syaw = self.start
        c, s = math.cos(syaw), math.sin(syaw)
        dx, dy = pose[0] - sx, pose[1] - sy
        msg = Odometry()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = 'odom'
        msg.child_frame_id = 'base_footprint'
        msg.pose.pose.position.x = c * dx + s * dy
        msg.pose.pose.position.y = -s * dx + c * dy
        msg.pose.pose.orientation = conv.quaternion_from_yaw(pose[2] - syaw)
        msg.twist.twist.linear.x = v
        msg.twist.twist.angular.z = w
        self._odom_pub.publish(msg)


# -- one test's ROS (the ``ros`` fixture of conftest.py) -------------------------------------
class Ros:
    """One test's isolated ROS: its domain, the pytest process's session, its processes."""

    def __init__(self, domain_id: int, work_dir: Path):
        self.domain_id = domain_id
        self.work_dir = work_dir
        log_dir = work_dir / 'ros_log'
        log_dir.mkdir(exist_ok=True)
        self.env = ros_env(domain_id, log_dir)
        self.session = RosSession(domain_id)
        self._sessions = [self.session]
        self.processes: list[NavigatorProcess] = []

    def new_session(self) -> RosSession:
        """Another participant (one participant cannot use two types on one topic)."""
        session = RosSession(self.domain_id)
        self._sessions.append(session)
        return session

    def navigator(self, namespace: str, params: dict, **kwargs) -> NavigatorProcess:
        proc = NavigatorProcess(self.env, namespace, params, self.work_dir, **kwargs)
        self.processes.append(proc)
        return proc

    def stand_in(self, world: World, namespace: str, start_pose, **kwargs) -> Tb3StandIn:
        return self.session.add(Tb3StandIn(self.session.context, world, namespace, start_pose,
                                           **kwargs))

    def close(self) -> None:
        for proc in self.processes:
            rc = proc.stop()
            print(f'--- {proc.namespace} navigator (rc {rc}): {" ".join(proc.args)}')
            print(proc.output()[-4000:])
        for session in self._sessions:
            session.close()


def start_robots(ros: Ros, policy, robots: dict, timeout: float = 120.0, **params) -> dict:
    """
    Start stand-ins and navigators for ``robots`` (namespace -> (world, start pose, kwargs)).

    ``kwargs`` go to the stand-in, except ``params``: extra navigator parameters of that robot
    (``params`` here: of every robot). A ``None`` world starts no stand-in.

    :return: namespace -> (stand-in, process, status recorder), once every status is up.
    """
    out = {}
    for ns, (world, pose, kwargs) in robots.items():
        kwargs = dict(kwargs)
        extra = kwargs.pop('params', {})
        robot = ros.stand_in(world, ns, pose, **kwargs) if world is not None else None
        status = ros.session.status(ns)
        p = {'method': PLUMBING_METHOD, 'policy': str(policy), 'initial_pose': list(pose),
             **params, **extra}
        out[ns] = (robot, ros.navigator(ns, p), status)
    for ns, (_, proc, status) in out.items():
        wait_until(lambda s=status, p=proc: s.last() is not None or not p.alive(),
                   timeout, f'the first status of {ns}')
        assert proc.alive(), proc.output()
    return out
