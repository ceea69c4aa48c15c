"""
The default navigator reaches a goal that something stands next to (the APF's goal factor).

One robot drives 5 m to a goal in the simulator's ideal world (synchronous, exact: the same run
every time) with a robot parked, or a wall, a few decimetres beside or beyond the goal. With the
paper's APF alone (``apf_goal_radius`` 0) the repulsion pushes the path's end off the goal for
ever: these goals were never reached in 60 s (measured when the factor was added). Straight at
full speed the trip takes 22.7 s.
"""

import math

import numpy as np
import pytest
import torch

from gnn_rl_nav.core.robot import RobotState
from gnn_rl_nav.core.settings import NavigatorSettings
import gnn_rl_nav.eval.harness as harness
from gnn_rl_nav.sim.world import Scenario

START, GOAL = (2.0, 5.0), (7.0, 5.0)  # [m] on a 10 m x 10 m map
LIMIT_S = 40.0  # [s] of simulated time
# (parked robot's centre or the wall's near surface relative to the goal [m], what)
CASES = (((0.0, 0.35), 'robot'), ((0.35, 0.0), 'robot'), ((0.3, 0.3), 'robot'),
         ((0.45, 0.0), 'robot'), ((0.3, 0.0), 'wall'), ((0.0, 0.3), 'wall'))


def _scenario(cases) -> Scenario:
    """One world per case: robot 0 drives START -> GOAL, robot 1 parked (start = goal) or away."""
    b = len(cases)
    start = torch.zeros(b, 2, 3, dtype=torch.float64)
    goal = torch.zeros(b, 2, 2, dtype=torch.float64)
    boxes = torch.zeros(b, 1, 4, dtype=torch.float64)
    box_mask = torch.zeros(b, 1, dtype=torch.bool)
    for i, ((dx, dy), what) in enumerate(cases):
        start[i, 0, :2] = torch.tensor(START)
        goal[i, 0] = torch.tensor(GOAL)
        parked = (GOAL[0] + dx, GOAL[1] + dy) if what == 'robot' else (1.0, 1.0)
        start[i, 1, :2] = torch.tensor(parked)
        goal[i, 1] = torch.tensor(parked)  # reached at once: it stands there as an obstacle
        if what == 'wall':  # 0.2 m thick, 4 m long, across (beyond) or along (beside) the way
            gx, gy = GOAL
            boxes[i, 0] = torch.tensor((gx + dx, gy - 2.0, gx + dx + 0.2, gy + 2.0) if dx
                                       else (gx - 3.0, gy + dy, gx + 1.0, gy + dy + 0.2))
            box_mask[i, 0] = True
    return Scenario('goal_reach', torch.full((b, 2), 10.0, dtype=torch.float64), start, goal,
                    torch.zeros(b, 0, 3, dtype=torch.float64), torch.zeros(b, 0, dtype=torch.bool),
                    boxes, box_mask, int(LIMIT_S / 0.1))


def _arrivals(monkeypatch, cases, overrides=None) -> list[float]:
    """Arrival time [s] of robot 0 in each case (inf: not within the limit)."""
    monkeypatch.setattr(harness, 'make_scenario', lambda *args, **kw: _scenario(cases))
    result = harness.run_eval('swap', 2, 'gnn-rl-apf-lagrangian', len(cases), 0, progress=False,
                              realism='ideal', record_trajectories=True,
                              navigator_overrides=overrides)
    assert result['collision_rate'] == 0.0
    out = []
    for trace in result['trajectories']:
        d = np.linalg.norm(trace.positions[:, 0] - trace.goal[0], axis=1)
        reached = trace.status[0] == RobotState.REACHED
        out.append(float(np.argmax(d < trace.goal_tolerance + 1e-3)) * 0.1 if reached
                   else math.inf)
    return out


@pytest.mark.slow
def test_default_navigator__reaches_a_goal_beside_a_parked_robot_or_a_wall(monkeypatch):
    assert NavigatorSettings().apf_goal_radius > 0  # the shipped default has the factor
    times = _arrivals(monkeypatch, CASES)
    # Straight at full speed: 22.7 s. Measured 21.9-22.2 s, but 27.1 s with the wall 0.3 m beside
    # the way (the follower's longer lookahead: the robot hesitates ~5 s where that wall begins,
    # 22.0 s with max_lookahead 0.3); never reached with the paper's APF (the test below).
    assert all(t < 30.0 for t in times), dict(zip(CASES, times, strict=True))


@pytest.mark.slow
def test_paper_apf__pushes_the_path_off_such_a_goal(monkeypatch):
    """The same cases with the factor off: what the test above guards against (it can fail)."""
    times = _arrivals(monkeypatch, CASES, {'apf_goal_radius': 0.0})
    assert sum(math.isinf(t) for t in times) >= 3, dict(zip(CASES, times, strict=True))
