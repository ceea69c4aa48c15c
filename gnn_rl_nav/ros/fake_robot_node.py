"""
The ``fake_robot`` entry point: Turtlebot3s without the robots, to test navigators headless.

``ros2 run gnn_rl_nav fake_robot --ros-args -p mode:=replay -p bag:=bags/circle4`` or
``... -p mode:=sim -p world:=circle4 -p send_goals:=true``

A thin dispatcher: it reads the parameter ``mode`` and runs one of two nodes, each with its own
parameter table (the parameter names are those of the single node this used to be):

* ``replay``: :class:`gnn_rl_nav.ros.replay_node.ReplayNode` plays a rosbag2 bag;
* ``sim``: :class:`gnn_rl_nav.ros.fake_world_node.SimNode` simulates a fleet in a world file.

Both are named ``fake_robot`` (remap ``__node`` as usual). The process ends with the node's exit
status: 0 at the end of a bag that does not loop, or on Ctrl-C; 1 when it cannot start (a
broken bag, an unknown world, a bad value), with one line naming the fault.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from gnn_rl_nav.ros.bag import BagError
from gnn_rl_nav.ros.fake_common import MODE_PARAMETER, MODES, NODE_NAME
from gnn_rl_nav.ros.params import describe


def requested_mode() -> str:
    """
    Return the ``mode`` the command line (``-p``, ``--params-file``) asks for.

    A short-lived probe node of the same name reads it, so every way rcl takes parameters
    (remapped names, wildcard keys of a parameter file) counts as it will for the real node.
    """
    probe = Node(NODE_NAME, start_parameter_services=False, enable_rosout=False)
    try:
        return probe.declare_parameter(
            MODE_PARAMETER.name, MODE_PARAMETER.default,
            describe(MODE_PARAMETER, read_only=True)).value
    finally:
        probe.destroy_node()


def make_node() -> Node:
    """Build the node of the requested mode; ValueError names a mode that does not exist."""
    mode = requested_mode()
    if mode == 'replay':
        from gnn_rl_nav.ros.replay_node import ReplayNode

        return ReplayNode()
    if mode == 'sim':
        from gnn_rl_nav.ros.fake_world_node import SimNode

        return SimNode()
    raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")


def main(args=None) -> int:
    """Entry point of ``ros2 run gnn_rl_nav fake_robot``; returns the exit status."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        try:
            node = make_node()
        except (BagError, ValueError, FileNotFoundError) as exc:
            rclpy.logging.get_logger(NODE_NAME).fatal(f'cannot start: {exc}')
            return 1
        while rclpy.ok() and not node.finished:
            rclpy.spin_once(node, timeout_sec=0.1)
        code = node.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        # Ctrl-C shuts the context down, and a callback publishing at that moment fails:
        # that is the end of the run, not an error (anything else is).
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
