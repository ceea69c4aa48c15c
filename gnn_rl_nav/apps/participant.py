"""
A program's own ROS participant: one node in its own rclpy context, spun on a daemon thread.

The fleet run's monitor (:class:`gnn_rl_nav.apps.fleet.FleetMonitor`) and the footprint
benchmark's status watch build on it: a subclass calls ``__init__``, makes its subscriptions
and publishers on :attr:`Participant.node`, then :meth:`Participant.start`; :meth:`close`
stops the thread and shuts the context down. rclpy is imported only when one is built.
"""

from __future__ import annotations

import threading


class Participant:
    """One node in its own rclpy context on ``domain_id``; callbacks and readers share ``lock``."""

    def __init__(self, domain_id: int, node_name: str, args: list[str] | None = None):
        """
        Join the domain (not spinning yet: see :meth:`start`).

        :param args: rclpy's command-line arguments (None: this process's ``sys.argv``).
        """
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(args=args, context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(node_name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, thread_name: str | None = None) -> None:
        """Spin the node on a daemon thread until :meth:`close`."""
        self._thread = threading.Thread(target=self._spin, name=thread_name, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        """Stop spinning, destroy the node and shut the context down."""
        import rclpy

        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)
