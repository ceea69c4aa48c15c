"""
``gnn-rl-nav bench soak --minutes M``: a fleet of navigators driving back and forth for M minutes.

The fake world (``fake_robot`` in ``sim`` mode, world ``circle4`` by default) and one
``navigator`` process per robot (``config/navigator.yaml``) on an isolated domain, as
:mod:`gnn_rl_nav.apps.fleet` starts them. Each robot is sent its goal; whenever its navigator
reports ``reached`` it is sent back to where it came from (and so on), a ``stuck`` robot gets
its goal again. Every ``--sample`` seconds the soak reads each process's resident memory
(``VmRSS`` of ``/proc/PID/status``); at the end it reports per process the RSS after the
warm-up, its peak and its growth, the navigators' ticks, overruns (ticks longer than the
period) and longest tick, the goals sent and reached, and the fake world's collisions.

Passes (exit 0) with no collision, no process death and RSS growth under ``--max-growth-mb``
per process; the figures go to ``--json`` as well. Output is line-buffered, for ``nohup``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys
import tempfile
import time

from gnn_rl_nav.apps.fleet import FleetMonitor, shipped_policy, WORLD_NODE
from gnn_rl_nav.apps.launch import (
    node_command,
    Process,
    ros_args,
    ros_domain,
    ros_env,
    stop_all,
)

WARMUP_S = 60.0  # [s] after the first goals: lazy allocations (torch, casadi, DDS) settle
START_TIMEOUT_S = 180.0  # [s]


def rss_mb(pid: int) -> float | None:
    """Return the resident memory of a process [MB], None once it is gone."""
    try:
        with open(f'/proc/{pid}/status', encoding='ascii') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def _field(status, name: str):
    """Read a field of a status (a :mod:`gnn_rl_nav.core.status` dataclass, or a dict)."""
    if status is None:
        return None
    return status.get(name) if isinstance(status, dict) else getattr(status, name, None)


def _goal_sender(node, names):
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    # latched: matches the navigator's latched and volatile goal readers
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pubs = {n: node.create_publisher(PoseStamped, f'/{n}/goal_pose', qos) for n in names}

    def send(name: str, xy) -> None:
        msg = PoseStamped()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.header.frame_id = 'map'
        msg.pose.position.x, msg.pose.position.y = float(xy[0]), float(xy[1])
        msg.pose.orientation.w = 1.0
        pubs[name].publish(msg)

    return pubs, send


def run(minutes: float, world: str = 'circle4', robots: int | None = None,
        policy: Path | None = None, sample_s: float = 30.0, log_dir: Path | None = None,
        say=print) -> dict:
    """Run the soak; return its figures (see the module docstring)."""
    from gnn_rl_nav.resources import config_path
    from gnn_rl_nav.sim.world_file import load_world

    spec = load_world(world, robots)
    policy = Path(policy).expanduser().resolve() if policy else shipped_policy()
    if policy is None or not policy.is_file():
        raise FileNotFoundError(f'no policy file ({policy}); give one with --policy')
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix='gnn_rl_nav_soak_'))
    log_dir.mkdir(parents=True, exist_ok=True)
    names = list(spec.names)
    with ros_domain() as domain_id:
        env = ros_env(domain_id, log_dir)
        world_cmd = node_command('fake_robot', 'gnn_rl_nav.ros.fake_robot_node') + ros_args(
            node_name=WORLD_NODE, params={'mode': 'sim', 'world': spec.source,
                                          'send_goals': False, 'robots': len(names)})
        procs = [Process(WORLD_NODE, world_cmd, env, log_dir)]
        for name, start in zip(names, spec.starts, strict=True):
            cmd = node_command('navigator', 'gnn_rl_nav.ros.navigator_node') + ros_args(
                namespace=f'/{name}', params_file=config_path('navigator.yaml'),
                params={'initial_pose': list(start), 'policy': str(policy)})
            procs.append(Process(name, cmd, env, log_dir))
        monitor = FleetMonitor(domain_id, names)
        result: dict = {'minutes': minutes, 'world': spec.source, 'robots': len(names),
                        'policy': policy.name, 'log_dir': str(log_dir)}
        try:
            t_start = time.monotonic()
            while not (monitor.world() is not None and len(monitor.last_nav()) == len(names)):
                dead = [p.name for p in procs if not p.alive()]
                if dead or time.monotonic() - t_start > START_TIMEOUT_S:
                    raise RuntimeError(f'the fleet did not start (dead: {dead}); logs in '
                                       f'{log_dir}')
                time.sleep(0.2)
            say(f'fleet of {len(names)} up after {time.monotonic() - t_start:.0f} s; '
                f'soaking {minutes:g} min (logs in {log_dir})')
            result.update(_soak(monitor, procs, spec, names, minutes, sample_s, say))
        finally:
            codes = stop_all(procs[1:])
            codes.update(stop_all(procs[:1]))
            monitor.close()
        result['exit_codes'] = codes
    return result


def _soak(monitor, procs, spec, names, minutes, sample_s, say) -> dict:
    pubs, send = _goal_sender(monitor.node, names)
    targets = {n: [tuple(g), tuple(s[:2])] for n, g, s in
               zip(names, spec.goals, spec.starts, strict=True)}  # current target first
    sent = dict.fromkeys(names, 0)
    reached = dict.fromkeys(names, 0)
    last_sent = dict.fromkeys(names, -math.inf)
    for n in names:
        deadline = time.monotonic() + 20.0
        while pubs[n].get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.1)
        send(n, targets[n][0])
        sent[n] += 1
        last_sent[n] = time.monotonic()
    t0 = time.monotonic()
    t_end = t0 + 60.0 * minutes
    samples: dict[str, list[tuple[float, float]]] = {p.name: [] for p in procs}
    next_sample = t0
    dead: list[str] = []
    while time.monotonic() < t_end:
        now = time.monotonic()
        for n, st in monitor.last_nav().items():
            if now - last_sent[n] < 2.0:
                continue  # the status may still be about the previous goal
            state = _field(st, 'state')
            if state == 'reached':
                reached[n] += 1
                targets[n].reverse()
            if state in ('reached', 'stuck', 'idle') or (
                    state == 'stopped' and _field(st, 'goal') is None):
                send(n, targets[n][0])
                sent[n] += 1
                last_sent[n] = now
        if now >= next_sample:
            for p in procs:
                mb = rss_mb(p.pid)
                if mb is not None:
                    samples[p.name].append((now - t0, mb))
            say(f't = {(now - t0) / 60:5.1f} min: RSS MB '
                + ', '.join(f'{k} {v[-1][1]:.1f}' for k, v in samples.items() if v)
                + f'; reached {sum(reached.values())}, collided '
                  f"{_field(monitor.world(), 'collided')}")
            next_sample += sample_s
        dead = [p.name for p in procs if not p.alive()]
        if dead:
            say(f'process died: {dead}')
            break
        time.sleep(0.1)
    navs = monitor.last_nav()
    world = monitor.world()
    per = {}
    for name, items in samples.items():
        after = [mb for t, mb in items if t >= min(WARMUP_S, 0.5 * 60.0 * minutes)]
        base = after[0] if after else None
        entry = {'rss_mb_after_warmup': None if base is None else round(base, 1),
                 'rss_mb_peak': round(max((mb for _, mb in items), default=0.0), 1),
                 'rss_mb_last': round(items[-1][1], 1) if items else None,
                 'rss_growth_mb': None if base is None else round(after[-1] - base, 2)}
        if name in navs:
            st = navs[name]
            entry.update({'ticks': _field(st, 'ticks'), 'overruns': _field(st, 'overruns'),
                          'tick_ms_max': _field(st, 'tick_ms_max'), 'goals_sent': sent[name],
                          'goals_reached': reached[name]})
        per[name] = entry
    return {'soaked_min': round((time.monotonic() - t0) / 60.0, 2), 'per_process': per,
            'collisions': _field(world, 'collided'), 'world_reached': _field(world, 'reached'),
            'died': dead, 'warmup_s': WARMUP_S}


def report(r: dict) -> str:
    """Format the soak's table."""
    lines = [f"soak: {r['robots']} navigators + fake world ({Path(r['world']).name}, "
             f"{r['policy']}), {r.get('soaked_min')} of {r['minutes']:g} min"]
    lines.append(f"  {'process':<11} {'RSS MB after warm-up':>20} {'peak':>7} {'growth':>7} "
                 f"{'ticks':>7} {'overruns':>8} {'tick ms max':>11} {'goals sent/reached':>18}")
    for name, e in r.get('per_process', {}).items():
        goals = f"{e['goals_sent']}/{e['goals_reached']}" if 'goals_sent' in e else ''
        lines.append(f"  {name:<11} {e['rss_mb_after_warmup']!s:>20} {e['rss_mb_peak']!s:>7} "
                     f"{e['rss_growth_mb']!s:>7} {e.get('ticks', '')!s:>7} "
                     f"{e.get('overruns', '')!s:>8} {e.get('tick_ms_max', '')!s:>11} "
                     f'{goals:>18}')
    lines.append(f"  collisions {r.get('collisions')}, processes died {r.get('died')}, "
                 f"exit codes {r.get('exit_codes')}")
    return '\n'.join(lines)


def passed(r: dict, max_growth_mb: float) -> bool:
    growth = [e['rss_growth_mb'] for e in r.get('per_process', {}).values()]
    return (r.get('collisions') == 0 and not r.get('died') and bool(growth)
            and all(g is not None and g < max_growth_mb for g in growth))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='gnn-rl-nav bench soak',
                                     description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--minutes', type=float, default=30.0, help='soak time (30)')
    parser.add_argument('--world', default='circle4')
    parser.add_argument('--robots', type=int)
    parser.add_argument('--policy', type=Path)
    parser.add_argument('--sample', type=float, default=30.0, help='RSS sample period [s]')
    parser.add_argument('--max-growth-mb', type=float, default=10.0)
    parser.add_argument('--log-dir', type=Path)
    parser.add_argument('--json', type=Path, help='write the figures here')
    args = parser.parse_args(argv)
    if not args.minutes > 0:
        raise ValueError(f'--minutes must be > 0, got {args.minutes}')
    sys.stdout.reconfigure(line_buffering=True)
    result = run(args.minutes, args.world, args.robots, args.policy, args.sample, args.log_dir)
    ok = passed(result, args.max_growth_mb)
    result['passed'] = ok
    print(report(result))
    print('PASS' if ok else 'FAIL', f'(0 collisions, no death, RSS growth < '
          f'{args.max_growth_mb:g} MB per process)')
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + '\n', encoding='utf-8')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
