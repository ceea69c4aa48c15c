"""
The navigator node's parameters: the table, which are read-only while running, and the settings.

ROS-free apart from :mod:`gnn_rl_nav.ros.params` (the descriptor builder): the node declares
:data:`PARAMETERS`, passes their values to :func:`settings_from_values` and refuses a live change
of a :data:`READ_ONLY` one with :data:`READ_ONLY` 's reason.

The robot model (``robot_model: auto | burger | waffle | waffle_pi | custom``,
:mod:`gnn_rl_nav.core.robot`; ``auto``, the default, is ``$TURTLEBOT3_MODEL``, burger where it
is unset) sets the hard limits: ``max_lin_vel`` / ``max_ang_vel`` / ``robot_radius`` 0.0 take the
model's numbers, a speed above the model's is refused, a radius below it too; ``custom`` takes
the three values as given (each > 0).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import os

from gnn_rl_nav.core.fleet_filter import FleetFilterSettings
from gnn_rl_nav.core.observation import check_mount, NO_MOUNT, ObservationSpec
from gnn_rl_nav.core.robot import (
    AUTO_MODEL,
    BURGER,
    CUSTOM_MODEL,
    DEFAULT_MODEL,
    model_from_env,
    ROBOT_MODELS,
    robot_spec,
    RobotSpec,
)
from gnn_rl_nav.core.runtime import INFERENCE
from gnn_rl_nav.core.scan_memory import ScanMemorySettings
from gnn_rl_nav.core.settings import (
    FollowerSettings,
    K_REP_MODES,
    METHODS,
    NavigatorSettings,
    REFINE_SOLVERS,
)
from gnn_rl_nav.ros.params import ParamSpec

_NAV = NavigatorSettings()
_MEM = ScanMemorySettings()
_FLEET = FleetFilterSettings()
ROBOT_MODEL_CHOICES = (AUTO_MODEL, *ROBOT_MODELS, CUSTOM_MODEL)
PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec('method', _NAV.method, 'pipeline variant', choices=METHODS),
    ParamSpec('policy', '', "policy file; '' = the shipped one for the method"),
    ParamSpec('inference', 'auto',
              "network backend: 'onnx' runs the .onnx exported beside the policy file "
              "(onnxruntime, no torch), 'torch' the .pt with torch, 'auto' onnx when it exists",
              choices=INFERENCE),
    ParamSpec('k_rep_mode', _NAV.k_rep_mode,
              "APF coefficient source: 'policy' uses the policy's k_rep, 'scale' multiplies it "
              "by k_rep, 'fixed' replaces it by k_rep", choices=K_REP_MODES),
    ParamSpec('k_rep', _NAV.k_rep,
              'APF coefficient: factor [-] (k_rep_mode scale) or coefficient [m^3] (fixed)',
              0.0, 100.0),
    ParamSpec('r_safe', _NAV.r_safe, 'APF safety radius R_safe (Eq. 9) [m]', 0.0, 5.0),
    ParamSpec('apf_tangential', _NAV.apf_tangential,
              'clockwise term of the APF, times the repulsion (not in the paper; every robot '
              'turns the same way around what is ahead) [-]', 0.0, 2.0),
    ParamSpec('apf_goal_radius', _NAV.apf_goal_radius,
              'the APF fades within this distance of the goal, by (distance / this)^2, so a '
              'neighbour parked beside the goal does not push the path off it (after Ge and '
              'Cui; not in the paper); 0 = off [m]', 0.0, 5.0),
    ParamSpec('apf_max_shift', _NAV.apf_max_shift,
              'cap on the APF displacement of one path point: smaller bends the paths less '
              'and passes the neighbours closer [m]', 0.0, 1.0),
    ParamSpec('apf_predict_s', _NAV.apf_predict_s,
              'the APF pushes the path from where each neighbour (its fleet state and the scan '
              'points on its body) will be when the robot reaches each path point at full '
              "speed, up to this far ahead (not in the paper); 0 = the paper's static field [s]",
              0.0, 10.0),
    ParamSpec('max_lookahead', _NAV.follower.max_lookahead,
              'the follower steers at the point this far along the path where the straight '
              'line to it keeps d_safe from every scan point and neighbour (else nearer, down '
              'to 0.3 m; gnn-rl-apf-lagrangian only; not in the paper); 0.3 = off [m]', 0.3, 2.0),
    ParamSpec('guard_horizon', _NAV.follower.guard_horizon,
              'a robot already inside d_safe of a scan point or neighbour takes no forward speed '
              'whose arc over this long would bring it nearer; it turns away from its nearest '
              'points and drives out (gnn-rl-apf-lagrangian only; not in the paper); 0 = off '
              '[s]', 0.0, 2.0),
    ParamSpec('detour', _NAV.detour,
              'a robot that stalls with a remembered wall across its way detours round it '
              '(a planned way through the cells it has not seen blocked; not in the paper)'),
    ParamSpec('d_safe', 0.0,
              "clearance every refined path segment (the robot centre's) keeps from scan points "
              "and neighbours (Eq. 12) [m], above the robot radius; 0 = the model's (burger "
              '0.2, a larger model the same margin beyond its body: waffle and waffle pi 0.315)',
              0.0, 2.0),
    ParamSpec('refine_solver', _NAV.refine_solver, 'refinement backend', choices=REFINE_SOLVERS),
    ParamSpec('robot_model', DEFAULT_MODEL,
              'the robot: sets the hard speed limits and the radius (auto: $TURTLEBOT3_MODEL, '
              'burger where it is unset; custom: robot_radius, max_lin_vel and max_ang_vel as '
              'given); read-only while running',
              choices=ROBOT_MODEL_CHOICES),
    ParamSpec('max_lin_vel', 0.0,
              "largest forward speed [m/s]; 0 = the robot model's, never above it", 0.0, 2.0),
    ParamSpec('max_ang_vel', 0.0,
              "largest turn rate [rad/s]; 0 = the robot model's, never above it", 0.0, 10.0),
    ParamSpec('robot_radius', 0.0,
              "robot radius R_s [m]; neighbours are discs of this radius; 0 = the robot "
              "model's, never below it", 0.0, 2.0),
    ParamSpec('goal_tolerance', _NAV.goal_tolerance, 'arrival radius [m], > 0', 0.0, 5.0),
    ParamSpec('max_goal_distance', 50.0,
              'goals farther than this from the robot are refused (and stop it) [m]',
              0.0, 10000.0),
    ParamSpec('stuck_timeout_s', 30.0,
              'no progress toward the goal for this long: state stuck, robot stopped [s]',
              0.0, 3600.0),
    ParamSpec('stuck_progress_m', 0.1,
              'progress means the goal distance shrank by this much [m]', 0.0, 10.0),
    ParamSpec('control_rate_hz', 10.0, 'tick rate of the control loop [Hz]', 1.0, 100.0),
    ParamSpec('tick_on_scan', True,
              'also run the tick as soon as a scan arrives (lowest scan-to-command latency)'),
    ParamSpec('sensor_timeout_s', 0.5, 'scan or odometry older than this stops the robot [s]',
              0.0, 10.0),
    # Off by default: the remembered returns also fill the policy's newest frame, and in a
    # fleet the returns of a neighbour that drove on stay there as ghosts (replaying bags/
    # circle4_small with 3.0 s changed the commands of 84 of 98 ticks with the same inputs).
    ParamSpec('scan_memory_s', 0.0,
              'returns are remembered this long as obstacles where later scans read no return '
              '(0: off) [s]', 0.0, 60.0),
    ParamSpec('blind_fault_range', _MEM.fault_range,
              'a scan losing every return right after one nearer than this is a blind sensor: '
              'stop until it returns something [m]', 0.0, 100.0),
    ParamSpec('require_first_return', _MEM.require_first_return,
              'a scan without a return before the LiDAR has returned anything since start-up '
              'is a blind sensor too: stop until it returns something (false: a robot with '
              "nothing within the LiDAR's reach at start-up may drive)"),
    ParamSpec('comm_radius', ObservationSpec().comm_radius,
              'neighbours farther than this are left out [m]', 0.0, 50.0),
    ParamSpec('max_neighbours', ObservationSpec().max_neighbours,
              'K, the most neighbours the policy sees [-]', 0, 64),
    ParamSpec('fleet_timeout_s', 1.0,
              'fleet states stamped longer ago than this (or this far ahead) are dropped [s]',
              0.0, 60.0),
    ParamSpec('fleet_max_rate_hz', 30.0, 'most fleet states taken per robot name [Hz]',
              0.1, 1000.0),
    ParamSpec('fleet_max_names', _FLEET.max_names,
              'most robot names kept (the nearest win) [-]', 1, 100000),
    ParamSpec('fleet_max_speed', _FLEET.max_speed,
              'a fleet state that moved faster than this since its last one is refused [m/s]',
              0.0, 100.0),
    ParamSpec('phantom_tolerance', 0.3,
              'a claimed neighbour in clear LiDAR sight with no return within this of its disc '
              'is ignored [m]; 0 = no phantom check', 0.0, 5.0),
    ParamSpec('initial_pose', [0.0, 0.0, 0.0],
              'where the odom frame starts in the world frame: [x [m], y [m], yaw [rad]]; '
              'read-only while running'),
    ParamSpec('robot_name', '',
              "name on /fleet/states; '' = the namespace without '/' (else the node name); "
              'read-only while running'),
    ParamSpec('world_frame', 'map',
              'shared world frame of goals, plan and fleet states; read-only while running'),
    ParamSpec('cmd_vel_stamped', True,
              'publish geometry_msgs/TwistStamped (Turtlebot3 on Jazzy); false: Twist; '
              'read-only while running'),
    ParamSpec('autostart', True,
              'configure and activate the lifecycle node at start (false: wait for '
              'configure / activate, e.g. from a launch file); read-only'),
    ParamSpec('align_goal_heading', False,
              "at the goal, turn in place to the goal pose's heading (a goal without an "
              'orientation is reached as before)'),
    ParamSpec('goal_yaw_tolerance', 0.1,
              'heading error that counts as aligned (align_goal_heading) [rad]', 0.01, math.pi),
    ParamSpec('scan_mount', [0.0, 0.0, 0.0],
              "the LiDAR's pose in the robot's base frame [x [m], y [m], yaw [rad]]: each "
              "return is moved to the base's centre, where the policy sees from (Turtlebot3 "
              'burger [-0.032, 0.0, 0.0], waffle and waffle_pi [-0.064, 0.0, 0.0]; '
              '[0, 0, 0]: scans taken at the centre, as the fake world casts them by default)'),
    ParamSpec('allow_shared_cmd_vel', False,
              'drive while another node publishes on this cmd_vel too (false: hold the robot '
              'and report a fault while one does: the base would take both commands)'),
)
PARAMETER_NAMES = tuple(p.name for p in PARAMETERS)

#: Parameters a running navigator refuses to change, and why.
READ_ONLY: dict[str, str] = {
    'cmd_vel_stamped': "the base's cmd_vel subscriber has one message type: switching would "
                       'leave it without commands, even the stop',
    'robot_name': "it is this robot's identity on /fleet/states: others would see a new robot "
                  'and keep the old one until it times out',
    'world_frame': 'goals, plans and every fleet state are in this frame',
    'initial_pose': 'it would teleport the world pose of a robot that did not move',
    'robot_model': 'the hardware does not change while running',
    'autostart': 'it only decides how the node starts',
}


def read_only_refusal(name: str) -> str:
    """Return why a live change of ``name`` is refused ('' if it may change)."""
    why = READ_ONLY.get(name)
    return f'{name} is read-only while running ({why}); restart the navigator' if why else ''


@dataclass(frozen=True)
class NodeSettings:
    """Everything the parameters decide; built (and validated) from their values at once."""

    navigator: NavigatorSettings
    policy: str  # as given; '' = the shipped one
    robot: RobotSpec  # hard limits: the last clamp before cmd_vel, odometry plausibility
    robot_model: str
    max_goal_distance: float  # [m]
    stuck_timeout_s: float  # [s]
    stuck_progress_m: float  # [m]
    control_rate_hz: float  # [Hz]
    tick_on_scan: bool
    sensor_timeout_s: float  # [s]
    memory: ScanMemorySettings
    comm_radius: float  # [m]
    max_neighbours: int
    fleet: FleetFilterSettings
    phantom_tolerance: float  # [m]
    initial_pose: tuple[float, float, float]  # [m, m, rad]
    robot_name: str
    world_frame: str
    cmd_vel_stamped: bool
    inference: str = 'auto'  # core.runtime.INFERENCE
    autostart: bool = True
    align_goal_heading: bool = False
    goal_yaw_tolerance: float = 0.1  # [rad]
    allow_shared_cmd_vel: bool = False
    scan_mount: tuple[float, float, float] = NO_MOUNT  # [m, m, rad] LiDAR in the base frame

    @property
    def period(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate_hz

    @property
    def fleet_timeout_s(self) -> float:
        return self.fleet.timeout_s


def _positive(name: str, value: float, unit: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f'{name} must be > 0 [{unit}], got {value}')
    return value


def robot_limits(values: dict, env=None) -> tuple[str, RobotSpec, float, float]:
    """
    Return the robot model's hard limits and the speed limits the follower uses.

    :param env: the environment ``robot_model: auto`` reads (default ``os.environ``).
    :return: (model name, hard :class:`RobotSpec` (radius = the radius used), max_lin_vel
        [m/s], max_ang_vel [rad/s]); under ``auto`` the name says where it came from, e.g.
        ``'waffle_pi (TURTLEBOT3_MODEL)'``.
    :raises ValueError: a speed above the model's, a radius below it, an unknown model (or
        ``TURTLEBOT3_MODEL`` under ``auto``), or a ``custom`` model without its three numbers.
    """
    model, source = values['robot_model'], ''
    if model == AUTO_MODEL:
        model, source = model_from_env(os.environ if env is None else env)
    lin, ang, radius = (float(values[k]) for k in ('max_lin_vel', 'max_ang_vel', 'robot_radius'))
    if model == CUSTOM_MODEL:
        hard = RobotSpec(radius=_positive('robot_radius (robot_model custom)', radius, 'm'),
                         max_lin_vel=_positive('max_lin_vel (robot_model custom)', lin, 'm/s'),
                         max_ang_vel=_positive('max_ang_vel (robot_model custom)', ang,
                                               'rad/s'))
        return model, hard, hard.max_lin_vel, hard.max_ang_vel
    spec = robot_spec(model)
    label = f'{model} ({source})' if source else model
    for name, value, limit, unit in (('max_lin_vel', lin, spec.max_lin_vel, 'm/s'),
                                     ('max_ang_vel', ang, spec.max_ang_vel, 'rad/s')):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be >= 0 [{unit}] (0 = the model's), got {value}")
        if value > limit:
            raise ValueError(f'{name} {value:g} {unit} is above the {model} limit {limit:g} '
                             f'{unit} (robot_model {label}; use robot_model custom for other '
                             'hardware)')
    if not (math.isfinite(radius) and radius >= 0):
        raise ValueError(f"robot_radius must be >= 0 [m] (0 = the model's), got {radius}")
    if 0 < radius < spec.radius:
        raise ValueError(f'robot_radius {radius:g} m is below the {model} radius '
                         f'{spec.radius:g} m')
    hard = RobotSpec(radius=radius or spec.radius, max_lin_vel=spec.max_lin_vel,
                     max_ang_vel=spec.max_ang_vel)
    return label, hard, lin or spec.max_lin_vel, ang or spec.max_ang_vel


def model_d_safe(radius: float) -> float:
    """
    Return the ``d_safe`` [m] of a robot of ``radius`` [m] (``d_safe: 0``): the burger's 0.2 m.

    d_safe is measured from the robot's centre path, so a larger model (waffle pi: R 0.22 m,
    above the 0.2 m) keeps the burger's margin beyond its body, 0.2 - 0.105 = 0.095 m.
    """
    return _NAV.d_safe - BURGER.radius + radius


def check_d_safe(d_safe: float, radius: float, model: str) -> float:
    """Return ``d_safe`` [m], or raise ValueError when it does not clear the robot's body."""
    if not (math.isfinite(d_safe) and d_safe > radius):
        raise ValueError(
            f'd_safe {d_safe:g} m does not clear the robot itself: the refinement keeps the '
            f'robot centre d_safe from every scan point, so it must be above the radius '
            f"{radius:g} m of robot_model {model} (0 = the model's: {model_d_safe(radius):g} m)")
    return d_safe


def settings_from_values(values: dict, default_name: str) -> NodeSettings:
    """
    Build and validate the settings from parameter values.

    :param values: parameter name -> value, for every name of :data:`PARAMETERS`.
    :param default_name: the robot name to use when ``robot_name`` is ''.
    :raises ValueError: saying which value is wrong and why.
    """
    model, robot, lin, ang = robot_limits(values)
    follower = FollowerSettings(max_lin_vel=lin, max_ang_vel=ang,
                                max_lookahead=float(values['max_lookahead']),
                                guard_horizon=float(values['guard_horizon']))
    nav = NavigatorSettings(
        method=values['method'], k_rep_mode=values['k_rep_mode'], k_rep=values['k_rep'],
        r_safe=values['r_safe'],
        d_safe=check_d_safe(float(values['d_safe']) or model_d_safe(robot.radius), robot.radius,
                            model),
        apf_tangential=values['apf_tangential'], apf_goal_radius=values['apf_goal_radius'],
        apf_max_shift=values['apf_max_shift'], apf_predict_s=values['apf_predict_s'],
        detour=values['detour'],
        refine_solver=values['refine_solver'], robot_radius=robot.radius,
        goal_tolerance=values['goal_tolerance'], follower=follower)
    rate = _positive('control_rate_hz', values['control_rate_hz'], 'Hz')
    timeout = _positive('sensor_timeout_s', values['sensor_timeout_s'], 's')
    fleet_timeout = _positive('fleet_timeout_s', values['fleet_timeout_s'], 's')
    max_goal = _positive('max_goal_distance', values['max_goal_distance'], 'm')
    stuck = _positive('stuck_timeout_s', values['stuck_timeout_s'], 's')
    progress = float(values['stuck_progress_m'])
    if not (math.isfinite(progress) and progress >= 0):
        raise ValueError(f'stuck_progress_m must be >= 0 [m], got {progress}')
    memory = ScanMemorySettings(memory_s=float(values['scan_memory_s']),
                                fault_range=float(values['blind_fault_range']),
                                require_first_return=bool(values['require_first_return']))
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
    comm = float(values['comm_radius'])
    fleet = FleetFilterSettings(
        timeout_s=fleet_timeout, future_s=min(fleet_timeout, 0.25),
        max_rate_hz=float(values['fleet_max_rate_hz']),
        max_names=int(values['fleet_max_names']), max_speed=float(values['fleet_max_speed']),
        comm_radius=comm, keep_radius=comm + 1.5)
    phantom = float(values['phantom_tolerance'])
    if not (math.isfinite(phantom) and phantom >= 0):
        raise ValueError(f'phantom_tolerance must be >= 0 [m], got {phantom}')
    return NodeSettings(
        navigator=nav, policy=values['policy'].strip(), robot=robot, robot_model=model,
        max_goal_distance=max_goal, stuck_timeout_s=stuck, stuck_progress_m=progress,
        control_rate_hz=rate, tick_on_scan=bool(values['tick_on_scan']),
        sensor_timeout_s=timeout, memory=memory, comm_radius=comm,
        max_neighbours=int(values['max_neighbours']), fleet=fleet, phantom_tolerance=phantom,
        initial_pose=pose, robot_name=name, world_frame=world_frame,
        cmd_vel_stamped=bool(values['cmd_vel_stamped']), inference=values['inference'],
        autostart=bool(values['autostart']),
        align_goal_heading=bool(values['align_goal_heading']),
        goal_yaw_tolerance=_positive('goal_yaw_tolerance', values['goal_yaw_tolerance'], 'rad'),
        allow_shared_cmd_vel=bool(values['allow_shared_cmd_vel']),
        scan_mount=check_mount(values['scan_mount'], robot.radius))
