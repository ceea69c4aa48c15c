"""
``gnn-rl-nav eval``: one method on one of the paper's protocols, all episodes batched.

Every episode is one world of a :class:`~gnn_rl_nav.sim.fleet.FleetEnv` (``auto_reset`` off);
the worlds of a batch (all episodes, or chunks of ``--batch`` worlds) step together until every
robot reached, collided or timed out (each scenario's ``max_steps`` bounds the episode). The
episodes depend only on (scenario, robots, episodes, seed): they are sampled at once and then
split into chunks, so ``--batch`` changes the speed, never the result.

Realism (:mod:`gnn_rl_nav.sim.realism`): ``--realism ideal`` is the paper's synchronous world;
``--realism tb3`` (the CLI's default: what our users' fleets see) adds 5 Hz scans, asynchronous
ticks, late and lossy neighbour states, odometry drift, LiDAR noise and command latency; any
knob can be overridden (``--scan-hz 10``...). Every method runs under the same realism: the
pipeline variants and APF see the env's observations, ORCA its own view of the neighbours (see
:mod:`gnn_rl_nav.eval.baselines`). The JSON says which (``realism``) and how many episodes had
distinct start/goal layouts (``distinct_episodes``).

Beyond the paper's metrics (:mod:`gnn_rl_nav.eval.metrics`) every run reports, for the arena:
``time_to_goal_ratio`` (time to the goal over the straight line at full speed, successful
robots; ``robot_time_ratios``: the same per episode and robot, ``None`` where the robot did not
reach its goal, so that two methods can be compared on the robots both brought in),
``angular_roughness`` (mean change of the angular velocity between consecutive 0.1 s
samples while moving [rad/s]), ``closest_robot_m`` / ``closest_obstacle_m`` (per episode the
smallest surface gap to another robot / to a static obstacle or wall, averaged over the
episodes [m]) and ``near_miss_share`` (robots that came closer than ``d_safe`` (0.2 m, surface to
surface) to a robot or an obstacle without colliding).

Methods: the three pipeline variants of :mod:`gnn_rl_nav.core.navigator` (``gnn-rl``,
``gnn-rl-apf``, ``gnn-rl-apf-lagrangian``; a policy file from ``--policy`` or the shipped
default) and the baselines ``orca`` and ``apf`` of :mod:`gnn_rl_nav.eval.baselines`.

Decision time: every controller call decides for all active robots of a batch at once, so the
per-robot time is the call's wall-clock time divided by the active robots of that call
(``decision_ms_basis: batched-per-robot`` in the JSON: amortised over the batch, far below the
latency of one robot alone, which ``gnn-rl-nav bench latency`` measures). One sample per call;
p50 and p99 are over the calls.

Around this module: :mod:`gnn_rl_nav.eval.output` formats and saves a result (the table, the
JSON), :mod:`gnn_rl_nav.eval.trace` holds an episode's :class:`EpisodeTrace` for the figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import importlib.util
import math
from pathlib import Path
import sys
import time

import numpy as np
import torch

from gnn_rl_nav.core.navigator import DEFAULT_REFINE_SOLVER, REFINE_SOLVERS
from gnn_rl_nav.core.robot import BURGER
from gnn_rl_nav.eval.baselines import BASELINES, make_baseline
from gnn_rl_nav.eval.metrics import compute_metrics
from gnn_rl_nav.eval.output import format_table, save_json
from gnn_rl_nav.eval.trace import EpisodeTrace
from gnn_rl_nav.sim.realism import KNOBS, load_realism, profile_label, PROFILES, RealismSettings
from gnn_rl_nav.sim.scenarios import make_scenario, SCENARIOS
from gnn_rl_nav.sim.world import ACTIVE, COLLIDED, REACHED

NEAR_MISS_M = 0.2  # [m] d_safe of the navigator (config/navigator.yaml), surface to surface

ALL_METHODS = ('gnn-rl', 'gnn-rl-apf', 'gnn-rl-apf-lagrangian', *BASELINES)
PIPELINE_METHODS = ALL_METHODS[:3]


class UsageError(ValueError):
    """A user mistake on the command line (a ValueError: the CLI prints one line, exit 2)."""


class NavigatorController:
    """A pipeline variant (:class:`~gnn_rl_nav.core.navigator.Navigator`) on a FleetEnv."""

    decision_ms_basis = 'batched-per-robot'

    def __init__(self, navigator) -> None:
        self.navigator = navigator
        self.name = navigator.settings.method
        self.refine_failed = 0  # decisions with a failed refinement (robot stopped)
        self.decisions = 0
        self.detours = None  # the robots' detour state (core/detour.py), one row per robot
        self.detours_started = 0

    def reset(self, env) -> None:
        """Start fresh detour state for new worlds (the pipeline itself is memoryless)."""
        if self.detours is not None:
            self.detours_started += self.detours.detours
        self.detours = None
        s = self.navigator.settings
        if s.detour:
            from gnn_rl_nav.core.detour import Detours, DetourSettings

            self.detours = Detours(env.rows, DetourSettings(robot_radius=s.robot_radius),
                                   self.navigator.policy.config.obs)

    def detour(self, env, obs, idx: torch.Tensor):
        """Replace the goal of the detouring robots by their carrot (robot frame)."""
        from gnn_rl_nav.core.runtime import world_to_robot

        w = env.world
        b, n = w.batch, w.num_robots
        rows = idx.numpy()
        pose = env.belief_pose().reshape(b * n, 3)[idx].double().numpy()
        goal = w.goal.reshape(b * n, 2)[idx].double().numpy()
        now = env.time_s()[:, None].expand(b, n).reshape(-1)[idx].double().numpy()
        pos, _, valid = env.neighbour_view()
        others = pos.reshape(b * n, n, 2)[idx].double().numpy()
        mask = valid.reshape(b * n, n)[idx].numpy()
        scan = obs.scan[:, -1].double().numpy()
        vel = w.vel.reshape(b * n, 2)[idx].double().numpy()
        age = None
        if not env.ideal:  # the newest frame's scan was taken this long ago [s]
            age = (env.time_s()[:, None] - env.stack_time[..., -1]).reshape(-1)[idx]
            age = age.double().numpy()
        target, active = self.detours.goals(rows, now, pose, scan, goal, others, mask, vel, age)
        if not active.any():
            return obs
        rel = world_to_robot(target[:, None], pose)[:, 0]
        goal_rel = obs.goal.clone()
        sel = torch.from_numpy(active)
        goal_rel[sel] = torch.from_numpy(rel[active]).to(goal_rel.dtype)
        return dataclasses.replace(obs, goal=goal_rel)

    def act(self, env) -> tuple[torch.Tensor, float, int]:
        """
        Decide for every active robot.

        :return: (B*N, 2) commands, the wall-clock time of ``Navigator.act`` [ms] and the
            number of active robots it decided for.
        """
        from gnn_rl_nav.core.navigator import REFINE_FAILED_STOP

        obs, idx, rows = env.observe_active()
        cmd = torch.zeros((rows, 2), dtype=env.world.dtype)
        if idx.numel() == 0:
            return cmd, 0.0, 0
        t0 = time.perf_counter()
        if self.detours is not None:
            obs = self.detour(env, obs, idx)
        decision = self.navigator.act(obs)
        elapsed = (time.perf_counter() - t0) * 1e3
        cmd[idx] = decision.cmd.to(cmd.dtype)
        self.refine_failed += int((decision.status == REFINE_FAILED_STOP).sum())
        self.decisions += int(idx.numel())
        return cmd, elapsed, int(idx.numel())


# ---------------------------------------------------------------------------- validation
def _check_count(name: str, value, minimum: int = 1) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise UsageError(f'{name} must be an integer >= {minimum}, got {value!r}')
    return value


def check_method(method: str) -> None:
    """Refuse a method that is not one of :data:`ALL_METHODS` (UsageError)."""
    if method not in ALL_METHODS:
        raise UsageError(f'unknown method {method!r}; choose one of: {", ".join(ALL_METHODS)}')


def check_scenario(scenario: str) -> None:
    """Refuse a scenario that is not one of the named ones (UsageError)."""
    if scenario not in SCENARIOS:
        raise UsageError(
            f'unknown scenario {scenario!r}; choose one of: {", ".join(SCENARIOS)}')


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, 'rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            h.update(block)
    return h.hexdigest()


def repo_relative(path: str | Path | None) -> str | None:
    """Return a path inside the source tree as a relative POSIX path (for committed reports)."""
    if path is None:
        return None
    from gnn_rl_nav.resources import SOURCE_ROOT

    full = Path(path).resolve()
    try:
        return full.relative_to(SOURCE_ROOT.resolve()).as_posix()
    except ValueError:
        return str(path)


def resolve_policy(method: str, policy: str | Path | None) -> Path | None:
    """
    Find the policy file a method will use (None for the baselines).

    :raises FileNotFoundError: no ``policy`` given and no shipped default yet.
    :raises UsageError: a policy given for a baseline.
    """
    from gnn_rl_nav.core.navigator import default_policy_file
    from gnn_rl_nav.resources import policy_path

    if method in BASELINES:
        if policy is not None:
            raise UsageError(f'method {method!r} is a baseline and takes no --policy')
        return None
    if policy is not None:
        path = Path(policy)
        if not path.is_file():
            raise FileNotFoundError(f'policy file {path} does not exist')
        return path
    name = default_policy_file(method)
    try:
        return policy_path(name)
    except FileNotFoundError:
        raise FileNotFoundError(
            f'no shipped policy {name} for method {method!r} yet; pass one with --policy'
        ) from None


# Result fields of the navigator's defaults that a pipeline row ran with (core/detour.py, the
# APF's clockwise term, goal factor and prediction, the follower's longer lookahead and creep
# guard): the arena's and reproduce's row caches compare them.
PIPELINE_DEFAULT_FIELDS = ('detour', 'apf_tangential', 'apf_goal_radius', 'apf_predict_s',
                           'max_lookahead', 'guard_horizon')


def pipeline_defaults(policy_file, method: str = 'gnn-rl-apf-lagrangian') -> dict:
    """
    Default navigator fields a row of ``method`` with ``policy_file`` runs with.

    All None for a baseline (no policy file); ``max_lookahead`` and ``guard_horizon`` None for
    the variants without the refinement (they do not apply to them).
    """
    from gnn_rl_nav.core.settings import METHODS, NavigatorSettings

    defaults = NavigatorSettings(method=method if method in METHODS else METHODS[-1])
    return {k: getattr(defaults, k) if policy_file else None for k in PIPELINE_DEFAULT_FIELDS}


def load_navigator(method: str, path: Path, refine_solver: str, overrides: dict | None = None):
    """
    Load a policy file and build the pipeline.

    :param overrides: other :class:`NavigatorSettings` fields (e.g. ``apf_tangential``).

    :raises UsageError: unreadable or mismatched file, or a policy trained for another
        method (its ``meta['method']``: ``gnn-rl`` policies drive ``gnn-rl``, ``gnn-rl-apf``
        policies the two APF variants).
    """
    from gnn_rl_nav.core.navigator import default_policy_file, Navigator, NavigatorSettings
    from gnn_rl_nav.core.policy import GnnPolicy, PolicyFileError

    try:
        policy = GnnPolicy.load(path)
    except PolicyFileError as exc:
        raise UsageError(str(exc)) from None
    trained = getattr(policy, 'meta', {}).get('method')
    expected = default_policy_file(method).removesuffix('.pt')
    if trained is not None and trained != expected:
        raise UsageError(
            f'policy file {path} was trained for method {trained!r}, but method {method!r} '
            f'needs a {expected!r} policy')
    try:
        settings = NavigatorSettings(method=method, refine_solver=refine_solver,
                                     **(overrides or {}))
    except (TypeError, ValueError) as exc:
        raise UsageError(f'navigator settings {overrides}: {exc}') from None
    return Navigator(policy, settings), policy


# ---------------------------------------------------------------------------- running
def _trace(world, start, positions, b: int, index: int, scenario: str, method: str,
           per_sample: int = 1):
    steps = -(-int(world.steps[b]) // per_sample)  # samples of this world's episode
    return EpisodeTrace(
        scenario=scenario,
        method=method,
        robots=world.num_robots,
        episode=index,
        map_size=world.map_size[b].double().numpy(),
        circles=world.circles[b][world.circle_mask[b]].double().numpy(),
        boxes=world.boxes[b][world.box_mask[b]].double().numpy(),
        start=start[b].double().numpy(),
        goal=world.goal[b].double().numpy(),
        positions=positions[: steps + 1, b].copy(),
        status=world.status[b].numpy().copy(),
        goal_tolerance=world.goal_tolerance,
        robot_radius=world.robot.radius,
    )


def run_eval(
    scenario: str,
    robots: int,
    method: str,
    episodes: int,
    seed: int,
    policy: str | Path | None = None,
    batch: int | None = None,
    refine_solver: str = DEFAULT_REFINE_SOLVER,
    progress: bool = True,
    record_trajectories: bool = False,
    threads: int | None = 1,
    max_steps: int | None = None,
    realism: str | RealismSettings = 'ideal',
    scenario_overrides: dict | None = None,
    navigator_overrides: dict | None = None,
) -> dict:
    """
    Evaluate one method on one scenario.

    :param scenario: one of :data:`gnn_rl_nav.sim.scenarios.SCENARIOS`.
    :param robots: robots per world N.
    :param method: one of :data:`ALL_METHODS`.
    :param episodes: number of episodes (worlds), >= 1.
    :param seed: scenario seed (the same seed gives the same episodes).
    :param policy: policy file for the pipeline variants (None: the shipped default).
    :param batch: worlds stepped together (None: all episodes at once).
    :param refine_solver: one of ``REFINE_SOLVERS`` (sqp, ipopt, dual), for
        ``gnn-rl-apf-lagrangian``.
    :param progress: show a tqdm bar (robots finished out of episodes x N) on stderr.
    :param record_trajectories: keep every episode's trajectories under ``'trajectories'``
        (a list of :class:`EpisodeTrace`, sampled every 0.1 s; left out of the JSON); an int
        keeps the first that many episodes only.
    :param threads: torch intra-op threads while running (restored after; None: leave as is).
    :param max_steps: episode length limit instead of the scenario's (quick runs only).
    :param realism: a profile name of :data:`gnn_rl_nav.sim.realism.PROFILES` or settings.
    :param scenario_overrides: scenario YAML keys to replace (see ``make_scenario``).
    :param navigator_overrides: :class:`NavigatorSettings` fields other than the defaults, for
        the pipeline variants (e.g. ``{'apf_tangential': 0.6}``); written into the result.
    :return: the settings, the metrics of :func:`gnn_rl_nav.eval.metrics.compute_metrics`
        and bookkeeping (``robot_steps``, ``wall_s``, ``decision_ms_basis``...).
    :raises UsageError: unknown scenario or method, bad count, unusable policy, too many robots
        for the map (ValueError from the scenario generator).
    :raises FileNotFoundError: missing policy file.
    """
    from gnn_rl_nav.sim.fleet import FleetEnv

    check_scenario(scenario)
    check_method(method)
    _check_count('robots', robots)
    _check_count('episodes', episodes)
    if batch is not None:
        _check_count('batch', batch)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise UsageError(f'seed must be an integer >= 0, got {seed!r}')
    if max_steps is not None:
        _check_count('max_steps', max_steps)
    if refine_solver not in REFINE_SOLVERS:
        raise UsageError(
            f'unknown refine solver {refine_solver!r}; choose one of: {", ".join(REFINE_SOLVERS)}')
    lagrangian = method == 'gnn-rl-apf-lagrangian'
    if lagrangian and importlib.util.find_spec('gnn_rl_nav.core.refine') is None:
        raise UsageError('method gnn-rl-apf-lagrangian needs gnn_rl_nav.core.refine, which is '
                         'not installed in this checkout')
    policy_file = resolve_policy(method, policy)
    spec = None
    policy_meta: dict = {}
    if method in BASELINES:
        controller = make_baseline(method, seed)
    else:
        navigator, net = load_navigator(method, policy_file, refine_solver, navigator_overrides)
        controller = NavigatorController(navigator)
        spec = net.config.obs
        policy_meta = dict(getattr(net, 'meta', {}) or {})
    settings = load_realism(realism) if isinstance(realism, (str, RealismSettings)) else None
    if settings is None:
        raise UsageError(f'realism must be a profile name or RealismSettings, got {realism!r}')
    overrides = dict(scenario_overrides or {})
    if max_steps is not None:
        overrides['max_steps'] = max_steps
    all_worlds = make_scenario(scenario, episodes, robots, seed, **overrides)
    layouts = torch.cat((all_worlds.start[..., :2], all_worlds.goal), -1).double()
    distinct = len({tuple(v) for v in (layouts * 1e4).round().reshape(episodes, -1).tolist()})
    chunk = batch or episodes
    keep = (episodes if record_trajectories is True else int(record_trajectories or 0))

    previous_threads = torch.get_num_threads()
    if threads is not None:
        torch.set_num_threads(threads)
    from tqdm import tqdm

    bar = tqdm(total=episodes * robots, desc=f'{method} {scenario} N={robots}', unit='robot',
               disable=not progress, dynamic_ncols=True, file=sys.stderr, mininterval=0.5)
    parts: dict[str, list[torch.Tensor]] = {k: [] for k in (
        'status', 'path_length', 'steps_to_finish', 'start', 'goal', 'gap_robot', 'gap_obst')}
    rough_sum, rough_count = 0.0, 0
    decision_ms: list[float] = []
    traces: list[EpisodeTrace] = []
    robot_steps = 0
    t_start = time.perf_counter()
    try:
        with torch.inference_mode():
            for first in range(0, episodes, chunk):
                part = all_worlds.select(slice(first, min(first + chunk, episodes)))
                env = FleetEnv(lambda worlds, _seed, sc=part: sc, part.batch, spec=spec,
                               seed=seed, auto_reset=False, realism=settings)
                world = env.world
                spc = env.steps_per_control if not env.ideal else 1
                start = world.pose.clone()
                controller.reset(env)
                tracked = max(0, min(keep - first, part.batch))
                positions = [world.pos[:tracked].numpy().copy()] if tracked else None
                radius = world.robot.radius
                gap_robot = world.pos.new_full(world.status.shape, math.inf)
                gap_obst = world.pos.new_full(world.status.shape, math.inf)
                w_prev = world.vel[..., 1].clone()
                moving_prev = world.status == ACTIVE
                finished = 0
                iteration = 0
                while not bool(world.done().all()):
                    cmd, ms, active = controller.act(env)
                    if active:
                        decision_ms.append(ms / active)
                        robot_steps += active
                    info = env.step(cmd)
                    iteration += 1
                    was = info['was_active'].view(world.status.shape)
                    if world.num_robots > 1:
                        d = world.robot_distances().amin(-1) - 2 * radius
                        gap_robot = torch.where(was, torch.minimum(gap_robot, d), gap_robot)
                    d = world.obstacle_distance() - radius
                    gap_obst = torch.where(was, torch.minimum(gap_obst, d), gap_obst)
                    if iteration % spc == 0:
                        moving = world.status == ACTIVE
                        both = moving & moving_prev
                        w_now = world.vel[..., 1]
                        rough_sum += float((w_now - w_prev).abs()[both].double().sum())
                        rough_count += int(both.sum())
                        w_prev, moving_prev = w_now.clone(), moving
                        if positions is not None:
                            positions.append(world.pos[:tracked].numpy().copy())
                    now = int((world.status != ACTIVE).sum())
                    bar.update(now - finished)
                    finished = now
                    bar.set_postfix(step=int(world.steps.max()), refresh=False)
                if positions is not None and iteration % spc:
                    positions.append(world.pos[:tracked].numpy().copy())  # the final state
                extra = {'start': start, 'gap_robot': gap_robot, 'gap_obst': gap_obst,
                         'steps_to_finish': world.steps_to_finish.double() / spc}
                for key in parts:
                    value = extra[key] if key in extra else getattr(world, key)
                    parts[key].append(value.clone())
                if positions is not None:
                    stacked = np.stack(positions)
                    traces += [_trace(world, start, stacked, b, first + b, scenario, method,
                                      spc) for b in range(tracked)]
    finally:
        bar.close()
        torch.set_num_threads(previous_threads)
    wall = time.perf_counter() - t_start
    cat = {k: torch.cat(v) for k, v in parts.items()}
    metrics = compute_metrics(cat['status'], cat['path_length'], cat['steps_to_finish'],
                              cat['start'], cat['goal'], decision_ms)
    result = {
        'scenario': scenario,
        'robots': robots,
        'method': method,
        'episodes': episodes,
        'seed': seed,
        **metrics,
        **arena_metrics(cat, rough_sum, rough_count),
        'distinct_episodes': distinct,
        'realism': {'profile': profile_label(settings), **settings.as_dict()},
        'decision_ms_basis': controller.decision_ms_basis,
        'decision_samples': len(decision_ms),
        'policy': str(policy_file) if policy_file is not None else None,
        'policy_sha256': file_sha256(policy_file) if policy_file is not None else None,
        'policy_meta': policy_meta,
        'refine_solver': refine_solver if lagrangian else None,
        'navigator_overrides': dict(navigator_overrides or {}) if method not in BASELINES else {},
        'batch': chunk,
        'threads': threads,
        'max_steps': [int(v) for v in sorted(set(all_worlds.max_steps.tolist()))],
        'dt_s': 0.1,
        'physics_dt_s': 0.1 if settings.is_ideal() else settings.physics_dt,
        'robot_steps': robot_steps,
        'wall_s': wall,
    }
    if isinstance(controller, NavigatorController):
        result.update({k: getattr(controller.navigator.settings, k)
                       for k in PIPELINE_DEFAULT_FIELDS})
        result['detours_started'] = controller.detours_started + (
            controller.detours.detours if controller.detours is not None else 0)
        result['refine_failed_share'] = (controller.refine_failed / controller.decisions
                                         if lagrangian and controller.decisions else None)
    if record_trajectories:
        result['trajectories'] = traces
    return result


def arena_metrics(cat: dict[str, torch.Tensor], rough_sum: float, rough_count: int,
                  max_lin_vel: float = BURGER.max_lin_vel,
                  dt: float = 0.1) -> dict[str, float]:
    """
    Compute the arena's extra metrics (see the module docstring) from the episode parts.

    :param cat: ``status``, ``steps_to_finish`` (control steps), ``start``, ``goal``,
        ``gap_robot`` and ``gap_obst`` (per robot, smallest surface gap [m]), all (E, N, ...).
    :param max_lin_vel: [m/s] full speed of the straight-line reference.
    """
    status = cat['status']
    reached = status == REACHED
    straight = torch.linalg.vector_norm(cat['goal'].double() - cat['start'][..., :2].double(),
                                        dim=-1)
    ok = reached & (straight > 1e-9)
    ideal_time = straight / max_lin_vel  # [s]
    per_robot = cat['steps_to_finish'].double() * dt / ideal_time  # (E, N)
    ratio = per_robot[ok]
    gap_r, gap_o = cat['gap_robot'].double(), cat['gap_obst'].double()
    closest = torch.minimum(gap_r, gap_o)
    near = (closest < NEAR_MISS_M) & (status != COLLIDED)
    per_episode_r = gap_r.amin(1)
    per_episode_r = per_episode_r[torch.isfinite(per_episode_r)]
    return {
        'time_to_goal_ratio': float(ratio.mean()) if ratio.numel() else math.nan,
        'angular_roughness': rough_sum / rough_count if rough_count else math.nan,
        'closest_robot_m': float(per_episode_r.mean()) if per_episode_r.numel() else math.nan,
        'closest_obstacle_m': float(gap_o.amin(1).mean()),
        'near_miss_share': float(near.double().mean()),
        'robot_time_ratios': [
            [round(float(r), 4) if k else None for r, k in zip(row, keep, strict=True)]
            for row, keep in zip(per_robot.tolist(), ok.tolist(), strict=True)],
    }


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are UsageError (one line from the CLI, exit 2)."""

    def error(self, message: str):  # noqa: D401 - argparse's hook
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    """Command-line parser of ``gnn-rl-nav eval``."""
    p = _Parser(prog='gnn-rl-nav eval', description=__doc__.strip().splitlines()[0])
    p.add_argument('--scenario', required=True, help=f'one of: {", ".join(SCENARIOS)}')
    p.add_argument('--robots', type=int, default=None,
                   help='robots per world (default: the scenario YAML)')
    p.add_argument('--method', required=True, help=f'one of: {", ".join(ALL_METHODS)}')
    p.add_argument('--episodes', type=int, default=50)
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--policy', default=None, help='policy file (default: the shipped one)')
    p.add_argument('--refine-solver', default=DEFAULT_REFINE_SOLVER,
                   help=f'gnn-rl-apf-lagrangian refinement: {" | ".join(REFINE_SOLVERS)} '
                        f'(default {DEFAULT_REFINE_SOLVER})')
    p.add_argument('--batch', type=int, default=None, help='worlds stepped together')
    p.add_argument('--threads', type=int, default=1, help='torch threads (0: torch default)')
    p.add_argument('--json', default=None, help='write the result here')
    p.add_argument('--plot', default=None, help='draw episode --plot-episode here (PNG)')
    p.add_argument('--plot-episode', type=int, default=0)
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    p.add_argument('--no-detour', action='store_true',
                   help='pipeline variants without the detour (core/detour.py)')
    add_realism_arguments(p)
    return p


def add_realism_arguments(p: argparse.ArgumentParser, default: str = 'tb3') -> None:
    """``--realism PROFILE`` and one ``--<knob>`` override per realism knob."""
    p.add_argument('--realism', default=default,
                   help=f'realism profile: {" | ".join(PROFILES)} (default {default}; '
                        f'config/realism/<profile>.yaml)')
    group = p.add_argument_group("realism knobs (override the profile's value)")
    for knob in KNOBS:
        group.add_argument('--' + knob.replace('_', '-'), dest=f'knob_{knob}', default=None,
                           metavar='VALUE')


def realism_from_args(args: argparse.Namespace) -> RealismSettings:
    """Return the settings of ``--realism`` with the knob overrides of the command line."""
    if args.realism not in PROFILES:
        raise UsageError(f'unknown realism profile {args.realism!r}; choose one of: '
                         f'{", ".join(PROFILES)}')
    overrides = {k: getattr(args, f'knob_{k}') for k in KNOBS
                 if getattr(args, f'knob_{k}') is not None}
    return load_realism(args.realism, **overrides)


def main(argv: list[str] | None = None) -> int:
    """Run ``gnn-rl-nav eval`` (see :func:`build_parser`)."""
    args = build_parser().parse_args(argv)
    check_scenario(args.scenario)
    check_method(args.method)
    if args.threads < 0:
        raise UsageError(f'threads must be >= 0, got {args.threads}')
    robots = args.robots
    if robots is None:
        from gnn_rl_nav.sim.scenarios import load_settings

        robots = load_settings(args.scenario)[1].robots
    if args.plot is not None and not 0 <= args.plot_episode < max(args.episodes, 1):
        raise UsageError(f'--plot-episode must be in [0, {args.episodes}), '
                         f'got {args.plot_episode}')
    realism = realism_from_args(args)
    result = run_eval(args.scenario, robots, args.method, args.episodes, args.seed,
                      policy=args.policy, batch=args.batch, refine_solver=args.refine_solver,
                      progress=not args.no_progress, record_trajectories=args.plot is not None,
                      threads=args.threads or None, realism=realism,
                      navigator_overrides={'detour': False} if args.no_detour else None)
    print(f'scenario={args.scenario} robots={robots} episodes={args.episodes} '
          f'realism={result["realism"]["profile"]} distinct_episodes='
          f'{result["distinct_episodes"]} '
          f'seed={args.seed} policy={result["policy"]} refine_solver={result["refine_solver"]}'
          f' ({result["robot_steps"]} robot-steps in {result["wall_s"]:.1f} s; decision time '
          f'{result["decision_ms_basis"]})')
    print(format_table([result]))
    if args.json:
        print(f'wrote {save_json(result, args.json)}')
    if args.plot:
        from gnn_rl_nav.eval.plot import plot_episode_file

        trace = result['trajectories'][args.plot_episode]
        print(f'wrote {plot_episode_file(trace, args.plot)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
