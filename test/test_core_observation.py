"""Scan adapter, frame stack and observation assembly."""

import math

import numpy as np
import pytest
import torch

from gnn_rl_nav.core.observation import (
    _from_mount,
    _policy_bins,
    adapt_scan,
    build_observation,
    check_mount,
    ObservationSpec,
    scan_points,
    ScanStack,
    select_neighbours,
)

SPEC = ObservationSpec()


def _world_ranges(angles: np.ndarray) -> np.ndarray:
    """Make up a world seen from the robot: the range as a smooth function of the angle."""
    return 1.0 + 0.5 * np.cos(np.mod(angles, 2 * math.pi)) + 0.2 * np.sin(3 * angles)


def _expected() -> np.ndarray:
    return _world_ranges(SPEC.beam_angles())


def test_adapt_scan__lds01_360_beams_with_zero_for_no_return():
    angles = np.arange(360) * (2 * math.pi / 360)
    ranges = _world_ranges(angles)
    ranges[90:100] = 0.0  # LDS-01: 0.0 where nothing returns
    out = adapt_scan(ranges, 0.0, 2 * math.pi / 360, 0.12, 3.5, SPEC)
    assert out.shape == (180,)
    expected = _expected()
    no_return = np.arange(45, 50)
    keep = np.setdiff1d(np.arange(180), no_return)
    # each bin holds the min of the 2 raw beams around it
    assert np.allclose(out[keep], expected[keep], atol=0.03)
    assert np.all(out[no_return] == pytest.approx(3.5))
    assert out[0] == pytest.approx(ranges[0], abs=0.03)  # index 0 = straight ahead


def test_adapt_scan__lds02_varying_beam_count_and_nan_bins():
    for count in (226, 229, 231):
        inc = 2 * math.pi / count
        angles = np.arange(count) * inc
        ranges = _world_ranges(angles)
        ranges[::17] = np.nan
        out = adapt_scan(ranges, 0.0, inc, 0.12, 8.0, SPEC)
        good = np.isfinite(out) & (out < 3.5)
        assert good.mean() > 0.85
        assert np.allclose(out[good], _expected()[good], atol=0.05)


def test_adapt_scan__rplidar_reversed_angles_with_inf():
    count = 720
    inc = -2 * math.pi / count  # reversed: angles decrease
    angle_min = math.pi
    angles = angle_min + inc * np.arange(count)
    ranges = _world_ranges(angles)
    ranges[:5] = np.inf
    ranges[-5:] = np.inf
    out = adapt_scan(ranges, angle_min, inc, 0.15, 12.0, SPEC,
                     angle_max=angle_min + inc * (count - 1))
    # heading bin 0 comes from the middle of the array (angle 0 = pi + inc * 360)
    assert out[0] == pytest.approx(_world_ranges(np.array([0.0]))[0], abs=0.03)
    assert out[90] == pytest.approx(3.5)  # angle pi: the inf readings
    good = out < 3.5
    assert np.allclose(out[good], _expected()[good], atol=0.03)


def test_adapt_scan__gazebo_inf_and_far_readings_clipped_to_range_max():
    angles = np.arange(360) * (2 * math.pi / 360)
    ranges = np.full(360, np.inf)
    ranges[10] = 5.0  # beyond the policy's range_max
    ranges[20] = 0.05  # below range_min: no return
    out = adapt_scan(ranges, 0.0, 2 * math.pi / 360, 0.12, 10.0, SPEC)
    assert np.all(out == pytest.approx(3.5))
    assert angles.shape == (360,)


def test_adapt_scan__coarse_sensor_leaves_no_free_gaps():
    count = 60
    inc = 2 * math.pi / count
    ranges = np.full(count, 0.5)
    out = adapt_scan(ranges, 0.0, inc, 0.12, 3.5, SPEC)
    assert np.all(out == pytest.approx(0.5))


@pytest.mark.parametrize(
    'ranges, kwargs, message',
    [
        ([], {}, 'empty'),
        ([1.0, -0.5, 1.0], {}, 'negative'),
        ([1.0] * 10, {'angle_increment': 0.0}, 'angles'),
        ([1.0] * 10, {'angle_increment': float('nan')}, 'angles'),
        ([1.0] * 10, {'range_max': float('inf')}, 'limits'),
        ([1.0] * 100, {'angle_max': 2 * math.pi}, 'does not match'),
    ],
)
def test_adapt_scan__bad_scans_raise_a_clear_value_error(ranges, kwargs, message):
    args = {'angle_min': 0.0, 'angle_increment': 2 * math.pi / 360, 'range_min': 0.12,
            'range_max': 3.5}
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        adapt_scan(ranges, spec=SPEC, **args)


ROOM = (-1.0, 1.3, -0.8, 1.1)  # [m] xmin, xmax, ymin, ymax of a room around the base (no symmetry)


def _room_ranges(x: float, y: float, ang: np.ndarray) -> np.ndarray:
    """Ranges [m] from (x, y) to the inside of :data:`ROOM` along the angles [rad]."""
    xmin, xmax, ymin, ymax = ROOM
    c, s = np.cos(ang), np.sin(ang)
    with np.errstate(divide='ignore', invalid='ignore'):
        tx = np.where(c > 0, (xmax - x) / c, np.where(c < 0, (xmin - x) / c, np.inf))
        ty = np.where(s > 0, (ymax - y) / s, np.where(s < 0, (ymin - y) / s, np.inf))
    return np.minimum(tx, ty)


@pytest.mark.parametrize('mount', [(-0.032, 0.0, 0.0), (-0.064, 0.0, 0.0),
                                   (0.05, -0.03, math.pi), (0.0, 0.0, 0.5 * math.pi)])
def test_adapt_scan__a_mounted_lidar_is_read_from_the_base_centre(mount):
    # A Turtlebot3 burger's LiDAR sits 3.2 cm behind the base's centre (waffle 6.4 cm), one can
    # be turned: read as if at the centre, a wall ahead reads that much farther.
    ranges = _room_ranges(mount[0], mount[1], mount[2] + np.arange(360) * (2 * math.pi / 360))
    args = (0.0, 2 * math.pi / 360, 0.12, 3.5, SPEC)
    beams = adapt_scan(ranges, *args, mount=mount)
    ang = SPEC.beam_angles()
    # straight ahead, left, behind and right: the walls' distances (the nearest beam)
    for k, d in zip((0, 45, 90, 135), (ROOM[1], ROOM[3], -ROOM[0], -ROOM[2]), strict=True):
        assert beams[k] == pytest.approx(d, abs=1e-4), (k, beams[k])

    # each bin reads a range the centre sees within its 2 degrees (and the beam's one)
    width = 2 * math.pi / SPEC.beams
    near = _room_ranges(0.0, 0.0, ang[:, None] + np.linspace(-width, width, 41)[None])
    lo, hi = near.min(1) - 1e-3, near.max(1) + 1e-3

    def within_bins(b):
        return np.all((b >= lo) & (b <= hi))

    assert within_bins(beams)
    assert not within_bins(adapt_scan(ranges, *args)), 'read as if at the centre it fits too'


def test_adapt_scan__the_mount_branch_at_zero_is_the_centre_branch():
    # (a zero mount takes the centre branch; the mount branch must agree with it there)
    rng = np.random.default_rng(5)
    for size, incr in ((360, 2 * math.pi / 360), (228, -2 * math.pi / 228)):
        r = rng.uniform(0.05, 4.0, size)
        r[rng.random(size) < 0.2] = 0.0
        valid = (r >= 0.12) & (r <= 3.5)
        reading, idx = _from_mount(r, valid, 0.3, incr, (0.0, 0.0, 0.0), SPEC)
        np.testing.assert_array_equal(idx, _policy_bins(size, 0.3, incr, SPEC.beams))
        np.testing.assert_allclose(
            reading, np.where(valid, np.minimum(r, SPEC.range_max), SPEC.range_max),
            rtol=0.0, atol=1e-12)


def test_adapt_scan__a_mounted_lidar_keeps_no_returns_as_no_returns():
    ranges = np.zeros(360)
    ranges[:10] = 1.0  # ten returns ahead of the LiDAR, nothing elsewhere
    beams = adapt_scan(ranges, 0.0, 2 * math.pi / 360, 0.12, 3.5, SPEC,
                       mount=(-0.032, 0.0, math.pi))  # turned: its beam 0 looks behind
    assert np.all(beams[[90, 91, 92, 93]] < 1.1) and beams[0] == SPEC.range_max
    assert int(np.sum(beams < SPEC.range_max)) == 5


@pytest.mark.parametrize('mount, limit, message', [
    ([0.0, 0.0], 0.5, 'x, y, yaw'), ([0.0, math.nan, 0.0], 0.5, 'finite'),
    ('abc', 0.5, 'x, y, yaw'), ([0.4, 0.4, 0.0], 0.5, 'more than 0.5 m'),
    ([-0.32, 0.0, 0.0], 0.105, 'more than 0.105 m'),  # a typo for a burger's -0.032
    ([0.0, 0.0, 180.0], 0.105, 'radians, not degrees')])
def test_check_mount__refuses_what_is_not_a_lidar_on_the_robot(mount, limit, message):
    with pytest.raises(ValueError, match=message):
        check_mount(mount, limit)


def test_scan_stack__fills_with_the_first_scan_and_keeps_the_newest_last():
    stack = ScanStack(SPEC)
    assert not stack.ready
    stack.push(np.full(180, 1.0))
    assert stack.array.shape == (3, 180) and np.all(stack.array == 1.0)
    stack.push(np.full(180, 2.0))
    stack.push(np.full(180, 3.0))
    stack.push(np.full(180, 4.0))
    assert stack.array[:, 0].tolist() == [2.0, 3.0, 4.0]
    with pytest.raises(ValueError, match='shape'):
        stack.push(np.ones(90))


def test_neighbours__k_nearest_within_radius_in_robot_frame():
    spec = ObservationSpec(max_neighbours=2, comm_radius=3.0)
    pose = torch.tensor([[1.0, 1.0, math.pi / 2]])  # facing +y
    others = torch.tensor([[[1.0, 2.0], [0.0, 1.0], [1.0, 5.0], [3.0, 1.0]]])
    vel = torch.tensor([[[0.0, 0.2], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]])
    mask = torch.tensor([[True, True, True, False]])
    nbr, nbr_mask = select_neighbours(pose, others, vel, mask, spec)
    assert nbr_mask.tolist() == [[True, True]]
    # (1, 2) is 1 m ahead; (0, 1) is 1 m to the robot's right... both at 1 m: order by topk
    pts = {tuple(round(v, 5) for v in row[:2].tolist()) for row in nbr[0]}
    assert pts == {(1.0, 0.0), (0.0, 1.0)}
    ahead = [row for row in nbr[0] if abs(row[0] - 1.0) < 1e-5][0]
    assert ahead[2].item() == pytest.approx(0.2, abs=1e-6)  # moving forward in its frame


def test_neighbours__zero_and_hundreds_of_candidates():
    spec = ObservationSpec()
    pose = torch.zeros(1, 3)
    nbr, mask = select_neighbours(pose, torch.zeros(1, 0, 2), torch.zeros(1, 0, 2),
                                  torch.zeros(1, 0, dtype=torch.bool), spec)
    assert nbr.shape == (1, 6, 4) and not mask.any()
    g = torch.Generator().manual_seed(0)
    many = torch.rand(1, 300, 2, generator=g) * 4 - 2
    nbr, mask = select_neighbours(pose, many, torch.zeros(1, 300, 2),
                                  torch.ones(1, 300, dtype=torch.bool), spec)
    d = torch.linalg.vector_norm(many[0], dim=-1)
    assert mask.all()
    assert torch.allclose(torch.linalg.vector_norm(nbr[0, :, :2], dim=-1),
                          torch.sort(d).values[:6], atol=1e-5)


def test_build_observation__goal_in_robot_frame_and_shapes():
    pose = torch.tensor([[2.0, 0.0, math.pi]])
    obs = build_observation(torch.ones(1, 3, 180), pose, torch.zeros(1, 2),
                            torch.tensor([[0.0, 0.0]]), torch.zeros(1, 0, 2),
                            torch.zeros(1, 0, 2), torch.zeros(1, 0, dtype=torch.bool))
    assert torch.allclose(obs.goal, torch.tensor([[2.0, 0.0]]), atol=1e-5)
    with pytest.raises(ValueError, match='scan'):
        build_observation(torch.ones(1, 3, 90), pose, torch.zeros(1, 2), torch.zeros(1, 2),
                          torch.zeros(1, 0, 2), torch.zeros(1, 0, 2),
                          torch.zeros(1, 0, dtype=torch.bool))


def test_scan_points__returns_only_real_returns():
    scan = torch.full((1, 180), 3.5)
    scan[0, 0] = 1.0
    scan[0, 45] = 2.0
    pts, mask = scan_points(scan, SPEC)
    assert mask.sum().item() == 2
    assert torch.allclose(pts[0, 0], torch.tensor([1.0, 0.0]))
    assert torch.allclose(pts[0, 45], torch.tensor([0.0, 2.0]), atol=1e-5)
