"""
``gnn-rl-nav bench latency | sim``: decision latency of one robot, simulator throughput.

``latency``: the time one robot needs from its inputs to a command, as the navigator node runs
it: :func:`~gnn_rl_nav.core.observation.build_observation` (neighbour selection, goal in the
robot frame) then ``Navigator.act`` with a batch of one, for each pipeline variant (the
Lagrangian one with each refinement solver) at 0, 5, 10 and 20 other robots around it. The
scans are realistic and cluttered: each sample is one of ``configs`` random worlds (obstacles
0.35-2.5 m away, the other robots 0.4-3 m away, all seen by the simulator's 180-beam LiDAR),
so the refinement is needed in some share of the calls; each row reports that share (the APF
path comes closer than ``d_safe`` to a scan point or a neighbour's disc), measured outside the
timed region. The observation keeps only the ``max_neighbours`` (6) nearest robots within the
communication radius: with 10 or 20 robots around, the farther ones enter neither the GCN nor
the APF / refinement as neighbour discs, only as LiDAR points where the scan sees them; each
row says how many neighbours the observation held. Rows of
``gnn_rl_nav.apps.bench_refine.run()`` are added when that module exists.

``sim``: :func:`gnn_rl_nav.apps.bench_sim.run` (robot-steps per second of step + LiDAR, and the
vectorised LiDAR's speed-up over the reference).

The shipped policy of each variant is used when present, else a freshly initialised
``GnnPolicy`` (timing does not depend on the weights; the JSON says which).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
from pathlib import Path
import sys
import time

import numpy as np
import torch

from gnn_rl_nav.core.settings import DEFAULT_REFINE_SOLVER
from gnn_rl_nav.eval.harness import UsageError

KINDS = ('latency', 'sim')
NEIGHBOURS = (0, 5, 10, 20)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # noqa: D401 - argparse's hook
        raise UsageError(message)


# ---------------------------------------------------------------------------- latency inputs
def cluttered_world(neighbours: int, gen: torch.Generator, obstacles: int = 8):
    """
    Build one world around robot 0: obstacles and ``neighbours`` other robots close by.

    :param neighbours: other robots, 0.4-3 m from robot 0 and >= 0.4 m from each other.
    :param gen: random generator.
    :param obstacles: circles and boxes (0.2-0.6 m across), surfaces 0.35-2.5 m from robot 0.
    :return: a :class:`~gnn_rl_nav.sim.world.BatchedWorld` with one world.
    """
    from gnn_rl_nav.sim.world import BatchedWorld, Scenario

    def uni(lo: float, hi: float) -> float:
        return lo + (hi - lo) * float(torch.rand((), generator=gen))

    size, centre = 12.0, (6.0, 6.0)
    robots = [(centre[0], centre[1], uni(-math.pi, math.pi))]
    while len(robots) < neighbours + 1:
        r, a = uni(0.4, 3.0), uni(-math.pi, math.pi)
        x, y = centre[0] + r * math.cos(a), centre[1] + r * math.sin(a)
        if all(math.hypot(x - px, y - py) >= 0.4 for px, py, _ in robots):
            robots.append((x, y, uni(-math.pi, math.pi)))
    circles, boxes = [], []
    tries = 0
    while len(circles) + len(boxes) < obstacles and tries < 1000:
        tries += 1
        half = uni(0.1, 0.3)
        r, a = uni(0.35, 2.5) + half, uni(-math.pi, math.pi)
        x, y = centre[0] + r * math.cos(a), centre[1] + r * math.sin(a)
        if any(math.hypot(x - px, y - py) < half * 1.5 + 0.25 for px, py, _ in robots):
            continue
        if uni(0, 1) < 0.5:
            circles.append((x, y, half))
        else:
            boxes.append((x - half, y - half, x + half, y + half))
    n = len(robots)
    goal_angle = uni(-math.pi, math.pi)
    goals = [(centre[0] + 4.0 * math.cos(goal_angle), centre[1] + 4.0 * math.sin(goal_angle))]
    goals += [(x, y) for x, y, _ in robots[1:]]
    sc = Scenario(
        name='latency',
        map_size=torch.tensor([[size, size]]),
        start=torch.tensor([robots], dtype=torch.float32),
        goal=torch.tensor([goals], dtype=torch.float32).view(1, n, 2),
        circles=torch.tensor([circles], dtype=torch.float32).view(1, -1, 3),
        circle_mask=torch.ones((1, len(circles)), dtype=torch.bool),
        boxes=torch.tensor([boxes], dtype=torch.float32).view(1, -1, 4),
        box_mask=torch.ones((1, len(boxes)), dtype=torch.bool),
        max_steps=10,
    )
    world = BatchedWorld(sc)
    speeds = torch.rand((1, n), generator=gen) * world.robot.max_lin_vel  # [m/s]
    turns = (torch.rand((1, n), generator=gen) - 0.5) * 2.0
    world.vel = torch.stack((speeds, turns), dim=-1)
    return world


def robot_inputs(world, frames: int) -> dict:
    """World-frame inputs of robot 0, as the node has them (scan stack, pose, others)."""
    scan = world.scan()[0, 0]
    pos, yaw, vel = world.pos[0], world.yaw[0], world.vel[0]
    other_vel = torch.stack((vel[1:, 0] * torch.cos(yaw[1:]), vel[1:, 0] * torch.sin(yaw[1:])),
                            dim=-1)
    return {
        'scan': scan.expand(1, frames, -1).clone(),
        'pose': torch.cat((pos[0], yaw[:1]))[None],
        'vel': vel[:1].clone(),
        'goal_world': world.goal[0, :1].clone(),
        'other_pos': pos[None, 1:].clone(),
        'other_vel': other_vel[None],
        'other_mask': torch.ones((1, pos.shape[0] - 1), dtype=torch.bool),
    }


def _policy(method: str, seed: int):
    from gnn_rl_nav.core.navigator import default_policy_file
    from gnn_rl_nav.core.policy import GnnPolicy
    from gnn_rl_nav.resources import policy_path

    name = default_policy_file(method)
    try:
        path = policy_path(name)
        return GnnPolicy.load(path), str(path)
    except FileNotFoundError:
        torch.manual_seed(seed)
        return GnnPolicy(), f'fresh GnnPolicy (no shipped {name}; timing does not depend on ' \
                            'the weights)'


def _needs_refinement(navigator, obs) -> bool:
    """Tell whether the APF path comes closer than d_safe to an obstacle (margin included)."""
    from gnn_rl_nav.core.geometry import path_segments, point_segment_distance

    s = navigator.settings
    raw, _ = navigator.policy.act(obs, deterministic=True)
    decoded = navigator.policy.decode(raw)
    points, mask, margin = navigator.obstacles(obs)
    path = navigator.apf(decoded['path'], navigator.k_rep(decoded['k_rep']), obs, points, mask,
                         margin)
    a, b = path_segments(path)
    d = point_segment_distance(points, a, b) - margin[:, None, :]  # (1, n, M)
    d = d.masked_fill(~mask[:, None, :], math.inf)
    return bool(d.numel()) and float(d.min()) < s.d_safe


def latency(samples: int = 200, configs: int = 20, seed: int = 0,
            neighbours: tuple[int, ...] = NEIGHBOURS,
            solvers: tuple[str, ...] = ('sqp', 'ipopt', 'dual'),
            inference: tuple[str, ...] = ('torch', 'onnx'), progress: bool = True,
            refine_rows: bool = True) -> dict:
    """
    Time observation -> command for one robot (see the module docstring).

    :param samples: timed calls per row (after 5 warm-up calls).
    :param configs: random cluttered worlds per neighbour count, cycled through.
    :param seed: seed of the worlds (and of a fresh policy).
    :param neighbours: other-robot counts.
    :param solvers: refinement solvers for ``gnn-rl-apf-lagrangian``.
    :param inference: ``torch`` (``Navigator`` on the ``.pt``) and/or ``onnx`` (the robot's
        torch-free :class:`~gnn_rl_nav.core.runtime.OnnxNavigator` on the shipped ``.onnx``,
        numpy observation); each row says which.
    :param refine_rows: also run ``gnn_rl_nav.apps.bench_refine`` (when it exists).
    :return: ``{'rows': [...], 'policies': {...}, 'notes': [...], 'refine_rows': [...]}``.
    """
    from gnn_rl_nav.core.navigator import (
        METHODS,
        Navigator,
        NavigatorSettings,
        REFINE_FAILED_STOP,
    )
    from gnn_rl_nav.core.observation import build_observation

    have_refine = importlib.util.find_spec('gnn_rl_nav.core.refine') is not None
    variants = []
    for method in METHODS:
        if method == 'gnn-rl-apf-lagrangian':
            variants += [(method, solver) for solver in solvers]
        else:
            variants.append((method, None))
    rows, policies, notes = [], {}, []
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with torch.inference_mode():
            inputs = {}
            for k in neighbours:
                gen = torch.Generator().manual_seed(seed * 1000 + k)
                inputs[k] = [robot_inputs(cluttered_world(k, gen), 3) for _ in range(configs)]
            for method, solver in variants:
                if method == 'gnn-rl-apf-lagrangian' and not have_refine:
                    notes.append(f'{method} ({solver}): skipped, gnn_rl_nav.core.refine is not '
                                 'available')
                    continue
                net, source = _policy(method, seed)
                policies[method] = source
                settings = NavigatorSettings(method=method,
                                             refine_solver=solver or DEFAULT_REFINE_SOLVER)
                nav = Navigator(net, settings)
                spec = net.config.obs
                backends = {'torch': (build_observation, nav.act, lambda x: x)}
                if 'onnx' in inference and source.endswith('.pt'):
                    from gnn_rl_nav.core import runtime
                    from gnn_rl_nav.core.onnx_policy import onnx_beside, OnnxPolicy

                    onav = runtime.OnnxNavigator(OnnxPolicy.load(onnx_beside(source)), settings)
                    backends['onnx'] = (runtime.build_observation, onav.act,
                                        lambda x: {k: v.numpy() for k, v in x.items()})
                backends = {b: f for b, f in backends.items() if b in inference}
                for k in neighbours:
                    obs_list = [build_observation(**x, spec=spec) for x in inputs[k]]
                    need = [_needs_refinement(nav, o) for o in obs_list] \
                        if method != 'gnn-rl' else [False] * configs
                    held = [int(o.nbr_mask.sum()) for o in obs_list]
                    for backend, (build, act, convert) in backends.items():
                        xs = [convert(x) for x in inputs[k]]
                        times, failed = [], 0
                        for j in range(samples + 5):
                            x = xs[j % configs]
                            t0 = time.perf_counter()
                            decision = act(build(**x, spec=spec))
                            elapsed = (time.perf_counter() - t0) * 1e3
                            if j >= 5:
                                times.append(elapsed)
                                failed += int(decision.status[0] == REFINE_FAILED_STOP)
                        t = np.asarray(times)
                        used = [need[j % configs] for j in range(5, samples + 5)]
                        row = {
                            'method': method,
                            'refine_solver': solver,
                            'inference': backend,
                            'neighbours': k,
                            'neighbours_in_observation': float(np.mean(held)),
                            'p50_ms': float(np.percentile(t, 50)),
                            'p99_ms': float(np.percentile(t, 99)),
                            'mean_ms': float(t.mean()),
                            'samples': len(times),
                            'refine_needed_share': (float(np.mean(used))
                                                    if method != 'gnn-rl' else None),
                            'refine_failed_share': (failed / len(times)
                                                    if method == 'gnn-rl-apf-lagrangian'
                                                    else None),
                        }
                        rows.append(row)
                        if progress:
                            print(format_latency_row(row), flush=True)
    finally:
        torch.set_num_threads(threads)
    from gnn_rl_nav.core.observation import ObservationSpec

    k_max = ObservationSpec().max_neighbours
    notes.append(
        f'the observation holds at most max_neighbours = {k_max} robots within the '
        'communication radius (nearest first); farther ones enter neither the GCN nor the '
        'APF / refinement as neighbour discs, only as LiDAR points (see '
        'neighbours_in_observation)')
    notes.append('refine_needed_share: share of timed calls whose APF path came closer than '
                 'd_safe to a scan point or a neighbour disc (measured outside the timing); '
                 'for gnn-rl and gnn-rl-apf it is what the refinement would have had to fix')
    out = {'kind': 'latency', 'threads': 1, 'configs': configs, 'seed': seed, 'rows': rows,
           'policies': policies, 'notes': notes, 'refine_rows': []}
    if refine_rows and importlib.util.find_spec('gnn_rl_nav.apps.bench_refine') is not None:
        from gnn_rl_nav.apps import bench_refine

        out['refine_rows'] = list(bench_refine.run())
    return out


def format_latency_row(row: dict) -> str:
    """One latency row as a line of the printed table."""
    method = row['method'] + (f' ({row["refine_solver"]})' if row.get('refine_solver') else '')
    method += f' [{row.get("inference", "torch")}]'
    need = row.get('refine_needed_share')
    fail = row.get('refine_failed_share')
    return (f'{method:40s} {row["neighbours"]:3d} nbrs ({row["neighbours_in_observation"]:.0f} '
            f'in obs): p50 {row["p50_ms"]:7.3f} ms  p99 {row["p99_ms"]:7.3f} ms  '
            f'n={row["samples"]}'
            + (f'  refine needed {100 * need:.0f} %' if need is not None else '')
            + (f', failed {100 * fail:.0f} %' if fail is not None else ''))


def _write(data: dict, path: str | None) -> None:
    if path:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(data, indent=2) + '\n', encoding='utf-8')
        print(f'wrote {p}')


def main(argv: list[str] | None = None) -> int:
    """Run ``gnn-rl-nav bench latency|sim [--json PATH]``."""
    p = _Parser(prog='gnn-rl-nav bench', description=__doc__.strip().splitlines()[0])
    p.add_argument('kind', help='latency | sim')
    p.add_argument('--json', default=None, help='write the rows here')
    p.add_argument('--samples', type=int, default=200, help='latency: timed calls per row')
    p.add_argument('--configs', type=int, default=20, help='latency: random worlds per row')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--batch-sizes', type=int, nargs='+', default=[16, 64, 256],
                   help='sim: worlds per batch')
    p.add_argument('--robots', type=int, default=8, help='sim: robots per world')
    p.add_argument('--steps', type=int, default=50, help='sim: timed steps per batch size')
    args = p.parse_args(argv)
    if args.kind not in KINDS:
        raise UsageError(f'unknown benchmark {args.kind!r}; choose one of: {", ".join(KINDS)}')
    for name in ('samples', 'configs', 'robots', 'steps'):
        if getattr(args, name) < 1:
            raise UsageError(f'--{name} must be >= 1, got {getattr(args, name)}')
    if args.kind == 'latency':
        print('decision latency of one robot (build_observation + Navigator.act, B = 1, '
              '1 torch thread)')
        data = latency(args.samples, args.configs, args.seed)
        for method, source in data['policies'].items():
            print(f'policy for {method}: {source}')
        for note in data['notes']:
            print(f'note: {note}')
        for row in data['refine_rows']:
            print('refine: ' + ', '.join(f'{k}={v}' for k, v in row.items()))
    else:
        from gnn_rl_nav.apps import bench_sim as sim_bench

        if any(b < 1 for b in args.batch_sizes):
            raise UsageError('--batch-sizes must all be >= 1')
        rows = sim_bench.run(tuple(args.batch_sizes), args.robots, args.steps, seed=args.seed)
        data = {'kind': 'sim', 'rows': rows}
        for row in rows:
            if 'lidar_speedup' in row:
                print(f'lidar: reference {row["reference_s"] * 1e3:.1f} ms, vectorised '
                      f'{row["vectorised_s"] * 1e3:.2f} ms: x{row["lidar_speedup"]:.0f}')
            else:
                print(f'B={row["batch"]:5d} N={row["robots"]} beams={row["beams"]}: '
                      f'{row["robot_steps_per_s"]:10.0f} robot-steps/s '
                      f'({row["robot_steps_per_cpu_s"]:.0f} per CPU-second)')
    _write(data, args.json)
    return 0


if __name__ == '__main__':
    sys.exit(main())
