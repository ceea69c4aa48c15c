"""
The navigator's decision without torch: onnxruntime for the network, numpy for the rest.

What runs on the robot, tick by tick (B = 1, but every function is batched like the torch
pipeline of :mod:`gnn_rl_nav.core.navigator`, so the two can be compared row for row):

1. observation (Section 4.1): goal and neighbours into the robot frame, the K nearest
   neighbours within the communication radius (:func:`build_observation`);
2. the exported actor (:class:`~gnn_rl_nav.core.onnx_policy.OnnxPolicy`): path and ``k_rep``;
3. obstacles (scan points plus neighbour discs) and the APF (Eq. 9-10, :func:`apply_apf`);
4. the refinement (Eq. 11-15) of :mod:`gnn_rl_nav.core.refine` on numpy arrays;
5. the pure-pursuit follower (:func:`follow`) and the status rules of
   :meth:`Navigator.act <gnn_rl_nav.core.navigator.Navigator.act>`.

**One source.** The network has one definition (:mod:`gnn_rl_nav.core.policy`); the ONNX graph
is traced from it and checked against it (``test/test_export.py``). For the geometry around it
(observation, APF, follower: about a hundred lines) this module's numpy functions are the
reference, and the batched torch functions the simulator and the trainer use are tested against
them on random and simulator batches (``test/test_runtime.py``), as is the whole pipeline over
simulator episodes. Exporting that geometry into the graph instead would tie every shipped
``.onnx`` to today's APF and follower (a change there would need a re-export of every policy)
and put its data-dependent parts (neighbour selection over a varying count, the follower's
arc-length search) through the exporter; making the torch code array-API generic would
rewrite the training path for the robot's sake. numpy float32 follows torch float32 operation
for operation, so the two agree to rounding (commands within 1e-5).

:func:`load_navigator` picks the backend: ``inference='onnx'`` (this module), ``'torch'``
(:class:`~gnn_rl_nav.core.navigator.Navigator`, imported only then) or ``'auto'`` (ONNX when
the ``.onnx`` exists beside the ``.pt``); both answer :meth:`decide` with numpy arrays, so the
node has one code path.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import hashlib
from pathlib import Path
import time

import numpy as np

from gnn_rl_nav.core.observation import finite_rows, ObservationSpec
from gnn_rl_nav.core.onnx_policy import onnx_beside, OnnxPolicy
from gnn_rl_nav.core.refine.kernels import _ckernels  # None where the extension was not built
from gnn_rl_nav.core.settings import (
    AT_GOAL,
    BODY_TOLERANCE,
    ESCAPE_BAND,
    FollowerSettings,
    GUARD_FRACTIONS,
    GUARD_TOLERANCE,
    INVALID_INPUT,
    NavigatorSettings,
    OK,
    PolicyFileError,
    PREDICT_MAX_SPEED,
    REFINE_FAILED_STOP,
)

INFERENCE = ('auto', 'onnx', 'torch')
F32 = np.float32
# The status codes as plain ints for the array operations of act (numpy looks up its protocol
# attributes on an IntEnum's class at every comparison: ~2 us each here).
_OK, _REFINE_FAILED_STOP, _AT_GOAL, _INVALID_INPUT = (
    int(c) for c in (OK, REFINE_FAILED_STOP, AT_GOAL, INVALID_INPUT))


# -- observation (core/geometry.py, core/observation.py) --------------------------------------
def world_to_robot(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(B, M, 2) world points [m] in the frame of (B, 3) poses (x, y [m], yaw [rad])."""
    c = np.cos(pose[:, 2])[:, None]
    s = np.sin(pose[:, 2])[:, None]
    d = points - pose[:, None, :2]
    return np.stack((c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]), axis=-1)


def rotate_vectors(vec: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate (B, M, 2) vectors by (B,) angles [rad] counter-clockwise."""
    c = np.cos(angle)[:, None]
    s = np.sin(angle)[:, None]
    return np.stack((c * vec[..., 0] - s * vec[..., 1], s * vec[..., 0] + c * vec[..., 1]), -1)


def select_neighbours(pose: np.ndarray, other_pos: np.ndarray, other_vel: np.ndarray,
                      other_mask: np.ndarray, spec: ObservationSpec
                      ) -> tuple[np.ndarray, np.ndarray]:
    """
    Select the K nearest other robots within the communication radius, robot frame, nearest first.

    :param pose: (B, 3) own world pose; ``other_pos`` / ``other_vel`` (B, M, 2) world positions
        [m] and velocities [m/s] of candidates, ``other_mask`` (B, M) bool.
    :return: ``nbr`` (B, K, 4) (x, y, vx, vy) and ``nbr_mask`` (B, K).
    """
    k = spec.max_neighbours
    b, m = other_pos.shape[:2]
    nbr = np.zeros((b, k, 4), dtype=pose.dtype)
    mask = np.zeros((b, k), dtype=bool)
    take = min(k, m)
    if take == 0:
        return nbr, mask
    rel = world_to_robot(other_pos, pose)
    vel = rotate_vectors(other_vel, -pose[:, 2])
    with np.errstate(invalid='ignore', over='ignore'):
        dist = np.sqrt(rel[..., 0] ** 2 + rel[..., 1] ** 2)
        usable = other_mask & (dist <= spec.comm_radius) & np.isfinite(dist)
    dist = np.where(usable, dist, np.inf)
    order = np.argsort(dist, axis=1, kind='stable')[:, :take]
    rows = np.arange(b)[:, None]  # plain indexing: take_along_axis's checks cost more than it
    feats = np.concatenate((rel, vel), -1)[rows, order]
    sel = usable[rows, order]
    nbr[:, :take] = np.where(sel[..., None], feats, 0.0)
    mask[:, :take] = sel
    return nbr, mask


@dataclass
class Observation:
    """The policy inputs of B robots as numpy arrays (fields of ``ObservationBatch``)."""

    scan: np.ndarray  # (B, F, beams) [m]
    goal: np.ndarray  # (B, 2) robot frame [m]
    vel: np.ndarray  # (B, 2) (v [m/s], w [rad/s])
    nbr: np.ndarray  # (B, K, 4) robot frame (x, y [m], vx, vy [m/s])
    nbr_mask: np.ndarray  # (B, K) bool

    def finite_rows(self) -> np.ndarray:
        """(B,) True where every input of the row is finite."""
        return finite_rows(self, np.isfinite)

    def zero_rows(self, rows: np.ndarray) -> 'Observation':
        """Copy with the given rows replaced by harmless finite values."""
        out = Observation(self.scan.copy(), self.goal.copy(), self.vel.copy(), self.nbr.copy(),
                          self.nbr_mask.copy())
        for field in (out.scan, out.goal, out.vel, out.nbr):
            field[rows] = 0.0
        out.nbr_mask[rows] = False
        return out


def build_observation(scan: np.ndarray, pose: np.ndarray, vel: np.ndarray,
                      goal_world: np.ndarray, other_pos: np.ndarray, other_vel: np.ndarray,
                      other_mask: np.ndarray, spec: ObservationSpec = ObservationSpec()
                      ) -> Observation:
    """
    Assemble the policy inputs of B robots from world-frame quantities (float32).

    :param scan: (B, F, beams) stacked scans [m]; ``pose`` (B, 3); ``vel`` (B, 2);
        ``goal_world`` (B, 2) [m]; ``other_pos``, ``other_vel`` (B, M, 2), ``other_mask`` (B, M).
    :raises ValueError: on wrong shapes.
    """
    scan = np.asarray(scan, dtype=F32)
    b = scan.shape[0]
    if scan.shape[1:] != (spec.frames, spec.beams):
        raise ValueError(f'scan must be (B, {spec.frames}, {spec.beams}), got {scan.shape}')
    pose, vel, goal_world = (np.asarray(x, dtype=F32) for x in (pose, vel, goal_world))
    for name, x, shape in (('pose', pose, (b, 3)), ('vel', vel, (b, 2)),
                           ('goal_world', goal_world, (b, 2))):
        if x.shape != shape:
            raise ValueError(f'{name} must be {shape}, got {x.shape}')
    other_pos = np.asarray(other_pos, dtype=F32).reshape(b, -1, 2)
    other_vel = np.asarray(other_vel, dtype=F32).reshape(b, -1, 2)
    other_mask = np.asarray(other_mask, dtype=bool).reshape(b, -1)
    goal = world_to_robot(goal_world[:, None, :], pose)[:, 0]
    nbr, nbr_mask = select_neighbours(pose, other_pos, other_vel, other_mask, spec)
    return Observation(scan, goal, vel, nbr, nbr_mask)


@functools.lru_cache(maxsize=8)
def _beam_cos_sin(spec: ObservationSpec, dtype: np.dtype) -> tuple[np.ndarray, np.ndarray]:
    """Return the beam angles' cos and sin (beams,) in ``dtype``, computed once (read-only)."""
    ang = spec.beam_angles().astype(dtype)
    cos, sin = np.cos(ang), np.sin(ang)
    cos.flags.writeable = sin.flags.writeable = False
    return cos, sin


def scan_points(scan: np.ndarray, spec: ObservationSpec) -> tuple[np.ndarray, np.ndarray]:
    """Robot-frame points (B, beams, 2) [m] and mask (B, beams) of the newest frame."""
    if scan.ndim == 3:
        scan = scan[:, -1]
    cos, sin = _beam_cos_sin(spec, scan.dtype)
    pts = np.stack((scan * cos, scan * sin), axis=-1)
    mask = np.isfinite(scan) & (scan < spec.range_max - 1e-6)
    return pts, mask


def obstacles(obs: Observation, spec: ObservationSpec, robot_radius: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scan points plus neighbour discs: points (B, M, 2), mask (B, M), margin (B, M) [m]."""
    pts, mask = scan_points(obs.scan, spec)
    margin = np.zeros(mask.shape, dtype=pts.dtype)
    nbr_margin = np.full(obs.nbr_mask.shape, robot_radius, dtype=pts.dtype)
    return (np.concatenate((pts, obs.nbr[..., :2]), 1), np.concatenate((mask, obs.nbr_mask), 1),
            np.concatenate((margin, nbr_margin), 1))


# -- APF (core/apf.py, Eq. 9-10) -----------------------------------------------------------------
def _repulsion_c(path, points, mask, k_rep, r_safe, margin, min_distance, moved):
    """:func:`repulsion` in one call of the C kernels (float32 rows), or None (no fit)."""
    f32 = np.float32
    arrays = [a for a in (path, points, k_rep, margin, moved) if a is not None]
    if _ckernels is None or any(a.dtype != f32 for a in arrays) or mask.dtype != np.bool_ \
            or path.ndim != 3 or k_rep.shape != (len(path),):
        return None
    out = np.empty(path.shape, dtype=f32)
    _ckernels.repulsion(
        np.ascontiguousarray(path), np.ascontiguousarray(points), np.ascontiguousarray(mask),
        np.ascontiguousarray(k_rep), None if margin is None else np.ascontiguousarray(margin),
        None if moved is None else np.ascontiguousarray(moved), float(r_safe),
        float(min_distance), out)
    return out


def repulsion(path: np.ndarray, points: np.ndarray, mask: np.ndarray, k_rep: np.ndarray,
              r_safe: float, margin: np.ndarray | None = None,
              min_distance: float = 0.02, moved: np.ndarray | None = None,
              kernel: str = 'auto') -> np.ndarray:
    """
    (B, n, 2) sum of the repulsive forces of Eq. 10 on every path point [m].

    ``kernel``: ``auto`` runs float32 rows in one call of the C kernels where they are built
    (``repulsion`` in ``core/refine/_ckernels.c``: the same values bit for bit, the sum in
    numpy's order; issue 14), ``numpy`` always here.
    """
    if kernel == 'auto':
        fast = _repulsion_c(path, points, mask, k_rep, r_safe, margin, min_distance, moved)
        if fast is not None:
            return fast
    diff = path[:, :, None, :] - points[:, None, :, :]  # q - O
    if moved is not None:  # (B, n, M, 2): the obstacles when the robot reaches each point
        diff = diff - moved
    centre = np.sqrt(diff[..., 0] ** 2 + diff[..., 1] ** 2)
    d = centre if margin is None else centre - margin[:, None, :]
    d = np.maximum(d, min_distance)
    active = mask[:, None, :] & (d <= r_safe)
    mag = np.where(active, (1.0 / d - 1.0 / r_safe) / np.square(d), 0.0).astype(path.dtype)
    unit = diff / np.maximum(centre, 1e-9)[..., None]
    return k_rep[:, None, None] * (mag[..., None] * unit).sum(axis=2)


def obstacle_velocities(points: np.ndarray, mask: np.ndarray, nbr: np.ndarray,
                        nbr_mask: np.ndarray, radius: float, kernel: str = 'auto') -> np.ndarray:
    """
    Return (B, S + K, 2) obstacle velocities [m/s], as :func:`core.apf.obstacle_velocities`.

    ``kernel``: ``auto`` runs float32 rows in one call of the C kernels where they are built
    (``obstacle_velocities`` in ``core/refine/_ckernels.c``: numpy's values bit for bit; the
    numpy form's (B, S, K) distances cost ~0.1 ms a tick in a fleet of ten, issue 14),
    ``numpy`` always here.
    """
    if kernel == 'auto' and _ckernels is not None and points.dtype == nbr.dtype == np.float32 \
            and mask.dtype == nbr_mask.dtype == np.bool_ and points.ndim == 3 \
            and nbr.shape[1] <= points.shape[1]:
        out = np.empty(points.shape, dtype=np.float32)
        _ckernels.obstacle_velocities(
            np.ascontiguousarray(points), np.ascontiguousarray(mask), np.ascontiguousarray(nbr),
            np.ascontiguousarray(nbr_mask), PREDICT_MAX_SPEED, radius + BODY_TOLERANCE, out)
        return out
    k = nbr.shape[1]
    s = points.shape[1] - k
    vel = nbr[..., 2:4]
    speed = np.sqrt(np.square(vel).sum(-1, keepdims=True))
    vel = vel * (PREDICT_MAX_SPEED / np.maximum(speed, PREDICT_MAX_SPEED))
    vel = np.where(nbr_mask[..., None], vel, 0.0).astype(points.dtype)
    if k == 0 or s == 0:
        return np.concatenate((np.zeros_like(points[:, :s]), vel), 1)
    rel = points[:, :s, None, :] - nbr[:, None, :, :2]
    d = np.where(nbr_mask[:, None, :], np.sqrt(rel[..., 0] ** 2 + rel[..., 1] ** 2), np.inf)
    idx = d.argmin(axis=2)  # (B, S): the nearest neighbour of each scan point
    body = (d.min(axis=2) <= radius + BODY_TOLERANCE) & mask[:, :s]
    scan_vel = np.take_along_axis(vel, idx[..., None], 1)
    return np.concatenate((np.where(body[..., None], scan_vel, 0.0).astype(points.dtype), vel), 1)


def arrival_times(path: np.ndarray, v_max: float, horizon: float) -> np.ndarray:
    """(B, n) [s] when the robot reaches each path point at ``v_max``, capped at ``horizon``."""
    step = np.diff(path, axis=1, prepend=np.zeros_like(path[:, :1]))
    return np.minimum(np.sqrt(np.square(step).sum(-1)).cumsum(1) / v_max, horizon)


def apply_apf(path: np.ndarray, points: np.ndarray, mask: np.ndarray, k_rep: np.ndarray,
              r_safe: float, margin: np.ndarray | None = None,
              max_shift: float = 0.3, tangential: float = 0.0, goal: np.ndarray | None = None,
              goal_radius: float = 0.0, velocities: np.ndarray | None = None,
              v_max: float = 0.22, predict_s: float = 0.0) -> np.ndarray:
    """
    Move the path by the APF, its goal factor and clockwise term; shifts capped at ``max_shift``.

    As :func:`gnn_rl_nav.core.apf.apply_apf` (``goal``: (B, 2) robot frame [m]; ``velocities``
    (B, M, 2) [m/s] of :func:`obstacle_velocities` for ``predict_s`` [s]).
    """
    moved = None
    if predict_s > 0.0 and velocities is not None:
        moved = (arrival_times(path, v_max, predict_s)[:, :, None, None]
                 * velocities[:, None, :, :]).astype(path.dtype)
    shift = repulsion(path, points, mask, k_rep, r_safe, margin, moved=moved)
    if goal_radius > 0.0 and goal is not None:
        rho = np.sqrt(np.square(path - goal[:, None, :]).sum(-1, keepdims=True))
        shift = shift * np.square(np.minimum(rho / goal_radius, 1.0))
    if tangential:
        shift = shift + tangential * np.stack((shift[..., 1], -shift[..., 0]), axis=-1)
    norm = np.sqrt(np.square(shift).sum(-1, keepdims=True))
    shift = shift * np.minimum(max_shift / np.maximum(norm, max_shift), 1.0)
    return path + shift


# -- follower (core/follower.py) -----------------------------------------------------------------
def points_along(path: np.ndarray, lookaheads: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Return the points (B, K, 2) at the arc lengths ``lookaheads`` and the path length (B,)."""
    b, n = path.shape[:2]
    pts = np.concatenate((np.zeros_like(path[:, :1]), path), axis=1)
    seg = pts[:, 1:] - pts[:, :-1]
    seg_len = np.sqrt(seg[..., 0] ** 2 + seg[..., 1] ** 2)
    cum = np.cumsum(seg_len, axis=1)  # (B, n)
    total = cum[:, -1]
    s = np.minimum(np.asarray(lookaheads, dtype=path.dtype)[None, :], total[:, None])  # (B, K)
    idx = np.minimum((cum[:, None, :] < s[..., None]).sum(-1), n - 1)  # searchsorted, 'left'
    rows = np.arange(b)[:, None]
    before = np.where(idx > 0, cum[rows, np.maximum(idx - 1, 0)], 0.0).astype(path.dtype)
    t = np.clip((s - before) / np.maximum(seg_len[rows, idx], 1e-9), 0.0, 1.0)
    return pts[rows, idx] + t[..., None] * seg[rows, idx], total


def chord_clearance(targets: np.ndarray, points: np.ndarray, mask: np.ndarray,
                    required: np.ndarray) -> np.ndarray:
    """Smallest slack (B, K) [m] of the chords origin -> targets (B, K, 2) (core.follower's)."""
    if points.shape[1] == 0:
        return np.full(targets.shape[:2], np.inf, dtype=targets.dtype)
    tx, ty = targets[..., 0:1], targets[..., 1:2]  # (B, K, 1)
    px, py = points[:, None, :, 0], points[:, None, :, 1]  # (B, 1, M)
    len2 = np.maximum(tx * tx + ty * ty, 1e-12)
    t = np.clip((px * tx + py * ty) / len2, 0.0, 1.0)  # (B, K, M)
    dx, dy = px - t * tx, py - t * ty
    gap = np.sqrt(dx * dx + dy * dy) - required[:, None, :]
    return np.where(mask[:, None, :], gap, np.inf).min(-1)


def _pursued_point_c(path: np.ndarray, lookaheads: list[float], points: np.ndarray,
                     mask: np.ndarray, required: np.ndarray):
    """:func:`pursued_point` with obstacles in one call of the C kernels, or None (no fit)."""
    f32 = np.float32
    if _ckernels is None or path.dtype != f32 or points.dtype != f32 or required.dtype != f32 \
            or mask.dtype != np.bool_ or path.ndim != 3 or path.shape[1] < 1:
        return None
    out = np.empty((len(path), 3), dtype=f32)
    _ckernels.pursue(np.ascontiguousarray(path), np.asarray(lookaheads, dtype=f32),
                     np.ascontiguousarray(points), np.ascontiguousarray(mask),
                     np.ascontiguousarray(required), out)
    return out[:, :2], out[:, 2]


def pursued_point(path: np.ndarray, settings: FollowerSettings,
                  obstacles: tuple | None = None,
                  kernel: str = 'auto') -> tuple[np.ndarray, np.ndarray]:
    """
    Return the steered-at point (B, 2) and the path length (B,) [m] (core.follower's twin).

    ``kernel``: ``auto`` runs the obstacle case (float32) in one call of the C kernels where
    they are built (``core/refine/_ckernels.c``, ``pursue``: the same values bit for bit, ~20x
    fewer calls on a robot's row, issue 14), ``numpy`` always here.
    """
    longer = settings.lookaheads() if obstacles is not None else []
    if longer and kernel == 'auto':
        fast = _pursued_point_c(path, longer + [settings.lookahead], *obstacles)
        if fast is not None:
            return fast
    along, total = points_along(path, longer + [settings.lookahead])  # farthest first, base last
    if not longer:
        return along[:, 0], total
    points, mask, required = obstacles
    clear = chord_clearance(along[:, :-1], points, mask, required) >= 0.0  # (B, K)
    first = clear.argmax(1)  # the farthest clear one of a row
    chosen = along[np.arange(len(path)), first]
    return np.where(clear.any(1)[:, None], chosen, along[:, -1]), total


def arc_positions(v: np.ndarray, w: np.ndarray, times: list[float]) -> np.ndarray:
    """Positions (..., T, 2) [m] after (v, w) for ``times`` [s] (core.follower's twin)."""
    t = np.asarray(times, dtype=v.dtype)
    half = 0.5 * w[..., None] * t
    chord = v[..., None] * t * np.sinc(half / np.pi).astype(v.dtype)
    return np.stack((chord * np.cos(half), chord * np.sin(half)), axis=-1)


def worst_slack(points: np.ndarray, mask: np.ndarray, required: np.ndarray) -> np.ndarray:
    """Return ``min_m (||p_m|| - required_m)`` (B,) [m] (core.follower's twin)."""
    if points.shape[1] == 0:
        return np.full(len(points), np.inf, dtype=points.dtype)
    return np.where(mask, np.sqrt(np.square(points).sum(-1)) - required, np.inf).min(-1)


def creep_guard(cmd: np.ndarray, points: np.ndarray, mask: np.ndarray, required: np.ndarray,
                horizon: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the guarded commands and ``blocked`` (B,) (core.follower's twin)."""
    blocked = np.zeros(len(cmd), dtype=bool)
    if horizon <= 0 or points.shape[1] == 0:
        return cmd, blocked
    now = worst_slack(points, mask, required)
    inside = now < 0.0
    if not inside.any():
        return cmd, blocked
    v = cmd[:, 0:1] * np.asarray(GUARD_FRACTIONS, dtype=cmd.dtype)  # (B, F)
    ends = arc_positions(v, np.broadcast_to(cmd[:, 1:2], v.shape), [0.5 * horizon, horizon])
    diff = points[:, None, None] - ends[:, :, :, None]  # (B, F, T, M, 2)
    gap = np.sqrt(np.square(diff).sum(-1)) - required[:, None, None]
    after = np.where(mask[:, None, None], gap, np.inf).min(-1).min(-1)  # (B, F)
    keeps = after >= (now - GUARD_TOLERANCE)[:, None]
    chosen = np.where(keeps.any(1), v[np.arange(len(v)), keeps.argmax(1)], 0.0)
    guarded = cmd.copy()
    guarded[:, 0] = np.where(inside, chosen, cmd[:, 0])
    return guarded, inside & (guarded[:, 0] <= 0.0)


def escape(points: np.ndarray, mask: np.ndarray, required: np.ndarray,
           settings: FollowerSettings) -> tuple[np.ndarray, np.ndarray]:
    """Return the way-out command (B, 2) and ``valid`` (B,) (core.follower's twin)."""
    zero = np.zeros((len(points), 2), dtype=points.dtype)
    if points.shape[1] == 0:
        return zero, np.zeros(len(points), dtype=bool)
    dist = np.sqrt(np.square(points).sum(-1))  # (B, M)
    slack = np.where(mask, dist - required, np.inf)
    now = slack.min(-1)
    with np.errstate(invalid='ignore'):  # inf - inf of a row without points
        weight = np.clip(1.0 - (slack - now[:, None]) / ESCAPE_BAND, 0.0, 1.0)
    weight = np.where(mask & np.isfinite(slack), weight, 0.0).astype(points.dtype)
    away = -(weight[..., None] * points / np.maximum(dist, 1e-9)[..., None]).sum(1)  # (B, 2)
    valid = (now < 0.0) & (np.sqrt(np.square(away).sum(-1)) >= 0.5 * weight.sum(-1))
    alpha = np.arctan2(away[:, 1], away[:, 0])
    w = np.clip(settings.k_heading * alpha, -settings.max_ang_vel, settings.max_ang_vel)
    v = settings.max_lin_vel * np.square(np.maximum(np.cos(alpha), 0.0))
    cmd, _ = creep_guard(np.stack((v, w), axis=-1).astype(points.dtype), points, mask,
                         required, settings.guard_horizon)
    return np.where(valid[:, None], cmd, zero), valid


def follow(path: np.ndarray, settings: FollowerSettings = FollowerSettings(),
           obstacles: tuple | None = None, stopped: np.ndarray | None = None) -> np.ndarray:
    """(B, n, 2) robot-frame path -> (B, 2) command (v [m/s], w [rad/s]) (core.follower's twin)."""
    target, total = pursued_point(path, settings, obstacles)
    alpha = np.arctan2(target[:, 1], target[:, 0])
    alpha = np.where(total > 1e-6, alpha, 0.0).astype(path.dtype)
    w = np.clip(settings.k_heading * alpha, -settings.max_ang_vel, settings.max_ang_vel)
    speed = np.clip(total / settings.lookahead, 0.0, 1.0)
    v = settings.max_lin_vel * np.square(np.maximum(np.cos(alpha), 0.0)) * speed
    cmd = np.stack((v, w), axis=-1)
    if stopped is not None:
        cmd[stopped, 0] = 0.0  # turn in place only
    if obstacles is None:
        return cmd
    cmd, blocked = creep_guard(cmd, *obstacles, settings.guard_horizon)
    if blocked.any():  # inside its clearance, not driving: it leaves, else turns to the path
        out, valid = escape(*obstacles, settings)
        turn = np.clip(settings.k_heading * np.arctan2(path[:, 0, 1], path[:, 0, 0]),
                       -settings.max_ang_vel, settings.max_ang_vel).astype(cmd.dtype)
        cmd[:, 1] = np.where(blocked, turn, cmd[:, 1])
        cmd = np.where((blocked & valid)[:, None], out, cmd)
    return cmd


def k_rep_used(settings: NavigatorSettings, k_policy: np.ndarray) -> np.ndarray:
    """Return the APF coefficient per ``k_rep_mode`` (policy / scale / fixed) [m^3]."""
    if settings.k_rep_mode == 'fixed':
        return np.full_like(k_policy, settings.k_rep)
    if settings.k_rep_mode == 'scale':
        return k_policy * settings.k_rep
    return k_policy


# -- the pipeline ------------------------------------------------------------------------------
@dataclass
class ArrayDecision:
    """What :meth:`Navigator.act <gnn_rl_nav.core.navigator.Navigator.act>` decides, as numpy."""

    cmd: np.ndarray  # (B, 2) (v [m/s], w [rad/s])
    path: np.ndarray  # (B, n, 2) the path followed, robot frame [m]
    path_rl: np.ndarray  # (B, n, 2) the policy's path [m]
    k_rep: np.ndarray  # (B,) coefficient used [m^3]
    status: np.ndarray  # (B,) status codes (core.settings)
    raw_action: np.ndarray  # (B, 2n+1)
    goal_distance: np.ndarray  # (B,) [m]
    neighbours_used: np.ndarray  # (B,) neighbours the policy saw
    compute_ms: float  # wall-clock time of the batch [ms]


class OnnxNavigator:
    """The pipeline of :class:`~gnn_rl_nav.core.navigator.Navigator` on onnxruntime + numpy."""

    backend = 'onnx'

    def __init__(self, policy: OnnxPolicy, settings: NavigatorSettings = NavigatorSettings()):
        self.policy = policy
        self.settings = settings
        self._refiner = None  # built on first use, again only when the solver changes

    def with_settings(self, settings: NavigatorSettings) -> 'OnnxNavigator':
        """Return a copy with other settings (same network; same refiner if the solver stays)."""
        other = OnnxNavigator(self.policy, settings)
        if self._refiner is not None and self._refiner.name == settings.refine_solver:
            other._refiner = self._refiner
        return other

    def refiner(self):
        """Return the refinement backend of ``settings.refine_solver`` (``sqp``: numpy + DAQP)."""
        if self._refiner is None or self._refiner.name != self.settings.refine_solver:
            from gnn_rl_nav.core.refine import make_refiner  # torch only for 'dual'

            self._refiner = make_refiner(self.settings.refine_solver)
        return self._refiner

    def refine(self, path: np.ndarray, points: np.ndarray, mask: np.ndarray,
               margin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Refine each row (Eq. 11-15): the refined paths (B, n, 2) [m] and feasible (B,).

        Row by row through the backend's numpy ``refine``, as the batched torch entry
        (``core.refine.batch.refine_rows``) does it, feasibility judged on the float32
        clearance like there.
        """
        refiner = self.refiner()
        paths, clearance = [], []
        for i in range(len(path)):
            real = mask[i]
            res = refiner.refine(path[i].astype(np.float64), points[i][real].astype(np.float64),
                                 margin[i][real].astype(np.float64), self.settings.d_safe)
            paths.append(res.path)
            clearance.append(res.clearance)
        refined = np.stack(paths).astype(path.dtype) if len(path) else path.copy()
        clear = np.asarray(clearance, dtype=path.dtype).reshape(len(path))
        return refined, clear >= -refiner.problem.feas_tol

    def apf(self, path_rl: np.ndarray, k_rep: np.ndarray, obs: Observation, points: np.ndarray,
            mask: np.ndarray, margin: np.ndarray) -> np.ndarray:
        """Move the policy's path by the APF (``Navigator.apf``'s rules)."""
        s = self.settings
        velocities = None  # no neighbour: nothing moves (the same path, less work)
        if s.apf_predict_s and obs.nbr_mask.any():
            velocities = obstacle_velocities(points, mask, obs.nbr, obs.nbr_mask, s.robot_radius)
        return apply_apf(path_rl, points, mask, k_rep, s.r_safe, margin, s.apf_max_shift,
                         s.apf_tangential, obs.goal, s.apf_goal_radius, velocities,
                         s.follower.max_lin_vel, s.apf_predict_s)

    def act(self, obs: Observation, network: tuple | None = None) -> ArrayDecision:
        """
        Decide the command of every robot of the batch (``Navigator.act``'s rules).

        :param network: optional ``(raw action, path_rl, k_rep of the policy)`` to use instead
            of running the policy (a parity test feeds the torch network's output, so that the
            rest of the pipeline is compared on identical inputs).
        """
        t0 = time.perf_counter()
        s = self.settings
        b = len(obs.scan)
        status = np.full(b, _OK, dtype=np.int64)
        finite = obs.finite_rows()
        if not finite.all():
            obs = obs.zero_rows(~finite)
            status[~finite] = _INVALID_INPUT
        raw, path_rl, k_policy = network if network is not None else self.policy.act(
            obs.scan, obs.goal, obs.vel, obs.nbr, obs.nbr_mask)
        k_rep = k_rep_used(s, k_policy)
        path = path_rl
        if s.method != 'gnn-rl':
            points, mask, margin = obstacles(obs, self.policy.config.obs, s.robot_radius)
            path = self.apf(path_rl, k_rep, obs, points, mask, margin)
            if s.method == 'gnn-rl-apf-lagrangian':
                path, feasible = self.refine(path, points, mask, margin)
                status[~feasible & (status == _OK)] = _REFINE_FAILED_STOP
        chords = None
        if s.follower_obstacles:  # its longer lookahead and creep guard keep d_safe too
            chords = (points.astype(path.dtype), mask, (margin + s.d_safe).astype(path.dtype))
        # a failed refinement: turn in place only, or leave d_safe by the follower's escape
        cmd = follow(path, s.follower, chords, stopped=status == _REFINE_FAILED_STOP)
        goal_distance = np.sqrt(np.square(obs.goal).sum(-1))
        status[(goal_distance < s.goal_tolerance) & (status == _OK)] = _AT_GOAL
        cmd[(status == _AT_GOAL) | (status == _INVALID_INPUT)] = 0.0
        return ArrayDecision(cmd=cmd, path=path, path_rl=path_rl, k_rep=k_rep, status=status,
                             raw_action=raw, goal_distance=goal_distance,
                             neighbours_used=obs.nbr_mask.sum(1),
                             compute_ms=(time.perf_counter() - t0) * 1e3)

    def decide(self, obs: Observation) -> ArrayDecision:
        """:meth:`act` (the name both backends answer to)."""
        return self.act(obs)


class TorchNavigator:
    """:class:`~gnn_rl_nav.core.navigator.Navigator` behind the numpy interface of the node."""

    backend = 'torch'

    def __init__(self, navigator):
        self.navigator = navigator
        self.policy = navigator.policy
        self.settings = navigator.settings

    def with_settings(self, settings: NavigatorSettings) -> 'TorchNavigator':
        from gnn_rl_nav.core.navigator import Navigator

        return TorchNavigator(Navigator(self.policy, settings))

    def decide(self, obs: Observation) -> ArrayDecision:
        import torch

        from gnn_rl_nav.core.observation import ObservationBatch

        batch = ObservationBatch(*(torch.from_numpy(np.ascontiguousarray(x)) for x in (
            obs.scan, obs.goal, obs.vel, obs.nbr, obs.nbr_mask)))
        d = self.navigator.act(batch)
        return ArrayDecision(
            cmd=d.cmd.numpy(), path=d.path.numpy(), path_rl=d.path_rl.numpy(),
            k_rep=d.k_rep.numpy(), status=d.status.numpy(), raw_action=d.raw_action.numpy(),
            goal_distance=np.sqrt(np.square(obs.goal).sum(-1)),
            neighbours_used=obs.nbr_mask.sum(1), compute_ms=d.compute_ms)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_navigator(policy_file: str | Path, settings: NavigatorSettings = NavigatorSettings(),
                   inference: str = 'auto') -> tuple[OnnxNavigator | TorchNavigator, Path]:
    """
    Load a policy for the node with the chosen backend.

    :param policy_file: a ``.pt`` (its exported ``.onnx`` is looked up beside it) or a ``.onnx``.
    :param inference: ``onnx``: the ``.onnx`` (refused when missing or exported from another
        ``.pt`` than the one beside it); ``torch``: the ``.pt`` with torch; ``auto``: ONNX when
        the ``.onnx`` exists, else torch.
    :return: the navigator and the file it runs.
    :raises PolicyFileError: naming the file and what is wrong.
    :raises ValueError: an unknown ``inference``.
    """
    if inference not in INFERENCE:
        raise ValueError(f'inference must be one of {INFERENCE}, got {inference!r}')
    path = Path(policy_file)
    onnx_file = path if path.suffix == '.onnx' else onnx_beside(path)
    pt_file = path.with_suffix('.pt')
    if inference == 'torch' or (inference == 'auto' and not onnx_file.is_file()):
        if path.suffix == '.onnx':
            raise PolicyFileError(f'inference torch needs a .pt policy file, got {path}')
        try:
            from gnn_rl_nav.core.navigator import Navigator
            from gnn_rl_nav.core.policy import GnnPolicy
        except ImportError as exc:
            raise PolicyFileError(
                f'no exported policy {onnx_file} and torch is not installed ({exc}): run '
                f'gnn-rl-nav export --policy {path} where torch is') from exc
        return TorchNavigator(Navigator(GnnPolicy.load(path), settings)), path
    if not onnx_file.is_file():
        raise PolicyFileError(f'exported policy {onnx_file} does not exist (write it with '
                              f'gnn-rl-nav export --policy {path})')
    policy = OnnxPolicy.load(onnx_file, single_row=True)  # the node decides one row a tick
    if pt_file.is_file() and policy.source_sha256 not in (None, _sha256(pt_file)):
        raise PolicyFileError(f'exported policy {onnx_file} was not exported from {pt_file} '
                              f'(stale: run gnn-rl-nav export --policy {pt_file})')
    return OnnxNavigator(policy, settings), onnx_file


def warm_up(navigator: OnnxNavigator | TorchNavigator, spec: ObservationSpec) -> ArrayDecision:
    """
    Decide once on a synthetic observation (a wall ahead, so the refinement solves).

    Loads the kernels and builds the solver now rather than in the first real tick; the
    settings get exercised before they are accepted.
    """
    scan = np.full((1, spec.frames, spec.beams), spec.range_max, dtype=F32)
    scan[..., np.arange(-3, 4) % spec.beams] = 0.35
    none = np.zeros((1, 0, 2), dtype=F32)
    obs = build_observation(scan, np.zeros((1, 3)), np.zeros((1, 2)), np.array([[2.0, 0.0]]),
                            none, none, np.zeros((1, 0), dtype=bool), spec)
    return navigator.decide(obs)
