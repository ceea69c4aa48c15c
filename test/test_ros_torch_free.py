"""
The installed ``navigator`` starts and drives with torch unimportable (the robot's install).

A stub ``torch`` module that raises ImportError comes first on the navigator's PYTHONPATH, so
any ``import torch`` in the process fails, as it would on a robot without torch; the node runs
the shipped ``.onnx`` (``inference: auto``) against a Turtlebot3 stand-in over DDS.
"""

import math
import os
import subprocess
import sys

import pytest
from ros_helpers import (
    wait_until,
    World,
)

from gnn_rl_nav.core.refine import kernels

pytestmark = pytest.mark.slow

START_TIMEOUT = 90.0  # [s]
BLOCKED = 'torch is not installed on this robot (test stub)'


@pytest.fixture
def no_torch_env(tmp_path) -> dict:
    stub = tmp_path / 'no_torch'
    stub.mkdir()
    (stub / 'torch.py').write_text(f'raise ImportError({BLOCKED!r})\n')
    path = os.pathsep.join(p for p in (str(stub), os.environ.get('PYTHONPATH', '')) if p)
    env = {**os.environ, 'PYTHONPATH': path}
    done = subprocess.run([sys.executable, '-c', 'import torch'], env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode != 0 and BLOCKED in done.stderr, 'the stub does not block torch'
    return {'PYTHONPATH': path}


@pytest.mark.parametrize('solver', ['sqp', 'ipopt'])
def test_navigator__starts_and_drives_toward_a_goal_with_torch_unimportable(
        ros, shipped_policy, no_torch_env, solver):
    start, goal = (-1.0, -0.5, 0.0), (1.0, -0.5)
    robot = ros.stand_in(World.room(), '/tb3_0', start)
    status = ros.session.status('/tb3_0')
    proc = ros.navigator('/tb3_0', {'initial_pose': list(start), 'policy': str(shipped_policy),
                                    'method': 'gnn-rl-apf-lagrangian', 'refine_solver': solver},
                         extra_env=no_torch_env)
    wait_until(lambda: status.last() is not None or not proc.alive(), START_TIMEOUT,
               'the first status')
    assert proc.alive(), proc.output()
    assert status.last()['policy'].endswith('.onnx'), status.last()
    robot.send_goal(*goal)
    wait_until(lambda: any(v > 0.05 for _, v, _ in robot.cmds) or not proc.alive(), 30.0,
               'a forward command')
    wait_until(lambda: (status.last() or {}).get('state') == 'reached' or not proc.alive(),
               60.0, 'arrival at the goal')
    assert proc.alive(), proc.output()
    assert math.dist(robot.pose[:2], goal) <= 0.25
    assert not robot.trace.collided
    assert 'Traceback' not in proc.output() and BLOCKED not in proc.output()
    # the log names the refinement it runs (the sqp backend on its C kernels where built)
    kern = 'C' if kernels.C is not None else 'numpy'
    expected = f'sqp ({kern} kernels)' if solver == 'sqp' else solver
    assert f'; refinement {expected}' in proc.output(), proc.output()
