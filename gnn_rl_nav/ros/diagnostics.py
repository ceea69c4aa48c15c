"""
``/diagnostics`` for the navigators: one ``DiagnosticStatus`` per robot.

A ``diagnostic_msgs/DiagnosticArray`` is built from the ROS-free
:class:`gnn_rl_nav.core.health.HealthSummary`. Each status is named ``gnn_rl_nav: <robot>``
(rqt_robot_monitor groups by the part before the colon), its ``hardware_id`` is the robot's
name, its level and message come from :func:`gnn_rl_nav.core.health.assess`, and its values are
:meth:`~gnn_rl_nav.core.health.HealthSummary.key_values`. No judging here: conversion only.
"""

from __future__ import annotations

from collections.abc import Iterable

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from gnn_rl_nav.core.health import assess, HealthSummary, HealthThresholds, Level

DIAGNOSTICS_TOPIC = '/diagnostics'  # absolute: the aggregator and rqt listen there
STATUS_PREFIX = 'gnn_rl_nav'
_LEVEL_BYTES = {level: bytes([int(level)]) for level in Level}


def status_name(robot: str) -> str:
    """Return the ``DiagnosticStatus.name`` of a robot's navigator."""
    return f'{STATUS_PREFIX}: {robot}'


def diagnostic_status(summary: HealthSummary, thresholds: HealthThresholds) -> DiagnosticStatus:
    """Build one robot's ``DiagnosticStatus`` (level, message, key/values) from its summary."""
    level, message = assess(summary, thresholds)
    return DiagnosticStatus(
        level=_LEVEL_BYTES[level], name=status_name(summary.robot), message=message,
        hardware_id=summary.robot,
        values=[KeyValue(key=k, value=v) for k, v in summary.key_values()])


def diagnostic_array(summaries: Iterable[HealthSummary], thresholds: HealthThresholds,
                     stamp: Time) -> DiagnosticArray:
    """Build a ``DiagnosticArray`` stamped ``stamp`` with one status per summary."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = [diagnostic_status(s, thresholds) for s in summaries]
    return msg


def level_of(status: DiagnosticStatus) -> Level:
    """Return the :class:`Level` of a received status (its ``level`` is a one-byte ``bytes``)."""
    raw = status.level
    return Level(raw[0] if isinstance(raw, (bytes, bytearray)) else int(raw))


def values_of(status: DiagnosticStatus) -> dict[str, str]:
    """Return a received status's key/values as a dictionary."""
    return {kv.key: kv.value for kv in status.values}
