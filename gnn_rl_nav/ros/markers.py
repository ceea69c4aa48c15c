"""
``navigator/markers``: what a navigator is thinking, as a ``visualization_msgs/MarkerArray``.

For RViz's MarkerArray display: the robot's footprint, its heading and name, the ``d_safe`` ring
(scan points inside it would break the refinement's clearance, Eq. 12), the goal with its
tolerance, every neighbour heard (a disc of the robot radius with its name above it), the
policy's path and the refined path (line strips from the robot). Everything is in the world
frame (no tf needed): robot-frame paths are placed with the robot's pose.

Namespaces are ``<robot>/<what>`` and ids are stable (0 for the one-marker namespaces, a slot
per neighbour name), so RViz replaces markers in place and several robots' markers can share
one display. :class:`MarkerBuilder` remembers what it showed last: a neighbour that is no
longer heard, or everything when the pose is lost, gets a ``DELETE``; every marker also carries
a ``lifetime`` so a dead navigator's markers fade out of RViz on their own.
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import NamedTuple

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point
import numpy as np
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

MARKERS_TOPIC = 'navigator/markers'  # relative: the robot's namespace moves it
RING_SEGMENTS = 48  # line segments of a drawn circle
LINE_WIDTH = 0.02  # [m]
TEXT_HEIGHT = 0.12  # [m]
TEXT_LIFT = 0.3  # [m] text this far above the ground
FOOTPRINT_HEIGHT = 0.05  # [m] drawn thickness of the flat discs

COLORS = {
    'footprint': (0.1, 0.4, 0.9, 0.6), 'heading': (0.1, 0.4, 0.9, 1.0),
    'name': (1.0, 1.0, 1.0, 1.0), 'd_safe': (1.0, 0.55, 0.0, 1.0),
    'goal': (0.1, 0.8, 0.2, 0.5), 'neighbours': (0.5, 0.5, 0.5, 0.6),
    'neighbour_names': (0.9, 0.9, 0.9, 1.0), 'policy_path': (0.2, 0.9, 0.2, 1.0),
    'refined_path': (0.9, 0.1, 0.6, 1.0),
}
NAMESPACES = tuple(COLORS)


class MarkerScene(NamedTuple):
    """What one robot's markers show (plain numbers; world frame unless said otherwise)."""

    robot: str
    frame_id: str  # the world frame
    pose: tuple[float, float, float] | None  # (x [m], y [m], yaw [rad]); None: not known
    robot_radius: float  # [m]
    d_safe: float  # [m]
    neighbours: Sequence[tuple[str, tuple[float, float]]] = ()  # (name, (x, y) [m])
    policy_path: np.ndarray | None = None  # (n, 2) robot frame [m]
    refined_path: np.ndarray | None = None  # (n, 2) robot frame [m]
    goal: tuple[float, float] | None = None  # [m]
    goal_tolerance: float = 0.0  # [m]


def namespace(robot: str, what: str) -> str:
    """Return the marker namespace ``<robot>/<what>``."""
    return f'{robot}/{what}'


def to_world(path: np.ndarray, pose: tuple[float, float, float]) -> np.ndarray:
    """Place a robot-frame path (n, 2) [m] in the world; returns (n + 1, 2), robot first."""
    pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    world = np.empty((len(pts) + 1, 2))
    world[0] = pose[:2]
    world[1:, 0] = pose[0] + c * pts[:, 0] - s * pts[:, 1]
    world[1:, 1] = pose[1] + s * pts[:, 0] + c * pts[:, 1]
    return world


class MarkerBuilder:
    """
    Build a robot's ``MarkerArray``, deleting what it showed before and no longer shows.

    :param lifetime_s: how long RViz keeps a marker without an update [s] (0: forever).
    """

    def __init__(self, lifetime_s: float = 3.0) -> None:
        if not (math.isfinite(lifetime_s) and lifetime_s >= 0):
            raise ValueError(f'lifetime_s must be a finite number >= 0 [s], got {lifetime_s!r}')
        sec = int(lifetime_s)
        self._lifetime = Duration(sec=sec, nanosec=int(round((lifetime_s - sec) * 1e9)))
        self._shown: set[tuple[str, int]] = set()
        self._slots: dict[str, int] = {}  # neighbour name -> its stable id

    def build(self, scene: MarkerScene, stamp: Time) -> MarkerArray:
        """Return the markers of ``scene`` stamped ``stamp`` (plus DELETEs of vanished ones)."""
        markers: list[Marker] = []
        heard = {name for name, _ in scene.neighbours}
        self._slots = {n: i for n, i in self._slots.items() if n in heard}

        def add(what: str, marker_id: int, kind: int, **fields) -> Marker:
            m = Marker(ns=namespace(scene.robot, what), id=marker_id, type=kind,
                       action=Marker.ADD, lifetime=self._lifetime, frame_locked=False)
            m.header.frame_id = scene.frame_id
            m.header.stamp = stamp
            m.pose.orientation.w = 1.0
            m.color = ColorRGBA(r=COLORS[what][0], g=COLORS[what][1], b=COLORS[what][2],
                                a=COLORS[what][3])
            for name, value in fields.items():
                setattr(m, name, value)
            markers.append(m)
            return m

        pose = scene.pose
        if pose is not None:
            x, y, yaw = pose
            disc = 2.0 * scene.robot_radius
            m = add('footprint', 0, Marker.CYLINDER)
            m.pose.position.x, m.pose.position.y = float(x), float(y)
            m.pose.position.z = 0.5 * FOOTPRINT_HEIGHT
            m.scale.x = m.scale.y = disc
            m.scale.z = FOOTPRINT_HEIGHT
            m = add('heading', 0, Marker.ARROW)
            m.points = [_point(x, y, FOOTPRINT_HEIGHT),
                        _point(x + disc * math.cos(yaw), y + disc * math.sin(yaw),
                               FOOTPRINT_HEIGHT)]
            m.scale.x, m.scale.y, m.scale.z = 0.03, 0.06, 0.06  # shaft, head width, head length
            m = add('name', 0, Marker.TEXT_VIEW_FACING, text=scene.robot)
            m.pose.position.x, m.pose.position.y, m.pose.position.z = float(x), float(y), TEXT_LIFT
            m.scale.z = TEXT_HEIGHT
            m = add('d_safe', 0, Marker.LINE_STRIP, points=_ring(x, y, scene.d_safe))
            m.scale.x = LINE_WIDTH
            for what, path in (('policy_path', scene.policy_path),
                               ('refined_path', scene.refined_path)):
                if path is not None and len(path):
                    pts = to_world(path, pose)
                    m = add(what, 0, Marker.LINE_STRIP,
                            points=[_point(px, py, 0.01) for px, py in pts])
                    m.scale.x = LINE_WIDTH
        if scene.goal is not None:
            m = add('goal', 0, Marker.CYLINDER)
            m.pose.position.x, m.pose.position.y = float(scene.goal[0]), float(scene.goal[1])
            m.pose.position.z = 0.5 * FOOTPRINT_HEIGHT
            m.scale.x = m.scale.y = max(2.0 * scene.goal_tolerance, 0.05)
            m.scale.z = FOOTPRINT_HEIGHT
        for name, (nx, ny) in sorted(scene.neighbours):
            slot = self._slot(name)
            m = add('neighbours', slot, Marker.CYLINDER)
            m.pose.position.x, m.pose.position.y = float(nx), float(ny)
            m.pose.position.z = 0.5 * FOOTPRINT_HEIGHT
            m.scale.x = m.scale.y = 2.0 * scene.robot_radius
            m.scale.z = FOOTPRINT_HEIGHT
            m = add('neighbour_names', slot, Marker.TEXT_VIEW_FACING, text=name)
            m.pose.position.x, m.pose.position.y = float(nx), float(ny)
            m.pose.position.z = TEXT_LIFT
            m.scale.z = TEXT_HEIGHT

        shown = {(m.ns, m.id) for m in markers}
        for ns, marker_id in sorted(self._shown - shown):
            gone = Marker(ns=ns, id=marker_id, action=Marker.DELETE)
            gone.header.frame_id = scene.frame_id
            gone.header.stamp = stamp
            markers.append(gone)
        self._shown = shown
        return MarkerArray(markers=markers)

    def _slot(self, name: str) -> int:
        """Return a neighbour's id: kept while it is heard, the lowest free one for a new one."""
        if name not in self._slots:
            used = set(self._slots.values())
            self._slots[name] = next(i for i in range(len(used) + 1) if i not in used)
        return self._slots[name]


def _point(x: float, y: float, z: float = 0.0) -> Point:
    return Point(x=float(x), y=float(y), z=float(z))


def _ring(x: float, y: float, radius: float) -> list[Point]:
    """Return a closed circle of ``RING_SEGMENTS`` segments around (x, y) [m]."""
    angles = np.linspace(0.0, 2.0 * math.pi, RING_SEGMENTS + 1)
    return [_point(x + radius * math.cos(a), y + radius * math.sin(a), 0.01) for a in angles]
