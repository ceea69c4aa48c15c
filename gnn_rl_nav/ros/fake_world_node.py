"""
The ``fake_robot`` node in ``sim`` mode: a simulated Turtlebot3 fleet over DDS, without Gazebo.

``ros2 run gnn_rl_nav fake_robot --ros-args -p mode:=sim -p world:=circle4 -p send_goals:=true``

One process hosts a whole fleet in a world file (``config/worlds/*.yaml``, see
:mod:`gnn_rl_nav.sim.world_file`) and integrates each robot's ``cmd_vel`` with the simulator's
unicycle kinematics (:class:`gnn_rl_nav.sim.world.BatchedWorld`, one world of N robots, stepped
in wall-clock time). Each robot ``tb3_i`` has its own topics: ``/tb3_i/cmd_vel`` in
(TwistStamped, or Twist when ``cmd_vel_stamped`` is false; a command holds for
``cmd_timeout_s``, 0.5 s by default, then the robot stops, so a navigator that dies does not
leave its robot driving; ``cmd_timeout_s:=0.0`` holds the last command forever, as a bare
Turtlebot3 does), ``/tb3_i/odom`` out (Odometry in the robot's odom frame, whose origin is its
start pose, reliable, 20 Hz) and ``/tb3_i/scan`` out (LDS-01 style LaserScan: 360 beams from 0
to 2 pi, 0.0 where nothing returns, best effort, 5 Hz), ray-cast against the walls, the
obstacles and the other robots. Robots' scans are staggered over the scan period
(unsynchronised lidars), and a robot's scan goes out one physics step after an odometry message,
so a navigator ticking on the scan sees a well-defined pose. With ``send_goals`` (at start, or
set live) it publishes each robot's goal on ``/tb3_i/goal_pose`` (transient local, depth 1); it
also takes goals that others publish there. It reports on ``/fake_world/status``
(std_msgs/String, JSON, ``status_rate_hz`` and at every event): each robot's world pose, goal,
state (``active`` / ``reached`` / ``collided``), path length, arrival or collision time and what
it hit, and ``done`` once every robot with a goal has arrived (within ``goal_tolerance`` and
commanded to stop) or collided. A collided robot stops and stays where it is (Eq. 6 of the
paper, as in training).

Simulated time: with ``publish_clock`` the world keeps its own clock, starting at 0, publishes it
on ``/clock`` every physics step and stamps everything with it (the navigators then run with
``use_sim_time``); ``time_scale`` runs that clock at a factor of real time (0.3: a slow
simulator, 2.0: twice as fast), as a Gazebo with its real-time factor does.

Parameters: :data:`PARAMETERS` (the names of the single-table node before the split, without
their ``sim:`` prefix in the descriptions; ``cmd_timeout_s`` now defaults to 0.5 s, it was 0).
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass
import math
import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from gnn_rl_nav.core.observation import check_mount, NO_MOUNT
from gnn_rl_nav.core.robot import BURGER, GOAL_TOLERANCE, ROBOT_MODELS, robot_spec, RobotSpec
from gnn_rl_nav.core.status import WorldRobot, WorldStatus
from gnn_rl_nav.ros import conversions as conv
from gnn_rl_nav.ros.fake_common import FakeRobotNode
from gnn_rl_nav.ros.params import ParamSpec
from gnn_rl_nav.ros.qos import (
    CLOCK_QOS,
    CMD_QOS,
    GOAL_LATCHED_QOS,
    GOAL_VOLATILE_QOS,
    ODOM_QOS,
    SCAN_QOS,
    STATUS_QOS,
)
from gnn_rl_nav.sim.world_file import load_world

STATUS_TOPIC = '/fake_world/status'
CMD_TIMEOUT_S = 0.5  # [s] a command older than this is replaced by zero (5 navigator ticks)
# The simulated fleet's many endpoints go without rclpy's default event handlers (one waitable
# each, rebuilt into every wait set: most of the node's CPU with 10 robots); a node on the
# other end of a QoS mismatch still reports it.
QUIET_PUB = PublisherEventCallbacks(use_default_callbacks=False)
QUIET_SUB = SubscriptionEventCallbacks(use_default_callbacks=False)

STOPPED = 1e-3  # [m/s], [rad/s] a command this small is a stop
MAX_STEP_S = 0.1  # [s] longest physics step (a stalled process slows the world down)
LDS01_RANGE = (0.12, 3.5)  # [m] LDS-01 range_min, range_max

PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec('world', 'circle4', 'world file, or the name of one in config/worlds/'),
    ParamSpec('robots', 0, "robot count (a scenario world); 0 = the world's", 0, 64),
    ParamSpec('seed', -1, "scenario seed; -1 = the world's", -1, 2 ** 31 - 1),
    ParamSpec('robot_model', 'burger',
              'the simulated Turtlebot3: body radius and hard speed limits of every robot',
              choices=tuple(ROBOT_MODELS)),
    ParamSpec('cmd_vel_stamped', True,
              'read cmd_vel as geometry_msgs/TwistStamped (Jazzy Turtlebot3); false: Twist'),
    ParamSpec('cmd_timeout_s', CMD_TIMEOUT_S,
              'a command older than this is replaced by zero [s]; 0 = it holds forever',
              0.0, 60.0),
    ParamSpec('scan_rate_hz', 5.0, 'LaserScan rate per robot [Hz] (LDS-01: 5)', 0.5, 50.0),
    ParamSpec('scan_beams', 360, 'beams per scan over 360 degrees [-] (LDS-01: 360)',
              8, 4096),
    ParamSpec('scan_noise_std', 0.0, 'Gaussian range noise on returns [m]', 0.0, 0.5),
    ParamSpec('scan_mount', [0.0, 0.0, 0.0],
              "where each robot's LiDAR sits in its base frame [x [m], y [m], yaw [rad]], its "
              "scans cast from there (a Turtlebot3 burger's [-0.032, 0.0, 0.0]); tell the "
              'navigators the same scan_mount'),
    ParamSpec('scan_stagger', True, "spread the robots' scans over the scan period"),
    ParamSpec('odom_rate_hz', 20.0, 'odometry rate per robot [Hz]', 1.0, 200.0),
    ParamSpec('physics_rate_hz', 60.0, 'integration rate of the kinematics [Hz]',
              5.0, 1000.0),
    ParamSpec('status_rate_hz', 10.0, '/fake_world/status rate [Hz]', 0.1, 100.0),
    ParamSpec('send_goals', False,
              "publish every robot's goal (latched) now; settable live to start a run"),
    ParamSpec('goal_tolerance', GOAL_TOLERANCE,
              'a robot within this of its goal [m] and told to stop has arrived', 0.01, 5.0),
    ParamSpec('world_frame', 'map', 'frame of the goals and of the world poses'),
    ParamSpec('status_topic', STATUS_TOPIC, 'topic of the world status (JSON)'),
    ParamSpec('publish_clock', False,
              'run on a simulated clock from 0 and publish it on /clock (for use_sim_time)'),
    ParamSpec('time_scale', 1.0,
              'speed of the simulated clock against real time [-] (needs publish_clock)',
              0.05, 10.0),
)
LIVE = ('send_goals',)  # the parameters that may change while running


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
    publish_clock: bool = False
    time_scale: float = 1.0  # [-] simulated seconds per real second
    robot: RobotSpec = BURGER  # the simulated model (robot_model)
    scan_mount: tuple[float, float, float] = NO_MOUNT  # [m, m, rad] LiDAR in the base frame


def sim_settings(values: dict) -> SimSettings:
    """
    Build and validate the sim settings from the parameter values.

    :raises ValueError: naming the value that is wrong.
    """
    for name in ('scan_rate_hz', 'odom_rate_hz', 'physics_rate_hz', 'status_rate_hz',
                 'goal_tolerance'):
        if not (math.isfinite(values[name]) and values[name] > 0):
            raise ValueError(f'{name} must be > 0, got {values[name]}')
    scale = float(values['time_scale'])
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f'time_scale must be > 0, got {scale}')
    if scale != 1.0 and not values['publish_clock']:
        raise ValueError(f'time_scale {scale:g} needs publish_clock:=true (the navigators '
                         'must follow the simulated clock)')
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
        world_frame=values['world_frame'] or 'map', status_topic=values['status_topic'],
        publish_clock=bool(values['publish_clock']), time_scale=scale,
        robot=robot_spec(values['robot_model']),
        scan_mount=check_mount(values['scan_mount'], robot_spec(values['robot_model']).radius))


def odom_pose(start: tuple[float, float, float], pose) -> tuple[float, float, float]:
    """World pose -> pose in the odom frame that starts at ``start``: ``start^-1 ∘ pose``."""
    c, s = math.cos(start[2]), math.sin(start[2])
    dx, dy = pose[0] - start[0], pose[1] - start[1]
    return (c * dx + s * dy, -s * dx + c * dy, math.remainder(pose[2] - start[2], 2 * math.pi))


def _r(x: float, digits: int = 4) -> float | None:
    return round(float(x), digits) if math.isfinite(x) else None


# -- the fleet -----------------------------------------------------------------------------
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
        # The world file first: a wrong name fails before the simulator (torch) is imported.
        self.world_spec = load_world(s.world, s.robots, s.seed)
        import torch

        from gnn_rl_nav.sim.world import BatchedWorld, LidarSpec

        self._torch = torch
        torch.set_num_threads(1)
        self.node = node
        self.s = s
        self.finished = False
        self.exit_code = 0
        spec = self.world_spec
        self.robot_spec = s.robot
        lidar = LidarSpec(beams=s.scan_beams, range_min=LDS01_RANGE[0], range_max=LDS01_RANGE[1],
                          noise_std=s.scan_noise_std, no_return=0.0)
        self.world = BatchedWorld(spec.scenario(), robot=self.robot_spec, lidar=lidar,
                                  dt=1.0 / s.physics_rate_hz, seed=0)
        self.world.lidar_mount = s.scan_mount
        self.robots = [Robot(n, st, g) for n, st, g in
                       zip(spec.names, spec.starts, spec.goals, strict=True)]
        # The world's clock [s]: the steady one, or a simulated one from 0 (publish_clock).
        self._wall_last = time.monotonic()
        self._sim_t = 0.0
        self._clock_pub = node.create_publisher(ClockMsg, '/clock', CLOCK_QOS) \
            if s.publish_clock else None
        self.t0 = self.now()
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
        node.create_timer(physics_period / s.time_scale, self._step, clock=steady)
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
        robot.cmd, robot.cmd_time = (v, w), self.now()

    def _on_goal(self, robot: Robot, msg: PoseStamped) -> None:
        goal = (float(msg.pose.position.x), float(msg.pose.position.y))
        frame = msg.header.frame_id.lstrip('/')
        if not all(map(math.isfinite, goal)) or frame and frame != self.s.world_frame:
            self.node.get_logger().warning(
                f'{robot.name}: goal ignored (frame {msg.header.frame_id!r}, expected '
                f'{self.s.world_frame!r}, or not finite)', throttle_duration_sec=5.0)
            return
        if self.goals_sent_t is None:  # goals from elsewhere (RViz, a script) start the run too
            self.goals_sent_t = self.now() - self.t0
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
        stamp = self.stamp()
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
        self.goals_sent_t = self.now() - self.t0
        self._events.append('goals sent')
        self.node.get_logger().info(f'goals sent at t = {self.goals_sent_t:.2f} s')
        self._publish_status()

    # -- the world's clock ---------------------------------------------------------------------
    def now(self) -> float:
        """Return the world's time [s]: steady, or simulated (``publish_clock``)."""
        return self._sim_t if self._clock_pub is not None else time.monotonic()

    def stamp(self) -> Time:
        """Return a header stamp of the world's time (without publish_clock: the node's)."""
        if self._clock_pub is None:
            return self.node.get_clock().now().to_msg()
        sec, nsec = divmod(int(round(self._sim_t * 1e9)), 1_000_000_000)
        return Time(sec=sec, nanosec=nsec)

    def _advance_clock(self) -> None:
        """Move the simulated clock on by the real time since the last step x time_scale."""
        wall = time.monotonic()
        if self._clock_pub is not None:
            self._sim_t += min((wall - self._wall_last) * self.s.time_scale, MAX_STEP_S)
            self._clock_pub.publish(ClockMsg(clock=self.stamp()))
        self._wall_last = wall

    # -- physics -------------------------------------------------------------------------------
    def _step(self) -> None:
        torch = self._torch
        self._advance_clock()
        now = self.now()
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
            stamp = stamp or self.stamp()
            x, y, yaw = odom_pose(r.start, pose[i])
            msg = Odometry()
            msg.header.stamp = stamp
            msg.header.frame_id = f'{r.name}/odom'
            msg.child_frame_id = f'{r.name}/base_footprint'
            msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
            msg.pose.pose.orientation = conv.quaternion_from_yaw(yaw)
            msg.twist.twist.linear.x, msg.twist.twist.angular.z = vel[i]
            r.odom_pub.publish(msg)
            r.odom_step = self._step_count
            r.next_odom += odom_period * max(1, math.ceil((now - r.next_odom) / odom_period))
        due = [i for i, r in enumerate(self.robots)
               if now >= r.next_scan and r.odom_step < self._step_count]
        if not due:
            return
        stamp = stamp or self.stamp()
        ranges = self.world.scan()[0].numpy().astype('float32')
        for i in due:
            r = self.robots[i]
            msg = r.scan_msg
            msg.header.stamp = stamp
            msg.ranges = array('f', ranges[i].tobytes())
            r.scan_pub.publish(msg)
            r.next_scan += scan_period * max(1, math.ceil((now - r.next_scan) / scan_period))

    def status(self) -> WorldStatus:
        """Return the world status (what ``/fake_world/status`` carries)."""
        w = self.world
        pose = w.pose[0].tolist()
        length = w.path_length[0].tolist()
        robots = []
        for i, r in enumerate(self.robots):
            robots.append(WorldRobot(
                name=r.name, pose=[_r(v) for v in pose[i]],
                goal=None if r.goal is None else [_r(v) for v in r.goal],
                goal_distance=None if r.goal is None else _r(math.hypot(
                    pose[i][0] - r.goal[0], pose[i][1] - r.goal[1])),
                state=r.state, path_length=_r(length[i]),
                reached_t=None if r.reached_t is None else _r(r.reached_t, 3),
                collided_t=None if r.collided_t is None else _r(r.collided_t, 3),
                collision=r.collision, min_clearance=_r(r.min_clearance),
                cmd=[_r(v) for v in r.cmd]))
        with_goal = [r for r in self.robots if r.goal is not None]
        return WorldStatus(
            world=self.world_spec.name, t=_r(self.now() - self.t0, 3),
            goals_sent_t=None if self.goals_sent_t is None else _r(self.goals_sent_t, 3),
            robots=robots, reached=sum(r.state == 'reached' for r in self.robots),
            collided=sum(r.state == 'collided' for r in self.robots),
            min_separation=_r(self.min_separation),
            done=bool(with_goal) and self.goals_sent_t is not None
            and all(r.state != 'active' for r in with_goal),
            events=list(self._events))

    def _publish_status(self) -> None:
        self._status_pub.publish(String(data=self.status().to_json()))
        self._events.clear()


class SimNode(FakeRobotNode):
    """The sim node: its parameters, then a :class:`SimEngine` running the fleet."""

    mode = 'sim'

    def __init__(self) -> None:
        super().__init__(PARAMETERS, LIVE)
        self.engine = SimEngine(self, sim_settings(self.values))
