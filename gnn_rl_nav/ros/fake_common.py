"""
What the two fake-robot nodes share: the node name, the modes, the parameter declaration.

Also the protocol of :mod:`gnn_rl_nav.ros.fake_robot_node`'s spin loop: it ends when the node's
engine has ``finished`` and exits with its ``exit_code``.
"""

from __future__ import annotations

from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node

from gnn_rl_nav.ros.params import describe, ParamSpec

NODE_NAME = 'fake_robot'
MODES = ('sim', 'replay')
MODE_PARAMETER = ParamSpec('mode', 'sim', "'sim' (a simulated fleet) or 'replay' (a bag)",
                           choices=MODES)


class FakeRobotNode(Node):
    """
    Base of the replay node and the sim node: ``mode`` and the node's own parameter table.

    ``mode`` is read-only and must be the node's own :attr:`mode`; the parameter values are in
    :attr:`values`. The subclass sets :attr:`engine` (its background work), whose ``finished``
    and ``exit_code`` the spin loop reads.
    """

    mode = ''
    engine = None  # ReplayEngine | SimEngine

    def __init__(self, table: tuple[ParamSpec, ...], live: tuple[str, ...] = ()) -> None:
        super().__init__(NODE_NAME)
        values = {}
        for spec in (MODE_PARAMETER, *table):
            self.declare_parameter(spec.name, spec.default,
                                   describe(spec, read_only=spec.name not in live))
            try:
                values[spec.name] = self.get_parameter(spec.name).value
            except ParameterUninitializedException:  # a string array without a default
                values[spec.name] = ()
        if values['mode'] != self.mode:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {values['mode']!r}")
        self.values = values

    @property
    def finished(self) -> bool:
        return self.engine.finished

    @property
    def exit_code(self) -> int:
        return self.engine.exit_code

    def close(self) -> None:
        """Stop the node's background work (before ``destroy_node``)."""
        self.engine.close()
