"""
``gnn-rl-nav record``: run a headless fleet over real DDS and record it into a rosbag2 MCAP bag.

``gnn-rl-nav record --out bags/circle4_small --world circle4_small``

:func:`run_fleet` is the fleet runner that ``record``, ``demo`` and the fleet benchmark share.
It picks an isolated ROS domain (``ROS_DOMAIN_ID`` if set, else a free id derived from the pid,
held with a lock file that the tests and benchmarks share), with local discovery only and ROS
logs under the run's log folder; starts the fake world (``fake_robot`` in ``sim`` mode) and one
``navigator`` process per robot (namespace ``/tb3_i``, ``config/navigator.yaml``, its
``initial_pose`` = its start in the world); waits until every navigator reports; subscribes
(serialized, ``raw=True``) to every robot's ``scan``, ``odom``, ``cmd_vel``, ``goal_pose``,
``plan`` and ``navigator/status``, ``/fleet/states`` and ``/fake_world/status`` with a QoS that
matches what their publishers offer (recorded as the topics' offered QoS profiles); tells the
fake world to send the goals; and stops when every robot has arrived or collided, at the time
limit, or when a process dies. The bag's ``metadata.yaml`` carries, under ``custom_data``
(key ``gnn_rl_nav``), the world, the navigators' parameters and the policy's SHA-256, so a
replay can rebuild the same navigators.
"""

from __future__ import annotations

import argparse
import contextlib
from dataclasses import dataclass, field
import errno
import fcntl
import hashlib
import importlib.util
import json
import math
import os
from pathlib import Path
import shlex
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

RUN_KEY = 'gnn_rl_nav'  # custom_data key of the run description in metadata.yaml
ROBOT_TOPICS = ('scan', 'odom', 'cmd_vel', 'goal_pose', 'plan', 'navigator/status')
GLOBAL_TOPICS = ('/fleet/states', '/fake_world/status')
WORLD_NODE = 'fake_world'
START_TIMEOUT_S = 120.0  # [s] process start (torch imports on a busy 2-core machine)
LINGER_S = 1.0  # [s] recorded after the end (the final zero commands)
_LOCK_DIR = Path(tempfile.gettempdir()) / 'gnn_rl_nav_ros_domains'  # shared with the tests
_DOMAIN_IDS = range(1, 233)


# -- isolation -------------------------------------------------------------------------------
def _port_free(domain_id: int) -> bool:
    """Whether Fast DDS participant 0's unicast discovery port of the domain is unbound."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(('127.0.0.1', 7400 + 250 * domain_id + 10))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                return False
            raise
    return True


@contextlib.contextmanager
def ros_domain(start: int | None = None):
    """
    Yield a ROS domain id for one run: ``ROS_DOMAIN_ID`` when set, else a free one.

    A free id starts from the process id, skips ids whose lock file another run holds or whose
    discovery port is bound, and is held (lock file) until the block ends.
    """
    given = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if given:
        domain_id = int(given)
        if not 0 <= domain_id <= 232:
            raise ValueError(f'ROS_DOMAIN_ID must be 0..232, got {given}')
        yield domain_id
        return
    _LOCK_DIR.mkdir(exist_ok=True)
    first = (os.getpid() if start is None else start) % len(_DOMAIN_IDS)
    for i in range(len(_DOMAIN_IDS)):
        domain_id = _DOMAIN_IDS[(first + i) % len(_DOMAIN_IDS)]
        handle = open(_LOCK_DIR / f'{domain_id}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        if not _port_free(domain_id):
            handle.close()
            continue
        try:
            yield domain_id
        finally:
            handle.close()
        return
    raise RuntimeError('no free ROS domain id')


def ros_env(domain_id: int, log_dir: Path) -> dict:
    """Environment of a process of the run: its domain, local discovery, its own log folder."""
    env = dict(os.environ)
    for var in ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER',
                'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
        env.pop(var, None)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_LOG_DIR=str(log_dir), PYTHONUNBUFFERED='1',
               RCUTILS_LOGGING_BUFFERED_STREAM='0')
    return env


# -- processes -------------------------------------------------------------------------------
def executable(name: str, module: str) -> list[str]:
    """Return the console script ``name`` next to this Python, else ``python -m module``."""
    script = Path(sys.executable).parent / name
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    return [sys.executable, '-m', module]


def param_text(value) -> str:
    """Write a value as ``-p name:=TEXT`` wants it (YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(param_text(float(v)) for v in value) + ']'
    return str(value)


class Process:
    """One child process of the run, its output in ``log_dir/<name>.log``."""

    def __init__(self, name: str, args: list[str], env: dict, log_dir: Path):
        self.name = name
        self.args = args
        self.log_path = log_dir / f'{name}.log'
        with open(self.log_path, 'w') as log:
            self.proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL, env=env)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout: float = 10.0) -> int:
        """Stop it as Ctrl-C does (see :func:`stop_all`)."""
        return stop_all([self], timeout)[self.name]

    def tail(self, chars: int = 2000) -> str:
        try:
            return self.log_path.read_text(errors='replace')[-chars:]
        except OSError:
            return ''

    @property
    def command(self) -> str:
        return shlex.join(self.args)

    def cpu_s(self) -> float | None:
        """CPU time [s] (user + system) the process has used so far (Linux /proc)."""
        try:
            fields = Path(f'/proc/{self.proc.pid}/stat').read_text().rsplit(')', 1)[1].split()
        except (OSError, IndexError):
            return None
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def machine_cpu() -> tuple[float, float] | None:
    """(busy, total) CPU time [s] of the whole machine so far, all cores (Linux /proc/stat)."""
    try:
        fields = [int(v) for v in Path('/proc/stat').read_text().split('\n')[0].split()[1:]]
    except (OSError, ValueError):
        return None
    tick = os.sysconf('SC_CLK_TCK')
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0)  # idle + iowait
    total = sum(fields[:8])
    return ((total - idle) / tick, total / tick)


def stop_all(procs: list[Process], timeout: float = 8.0) -> dict[str, int]:
    """
    Stop processes together as Ctrl-C does; returns each one's exit status.

    SIGINT to all, again to those still running after a third of ``timeout`` (an interrupt
    that lands inside a native solver may be swallowed by it), then SIGKILL at ``timeout``.
    """
    for p in procs:
        if p.alive():
            p.proc.send_signal(signal.SIGINT)
    start = time.monotonic()
    resent = False
    while any(p.alive() for p in procs):
        elapsed = time.monotonic() - start
        if elapsed > timeout:
            for p in procs:
                if p.alive():
                    p.proc.kill()
            break
        if not resent and elapsed > timeout / 3:
            resent = True
            for p in procs:
                if p.alive():
                    p.proc.send_signal(signal.SIGINT)
        time.sleep(0.05)
    return {p.name: p.proc.wait(timeout=10.0) for p in procs}


# -- the run ---------------------------------------------------------------------------------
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


@dataclass
class FleetConfig:
    """
    One fleet run.

    :ivar world: world file or name in ``config/worlds/``.
    :ivar policy: policy file for every navigator (None: the shipped one).
    :ivar method: navigator method (None: :func:`default_method`).
    :ivar navigator_params: extra ``-p`` parameters of every navigator.
    :ivar world_params: extra ``-p`` parameters of the fake world.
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
    world_status: dict | None  # the last /fake_world/status
    world_history: list  # every /fake_world/status received, in order
    navigator_status: dict  # robot name -> the last navigator status
    navigator_history: dict  # robot name -> [(arrival monotonic time [s], status), ...]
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


class _Monitor:
    """The run's own rclpy context: statuses, the parameter client, the recorder."""

    def __init__(self, domain_id: int, robot_names: list[str]):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('fleet_monitor', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.world_history: list[dict] = []
        self.nav_history: dict[str, list] = {n: [] for n in robot_names}
        self.writer = None
        self._subs = []
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(String, '/fake_world/status', self._on_world, qos)
        for name in robot_names:
            self.node.create_subscription(
                String, f'/{name}/navigator/status',
                lambda m, n=name: self._on_nav(n, m), qos)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name='fleet_monitor', daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.02)

    def _on_world(self, msg) -> None:
        status = json.loads(msg.data)
        with self.lock:
            self.world_history.append(status)

    def _on_nav(self, name: str, msg) -> None:
        status = json.loads(msg.data)
        with self.lock:
            self.nav_history[name].append((time.monotonic(), status))

    def world(self) -> dict | None:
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
        import rclpy

        self.stop_recording()
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


@contextlib.contextmanager
def _environment(**values: str):
    """Set environment variables for this process within the block, then restore them."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_fleet(cfg: FleetConfig) -> FleetResult:
    """
    Run a headless fleet (see the module docstring) and return what happened.

    :raises ValueError: an unknown world or method, or a policy file that does not exist.
    :raises FileNotFoundError: no policy given and none shipped.
    """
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
    params_file = config_path('navigator.yaml')
    log_dir = Path(cfg.log_dir or tempfile.mkdtemp(prefix='gnn_rl_nav_fleet_'))
    log_dir.mkdir(parents=True, exist_ok=True)
    say = (lambda *a: None) if cfg.quiet else (lambda *a: print(*a, flush=True))
    nav_params = {'method': method, 'policy': str(policy), **cfg.navigator_params}
    world_params = {'mode': 'sim', 'world': spec.source, 'send_goals': False,
                    **({'robots': cfg.robots} if cfg.robots else {}),
                    **({'seed': cfg.seed} if cfg.seed is not None else {}), **cfg.world_params}

    with ros_domain() as domain_id, _environment(
            ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
            ROS_LOG_DIR=os.environ.get('ROS_LOG_DIR') or str(log_dir / 'ros')):
        env = ros_env(domain_id, log_dir / 'ros')
        say(f'ROS domain {domain_id} (local discovery); logs in {log_dir}')
        procs: list[Process] = []
        monitor = None
        writer = None
        t_start = time.monotonic()
        start_s = None
        cpu_run: dict = {}
        machine_busy = None
        goals_sent = False
        run_t0 = None
        outcome, reason = 'stopped', ''
        try:
            args = executable('fake_robot', 'gnn_rl_nav.ros.fake_robot_node') + [
                '--ros-args', '-r', f'__node:={WORLD_NODE}']
            for k, v in world_params.items():
                args += ['-p', f'{k}:={param_text(v)}']
            procs.append(Process(WORLD_NODE, args, env, log_dir))
            for name, start in zip(spec.names, spec.starts, strict=True):
                args = executable('navigator', 'gnn_rl_nav.ros.navigator_node') + [
                    '--ros-args', '-r', f'__ns:=/{name}', '--params-file', str(params_file),
                    '-p', f'initial_pose:={param_text(start)}']
                for k, v in nav_params.items():
                    args += ['-p', f'{k}:={param_text(v)}']
                procs.append(Process(name, args, env, log_dir))
            say(f'started the fake world ({spec.name}, {spec.robots} robots) and '
                f'{spec.robots} navigators ({method}, {policy.name})')
            monitor = _Monitor(domain_id, list(spec.names))

            # Every process up: the world and every navigator report.
            deadline = min(t_start + cfg.start_timeout_s, cfg.deadline or math.inf)
            while True:
                dead = [p for p in procs if not p.alive()]
                if dead:
                    outcome = 'start failed'
                    reason = '; '.join(f'{p.name} exited with {p.proc.returncode}: '
                                       f'{_last_line(p.tail())}' for p in dead)
                    break
                reported = monitor.last_nav()
                if monitor.world() is not None and len(reported) == spec.robots:
                    break
                if time.monotonic() > deadline:
                    waiting = [n for n in spec.names if n not in reported]
                    outcome = 'start failed'
                    reason = (f'no status after {time.monotonic() - t_start:.0f} s from '
                              f"{', '.join(waiting) or 'the fake world'}")
                    break
                time.sleep(0.05)
            start_s = time.monotonic() - t_start
            if outcome != 'start failed':
                say(f'all {spec.robots} navigators up after {start_s:.1f} s')
                if cfg.bag is not None:
                    writer = _open_bag(cfg, spec, method, policy, nav_params, procs)
                    topics = [f'/{n}/{t}' for n in spec.names for t in ROBOT_TOPICS]
                    missing = monitor.record(writer, topics + list(GLOBAL_TOPICS))
                    if missing:
                        say(f'warning: nothing publishes {missing}: not recorded')
                why = monitor.set_world_parameter('send_goals', True)
                if why:
                    outcome, reason = 'start failed', f'could not send the goals: {why}'
                else:
                    goals_sent = True
                    run_t0 = time.monotonic()
                    cpu0 = {p.name: p.cpu_s() for p in procs}
                    machine0 = machine_cpu()
                    outcome, reason = _watch(cfg, monitor, procs, run_t0, say)
                    cpu_run = {p.name: round(p.cpu_s() - cpu0[p.name], 3) for p in procs
                               if p.cpu_s() is not None and cpu0[p.name] is not None}
                    machine1 = machine_cpu()
                    if machine0 and machine1 and machine1[1] > machine0[1]:
                        machine_busy = (machine1[0] - machine0[0]) / (machine1[1] - machine0[1])
                    if outcome != 'process died':
                        time.sleep(LINGER_S)
        finally:
            run_s = time.monotonic() - run_t0 if run_t0 is not None else 0.0
            if start_s is None:
                start_s = time.monotonic() - t_start
            if monitor is not None:
                monitor.stop_recording()
            codes = stop_all(procs[1:])  # navigators first: they send zero; then the world
            codes.update(stop_all(procs[:1]))
            if writer is not None:
                writer.close()
            world_history = list(monitor.world_history) if monitor else []
            nav_history = dict(monitor.nav_history) if monitor else {}
            nav_last = monitor.last_nav() if monitor else {}
            if monitor is not None:
                monitor.close()
    return FleetResult(
        outcome=outcome, reason=reason, world=spec.to_dict(), method=method,
        policy=str(policy), domain_id=domain_id,
        world_status=world_history[-1] if world_history else None,
        world_history=world_history, navigator_status=nav_last,
        navigator_history=nav_history, start_s=start_s, run_s=run_s, goals_sent=goals_sent,
        bag=cfg.bag if writer is not None else None,
        bag_counts=dict(writer.counts) if writer is not None else {}, log_dir=log_dir,
        commands=[p.command for p in procs], return_codes=codes, cpu_run_s=cpu_run,
        machine_busy=machine_busy)


def _last_line(text: str) -> str:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return lines[-1][-300:] if lines else '(no output)'


def _open_bag(cfg: FleetConfig, spec, method: str, policy: Path, nav_params: dict,
              procs: list[Process]):
    from gnn_rl_nav.ros.bag import BagWriter

    run = {
        'world': spec.to_dict(), 'world_file': spec.source, 'method': method,
        'policy': policy.name, 'policy_sha256': file_sha256(policy),
        'navigator_params': {k: v for k, v in nav_params.items() if k != 'policy'},
        'robots': [{'name': n, 'initial_pose': list(s), 'goal': list(g)}
                   for n, s, g in zip(spec.names, spec.starts, spec.goals, strict=True)],
        'commands': [p.command for p in procs], 'recorded_unix_s': round(time.time(), 3)}
    return BagWriter(cfg.bag, compress=cfg.compress,
                     custom_data={RUN_KEY: json.dumps(run, separators=(',', ':'))})


def _watch(cfg: FleetConfig, monitor: _Monitor, procs: list[Process], t0: float,
           say) -> tuple[str, str]:
    """Wait for the end of the run; returns (outcome, reason)."""
    limit = cfg.run_for_s if cfg.run_for_s is not None else cfg.timeout_s
    end = min(t0 + limit, cfg.deadline or math.inf)
    last_report = t0
    while True:
        now = time.monotonic()
        dead = [p for p in procs if not p.alive()]
        if dead:
            return 'process died', '; '.join(
                f'{p.name} exited with {p.proc.returncode}: {_last_line(p.tail())}'
                for p in dead)
        world = monitor.world()
        if world is not None and world.get('goals_sent_t') is not None and world['done']:
            if world['collided']:
                hits = [f"{r['name']} hit {r['collision']}" for r in world['robots']
                        if r['state'] == 'collided']
                return 'collision', ', '.join(hits)
            return 'completed', f"all {world['reached']} robots reached their goals"
        if now > end:
            if cfg.run_for_s is not None and now - t0 > cfg.run_for_s:
                return 'stopped', f'ran for {cfg.run_for_s:g} s'
            active = [r['name'] for r in (world or {}).get('robots', [])
                      if r['state'] == 'active']
            return 'timeout', (f'{len(active)} robot(s) still driving {now - t0:.0f} s after '
                               f"the goals: {', '.join(active)}")
        if world is not None and now - last_report > 10.0:
            last_report = now
            say(f"t = {now - t0:5.1f} s: {world['reached']} reached, {world['collided']} "
                'collided')
        time.sleep(0.05)


def bag_size(path: Path) -> int:
    """Total size [bytes] of a bag directory's files."""
    return sum(p.stat().st_size for p in Path(path).rglob('*') if p.is_file())


def _positive(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f'must be > 0, got {text}')
    return value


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


def parse_params(items: list[str]) -> dict:
    """``['d_safe:=0.25', ...]`` -> ``{'d_safe': '0.25'}`` (passed on as written)."""
    out = {}
    for item in items:
        name, sep, value = item.partition(':=')
        if not sep or not name:
            raise ValueError(f'parameter {item!r} is not NAME:=VALUE')
        out[name] = value
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='gnn-rl-nav record',
        description='Run a headless fleet (fake world + one navigator process per robot) and '
                    'record it into a rosbag2 MCAP bag.')
    parser.add_argument('--out', type=Path, required=True,
                        help='bag directory to create (must not exist)')
    add_fleet_arguments(parser)
    parser.add_argument('--timeout', type=_positive, default=120.0,
                        help='seconds after the goals before the run is stopped (120)')
    parser.add_argument('--no-compress', action='store_true', help='no zstd chunk compression')
    parser.add_argument('--logs', type=Path, help="folder for the processes' logs")
    parser.add_argument('--png', type=Path, help='also draw the trajectories into this PNG')
    args = parser.parse_args(argv)
    if args.out.exists():
        raise ValueError(f'{args.out} exists already: choose another --out or remove it')
    cfg = FleetConfig(world=args.world or 'circle4', robots=args.robots, seed=args.seed,
                      policy=args.policy, method=args.method,
                      navigator_params=parse_params(args.param), timeout_s=args.timeout,
                      bag=args.out, compress=not args.no_compress, log_dir=args.logs)
    result = run_fleet(cfg)
    print(f'{result.outcome}: {result.reason}')
    if result.bag is not None:
        total = sum(result.bag_counts.values())
        print(f'bag {result.bag}: {total} messages, {bag_size(result.bag) / 1e6:.2f} MB, '
              f'{len(result.bag_counts)} topics')
        if args.png:
            from gnn_rl_nav.ros.demo import plot_bag

            print(f'trajectories: {plot_bag(result.bag, args.png)}')
    if not result.completed:
        print(f'logs: {result.log_dir}')
    return 0 if result.completed else 1


if __name__ == '__main__':
    sys.exit(main())
