"""
The QoS profiles of the nodes' topics, as a Turtlebot3 and its tools offer them (STYLE.md).

* sensors (``scan``, and ``odom`` as the navigator reads it): best effort in
  (``qos_profile_sensor_data``: a real Turtlebot3 publishes its scan best effort, and a reliable
  reader receives nothing from it); the fake world writes ``odom`` reliable depth 10, as
  ``turtlebot3_node`` does, which any reader matches;
* ``cmd_vel``: reliable depth 10 (what ``turtlebot3_node`` reads);
* goals: latched (transient local) depth 1, plus a volatile reader for RViz's "2D Goal Pose";
* ``/fleet/states``: written reliable (matches any reader), read best effort (matches any
  writer), deep enough for one message of every robot of a large fleet between two ticks;
* the JSON statuses, ``plan`` and ``/clock``: reliable;
* ``/fleet/stop``: latched (transient local) and reliable, depth 1, so a navigator that
  starts (or restarts) after the operator's stop still hears it.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    qos_profile_sensor_data,
    QoSProfile,
    ReliabilityPolicy,
)

SENSOR_QOS = qos_profile_sensor_data  # scan and odom in (best effort)
SCAN_QOS = qos_profile_sensor_data  # scan out (best effort, as the LDS-01 driver)
ODOM_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)  # odom out
CMD_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
GOAL_LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)
GOAL_VOLATILE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)
FLEET_PUB_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
FLEET_SUB_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT,
                           history=HistoryPolicy.KEEP_LAST)
STATUS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
PLAN_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
FLEET_STOP_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
