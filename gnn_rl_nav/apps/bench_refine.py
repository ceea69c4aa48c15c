"""
Latency, success and cost of the refinement backends (``core/refine/``) where it is active.

A case: the robot at the origin among random discs (radius 0.05-0.4 m) and, half of the time, a
long wall 0.3-1.0 m to one side; a 180-beam scan (range 3.5 m) of that world, plus
``neighbours`` other robots (discs of radius R_s, seen by the scan and passed as points with
margin R_s, 30 % of them placed next to the path); the reference path is 5 polar steps (0.15-0.25
m, turns N(0, 0.25) rad). One disc is placed next to the path with its surface -0.08..0.18 m
from it, so the reference grazes (or, about a third of the time, crosses) an obstacle. Only
cases whose reference violates the required clearance are kept: refinement is active in all of
them.

Rows (``run``): ``refine-sqp``, ``refine-sqp-numpy``, ``refine-ipopt`` and ``refine-dual``, one
robot per call (each backend built once and kept, as the navigator keeps its own;
``refine-sqp`` runs the C kernels where they were built, the row says which in ``kernels``,
``refine-sqp-numpy`` the same backend on its numpy kernels: the same answers, bit for bit, so
the two rows differ only in time); ``refine-dual-batch1000``: the dual
backend on 1,000 such robots in one call (ms per call). A single-robot row's ``p50_ms`` /
``p99_ms`` time the numpy entry the navigator node calls (``refiner.refine``, one call per case);
``batch_entry_p50_ms`` / ``batch_entry_p99_ms`` the torch entry the simulator calls with a
batch of that one row (``refine_batch``: the conversions to and from tensors added; the rows
before 2026-12-24 timed only this one). Its outcomes and costs are the batch entry's (the same
solver on the same row).

Every single-robot row also says what its answers cost against a converged reference:
``cost_excess_*``, the relative excess ``cost / cost_ref - 1`` of ``||Q - Q_ref||^2`` over the
cases both solved, where the reference is the ``ipopt`` backend with ``max_iter`` 200 (the same
verified start and verification, uncapped) and ``worse_share``, the share of those cases whose
cost exceeds the reference's by more than 1 %. ``used``: how many answers came from the solver,
the start, a back-off, or failed (``last_stats['used']`` of the backend).

Do not tune on seed 0 (the benchmark's own cases): develop on other seeds.
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch

from gnn_rl_nav.core.geometry import polar_to_path
from gnn_rl_nav.core.refine import (
    constraint_clearance,
    make_refiner,
    refine,
    REFINE_SOLVED,
    RefineSettings,
    SqpSettings,
)
from gnn_rl_nav.core.robot import BURGER

BEAMS = 180
RANGE_MAX = 3.5  # [m]
R_S = BURGER.radius  # [m] robot radius


def _scan(discs: np.ndarray, walls: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """
    Robot-frame points of a 180-beam scan from the origin: (P, 2) [m], no-returns dropped.

    :param discs: (D, 3) centre x, y and radius [m].
    :param walls: segments (a, b), each (2,) [m].
    """
    ang = 2.0 * math.pi * np.arange(BEAMS) / BEAMS
    ray = np.stack((np.cos(ang), np.sin(ang)), 1)  # (K, 2)
    rng_ = np.full(BEAMS, np.inf)
    if len(discs):
        c, rad = discs[:, :2], discs[:, 2]
        dc = ray @ c.T  # (K, D)
        disc = dc**2 - (c**2).sum(1)[None] + rad[None] ** 2
        t = dc - np.sqrt(np.maximum(disc, 0.0))
        rng_ = np.minimum(rng_, np.where((disc >= 0.0) & (t > 0.0), t, np.inf).min(1))
    for a, b in walls:
        e = b - a
        den = ray[:, 0] * e[1] - ray[:, 1] * e[0]
        safe = np.where(np.abs(den) > 1e-12, den, 1.0)
        t = (a[0] * e[1] - a[1] * e[0]) / safe
        s = (a[0] * ray[:, 1] - a[1] * ray[:, 0]) / safe
        hit = (np.abs(den) > 1e-12) & (t > 0.0) & (s >= 0.0) & (s <= 1.0)
        rng_ = np.minimum(rng_, np.where(hit, t, np.inf))
    keep = rng_ < RANGE_MAX
    return rng_[keep, None] * ray[keep]


def _case(rng: np.random.Generator, neighbours: int, d_safe: float):
    """One active case: (path (5, 2), points (P, 2), margin (P,)), or None if rejected."""
    rho = rng.uniform(0.15, 0.25, 5)
    phi = np.clip(rng.normal(0.0, 0.25, 5), -0.6, 0.6)
    path = polar_to_path(torch.tensor(rho), torch.tensor(phi)).numpy()
    seg = rng.integers(1, 5)
    base = path[seg - 1] + rng.uniform() * (path[seg] - path[seg - 1])
    tan = (path[seg] - path[seg - 1]) / np.linalg.norm(path[seg] - path[seg - 1])
    nrm = np.array([-tan[1], tan[0]]) * rng.choice([-1.0, 1.0])
    rad = rng.uniform(0.05, 0.4)
    discs = [[*(base + nrm * (rng.uniform(-0.08, 0.18) + rad)), rad]]
    for _ in range(rng.integers(2, 8)):
        ang, dist = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(0.4, 3.0)
        discs.append([dist * math.cos(ang), dist * math.sin(ang), rng.uniform(0.05, 0.4)])
    others = []
    for _ in range(neighbours):
        if rng.uniform() < 0.3:
            others.append(path[rng.integers(1, 5)] + rng.uniform(-0.3, 0.3, 2))
        else:
            ang, dist = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(0.3, 2.5)
            others.append([dist * math.cos(ang), dist * math.sin(ang)])
    others = np.array(others, dtype=float).reshape(-1, 2)
    walls = []
    if rng.uniform() < 0.5:
        off = rng.uniform(0.3, 1.0) * rng.choice([-1.0, 1.0])  # [m] to the side
        th, half = rng.uniform(-0.4, 0.4), 6.0  # [rad] direction, [m] half length
        d = np.array([math.cos(th), math.sin(th)])
        walls.append((np.array([0.0, off]) - half * d, np.array([0.0, off]) + half * d))
    bodies = np.concatenate((np.array(discs), np.c_[others, np.full(len(others), R_S)]))
    if np.min(np.linalg.norm(bodies[:, :2], axis=1) - bodies[:, 2]) < R_S + 0.03:
        return None  # the robot would be in collision
    for a, b in walls:
        e = b - a
        if abs(e[0] * a[1] - e[1] * a[0]) / np.linalg.norm(e) < R_S + 0.03:
            return None
    if len(others) > 1:
        gap = np.linalg.norm(others[:, None] - others[None], axis=-1) + 9.0 * np.eye(len(others))
        if gap.min() < 2.0 * R_S:
            return None
    scan = _scan(bodies, walls)
    points = np.concatenate((scan, others))
    margin = np.concatenate((np.zeros(len(scan)), np.full(len(others), R_S)))
    return path, points, margin


def make_cases(samples: int, neighbours: int = 0, seed: int = 0, d_safe: float = 0.2):
    """
    Draw ``samples`` active cases, padded into tensors.

    :return: path (S, 5, 2), points (S, M, 2), mask (S, M), margin (S, M), float64 [m].
    """
    rng = np.random.default_rng(seed)
    cases = []
    while len(cases) < samples:
        case = _case(rng, neighbours, d_safe)
        if case is None:
            continue
        path, points, margin = (torch.tensor(x)[None] for x in case)
        mask = torch.ones(points.shape[:2], dtype=torch.bool)
        if float(constraint_clearance(path, points, mask, margin, d_safe)) < -1e-3:
            cases.append(case)
    width = max(len(c[1]) for c in cases)
    path = torch.tensor(np.stack([c[0] for c in cases]))
    points = torch.full((samples, width, 2), 0.0, dtype=torch.float64)
    mask = torch.zeros(samples, width, dtype=torch.bool)
    margin = torch.zeros(samples, width, dtype=torch.float64)
    for i, (_, pts, marg) in enumerate(cases):
        points[i, :len(pts)] = torch.from_numpy(pts)
        mask[i, :len(pts)] = True
        margin[i, :len(pts)] = torch.from_numpy(marg)
    return path, points, mask, margin


def _row(method: str, neighbours: int, times_s: list[float], **extra) -> dict:
    ms = np.asarray(times_s) * 1e3
    row = {'method': method, 'neighbours': neighbours, 'p50_ms': float(np.percentile(ms, 50)),
           'p99_ms': float(np.percentile(ms, 99)), 'samples': len(ms)}
    row.update(extra)
    return row


def run(samples: int = 500, seed: int = 0, neighbours: tuple[int, ...] = (0,),
        batch: int = 1000, batch_calls: int = 10, threads: int | None = None) -> list[dict]:
    """
    Measure the refinement latency (see the module docstring).

    :param samples: cases per single-robot row.
    :param seed: seed of the case generator.
    :param neighbours: neighbour counts, one pair of single-robot rows each.
    :param batch: robots in the batched dual call.
    :param batch_calls: timed calls of the batched row (after one warm-up call).
    :param threads: torch intra-op threads during the run (default: leave as set). On a busy
        machine 1 thread can be far faster than several that wait for each other.
    :return: rows ``{'method', 'neighbours', 'p50_ms', 'p99_ms', 'samples', 'solved_share',
        'torch_threads'}``; the batch row also has ``'robots'``.
    """
    before = torch.get_num_threads()
    if threads is not None:
        torch.set_num_threads(threads)
    try:
        return _run(samples, seed, neighbours, batch, batch_calls)
    finally:
        torch.set_num_threads(before)


SINGLE_BACKENDS = ('sqp', 'sqp-numpy', 'ipopt', 'dual')
REFERENCE_MAX_ITER = 200  # Ipopt iterations of the cost reference


def reference_costs(path, points, mask, margin) -> np.ndarray:
    """(S,) cost ``||Q - Q_ref||^2`` of the converged reference (NaN where it failed) [m^2]."""
    from gnn_rl_nav.core.refine import IpoptSettings

    ref = make_refiner('ipopt', settings=IpoptSettings(max_iter=REFERENCE_MAX_ITER))
    res = ref.refine_batch(path, points, mask, margin)
    cost = ((res.path - path) ** 2).sum((-2, -1)).numpy()
    return np.where(res.status.numpy() == REFINE_SOLVED, cost, np.nan)


def single_rows(path, points, mask, margin, backends=SINGLE_BACKENDS, neighbours: int = 0,
                ref_cost: np.ndarray | None = None) -> list[dict]:
    """One row per backend: latency, solved share, outcomes and cost against ``ref_cost``."""
    rows = []
    samples = path.shape[0]
    for backend in backends:
        refiner = make_refiner('sqp', settings=SqpSettings(kernel='numpy')) \
            if backend == 'sqp-numpy' else make_refiner(backend)  # (sqp on its numpy kernels)
        refiner.refine_batch(path[:1], points[:1], mask[:1], margin[:1])  # build, warm
        times, batch_times, solved, used, cost = [], [], 0, {}, np.full(samples, np.nan)
        for i in range(samples):
            real = mask[i].numpy()
            row = (path[i].numpy(), points[i].numpy()[real], margin[i].numpy()[real])
            t0 = time.perf_counter()
            refiner.refine(*row)  # the node's call (numpy)
            times.append(time.perf_counter() - t0)
            args = (path[i:i + 1], points[i:i + 1], mask[i:i + 1], margin[i:i + 1])
            t0 = time.perf_counter()
            res = refiner.refine_batch(*args)  # the simulator's (torch, a batch of one row)
            batch_times.append(time.perf_counter() - t0)
            ok = int(res.status[0] == REFINE_SOLVED)
            solved += ok
            what = refiner.last_stats.get('used', 'solved' if ok else 'failed')
            used[what] = used.get(what, 0) + 1
            if ok:
                cost[i] = float(((res.path[0] - path[i]) ** 2).sum())
        batch_ms = np.asarray(batch_times) * 1e3
        extra = {'solved_share': solved / samples, 'used': used,
                 'kernels': getattr(getattr(refiner, 'kernels', None), 'name', None),
                 'torch_threads': torch.get_num_threads(),
                 'batch_entry_p50_ms': float(np.percentile(batch_ms, 50)),
                 'batch_entry_p99_ms': float(np.percentile(batch_ms, 99))}
        if ref_cost is not None:
            both = np.isfinite(cost) & np.isfinite(ref_cost)
            excess = cost[both] / np.maximum(ref_cost[both], 1e-12) - 1.0
            extra.update(
                cost_compared=int(both.sum()),
                cost_excess_p50=float(np.percentile(excess, 50)) if both.any() else None,
                cost_excess_p90=float(np.percentile(excess, 90)) if both.any() else None,
                worse_share=float((excess > 0.01).mean()) if both.any() else None,
                reference_solved_share=float(np.isfinite(ref_cost).mean()))
        rows.append(_row(f'refine-{backend}', neighbours, times, **extra))
    return rows


def _run(samples: int, seed: int, neighbours: tuple[int, ...], batch: int,
         batch_calls: int, backends=SINGLE_BACKENDS, reference: bool = True) -> list[dict]:
    settings = RefineSettings()
    threads = torch.get_num_threads()
    rows = []
    for k in neighbours:
        path, points, mask, margin = make_cases(samples, k, seed)
        ref_cost = reference_costs(path, points, mask, margin) if reference else None
        rows += single_rows(path, points, mask, margin, backends, k, ref_cost)
    if batch <= 0:
        return rows
    path, points, mask, margin = make_cases(min(samples, batch), neighbours[0], seed + 1)
    reps = -(-batch // path.shape[0])
    big = [x.repeat((reps,) + (1,) * (x.dim() - 1))[:batch] for x in (path, points, mask, margin)]
    big = [x.float() if x.is_floating_point() else x for x in big]
    refine(*big, settings=settings, backend='dual')
    times = []
    for _ in range(batch_calls):
        t0 = time.perf_counter()
        res = refine(*big, settings=settings, backend='dual')
        times.append(time.perf_counter() - t0)
    rows.append(_row(f'refine-dual-batch{batch}', neighbours[0], times,
                     solved_share=float((res.status == REFINE_SOLVED).float().mean()),
                     torch_threads=threads, robots=batch))
    return rows


def main(argv=None) -> None:
    """``python -m gnn_rl_nav.apps.bench_refine [--seed S] [--samples N] [--neighbours K ...]``."""
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--samples', type=int, default=500)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--neighbours', type=int, nargs='+', default=[0])
    parser.add_argument('--backends', nargs='+', default=list(SINGLE_BACKENDS))
    parser.add_argument('--batch', type=int, default=1000, help='0: no batched dual row')
    parser.add_argument('--threads', type=int, default=None)
    args = parser.parse_args(argv)
    before = torch.get_num_threads()
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    try:
        for r in _run(args.samples, args.seed, tuple(args.neighbours), args.batch, 10,
                      tuple(args.backends)):
            print(r, flush=True)
    finally:
        torch.set_num_threads(before)


if __name__ == '__main__':
    main()
