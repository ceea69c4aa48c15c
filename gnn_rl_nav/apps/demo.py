"""
``gnn-rl-nav demo`` (``make demo``): a headless fleet over real DDS, end to end.

``gnn-rl-nav demo [--scenario circle] [--robots 4] [--seed 0] [--out out/demo] [--timeout 170]``

With the shipped policy, it starts the fake world and one navigator process per robot
(:func:`gnn_rl_nav.apps.fleet.run_fleet`: an isolated ROS domain, local discovery only), sends
the goals, runs the crossing to its end, and leaves in ``--out``:

* ``bag/``: the rosbag2 MCAP bag of the run (every robot's scan, odom, cmd_vel, goal_pose, plan
  and navigator status, ``/fleet/states``, ``/fake_world/status``);
* ``trajectories.png``: the map, starts, goals and every robot's path, read back from the bag;
* ``metrics.json``: outcome, arrivals, collisions, times, path lengths, separations, the
  navigators' tick times and overruns, the bag's size and message counts;
* ``world.yaml`` (the world that ran) and ``logs/`` (every process's output).

It prints a summary and exits 0 only when the run completed: every robot reached its goal with
no collision within ``--timeout`` seconds (the whole demo, start-up included); otherwise it says
what happened (a collision, a timeout, a process that failed) and exits 1.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import shutil
import sys
import time

import yaml

from gnn_rl_nav.apps.fleet import (
    add_fleet_arguments,
    bag_size,
    FleetConfig,
    FleetResult,
    parse_params,
    percentile,
    run_fleet,
)
from gnn_rl_nav.apps.trajectories import plot, world_history_from_bag
from gnn_rl_nav.core.status import WorldStatus

STOP_RESERVE_S = 12.0  # [s] of --timeout kept to stop the processes (8 s at most) and report


def metrics(result: FleetResult, history: list[WorldStatus], wall_s: float) -> dict:
    """Compute the run's metrics (what ``metrics.json`` holds)."""
    world = result.world
    final = history[-1] if history else result.world_status
    t_goals = final.goals_sent_t if final else None
    robots = []
    for spec, r in zip(world['robots'], final.robots if final else [], strict=False):
        straight = math.dist(spec['start'][:2], spec['goal'])
        t_end = r.reached_t if r.reached_t is not None else r.collided_t
        robots.append({
            'name': r.name, 'state': r.state, 'reached': r.state == 'reached',
            'collided': r.state == 'collided', 'collision': r.collision,
            'time_s': None if t_end is None or t_goals is None else round(t_end - t_goals, 2),
            'path_length_m': r.path_length, 'straight_line_m': round(straight, 3),
            'goal_distance_m': r.goal_distance, 'min_clearance_m': r.min_clearance})
    ticks = {}
    for name, items in result.navigator_history.items():
        statuses = [s for _, s in items]
        ms = [s.tick_ms for s in statuses if s.tick_ms is not None]
        last = statuses[-1] if statuses else None
        ticks[name] = {'ticks': last and last.ticks, 'overruns': last and last.overruns,
                       'tick_ms_p50': percentile(ms, 50), 'tick_ms_p99': percentile(ms, 99),
                       'tick_ms_max': last and last.tick_ms_max,
                       'bad_messages': last and last.bad_messages}
    times = [r['time_s'] for r in robots if r['reached'] and r['time_s'] is not None]
    return {
        'outcome': result.outcome, 'completed': result.completed, 'reason': result.reason,
        'world': world, 'method': result.method, 'policy': result.policy,
        'robots': len(world['robots']), 'reached': sum(r['reached'] for r in robots),
        'collisions': sum(r['collided'] for r in robots),
        'time_s': max(times) if times and len(times) == len(robots) else None,
        'mean_time_s': round(sum(times) / len(times), 2) if times else None,
        'total_path_length_m': round(sum(r['path_length_m'] or 0.0 for r in robots), 3),
        'min_separation_m': final and final.min_separation, 'per_robot': robots,
        'navigators': ticks, 'start_s': round(result.start_s, 2),
        'run_s': round(result.run_s, 2), 'wall_s': round(wall_s, 2),
        'bag': None if result.bag is None else {
            'path': str(result.bag), 'size_bytes': bag_size(result.bag),
            'messages': sum(result.bag_counts.values()), 'topics': result.bag_counts},
        'domain_id': result.domain_id, 'commands': result.commands}


def summary(m: dict) -> str:
    """Format the printed summary of a run."""
    lines = [f"{m['outcome'].upper()}: {m['reason']}",
             f"  world {m['world']['name']}, {m['robots']} robots, {m['method']}, "
             f"policy {Path(m['policy']).name}",
             f"  reached {m['reached']}/{m['robots']}, collisions {m['collisions']}, "
             f"time {m['time_s'] if m['time_s'] is not None else '-'} s "
             f"(start-up {m['start_s']} s, wall {m['wall_s']} s), min separation "
             f"{m['min_separation_m']} m"]
    for r in m['per_robot']:
        nav = m['navigators'].get(r['name'], {})
        t = r['time_s'] if r['time_s'] is not None else '-'
        lines.append(
            f"  {r['name']}: {r['state']:<8} time {t} s, path {r['path_length_m']} m "
            f"(straight {r['straight_line_m']} m), ticks "
            f"{nav.get('ticks')}, overruns {nav.get('overruns')}, tick p50/max "
            f"{nav.get('tick_ms_p50')}/{nav.get('tick_ms_max')} ms")
    if m['bag']:
        lines.append(f"  bag {m['bag']['path']}: {m['bag']['messages']} messages, "
                     f"{m['bag']['size_bytes'] / 1e6:.2f} MB")
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='gnn-rl-nav demo',
        description='Headless fleet demo over real DDS: the fake world and one navigator '
                    'process per robot; leaves a bag, a trajectory PNG and metrics JSON.')
    parser.add_argument('--scenario', default='circle',
                        help="simulator scenario (config/scenarios/), default 'circle'")
    add_fleet_arguments(parser)
    parser.add_argument('--out', type=Path, default=Path('out/demo'),
                        help='output folder (default out/demo)')
    parser.add_argument('--timeout', type=float, default=170.0,
                        help='seconds for the whole demo, start-up included (170)')
    args = parser.parse_args(argv)
    if not args.timeout > 0:
        raise ValueError(f'--timeout must be > 0, got {args.timeout}')
    t0 = time.monotonic()
    out = args.out
    for stale in ('bag', 'logs', 'trajectories.png', 'metrics.json', 'world.yaml'):
        target = out / stale
        if target.is_dir():
            shutil.rmtree(target)
        elif target.exists():
            target.unlink()
    out.mkdir(parents=True, exist_ok=True)
    if args.world:
        world = args.world
    else:
        from gnn_rl_nav.sim.scenarios import SCENARIOS

        if args.scenario not in SCENARIOS:
            raise ValueError(f"unknown scenario {args.scenario!r}; choose one of: "
                             f"{', '.join(SCENARIOS)}")
        world_file = out / 'world.yaml'
        robots = 4 if args.robots is None else args.robots
        world_file.write_text(yaml.safe_dump(
            {'name': f'{args.scenario}{robots}', 'scenario': args.scenario, 'robots': robots,
             'seed': 0 if args.seed is None else args.seed}), encoding='utf-8')
        world = str(world_file)
    cfg = FleetConfig(world=world, robots=args.robots if args.world else None,
                      seed=args.seed if args.world else None, policy=args.policy,
                      method=args.method, navigator_params=parse_params(args.param),
                      bag=out / 'bag', log_dir=out / 'logs', robot_model=args.robot_model,
                      scan_mount=args.scan_mount)
    # --timeout covers the whole demo: start-up, the run, stopping and reporting.
    cfg.deadline = t0 + max(1.0, args.timeout - STOP_RESERVE_S)
    cfg.timeout_s = args.timeout
    result = run_fleet(cfg)
    history = world_history_from_bag(result.bag) if result.bag else result.world_history
    m = metrics(result, history or result.world_history, time.monotonic() - t0)
    (out / 'metrics.json').write_text(json.dumps(m, indent=2) + '\n', encoding='utf-8')
    if history:
        plot(result.world, result.method, history, out / 'trajectories.png',
             f"{m['world']['name']}: {m['reached']}/{m['robots']} reached, "
             f"{m['collisions']} collisions, {m['time_s'] or '-'} s")
    print(summary(m))
    print(f'outputs in {out}/: bag/, trajectories.png, metrics.json, logs/')
    return 0 if result.completed else 1


if __name__ == '__main__':
    sys.exit(main())
