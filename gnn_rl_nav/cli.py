"""
``gnn-rl-nav``: the project's command line.

Subcommands (each module parses its own arguments, imported only when used):

* ``train``      PPO training with the behaviour-cloning warm start (``gnn_rl_nav.train``);
* ``ship``       a run's policy into ``gnn_rl_nav/policies/`` with its model card;
* ``eval``       the paper's protocols for one method (``gnn_rl_nav.eval.harness``);
* ``reproduce``  Tables 2-5 and Figs. 6-8 into ``docs/results.md`` (``gnn_rl_nav.eval.report``);
* ``arena``      scenario x robots x realism x method into ``docs/arena.md``;
* ``bench``      ``latency`` (decision time per robot), ``sim`` (simulator throughput),
  ``ros-latency`` (scan-in to cmd_vel-out of a navigator process over DDS), ``fleet`` (control
  rate of a fleet of navigator processes);
* ``demo``       the headless fleet over real DDS (``gnn_rl_nav.apps.demo``);
* ``record``     record a fleet run into a rosbag2 MCAP bag (``gnn_rl_nav.apps.record``).
* ``export``     a policy's actor as ONNX, the file the robot runs (``gnn_rl_nav.apps.export``).

A user mistake (unknown scenario, missing file, bad value) prints one line and exits with 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

COMMANDS = {
    'train': ('gnn_rl_nav.train.cli', 'train a policy (BC warm start + PPO)'),
    'ship': ('gnn_rl_nav.train.ship', 'copy a trained policy into policies/ with its card'),
    'eval': ('gnn_rl_nav.eval.harness', 'evaluate a method on one of the paper protocols'),
    'reproduce': ('gnn_rl_nav.eval.report', 'regenerate docs/results.md (Tables 2-5)'),
    'arena': ('gnn_rl_nav.eval.arena', 'the arena grid into docs/arena.md (issue 11)'),
    'bench': ('gnn_rl_nav.apps.bench', 'benchmarks: latency | sim | ros-latency | fleet'),
    'demo': ('gnn_rl_nav.apps.demo', 'headless fleet demo over real DDS'),
    'record': ('gnn_rl_nav.apps.record', 'record a fleet run into an MCAP bag'),
    'export': ('gnn_rl_nav.apps.export', 'a policy as ONNX, the file the robot runs'),
}

ROS_BENCHES = {'ros-latency': 'gnn_rl_nav.apps.bench_latency',
               'fleet': 'gnn_rl_nav.apps.bench_fleet',
               'footprint': 'gnn_rl_nav.apps.footprint',
               'soak': 'gnn_rl_nav.apps.soak'}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog='gnn-rl-nav',
        description='Decentralized GNN + PPO + APF + Lagrangian navigation for Turtlebot3 fleets.',
    )
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    for name, (_, help_text) in COMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    if not argv or argv[0] in ('-h', '--help'):
        parser.print_help()
        return 0 if argv else 2
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        parser.print_usage(sys.stderr)
        print(f'gnn-rl-nav: unknown command {command!r}; choose from {", ".join(COMMANDS)}',
              file=sys.stderr)
        return 2
    module_name = COMMANDS[command][0]
    if command == 'bench' and rest and rest[0] in ROS_BENCHES:  # these need rclpy
        module_name, rest = ROS_BENCHES[rest[0]], rest[1:]
    module = importlib.import_module(module_name)
    try:
        return int(module.main(rest) or 0)
    except (ValueError, FileNotFoundError) as exc:
        print(f'gnn-rl-nav {command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
