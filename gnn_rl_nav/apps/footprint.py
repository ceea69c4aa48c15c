"""
``gnn-rl-nav bench footprint``: what one navigator costs a robot's computer, ONNX against torch.

For each pipeline (``inference: onnx``, the robot's, then ``inference: torch``, the training
checkpoint on torch, in the same run), :func:`run_pipeline` starts the fake world (``fake_robot``
in ``sim`` mode, world ``single``: one robot, an obstacle halfway along its 4 m trip) and the
installed ``navigator`` executable pinned to one core (``taskset -c CORE``), on an isolated ROS
domain, and reads the navigator's ``/proc`` while it runs:

* ``startup_cpu_s``: CPU time [s] (user + system) from exec to its first status message (imports,
  policy load, warm-up decision);
* ``idle``: ``idle_s`` seconds without a goal; then ``navigating``: ``drive_s`` seconds of driving,
  the goal flipped between the world's start and goal at each arrival so the robot keeps passing
  the obstacle. ``cpu_ms_per_tick`` of a state = CPU time over the ticks spent in it / their count
  (CPU is sampled at every status message, so each tick's CPU is charged to its state);
* ``rss_mb`` (VmRSS at the end) and ``rss_peak_mb`` (VmHWM) [MB = 2^20 bytes];
* ``runtime_deps_mb``: the size on disk of the installed Python distributions the pipeline needs,
  from their RECORD files, recursively over their requirements (:func:`deps_size`): for ``onnx``
  gnn_rl_nav's ``install_requires`` (= ``pip install .[robot]``), for ``torch`` the same plus
  torch. ``full_install_mb`` is the workstation set (``.[full]``) for reference. ROS itself (apt)
  is not counted.

The JSON (``--json OUT``) holds both pipelines, ``ratios`` (onnx / torch) and the ``targets`` of
issue 14 (RSS <= 150 MB, <= 4 ms CPU per navigating tick, <= 1 s start-up CPU, <= 450 MB of
runtime dependencies). The machine's load is part of every figure: say how busy it was.
"""

from __future__ import annotations

import argparse
import importlib.metadata as md
import json
import math
import os
from pathlib import Path
import re
import shutil
import sys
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

TARGETS = {'rss_mb': 150.0, 'cpu_ms_per_tick_navigating': 4.0, 'startup_cpu_s': 1.0,
           'runtime_deps_mb': 450.0}
WORLD = 'single'
WORLD_NODE = 'fake_world'
MB = 2.0 ** 20


# -- installed sizes -----------------------------------------------------------------------------
def _canonical(name: str) -> str:
    return re.sub(r'[-_.]+', '-', name).lower()


def _requirement(spec: str) -> tuple[str, str]:
    """(name, marker) of a Requires-Dist line."""
    body, _, marker = spec.partition(';')
    name = re.match(r'\s*([A-Za-z0-9][A-Za-z0-9._-]*)', body).group(1)
    return name, marker.strip()


def _marker_applies(marker: str, extras: set[str]) -> bool:
    """Whether a requirement's environment marker holds here (extras: the ones asked for)."""
    if not marker:
        return True
    try:
        from packaging.markers import Marker

        return any(Marker(marker).evaluate({'extra': e}) for e in (extras or {''}))
    except Exception:  # noqa: BLE001 - no packaging or an odd marker: keep only plain extras
        found = re.findall(r'extra\s*==\s*[\'"]([^\'"]+)', marker)
        return bool(found) and any(_canonical(f) in extras for f in found)


def _dist_files(dist: md.Distribution) -> set[Path]:
    return {Path(dist.locate_file(f)).resolve() for f in (dist.files or [])}


def _installed(name: str) -> md.Distribution | None:
    """Return the installed distribution ``name`` (never a stale ``*.egg-info`` in cwd)."""
    found = list(md.distributions(name=name, path=[p for p in sys.path if p not in ('', '.')]))
    # An installed one (site- or dist-packages) before a source checkout on sys.path.
    found.sort(key=lambda d: not any(part in ('site-packages', 'dist-packages')
                                     for part in Path(str(getattr(d, '_path', ''))).parts))
    return found[0] if found else None


def closure(roots: list[str], extras: dict[str, set[str]] | None = None) -> dict[str, set[Path]]:
    """
    Installed distributions reachable from ``roots`` over their requirements, with their files.

    :param roots: distribution names; ``extras`` maps a name to the extras asked for it.
    :return: canonical name -> the files its RECORD lists (missing distributions are skipped).
    """
    extras = {_canonical(k): v for k, v in (extras or {}).items()}
    seen: dict[str, set[Path]] = {}
    todo = [(_canonical(r), extras.get(_canonical(r), set())) for r in roots]
    while todo:
        name, asked = todo.pop()
        if name in seen:
            continue
        dist = _installed(name)
        if dist is None:
            continue
        seen[name] = _dist_files(dist)
        for spec in dist.requires or []:
            req, marker = _requirement(spec)
            if _marker_applies(marker, {_canonical(a) for a in asked}):
                todo.append((_canonical(req), set()))
    return seen


def deps_size(roots: list[str], extras: dict[str, set[str]] | None = None) -> dict:
    """Size [MB] on disk of :func:`closure` (each file once) and the ten largest members."""
    dists = closure(roots, extras)
    files: set[Path] = set()
    per: dict[str, float] = {}
    for name, paths in dists.items():
        size = sum(p.stat().st_size for p in paths if p.is_file())
        per[name] = size / MB
        files |= paths
    total = sum(p.stat().st_size for p in files if p.is_file()) / MB
    largest = dict(sorted(per.items(), key=lambda kv: -kv[1])[:10])
    return {'mb': round(total, 1), 'distributions': len(dists),
            'largest_mb': {k: round(v, 1) for k, v in largest.items()}}


def _robot_requirements() -> list[str]:
    """gnn_rl_nav's install_requires (the [robot] set) as installed."""
    dist = _installed('gnn_rl_nav')
    return [_requirement(r)[0] for r in dist.requires or [] if not _requirement(r)[1]]


# -- /proc ----------------------------------------------------------------------------------------
def _status_kb(pid: int, key: str) -> float | None:
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith(key + ':'):
                return float(line.split()[1])
    except OSError:
        return None
    return None


class _Watch(Participant):
    """The navigator's statuses, each with the process's CPU time when it arrived."""

    def __init__(self, domain_id: int, robot: str, proc: Process):
        from geometry_msgs.msg import PoseStamped
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        self.proc = proc
        super().__init__(domain_id, 'footprint', args=[])
        self.samples: list[tuple[float, float | None, dict]] = []  # (time, cpu_s, status)
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(String, f'/{robot}/navigator/status', self._on_status, qos)
        self.goal_pub = self.node.create_publisher(PoseStamped, f'/{robot}/goal_pose', QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.start()

    def _on_status(self, msg) -> None:
        cpu = self.proc.cpu_s()
        with self.lock:
            self.samples.append((time.monotonic(), cpu, json.loads(msg.data)))

    def send_goal(self, xy: tuple[float, float]) -> None:
        from geometry_msgs.msg import PoseStamped

        msg = PoseStamped()
        msg.header.frame_id = 'map'
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y = float(xy[0]), float(xy[1])
        msg.pose.orientation.w = 1.0
        self.goal_pub.publish(msg)

    def last(self) -> dict | None:
        with self.lock:
            return self.samples[-1][2] if self.samples else None


def per_state_cpu(samples: list[tuple[float, float | None, dict]], t0: float) -> dict:
    """CPU [ms] per tick by state, over the status samples after ``t0``."""
    acc: dict[str, list[float]] = {}
    prev = None
    for t, cpu, status in samples:
        if t < t0 or cpu is None:
            continue
        if prev is not None and status.get('ticks', 0) > prev[1]:
            entry = acc.setdefault(status.get('state', '?'), [0.0, 0])
            entry[0] += cpu - prev[0]
            entry[1] += status['ticks'] - prev[1]
        prev = (cpu, status.get('ticks', 0))
    return {state: {'cpu_ms_per_tick': round(1e3 * c / n, 3), 'ticks': n}
            for state, (c, n) in acc.items() if n}


def _quantiles(values: list[float]) -> dict:
    if not values:
        return {}
    pick = lambda q: round(values[min(len(values) - 1, int(q * len(values)))], 3)  # noqa: E731
    return {'p50': pick(0.5), 'p99': pick(0.99), 'n': len(values)}


# -- one pipeline -------------------------------------------------------------------------------
def run_pipeline(inference: str, core: int, idle_s: float, drive_s: float,
                 params: dict | None = None, start_timeout_s: float = 120.0) -> dict:
    """Start the fake world and one pinned navigator with ``inference``; measure it."""
    from gnn_rl_nav.sim.world_file import load_world

    spec = load_world(WORLD)
    robot, start, goal = spec.names[0], spec.starts[0], spec.goals[0]
    nav_params = {'initial_pose': list(start), 'inference': inference, **(params or {})}
    tmp = Path(tempfile.mkdtemp(prefix=f'footprint_{inference}_'))
    with ros_domain() as domain_id, environment(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                                                ROS_LOG_DIR=str(tmp / 'ros')):
        env = ros_env(domain_id, tmp / 'ros')
        world = Process(WORLD_NODE, node_command('fake_robot', 'gnn_rl_nav.ros.fake_robot_node')
                        + ros_args(node_name=WORLD_NODE, params={
                            'mode': 'sim', 'world': spec.source, 'send_goals': False}), env, tmp)
        nav_cmd = ['taskset', '-c', str(core)] + node_command(
            'navigator', 'gnn_rl_nav.ros.navigator_node') + ros_args(
            namespace=f'/{robot}', params=nav_params)
        watch = None
        procs = [world]
        try:
            t_exec = time.monotonic()
            watch_proc = Process('navigator', nav_cmd, env, tmp)
            procs.append(watch_proc)
            watch = _Watch(domain_id, robot, watch_proc)
            while not watch.samples:
                if not watch_proc.alive():
                    raise RuntimeError(f'navigator exited: {watch_proc.tail(1500)}')
                if time.monotonic() - t_exec > start_timeout_s:
                    raise RuntimeError(f'no navigator status after {start_timeout_s:.0f} s')
                time.sleep(0.01)
            startup_cpu = watch.samples[0][1]
            startup_wall = watch.samples[0][0] - t_exec
            t_idle = time.monotonic()
            time.sleep(idle_s)
            machine0 = machine_cpu()
            t_drive = time.monotonic()
            targets, k = [goal, start[:2]], 0
            watch.send_goal(targets[0])
            sent = time.monotonic()
            while time.monotonic() - t_drive < drive_s:
                last = watch.last() or {}
                if last.get('state') == 'reached' and time.monotonic() - sent > 1.0:
                    k += 1
                    watch.send_goal(targets[k % 2])
                    sent = time.monotonic()
                if not watch_proc.alive():
                    raise RuntimeError(f'navigator exited: {watch_proc.tail(1500)}')
                time.sleep(0.05)
            machine1 = machine_cpu()
            rss = _status_kb(watch_proc.pid, 'VmRSS')
            hwm = _status_kb(watch_proc.pid, 'VmHWM')
            with watch.lock:
                samples = list(watch.samples)
        finally:
            if watch is not None:
                watch.close()
            stop_all(procs[1:])
            stop_all(procs[:1])
    idle = per_state_cpu([s for s in samples if s[0] < t_drive], t_idle)
    drive = per_state_cpu(samples, t_drive)
    nav = drive.get('navigating', {})
    statuses = [s[2] for s in samples]
    driving = [s[2] for s in samples if s[0] >= t_drive and s[2].get('state') == 'navigating']
    core = sorted(float(s['core_ms']) for s in driving if s.get('core_ms') is not None)
    tick = sorted(float(s['tick_ms']) for s in driving if s.get('tick_ms') is not None)
    shutil.rmtree(tmp, ignore_errors=True)
    busy = None
    if machine0 and machine1 and machine1[1] > machine0[1]:
        busy = round((machine1[0] - machine0[0]) / (machine1[1] - machine0[1]), 3)
    return {
        'inference': inference,
        'policy': statuses[-1].get('policy') if statuses else None,
        'rss_mb': None if rss is None else round(rss / 1024, 1),
        'rss_peak_mb': None if hwm is None else round(hwm / 1024, 1),
        'startup_cpu_s': None if startup_cpu is None else round(startup_cpu, 3),
        'startup_wall_s': round(startup_wall, 3),
        'cpu_ms_per_tick': {'navigating': nav.get('cpu_ms_per_tick'),
                            'idle': idle.get('idle', {}).get('cpu_ms_per_tick')},
        'ticks': {'navigating': nav.get('ticks', 0), 'idle': idle.get('idle', {}).get('ticks', 0)},
        'states_while_driving': {k: v['ticks'] for k, v in drive.items()},
        'arrivals': k,
        # wall-clock of the decision (core) and of the whole tick while navigating [ms]
        'core_ms': _quantiles(core), 'tick_ms': _quantiles(tick),
        'core': core,
        'machine_busy_while_driving': busy,
        'command': ' '.join(nav_cmd),
    }


def measure(core: int = 1, idle_s: float = 20.0, drive_s: float = 40.0,
            params: dict | None = None) -> dict:
    """Both pipelines, the dependency sizes, ratios and targets (see the module docstring)."""
    robot = _robot_requirements()
    result = {'onnx': run_pipeline('onnx', core, idle_s, drive_s, params),
              'torch': run_pipeline('torch', core, idle_s, drive_s, params)}
    result['onnx']['runtime_deps'] = deps_size(['gnn_rl_nav'])
    result['torch']['runtime_deps'] = deps_size(['gnn_rl_nav', 'torch'])
    for key in ('onnx', 'torch'):
        result[key]['runtime_deps_mb'] = result[key]['runtime_deps']['mb']
    result['full_install'] = deps_size(['gnn_rl_nav'], {'gnn_rl_nav': {'full'}})
    result['robot_requirements'] = robot

    def ratio(a, b):
        return None if a is None or b in (None, 0) else round(a / b, 3)

    o, t = result['onnx'], result['torch']
    result['ratios'] = {
        'rss_mb': ratio(o['rss_mb'], t['rss_mb']),
        'startup_cpu_s': ratio(o['startup_cpu_s'], t['startup_cpu_s']),
        'cpu_ms_per_tick_navigating': ratio(o['cpu_ms_per_tick']['navigating'],
                                            t['cpu_ms_per_tick']['navigating']),
        'cpu_ms_per_tick_idle': ratio(o['cpu_ms_per_tick']['idle'], t['cpu_ms_per_tick']['idle']),
        'runtime_deps_mb': ratio(o['runtime_deps_mb'], t['runtime_deps_mb'])}
    got = {'rss_mb': o['rss_mb'], 'cpu_ms_per_tick_navigating': o['cpu_ms_per_tick']['navigating'],
           'startup_cpu_s': o['startup_cpu_s'], 'runtime_deps_mb': o['runtime_deps_mb']}
    result['targets'] = {k: {'target': v, 'measured': got[k],
                             'met': got[k] is not None and got[k] <= v}
                         for k, v in TARGETS.items()}
    result['settings'] = {'core': core, 'idle_s': idle_s, 'drive_s': drive_s,
                          'params': params or {}, 'cpus': os.cpu_count()}
    return result


def _table(result: dict) -> str:
    o, t, r = result['onnx'], result['torch'], result['ratios']
    rows = [('rss_mb', o['rss_mb'], t['rss_mb'], r['rss_mb']),
            ('cpu_ms_per_tick navigating', o['cpu_ms_per_tick']['navigating'],
             t['cpu_ms_per_tick']['navigating'], r['cpu_ms_per_tick_navigating']),
            ('cpu_ms_per_tick idle', o['cpu_ms_per_tick']['idle'], t['cpu_ms_per_tick']['idle'],
             r['cpu_ms_per_tick_idle']),
            ('startup_cpu_s', o['startup_cpu_s'], t['startup_cpu_s'], r['startup_cpu_s']),
            ('runtime_deps_mb', o['runtime_deps_mb'], t['runtime_deps_mb'],
             r['runtime_deps_mb'])]
    lines = [f'{"":28} {"onnx":>10} {"torch":>10} {"ratio":>8}']
    lines += [f'{name:28} {a!s:>10} {b!s:>10} {c!s:>8}' for name, a, b, c in rows]
    lines.append(f'full workstation install: {result["full_install"]["mb"]} MB')
    for k, v in result['targets'].items():
        lines.append(f'target {k} <= {v["target"]}: {v["measured"]} '
                     f'({"met" if v["met"] else "MISSED"})')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='gnn-rl-nav bench footprint',
                                     description=__doc__.split('\n')[1])
    parser.add_argument('--core', type=int, default=max(0, (os.cpu_count() or 1) - 1),
                        help='CPU core the navigator is pinned to (taskset)')
    parser.add_argument('--idle-s', type=float, default=20.0, help='[s] without a goal')
    parser.add_argument('--drive-s', type=float, default=40.0, help='[s] driving')
    parser.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='extra navigator parameter for both pipelines (repeatable)')
    parser.add_argument('--json', type=Path, default=None, help='write the result here')
    args = parser.parse_args(argv)
    if shutil.which('taskset') is None:
        raise FileNotFoundError('taskset (util-linux) is not installed')
    if not 0 <= args.core < (os.cpu_count() or 1):
        raise ValueError(f'--core must be in [0, {(os.cpu_count() or 1) - 1}], got {args.core}')
    if not (math.isfinite(args.idle_s) and args.idle_s > 0 and math.isfinite(args.drive_s)
            and args.drive_s > 0):
        raise ValueError('--idle-s and --drive-s must be > 0 [s]')
    params = {}
    for item in args.param:
        name, sep, value = item.partition(':=')
        if not sep:
            raise ValueError(f'--param must be NAME:=VALUE, got {item!r}')
        params[name] = value
    result = measure(args.core, args.idle_s, args.drive_s, params)
    print(_table(result))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
    return 0
