"""APF (Eq. 9-10) against hand values, and the follower's limits."""

import math

import pytest
import torch

from gnn_rl_nav.core.apf import apply_apf, arrival_times, obstacle_velocities, repulsion
from gnn_rl_nav.core.follower import (
    arc_positions,
    chord_clearance,
    creep_guard,
    escape,
    follow,
    FollowerSettings,
    lookahead_point,
    pursued_point,
)
from gnn_rl_nav.core.robot import BURGER


def test_apf__force_points_away_with_the_magnitude_of_eq_10():
    path = torch.tensor([[[1.0, 0.0]]])
    obstacle = torch.tensor([[[1.0, -0.3]]])  # 0.3 m to the right of the point
    k, r_safe, d = 0.002, 0.5, 0.3
    f = repulsion(path, obstacle, torch.tensor([[True]]), torch.tensor([k]), r_safe)
    expected = k * (1 / d - 1 / r_safe) / d**2  # Eq. 10
    assert f[0, 0, 0].item() == pytest.approx(0.0, abs=1e-9)
    assert f[0, 0, 1].item() == pytest.approx(expected, rel=1e-6)  # pushed to +y (away)


def test_apf__no_force_beyond_r_safe_or_from_masked_points():
    path = torch.tensor([[[1.0, 0.0]]])
    obstacles = torch.tensor([[[1.0, 0.6], [1.0, 0.1]]])
    f = repulsion(path, obstacles, torch.tensor([[True, False]]), torch.tensor([0.01]), 0.5)
    assert torch.all(f == 0)


def test_apf__disc_margin_measures_to_the_surface():
    path = torch.tensor([[[0.0, 0.0]]])
    nbr = torch.tensor([[[0.4, 0.0]]])
    k, r_safe = 0.001, 0.5
    f = repulsion(path, nbr, torch.tensor([[True]]), torch.tensor([k]), r_safe,
                  margin=torch.tensor([[BURGER.radius]]))
    d = 0.4 - BURGER.radius
    assert f[0, 0, 0].item() == pytest.approx(-k * (1 / d - 1 / r_safe) / d**2, rel=1e-6)


def test_apf__forces_of_several_obstacles_add_and_the_shift_is_capped():
    path = torch.tensor([[[1.0, 0.0]]])
    obstacles = torch.tensor([[[1.0, -0.2], [1.0, 0.2]]])
    f = repulsion(path, obstacles, torch.ones(1, 2, dtype=torch.bool), torch.tensor([0.01]),
                  0.5)
    assert torch.allclose(f, torch.zeros_like(f), atol=1e-9)  # symmetric: they cancel
    moved = apply_apf(path, obstacles[:, :1], torch.ones(1, 1, dtype=torch.bool),
                      torch.tensor([10.0]), 0.5, max_shift=0.3)
    assert torch.linalg.vector_norm(moved - path).item() == pytest.approx(0.3, rel=1e-5)


def test_apf__tangential_term_turns_every_path_the_same_way_around_what_is_ahead():
    # Two robots head-on, 1 m apart, each seeing the other straight ahead in its own frame:
    # the path point 0.7 m ahead is pushed back and, with the clockwise term, to the left.
    path = torch.tensor([[[0.7, 0.0]]])
    nbr = torch.tensor([[[1.0, 0.0]]])
    mask, k = torch.tensor([[True]]), torch.tensor([0.002])
    plain = apply_apf(path, nbr, mask, k, 0.5, max_shift=1.0)
    turned = apply_apf(path, nbr, mask, k, 0.5, max_shift=1.0, tangential=0.5)
    back = plain[0, 0, 0].item() - 0.7
    assert back < 0 and plain[0, 0, 1].item() == pytest.approx(0.0, abs=1e-9)
    assert turned[0, 0, 0].item() == pytest.approx(plain[0, 0, 0].item())
    assert turned[0, 0, 1].item() == pytest.approx(-0.5 * back, rel=1e-5)  # left, half the push
    # The other robot, mirrored, turns to its own left too: they pass, neither waits.
    other = apply_apf(-path, -nbr, mask, k, 0.5, max_shift=1.0, tangential=0.5)
    assert other[0, 0, 1].item() == pytest.approx(-turned[0, 0, 1].item())
    capped = apply_apf(path, nbr, mask, k, 0.5, max_shift=0.01, tangential=0.5)
    assert torch.linalg.vector_norm(capped - path).item() == pytest.approx(0.01, rel=1e-5)


def test_follower__straight_path_full_speed_no_turn():
    path = torch.tensor([[[0.25 * i, 0.0] for i in range(1, 6)]])
    v, w = follow(path)[0].tolist()
    assert v == pytest.approx(BURGER.max_lin_vel) and w == pytest.approx(0.0, abs=1e-6)


def test_follower__target_behind_turns_in_place_within_limits():
    path = torch.tensor([[[-0.25 * i, 0.01] for i in range(1, 6)]])
    s = FollowerSettings()
    v, w = follow(path, s)[0].tolist()
    assert v == pytest.approx(0.0, abs=1e-6)
    assert w == pytest.approx(s.max_ang_vel)


def test_follower__short_path_slows_down_and_empty_path_stops():
    short = torch.tensor([[[0.03 * i, 0.0] for i in range(1, 6)]])
    v, _ = follow(short)[0].tolist()
    assert v == pytest.approx(BURGER.max_lin_vel * 0.15 / 0.3, rel=1e-5)
    assert follow(torch.zeros(1, 5, 2))[0].tolist() == [0.0, 0.0]


def test_follower__lookahead_point_interpolates_along_the_polyline():
    path = torch.tensor([[[0.2, 0.0], [0.2, 0.2], [0.2, 0.4]]])
    target, total = lookahead_point(path, 0.3)
    assert total.item() == pytest.approx(0.6)
    assert torch.allclose(target[0], torch.tensor([0.2, 0.1]), atol=1e-6)


def test_follower__waffle_limits_and_bad_settings():
    s = FollowerSettings.waffle()
    path = torch.tensor([[[0.0, 0.3]]])
    v, w = follow(path, s)[0].tolist()
    assert abs(w) <= 1.82 + 1e-6 and w == pytest.approx(math.copysign(1.82, w))
    with pytest.raises(ValueError, match='max_lin_vel'):
        FollowerSettings(max_lin_vel=-1.0)


def test_apf__goal_factor_fades_the_push_near_the_goal_only():
    # a neighbour parked 0.35 m beside the goal: without the factor it pushes the path's end off
    nbr = torch.tensor([[[1.0, 0.35]]])
    mask = torch.ones(1, 1, dtype=torch.bool)
    path = torch.tensor([[[0.2, 0.0], [0.4, 0.0], [0.6, 0.0], [0.8, 0.0], [1.0, 0.0]]])
    k = torch.tensor([0.01])
    goal = torch.tensor([[1.0, 0.0]])
    plain = apply_apf(path, nbr, mask, k, 0.5, max_shift=1.0)
    faded = apply_apf(path, nbr, mask, k, 0.5, max_shift=1.0, goal=goal, goal_radius=0.6)
    assert plain[0, -1, 1] < -0.01  # pushed off the goal
    assert torch.equal(faded[0, -1], path[0, -1])  # on the goal: no push
    # (rho / R)^2 in between, untouched beyond R
    rho = torch.linalg.vector_norm(path - goal[:, None], dim=-1)
    factor = (rho / 0.6).clamp(max=1.0).square()
    assert torch.allclose(faded - path, (plain - path) * factor[..., None], atol=1e-7)
    assert torch.equal(faded[0, :2], plain[0, :2])  # 0.6 m and more from the goal
    assert torch.equal(apply_apf(path, nbr, mask, k, 0.5, max_shift=1.0, goal=goal),
                       plain)  # goal_radius 0: the paper's APF


def test_follower__longer_lookahead_only_where_its_chord_keeps_the_clearance():
    # A path that bends left round a point: the 0.8 m chord cuts the bend.
    path = torch.tensor([[[0.25, 0.0], [0.5, 0.05], [0.7, 0.2], [0.85, 0.4], [0.95, 0.6]]] * 3)
    s = FollowerSettings(max_lookahead=0.8)
    assert s.lookaheads() == pytest.approx([0.8, 0.6333, 0.4667], abs=1e-4)
    points = torch.tensor([[[9.0, 9.0]], [[0.55, 0.3]], [[0.3, 0.12]]])  # far / in the bend / near
    mask = torch.ones(3, 1, dtype=torch.bool)
    required = torch.full((3, 1), 0.2)
    base, _ = lookahead_point(path, 0.3)
    farthest, _ = lookahead_point(path, 0.8)
    target, total = pursued_point(path, s, (points, mask, required))
    assert torch.allclose(target[0], farthest[0])  # nothing near: the farthest point
    assert not torch.allclose(target[1], farthest[1])  # the 0.8 m chord would pass 0.55, 0.3
    assert float(chord_clearance(target[1:2], points[1:2], mask[1:2], required[1:2])) >= 0.0
    assert torch.allclose(target[2], base[2])  # no chord is clear: the 0.3 m point, as before
    # the speed still scales with the path's length against lookahead (the policy's slow-down)
    assert total.tolist() == pytest.approx([1.2286] * 3, abs=1e-3)
    short = torch.tensor([[[0.03 * i, 0.0] for i in range(1, 6)]])
    none = (torch.zeros(1, 0, 2), torch.zeros(1, 0, dtype=torch.bool), torch.zeros(1, 0))
    assert follow(short, s, none)[0, 0].item() == pytest.approx(BURGER.max_lin_vel * 0.5, rel=1e-5)
    # masked points do not count; off (max_lookahead = lookahead) or no obstacles: as before
    assert torch.allclose(pursued_point(path, s, (points, torch.zeros_like(mask), required))[0],
                          farthest)
    assert torch.allclose(pursued_point(path, FollowerSettings(max_lookahead=0.3),
                                        (points, mask, required))[0],
                          base)
    assert torch.allclose(pursued_point(path, s)[0], base)
    with pytest.raises(ValueError, match='max_lookahead'):
        FollowerSettings(max_lookahead=0.2)


def test_follower__longer_lookahead_applies_behind_the_refinement_only():
    from gnn_rl_nav.core.settings import NavigatorSettings

    assert NavigatorSettings().chord_lookahead  # the default method
    assert NavigatorSettings().max_lookahead == FollowerSettings().max_lookahead
    for method in ('gnn-rl', 'gnn-rl-apf'):  # no verified clearance to keep: as before
        assert not NavigatorSettings(method=method).chord_lookahead
        assert NavigatorSettings(method=method).max_lookahead is None
    off = NavigatorSettings(follower=FollowerSettings(max_lookahead=0.3))
    assert not off.chord_lookahead and off.max_lookahead == 0.3
    # the creep guard goes with the same obstacles: behind the refinement only
    assert off.follower_obstacles and off.guard_horizon == FollowerSettings().guard_horizon
    bare = NavigatorSettings(follower=FollowerSettings(max_lookahead=0.3, guard_horizon=0.0))
    assert not bare.follower_obstacles
    assert not NavigatorSettings(method='gnn-rl-apf').follower_obstacles
    assert NavigatorSettings(method='gnn-rl-apf').guard_horizon is None


def _wall(y: float, x0: float = -1.0, x1: float = 1.0, step: float = 0.01):
    """Scan points of a straight wall along x at ``y``, with d_safe 0.2 m each."""
    xs = torch.arange(x0, x1, step)
    points = torch.stack((xs, torch.full_like(xs, y)), -1)[None]
    return points, torch.ones(1, len(xs), dtype=torch.bool), torch.full((1, len(xs)), 0.2)


def test_follower__arc_positions_are_the_unicycle_arc():
    v, w = torch.tensor([0.2, 0.2, 0.0]), torch.tensor([0.0, 2.0, 2.0])
    ends = arc_positions(v, w, [0.5, 1.0])
    assert ends[0, 1].tolist() == pytest.approx([0.2, 0.0], abs=1e-6)  # straight
    # a quarter-ish turn: radius v / w = 0.1 m, 2 rad after 1 s
    assert ends[1, 1].tolist() == pytest.approx([0.1 * math.sin(2.0), 0.1 * (1 - math.cos(2.0))],
                                                abs=1e-6)
    assert ends[2].abs().max().item() == 0.0  # turning in place moves nowhere


def test_follower__inside_d_safe_it_turns_before_it_creeps_nearer():
    # A wall corner 0.15 m ahead-left (inside d_safe 0.2 m) and a path that leaves to the left:
    # pure pursuit would drive forward into the corner while it turns; the guard turns first.
    corner = (torch.tensor([[[0.14, 0.05]]]), torch.tensor([[True]]), torch.tensor([[0.2]]))
    path = torch.tensor([[[0.1, 0.2], [0.15, 0.4], [0.2, 0.6], [0.25, 0.8], [0.3, 1.0]]])
    s = FollowerSettings()
    free = follow(path, s)[0]
    guarded = follow(path, s, corner)[0]
    assert free[0].item() > 0.02  # what the follower did without it
    # no forward speed; it turns away from the corner (right, the corner's far side) to leave
    assert guarded.tolist() == pytest.approx([0.0, -s.max_ang_vel])
    # once it faces away from the corner it drives again at the follower's speed
    behind = (torch.tensor([[[-0.14, 0.05]]]), corner[1], corner[2])
    straight = torch.tensor([[[0.2 * i, 0.0] for i in range(1, 6)]])
    assert follow(straight, s, behind)[0].tolist() == pytest.approx([s.max_lin_vel, 0.0])
    # the pursued point nearly straight ahead, past a corner the path leaves sideways: pure
    # pursuit would barely turn and the guard would not let it drive (stuck); it turns away
    ahead = (torch.tensor([[[0.15, 0.02]]]), corner[1], corner[2])
    side = torch.tensor([[[0.0, 0.05], [0.25, 0.05], [0.5, 0.05], [0.75, 0.05], [1.0, 0.05]]])
    assert abs(follow(side, s)[0, 1].item()) < 1.0
    assert follow(side, s, ahead)[0].tolist() == pytest.approx([0.0, -s.max_ang_vel])
    # surrounded (near points all around it: no side is out): it turns to the path's first
    # point, whose segment the refinement keeps from coming nearer
    around = torch.tensor([[[0.15 * math.cos(a), 0.15 * math.sin(a)] for a in (0.0, 2.1, -2.1)]])
    around = (around, torch.ones(1, 3, dtype=torch.bool), torch.full((1, 3), 0.2))
    assert escape(*around, s)[1].item() is False
    assert follow(side, s, around)[0].tolist() == pytest.approx([0.0, s.max_ang_vel])
    # off (guard_horizon 0): pure pursuit as before
    off = FollowerSettings(guard_horizon=0.0)
    assert follow(path, off, corner)[0].tolist() == pytest.approx(free.tolist())


def test_follower__the_guard_lets_a_robot_drive_along_a_wall_inside_d_safe():
    straight = torch.tensor([[[0.2 * i, 0.0] for i in range(1, 6)]])
    s = FollowerSettings()
    near = _wall(-0.15)  # 0.15 m to the right, inside d_safe: along it, nothing comes nearer
    assert follow(straight, s, near)[0].tolist() == pytest.approx([s.max_lin_vel, 0.0])
    far = _wall(-0.5)  # outside d_safe: not guarded at all, even when turning towards it
    right = torch.tensor([[[0.1, -0.1 * i] for i in range(1, 6)]])
    assert follow(right, s, far)[0].tolist() == pytest.approx(follow(right, s)[0].tolist())
    # turning towards the near wall: no forward speed, it turns away from the wall (left)
    bend = torch.tensor([[[0.2, -0.05], [0.35, -0.15], [0.5, -0.3], [0.6, -0.45], [0.7, -0.6]]])
    free, guarded = follow(bend, s)[0], follow(bend, s, near)[0]
    assert free[0].item() > 0.1 and guarded[0].item() < 1e-9  # cos^2 of a right angle
    assert guarded[1].item() == pytest.approx(s.max_ang_vel)
    # a masked wall is no wall
    masked = (near[0], torch.zeros_like(near[1]), near[2])
    off = FollowerSettings(guard_horizon=0.0)
    assert torch.allclose(follow(bend, s, masked), follow(bend, off, masked))


def test_follower__the_guard_keeps_the_worst_clearance_it_started_with():
    # Any command, any point cloud: a guarded row never ends its arc nearer than it started.
    gen = torch.Generator().manual_seed(3)
    b, m = 256, 12
    points = (torch.rand(b, m, 2, generator=gen) - 0.5) * 0.6
    mask = torch.rand(b, m, generator=gen) > 0.2
    required = torch.full((b, m), 0.2)
    cmd = torch.stack((torch.rand(b, generator=gen) * 0.22,
                       (torch.rand(b, generator=gen) - 0.5) * 5.68), -1)
    guarded, blocked = creep_guard(cmd, points, mask, required, 0.2)
    assert (guarded[blocked, 0] == 0).all() and blocked.any()  # blocked: no forward speed left
    assert (guarded[:, 1] == cmd[:, 1]).all() and (guarded[:, 0] <= cmd[:, 0]).all()

    def worst(pos):
        gap = torch.linalg.vector_norm(points - pos[:, None], dim=-1) - required
        return torch.where(mask, gap, math.inf).amin(-1)

    start = worst(torch.zeros(b, 2))
    inside = start < 0
    assert inside.sum() > 50 and (guarded[~inside] == cmd[~inside]).all()
    cut = guarded[:, 0] < cmd[:, 0]
    assert cut.sum() > 20  # the random commands of many inside rows were cut
    for t in (0.1, 0.2):
        end = arc_positions(guarded[:, 0], guarded[:, 1], [t])[:, 0]
        assert (worst(end)[inside] >= start[inside] - 1e-3 - 1e-6).all()
    with pytest.raises(ValueError, match='guard_horizon'):
        FollowerSettings(guard_horizon=-0.1)


def _door_corner(pose: torch.Tensor, step: float = 0.01):
    """Robot-frame scan points (1, M, 2) of a wall's face y = 0 (x <= 0) and its end x = 0."""
    xs = torch.arange(-1.0, 0.0 + 1e-9, step)
    ys = torch.arange(-0.2, 0.0, step)  # the wall is 0.2 m thick
    world = torch.cat((torch.stack((xs, torch.zeros_like(xs)), -1),
                       torch.stack((torch.zeros_like(ys), ys), -1)))
    c, s = math.cos(pose[2].item()), math.sin(pose[2].item())
    rel = world - pose[:2]
    return torch.stack((c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]), -1)[None]


def test_follower__a_robot_held_at_a_door_corner_leaves_d_safe_though_its_path_swings():
    # What deadlocked the ideal-world doorway: a robot 0.18 m from a door's corner (inside d_safe)
    # whose policy path points behind it, to its left one tick and to its right the next (the
    # policy sees a turned scan). Pure pursuit turns in place toward each in turn and never
    # drives; the escape turns away from the corner, drives out, and never comes nearer.
    s = FollowerSettings()
    pose = torch.tensor([0.13, 0.125, -2.0])  # x, y [m], heading [rad]; the corner at the origin
    left = torch.tensor([[[-0.2, 0.05 * i] for i in range(1, 6)]])
    right = torch.tensor([[[-0.2, -0.05 * i] for i in range(1, 6)]])

    def slack(p):
        pts = _door_corner(p)
        return (torch.linalg.vector_norm(pts, dim=-1) - 0.2).min().item()

    start = slack(pose)
    assert -0.03 < start < 0
    for guard, leaves in ((0.0, False), (0.2, True)):
        p = pose.clone()
        settings = FollowerSettings(guard_horizon=guard)
        worst = start
        for tick in range(60):  # 6 s
            pts = _door_corner(p)
            obstacles = (pts, torch.ones(pts.shape[:2], dtype=torch.bool),
                         torch.full(pts.shape[:2], 0.2))
            v, w = follow(left if tick % 2 else right, settings, obstacles)[0].tolist()
            dx = arc_positions(torch.tensor([v]), torch.tensor([w]), [0.1])[0, 0]
            c, sn = math.cos(p[2].item()), math.sin(p[2].item())
            p = p + torch.tensor([c * dx[0] - sn * dx[1], sn * dx[0] + c * dx[1], 0.1 * w])
            worst = min(worst, slack(p))
        assert (slack(p) >= 0.0) == leaves, guard
        assert worst >= start - 2e-3  # never nearer than it started
    assert s.guard_horizon == 0.2  # the shipped default is the one that leaves


def test_follower__a_stopped_robot_inside_d_safe_escapes_and_outside_only_turns():
    # The refinement failed (stopped): outside d_safe the robot turns toward its path in place;
    # inside d_safe it leaves by the escape, here straight back from a wall ahead.
    s = FollowerSettings()
    path = torch.tensor([[[0.2 * i, 0.1 * i] for i in range(1, 6)]]).expand(2, -1, -1)
    wall = torch.stack((torch.full((41,), 0.15), torch.linspace(-0.2, 0.2, 41)), -1)
    points = torch.stack((wall, wall + torch.tensor([0.5, 0.0])))  # row 1: 0.65 m ahead
    obstacles = (points, torch.ones(2, 41, dtype=torch.bool), torch.full((2, 41), 0.2))
    stopped = torch.tensor([True, True])
    cmd = follow(path, s, obstacles, stopped)
    free = follow(path, s, obstacles)
    assert cmd[1].tolist() == pytest.approx([0.0, free[1, 1].item()])  # outside: turn only
    assert cmd[0, 0].item() == 0.0 and abs(cmd[0, 1].item()) == pytest.approx(s.max_ang_vel)
    out, valid = escape(*obstacles, s)
    assert valid.tolist() == [True, False] and cmd[0].tolist() == pytest.approx(out[0].tolist())
    # once it faces away from the wall it drives out at full speed
    behind = (-points[:1], obstacles[1][:1], obstacles[2][:1])
    assert follow(path[:1], s, behind, stopped[:1])[0].tolist() == pytest.approx(
        [s.max_lin_vel, 0.0], abs=1e-6)
    # without the guard a stopped robot only turns, as before it
    off = FollowerSettings(guard_horizon=0.0)
    assert follow(path, off, obstacles, stopped)[:, 0].tolist() == [0.0, 0.0]


def test_apf__a_moving_neighbour_pushes_from_where_it_will_be_when_the_robot_gets_there():
    # The robot's path runs 1 m straight ahead; a neighbour 0.3 m to its left, at 0.6 m, crosses
    # away to the left at 0.2 m/s; the LiDAR sees two points of its body and a wall point.
    path = torch.tensor([[[0.2, 0.0], [0.4, 0.0], [0.6, 0.0], [0.8, 0.0], [1.0, 0.0]]])
    nbr = torch.tensor([[[0.6, 0.3, 0.0, 0.2]]])  # x, y [m], vx, vy [m/s]
    nbr_mask = torch.ones(1, 1, dtype=torch.bool)
    scan = torch.tensor([[[0.6, 0.2], [0.52, 0.25], [1.0, -0.4]]])
    points = torch.cat((scan, nbr[..., :2]), 1)
    mask = torch.ones(1, 4, dtype=torch.bool)
    margin = torch.tensor([[0.0, 0.0, 0.0, 0.105]])
    vel = obstacle_velocities(points, mask, nbr, nbr_mask, 0.105)
    # its body's scan points and its centre move with it; the wall does not
    assert torch.equal(vel[0], torch.tensor([[0.0, 0.2], [0.0, 0.2], [0.0, 0.0], [0.0, 0.2]]))
    # each point is reached at full speed along the path, capped at the horizon
    assert torch.allclose(arrival_times(path, 0.2, 3.0), torch.tensor([[1.0, 2.0, 3.0, 3.0, 3.0]]))
    k = torch.tensor([0.002])
    static = apply_apf(path, points, mask, k, 0.5, margin, max_shift=1.0)
    ahead = apply_apf(path, points, mask, k, 0.5, margin, max_shift=1.0, velocities=vel,
                      v_max=0.22, predict_s=2.0)
    # The static field pushes the middle of the path off a robot that will long be gone;
    # the predicted one hardly bends it.
    assert static[0, 2, 1] < -0.02
    assert abs(ahead[0, 2, 1].item()) < 0.2 * abs(static[0, 2, 1].item())
    # One crossing the path (towards the right) is met where it will be: the far points are
    # pushed harder than by the static field, away from where it crosses.
    towards = obstacle_velocities(points, mask, nbr * torch.tensor([1.0, 1.0, 1.0, -1.0]),
                                  nbr_mask, 0.105)
    early = apply_apf(path, points, mask, k, 0.5, margin, max_shift=1.0, velocities=towards,
                      v_max=0.22, predict_s=2.0)
    assert (early[0, 3] - path[0, 3]).norm() > 2 * (static[0, 3] - path[0, 3]).norm()
    # A state claiming 50 m/s away is taken at the fastest Turtlebot3's speed, no more.
    rogue = obstacle_velocities(points, mask, nbr * torch.tensor([1.0, 1.0, 1.0, 250.0]),
                                nbr_mask, 0.105)
    assert torch.allclose(rogue[0, -1], torch.tensor([0.0, 0.3]))
    # 0 (or no velocities): the paper's static field
    assert torch.equal(apply_apf(path, points, mask, k, 0.5, margin, max_shift=1.0,
                                 velocities=vel, predict_s=0.0), static)
