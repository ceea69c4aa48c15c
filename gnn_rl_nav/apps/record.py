"""
``gnn-rl-nav record``: run a headless fleet over real DDS and record it into a rosbag2 MCAP bag.

``gnn-rl-nav record --out bags/circle4_small --world circle4_small``

The run is :func:`gnn_rl_nav.apps.fleet.run_fleet` (the fake world and one navigator process
per robot on an isolated domain); the bag's ``metadata.yaml`` carries the run's description
under ``custom_data`` (key ``gnn_rl_nav``), so a replay can rebuild the same navigators.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import sys

from gnn_rl_nav.apps.fleet import (
    add_fleet_arguments,
    bag_size,
    FleetConfig,
    parse_params,
    run_fleet,
)


def _positive(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f'must be > 0, got {text}')
    return value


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
                      bag=args.out, compress=not args.no_compress, log_dir=args.logs,
                      robot_model=args.robot_model, scan_mount=args.scan_mount)
    result = run_fleet(cfg)
    print(f'{result.outcome}: {result.reason}')
    if result.bag is not None:
        total = sum(result.bag_counts.values())
        print(f'bag {result.bag}: {total} messages, {bag_size(result.bag) / 1e6:.2f} MB, '
              f'{len(result.bag_counts)} topics')
        if args.png:
            from gnn_rl_nav.apps.trajectories import plot_bag

            print(f'trajectories: {plot_bag(result.bag, args.png)}')
    if not result.completed:
        print(f'logs: {result.log_dir}')
    return 0 if result.completed else 1


if __name__ == '__main__':
    sys.exit(main())
