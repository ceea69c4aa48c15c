"""
The refinement's kernels (core/refine/kernels.py): the C loops give numpy's values bit for bit.

The numpy kernels are the definition (checked against ``geometry.slack`` and full sorts); the C
extension ``_ckernels`` is held to them function by function on random rows (zero-length
segments, points on a segment, ties, fewer points than ``k``) and on whole refinements, so a
robot whose install could not build it drives exactly as one with it.
"""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from gnn_rl_nav.apps.bench_refine import make_cases
from gnn_rl_nav.core.refine import D_SAFE, kernels, make_refiner, SqpSettings
from gnn_rl_nav.core.refine.geometry import (
    min_slack,
    required,
    segment_distances,
    slack,
)
from gnn_rl_nav.core.refine.start import candidates, feasible_start

needs_c = pytest.mark.skipif(kernels.C is None,
                             reason=f'C kernels not built: {kernels.C_MISSING}')
BOTH = [pytest.param('numpy', id='numpy'), pytest.param('c', id='c', marks=needs_c)]


def _row(rng, n: int = 5, m: int = 60, degenerate: bool = True):
    """
    Draw a path (n, 2), points (m, 2) and req (n, m) [m].

    With ``degenerate``: a zero-length segment, a point on a segment and a point twice.
    """
    x = np.cumsum(rng.uniform(0.05, 0.25, (n, 2)) * rng.choice([-1.0, 1.0], (n, 2)), 0)
    pts = rng.uniform(-1.0, 1.5, (m, 2))
    if degenerate and n > 2 and m > 3:
        x[2] = x[1]  # a zero-length segment
        pts[0] = 0.5 * (x[0] + x[1])  # a point on the second segment
        pts[1] = x[3]  # a point on a path point
        pts[3] = pts[2]  # the same point twice (exact ties)
    req = required(pts, rng.uniform(0.0, 0.1, m) * (rng.uniform(size=m) < 0.3), D_SAFE, n)
    return np.ascontiguousarray(x), np.ascontiguousarray(pts), req


def test_c_kernels__are_built_by_the_install_where_a_compiler_is():
    """``setup.py`` builds the extension (optional, so only where it can: a C compiler)."""
    if shutil.which('cc') is None and shutil.which('gcc') is None:
        pytest.skip('no C compiler here: the install leaves the extension out by design')
    assert kernels.C is not None, kernels.C_MISSING
    assert kernels.get().name == 'c'


def test_numpy_evaluate__matches_the_geometry_slack_bit_for_bit():
    """The numpy kernels' evaluation (slack and what a linearisation reuses) is ``slack``'s."""
    x, pts, req = _row(np.random.default_rng(4))
    ev = kernels.NUMPY.evaluate(x, kernels.NUMPY.prepared(pts), req)
    assert np.array_equal(ev.sl, slack(x, pts, req))
    assert np.array_equal(ev.d, segment_distances(x, pts))
    low, merit = kernels.NUMPY.violation(x, kernels.NUMPY.prepared(pts), req)[1:]
    assert low == float(slack(x, pts, req).min())
    assert merit == float((np.minimum(slack(x, pts, req), 0.0) ** 2).sum())


@needs_c
@pytest.mark.parametrize('n, m', [(5, 60), (5, 3), (1, 40), (3, 1), (8, 700), (5, 0),
                                  (20, 50)])
def test_c_min_slack_and_violation__equal_numpys_bit_for_bit(n, m):
    rng = np.random.default_rng(100 + n * m)
    for _ in range(20):
        x, pts, req = _row(rng, n, m)
        ev, low, merit = kernels.NUMPY.violation(x, kernels.NUMPY.prepared(pts), req) \
            if m else (None, np.inf, 0.0)
        c_ev, c_low, c_merit = kernels.C.violation(x, pts, req)
        assert c_low == low and c_merit == merit
        assert kernels.C.lowest(kernels.C.evaluate(x, pts, req)) == low


@needs_c
@pytest.mark.parametrize('k', [1, 3, 8, 200])
@pytest.mark.parametrize('inflation, keep, elastic', [(0.0, True, False), (0.02, True, False),
                                                       (0.02, False, True), (0.0, False, True)])
def test_c_linearise__writes_numpys_constraints_bit_for_bit(k, inflation, keep, elastic):
    """Same rows in the same order (by slack, ties by point; every point when M <= k)."""
    rng = np.random.default_rng(7 + k)
    for n, m in ((5, 60), (5, 5), (20, 40)):  # (20: more segments than the C stack holds)
        for _ in range(10):
            x, pts, req = _row(rng, n, m)
            pxy = kernels.NUMPY.prepared(pts)
            a, b, _ = kernels.NUMPY.linearise(kernels.NUMPY.evaluate(x, pxy, req), x, pxy, req,
                                              k, inflation, keep, elastic)
            c_a, c_b, _ = kernels.C.linearise(None, x, pts, req, k, inflation, keep, elastic)
            assert c_a.shape == a.shape and c_b.shape == b.shape
            assert np.array_equal(c_a, a) and np.array_equal(c_b, b)
            assert c_a.flags.c_contiguous and a.flags.c_contiguous


@pytest.mark.parametrize('kern', BOTH)
@pytest.mark.parametrize('count', [1, 2, 5])
def test_largest_slack__chooses_as_the_full_sort_does(kern, count):
    """The bounded choice of the repair's starts equals the sort over every pair, ties included."""
    k = kernels.get(kern)
    path, pts, mask, margin = make_cases(12, 4, seed=6)
    for i in range(12):
        real = mask[i].numpy()
        q, p = path[i].numpy(), np.ascontiguousarray(pts[i].numpy()[real])
        req = required(p, margin[i].numpy()[real], D_SAFE, 5)
        cand = candidates(q)
        cand = np.concatenate((cand, cand[::7]))  # exact ties
        full = np.argsort(-min_slack(slack(cand, p, req[None])), kind='stable')[:count]
        np.testing.assert_array_equal(np.asarray(k.largest_slack(cand, p, req, count)), full)
    empty = np.zeros((0, 2))
    np.testing.assert_array_equal(np.asarray(k.largest_slack(cand, empty, req[:, :0], 3)),
                                  np.arange(3))



@needs_c
@pytest.mark.parametrize('n', [5, 20])
def test_c_start_searches__choose_as_numpys_on_random_paths(n):
    """first_feasible and largest_slack on random candidate sets (20: the heap's segments)."""
    rng = np.random.default_rng(50 + n)
    found = []
    for _ in range(40):
        x, pts, req = _row(rng, n, 12, degenerate=False)
        req = req * rng.uniform(0.0, 0.5)  # some candidates clear, some not
        cand = x[None] + rng.normal(0.0, 0.3, (30, n, 2))
        block = np.flatnonzero(rng.uniform(size=12) < 0.3)
        first = kernels.NUMPY.first_feasible(cand, pts, req, block)
        assert kernels.C.first_feasible(cand, pts, req, block) == first
        found.append(first)
        np.testing.assert_array_equal(np.asarray(kernels.C.largest_slack(cand, pts, req, 3)),
                                      kernels.NUMPY.largest_slack(cand, pts, req, 3))
    assert max(found) > 0 and len(set(found)) > 3, found  # the first, later ones (and none)

def test_feasible_start__does_not_depend_on_its_speed_settings_or_kernels(monkeypatch):
    """
    The window and chunk of the numpy search, and the kernels, change its time, never its start.

    Nor do the caller's Q_ref distances (``ref_dist``, which spare it computing them again).
    The start is the cheapest candidate that keeps the clearance (checked here by brute force).
    """
    path, pts, mask, margin = make_cases(16, 3, seed=8)
    inflated = D_SAFE + SqpSettings().start_inflation  # [m]
    rows = []
    for i in range(16):
        real = mask[i].numpy()
        p = pts[i].numpy()[real]
        rows.append((path[i].numpy(), p, required(p, margin[i].numpy()[real], inflated, 5)))
    found = [feasible_start(q, p, req, 1.0, kern=kernels.NUMPY) for q, p, req in rows]
    assert 0 < sum(ok for _, ok in found) < len(found)
    for (q, p, req), (start, ok) in zip(rows, found, strict=True):
        cand = candidates(q)
        cand = cand[np.abs(cand - q).max((-2, -1)) <= 1.0]
        cand = cand[np.argsort(((cand - q) ** 2).sum((-2, -1)), kind='stable')]
        good = np.flatnonzero(min_slack(slack(cand, p, req[None])) >= 0.0)
        assert ok == bool(good.size)
        assert np.array_equal(start, cand[good[0]] if good.size else q)
        start2, ok2 = feasible_start(q, p, req, 1.0, None, segment_distances(q, p),
                                     kern=kernels.NUMPY)
        assert ok2 == ok and np.array_equal(start2, start)
        if kernels.C is not None:
            start3, ok3 = feasible_start(q, p, req, 1.0, kern=kernels.C)
            assert ok3 == ok and np.array_equal(start3, start)
    for window, chunk in ((1000, 8), (5, 1), (17, 30)):
        monkeypatch.setattr(kernels, 'START_WINDOW', window)
        monkeypatch.setattr(kernels, 'START_FULL', chunk)
        for (q, p, req), (start, ok) in zip(rows, found, strict=True):
            start2, ok2 = feasible_start(q, p, req, 1.0, kern=kernels.NUMPY)
            assert ok2 == ok and np.array_equal(start2, start)


@needs_c
@pytest.mark.parametrize('neighbours', [0, 6])
def test_sqp_refinement__is_the_same_with_c_and_numpy_kernels(neighbours):
    """Whole refinements (start, repair, SQP steps): the same paths bit for bit, the same steps."""
    path, pts, mask, margin = make_cases(60, neighbours, seed=9)
    c, npy = (make_refiner('sqp', settings=SqpSettings(kernel=k)) for k in ('c', 'numpy'))
    used = set()
    for i in range(60):
        real = mask[i].numpy()
        row = (path[i].numpy(), pts[i].numpy()[real], margin[i].numpy()[real])
        a, b = c.refine(*row), npy.refine(*row)
        assert np.array_equal(a.path, b.path) and a.status == b.status
        assert c.last_stats == npy.last_stats
        used.add(c.last_stats['used'])
    assert {'sqp', 'repair'} <= used


def test_kernels__refuse_an_unknown_name_and_c_where_it_is_not_built(monkeypatch):
    with pytest.raises(ValueError, match='kernel must be one of'):
        SqpSettings(kernel='fortran')
    with pytest.raises(ValueError, match='unknown refinement kernels'):
        kernels.get('fortran')
    monkeypatch.setattr(kernels, 'C', None)
    monkeypatch.setattr(kernels, 'C_MISSING', 'No module named _ckernels')
    assert kernels.get().name == 'numpy'
    with pytest.raises(ValueError, match='not built: No module named _ckernels'):
        make_refiner('sqp', settings=SqpSettings(kernel='c'))


@needs_c
def test_c_kernels__refuse_arrays_of_the_wrong_shape_type_or_layout():
    x, pts, req = _row(np.random.default_rng(3))
    with pytest.raises(ValueError, match='req must be'):
        kernels.C.evaluate(x, pts, req[:, :-1].copy())
    with pytest.raises(ValueError, match='float64'):
        kernels.C.evaluate(x.astype(np.float32), pts, req)
    with pytest.raises(ValueError, match='C-contiguous'):
        kernels.C.evaluate(x, pts, np.asfortranarray(req))
    with pytest.raises(ValueError, match='end in 2'):
        kernels.C.evaluate(np.zeros((5, 3)), pts, req)
    with pytest.raises(ValueError, match='out of range'):
        kernels.C.first_feasible(x[None], pts, req, np.array([len(pts)]))


def test_refinement__runs_on_the_numpy_kernels_where_the_extension_is_missing():
    """A robot whose install could not compile the extension still refines (numpy kernels)."""
    code = r"""
import sys
sys.modules['gnn_rl_nav.core.refine._ckernels'] = None  # as if never built
import numpy as np
from gnn_rl_nav.core.refine import kernels, make_refiner, REFINE_SOLVED
assert kernels.C is None and kernels.get().name == 'numpy', kernels.C_MISSING
r = make_refiner('sqp')
path = np.stack((0.25 * np.arange(1, 6), np.zeros(5)), -1)
res = r.refine(path, np.array([[0.7, 0.05], [0.72, -0.02]]), None, 0.2)
assert res.status == REFINE_SOLVED and res.feasible, res
print('ok', r.kernels.name)
"""
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr[-3000:]
    assert done.stdout.strip() == 'ok numpy'


# -- the follower's pursued point (core/runtime.py, C `pursue`) ---------------------------------
def _follower_row(rng, b: int, n: int, m: int, case: int):
    path = np.cumsum(rng.normal(0.05, 0.15, (b, n, 2)), axis=1).astype(np.float32)
    if case % 5 == 0:
        path[:, 0] = 0.0  # a zero-length first segment
    if case % 7 == 0 and n > 1:
        path[:, 1] = path[:, 0]  # a zero-length segment inside
    if case % 11 == 0:
        path *= 0.01  # shorter than every lookahead
    pts = rng.uniform(-1.5, 1.5, (b, m, 2)).astype(np.float32)
    if case % 3 == 0 and m:
        pts[:, 0] = path[:, -1]  # a point on the path
    mask = rng.random((b, m)) < (0.0 if case % 13 == 0 else 0.8)  # (13: none of them real)
    req = rng.uniform(0.05, 0.4, (b, m)).astype(np.float32)
    return path, (pts, mask, req)


@needs_c
def test_pursued_point__the_c_kernel_gives_numpys_point_and_length_bit_for_bit():
    from gnn_rl_nav.core import runtime
    from gnn_rl_nav.core.settings import FollowerSettings

    rng = np.random.default_rng(41)
    for settings in (FollowerSettings(), FollowerSettings(lookahead=0.3, max_lookahead=1.2)):
        for case in range(600):
            b, n, m = int(rng.integers(1, 4)), int(rng.integers(1, 9)), int(rng.integers(0, 200))
            path, obstacles = _follower_row(rng, b, n, m, case)
            got = runtime.pursued_point(path, settings, obstacles, kernel='auto')
            want = runtime.pursued_point(path, settings, obstacles, kernel='numpy')
            assert got[0].dtype == want[0].dtype == np.float32, case
            assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1]), \
                (case, got, want)
    # a NaN path (an invalid row the pipeline zeroes first): both propagate it alike
    path, obstacles = _follower_row(rng, 1, 5, 40, 1)
    path[0, 2, 0] = np.nan
    got = runtime.pursued_point(path, FollowerSettings(), obstacles)
    want = runtime.pursued_point(path, FollowerSettings(), obstacles, kernel='numpy')
    assert np.array_equal(got[0], want[0], equal_nan=True)
    assert np.array_equal(got[1], want[1], equal_nan=True)


@needs_c
def test_pursued_point__other_dtypes_and_the_numpy_kernel_take_the_numpy_path(monkeypatch):
    from gnn_rl_nav.core import runtime
    from gnn_rl_nav.core.settings import FollowerSettings

    calls = []
    real = kernels._ckernels.pursue
    monkeypatch.setattr(kernels._ckernels, 'pursue', lambda *a: calls.append(1) or real(*a))
    rng = np.random.default_rng(5)
    path, (pts, mask, req) = _follower_row(rng, 2, 5, 30, 1)
    runtime.pursued_point(path, FollowerSettings(), (pts, mask, req))
    assert calls == [1]
    runtime.pursued_point(path, FollowerSettings(), (pts, mask, req), kernel='numpy')
    a = runtime.pursued_point(path.astype(np.float64), FollowerSettings(),
                              (pts.astype(np.float64), mask, req.astype(np.float64)))
    assert calls == [1] and a[0].dtype == np.float64  # float64: numpy's, as before
    with pytest.raises(ValueError, match='shapes'):
        kernels._ckernels.pursue(path, np.zeros(1, np.float32), pts, mask, req,
                                 np.zeros((2, 3), np.float32))



@pytest.mark.slow
@pytest.mark.parametrize('compiler', ['cc', 'false'])
def test_package_build__compiles_the_c_kernels_or_goes_on_without_them(tmp_path, compiler):
    """
    A wheel of the package holds the extension; with a compiler that fails it still builds.

    (``CC=false``: what a robot without gcc gets; the node then runs the numpy kernels.)
    """
    if compiler == 'cc' and shutil.which('cc') is None:
        pytest.skip('no C compiler here')
    from pathlib import Path
    import zipfile

    repo = Path(__file__).resolve().parents[1]
    src = tmp_path / 'src'
    shutil.copytree(repo, src, ignore=shutil.ignore_patterns(
        '.git', '.venv', 'build', 'install', 'log', 'out', 'runs', 'checkpoints', 'docs', 'bags',
        '*.egg-info', '__pycache__', '.pytest_cache', '.ruff_cache', '*.so', 'test'))
    env = {**os.environ, 'CC': shutil.which(compiler) or compiler}
    done = subprocess.run([sys.executable, '-m', 'pip', 'wheel', '-q', '--no-deps',
                           '--no-build-isolation', '-w', str(tmp_path / 'wheels'), str(src)],
                          capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stdout + done.stderr[-3000:]
    (wheel,) = (tmp_path / 'wheels').glob('gnn_rl_nav-*.whl')
    names = zipfile.ZipFile(wheel).namelist()
    built = [n for n in names if n.startswith('gnn_rl_nav/core/refine/_ckernels')
             and n.endswith('.so')]
    assert 'gnn_rl_nav/core/refine/kernels.py' in names
    assert bool(built) == (compiler == 'cc'), (built, done.stderr[-2000:])


# -- the APF's repulsion (core/runtime.py, C `repulsion`) --------------------------------------
@needs_c
def test_repulsion__the_c_kernel_gives_numpys_forces_bit_for_bit():
    from gnn_rl_nav.core import runtime

    rng = np.random.default_rng(43)
    for case in range(800):
        b, n, m = int(rng.integers(1, 4)), int(rng.integers(1, 9)), int(rng.integers(0, 260))
        path = np.cumsum(rng.normal(0.05, 0.15, (b, n, 2)), axis=1).astype(np.float32)
        pts = rng.uniform(-1.5, 1.5, (b, m, 2)).astype(np.float32)
        if case % 4 == 0 and m:
            pts[:, 0] = path[:, 0]  # a point on the path: d at its floor, the unit from 1e-9
        mask = rng.random((b, m)) < (0.0 if case % 17 == 0 else 0.8)
        k_rep = rng.uniform(0.0, 0.01, b).astype(np.float32)
        margin = None if case % 3 == 0 else rng.uniform(0, 0.2, (b, m)).astype(np.float32)
        moved = None if case % 2 else rng.normal(0, 0.05, (b, n, m, 2)).astype(np.float32)
        r_safe = float(rng.uniform(0.2, 1.0))
        got = runtime.repulsion(path, pts, mask, k_rep, r_safe, margin, moved=moved)
        want = runtime.repulsion(path, pts, mask, k_rep, r_safe, margin, moved=moved,
                                 kernel='numpy')
        assert got.dtype == want.dtype == np.float32
        assert np.array_equal(got, want), (case, np.abs(got - want).max())
    # float64 rows (a caller's own): numpy's path, float64 out
    out = runtime.repulsion(path.astype(np.float64), pts.astype(np.float64), mask,
                            k_rep.astype(np.float64), 0.5)
    assert out.dtype == np.float64
    with pytest.raises(ValueError, match='shapes'):
        kernels._ckernels.repulsion(path, pts, mask, np.zeros(b + 1, np.float32), None, None,
                                    0.5, 0.02, np.zeros(path.shape, np.float32))


# -- the scan's policy bins (core/observation.py adapt_scan, C `bin_scan`) ---------------------
@needs_c
def test_adapt_scan__the_c_kernel_gives_numpys_beams_bit_for_bit():
    from gnn_rl_nav.core.observation import adapt_scan, ObservationSpec

    rng = np.random.default_rng(47)
    specs = [ObservationSpec(), ObservationSpec(beams=90, range_min=0.05, range_max=3.5)]
    mounts = [(0.0, 0.0, 0.0), (-0.032, 0.0, 0.0), (-0.064, 0.01, 0.3)]
    for case in range(600):
        spec = specs[case % 2]
        size = int(rng.choice([1, 7, 90, 181, 228, 360, 720, 1147]))  # coarse to fine sensors
        inc = (-1.0 if case % 5 == 0 else 1.0) * 2.0 * np.pi / size
        angle_min = float(rng.uniform(-np.pi, np.pi)) if case % 3 else 0.0
        r = rng.uniform(0.0, 5.0, size)
        odd = rng.random(size)
        r[odd < 0.1] = 0.0  # LDS-01's no-return
        r[(odd >= 0.1) & (odd < 0.15)] = np.nan  # LDS-02's
        r[(odd >= 0.15) & (odd < 0.2)] = np.inf  # Gazebo's, RPLIDAR's
        r[(odd >= 0.2) & (odd < 0.25)] = spec.range_max  # on the clip
        if case % 7 == 0:
            r[rng.random(size) < 0.5] = 0.11  # below range_min: no return
        ranges = r.astype(np.float32) if case % 2 else r
        mount = mounts[case % 3]
        args = (ranges, angle_min, inc, 0.12, 3.5 if case % 4 else 8.0, spec)
        got = adapt_scan(*args, mount=mount)
        want = adapt_scan(*args, mount=mount, kernel='numpy')
        assert got.dtype == want.dtype == np.float32 and got.shape == (spec.beams,)
        assert np.array_equal(got, want), (case, size, mount)
    bad = np.full(360, 1.0)
    bad[[3, 9]] = -0.5
    for kernel in ('auto', 'numpy'):
        with pytest.raises(ValueError, match='2 negative ranges'):
            adapt_scan(bad, 0.0, 2 * np.pi / 360, 0.12, 3.5, kernel=kernel)
    with pytest.raises(ValueError, match='kernel'):
        adapt_scan(bad, 0.0, 2 * np.pi / 360, 0.12, 3.5, kernel='c')
    with pytest.raises(ValueError, match='outside'):
        kernels._ckernels.bin_scan(np.ones(3), np.array([0, 1, 180]), np.zeros(180, np.float32),
                                   0.1, 3.5, 0.1, 3.5, True)


# -- the APF's obstacle velocities (core/runtime.py, C `obstacle_velocities`) ------------------
@needs_c
def test_obstacle_velocities__the_c_kernel_gives_numpys_velocities_bit_for_bit():
    from gnn_rl_nav.core import runtime

    rng = np.random.default_rng(53)
    for case in range(800):
        b, s, k = int(rng.integers(1, 4)), int(rng.integers(0, 200)), int(rng.integers(0, 8))
        pts = rng.uniform(-3.0, 3.0, (b, s + k, 2)).astype(np.float32)
        nbr = np.concatenate((rng.uniform(-3.0, 3.0, (b, k, 2)),
                              rng.normal(0.0, 0.3, (b, k, 2))), -1).astype(np.float32)
        if k and s and case % 3 == 0:  # returns on the neighbours' bodies, ties between two
            pts[:, :min(s, 40)] = nbr[:, :1, :2] + rng.uniform(-0.2, 0.2, (b, min(s, 40), 2))
            if k > 1:
                nbr[:, 1, :2] = nbr[:, 0, :2]
        if k and case % 5 == 0:
            nbr[:, 0, 2:] = [3.0, -4.0]  # over the speed cap
        pts[:, s:] = nbr[..., :2]
        mask = rng.random((b, s + k)) < 0.9
        nbr_mask = rng.random((b, k)) < (0.0 if case % 11 == 0 else 0.7)
        radius = float(rng.uniform(0.05, 0.3))
        got = runtime.obstacle_velocities(pts, mask, nbr, nbr_mask, radius)
        want = runtime.obstacle_velocities(pts, mask, nbr, nbr_mask, radius, kernel='numpy')
        assert got.dtype == want.dtype == np.float32 and got.shape == want.shape
        assert np.array_equal(got, want), (case, np.abs(got - want).max())
    with pytest.raises(ValueError, match='shapes'):
        kernels._ckernels.obstacle_velocities(pts, mask, nbr, nbr_mask[:, :0] if k else
                                              np.ones((b, 1), bool), 0.3, 0.2,
                                              np.zeros(pts.shape, np.float32))
