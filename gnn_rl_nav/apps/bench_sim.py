"""
Throughput of the batched world: robot-steps per second of ``step()`` + ``scan()``.

``python -m gnn_rl_nav.apps.bench_sim`` prints one row per batch size and the speed-up of the
vectorised lidar over the reference loops. Robots drive towards their goals with a simple
proportional controller (computed outside the timed region), so they meet, collide and arrive
as in an episode.
"""

from __future__ import annotations

import argparse
import time

import torch

from gnn_rl_nav.core.geometry import wrap_angle
from gnn_rl_nav.sim.lidar_reference import reference_scan
from gnn_rl_nav.sim.scenarios import make_scenario
from gnn_rl_nav.sim.world import BatchedWorld, LidarSpec, RobotSpec


def goal_seeking_cmd(world: BatchedWorld) -> torch.Tensor:
    """(B, N, 2) turn towards the goal, drive at full speed when roughly facing it."""
    d = world.goal - world.pos
    err = wrap_angle(torch.atan2(d[..., 1], d[..., 0]) - world.yaw)
    v = world.robot.max_lin_vel * torch.cos(err).clamp_min(0.0)
    return torch.stack((v, 2.0 * err), dim=-1)


def _throughput(world: BatchedWorld, steps: int) -> tuple[float, float]:
    """Wall-clock and process CPU seconds spent in step() + scan() over ``steps`` steps."""
    wall = cpu = 0.0
    for _ in range(steps):
        cmd = goal_seeking_cmd(world)
        t0, c0 = time.perf_counter(), time.process_time()
        world.step(cmd)
        world.scan()
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
    return wall, cpu


def run(
    batch_sizes: tuple[int, ...] = (16, 64, 256),
    robots: int = 8,
    steps: int = 50,
    scenario: str = 'sparse',
    seed: int = 0,
    threads: int | None = 1,
    reference_batch: int = 2,
) -> list[dict]:
    """
    Measure robot-steps/s of step()+scan() per batch size, and the lidar speed-up.

    :param batch_sizes: worlds per batch to measure.
    :param robots: robots per world.
    :param steps: timed steps per batch size (after 3 warm-up steps).
    :param scenario: scenario name (see :data:`gnn_rl_nav.sim.scenarios.SCENARIOS`).
    :param seed: scenario seed.
    :param threads: torch intra-op threads of the world (``BatchedWorld(threads=...)``;
        None: torch's current setting).
    :param reference_batch: worlds used to time the reference lidar against the vectorised one.
    :return: one dict per batch size (``batch``, ``robots``, ``beams``, ``steps``, ``seconds``,
        ``cpu_seconds``, ``robot_steps_per_s``, ``robot_steps_per_cpu_s``: the same per second
        of this process's CPU time, which a busy shared machine disturbs less), then one with
        ``lidar_speedup`` (reference / vectorised time).
    """
    rows = []
    with torch.inference_mode():
        for batch in batch_sizes:
            sc = make_scenario(scenario, batch, robots, seed)
            world = BatchedWorld(sc, RobotSpec(), LidarSpec(), seed=seed, threads=threads)
            _throughput(world, 3)
            seconds, cpu = _throughput(world, steps)
            rows.append(
                {
                    'batch': batch,
                    'robots': robots,
                    'beams': world.lidar.beams,
                    'steps': steps,
                    'seconds': seconds,
                    'cpu_seconds': cpu,
                    'robot_steps_per_s': batch * robots * steps / seconds,
                    'robot_steps_per_cpu_s': batch * robots * steps / cpu,
                }
            )
        sc = make_scenario(scenario, reference_batch, robots, seed)
        world = BatchedWorld(sc, seed=seed, threads=threads)
        for _ in range(20):
            world.step(goal_seeking_cmd(world))
        t0 = time.perf_counter()
        reference_scan(world)
        t_ref = time.perf_counter() - t0
        repeats = 20
        t0 = time.perf_counter()
        for _ in range(repeats):
            world.scan()
        t_vec = (time.perf_counter() - t0) / repeats
        rows.append(
            {
                'batch': reference_batch,
                'robots': robots,
                'reference_s': t_ref,
                'vectorised_s': t_vec,
                'lidar_speedup': t_ref / t_vec,
            }
        )
    return rows


def main(argv: list[str] | None = None) -> None:
    """Command line: print the benchmark table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--batch-sizes', type=int, nargs='+', default=[16, 64, 256])
    parser.add_argument('--robots', type=int, default=8)
    parser.add_argument('--steps', type=int, default=50)
    parser.add_argument('--scenario', default='sparse')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--threads', type=int, default=1, help='0: torch default')
    args = parser.parse_args(argv)
    threads = args.threads or None
    rows = run(tuple(args.batch_sizes), args.robots, args.steps, args.scenario, args.seed, threads)
    print(f'threads={threads or torch.get_num_threads()} scenario={args.scenario}')
    for row in rows:
        if 'lidar_speedup' in row:
            print(
                f'lidar: reference {row["reference_s"] * 1e3:.1f} ms, vectorised '
                f'{row["vectorised_s"] * 1e3:.2f} ms ({row["batch"]} worlds x {row["robots"]} '
                f'robots): x{row["lidar_speedup"]:.0f}'
            )
        else:
            print(
                f'B={row["batch"]:5d} N={row["robots"]} beams={row["beams"]}: '
                f'{row["robot_steps_per_s"]:10.0f} robot-steps/s '
                f'({row["seconds"] / row["steps"] * 1e3:.2f} ms/step; '
                f'{row["robot_steps_per_cpu_s"]:.0f} per CPU-second)'
            )


if __name__ == '__main__':
    main()
