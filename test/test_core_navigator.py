"""The pipeline variants: APF and refinement change the path, safety stops, bad input."""

import math

import pytest
import torch

from gnn_rl_nav.core.geometry import path_clearance
from gnn_rl_nav.core.navigator import (
    AT_GOAL,
    INVALID_INPUT,
    Navigator,
    NavigatorSettings,
    OK,
    REFINE_FAILED_STOP,
)
from gnn_rl_nav.core.observation import ObservationBatch, scan_points
from gnn_rl_nav.core.policy import GnnPolicy
from gnn_rl_nav.train.expert import to_raw


def _straight(policy: GnnPolicy, b: int = 1) -> torch.Tensor:
    """Raw action of a straight 5-point path, 0.2 m steps, k_rep at 0.5 of its range."""
    return to_raw(torch.full((b, 5), 0.2), torch.zeros(b, 5), torch.full((b,), 0.5),
                  policy.config)


def _obs(scan: torch.Tensor, goal=(3.0, 0.0)) -> ObservationBatch:
    b = scan.shape[0]
    return ObservationBatch(scan[:, None].repeat(1, 3, 1), torch.tensor([goal] * b),
                            torch.zeros(b, 2), torch.zeros(b, 6, 4),
                            torch.zeros(b, 6, dtype=torch.bool))


def _pillar_scan() -> torch.Tensor:
    """Make a wall of returns 0.6 m ahead, slightly to the left, across the straight path."""
    scan = torch.full((1, 180), 3.5)
    for k in range(-6, 10):
        a = 2 * math.pi * (k % 180) / 180
        scan[0, k % 180] = 0.6 / max(math.cos(a), 0.5)
    return scan


@pytest.fixture(scope='module')
def policy():
    torch.manual_seed(0)
    return GnnPolicy().eval()


def test_navigator__lagrangian_keeps_d_safe_where_the_policy_path_does_not(policy):
    obs = _obs(_pillar_scan())
    raw = _straight(policy)
    pts, mask = scan_points(obs.scan, policy.config.obs)
    plain = Navigator(policy, NavigatorSettings(method='gnn-rl')).act(obs, raw_action=raw)
    assert path_clearance(plain.path, pts, mask).item() < 0.2
    for solver in ('ipopt', 'dual'):
        nav = Navigator(policy, NavigatorSettings(method='gnn-rl-apf-lagrangian', d_safe=0.2,
                                                  refine_solver=solver))
        d = nav.act(obs, raw_action=raw)
        assert d.status.item() == OK
        # the first segment may keep the robot's own clearance; every point is >= d_safe away
        assert path_clearance(d.path[:, 1:], pts, mask).item() >= 0.2 - 2e-3
        assert torch.isfinite(d.cmd).all()


def test_navigator__hands_the_warm_start_to_the_refinement_and_ignores_a_bad_one(policy,
                                                                                monkeypatch):
    seen = []
    obs = _obs(_pillar_scan())
    raw = _straight(policy)
    pts, mask = scan_points(obs.scan, policy.config.obs)
    nav = Navigator(policy, NavigatorSettings(method='gnn-rl-apf-lagrangian'))
    refiner = nav.refiner()
    real = refiner.refine_batch

    def spy(*args):
        seen.append(args[5] if len(args) > 5 else None)
        return real(*args)

    monkeypatch.setattr(refiner, 'refine_batch', spy)
    first = nav.act(obs, raw_action=raw)
    again = nav.act(obs, raw_action=raw, warm_start=first.path)
    assert seen[0] is None and torch.equal(seen[1], first.path)
    assert again.status.item() == OK
    assert path_clearance(again.path[:, 1:], pts, mask).item() >= 0.2 - 2e-3
    for bad in (torch.full_like(first.path, math.nan), first.path[:, :2]):
        d = nav.act(obs, raw_action=raw, warm_start=bad)
        assert seen[-1] is None and d.status.item() == OK


def test_navigator__apf_pushes_the_path_away_from_the_obstacle(policy):
    obs = _obs(_pillar_scan())
    raw = _straight(policy)
    rl = Navigator(policy, NavigatorSettings(method='gnn-rl')).act(obs, raw_action=raw)
    apf = Navigator(policy, NavigatorSettings(method='gnn-rl-apf')).act(obs, raw_action=raw)
    pts, mask = scan_points(obs.scan, policy.config.obs)
    assert path_clearance(apf.path, pts, mask) > path_clearance(rl.path, pts, mask)


def test_navigator__k_rep_modes_scale_and_replace_the_policy_output(policy):
    obs = _obs(torch.full((1, 180), 3.5))
    raw = _straight(policy)
    k_pol = policy.decode(raw)['k_rep']
    for mode, value, expected in (('policy', 1.0, k_pol), ('scale', 0.5, 0.5 * k_pol),
                                  ('fixed', 0.002, torch.tensor([0.002]))):
        nav = Navigator(policy, NavigatorSettings(method='gnn-rl-apf', k_rep_mode=mode,
                                                  k_rep=value))
        assert torch.allclose(nav.act(obs, raw_action=raw).k_rep, expected)


def test_navigator__infeasible_refinement_stops_and_only_turns(policy):
    scan = torch.full((1, 180), 0.15)  # boxed in on every side
    obs = _obs(scan)
    nav = Navigator(policy, NavigatorSettings(method='gnn-rl-apf-lagrangian',
                                              refine_solver='dual'))
    d = nav.act(obs, raw_action=_straight(policy))
    assert d.status.item() == REFINE_FAILED_STOP
    assert d.cmd[0, 0].item() == 0.0


def test_navigator__non_finite_input_gives_zero_command_not_nan(policy):
    scan = torch.full((2, 180), 3.5)
    obs = _obs(scan)
    obs.goal[1, 0] = float('nan')
    d = Navigator(policy, NavigatorSettings(method='gnn-rl-apf')).act(obs)
    assert d.status.tolist()[1] == INVALID_INPUT
    assert d.cmd[1].tolist() == [0.0, 0.0]
    assert torch.isfinite(d.cmd).all()


def test_navigator__zero_command_on_arrival(policy):
    obs = _obs(torch.full((1, 180), 3.5), goal=(0.1, 0.0))
    d = Navigator(policy, NavigatorSettings(method='gnn-rl')).act(obs)
    assert d.status.item() == AT_GOAL and d.cmd.abs().sum().item() == 0.0


def test_navigator_settings__bad_values_are_refused_with_a_reason():
    with pytest.raises(ValueError, match='d_safe must be > 0'):
        NavigatorSettings(d_safe=-1.0)
    with pytest.raises(ValueError, match='method must be one of'):
        NavigatorSettings(method='teleport')
    with pytest.raises(ValueError, match='k_rep_mode'):
        NavigatorSettings(k_rep_mode='double')
    s = NavigatorSettings()
    with pytest.raises(ValueError):
        s.with_changes(r_safe=0.0)
    assert s.r_safe == 0.5


def test_navigator__smaller_apf_cap_bends_the_path_less(policy):
    obs, raw = _obs(_pillar_scan()), _straight(policy)
    wide, tight = (Navigator(policy, NavigatorSettings(method='gnn-rl-apf', apf_max_shift=cap))
                   .act(obs, raw_action=raw) for cap in (0.3, 0.05))
    shift_wide = float((wide.path - wide.path_rl).norm(dim=-1).max())
    shift_tight = float((tight.path - tight.path_rl).norm(dim=-1).max())
    assert shift_tight <= 0.05 + 1e-6 < shift_wide
    with pytest.raises(ValueError, match='apf_max_shift must be > 0'):
        NavigatorSettings(apf_max_shift=0.0)


def test_navigator__owns_one_refiner_and_builds_none_on_a_live_d_safe_change(policy):
    """d_safe is an argument of every solve; only a solver change builds a new backend."""
    obs = _obs(_pillar_scan())
    raw = _straight(policy)
    pts, mask = scan_points(obs.scan, policy.config.obs)
    nav = Navigator(policy, NavigatorSettings(method='gnn-rl-apf-lagrangian'))
    nav.act(obs, raw_action=raw)
    refiner = nav.refiner()
    nav.update(nav.settings.with_changes(d_safe=0.3))
    wide = nav.act(obs, raw_action=raw)
    assert nav.refiner() is refiner
    assert wide.status.item() == OK
    assert path_clearance(wide.path[:, 1:], pts, mask).item() >= 0.3 - 2e-3
    nav.update(nav.settings.with_changes(refine_solver='dual'))
    assert nav.refiner() is not refiner and nav.refiner().name == 'dual'
