"""
The ``navigator`` program: ``ros2 run gnn_rl_nav navigator`` starts :func:`main`.

It checks the command line (unknown parameters, params files, YAML, namespace, remaps: one line
and exit 2), starts rclpy without its signal handlers, builds the
:class:`~gnn_rl_nav.ros.navigator_node.NavigatorNode` (a policy file it cannot use: exit 1,
naming it) and spins it on a single-threaded executor (the control loop of scans and ticks,
the health timers, the watchdog and the fleet reader are threads of the node's own). SIGINT
and SIGTERM only wake the main thread, which sends the zero and leaves within a second; so does
the lifecycle's shutdown transition, and so does a tick or sensor callback that raises.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from gnn_rl_nav.core.settings import PolicyFileError
from gnn_rl_nav.ros.navigator_node import (
    ConfigError,
    EXIT_CODE_CONFIG,
    NavigatorNode,
    NODE_NAME,
    SHUTDOWN_ACK_S,
)
from gnn_rl_nav.ros.params import check_command_line

# [s] the main thread checks this often for the shutdown transition or an ended thread of the
# node (a signal wakes it at once); each wake costs the robot's core a little (issue 14).
POLL_S = 0.25


def _fatal(text: str) -> None:
    """One line on stderr, as rclpy's logger would print it, and nothing else."""
    print(f'[FATAL] [{NODE_NAME}]: cannot start: {text}', file=sys.stderr, flush=True)


def main(args=None) -> int:
    """Entry point of ``ros2 run gnn_rl_nav navigator``; returns the exit status."""
    problem = check_command_line(sys.argv if args is None else args, NODE_NAME)
    if problem:
        _fatal(problem)
        return EXIT_CODE_CONFIG
    # rclpy's signal handlers shut the context down before the robot could be told to stop:
    # SIGINT and SIGTERM only wake the main thread; it sends the zero, then shuts down.
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl's RCLError on arguments it cannot parse
        _fatal(str(exc).split(', at ')[0].removeprefix('failed to initialize rcl: '))
        return EXIT_CODE_CONFIG
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: stop.set())
    node = spinner = None
    try:
        try:
            node = NavigatorNode()
        except PolicyFileError as exc:
            _fatal(str(exc))
            return 1
        except (ConfigError, ParameterException, ValueError) as exc:
            _fatal(str(exc).splitlines()[0])
            return EXIT_CODE_CONFIG
        # One thread for the node's rare callbacks (goals, controls, parameters, lifecycle,
        # /clock); the control loop (scans and tick), the health timers, the watchdog and the
        # fleet reader are threads of the node's own. A MultiThreadedExecutor for all of it
        # cost ~7 ms of CPU per 10 Hz tick here, idle: it rebuilds its wait set in Python at
        # least twice per callback (issue 14). (rclpy's experimental
        # EventsExecutor has no guard conditions, and with the tick run from the scan callback
        # instead it stopped after the first status.)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, name='executor', daemon=True)
        spinner.start()
        while not stop.wait(POLL_S) and rclpy.ok() and spinner.is_alive() and node.running \
                and not node.shutdown_requested.is_set():
            pass
        if node.shutdown_requested.is_set():
            time.sleep(SHUTDOWN_ACK_S)  # the shutdown transition's service answer goes out
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            try:
                node.stop_robot()
            except Exception:  # noqa: BLE001 - the context may already be shut down
                pass
        if spinner is not None:
            # The zero is out (acknowledged, or SHUTDOWN_ACK_S passed) and the gate sends
            # nothing else. Tearing down the executor (a tick may be in flight), the DDS
            # entities and the interpreter (torch, casadi) takes seconds on a busy robot:
            # leave now; the others see this participant go when its lease ends.
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
