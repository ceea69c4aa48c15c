"""
Batched Stage-like simulator: B worlds x N robots, lidar, and the paper's scenarios.

Never imports rclpy. ``lidar_reference`` (slow loops, for tests) and ``bench`` are not imported
here.
"""

from gnn_rl_nav.sim.scenarios import load_settings, make_scenario, SCENARIOS
from gnn_rl_nav.sim.world import (
    ACTIVE,
    BatchedWorld,
    COLLIDED,
    LidarSpec,
    REACHED,
    RobotSpec,
    Scenario,
    STATUS_NAMES,
    TIMEOUT,
)

__all__ = [
    'ACTIVE',
    'BatchedWorld',
    'COLLIDED',
    'LidarSpec',
    'REACHED',
    'RobotSpec',
    'SCENARIOS',
    'STATUS_NAMES',
    'Scenario',
    'TIMEOUT',
    'load_settings',
    'make_scenario',
]
