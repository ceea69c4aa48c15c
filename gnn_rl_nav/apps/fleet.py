"""
:func:`run_fleet`: the headless fleet over real DDS that ``record``, ``demo``, ``bench fleet`` run.

It picks an isolated ROS domain (:func:`gnn_rl_nav.apps.launch.ros_domain`: ``ROS_DOMAIN_ID`` if
set, else a free id derived from the pid, held with a lock file that the tests and benchmarks
share), with local discovery only and ROS logs under the run's log folder; starts the fake world
(``fake_robot`` in ``sim`` mode) and one ``navigator`` process per robot (namespace ``/tb3_i``,
``config/navigator.yaml``, its ``initial_pose`` = its start in the world); waits until every
navigator reports; subscribes (serialized, ``raw=True``) to every robot's ``scan``, ``odom``,
``cmd_vel``, ``goal_pose``, ``plan`` and ``navigator/status``, ``/fleet/states`` and
``/fake_world/status`` with a QoS that matches what their publishers offer (recorded as the
topics' offered QoS profiles); tells the fake world to send the goals; and stops when every
robot has arrived or collided, at the time limit, or when a process dies. The bag's
``metadata.yaml`` carries, under ``custom_data`` (key ``gnn_rl_nav``), the world, the
navigators' parameters and the policy's SHA-256, so a replay can rebuild the same navigators.

The steps of :func:`run_fleet`: :func:`_plan` (world, method, policy, parameters),
:func:`_start_processes`, :func:`_wait_for_start`, :func:`_drive` (record, send the goals,
:func:`_watch` until the end), :func:`_stop` (navigators first, then the world).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import hashlib
import importlib.util
import json
import math
import os
from pathlib import Path
import tempfile
import time

from gnn_rl_nav.apps.launch import (
    environment,
    machine_cpu,
    node_command,
    Process,
    ros_args,
    ros_domain,
    ros_env,
    stop_all,
)
from gnn_rl_nav.apps.participant import Participant
from gnn_rl_nav.core.robot import ROBOT_MODELS
from gnn_rl_nav.core.status import NavigatorStatus, WorldStatus

RUN_KEY = 'gnn_rl_nav'  # custom_data key of the run description in metadata.yaml
ROBOT_TOPICS = ('scan', 'odom', 'cmd_vel', 'goal_pose', 'plan', 'navigator/status')
GLOBAL_TOPICS = ('/fleet/states', '/fake_world/status')
WORLD_NODE = 'fake_world'
START_TIMEOUT_S = 120.0  # [s] process start (torch imports on a busy 2-core machine)
LINGER_S = 1.0  # [s] recorded after the end (the final zero commands)


# -- small helpers ---------------------------------------------------------------------------
def default_method() -> str:
    """Return the node's default method when the refinement exists, else the APF variant."""
    if importlib.util.find_spec('gnn_rl_nav.core.refine') is None:
        return 'gnn-rl-apf'
    from gnn_rl_nav.core.navigator import NavigatorSettings

    return NavigatorSettings().method


def shipped_policy() -> Path | None:
    """Return the shipped policy file of the APF variants, or None when there is none yet."""
    from gnn_rl_nav.resources import policy_path

    try:
        return policy_path('gnn-rl-apf.pt')
    except FileNotFoundError:
        return None


def percentile(values: list[float], q: float, digits: int = 3) -> float | None:
    """Linear-interpolated ``q``-th percentile, rounded; None for no values."""
    if not values:
        return None
    values = sorted(values)
    k = (len(values) - 1) * q / 100.0
    lo, hi = math.floor(k), math.ceil(k)
    return round(values[lo] + (values[hi] - values[lo]) * (k - lo), digits)


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, 'rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            digest.update(block)
    return digest.hexdigest()


def bag_size(path: Path) -> int:
    """Total size [bytes] of a bag directory's files."""
    return sum(p.stat().st_size for p in Path(path).rglob('*') if p.is_file())


def _last_line(text: str) -> str:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return lines[-1][-300:] if lines else '(no output)'


def _exited(dead: list[Process]) -> str:
    return '; '.join(f'{p.name} exited with {p.proc.returncode}: {_last_line(p.tail())}'
                     for p in dead)


# -- configuration and result ----------------------------------------------------------------
@dataclass
class FleetConfig:
    """
    One fleet run.

    :ivar world: world file or name in ``config/worlds/``.
    :ivar policy: policy file for every navigator (None: the shipped one).
    :ivar method: navigator method (None: :func:`default_method`).
    :ivar navigator_params: extra ``-p`` parameters of every navigator.
    :ivar world_params: extra ``-p`` parameters of the fake world.
    :ivar robot_model: the Turtlebot3 model the world simulates and every navigator is told
        (``robot_model`` of both: its body radius, speed limits and ``d_safe``).
    :ivar scan_mount: where each LiDAR sits in its robot's base frame (x [m], y [m], yaw [rad]),
        ``scan_mount`` of the world and of every navigator; None: the centre.
    :ivar timeout_s: [s] after the goals are sent before the run is stopped.
    :ivar run_for_s: [s] stop this long after the goals even if robots are still driving
        (benchmarks); None: run until done or ``timeout_s``.
    :ivar deadline: time.monotonic() by which the whole run (start-up included) must end.
    :ivar bag: bag directory to record into (must not exist); None: no recording.
    :ivar log_dir: folder of the processes' logs (None: a temp folder).
    """

    world: str = 'circle4'
    robots: int | None = None
    seed: int | None = None
    policy: Path | None = None
    method: str | None = None
    navigator_params: dict = field(default_factory=dict)
    world_params: dict = field(default_factory=dict)
    robot_model: str = 'burger'
    scan_mount: tuple[float, float, float] | None = None
    timeout_s: float = 120.0
    run_for_s: float | None = None
    start_timeout_s: float = START_TIMEOUT_S
    deadline: float | None = None
    bag: Path | None = None
    compress: bool = True
    log_dir: Path | None = None
    quiet: bool = False


@dataclass
class FleetResult:
    """What happened in a run (see :func:`run_fleet`)."""

    outcome: str  # completed | collision | timeout | stopped | start failed | process died
    reason: str
    world: dict  # WorldSpec.to_dict()
    method: str
    policy: str
    domain_id: int
    world_status: WorldStatus | None  # the last /fake_world/status
    world_history: list  # [WorldStatus, ...] every /fake_world/status received, in order
    navigator_status: dict  # robot name -> the last NavigatorStatus
    navigator_history: dict  # robot name -> [(arrival monotonic time [s], NavigatorStatus)]
    start_s: float  # [s] from the first process to every navigator reporting
    run_s: float  # [s] from the goals to the end
    goals_sent: bool
    bag: Path | None
    bag_counts: dict  # topic -> messages recorded
    log_dir: Path
    commands: list  # the processes' command lines
    return_codes: dict  # process name -> exit status
    cpu_run_s: dict = field(default_factory=dict)  # process name -> CPU time [s] in the run
    machine_busy: float | None = None  # busy fraction of all the machine's cores in the run

    @property
    def completed(self) -> bool:
        return self.outcome == 'completed'


# -- the run's own ROS participant -----------------------------------------------------------
class FleetMonitor(Participant):
    """The run's own rclpy context: statuses, the parameter client, the recorder."""

    def __init__(self, domain_id: int, robot_names: list[str]):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        super().__init__(domain_id, 'fleet_monitor')
        self.world_history: list[WorldStatus] = []
        self.bad_messages = 0  # statuses that did not parse (counted, not raised)
        self.nav_history: dict[str, list] = {n: [] for n in robot_names}
        self.writer = None
        self._subs = []
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(String, '/fake_world/status', self._on_world, qos)
        for name in robot_names:
            self.node.create_subscription(
                String, f'/{name}/navigator/status',
                lambda m, n=name: self._on_nav(n, m), qos)
        self.start('fleet_monitor')

    def _on_world(self, msg) -> None:
        try:
            status = WorldStatus.from_json(msg.data)
        except ValueError:
            self.bad_messages += 1
            return
        with self.lock:
            self.world_history.append(status)

    def _on_nav(self, name: str, msg) -> None:
        try:
            status = NavigatorStatus.from_json(msg.data)
        except ValueError:
            self.bad_messages += 1
            return
        with self.lock:
            self.nav_history[name].append((time.monotonic(), status))

    def status_diagnosis(self) -> str:
        """
        Say what the monitor sees of the status topics, for a start that timed out.

        Whether the publishers exist in the DDS graph (a process up but not discovered is
        another fault than one that never publishes) and how many statuses did not parse.
        """
        topics = ['/fake_world/status'] + [f'/{n}/navigator/status' for n in self.nav_history]
        counts = {t: self.node.count_publishers(t) for t in topics}
        silent = [t for t, n in counts.items() if n == 0]
        found = len(counts) - len(silent)
        text = f' ({found} of {len(counts)} status topics have a publisher in the DDS graph'
        text += f"; none on {', '.join(silent)}" if silent else ''
        return text + f'; {self.bad_messages} statuses did not parse)'

    def world(self) -> WorldStatus | None:
        with self.lock:
            return self.world_history[-1] if self.world_history else None

    def last_nav(self) -> dict:
        with self.lock:
            return {n: h[-1][1] for n, h in self.nav_history.items() if h}

    def record(self, writer, topics: list[str], wait_s: float = 10.0) -> list[str]:
        """Subscribe (serialized) to ``topics`` once they have publishers; returns the missing."""
        from gnn_rl_nav.ros.bag import message_class, offered_qos, recording_qos

        self.writer = writer
        pending = list(topics)
        deadline = time.monotonic() + wait_s
        while pending and time.monotonic() < deadline:
            for topic in list(pending):
                infos = self.node.get_publishers_info_by_topic(topic)
                if not infos:
                    continue
                type_name = infos[0].topic_type
                offered = [offered_qos(i.qos_profile) for i in infos]
                # Under the writers' lock: adding a topic writes its schema and channel
                # records into the MCAP stream, which the executor's thread is already
                # writing the earlier topics' messages to (interleaved, the file was corrupt).
                with self.lock:
                    writer.add_topic(topic, type_name, offered)
                sub = self.node.create_subscription(
                    message_class(type_name), topic,
                    lambda data, t=topic: self._on_raw(t, data), recording_qos(offered),
                    raw=True)
                self._subs.append((sub, len(infos)))
                pending.remove(topic)
            time.sleep(0.05)
        # Wait until each subscription has matched the publishers it was made for.
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and any(
                s.get_publisher_count() < n for s, n in self._subs):
            time.sleep(0.02)
        return pending

    def _on_raw(self, topic: str, data: bytes) -> None:
        stamp = time.time_ns()
        with self.lock:
            if self.writer is not None:
                self.writer.write(topic, stamp, data)

    def set_world_parameter(self, name: str, value, timeout: float = 20.0) -> str:
        """Set a parameter of the fake world; returns '' on success, else the reason."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = self.node.create_client(SetParameters, f'/{WORLD_NODE}/set_parameters')
        deadline = time.monotonic() + timeout
        while not client.service_is_ready():
            if time.monotonic() > deadline:
                return 'the fake world parameter service did not appear'
            time.sleep(0.02)
        future = client.call_async(SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg()]))
        while not future.done():
            if time.monotonic() > deadline:
                return 'no answer from the fake world parameter service'
            time.sleep(0.02)
        result = future.result().results[0]
        return '' if result.successful else result.reason or 'refused'

    def stop_recording(self) -> None:
        with self.lock:
            self.writer = None
        for sub, _ in self._subs:
            self.node.destroy_subscription(sub)
        self._subs.clear()

    def close(self) -> None:
        self.stop_recording()
        super().close()


# -- the steps of a run ----------------------------------------------------------------------
@dataclass
class _Plan:
    """What a run will start: the world, the method and policy, every process's parameters."""

    spec: object  # gnn_rl_nav.sim.world_file.WorldSpec
    method: str
    policy: Path
    params_file: Path
    log_dir: Path
    nav_params: dict
    world_params: dict


@dataclass
class _Run:
    """What a run did so far (filled in step by step)."""

    t_start: float
    procs: list = field(default_factory=list)
    monitor: FleetMonitor | None = None
    writer: object = None  # gnn_rl_nav.ros.bag.BagWriter
    outcome: str = 'stopped'
    reason: str = ''
    start_s: float | None = None
    run_t0: float | None = None
    goals_sent: bool = False
    cpu_run: dict = field(default_factory=dict)
    machine_busy: float | None = None
    codes: dict = field(default_factory=dict)


def _plan(cfg: FleetConfig) -> _Plan:
    """Resolve the world, the method and the policy; write every process's parameters."""
    from gnn_rl_nav.resources import config_path
    from gnn_rl_nav.sim.world_file import load_world

    spec = load_world(cfg.world, cfg.robots, cfg.seed)
    method = cfg.method or default_method()
    policy = Path(cfg.policy).expanduser().resolve() if cfg.policy else shipped_policy()
    if policy is None:
        raise FileNotFoundError('no shipped policy gnn_rl_nav/policies/gnn-rl-apf.pt yet; '
                                'give one with --policy')
    if not policy.is_file():
        raise ValueError(f'policy file {policy} does not exist')
    log_dir = Path(cfg.log_dir or tempfile.mkdtemp(prefix='gnn_rl_nav_fleet_'))
    log_dir.mkdir(parents=True, exist_ok=True)
    # The fake world's LiDAR is simulated (it cannot be dead), and the paper's open maps start
    # robots beyond its 3.5 m reach: on a robot the node's default holds such a robot until its
    # LiDAR returns something (require_first_return); `--param require_first_return:=true`
    # runs the default here too (circle 6: one robot waited 26 s for a neighbour to come near).
    mount = {} if cfg.scan_mount is None else {'scan_mount': [float(v) for v in cfg.scan_mount]}
    nav_params = {'method': method, 'policy': str(policy), 'robot_model': cfg.robot_model,
                  'require_first_return': False, **mount, **cfg.navigator_params}
    world_params = {'mode': 'sim', 'world': spec.source, 'send_goals': False,
                    'robot_model': cfg.robot_model, **mount,
                    **({'robots': cfg.robots} if cfg.robots else {}),
                    **({'seed': cfg.seed} if cfg.seed is not None else {}), **cfg.world_params}
    return _Plan(spec, method, policy, config_path('navigator.yaml'), log_dir, nav_params,
                 world_params)


def _start_processes(plan: _Plan, env: dict) -> list[Process]:
    """Start the fake world (first in the list), then one navigator per robot."""
    world = node_command('fake_robot', 'gnn_rl_nav.ros.fake_robot_node') + ros_args(
        node_name=WORLD_NODE, params=plan.world_params)
    procs = [Process(WORLD_NODE, world, env, plan.log_dir)]
    for name, start in zip(plan.spec.names, plan.spec.starts, strict=True):
        nav = node_command('navigator', 'gnn_rl_nav.ros.navigator_node') + ros_args(
            namespace=f'/{name}', params_file=plan.params_file,
            params={'initial_pose': start, **plan.nav_params})
        procs.append(Process(name, nav, env, plan.log_dir))
    return procs


def _wait_for_start(cfg: FleetConfig, plan: _Plan, run: _Run) -> tuple[str, str] | None:
    """Wait until the world and every navigator report; (outcome, reason) when they do not."""
    deadline = min(run.t_start + cfg.start_timeout_s, cfg.deadline or math.inf)
    while True:
        dead = [p for p in run.procs if not p.alive()]
        if dead:
            return 'start failed', _exited(dead)
        reported = run.monitor.last_nav()
        if run.monitor.world() is not None and len(reported) == plan.spec.robots:
            return None
        if time.monotonic() > deadline:
            waiting = [n for n in plan.spec.names if n not in reported]
            return 'start failed', (f'no status after {time.monotonic() - run.t_start:.0f} s '
                                    f"from {', '.join(waiting) or 'the fake world'}"
                                    f'{run.monitor.status_diagnosis()}')
        time.sleep(0.05)


def _drive(cfg: FleetConfig, plan: _Plan, run: _Run, say) -> tuple[str, str]:
    """Start the recording, send the goals and watch the run to its end."""
    if cfg.bag is not None:
        run.writer = _open_bag(cfg, plan, run.procs)
        topics = [f'/{n}/{t}' for n in plan.spec.names for t in ROBOT_TOPICS]
        missing = run.monitor.record(run.writer, topics + list(GLOBAL_TOPICS))
        if missing:
            say(f'warning: nothing publishes {missing}: not recorded')
    why = run.monitor.set_world_parameter('send_goals', True)
    if why:
        return 'start failed', f'could not send the goals: {why}'
    run.goals_sent = True
    run.run_t0 = time.monotonic()
    cpu0 = {p.name: p.cpu_s() for p in run.procs}
    machine0 = machine_cpu()
    outcome, reason = _watch(cfg, run.monitor, run.procs, run.run_t0, say)
    run.cpu_run = {p.name: round(p.cpu_s() - cpu0[p.name], 3) for p in run.procs
                   if p.cpu_s() is not None and cpu0[p.name] is not None}
    machine1 = machine_cpu()
    if machine0 and machine1 and machine1[1] > machine0[1]:
        run.machine_busy = (machine1[0] - machine0[0]) / (machine1[1] - machine0[1])
    if outcome != 'process died':
        time.sleep(LINGER_S)
    return outcome, reason


def _stop(run: _Run) -> None:
    """Stop the recording, the navigators (they send a zero command), then the world."""
    if run.monitor is not None:
        run.monitor.stop_recording()
    run.codes = stop_all(run.procs[1:])
    run.codes.update(stop_all(run.procs[:1]))
    if run.writer is not None:
        run.writer.close()


def run_fleet(cfg: FleetConfig) -> FleetResult:
    """
    Run a headless fleet (see the module docstring) and return what happened.

    :raises ValueError: an unknown world or method, or a policy file that does not exist.
    :raises FileNotFoundError: no policy given and none shipped.
    """
    plan = _plan(cfg)
    spec = plan.spec
    say = (lambda *a: None) if cfg.quiet else (lambda *a: print(*a, flush=True))
    with ros_domain() as domain_id, environment(
            ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
            ROS_LOG_DIR=os.environ.get('ROS_LOG_DIR') or str(plan.log_dir / 'ros')):
        env = ros_env(domain_id, plan.log_dir / 'ros')
        say(f'ROS domain {domain_id} (local discovery); logs in {plan.log_dir}')
        run = _Run(t_start=time.monotonic())
        try:
            run.procs = _start_processes(plan, env)
            say(f'started the fake world ({spec.name}, {spec.robots} robots) and '
                f'{spec.robots} navigators ({plan.method}, {plan.policy.name})')
            run.monitor = FleetMonitor(domain_id, list(spec.names))
            failed = _wait_for_start(cfg, plan, run)
            run.start_s = time.monotonic() - run.t_start
            if failed:
                run.outcome, run.reason = failed
            else:
                say(f'all {spec.robots} navigators up after {run.start_s:.1f} s')
                run.outcome, run.reason = _drive(cfg, plan, run, say)
        finally:
            run_s = time.monotonic() - run.run_t0 if run.run_t0 is not None else 0.0
            if run.start_s is None:
                run.start_s = time.monotonic() - run.t_start
            _stop(run)
            monitor = run.monitor
            world_history = list(monitor.world_history) if monitor else []
            nav_history = dict(monitor.nav_history) if monitor else {}
            nav_last = monitor.last_nav() if monitor else {}
            if monitor is not None:
                monitor.close()
    writer = run.writer
    return FleetResult(
        outcome=run.outcome, reason=run.reason, world=spec.to_dict(), method=plan.method,
        policy=str(plan.policy), domain_id=domain_id,
        world_status=world_history[-1] if world_history else None,
        world_history=world_history, navigator_status=nav_last,
        navigator_history=nav_history, start_s=run.start_s, run_s=run_s,
        goals_sent=run.goals_sent, bag=cfg.bag if writer is not None else None,
        bag_counts=dict(writer.counts) if writer is not None else {}, log_dir=plan.log_dir,
        commands=[p.command for p in run.procs], return_codes=run.codes,
        cpu_run_s=run.cpu_run, machine_busy=run.machine_busy)


def _open_bag(cfg: FleetConfig, plan: _Plan, procs: list[Process]):
    from gnn_rl_nav.ros.bag import BagWriter

    spec = plan.spec
    run = {
        'world': spec.to_dict(), 'world_file': spec.source, 'method': plan.method,
        'policy': plan.policy.name, 'policy_sha256': file_sha256(plan.policy),
        'navigator_params': {k: v for k, v in plan.nav_params.items() if k != 'policy'},
        'robots': [{'name': n, 'initial_pose': list(s), 'goal': list(g)}
                   for n, s, g in zip(spec.names, spec.starts, spec.goals, strict=True)],
        'commands': [p.command for p in procs], 'recorded_unix_s': round(time.time(), 3)}
    return BagWriter(cfg.bag, compress=cfg.compress,
                     custom_data={RUN_KEY: json.dumps(run, separators=(',', ':'))})


def _watch(cfg: FleetConfig, monitor: FleetMonitor, procs: list[Process], t0: float,
           say) -> tuple[str, str]:
    """Wait for the end of the run; returns (outcome, reason)."""
    limit = cfg.run_for_s if cfg.run_for_s is not None else cfg.timeout_s
    end = min(t0 + limit, cfg.deadline or math.inf)
    last_report = t0
    while True:
        now = time.monotonic()
        dead = [p for p in procs if not p.alive()]
        if dead:
            return 'process died', _exited(dead)
        world = monitor.world()
        if world is not None and world.goals_sent_t is not None and world.done:
            if world.collided:
                hits = [f'{r.name} hit {r.collision}' for r in world.robots
                        if r.state == 'collided']
                return 'collision', ', '.join(hits)
            return 'completed', f'all {world.reached} robots reached their goals'
        if now > end:
            if cfg.run_for_s is not None and now - t0 > cfg.run_for_s:
                return 'stopped', f'ran for {cfg.run_for_s:g} s'
            active = [r.name for r in (world.robots if world else []) if r.state == 'active']
            navs = monitor.last_nav()  # what each says it is doing (a robot held, waiting)
            why = [f'{n} ({navs[n].state}: {navs[n].reason})' if n in navs else n
                   for n in active]
            return 'timeout', (f'{len(active)} robot(s) still driving {now - t0:.0f} s after '
                               f"the goals: {', '.join(why)}")
        if world is not None and now - last_report > 10.0:
            last_report = now
            say(f't = {now - t0:5.1f} s: {world.reached} reached, {world.collided} collided')
        time.sleep(0.05)


# -- command line ----------------------------------------------------------------------------
def add_fleet_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options that ``record`` and ``demo`` share."""
    parser.add_argument('--world', help='world file or a name in config/worlds/')
    parser.add_argument('--robots', type=int, help="robot count (default: the world's)")
    parser.add_argument('--seed', type=int, help="scenario seed (default: the world's)")
    parser.add_argument('--policy', type=Path, help='policy file (default: the shipped one)')
    parser.add_argument('--method', choices=('gnn-rl', 'gnn-rl-apf', 'gnn-rl-apf-lagrangian'),
                        help='navigator method (default: gnn-rl-apf-lagrangian when the '
                             'refinement is installed, else gnn-rl-apf)')
    parser.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='extra navigator parameter (repeatable)')
    parser.add_argument('--robot-model', default='burger', choices=tuple(ROBOT_MODELS),
                        help='the Turtlebot3 the world simulates and the navigators drive '
                             '(default burger)')
    parser.add_argument('--scan-mount', type=_mount, default=None, metavar='X,Y,YAW',
                        help="where each LiDAR sits in its robot's base frame [m, m, rad]: "
                             "the world casts the scans from there and every navigator's "
                             'scan_mount says so (a burger: --scan-mount=-0.032,0,0; '
                             'default: the centre)')


def _mount(text: str) -> tuple[float, float, float]:
    """``'-0.032,0,0'`` -> ``(-0.032, 0.0, 0.0)`` (checked as the nodes check it)."""
    from gnn_rl_nav.core.observation import check_mount

    try:
        return check_mount(text.split(','))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from exc


def parse_params(items: list[str]) -> dict:
    """``['d_safe:=0.25', ...]`` -> ``{'d_safe': '0.25'}`` (passed on as written)."""
    out = {}
    for item in items:
        name, sep, value = item.partition(':=')
        if not sep or not name:
            raise ValueError(f'parameter {item!r} is not NAME:=VALUE')
        out[name] = value
    return out
