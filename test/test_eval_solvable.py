"""The arena's solvability check: shortest paths around the true obstacles, on a grid."""

import math

import pytest
import torch

from gnn_rl_nav.eval.solvable import shortest_path_lengths, solvability
from gnn_rl_nav.sim.scenarios import make_scenario
from gnn_rl_nav.sim.world import Scenario


def _room(boxes: list, circles: list = ()) -> Scenario:
    """One 6 m x 4 m world, one robot from (1, 2) to (5, 2)."""
    def rows(items, width):
        t = torch.tensor(items, dtype=torch.float32).reshape(1, -1, width)
        return t, torch.ones(t.shape[:2], dtype=torch.bool)
    b, bm = rows(list(boxes), 4)
    c, cm = rows(list(circles), 3)
    return Scenario(name='room', map_size=torch.tensor([[6.0, 4.0]]),
                    start=torch.tensor([[[1.0, 2.0, 0.0]]]),
                    goal=torch.tensor([[[5.0, 2.0]]]), circles=c, circle_mask=cm, boxes=b,
                    box_mask=bm, max_steps=600)


def test_solvable__open_room_is_the_straight_line_within_the_grid_metric():
    length = shortest_path_lengths(_room([]), 0, clearance=0.15)
    assert 4.0 - 0.15 <= length[0] <= 4.0 * 1.09


def test_solvable__a_wall_with_a_door_is_a_detour_and_a_closed_wall_has_no_path():
    # A wall across the room at x = 3 with a 0.8 m door at y in [3.0, 3.8]: up, through, down.
    door = _room([[2.9, 0.0, 3.1, 3.0]])
    length = shortest_path_lengths(door, 0, clearance=0.15)[0]
    around = 2 * math.hypot(2.0, 1.4)  # (1, 2) -> (3, 3.4) -> (5, 2), the door's centre
    assert around * 0.95 < length < around * 1.1
    closed = _room([[2.9, 0.0, 3.1, 4.0]])
    assert math.isinf(shortest_path_lengths(closed, 0, clearance=0.15)[0])
    # A door narrower than the robot's disc is closed to it.
    narrow = _room([[2.9, 0.0, 3.1, 3.0], [2.9, 3.2, 3.1, 4.0]])
    assert math.isinf(shortest_path_lengths(narrow, 0, clearance=0.15)[0])
    v = solvability(door, 0.15, max_speed=0.2)
    assert v['unreachable'] == 0 and v['longest_s'] == pytest.approx(length / 0.2)
    assert v['limit_s'] == pytest.approx(60.0) and v['ratio_max'] > 1.1


def test_solvable__the_arena_traps_and_doorways_have_a_path_for_every_robot():
    for name, robots in (('trap', 2), ('doorway', 4)):
        v = solvability(make_scenario(name, 3, robots, 11), 0.155, 0.22)
        assert v['unreachable'] == 0 and v['robots'] == 3 * robots
        assert 1.0 <= v['ratio_p50'] and v['longest_s'] < v['limit_s']
