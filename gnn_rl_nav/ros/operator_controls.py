"""
The operator's controls of a navigator: cancel, pause / resume, and the fleet-wide stop.

* ``navigator/cancel``, ``navigator/pause``, ``navigator/resume`` (``std_srvs/srv/Trigger``,
  relative: ``/tb3_0/navigator/cancel``): cancel drops the goal and stops (state ``idle``);
  pause stops and keeps the goal (state ``paused``, the stuck timer does not run); resume
  drives on. The response says what was done (``success`` false: nothing to do, e.g. cancel
  without a goal, with the reason in ``message``).
* ``/fleet/stop`` (``std_msgs/msg/Bool``, absolute, latched: reliable, transient local,
  depth 1): ``true`` stops every navigator that hears it at once (a hold in the command gate:
  zero now, and zero from every tick until released), ``false`` releases it. Being latched, a
  navigator started or restarted after the stop hears it too, as long as the stop's publisher
  lives (``ros2 topic pub`` without ``--once``; see the README).

The node owns the behaviour (:class:`Controls` is how it is told); this module only converts.
"""

from __future__ import annotations

from typing import Protocol

from rclpy.node import Node
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from gnn_rl_nav.ros.qos import FLEET_STOP_QOS

FLEET_STOP_TOPIC = '/fleet/stop'
SERVICES = ('navigator/cancel', 'navigator/pause', 'navigator/resume')


class Controls(Protocol):
    """What the controls ask of the node; each returns (done, message)."""

    def cancel_goal(self, reason: str) -> tuple[bool, str]: ...

    def set_paused(self, paused: bool, reason: str) -> tuple[bool, str]: ...

    def set_fleet_stop(self, stop: bool, reason: str) -> tuple[bool, str]: ...


class OperatorControls:
    """Create the services and the ``/fleet/stop`` subscription of ``node`` for ``controls``."""

    def __init__(self, node: Node, controls: Controls, callback_group=None) -> None:
        self._controls = controls
        cancel, pause, resume = SERVICES
        node.create_service(Trigger, cancel, self._on_cancel, callback_group=callback_group)
        node.create_service(Trigger, pause, self._on_pause, callback_group=callback_group)
        node.create_service(Trigger, resume, self._on_resume, callback_group=callback_group)
        node.create_subscription(Bool, FLEET_STOP_TOPIC, self._on_fleet_stop, FLEET_STOP_QOS,
                                 callback_group=callback_group)

    @staticmethod
    def _answer(response, result: tuple[bool, str]):
        response.success, response.message = result
        return response

    def _on_cancel(self, _request, response):
        return self._answer(response,
                            self._controls.cancel_goal('goal cancelled (navigator/cancel)'))

    def _on_pause(self, _request, response):
        return self._answer(response, self._controls.set_paused(True, 'paused (navigator/pause)'))

    def _on_resume(self, _request, response):
        return self._answer(response, self._controls.set_paused(False, 'resumed'))

    def _on_fleet_stop(self, msg: Bool) -> None:
        self._controls.set_fleet_stop(bool(msg.data), f'fleet stop on {FLEET_STOP_TOPIC}')
