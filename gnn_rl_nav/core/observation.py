"""
The policy's observation: scan adapter, frame stack, goal and neighbour features (Section 4.1).

The policy sees, for each robot (Section 4.1 (1)):

* ``scan`` (B, F, beams): the last F = 3 LiDAR frames, ``beams`` = 180 ranges over 360 deg with
  beam k at angle ``2*pi*k/beams`` counter-clockwise from the heading, [m], "no return" encoded
  as ``range_max``; newest frame last;
* ``goal`` (B, 2): the goal in the robot frame [m];
* ``vel`` (B, 2): the robot's own (v [m/s], w [rad/s]);
* ``nbr`` (B, K, 4) and ``nbr_mask`` (B, K): the K nearest neighbours within the communication
  radius, robot-frame position (x, y) [m] and velocity (vx, vy) [m/s].

:func:`adapt_scan` turns any LaserScan-like input into the policy's beams, for the sensors a
Turtlebot3 fleet meets: LDS-01 (360 beams over [0, 2*pi), 0.0 where nothing returns), LDS-02
(varying beam count, NaN for empty bins), Gazebo and RPLIDAR (inf for no return; RPLIDAR drivers
may publish a negative ``angle_increment``, i.e. angles reversed).

:class:`ObservationSpec`, :func:`adapt_scan` and :class:`ScanStack` are numpy only: importing
this module does not import torch (the robot's torch-free node, :mod:`gnn_rl_nav.core.runtime`,
uses them); the batched tensor builders below them import torch when called.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import math
from typing import TYPE_CHECKING

import numpy as np

from gnn_rl_nav.core.refine.kernels import _ckernels  # None where the extension was not built

if TYPE_CHECKING:  # the tensor builders import torch when called (see the module docstring)
    import torch


@dataclass(frozen=True)
class ObservationSpec:
    """What the policy expects; saved with every policy file and checked on load."""

    beams: int = 180  # LiDAR beams over 360 deg
    frames: int = 3  # stacked scans
    range_min: float = 0.12  # [m] shorter readings are "no return"
    range_max: float = 3.5  # [m] no return is encoded as this value
    max_neighbours: int = 6  # K
    comm_radius: float = 3.5  # [m] neighbours farther away are left out

    def __post_init__(self) -> None:
        if self.beams < 8:
            raise ValueError(f'beams must be >= 8, got {self.beams}')
        if self.frames < 1:
            raise ValueError(f'frames must be >= 1, got {self.frames}')
        if not 0.0 <= self.range_min < self.range_max:
            raise ValueError(
                f'need 0 <= range_min < range_max, got {self.range_min}, {self.range_max}'
            )
        if self.max_neighbours < 0:
            raise ValueError(f'max_neighbours must be >= 0, got {self.max_neighbours}')
        if not self.comm_radius > 0.0:
            raise ValueError(f'comm_radius must be > 0 [m], got {self.comm_radius}')

    def beam_angles(self) -> np.ndarray:
        """(beams,) beam angles [rad], beam 0 straight ahead, counter-clockwise."""
        return np.arange(self.beams) * (2.0 * math.pi / self.beams)


NO_MOUNT = (0.0, 0.0, 0.0)  # a LiDAR at the base's centre, facing ahead
MAX_MOUNT_OFFSET = 0.5  # [m] farthest a LiDAR may sit from the robot's centre (scan_mount)


def adapt_scan(
    ranges,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    spec: ObservationSpec = ObservationSpec(),
    angle_max: float | None = None,
    mount: tuple[float, float, float] = NO_MOUNT,
    kernel: str = 'auto',
) -> np.ndarray:
    """
    Resample a LaserScan-like reading into the policy's beams.

    Each raw beam is put in the policy bin nearest to its angle; a bin keeps the shortest valid
    reading. A reading is valid when finite, > 0, within the sensor's ``[range_min, range_max]``
    and at least ``spec.range_min``; everything else (0.0 of LDS-01, NaN of LDS-02, inf of Gazebo
    and RPLIDAR) is "no return" and becomes ``spec.range_max``. Readings beyond
    ``spec.range_max`` are clipped to it. Bins that no raw beam falls in (a sensor coarser than
    the policy) copy the nearest bin that has one, so a gap never reads as free space.

    :param ranges: raw ranges [m], any length >= 1.
    :param angle_min: angle of the first reading [rad] (counter-clockwise from the heading).
    :param angle_increment: angle between readings [rad]; negative for reversed scans.
    :param range_min: the sensor's minimum range [m].
    :param range_max: the sensor's maximum range [m].
    :param spec: the policy's observation spec.
    :param angle_max: if given, the scan's length is checked against
        ``(angle_max - angle_min) / angle_increment + 1`` (within 2 readings).
    :param mount: the LiDAR's pose in the robot's base frame ``(x [m], y [m], yaw [rad])``
        (:func:`check_mount`). The policy's beams are seen from the base's centre, so each
        return is moved there first (its point in the base frame, then its range and angle from
        the centre, Turtlebot3 burger ``(-0.032, 0, 0)``); a no-return keeps its beam's
        direction. ``(0, 0, 0)``: the scan is taken at the centre (the simulator's).
    :param kernel: ``auto``: the binning (and, without a mount, the judging of the readings) in
        one call of the C kernels where they are built (``bin_scan`` in
        ``core/refine/_ckernels.c``, the same values bit for bit; issue 14: numpy's ~15 calls
        cost ~0.3 ms a scan on a robot's cold caches), ``numpy`` always here.
    :return: (spec.beams,) float32 ranges [m].
    :raises ValueError: empty scan, non-finite or zero angle increment, bad sensor limits,
        negative readings, or a length that does not match the angles.
    """
    r = np.asarray(ranges, dtype=np.float64).reshape(-1)
    if r.size == 0:
        raise ValueError('empty scan: no ranges')
    if not (math.isfinite(angle_min) and math.isfinite(angle_increment)) or angle_increment == 0:
        raise ValueError(
            f'bad scan angles: angle_min={angle_min}, angle_increment={angle_increment}'
        )
    if not (math.isfinite(range_max) and range_max > 0 and 0 <= range_min < range_max):
        raise ValueError(f'bad scan limits: range_min={range_min}, range_max={range_max}')
    if angle_max is not None:
        expected = (angle_max - angle_min) / angle_increment + 1.0
        if not math.isfinite(expected) or abs(expected - r.size) > 2.0:
            raise ValueError(
                f'scan length {r.size} does not match its angles (expected about '
                f'{expected:.0f} readings from angle_min={angle_min:.4f}, '
                f'angle_max={angle_max:.4f}, angle_increment={angle_increment:.6f})'
            )
    if kernel not in ('auto', 'numpy'):
        raise ValueError(f"kernel must be 'auto' or 'numpy', got {kernel!r}")
    fast = _ckernels is not None and kernel == 'auto'
    plain = tuple(mount) == NO_MOUNT
    if fast and plain:  # the C kernels judge the raw readings too
        return _bin_c(r, _policy_bins(r.size, float(angle_min), float(angle_increment),
                                      spec.beams), spec, (range_min, range_max))
    with np.errstate(invalid='ignore'):
        if np.any(r < 0):
            raise ValueError(f'scan has {int(np.sum(r < 0))} negative ranges')
        valid = (
            np.isfinite(r)
            & (r > 0)
            & (r >= range_min)
            & (r <= range_max)
            & (r >= spec.range_min)
        )
    if plain:
        reading = np.where(valid, np.minimum(r, spec.range_max), spec.range_max)
        idx = _policy_bins(r.size, float(angle_min), float(angle_increment), spec.beams)
    else:
        reading, idx = _from_mount(r, valid, float(angle_min), float(angle_increment),
                                   check_mount(mount), spec)
    if fast:  # (the readings judged above: the C kernels bin them)
        return _bin_c(reading, idx, spec)
    out = np.full(spec.beams, np.inf)
    np.minimum.at(out, idx, reading)
    covered = np.isfinite(out)
    if not covered.all():
        # Nearest covered bin, circularly (a coarse sensor leaves gaps between its beams).
        have = np.flatnonzero(covered)
        k = np.arange(spec.beams)
        gap = np.abs(k[:, None] - have[None, :])
        gap = np.minimum(gap, spec.beams - gap)
        out = out[have[np.argmin(gap, axis=1)]]
    return out.astype(np.float32)


def _bin_c(values: np.ndarray, idx: np.ndarray, spec: ObservationSpec,
           limits: tuple[float, float] | None = None) -> np.ndarray:
    """
    :func:`adapt_scan`'s binning in one C call (``bin_scan``): (spec.beams,) float32 [m].

    ``values`` are the readings of the bins ``idx``; with the sensor's ``limits`` (range_min,
    range_max) [m] they are its raw ranges, judged as :func:`adapt_scan` judges them.

    :raises ValueError: negative raw ranges.
    """
    out = np.empty(spec.beams, dtype=np.float32)
    lo, hi = (0.0, 0.0) if limits is None else limits
    negatives = _ckernels.bin_scan(
        np.ascontiguousarray(values, dtype=np.float64), np.ascontiguousarray(idx, dtype=np.int64),
        out, float(lo), float(hi), float(spec.range_min), float(spec.range_max),
        limits is not None)
    if negatives:
        raise ValueError(f'scan has {negatives} negative ranges')
    return out


def check_mount(mount, max_offset: float = MAX_MOUNT_OFFSET) -> tuple[float, float, float]:
    """
    Check a LiDAR mount ``(x [m], y [m], yaw [rad])`` in the base frame; return it as floats.

    :param max_offset: farthest the LiDAR may sit from the centre [m] (the nodes pass the
        robot's radius: a LiDAR on the robot; a typo such as -0.32 for -0.032 is refused).
    :raises ValueError: not three finite numbers, a position more than ``max_offset`` from the
        centre, or a yaw of more than a turn (degrees given for radians).
    """
    try:
        x, y, yaw = (float(v) for v in mount)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'scan_mount must be [x, y, yaw], got {mount!r}') from exc
    if not all(math.isfinite(v) for v in (x, y, yaw)):
        raise ValueError(f'scan_mount must be 3 finite numbers [x, y, yaw], got {[x, y, yaw]}')
    if math.hypot(x, y) > max_offset:
        raise ValueError(f'scan_mount ({x:g}, {y:g}) m is more than {max_offset:g} m from the '
                         "robot's centre: the LiDAR must sit on the robot")
    if abs(yaw) > 2.0 * math.pi:
        raise ValueError(f'scan_mount yaw {yaw:g} is more than a turn: radians, not degrees')
    return x, y, yaw


def _from_mount(r: np.ndarray, valid: np.ndarray, angle_min: float, angle_increment: float,
                mount: tuple[float, float, float], spec: ObservationSpec
                ) -> tuple[np.ndarray, np.ndarray]:
    """Return the readings (size,) [m] and policy bins (size,) of a scan taken at ``mount``."""
    mx, my, myaw = mount
    ang = angle_min + myaw + angle_increment * np.arange(r.size)  # [rad] in the base frame
    rv = np.where(valid, r, 0.0)
    px, py = mx + rv * np.cos(ang), my + rv * np.sin(ang)  # [m] the returns from the centre
    theta = np.where(valid, np.arctan2(py, px), ang)
    reading = np.where(valid, np.minimum(np.hypot(px, py), spec.range_max), spec.range_max)
    idx = np.rint(np.mod(theta, 2.0 * math.pi) / (2.0 * math.pi / spec.beams)).astype(np.int64)
    return reading, idx % spec.beams


@functools.lru_cache(maxsize=16)
def _policy_bins(size: int, angle_min: float, angle_increment: float, beams: int) -> np.ndarray:
    """Return the policy bin (size,) of each raw beam (:func:`adapt_scan`), cached per sensor."""
    bin_width = 2.0 * math.pi / beams
    angles = angle_min + angle_increment * np.arange(size)
    idx = np.rint(np.mod(angles, 2.0 * math.pi) / bin_width).astype(np.int64) % beams
    idx.flags.writeable = False
    return idx


class ScanStack:
    """The last ``frames`` scans of one robot, newest last; the first scan fills every slot."""

    def __init__(self, spec: ObservationSpec = ObservationSpec()) -> None:
        self.spec = spec
        self._frames: np.ndarray | None = None

    def push(self, scan: np.ndarray) -> None:
        """Add a (beams,) scan [m] in the policy convention (see :func:`adapt_scan`)."""
        scan = np.asarray(scan, dtype=np.float32)
        if scan.shape != (self.spec.beams,):
            raise ValueError(f'scan must have shape ({self.spec.beams},), got {scan.shape}')
        if self._frames is None:
            self._frames = np.repeat(scan[None], self.spec.frames, axis=0)
        else:
            self._frames = np.concatenate((self._frames[1:], scan[None]), axis=0)

    def clear(self) -> None:
        self._frames = None

    @property
    def ready(self) -> bool:
        return self._frames is not None

    @property
    def array(self) -> np.ndarray:
        """(frames, beams) float32 [m]."""
        if self._frames is None:
            raise ValueError('no scan received yet')
        return self._frames


@dataclass
class ObservationBatch:
    """Policy inputs for B robots (see the module docstring for units and frames)."""

    scan: torch.Tensor  # (B, F, beams) [m]
    goal: torch.Tensor  # (B, 2) robot frame [m]
    vel: torch.Tensor  # (B, 2) (v [m/s], w [rad/s])
    nbr: torch.Tensor  # (B, K, 4) robot frame (x, y [m], vx, vy [m/s])
    nbr_mask: torch.Tensor  # (B, K) bool

    @property
    def batch(self) -> int:
        return self.scan.shape[0]

    def index(self, idx) -> 'ObservationBatch':
        """Rows ``idx`` of every field."""
        return ObservationBatch(
            self.scan[idx], self.goal[idx], self.vel[idx], self.nbr[idx], self.nbr_mask[idx]
        )

    def finite_rows(self) -> torch.Tensor:
        """(B,) True where every input of the row is finite."""
        import torch

        return finite_rows(self, torch.isfinite)


def finite_rows(obs, isfinite):
    """
    (B,) True where every input of the row is finite (a masked-out neighbour does not count).

    :param obs: the policy inputs of B robots: :class:`ObservationBatch` (torch) or
        :class:`gnn_rl_nav.core.runtime.Observation` (numpy), the same fields.
    :param isfinite: ``torch.isfinite`` or ``np.isfinite``, as the fields are.
    """
    b, frames, beams = obs.scan.shape
    ok = isfinite(obs.scan).reshape(b, frames * beams).all(1)  # explicit: B may be 0
    ok &= isfinite(obs.goal).all(1) & isfinite(obs.vel).all(1)
    nbr_ok = isfinite(obs.nbr).all(-1) | ~obs.nbr_mask
    return ok & nbr_ok.all(1)


def select_neighbours(
    pose: torch.Tensor,
    other_pos: torch.Tensor,
    other_vel: torch.Tensor,
    other_mask: torch.Tensor,
    spec: ObservationSpec,
) -> tuple[torch.Tensor, torch.Tensor]:
    """
    Select the K nearest other robots within the communication radius, robot frame.

    :param pose: (B, 3) own pose in the shared world frame (x, y [m], yaw [rad]).
    :param other_pos: (B, M, 2) world positions of candidate neighbours [m].
    :param other_vel: (B, M, 2) their world-frame velocities (vx, vy) [m/s].
    :param other_mask: (B, M) bool, True where the candidate is real.
    :return: ``nbr`` (B, K, 4) robot-frame (x, y, vx, vy) and ``nbr_mask`` (B, K), nearest first.
    """
    import torch

    from gnn_rl_nav.core.geometry import rotate_vectors, world_to_robot

    k = spec.max_neighbours
    b, m = other_pos.shape[:2]
    rel = world_to_robot(other_pos, pose)
    vel = rotate_vectors(other_vel, -pose[:, 2])
    dist = torch.linalg.vector_norm(rel, dim=-1)
    usable = other_mask & (dist <= spec.comm_radius) & torch.isfinite(dist)
    dist = torch.where(usable, dist, torch.full_like(dist, float('inf')))
    nbr = torch.zeros(b, k, 4, dtype=pose.dtype, device=pose.device)
    mask = torch.zeros(b, k, dtype=torch.bool, device=pose.device)
    take = min(k, m)
    if take == 0:
        return nbr, mask
    order = torch.topk(dist, take, dim=1, largest=False).indices
    feats = torch.cat((rel, vel), dim=-1).gather(1, order[..., None].expand(-1, -1, 4))
    sel_mask = usable.gather(1, order)
    nbr[:, :take] = torch.where(sel_mask[..., None], feats, torch.zeros_like(feats))
    mask[:, :take] = sel_mask
    return nbr, mask


def build_observation(
    scan: torch.Tensor,
    pose: torch.Tensor,
    vel: torch.Tensor,
    goal_world: torch.Tensor,
    other_pos: torch.Tensor,
    other_vel: torch.Tensor,
    other_mask: torch.Tensor,
    spec: ObservationSpec = ObservationSpec(),
) -> ObservationBatch:
    """
    Assemble the policy inputs of B robots from world-frame quantities.

    :param scan: (B, F, beams) stacked scans in the policy convention [m].
    :param pose: (B, 3) (x, y [m], yaw [rad]) in the shared world frame.
    :param vel: (B, 2) own (v [m/s], w [rad/s]).
    :param goal_world: (B, 2) goal in the world frame [m].
    :param other_pos: (B, M, 2), ``other_vel`` (B, M, 2), ``other_mask`` (B, M): candidates.
    :raises ValueError: on wrong shapes.
    """
    b = scan.shape[0]
    if scan.shape[1:] != (spec.frames, spec.beams):
        raise ValueError(
            f'scan must be (B, {spec.frames}, {spec.beams}), got {tuple(scan.shape)}'
        )
    for name, t, shape in (('pose', pose, (b, 3)), ('vel', vel, (b, 2)),
                           ('goal_world', goal_world, (b, 2))):
        if tuple(t.shape) != shape:
            raise ValueError(f'{name} must be {shape}, got {tuple(t.shape)}')
    from gnn_rl_nav.core.geometry import world_to_robot

    goal = world_to_robot(goal_world[:, None, :], pose)[:, 0]
    nbr, nbr_mask = select_neighbours(pose, other_pos, other_vel, other_mask, spec)
    return ObservationBatch(scan=scan, goal=goal, vel=vel, nbr=nbr, nbr_mask=nbr_mask)


def scan_points(scan: torch.Tensor, spec: ObservationSpec) -> tuple[torch.Tensor, torch.Tensor]:
    """
    Robot-frame obstacle points of the newest frame.

    :param scan: (B, beams) or (B, F, beams) ranges [m]; the newest frame is used.
    :return: points (B, beams, 2) [m] and mask (B, beams), True for real returns.
    """
    import torch

    if scan.dim() == 3:
        scan = scan[:, -1]
    ang = torch.as_tensor(spec.beam_angles(), dtype=scan.dtype, device=scan.device)
    pts = torch.stack((scan * torch.cos(ang), scan * torch.sin(ang)), dim=-1)
    mask = torch.isfinite(scan) & (scan < spec.range_max - 1e-6)
    return pts, mask
