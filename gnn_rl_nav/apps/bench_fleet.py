"""
Fleet benchmark: do N navigator processes and the fake world on this machine keep 10 Hz.

``python -m gnn_rl_nav.apps.bench_fleet [--robots 10] [--seconds 30] [--json OUT]``

Runs :func:`gnn_rl_nav.apps.fleet.run_fleet` on the 10-robot circle (``config/worlds/
circle10.yaml``, every robot's goal across the circle, so every tick runs the whole pipeline
with up to 9 neighbours) for ``--seconds`` after the goals, and measures, from each navigator's
``navigator/status`` (published every tick), over the window after a warm-up:

* the achieved tick rate (ticks counted by the node / elapsed time) against the 10 Hz target;
* overruns (ticks whose compute time exceeded the control period, counted by the node);
* tick compute time percentiles [ms] (``tick_ms`` of every tick);
* the median and the largest gap between two consecutive statuses [ms] (the median is the
  timer's period whatever a stall of the machine did; the largest is a tick that came late).

The fleet keeps its rate when every robot achieves at least 95 % of 10 Hz and at most 1 % of
all ticks overrun (``tick_ms`` is wall time: a tick preempted by another process on a busy
machine counts). It also reports each process's CPU use during the run, how busy the whole
machine was and how much of that was this fleet (other work on a shared machine slows the
ticks down), and the load average.
With no shipped policy yet it uses an untrained policy file: the compute per tick is the same
(the network, APF and refinement run whatever the weights), only the driving differs.
It prints a table and a verdict (exit status 0 when the rate is kept), and writes the result
as JSON with ``--json``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import sys
import tempfile

from gnn_rl_nav.apps.fleet import (
    FleetConfig,
    parse_params,
    percentile,
    run_fleet,
    shipped_policy,
)

TARGET_HZ = 10.0
RATE_SLACK = 0.05  # a robot keeps the rate when it achieves >= 95 % of it
OVERRUN_SLACK = 0.01  # and the fleet overruns on at most 1 % of its ticks


def _loadavg() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def window_stats(items: list, t_from: float, t_to: float) -> dict:
    """
    Tick statistics of one navigator from its statuses ``(arrival time [s], NavigatorStatus)``.

    :param t_from: start of the window (monotonic [s]); the status just before it is the base.
    :param t_to: end of the window.
    """
    inside = [(t, s) for t, s in items if t_from <= t <= t_to]
    before = [(t, s) for t, s in items if t < t_from]
    if len(inside) < 2:
        return {'ticks': 0, 'rate_hz': 0.0, 'overruns': None, 'tick_ms_p50': None,
                'tick_ms_p99': None, 'tick_ms_max': None, 'core_ms_p50': None,
                'core_ms_p99': None, 'gap_ms_p50': None, 'max_gap_ms': None, 'states': []}
    base = before[-1] if before else inside[0]
    t0, s0 = base
    t1, s1 = inside[-1]
    ticks = s1.ticks - s0.ticks
    ms = [s.tick_ms for _, s in inside if s.tick_ms is not None]
    core = [s.core_ms for _, s in inside if s.core_ms is not None]
    times = [t for t, _ in inside]
    gaps = [b - a for a, b in zip(times[:-1], times[1:], strict=True)]
    return {'ticks': ticks, 'rate_hz': round(ticks / (t1 - t0), 2) if t1 > t0 else 0.0,
            'overruns': s1.overruns - s0.overruns,
            'tick_ms_p50': percentile(ms, 50, 2), 'tick_ms_p99': percentile(ms, 99, 2),
            'tick_ms_max': round(max(ms), 2) if ms else None,
            'core_ms_p50': percentile(core, 50, 2), 'core_ms_p99': percentile(core, 99, 2),
            'gap_ms_p50': percentile([1e3 * g for g in gaps], 50, 1),
            'max_gap_ms': round(1e3 * max(gaps), 1) if gaps else None,
            'states': sorted({s.state for _, s in inside})}


def run(robots: int = 10, seconds: float = 30.0, warmup_s: float = 3.0,
        policy: Path | None = None, method: str | None = None, world: str = 'circle10',
        navigator_params: dict | None = None, quiet: bool = False) -> dict:
    """
    Run the benchmark and return its figures (see the module docstring).

    :param robots: navigator processes (robots of the world).
    :param seconds: [s] of running after the goals (the warm-up included).
    :param warmup_s: [s] after the goals that are not measured.
    :param policy: policy file (default: the shipped one, else an untrained one).
    """
    note = ''
    with tempfile.TemporaryDirectory(prefix='bench_fleet_') as tmp:
        if policy is None:
            policy = shipped_policy()
        if policy is None:
            import torch

            from gnn_rl_nav.core.policy import GnnPolicy, PolicyConfig

            torch.manual_seed(0)
            policy = Path(tmp) / 'untrained.pt'
            GnnPolicy(PolicyConfig()).save(policy, meta={'note': 'untrained, for timing'})
            note = 'no shipped policy yet: an untrained policy (same compute per tick)'
        cfg = FleetConfig(world=world, robots=robots, policy=policy, method=method,
                          navigator_params=dict(navigator_params or {}),
                          run_for_s=seconds, timeout_s=seconds, log_dir=Path(tmp) / 'logs',
                          quiet=quiet)
        result = run_fleet(cfg)
        if not result.goals_sent:
            raise RuntimeError(f'the fleet did not start: {result.reason}\n'
                               + '\n'.join(result.commands))
    # The window: from warmup_s after the first navigating status to the end of the run.
    starts = [t for items in result.navigator_history.values()
              for t, s in items if s.state != 'idle']
    ends = [items[-1][0] for items in result.navigator_history.values() if items]
    t_from = (min(starts) if starts else 0.0) + warmup_s
    t_to = min(ends) if ends else t_from
    per_robot = {name: window_stats(items, t_from, t_to)
                 for name, items in sorted(result.navigator_history.items())}
    rates = [r['rate_hz'] for r in per_robot.values()]
    overruns = [r['overruns'] or 0 for r in per_robot.values()]
    all_ms = [s.tick_ms for items in result.navigator_history.values()
              for t, s in items if t_from <= t <= t_to and s.tick_ms is not None]
    ticks = sum(r['ticks'] for r in per_robot.values())
    keeps = (bool(rates) and min(rates) >= TARGET_HZ * (1 - RATE_SLACK)
             and sum(overruns) <= OVERRUN_SLACK * ticks)
    run_s = max(result.run_s, 1e-9)
    cpu = {name: round(100.0 * s / run_s, 1) for name, s in result.cpu_run_s.items()}
    load = _loadavg()
    world = result.world_status
    return {
        'robots': robots, 'target_hz': TARGET_HZ, 'window_s': round(max(0.0, t_to - t_from), 2),
        'keeps_rate': keeps, 'rate_hz_min': min(rates, default=0.0),
        'rate_hz_mean': round(sum(rates) / len(rates), 2) if rates else 0.0,
        'overruns_total': sum(overruns), 'ticks_total': ticks,
        'tick_ms_p50': percentile(all_ms, 50, 2),
        'tick_ms_p99': percentile(all_ms, 99, 2),
        'tick_ms_max': round(max(all_ms), 2) if all_ms else None,
        'per_robot': per_robot, 'method': result.method, 'policy': Path(result.policy).name,
        'navigator_params': dict(navigator_params or {}),
        'note': note, 'fleet_outcome': result.outcome,
        'world_reached': world and world.reached, 'world_collided': world and world.collided,
        'start_s': round(result.start_s, 1), 'cpu_percent': cpu,
        'navigator_cpu_percent_mean': round(sum(v for k, v in cpu.items() if k != 'fake_world')
                                            / max(1, len(cpu) - 1), 1) if cpu else None,
        'cores': os.cpu_count(), 'load_average_1min': load,
        'machine_busy_percent': None if result.machine_busy is None
        else round(100.0 * result.machine_busy, 1),
        'fleet_share_percent': round(sum(cpu.values()) / (os.cpu_count() or 1), 1)
        if cpu else None}


def report(r: dict) -> str:
    """Format the benchmark's table and verdict."""
    lines = [f"fleet of {r['robots']} navigator processes + fake world, {r['method']} "
             f"({r['policy']}) {r['navigator_params'] or ''}, window {r['window_s']} s"]
    if r['note']:
        lines.append(f"  note: {r['note']}")
    lines.append(f"  {'robot':<8} {'rate Hz':>8} {'overruns':>8} {'tick ms p50':>11} "
                 f"{'p99':>7} {'max':>7} {'core ms p50':>11} {'p99':>7} {'gap ms p50':>10} "
                 f"{'max':>7}")
    for name, s in r['per_robot'].items():
        lines.append(f"  {name:<8} {s['rate_hz']:>8} {s['overruns']!s:>8} "
                     f"{s['tick_ms_p50']!s:>11} {s['tick_ms_p99']!s:>7} {s['tick_ms_max']!s:>7} "
                     f"{s['core_ms_p50']!s:>11} {s['core_ms_p99']!s:>7} {s['gap_ms_p50']!s:>10} "
                     f"{s['max_gap_ms']!s:>7}")
    lines.append(f"  CPU: fake world {r['cpu_percent'].get('fake_world')} %, navigator mean "
                 f"{r['navigator_cpu_percent_mean']} % (of one core); the machine ({r['cores']} "
                 f"cores) {r['machine_busy_percent']} % busy, of which this fleet "
                 f"{r['fleet_share_percent']} %; load average {r['load_average_1min']}")
    verdict = 'KEEPS' if r['keeps_rate'] else 'DOES NOT KEEP'
    lines.append(f"  {verdict} {r['target_hz']:g} Hz: min {r['rate_hz_min']} Hz, mean "
                 f"{r['rate_hz_mean']} Hz, {r['overruns_total']} overruns in {r['ticks_total']} "
                 f"ticks; tick p50/p99/max "
                 f"{r['tick_ms_p50']}/{r['tick_ms_p99']}/{r['tick_ms_max']} ms")
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m gnn_rl_nav.apps.bench_fleet',
                                     description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--robots', type=int, default=10)
    parser.add_argument('--seconds', type=float, default=30.0,
                        help='run time after the goals [s] (30)')
    parser.add_argument('--warmup', type=float, default=3.0, help='not measured [s] (3)')
    parser.add_argument('--policy', type=Path)
    parser.add_argument('--method')
    parser.add_argument('--world', default='circle10')
    parser.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='extra navigator parameter, e.g. refine_solver:=dual')
    parser.add_argument('--json', type=Path, help='write the result here')
    args = parser.parse_args(argv)
    result = run(args.robots, args.seconds, args.warmup, args.policy, args.method, args.world,
                 parse_params(args.param))
    print(report(result))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + '\n', encoding='utf-8')
    return 0 if result['keeps_rate'] else 1


if __name__ == '__main__':
    sys.exit(main())
