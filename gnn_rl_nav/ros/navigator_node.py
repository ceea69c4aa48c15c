"""
The ``navigator`` node: one per Turtlebot3, decentralized; the fleet meets on ``/fleet/states``.

``ros2 run gnn_rl_nav navigator --ros-args -r __ns:=/tb3_0 --params-file navigator.yaml
-p initial_pose:=[0.0,0.0,0.0]``

Topics (relative, so the namespace moves them all, except the shared fleet topic):

* in: ``scan`` (LaserScan, sensor-data QoS), ``odom`` (Odometry, sensor-data QoS), ``goal_pose``
  (PoseStamped in the world frame; a transient-local subscription for latched goals and a
  volatile one for RViz's "2D Goal Pose": a transient-local reader does not match a volatile
  writer), ``/fleet/states`` (Odometry, see :mod:`gnn_rl_nav.ros.conversions`);
* out: ``cmd_vel`` (TwistStamped, or Twist when ``cmd_vel_stamped`` is false), ``plan``
  (Path in the world frame), ``navigator/status`` (String, JSON, every tick: ``state`` idle /
  navigating / reached / stopped, ``reason``, ``tick_ms`` and ``tick_ms_max`` [ms],
  ``overruns`` (ticks longer than the period), ``bad_messages`` per topic, ``fleet`` (robots
  heard), ``stamp`` (header stamp of this tick's cmd_vel and plan), ``scan_stamp`` (newest
  scan used), ``policy``, and while driving ``cmd``, ``k_rep``, ``core_ms``, ...),
  ``/fleet/states`` (this robot's world-frame state, every tick while odometry is fresh).

A timer at ``control_rate_hz`` runs the tick; with ``tick_on_scan`` a new scan runs it at once
(and re-phases the timer), so a command answers a scan within one compute time rather than
up to one control period later. Callbacks convert and store; the tick calls the core
(:class:`gnn_rl_nav.core.navigator.Navigator`) and publishes.

Safety: no command while there is no goal; zero velocity, repeated every tick, while the scan or
odometry is missing, invalid or older than ``sensor_timeout_s`` (a watchdog per sensor runs the
tick when its reading expires, so the zero goes out then, not up to a control period later);
zero on arrival and at shutdown (SIGINT / SIGTERM); a refinement that cannot keep ``d_safe``
turns the robot in place (the core's decision). Bad messages are counted and logged
(throttled), never raised. Timers run on the steady clock.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from pathlib import Path
import signal
import sys
import time

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.msg import (
    SetParametersResult,
)
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String
import torch

from gnn_rl_nav.core.follower import FollowerSettings
from gnn_rl_nav.core.navigator import (
    AT_GOAL,
    default_policy_file,
    INVALID_INPUT,
    K_REP_MODES,
    METHODS,
    Navigator,
    NavigatorSettings,
    REFINE_FAILED_STOP,
    REFINE_SOLVERS,
)
from gnn_rl_nav.core.observation import build_observation, ObservationSpec, ScanStack
from gnn_rl_nav.core.policy import GnnPolicy, PolicyFileError
from gnn_rl_nav.core.status import NavigatorStatus
from gnn_rl_nav.ros import conversions as conv
from gnn_rl_nav.ros.params import describe, ParamSpec
from gnn_rl_nav.ros.qos import (
    CMD_QOS,
    FLEET_PUB_QOS,
    FLEET_SUB_QOS,
    GOAL_LATCHED_QOS,
    GOAL_VOLATILE_QOS,
    PLAN_QOS,
    SENSOR_QOS,
    STATUS_QOS,
)

NODE_NAME = 'navigator'
FLEET_TOPIC = '/fleet/states'
BASE_FRAME = 'base_footprint'

WATCHDOG_SLACK_S = 0.002  # [s] a watchdog fires this much after its reading expired
SPIN_WAKE_S = 0.1  # [s] longest wait of the spin loop (a stop request is seen within it)
LOG_THROTTLE_S = 5.0  # [s] between two warnings about the same kind of bad message
GOAL_DUPLICATE_S = 1.0  # [s] the same goal message arriving on both goal subscriptions


_NAV = NavigatorSettings()
_FOL = FollowerSettings()
PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec('method', _NAV.method, 'pipeline variant', choices=METHODS),
    ParamSpec('policy', '', "policy file; '' = the shipped one for the method"),
    ParamSpec('k_rep_mode', _NAV.k_rep_mode,
              "APF coefficient source: 'policy' uses the policy's k_rep, 'scale' multiplies it "
              "by k_rep, 'fixed' replaces it by k_rep", choices=K_REP_MODES),
    ParamSpec('k_rep', _NAV.k_rep,
              'APF coefficient: factor [-] (k_rep_mode scale) or coefficient [m^3] (fixed)',
              0.0, 100.0),
    ParamSpec('r_safe', _NAV.r_safe, 'APF safety radius R_safe (Eq. 9) [m]', 0.0, 5.0),
    ParamSpec('d_safe', _NAV.d_safe,
              'clearance every refined path segment keeps from scan points and neighbours '
              '(Eq. 12) [m], > 0', 0.0, 2.0),
    ParamSpec('refine_solver', _NAV.refine_solver, 'refinement backend', choices=REFINE_SOLVERS),
    ParamSpec('max_lin_vel', _FOL.max_lin_vel, 'largest forward speed [m/s], > 0', 0.0, 2.0),
    ParamSpec('max_ang_vel', _FOL.max_ang_vel, 'largest turn rate [rad/s], > 0', 0.0, 10.0),
    ParamSpec('robot_radius', _NAV.robot_radius,
              'robot radius R_s [m]; neighbours are discs of this radius', 0.0, 2.0),
    ParamSpec('goal_tolerance', _NAV.goal_tolerance, 'arrival radius [m], > 0', 0.0, 5.0),
    ParamSpec('control_rate_hz', 10.0, 'tick rate of the control loop [Hz]', 1.0, 100.0),
    ParamSpec('tick_on_scan', True,
              'also run the tick as soon as a scan arrives (lowest scan-to-command latency)'),
    ParamSpec('sensor_timeout_s', 0.5, 'scan or odometry older than this stops the robot [s]',
              0.0, 10.0),
    ParamSpec('comm_radius', ObservationSpec().comm_radius,
              'neighbours farther than this are left out [m]', 0.0, 50.0),
    ParamSpec('max_neighbours', ObservationSpec().max_neighbours,
              'K, the most neighbours the policy sees [-]', 0, 64),
    ParamSpec('fleet_timeout_s', 1.0, 'fleet states older than this are dropped [s]',
              0.0, 60.0),
    ParamSpec('initial_pose', [0.0, 0.0, 0.0],
              'where the odom frame starts in the world frame: [x [m], y [m], yaw [rad]]'),
    ParamSpec('robot_name', '',
              "name on /fleet/states; '' = the namespace without '/' (else the node name)"),
    ParamSpec('world_frame', 'map', 'shared world frame of goals, plan and fleet states'),
    ParamSpec('cmd_vel_stamped', True,
              'publish geometry_msgs/TwistStamped (Turtlebot3 on Jazzy); false: Twist'),
)
PARAMETER_NAMES = tuple(p.name for p in PARAMETERS)


@dataclass(frozen=True)
class NodeSettings:
    """Everything the parameters decide; built (and validated) from their values at once."""

    navigator: NavigatorSettings
    policy: str  # as given; '' = the shipped one
    control_rate_hz: float  # [Hz]
    tick_on_scan: bool
    sensor_timeout_s: float  # [s]
    comm_radius: float  # [m]
    max_neighbours: int
    fleet_timeout_s: float  # [s]
    initial_pose: tuple[float, float, float]  # [m, m, rad]
    robot_name: str
    world_frame: str
    cmd_vel_stamped: bool

    @property
    def period(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate_hz



def settings_from_values(values: dict, default_name: str) -> NodeSettings:
    """
    Build and validate the settings from parameter values.

    :param values: parameter name -> value, for every name of :data:`PARAMETERS`.
    :param default_name: the robot name to use when ``robot_name`` is ''.
    :raises ValueError: saying which value is wrong and why.
    """
    follower = FollowerSettings(max_lin_vel=values['max_lin_vel'],
                                max_ang_vel=values['max_ang_vel'])
    nav = NavigatorSettings(
        method=values['method'], k_rep_mode=values['k_rep_mode'], k_rep=values['k_rep'],
        r_safe=values['r_safe'], d_safe=values['d_safe'],
        refine_solver=values['refine_solver'], robot_radius=values['robot_radius'],
        goal_tolerance=values['goal_tolerance'], follower=follower)
    rate = float(values['control_rate_hz'])
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f'control_rate_hz must be > 0 [Hz], got {rate}')
    timeout = float(values['sensor_timeout_s'])
    if not (math.isfinite(timeout) and timeout > 0):
        raise ValueError(f'sensor_timeout_s must be > 0 [s], got {timeout}')
    fleet_timeout = float(values['fleet_timeout_s'])
    if not fleet_timeout > 0:
        raise ValueError(f'fleet_timeout_s must be > 0 [s], got {fleet_timeout}')
    pose = tuple(float(v) for v in values['initial_pose'])
    if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
        raise ValueError(f'initial_pose must be 3 finite numbers [x, y, yaw], got {list(pose)}')
    name = values['robot_name'].strip('/') or default_name
    if not name:
        raise ValueError('robot_name is empty and the node has no namespace to take it from')
    world_frame = values['world_frame'].strip()
    if not world_frame:
        raise ValueError('world_frame must not be empty')
    # ObservationSpec checks comm_radius and max_neighbours.
    ObservationSpec(comm_radius=values['comm_radius'], max_neighbours=values['max_neighbours'])
    return NodeSettings(
        navigator=nav, policy=values['policy'].strip(), control_rate_hz=rate,
        tick_on_scan=bool(values['tick_on_scan']), sensor_timeout_s=timeout,
        comm_radius=float(values['comm_radius']), max_neighbours=int(values['max_neighbours']),
        fleet_timeout_s=fleet_timeout, initial_pose=pose, robot_name=name,
        world_frame=world_frame, cmd_vel_stamped=bool(values['cmd_vel_stamped']))


def resolve_policy_file(policy: str, method: str) -> Path:
    """
    Return the policy file a setting names: the given path, or the shipped one.

    :raises PolicyFileError: when the shipped policy cannot be found (the message names it).
    """
    if policy:
        return Path(policy).expanduser()
    from gnn_rl_nav.resources import policy_path

    name = default_policy_file(method)
    try:
        return policy_path(name)
    except FileNotFoundError as exc:
        raise PolicyFileError(f'shipped policy file {name} not found: {exc}') from exc


@dataclass(frozen=True)
class Pipeline:
    """What a tick uses, swapped as one object when a parameter change is accepted."""

    settings: NodeSettings
    policy_file: Path
    spec: ObservationSpec  # the policy's scan spec with the node's K and comm radius
    navigator: Navigator


def build_pipeline(settings: NodeSettings, current: Pipeline | None = None) -> Pipeline:
    """
    Load (or reuse) the policy and build the core objects for ``settings``.

    :raises PolicyFileError: a missing or unusable policy file (the message names the file).
    :raises ValueError: settings the core refuses.
    """
    path = resolve_policy_file(settings.policy, settings.navigator.method)
    if current is not None and current.policy_file == path:
        policy = current.navigator.policy
    else:
        policy = GnnPolicy.load(path)
    spec = replace(policy.config.obs, comm_radius=settings.comm_radius,
                   max_neighbours=settings.max_neighbours)
    navigator = Navigator(policy, settings.navigator)
    warm_up(navigator, spec)
    return Pipeline(settings, path, spec, navigator)


def warm_up(navigator: Navigator, spec: ObservationSpec) -> None:
    """
    Decide once on a synthetic observation (a wall ahead, so the refinement solves).

    Loads torch's kernels and builds the solver now rather than in the first real tick; the
    pipeline's settings get exercised before they are accepted.
    """
    scan = torch.full((1, spec.frames, spec.beams), spec.range_max)
    ahead = torch.arange(-3, 4) % spec.beams
    scan[..., ahead] = 0.35
    none = torch.zeros(1, 0, 2)
    obs = build_observation(scan, torch.zeros(1, 3), torch.zeros(1, 2),
                            torch.tensor([[2.0, 0.0]]), none, none,
                            torch.zeros(1, 0, dtype=torch.bool), spec)
    navigator.act(obs)


def _num(x: float | None, digits: int = 3) -> float | None:
    """Round for JSON (non-finite -> None)."""
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), digits)


class NavigatorNode(Node):
    """One robot's navigator (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        for spec in PARAMETERS:
            self.declare_parameter(spec.name, spec.default, describe(spec))
        # robot_name '' = the namespace without '/' (the node's name when there is none).
        self._default_name = self.get_namespace().strip('/') or self.get_name()
        settings = settings_from_values(self._parameter_values(), self._default_name)
        self._pipe = build_pipeline(settings)
        self._scans = ScanStack(self._pipe.spec)

        # State written by callbacks; read by the tick. Times are time.monotonic() [s].
        self._scan_time: float | None = None
        self._scan_stamp: float | None = None
        self._odom: tuple[conv.Pose2D, tuple[float, float]] | None = None
        self._odom_time: float | None = None
        self._goal: tuple[float, float] | None = None
        self._goal_key: tuple | None = None
        self._goal_key_time = -math.inf
        self._reached: tuple[float, float] | None = None
        self._fleet: dict[str, tuple[float, conv.FleetState]] = {}
        self._bad = {'scan': 0, 'odom': 0, 'goal': 0, 'fleet': 0}
        self._ticks = 0
        self._overruns = 0
        self._tick_ms = 0.0
        self._tick_ms_max = 0.0
        self._last_tick = -math.inf
        self._last_state = ''

        self._cmd_pub = self._make_cmd_publisher(settings.cmd_vel_stamped)
        self._plan_pub = self.create_publisher(PathMsg, 'plan', PLAN_QOS)
        self._status_pub = self.create_publisher(String, 'navigator/status', STATUS_QOS)
        self._fleet_pub = self.create_publisher(Odometry, FLEET_TOPIC, FLEET_PUB_QOS)
        self.create_subscription(LaserScan, 'scan', self._on_scan, SENSOR_QOS)
        self.create_subscription(Odometry, 'odom', self._on_odom, SENSOR_QOS)
        # RViz's volatile goal writer cannot match the latched reader: that is expected, so the
        # latched one does not warn about it (the volatile reader takes those goals).
        self.create_subscription(
            PoseStamped, 'goal_pose', self._on_goal, GOAL_LATCHED_QOS,
            event_callbacks=SubscriptionEventCallbacks(incompatible_qos=lambda _: None))
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal, GOAL_VOLATILE_QOS)
        self.create_subscription(Odometry, FLEET_TOPIC, self._on_fleet, FLEET_SUB_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(settings.period, self._on_timer, clock=steady)
        # Watchdogs: reset by every good reading, they fire when one expires.
        self._watchdogs = [self.create_timer(settings.sensor_timeout_s + WATCHDOG_SLACK_S,
                                             self._tick, clock=steady) for _ in range(2)]
        self._scan_watchdog, self._odom_watchdog = self._watchdogs
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f'{settings.robot_name}: {settings.navigator.method} with policy '
            f'{self._pipe.policy_file}, {settings.control_rate_hz:g} Hz, initial_pose '
            f'{list(settings.initial_pose)} in {settings.world_frame!r}')

    # -- parameters -------------------------------------------------------------------------
    def _parameter_values(self, changes=()) -> dict:
        values = {name: self.get_parameter(name).value for name in PARAMETER_NAMES}
        values.update({p.name: p.value for p in changes})
        return values

    def _on_set_parameters(self, params) -> SetParametersResult:
        """Validate by building the new pipeline; apply it whole, or refuse and change nothing."""
        try:
            settings = settings_from_values(self._parameter_values(params), self._default_name)
            pipe = build_pipeline(settings, self._pipe)
        except (ValueError, PolicyFileError) as exc:  # PolicyFileError is a ValueError too
            self.get_logger().warning(f'refused parameter change: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        old = self._pipe.settings
        if pipe.spec.beams != self._pipe.spec.beams or pipe.spec.frames != self._pipe.spec.frames:
            self._scans = ScanStack(pipe.spec)
            self._scan_time = None
        if settings.cmd_vel_stamped != old.cmd_vel_stamped:
            self.destroy_publisher(self._cmd_pub)
            self._cmd_pub = self._make_cmd_publisher(settings.cmd_vel_stamped)
        if settings.control_rate_hz != old.control_rate_hz:
            self._timer.timer_period_ns = int(settings.period * 1e9)
        if settings.sensor_timeout_s != old.sensor_timeout_s:
            period_ns = int((settings.sensor_timeout_s + WATCHDOG_SLACK_S) * 1e9)
            for watchdog in self._watchdogs:
                watchdog.timer_period_ns = period_ns
                watchdog.reset()
        self._pipe = pipe
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{p.name}={p.value}' for p in params))
        return SetParametersResult(successful=True)

    # -- callbacks: convert and store -------------------------------------------------------
    def _bad_message(self, topic: str, exc: Exception) -> None:
        self._bad[topic] += 1
        self.get_logger().warning(
            f'bad {topic} message ({self._bad[topic]} so far): {exc}',
            throttle_duration_sec=LOG_THROTTLE_S)

    def _on_scan(self, msg: LaserScan) -> None:
        try:
            beams = conv.scan_to_beams(msg, self._pipe.spec)
        except ValueError as exc:
            self._scan_time = None  # invalid: the next tick stops the robot
            self._scans.clear()
            self._bad_message('scan', exc)
            return
        self._scans.push(beams)
        self._scan_time = time.monotonic()
        self._scan_watchdog.reset()
        self._scan_stamp = conv.stamp_to_sec(msg.header.stamp)
        if self._pipe.settings.tick_on_scan:
            self._tick()
            self._timer.reset()

    def _on_odom(self, msg: Odometry) -> None:
        try:
            self._odom = conv.odom_to_pose_twist(msg)
        except ValueError as exc:
            self._odom = None
            self._odom_time = None
            self._bad_message('odom', exc)
            return
        self._odom_time = time.monotonic()
        self._odom_watchdog.reset()

    def _on_goal(self, msg: PoseStamped) -> None:
        try:
            goal = conv.goal_to_world(msg, self._pipe.settings.world_frame)
        except ValueError as exc:
            self._bad_message('goal', exc)
            return
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec, goal)
        now = time.monotonic()
        if key == self._goal_key and now - self._goal_key_time < GOAL_DUPLICATE_S:
            return  # the same message through the other goal subscription
        self._goal_key, self._goal_key_time = key, now
        self._goal, self._reached = goal, None
        self.get_logger().info(f'new goal ({goal[0]:.2f}, {goal[1]:.2f})')

    def _on_fleet(self, msg: Odometry) -> None:
        try:
            state = conv.fleet_state_from_msg(msg)
        except ValueError as exc:
            self._bad_message('fleet', exc)
            return
        if state.name != self._pipe.settings.robot_name:
            self._fleet[state.name] = (time.monotonic(), state)

    # -- the tick ---------------------------------------------------------------------------
    def _on_timer(self) -> None:
        if time.monotonic() - self._last_tick < 0.5 * self._pipe.settings.period:
            return  # a scan just ran the tick
        self._tick()

    def _tick(self) -> None:
        t0 = time.perf_counter()
        now = time.monotonic()
        self._last_tick = now
        pipe = self._pipe
        s = pipe.settings
        stamp = self.get_clock().now().to_msg()
        pose = vel = None
        if self._odom is not None and self._odom_time is not None \
                and now - self._odom_time < s.sensor_timeout_s:
            odom_pose, vel = self._odom
            pose = conv.compose_pose(s.initial_pose, odom_pose)
        neighbours = self._fresh_neighbours(now, s.fleet_timeout_s)
        extra: dict = {}
        if self._goal is None:
            state = 'reached' if self._reached is not None else 'idle'
            reason = 'goal reached, waiting for a new goal' if self._reached else 'no goal'
        else:
            stale = self._stale_reasons(now, s, pose is not None)
            if stale:
                self._publish_cmd(0.0, 0.0, stamp)
                state, reason = 'stopped', '; '.join(stale)
            else:
                try:
                    state, reason, extra = self._decide(pipe, pose, vel, neighbours, stamp)
                except Exception as exc:  # noqa: BLE001 - a robot must stop, not crash
                    self._publish_cmd(0.0, 0.0, stamp)
                    state, reason = 'stopped', f'internal error: {exc!r}'
                    self.get_logger().error(f'tick failed: {exc!r}',
                                            throttle_duration_sec=LOG_THROTTLE_S)
        if pose is not None:  # after cmd_vel: the command goes out first
            self._fleet_pub.publish(conv.fleet_state_to_msg(
                s.robot_name, stamp, pose, conv.world_velocity(pose[2], vel[0]), vel[1],
                s.world_frame))
        self._ticks += 1
        self._tick_ms = (time.perf_counter() - t0) * 1e3
        self._tick_ms_max = max(self._tick_ms_max, self._tick_ms)
        if self._tick_ms > s.period * 1e3:
            self._overruns += 1
        self._publish_status(state, reason, pose, neighbours, stamp, extra)
        if state != self._last_state:
            self.get_logger().info(f'{state}: {reason}')
            self._last_state = state

    def _stale_reasons(self, now: float, s: NodeSettings, odom_ok: bool) -> list[str]:
        reasons = []
        if self._scan_time is None or not self._scans.ready:
            reasons.append('no valid scan')
        elif now - self._scan_time >= s.sensor_timeout_s:
            reasons.append(f'scan stale ({now - self._scan_time:.2f} s old, '
                           f'sensor_timeout_s {s.sensor_timeout_s:g})')
            self._scans.clear()  # old frames must not fill the stack when scans return
            self._scan_time = None
        if not odom_ok:
            age = '' if self._odom_time is None else f' ({now - self._odom_time:.2f} s old)'
            reasons.append(f'no valid odometry{age}')
        return reasons

    def _fresh_neighbours(self, now: float, timeout: float) -> list[conv.FleetState]:
        for name in [n for n, (t, _) in self._fleet.items() if now - t > timeout]:
            del self._fleet[name]
        return [state for _, state in self._fleet.values()]

    def _decide(self, pipe: Pipeline, pose, vel, neighbours, stamp) -> tuple[str, str, dict]:
        """Observation -> core -> cmd_vel and plan; returns (state, reason, status extras)."""
        m = len(neighbours)
        other_pos = torch.tensor([n.pose[:2] for n in neighbours],
                                 dtype=torch.float32).reshape(1, m, 2)
        other_vel = torch.tensor([n.velocity for n in neighbours],
                                 dtype=torch.float32).reshape(1, m, 2)
        obs = build_observation(
            torch.from_numpy(self._scans.array)[None],
            torch.tensor([pose], dtype=torch.float32), torch.tensor([vel], dtype=torch.float32),
            torch.tensor([self._goal], dtype=torch.float32), other_pos, other_vel,
            torch.ones(1, m, dtype=torch.bool), pipe.spec)
        decision = pipe.navigator.act(obs)
        v, w = (float(x) for x in decision.cmd[0])
        code = int(decision.status[0])
        self._publish_cmd(v, w, stamp)
        self._plan_pub.publish(conv.path_to_msg(
            decision.path[0].numpy(), pose, pipe.settings.world_frame, stamp))
        extra = {'cmd': [_num(v), _num(w)], 'k_rep': _num(float(decision.k_rep[0]), 6),
                 'core_ms': _num(decision.compute_ms),
                 'neighbours_used': int(obs.nbr_mask.sum()),
                 'goal_distance': _num(float(torch.linalg.vector_norm(obs.goal[0])))}
        if code == AT_GOAL:
            self._reached, self._goal = self._goal, None
            return 'reached', 'within goal_tolerance of the goal', extra
        if code == REFINE_FAILED_STOP:
            return 'stopped', 'refinement cannot keep d_safe: turning in place', extra
        if code == INVALID_INPUT:
            return 'stopped', 'non-finite observation', extra
        return 'navigating', 'following the refined path', extra

    # -- publishing -------------------------------------------------------------------------
    def _make_cmd_publisher(self, stamped: bool):
        return self.create_publisher(TwistStamped if stamped else Twist, 'cmd_vel', CMD_QOS)

    def _publish_cmd(self, v: float, w: float, stamp) -> None:
        self._cmd_pub.publish(conv.twist_msg(
            v, w, self._pipe.settings.cmd_vel_stamped, stamp, BASE_FRAME))

    def _publish_status(self, state: str, reason: str, pose, neighbours: list, stamp,
                        extra: dict) -> None:
        goal = self._goal or self._reached
        status = {
            'robot': self._pipe.settings.robot_name, 'state': state, 'reason': reason,
            'policy': str(self._pipe.policy_file),
            'goal': None if goal is None else [_num(goal[0]), _num(goal[1])],
            'pose': None if pose is None else [_num(p) for p in pose],
            'fleet': sorted(n.name for n in neighbours),
            'stamp': _num(conv.stamp_to_sec(stamp), 9), 'scan_stamp': _num(self._scan_stamp, 9),
            'tick_ms': _num(self._tick_ms), 'tick_ms_max': _num(self._tick_ms_max),
            'ticks': self._ticks, 'overruns': self._overruns, 'bad_messages': dict(self._bad),
            **extra}
        self._status_pub.publish(String(data=NavigatorStatus.from_dict(status).to_json()))

    def stop_robot(self) -> None:
        """Best-effort zero command (at shutdown, while a goal is active)."""
        if self._goal is not None:
            self._publish_cmd(0.0, 0.0, self.get_clock().now().to_msg())
            self._cmd_pub.wait_for_all_acked(Duration(seconds=0.5))


def main(args=None) -> int:
    """Entry point of ``ros2 run gnn_rl_nav navigator``; returns the exit status."""
    torch.set_num_threads(1)  # B = 1: threads cost more than they bring, and robots are small
    # rclpy's signal handlers shut the context down before the robot could be told to stop, and
    # a KeyboardInterrupt raised inside a pybind call comes out as a RuntimeError: SIGINT and
    # SIGTERM only ask the spin loop to end; then a zero command goes out, then shutdown.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: stop.append(signum))
    node = None
    try:
        try:
            node = NavigatorNode()
        except (PolicyFileError, ParameterException, ValueError) as exc:
            rclpy.logging.get_logger(NODE_NAME).fatal(f'cannot start: {exc}')
            return 1
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_WAKE_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            try:
                node.stop_robot()
            except Exception:  # noqa: BLE001 - the context may already be shut down
                pass
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
