"""The robot's refinement (the default ``sqp`` backend) runs with torch and CasADi unimportable."""

import subprocess
import sys

CODE = r'''
import sys
sys.modules['torch'] = None  # any import of torch raises ImportError
sys.modules['casadi'] = None
import numpy as np
from gnn_rl_nav.core.refine import (DEFAULT_BACKEND, make_refiner, REFINE_FAILED,
                                    REFINE_OK_UNCHANGED, REFINE_SOLVED)

def clearance(path, points):
    """Min distance of the path's segments (from the origin) to the points, plain loops [m]."""
    best, a = np.inf, np.zeros(2)
    for b in path:
        for p in points:
            e = b - a
            t = np.clip(np.dot(p - a, e) / max(np.dot(e, e), 1e-12), 0.0, 1.0)
            best = min(best, float(np.linalg.norm(p - a - t * e)))
        a = b
    return best

refiner = make_refiner()
assert refiner.name == DEFAULT_BACKEND
path = np.stack((0.25 * np.arange(1, 6), np.zeros(5)), -1)
rng = np.random.default_rng(11)
solved = 0
for _ in range(20):
    centre = np.array([rng.uniform(0.5, 0.9), rng.uniform(-0.1, 0.1)])
    points = centre + rng.normal(0.0, 0.03, (10, 2))
    res = refiner.refine(path, points, np.zeros(10), 0.2)
    assert res.status in (REFINE_SOLVED, REFINE_FAILED), res.status
    if res.status == REFINE_SOLVED:
        solved += 1
        assert res.feasible and clearance(res.path, points) >= 0.2 - 1e-3
    else:
        assert np.array_equal(res.path, path) and not res.feasible
assert solved >= 18, solved
# a neighbour disc: clearance d_safe + R_s from its centre; a feasible path stays as it is
res = refiner.refine(path, np.array([[0.75, 0.2]]), np.array([0.105]), 0.2)
assert res.status == REFINE_SOLVED and clearance(res.path, [np.array([0.75, 0.2])]) >= 0.304
res = refiner.refine(path, np.array([[0.75, 0.5]]), None, 0.2)
assert res.status == REFINE_OK_UNCHANGED and np.array_equal(res.path, path)
assert 'torch' not in [m for m in sys.modules if sys.modules[m] is not None]
print('ok', solved)
'''


def test_default_refinement__runs_without_torch_or_casadi():
    done = subprocess.run([sys.executable, '-c', CODE], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr[-3000:]
    assert done.stdout.startswith('ok')
