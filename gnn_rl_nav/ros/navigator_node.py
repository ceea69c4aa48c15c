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
  (Path in the world frame), ``navigator/status`` (String, JSON, every tick; plan and status
  only while a reader is matched: nothing is built for nobody; ``state`` idle /
  navigating / reached / stopped / stuck, ``reason``, ``tick_ms`` and ``tick_ms_max`` [ms],
  ``overruns`` (ticks longer than the period), ``bad_messages`` per topic, ``fleet`` (robots
  used), ``phantoms``, ``fleet_refused``, ``holds``, ``stamp`` (header stamp of this tick's
  cmd_vel and plan), ``scan_stamp`` (newest scan used), ``policy``, and while driving ``cmd``,
  ``k_rep``, ``core_ms``, ...), ``/fleet/states`` (this robot's world-frame state, every tick
  while odometry is fresh).

Threads: the scans and the control tick (timer at ``control_rate_hz``, and at once after each
scan with ``tick_on_scan``) run on the ``control`` thread, which waits on those two alone
(:mod:`gnn_rl_nav.ros.wait_loop`: one wake per scan, none of the executor's wait set), and the
health timers (``/diagnostics``, markers) on one of their own; odometry wakes no thread: each
scan and each tick first takes the messages waiting, in order (``WaitLoop.poll``); goals,
operator controls, parameters and lifecycle on one single-threaded executor
(``navigator_main``); the watchdog is a thread of its own (steady clock; it wakes when a moving
robot's reading expires, at least every 0.5 s, every 20 ms under sim time, and takes the
readings a long tick left waiting before it judges them); so is the fleet states' reader,
outside the executor (a flood cannot delay the sensors, nor hide a real neighbour behind its
backlog). Callbacks convert, check with the ROS-free core and store; the tick builds the
observation, calls the core (:mod:`gnn_rl_nav.core.runtime`: the exported policy on
onnxruntime, no torch; or the torch checkpoint with ``inference: torch``) and publishes. The
frequent messages travel serialized: odometry and fleet states are read, and ``cmd_vel``,
``plan`` and the fleet state written, as CDR bytes (``conversions.*_cdr``; building the Python
messages cost more than the decision's smaller steps).

Safety (the README's fault table): every command goes through
:class:`gnn_rl_nav.core.command_gate.CommandGate`, which sends zero while the scan or odometry
is older than ``sensor_timeout_s`` (by header stamp where the clock is plausible) or a hold is
set (blind LiDAR: :mod:`gnn_rl_nav.core.scan_memory`; odometry jump:
:mod:`gnn_rl_nav.core.goal_check`; shutdown) and clamps to the robot model's limits; its
watchdog timer stops a moving robot within ``sensor_timeout_s`` + 0.1 s however long a tick
takes. Remembered returns fill the beams that read no return. Fleet states pass
:mod:`gnn_rl_nav.core.fleet_filter` (stamps, rates, jumps, name bound, phantom check against
the own scan). Refused goals, goals beyond ``max_goal_distance`` and no progress for
``stuck_timeout_s`` cancel the goal and stop the robot. Start-up refuses unknown parameters,
params files without an entry for this node, YAML errors and bad remaps with one line (exit 2).
SIGINT / SIGTERM send zero and exit within a second. Bad messages are counted and logged
(throttled), never raised.

Lifecycle (a managed node, ``ros2 lifecycle set``): ``autostart`` (default true) configures and
activates at start, as ``ros2 run`` always did; with ``autostart:=false`` the node waits
unconfigured. Configure loads the policy (a bad file fails the transition, naming it), activate
lets it drive, deactivate stops it (zero at once; goals are kept), cleanup drops the policy,
shutdown stops it and exits. While not active it sends no motion, only zeros, and keeps
publishing its status and its state on ``/fleet/states`` (it is still an obstacle to the
others). Operator controls (:mod:`gnn_rl_nav.ros.operator_controls`): ``navigator/cancel``,
``navigator/pause`` / ``resume`` and the latched fleet-wide ``/fleet/stop``. With
``align_goal_heading`` the robot turns in place to the goal's heading when it is there.

Time: every time and timeout is on the node's clock: the steady clock, or the simulated one
under ``use_sim_time`` (then the control timer follows ``/clock``; the watchdog stays on the
steady clock and stops the robot when ``/clock`` stands still for ``CLOCK_STALL_S``).

Why one file of ~800 lines: the node is one object whose callbacks (sensors, goals, the tick,
the watchdog, the lifecycle transitions, the operator's controls) share its state under one
lock, and the invariants of that lock are easiest to check in one place. Everything that stands
alone lives elsewhere: parameters (``navigator_params``), the pipeline (``navigator_pipeline``),
the program and its signals (``navigator_main``), pose input, fleet reader, operator controls,
health output, QoS, conversions, and the ROS-free core.
"""

from __future__ import annotations

import math
import os
import threading
import time

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from gnn_rl_nav.core.command_gate import CommandGate, reading_time
from gnn_rl_nav.core.fleet_filter import phantom_mask
from gnn_rl_nav.core.goal_check import (
    check_goal,
    heading_command,
    OdometryCheck,
    OdometryLimits,
    ProgressMonitor,
)
from gnn_rl_nav.core.health import fleet_rejects, HealthCounters
from gnn_rl_nav.core.observation import ObservationSpec, ScanStack
from gnn_rl_nav.core.refine.kernels import C_MISSING as C_KERNELS_MISSING
from gnn_rl_nav.core.refine.kernels import refinement_summary
from gnn_rl_nav.core.runtime import build_observation
from gnn_rl_nav.core.scan_memory import ScanMemory
from gnn_rl_nav.core.settings import AT_GOAL, INVALID_INPUT, PolicyFileError, REFINE_FAILED_STOP
from gnn_rl_nav.core.status import DECISION_FIELDS, NavigatorStatus
from gnn_rl_nav.ros import conversions as conv
from gnn_rl_nav.ros.fleet_reader import FleetReader
from gnn_rl_nav.ros.health_output import HealthOutput, NavigatorView, OUTPUT_PARAMETER_NAMES
from gnn_rl_nav.ros.navigator_params import (  # noqa: F401 - the names users of this module import
    NodeSettings,
    PARAMETER_NAMES,
    PARAMETERS,
    read_only_refusal,
    settings_from_values,
)
from gnn_rl_nav.ros.navigator_pipeline import (  # noqa: F401 - resolve_policy_file: see below
    build_pipeline,
    Pipeline,
    resolve_policy_file,
)
from gnn_rl_nav.ros.operator_controls import FLEET_STOP_TOPIC, OperatorControls
from gnn_rl_nav.ros.params import describe, unknown_parameter_error
from gnn_rl_nav.ros.pose_input import POSE_PARAMETER_NAMES, PoseInput
from gnn_rl_nav.ros.qos import (  # noqa: F401 - the names users of this module import
    CMD_QOS,
    FLEET_PUB_QOS,
    GOAL_LATCHED_QOS,
    GOAL_VOLATILE_QOS,
    PLAN_QOS,
    SENSOR_QOS,
    STATUS_QOS,
)
from gnn_rl_nav.ros.wait_loop import NOT_EXECUTED, WaitLoop

NODE_NAME = 'navigator'
FLEET_TOPIC = '/fleet/states'
BASE_FRAME = 'base_footprint'

WATCHDOG_PERIOD_S = 0.02  # [s] the watchdog's period under sim time or without a valid reading
# [s] its longest waits. A moving robot's watchdog wakes when its oldest reading expires (the
# gate's ages say when), and at least this often (a reading replaced by an older one); a
# standing robot's at least once a second (the look at cmd_vel's other writers), at the end of
# the fleet-stop listen window, and every 0.1 s while it waits for a latched /fleet/stop. What
# stops the robot sooner does not wait for it: a hold and a bad reading send their zero at once
# (CommandGate), a command that starts the robot and a shorter sensor_timeout_s wake it. Each
# wake costs ~0.14 ms of CPU here (issue 14): ten a second were a twentieth of a tick's CPU.
WATCHDOG_MAX_WAIT_S = 0.5
WATCHDOG_STANDING_WAIT_S = 1.0
WATCHDOG_LISTEN_POLL_S = 0.1
CLOCK_STALL_S = 3.0  # [s] of steady time without /clock moving: held (use_sim_time)
# [s] after start the robot does not move until a latched /fleet/stop had time to arrive
# (discovery of its writer); a stop message received meanwhile holds it at once. Once a writer
# of /fleet/stop is known but its latched message has not come, it waits up to
# FLEET_STOP_WAIT_S more for it.
FLEET_STOP_LISTEN_S = 2.0
FLEET_STOP_WAIT_S = 5.0
LOG_THROTTLE_S = 5.0  # [s] between two warnings about the same kind of bad message
GOAL_DUPLICATE_S = 1.0  # [s] the same goal message arriving on both goal subscriptions
SHUTDOWN_ACK_S = 0.3  # [s] longest wait for the base to acknowledge the last zero
# the holds that are faults (/diagnostics ERROR), not an operator's doing (pause, fleet stop,
# lifecycle, shutdown): a blind LiDAR, an odometry jump, a stalled /clock, an internal error,
# another node publishing on this robot's cmd_vel
FAULT_HOLDS = frozenset({'blind', 'odom', 'clock', 'internal', 'cmd_vel_shared'})
# [s] between two looks at who else publishes on cmd_vel (a graph query, on the watchdog thread)
CMD_PEERS_CHECK_S = 1.0
EXIT_CODE_CONFIG = 2  # a configuration mistake (the CLI's convention)
# Test hook (the fault-matrix tests): every tick also spins the CPU this long [s], holding the
# GIL as a slow Python tick would; unset on robots.
BUSY_TICK_ENV = 'GNN_RL_NAV_TEST_BUSY_TICK_S'
# No QoS event handlers where they can say nothing useful (a best-effort volatile reader matches
# every writer; nobody asks more of the operator outputs than reliable volatile). Each handler is
# a waitable in the wait set at every wake of the executor (issue 14). cmd_vel, the volatile goal
# reader, /fleet/states, /fleet/stop and initialpose keep rclpy's warnings (a Twist reader on
# cmd_vel, a best-effort goal tool, a volatile /fleet/stop writer).
NO_SUB_EVENTS = SubscriptionEventCallbacks(use_default_callbacks=False)
NO_PUB_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)


class ConfigError(ValueError):
    """A configuration mistake found at start-up (one line, exit 2)."""


def _num(x: float | None, digits: int = 3) -> float | None:
    """Round for JSON (non-finite -> None)."""
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), digits)


def _same(a, b) -> bool:
    """Parameter values equal (a double array may come as array.array or list)."""
    if isinstance(a, (str, bool, int, float)) or isinstance(b, (str, bool, int, float)):
        return a == b
    return list(a) == list(b)


def _busy(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


class NavigatorNode(LifecycleNode):
    """One robot's navigator (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        for spec in PARAMETERS:
            self.declare_parameter(spec.name, spec.default, describe(spec))
        unknown = unknown_parameter_error(
            self._parameter_overrides,
            PARAMETER_NAMES + POSE_PARAMETER_NAMES + OUTPUT_PARAMETER_NAMES)
        if unknown:
            raise ConfigError(unknown)
        # robot_name '' = the namespace without '/' (the node's name when there is none).
        self._default_name = self.get_namespace().strip('/') or self.get_name()
        settings = settings_from_values(self._parameter_values(), self._default_name)
        self._settings = settings
        self._pipe: Pipeline | None = None  # built by configure, dropped by cleanup
        self._configure_error: Exception | None = None
        self._lifecycle = 'unconfigured'  # unconfigured | inactive | active | finalized
        self.shutdown_requested = threading.Event()  # the lifecycle shutdown transition ran
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._clock_seen = (-1, time.monotonic())  # (ROS time [ns], when it last moved [s])
        self._stall_status_at = -math.inf  # [s] steady: the last status sent for a stalled clock
        self._busy_s = float(os.environ.get(BUSY_TICK_ENV, '0') or 0)

        # State written by callbacks and read by the tick, under _lock; times on self._now().
        self._lock = threading.RLock()
        self._scans: ScanStack | None = None  # with the pipeline (its spec)
        self._memory: ScanMemory | None = None
        self._scan_stamp: float | None = None
        self._odom: tuple[conv.Pose2D, tuple[float, float]] | None = None
        self._odom_check = OdometryCheck(OdometryLimits(settings.robot.max_lin_vel,
                                                        settings.robot.max_ang_vel))
        self._goal: tuple[float, float] | None = None
        self._goal_yaw: float | None = None  # [rad] the goal's heading, if it has one
        self._goal_key: tuple | None = None
        self._goal_key_time = -math.inf
        self._reached: tuple[float, float] | None = None
        self._ended = ''  # why the last goal ended without arrival (refused, stuck, cancelled)
        self._ended_state = ''
        self._paused = False
        self._fleet_stopped = False
        self._progress = ProgressMonitor(settings.stuck_timeout_s, settings.stuck_progress_m)
        # (the last decision's goal distance was a detour plan's, that detour's plan switches)
        self._detouring: tuple = (False, None)
        self._bad = {'scan': 0, 'odom': 0, 'goal': 0, 'fleet': 0}
        self._ticks = 0
        self._overruns = 0
        self._refine_failures = 0
        self._view = ('unconfigured', 'not configured yet', [])  # state, reason, neighbours
        self._last_paths = (None, None)  # the last decision's policy and refined paths
        self._tick_ms = 0.0
        self._tick_ms_max = 0.0
        self._last_tick = -math.inf
        self._last_state = ''

        self._cmd_pub = self.create_publisher(
            TwistStamped if settings.cmd_vel_stamped else Twist, 'cmd_vel', CMD_QOS)
        self._gate = CommandGate(self._send_cmd, settings.robot.max_lin_vel,
                                 settings.robot.max_ang_vel, settings.sensor_timeout_s)
        self._gate.hold('lifecycle', 'unconfigured: configure and activate to drive')
        self._plan_pub = self.create_publisher(PathMsg, 'plan', PLAN_QOS,
                                               event_callbacks=NO_PUB_EVENTS)
        self._status_pub = self.create_publisher(String, 'navigator/status', STATUS_QOS,
                                                 event_callbacks=NO_PUB_EVENTS)
        self._fleet_pub = self.create_publisher(Odometry, FLEET_TOPIC, FLEET_PUB_QOS)
        sensor_group = MutuallyExclusiveCallbackGroup()  # goals and controls
        # The 'control' thread (ros/wait_loop.py) waits on the scans and the control timer: a
        # scan, then the tick it starts (tick_on_scan), on one wake (a wake costs ~0.2 ms of CPU
        # here before its callback does anything; a thread for the scans and one for the tick
        # woke twice per scan, issue 14). Scans and odometry come raw (conversions.scan_from_cdr
        # and odom_from_cdr cost a tenth of building the messages); odometry is polled, every
        # message in order, when a scan or a tick needs the pose. While a long tick holds the
        # thread, the scans and the odometry wait in their history (the sensor QoS keeps the
        # last 5) and the watchdog takes them before it judges them stale (_on_watchdog): a slow
        # tick does not read as a dead sensor.
        self._control = WaitLoop(self, 'control', self._on_loop_failure)
        self._scan_pushed = False  # a valid scan came since the last tick (tick_on_scan)
        self._control.add_subscription(self.create_subscription(
            LaserScan, 'scan', self._on_scan, SENSOR_QOS, callback_group=NOT_EXECUTED,
            event_callbacks=NO_SUB_EVENTS, raw=True), then=self._after_scans)
        self._control.add_polled(self.create_subscription(
            Odometry, 'odom', self._on_odom, SENSOR_QOS, callback_group=NOT_EXECUTED,
            event_callbacks=NO_SUB_EVENTS, raw=True))
        # RViz's volatile goal writer cannot match the latched reader: that is expected, so the
        # latched one does not warn about it (the volatile reader takes those goals).
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal, GOAL_LATCHED_QOS,
                                 event_callbacks=NO_SUB_EVENTS, callback_group=sensor_group)
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal, GOAL_VOLATILE_QOS,
                                 callback_group=sensor_group)
        # pose_source odom | localization, amcl_pose and initialpose (ros/pose_input.py).
        self._pose_input = PoseInput(self, settings.initial_pose, settings.world_frame,
                                     callback_group=sensor_group)
        # /fleet/states bypasses the executor: the ticks take it (see
        # gnn_rl_nav.ros.fleet_reader), its own thread in a flood.
        self._fleet = FleetReader(self, FLEET_TOPIC, settings.robot_name, settings.fleet,
                                  lambda exc: self._bad_message('fleet', exc))
        # cancel / pause / resume and /fleet/stop (ros/operator_controls.py).
        OperatorControls(self, self, callback_group=sensor_group)
        self._listen_until = time.monotonic() + FLEET_STOP_LISTEN_S
        self._fleet_stop_heard = False
        self._gate.hold('fleet_stop_listen', 'listening for a latched /fleet/stop')
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        tick_clock = self.get_clock() if self._sim_time else steady
        # The control timer, on the 'control' thread too.
        self._timer = self.create_timer(settings.period, self._on_timer, clock=tick_clock,
                                        callback_group=NOT_EXECUTED)
        self._control.add_timer(self._timer)
        # The watchdog: a thread of its own on the steady clock, outside the executor (it
        # must run when a tick hangs or /clock stops; and 50 executor wakes a second would
        # cost more CPU than the control itself).
        self._watchdog_stop = threading.Event()
        self._watchdog_wake = threading.Event()  # a command that starts the robot; closing
        self._cmd_peers_at = -math.inf  # [s] monotonic time of the last look (_check_cmd_peers)
        self._cmd_peers: tuple = ((), ())  # (same-type writers, other-type writers) last seen
        self._watchdog = threading.Thread(target=self._watchdog_loop, name='watchdog',
                                          daemon=True)
        # /diagnostics and navigator/markers on their own low-rate timers (ros/health_output.py)
        # and thread (a wake of the executor for them cost more than building them); before the
        # node's parameter callback: declaring a parameter runs it.
        self._health_loop = WaitLoop(self, 'health', self._on_loop_failure)
        self._health = HealthOutput(self, self._operator_view, self._pose_input, now=self._now,
                                    loop=self._health_loop)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._watchdog.start()
        self.get_logger().info(
            f'{settings.robot_name}: {settings.navigator.method}, {settings.robot_model} limits '
            f'{settings.robot.max_lin_vel:g} m/s {settings.robot.max_ang_vel:g} rad/s, '
            f'radius {settings.robot.radius:g} m, d_safe {settings.navigator.d_safe:g} m, '
            f'{settings.control_rate_hz:g} Hz, initial_pose {list(settings.initial_pose)} in '
            f"{settings.world_frame!r}{', sim time' if self._sim_time else ''}")
        if settings.autostart:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise self._configure_error or ConfigError('configure failed')
            self.trigger_activate()
        self._control.start()
        self._health_loop.start()

    def _now(self) -> float:
        """Return the node's time [s]: the steady clock, or the ROS (simulated) one (sim time)."""
        if self._sim_time:
            return self.get_clock().now().nanoseconds * 1e-9
        return time.monotonic()

    # -- lifecycle --------------------------------------------------------------------------
    def _set_lifecycle(self, label: str) -> None:
        self._lifecycle = label
        self.get_logger().info(f'lifecycle: {label}')

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Load the policy and build the pipeline; a bad policy file fails (named in the log)."""
        try:
            pipe = build_pipeline(self._settings)
        except (PolicyFileError, ValueError) as exc:  # PolicyFileError is a ValueError too
            self._configure_error = exc
            self.get_logger().error(f'configure failed: {exc}')
            return TransitionCallbackReturn.FAILURE
        with self._lock:
            self._pipe = pipe
            self._scans = ScanStack(pipe.spec)
            self._memory = ScanMemory(pipe.spec, pipe.settings.memory)
        self._gate.hold('lifecycle', 'inactive: activate to drive')
        solver = pipe.navigator.settings.refine_solver
        self.get_logger().info(f'policy {pipe.policy_file} ({pipe.navigator.backend}); '
                               f'refinement {refinement_summary(solver)}')
        if C_KERNELS_MISSING and solver == 'sqp':
            self.get_logger().warning(
                'the refinement runs its numpy kernels (the same paths, about twice the CPU): '
                f'the C kernels were not built ({C_KERNELS_MISSING}); reinstall the package '
                'where a C compiler and the Python headers are')
        self._set_lifecycle('inactive')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        with self._lock:
            self._progress.reset(self._now())
        self._gate.release('lifecycle')
        self._set_lifecycle('active')
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._gate.hold('lifecycle', 'inactive: activate to drive')
        self._gate.stop()
        self._set_lifecycle('inactive')
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._gate.hold('lifecycle', 'unconfigured: configure and activate to drive')
        with self._lock:
            self._pipe = self._scans = self._memory = None
        self._gate.release('blind')  # judged again from the first scan after configure
        self._set_lifecycle('unconfigured')
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.stop_robot()
        self._set_lifecycle('finalized')
        self.shutdown_requested.set()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._gate.hold('lifecycle', 'lifecycle error: configure again')
        self._gate.stop()
        return TransitionCallbackReturn.SUCCESS

    # -- operator controls (ros/operator_controls.py) ---------------------------------------
    def cancel_goal(self, reason: str) -> tuple[bool, str]:
        with self._lock:
            had = self._goal is not None
        if not had:
            return False, 'no goal to cancel'
        self._end_goal('idle', reason)
        return True, reason

    def _set_hold(self, key: str, on: bool, reason: str) -> None:
        """Hold the command gate under ``key`` and send zero at once, or release that hold."""
        if on:
            self._gate.hold(key, reason)
            self._gate.stop()
        else:
            self._gate.release(key)

    def set_paused(self, paused: bool, reason: str) -> tuple[bool, str]:
        if paused == self._paused:
            return False, 'already paused' if paused else 'not paused'
        self._paused = paused
        self._set_hold('pause', paused, reason)
        self.get_logger().info(reason)
        return True, reason

    def set_fleet_stop(self, stop: bool, reason: str) -> tuple[bool, str]:
        self._fleet_stop_heard = True
        self._set_hold('fleet_stop', stop, reason)
        if stop != self._fleet_stopped:
            self._fleet_stopped = stop
            self.get_logger().warning(reason if stop else f'{reason} released')
        return True, reason

    # -- parameters -------------------------------------------------------------------------
    def _parameter_values(self, changes=()) -> dict:
        values = {name: self.get_parameter(name).value for name in PARAMETER_NAMES}
        values.update({p.name: p.value for p in changes})
        return values

    def _on_set_parameters(self, params) -> SetParametersResult:
        """Validate by building the new pipeline; apply it whole, or refuse and change nothing."""
        current = self._parameter_values()
        try:
            for p in params:
                if p.name == 'use_sim_time' and bool(p.value) != self._sim_time:
                    raise ValueError('use_sim_time is read-only while running (the timers and '
                                     'timeouts run on one clock); restart the navigator')
                if p.name in current and not _same(p.value, current[p.name]):
                    refusal = read_only_refusal(p.name)
                    if refusal:
                        raise ValueError(refusal)
            settings = settings_from_values(self._parameter_values(params), self._default_name)
            pipe = None if self._pipe is None else build_pipeline(settings, self._pipe)
        except (ValueError, PolicyFileError) as exc:  # PolicyFileError is a ValueError too
            self.get_logger().warning(f'refused parameter change: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        old = self._settings
        with self._lock:
            if pipe is not None:
                if (pipe.spec.beams, pipe.spec.frames) != (self._pipe.spec.beams,
                                                           self._pipe.spec.frames):
                    self._scans = ScanStack(pipe.spec)
                    self._memory = ScanMemory(pipe.spec, settings.memory)
                    self._gate.invalidate('scan')
                self._memory.settings = settings.memory
                self._pipe = pipe
            self._settings = settings
            self._progress.stuck_timeout_s = settings.stuck_timeout_s
            self._progress.progress_m = settings.stuck_progress_m
        self._fleet.set_settings(settings.fleet)
        self._gate.sensor_timeout_s = settings.sensor_timeout_s
        if settings.sensor_timeout_s < old.sensor_timeout_s:
            self._watchdog_wake.set()  # its readings may expire before it was to wake
        if settings.allow_shared_cmd_vel != old.allow_shared_cmd_vel:
            self._cmd_peers_at = -math.inf  # the watchdog looks again at once
            self._watchdog_wake.set()
        if settings.control_rate_hz != old.control_rate_hz:
            self._timer.timer_period_ns = int(settings.period * 1e9)
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{p.name}={p.value}' for p in params))
        return SetParametersResult(successful=True)

    # -- callbacks: convert, check and store ------------------------------------------------
    def _bad_message(self, topic: str, exc: Exception) -> None:
        self._bad[topic] += 1
        self.get_logger().warning(
            f'bad {topic} message ({self._bad[topic]} so far): {exc}',
            throttle_duration_sec=LOG_THROTTLE_S)

    def _ros_now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _reading_time(self, arrival: float, stamp: float) -> float:
        """When a reading arriving at ``arrival`` (``_now``) stamped ``stamp`` was taken [s]."""
        ros_now = arrival if self._sim_time else self._ros_now()
        # (under sim time the ROS clock reads 0 until the first /clock)
        return reading_time(arrival, ros_now, stamp, clock_started=ros_now > 0.0)

    def _on_scan(self, data: bytes) -> None:
        """Take one serialized ``sensor_msgs/LaserScan`` (the subscription is raw)."""
        arrival = self._now()
        # the odometry up to now: the scan memory places points with it (and leaves out those
        # of the neighbours as the last tick heard them: the tick that follows takes the rest)
        self._control.poll()
        pipe = self._pipe
        if pipe is None:
            return  # unconfigured: the scan's beam count is not known yet
        try:
            msg = conv.scan_from_cdr(data)
            beams = conv.scan_to_beams(msg, pipe.spec, pipe.settings.scan_mount)
        except ValueError as exc:
            with self._lock:
                if self._scans is not None:
                    self._scans.clear()  # invalid: the robot stops until a good scan
            self._gate.invalidate('scan')
            self._bad_message('scan', exc)
            return
        taken = self._reading_time(arrival, conv.stamp_to_sec(msg.stamp))
        with self._lock:
            if self._scans is None or self._memory is None:
                return  # cleaned up meanwhile
            odom_pose = None if self._odom is None else self._odom[0]
            others = self._neighbours_in_odom(odom_pose, pipe.settings)
            check = self._memory.observe(beams, odom_pose, taken, others)
            self._scans.push(beams)
            self._scan_stamp = conv.stamp_to_sec(msg.stamp)
        if check.fault:
            self._gate.hold('blind', check.reason)
        else:
            self._gate.release('blind')
        self._gate.mark('scan', taken)
        self._scan_pushed = True

    def _neighbours_in_odom(self, odom_pose, s: NodeSettings):
        """Return the fleet's neighbours in the odometry frame (for the scan memory), or None."""
        world = self._pose_input.world_pose() if odom_pose is not None else None
        if world is None or s.memory.memory_s <= 0:
            return None
        near = self._fleet.neighbours(world[:2])
        if not near:
            return None
        # world -> robot frame (world pose) -> odometry frame (odometry pose), same instant
        cw, sw = math.cos(world[2]), math.sin(world[2])
        co, so = math.cos(odom_pose[2]), math.sin(odom_pose[2])
        out = []
        for n in near:
            dx, dy = n.pose[0] - world[0], n.pose[1] - world[1]
            rx, ry = cw * dx + sw * dy, -sw * dx + cw * dy
            out.append((odom_pose[0] + co * rx - so * ry, odom_pose[1] + so * rx + co * ry))
        return out

    def _on_odom(self, data: bytes) -> None:
        """Take one serialized ``nav_msgs/Odometry`` (the subscription is raw)."""
        arrival = self._now()
        try:
            stamp, pose, vel = conv.odom_from_cdr(data)
        except ValueError as exc:
            with self._lock:
                self._odom = None
            self._gate.invalidate('odom')
            self._bad_message('odom', exc)
            return
        taken = self._reading_time(arrival, conv.stamp_to_sec(stamp))
        jumped = self._odom_check.update(pose, taken)
        if jumped:
            with self._lock:
                if self._memory is not None:
                    self._memory.clear()  # its points were placed with the odometry refused
            self._gate.hold('odom', jumped)
            return
        self._gate.release('odom')
        with self._lock:
            self._odom = (pose, vel)
        self._pose_input.on_odom(stamp, pose)
        self._gate.mark('odom', taken)

    def _world_pose(self):
        with self._lock:
            odom = self._odom
        return None if odom is None else self._pose_input.world_pose()

    def _end_goal(self, state: str, reason: str) -> None:
        """Cancel the goal and stop: a refused goal, a stuck robot, the operator's cancel."""
        with self._lock:  # a tick about to send for the old goal checks it under this lock
            self._goal, self._goal_yaw, self._reached = None, None, None
            self._ended_state, self._ended = state, reason
            self._gate.stop()
        self.get_logger().warning(f'{state}: {reason}')

    def _on_goal(self, msg: PoseStamped) -> None:
        s = self._settings
        try:
            goal = conv.goal_to_world(msg, s.world_frame)
        except ValueError as exc:
            self._bad_message('goal', exc)
            self._end_goal('stopped', f'goal refused, previous goal cancelled: {exc}')
            return
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec, goal)
        now = self._now()
        if key == self._goal_key and now - self._goal_key_time < GOAL_DUPLICATE_S:
            return  # the same message through the other goal subscription
        self._goal_key, self._goal_key_time = key, now
        why = check_goal(goal, self._world_pose(), s.max_goal_distance)
        if why:
            self._end_goal('stopped', f'goal refused, previous goal cancelled: {why}')
            return
        with self._lock:
            self._goal, self._reached, self._ended, self._ended_state = goal, None, '', ''
            self._goal_yaw = conv.goal_heading(msg)
            self._progress.reset(now)
        self.get_logger().info(f'new goal ({goal[0]:.2f}, {goal[1]:.2f})')

    def destroy_node(self) -> None:
        self._watchdog_stop.set()
        self._watchdog_wake.set()
        if self._watchdog.is_alive() and self._watchdog is not threading.current_thread():
            self._watchdog.join(timeout=1.0)  # (it may be in a graph query of this node)
        self._control.close()
        self._health_loop.close()
        self._fleet.close()
        super().destroy_node()

    # -- the tick ---------------------------------------------------------------------------
    def _on_timer(self) -> None:
        if self._now() - self._last_tick < 0.5 * self._settings.period:
            return  # a scan just ran the tick
        self._tick()

    def _after_scans(self) -> None:
        """Tick now (tick_on_scan) when one of the scans this wake took was valid."""
        pushed, self._scan_pushed = self._scan_pushed, False
        pipe = self._pipe
        if pushed and pipe is not None and pipe.settings.tick_on_scan:
            self._tick()
            self._timer.reset()

    @property
    def running(self) -> bool:
        """Whether the control and the health threads run (not when a callback raised)."""
        return self._control.alive and self._health_loop.alive

    def _on_loop_failure(self, exc: BaseException) -> None:
        """Stop for good after a tick or sensor callback raised; the program then exits."""
        self._gate.hold('internal', f'internal error: {exc!r}')
        self._gate.stop()
        self.get_logger().fatal(f'{threading.current_thread().name} failed, stopping: {exc!r}')

    def _watchdog_wait(self) -> float:
        """
        Return how long the watchdog may sleep [s] (see WATCHDOG_MAX_WAIT_S).

        Moving: until the older of the two readings reaches ``sensor_timeout_s`` (the instant
        :meth:`CommandGate.stale` turns true), so the zero goes out then, not up to a period
        later; standing: until the next look at cmd_vel's writers or the end of the fleet-stop
        listen window. 50 wakes a second cost ~0.4 ms of CPU per tick here (issue 14).
        """
        if self._sim_time:
            return WATCHDOG_PERIOD_S  # the node's clock may jump: poll
        mono = time.monotonic()
        wait = WATCHDOG_STANDING_WAIT_S
        if self._listen_until is not None:  # the fleet-stop listen window
            left = self._listen_until - mono
            wait = min(wait, left if left > 0 else WATCHDOG_LISTEN_POLL_S)
        wait = min(wait, max(self._cmd_peers_at + CMD_PEERS_CHECK_S - mono, 1e-3))
        if not self._gate.moving:
            return wait
        now = self._now()
        ages = [self._gate.age('scan', now), self._gate.age('odom', now)]
        if None in ages:
            return WATCHDOG_PERIOD_S
        left = self._gate.sensor_timeout_s - max(ages)
        return min(max(left, 1e-3), WATCHDOG_MAX_WAIT_S, wait)

    def _watchdog_loop(self) -> None:
        wait = WATCHDOG_PERIOD_S
        while not self._watchdog_stop.is_set():
            self._watchdog_wake.wait(wait)
            self._watchdog_wake.clear()
            if self._watchdog_stop.is_set():
                return
            try:
                self._on_watchdog()
            except Exception as exc:  # noqa: BLE001 - the watchdog must outlive a bad call
                if not self.context.ok():
                    return
                self.get_logger().error(f'watchdog: {exc!r}',
                                        throttle_duration_sec=LOG_THROTTLE_S)
            try:
                wait = self._watchdog_wait()
            except Exception:  # noqa: BLE001 - never longer than its old period then
                wait = WATCHDOG_PERIOD_S

    def _on_watchdog(self) -> None:
        if self._sim_time:
            self._check_clock()
        if self._listen_until is not None and time.monotonic() >= self._listen_until:
            waiting = not self._fleet_stop_heard and \
                time.monotonic() < self._listen_until + FLEET_STOP_WAIT_S and \
                self.count_publishers(FLEET_STOP_TOPIC) > 0
            if not waiting:
                self._listen_until = None
                self._gate.release('fleet_stop_listen')
        now = self._now()
        if self._gate.moving and self._gate.stale(now):
            # A long tick holds the control thread: the readings that came meanwhile wait in
            # their history. Take them (in order, under the loop's lock) before judging.
            self._control.poll(waited=True)
            now = self._now()
        if self._gate.watchdog(now):
            reasons = self._gate.holds() + self._gate.stale(now)
            self.get_logger().warning(f'watchdog stop: {"; ".join(reasons)}',
                                      throttle_duration_sec=LOG_THROTTLE_S)
        # after the stop: a graph query that raises or waits must not delay it
        if time.monotonic() - self._cmd_peers_at >= CMD_PEERS_CHECK_S:
            self._cmd_peers_at = time.monotonic()
            try:
                self._check_cmd_peers()
            except Exception as exc:  # noqa: BLE001 - a failed look keeps the last answer
                if self.context.ok():
                    self.get_logger().error(f'cmd_vel publisher check failed: {exc!r}',
                                            throttle_duration_sec=LOG_THROTTLE_S)

    def _check_cmd_peers(self) -> None:
        """
        Hold the robot while another node publishes on its cmd_vel (``allow_shared_cmd_vel``).

        The base would take both nodes' commands (a teleop left running, a second navigator for
        the same robot, a stray script): neither the clearance nor the stops hold then. A second
        node under this node's own name counts too (two navigators started for one robot, or
        one that crashed and whose writer DDS has not yet timed out). A writer of another
        message type (a Twist teleop on a TwistStamped cmd_vel) never reaches the base: logged
        only. Where the graph does not list this node's own writer (a chain of remaps the query
        resolves again), the look says nothing: logged, the last answer kept.
        """
        topic = self._cmd_pub.topic_name
        me = (self.get_namespace(), self.get_name())
        kind = self._cmd_pub.msg_type  # e.g. geometry_msgs.msg.TwistStamped
        own_type = f"{kind.__module__.split('.')[0]}/msg/{kind.__name__}"
        infos = self.get_publishers_info_by_topic(topic)
        writers = [((i.node_namespace, i.node_name), i.topic_type == own_type) for i in infos]
        mine = sum(1 for w, _ in writers if w == me)
        if mine == 0:
            self.get_logger().warning(f'the ROS graph does not list this node as a publisher of '
                                      f'{topic}: other publishers cannot be checked',
                                      throttle_duration_sec=60.0)
            return

        def names(nodes) -> tuple[str, ...]:
            return tuple(sorted({ns.rstrip('/') + '/' + name for ns, name in nodes}))

        peers = names([w for w, typed in writers if typed and w != me] + [me] * (mine - 1))
        other_type = names([w for w, typed in writers if not typed])
        if (peers, other_type) != self._cmd_peers:
            self._cmd_peers = (peers, other_type)
            if peers:
                self.get_logger().error(
                    f'other nodes publish on {topic}: {", ".join(peers)}; the base takes their '
                    'commands too' + ('' if self._settings.allow_shared_cmd_vel else
                                      ': holding the robot until they stop'))
            if other_type:
                self.get_logger().warning(
                    f'{", ".join(other_type)} publish another message type than {own_type} on '
                    f'{topic}: the base does not receive them (a Twist teleop?)')
            if not peers and not other_type:
                self.get_logger().info(f'no other node publishes on {topic} any more')
        if peers and not self._settings.allow_shared_cmd_vel:
            self._gate.hold('cmd_vel_shared', f'other nodes publish on {topic}: '
                            f'{", ".join(peers)} (stop them, or set allow_shared_cmd_vel; a '
                            'crashed navigator of this name times out on its own)')
        else:
            self._gate.release('cmd_vel_shared')

    def _check_clock(self) -> None:
        """
        Under sim time: hold the robot while ``/clock`` stands still for CLOCK_STALL_S.

        The control timer follows ``/clock`` and stands still with it, so the status then
        comes from here, once a second of steady time (before the first ``/clock`` too).
        """
        ros_ns, wall = self.get_clock().now().nanoseconds, time.monotonic()
        if ros_ns != self._clock_seen[0]:
            self._clock_seen = (ros_ns, wall)
            self._gate.release('clock')
            return
        if wall - self._clock_seen[1] <= CLOCK_STALL_S:
            return
        reason = f'/clock has not advanced for {CLOCK_STALL_S:g} s (use_sim_time)'
        self._gate.hold('clock', reason)
        if wall - self._stall_status_at >= 1.0:
            self._stall_status_at = wall
            state = 'stopped' if self._lifecycle == 'active' else self._lifecycle
            self._publish_status(state, reason, None, [], self.get_clock().now().to_msg(), {})

    def _snapshot(self, spec: ObservationSpec, now: float) -> tuple:
        """Copy what the tick needs under the lock: goal, odometry, scans (memory filled in)."""
        with self._lock:
            goal, odom = self._goal, self._odom
            scans, filled, remembered = None, 0, 0
            if self._scans is not None and self._scans.ready \
                    and self._scans.array.shape == (spec.frames, spec.beams):
                scans = self._scans.array.copy()
                if odom is not None and self._memory is not None and len(self._memory):
                    # (an empty memory, as always with scan_memory_s 0, fills nothing)
                    scans[-1], filled = self._memory.fill(scans[-1], odom[0], now)
            if self._memory is not None:
                remembered = len(self._memory)
            return goal, odom, scans, filled, remembered

    def _held_state(self) -> str:
        """Return the state a stopped robot reports: paused by the operator, or stopped."""
        return 'paused' if self._paused else 'stopped'

    def _tick(self) -> None:
        t0 = time.perf_counter()
        if self._sim_time:  # a tick that /clock ran: not stalled (the watchdog may not know yet)
            self._check_clock()
        self._control.poll()  # the odometry up to now
        self._fleet.poll()  # the neighbours' states up to now
        self._scan_pushed = False  # this tick uses them
        now = self._now()
        self._last_tick = now
        pipe = self._pipe
        s = self._settings
        stamp = self.get_clock().now().to_msg()
        odom_fresh = self._gate.age('odom', now) is not None \
            and self._gate.age('odom', now) < s.sensor_timeout_s
        if pipe is None or self._lifecycle != 'active':
            self._tick_not_active(s, stamp, odom_fresh, t0)
            return
        goal, odom, scans, filled, remembered = self._snapshot(pipe.spec, now)
        blocked = self._gate.holds() + self._gate.stale(now) + [
            r for r in [self._pose_input.stop_reason()] if r]
        scan_age = self._gate.age('scan', now)
        if scan_age is None or scan_age >= s.sensor_timeout_s:
            with self._lock:
                if self._scans is not None:
                    self._scans.clear()  # old frames must not fill the stack when scans return
        pose = vel = None
        if odom is not None and odom_fresh:
            pose, vel = self._pose_input.world_pose(), odom[1]
        neighbours, phantoms = self._neighbours(pose, scans, pipe)
        extra: dict = {'memory_points': remembered, 'memory_filled': filled}
        if goal is None:
            if self._ended:
                state, reason = self._ended_state, self._ended
            elif self._reached is not None:
                state, reason = 'reached', 'goal reached, waiting for a new goal'
            else:
                state, reason = 'idle', 'no goal'
        elif blocked or scans is None or pose is None:
            self._gate.send(0.0, 0.0, now, stamp)
            self._progress.hold(now)
            if pipe.detours is not None:  # held, not stalled
                pipe.detours.hold(now)
            state, reason = self._held_state(), '; '.join(blocked) or 'no valid scan'
        else:
            try:
                if self._busy_s > 0:
                    _busy(self._busy_s)
                state, reason, extra = self._decide(pipe, goal, scans, pose, vel, neighbours,
                                                    stamp, extra)
            except Exception as exc:  # noqa: BLE001 - a robot must stop, not crash
                self._gate.send(0.0, 0.0, now, stamp)
                state, reason = 'stopped', f'internal error: {exc!r}'
                self.get_logger().error(f'tick failed: {exc!r}',
                                        throttle_duration_sec=LOG_THROTTLE_S)
            turning = state == 'stopped' and 'd_safe' in reason  # the robot's own doing
            if state == 'navigating' or turning:
                distance = extra.get('goal_distance') or 0.0
                detouring = (bool(extra.get('detour')), extra.get('detour_switches'))
                if detouring != self._detouring:  # plan length <-> straight, or a longer plan
                    self._detouring = detouring
                    self._progress.rebase(distance)
                stuck = self._progress.update(distance, now)
                if stuck:
                    self._end_goal('stuck', stuck + '; goal cancelled')
                    state, reason = 'stuck', self._ended
            elif state == 'stopped':
                self._progress.hold(now)
        with self._lock:
            if goal is not None and self._goal is None and self._ended:
                state, reason = self._ended_state, self._ended  # cancelled during this tick
        if pose is not None:  # after cmd_vel: the command goes out first
            self._publish_fleet_state(s, stamp, pose, vel)
        self._ticks += 1
        self._tick_ms = (time.perf_counter() - t0) * 1e3
        self._tick_ms_max = max(self._tick_ms_max, self._tick_ms)
        # An overrun on the node's clock (a simulated tick that took longer than the period).
        took = self._tick_ms * 1e-3 if not self._sim_time else self._now() - now
        if took > s.period:
            self._overruns += 1
        extra['phantoms'] = phantoms
        self._publish_status(state, reason, pose, neighbours, stamp, extra)
        self._end_tick(state, reason, neighbours)

    def _tick_not_active(self, s: NodeSettings, stamp, odom_fresh: bool, t0: float) -> None:
        """Unconfigured or inactive: no motion, but the status and the robot's fleet state."""
        pose = self._world_pose() if odom_fresh else None
        if pose is not None:  # it is still an obstacle to the others
            with self._lock:
                vel = self._odom[1] if self._odom is not None else (0.0, 0.0)
            self._publish_fleet_state(s, stamp, pose, vel)
        state = 'inactive' if self._lifecycle == 'inactive' else 'unconfigured'
        reason = f'lifecycle state {self._lifecycle}: ' + (
            'activate to drive' if state == 'inactive' else 'configure and activate to drive')
        self._tick_ms = (time.perf_counter() - t0) * 1e3
        self._publish_status(state, reason, pose, [], stamp, {})
        self._end_tick(state, reason, [])

    def _end_tick(self, state: str, reason: str, neighbours: list) -> None:
        self._view = (state, reason, [(n.name, n.pose[:2]) for n in neighbours])
        if state != self._last_state:
            self.get_logger().info(f'{state}: {reason}')
            self._last_state = state

    def _publish_fleet_state(self, s: NodeSettings, stamp, pose, vel) -> None:
        # where the robot says it is: its echo comes back from there (inactive too: a robot
        # carried while inactive must not read its own echo as another robot's, a name clash)
        data = conv.fleet_state_to_cdr(s.robot_name, stamp, pose,
                                       conv.world_velocity(pose[2], vel[0]), vel[1],
                                       s.world_frame)
        self._fleet.set_own_position(pose[:2], data)
        self._fleet_pub.publish(data)

    def _neighbours(self, pose, scans, pipe: Pipeline) -> tuple[list, list[str]]:
        """Fleet states the robot uses (nearest first) and the phantoms its scan refutes."""
        if pose is None:
            return [], []
        s = pipe.settings
        near = self._fleet.neighbours(pose[:2])
        if not near or scans is None or s.phantom_tolerance <= 0:
            return near, []
        c, sn = math.cos(pose[2]), math.sin(pose[2])
        rel = [(c * (n.pose[0] - pose[0]) + sn * (n.pose[1] - pose[1]),
                -sn * (n.pose[0] - pose[0]) + c * (n.pose[1] - pose[1])) for n in near]
        spec = pipe.spec
        fake = phantom_mask(rel, scans[-1], s.navigator.robot_radius, spec.range_min,
                            spec.range_max, s.phantom_tolerance)
        return ([n for n, f in zip(near, fake, strict=True) if not f],
                [n.name for n, f in zip(near, fake, strict=True) if f])

    def _decide(self, pipe: Pipeline, goal, scans, pose, vel, neighbours, stamp,
                extra: dict) -> tuple[str, str, dict]:
        """Observation -> core -> cmd_vel and plan; returns (state, reason, status extras)."""
        s = pipe.settings
        m = len(neighbours)
        detouring = False
        goal_used = goal
        if pipe.detours is not None:  # a stalled robot with a wall across its way: the carrot
            now = self._now()
            goal_used, detouring = pipe.detours.goal_of(
                now, pose, scans[-1], goal, [n.pose[:2] for n in neighbours], vel,
                self._gate.age('scan', now) or 0.0)
        obs = build_observation(
            scans[None], [pose], [vel], [goal_used], [[n.pose[:2] for n in neighbours]],
            [[n.velocity for n in neighbours]], [[True] * m], pipe.spec)
        decision = pipe.navigator.decide(obs)
        v, w = (float(x) for x in decision.cmd[0])
        code = int(decision.status[0])
        goal_yaw = self._goal_yaw
        turn = None
        if code == AT_GOAL and s.align_goal_heading and goal_yaw is not None:
            # At the goal: turn in place to its heading (a disc turning in place stays clear).
            turn = heading_command(pose[2], goal_yaw, s.goal_yaw_tolerance,
                                   s.navigator.follower.max_ang_vel)
            if turn is not None:
                v, w = 0.0, turn
        self._last_paths = (decision.path_rl[0], decision.path[0])
        if self._gate.stale(self._now()):  # a long tick: take the readings that came meanwhile
            self._control.poll(waited=True)  # (before the node's lock: the loop's lock first)
        with self._lock:  # zero if the goal was cancelled or the data expired meanwhile
            if self._goal != goal:
                v = w = 0.0
            v, w = self._gate.send(v, w, self._now(), stamp)
        if self._plan_pub.get_subscription_count():  # nobody reads it: nothing to build
            self._plan_pub.publish(conv.path_to_cdr(
                decision.path[0], pose, s.world_frame, stamp))
        extra = {**extra, 'cmd': [_num(v), _num(w)],
                 'k_rep': _num(float(decision.k_rep[0]), 6),
                 'core_ms': _num(decision.compute_ms),
                 'neighbours_used': int(decision.neighbours_used[0]),
                 'goal_distance': _num(float(decision.goal_distance[0])),
                 'detour': detouring}
        if pipe.detours is not None:  # a plan longer than the last one: progress rebased
            extra['detour_switches'] = int(pipe.detours.switches[0])
        if goal_yaw is not None:
            extra['goal_yaw'] = _num(goal_yaw)
        if turn is not None:
            return 'navigating', 'at the goal, turning in place to its heading', extra
        if code == AT_GOAL:
            with self._lock:
                if self._goal == goal:
                    self._reached, self._goal = goal, None
            return 'reached', 'within goal_tolerance of the goal', extra
        if code == REFINE_FAILED_STOP:
            self._refine_failures += 1
            return 'stopped', 'refinement cannot keep d_safe: turning in place', extra
        if code == INVALID_INPUT:
            return 'stopped', 'non-finite observation', extra
        if detouring:
            return 'navigating', 'detouring round a remembered wall', extra
        return 'navigating', 'following the refined path', extra

    # -- publishing -------------------------------------------------------------------------
    def _send_cmd(self, v: float, w: float, stamp=None) -> None:
        """
        Publish one command (only the gate calls this: it clamps and checks first).

        A tick's command carries the tick's stamp (the status's ``stamp``, which tools pair
        with it); the watchdog's zero is stamped when it is sent.
        """
        if stamp is None:
            stamp = self.get_clock().now().to_msg()
        self._cmd_pub.publish(conv.twist_to_cdr(
            v, w, self._settings.cmd_vel_stamped, stamp, BASE_FRAME))
        if (v != 0.0 or w != 0.0) and not self._gate.moving:
            self._watchdog_wake.set()  # it slept as for a standing robot (_watchdog_wait)

    def _publish_status(self, state: str, reason: str, pose, neighbours: list, stamp,
                        extra: dict) -> None:
        if not self._status_pub.get_subscription_count():
            return  # nobody reads it (volatile: a later reader gets the next one)
        goal = self._goal or self._reached
        pipe = self._pipe
        # Built as the dataclass (the schema), not as a dict for from_dict to check: the fields
        # are this method's own, and checking them cost the tick ~0.1 ms here.
        used = sorted(neighbours, key=lambda n: n.name)
        status = NavigatorStatus(
            robot=self._settings.robot_name, state=state, reason=reason,
            policy='' if pipe is None else str(pipe.policy_file),
            goal=None if goal is None else [_num(goal[0]), _num(goal[1])],
            pose=None if pose is None else [_num(p) for p in pose],
            fleet=[n.name for n in used],
            stamp=_num(conv.stamp_to_sec(stamp), 9), scan_stamp=_num(self._scan_stamp, 9),
            tick_ms=_num(self._tick_ms), tick_ms_max=_num(self._tick_ms_max),
            ticks=self._ticks, overruns=self._overruns, bad_messages=dict(self._bad),
            **{k: extra[k] for k in DECISION_FIELDS if k in extra},
            extra={'holds': self._gate.holds(), 'watchdog_stops': self._gate.watchdog_stops,
                   'fleet_refused': self._fleet.refused(), 'lifecycle': self._lifecycle,
                   'paused': self._paused, 'fleet_stop': self._fleet_stopped,
                   # the header stamps [s] of the neighbour states used, in fleet's order
                   'fleet_stamps': [_num(n.stamp, 9) for n in used],
                   **{k: v for k, v in extra.items() if k not in DECISION_FIELDS}})
        self._status_pub.publish(conv.string_to_cdr(status.to_json()))

    def _operator_view(self) -> NavigatorView:
        """Return what /diagnostics and navigator/markers show (HealthOutput's timers ask)."""
        now = self._now()
        s = self._settings
        state, reason, neighbours = self._view
        scan_age, odom_age = self._gate.age('scan', now), self._gate.age('odom', now)
        fresh = odom_age is not None and odom_age < s.sensor_timeout_s
        refused = self._fleet.refused()
        paths = self._last_paths if self._goal is not None else (None, None)
        pipe = self._pipe
        policy = '-' if pipe is None else str(pipe.policy_file)
        counters = HealthCounters(
            stamp=now, ticks=self._ticks, overruns=self._overruns,
            refine_failures=self._refine_failures,
            fleet_rejects=fleet_rejects(refused) + self._bad['fleet'],
            bad_messages=sum(n for k, n in self._bad.items() if k != 'fleet')
            + self._pose_input.bad_fixes, name_clashes=refused.get('name_clash', 0))
        return NavigatorView(
            robot=s.robot_name, world_frame=s.world_frame, state=state, reason=reason,
            scan_age_s=scan_age, odom_age_s=odom_age,
            pose=self._pose_input.world_pose() if fresh else None,
            goal=self._goal or self._reached, neighbours=neighbours, counters=counters,
            tick_ms=self._tick_ms, tick_ms_max=self._tick_ms_max,
            control_rate_hz=s.control_rate_hz, sensor_timeout_s=s.sensor_timeout_s,
            robot_radius=s.navigator.robot_radius, d_safe=s.navigator.d_safe,
            goal_tolerance=s.navigator.goal_tolerance, policy_path=paths[0],
            refined_path=paths[1], extra=(
                ('Fleet-state refusals', ', '.join(f'{k} {n}' for k, n in refused.items()) or '-'),
                ('Holds', '; '.join(self._gate.holds()) or '-'),
                ('Lifecycle', self._lifecycle),
                ('Policy', policy)), faults=tuple(self._gate.holds(FAULT_HOLDS)))

    def stop_robot(self) -> None:
        """Shutdown: zero now and for good (the tick thread may still be running)."""
        self._gate.hold('shutdown', 'shutting down')
        if self._gate.moving or self._goal is not None:
            self._gate.stop()
            self._cmd_pub.wait_for_all_acked(Duration(seconds=SHUTDOWN_ACK_S))
