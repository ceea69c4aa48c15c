"""The exported actor (ONNX) decides what the torch policy does; the shipped ones are current."""

import json
import subprocess
import sys

import numpy as np
import pytest
from sim_obs import rollout
import torch

from gnn_rl_nav.core.export import export_onnx
from gnn_rl_nav.core.navigator import Navigator, NavigatorSettings
from gnn_rl_nav.core.observation import ObservationBatch, ObservationSpec
from gnn_rl_nav.core.onnx_policy import onnx_beside, OnnxPolicy
from gnn_rl_nav.core.policy import GnnPolicy, PolicyConfig, PolicyFileError
from gnn_rl_nav.core.runtime import _sha256
from gnn_rl_nav.resources import policy_path

SHIPPED = ['gnn-rl', 'gnn-rl-apf']
TOLERANCE = 1e-5  # max abs difference, every output


def _random_observations(spec: ObservationSpec, b: int, seed: int) -> ObservationBatch:
    """Observations over the whole input range: scans, goals up to 10 m, K neighbours, masks."""
    g = torch.Generator().manual_seed(seed)
    k = spec.max_neighbours
    scan = spec.range_min + (spec.range_max - spec.range_min) * torch.rand(
        b, spec.frames, spec.beams, generator=g)
    scan[torch.rand(scan.shape, generator=g) < 0.3] = spec.range_max  # no return
    goal = 20.0 * (torch.rand(b, 2, generator=g) - 0.5)
    vel = torch.stack((0.22 * torch.rand(b, generator=g),
                       5.68 * (torch.rand(b, generator=g) - 0.5)), -1)
    nbr = torch.cat((2 * spec.comm_radius * (torch.rand(b, k, 2, generator=g) - 0.5),
                     0.44 * (torch.rand(b, k, 2, generator=g) - 0.5)), -1)
    mask = torch.rand(b, k, generator=g) < 0.6
    nbr = nbr * mask[..., None]
    return ObservationBatch(scan, goal, vel, nbr, mask)


def _simulator_observations(policy: GnnPolicy, rows: int) -> ObservationBatch:
    method = policy.meta.get('method', 'gnn-rl-apf')
    nav = Navigator(policy, NavigatorSettings(method=method))
    batches, total = [], 0
    for scenario, robots, seed in (('sparse', 4, 1), ('circle', 8, 2), ('random', 10, 3)):
        for inputs in rollout(nav, scenario, 2, robots, 40, seed=seed):
            batches.append(inputs.torch_observation(policy.config.obs))
            total += batches[-1].batch
            if total >= rows:
                break
    obs = ObservationBatch(*(torch.cat([getattr(o, f) for o in batches])[:rows]
                             for f in ('scan', 'goal', 'vel', 'nbr', 'nbr_mask')))
    assert obs.batch == rows and bool(obs.nbr_mask.any()), 'the rollout saw no neighbours'
    return obs


def _max_differences(policy: GnnPolicy, onnx: OnnxPolicy, obs: ObservationBatch) -> dict:
    with torch.no_grad():
        raw, _ = policy.act(obs, deterministic=True)
        ref = policy.decode(raw)
    out = onnx.act(*(getattr(obs, f).numpy() for f in ('scan', 'goal', 'vel', 'nbr',
                                                        'nbr_mask')))
    return {name: float(np.abs(got - want.numpy()).max())
            for name, got, want in zip(('raw', 'path', 'k_rep'), out,
                                       (raw, ref['path'], ref['k_rep']), strict=True)}


@pytest.fixture(scope='module', params=SHIPPED)
def exported(request, tmp_path_factory):
    source = policy_path(f'{request.param}.pt')
    out = tmp_path_factory.mktemp('onnx') / f'{request.param}.onnx'
    policy = GnnPolicy.load(source)
    export_onnx(policy, out, source=source)
    return policy, OnnxPolicy.load(out, expect=ObservationSpec(), path_points=5)


def test_export__matches_torch_on_1000_random_observations(exported):
    policy, onnx = exported
    diffs = _max_differences(policy, onnx, _random_observations(policy.config.obs, 1000, 0))
    assert max(diffs.values()) <= TOLERANCE, diffs


def test_export__matches_torch_on_1000_simulator_observations(exported):
    policy, onnx = exported
    diffs = _max_differences(policy, onnx, _simulator_observations(policy, 1000))
    assert max(diffs.values()) <= TOLERANCE, diffs


def test_export__batch_and_neighbour_count_are_dynamic(exported):
    policy, onnx = exported
    spec = policy.config.obs
    for b, k in ((1, 0), (1, 6), (3, 2), (17, 12)):
        obs = _random_observations(ObservationSpec(max_neighbours=k), b, seed=b + k)
        assert spec.beams == obs.scan.shape[-1]
        diffs = _max_differences(policy, onnx, obs)
        assert max(diffs.values()) <= TOLERANCE, (b, k, diffs)


def test_export__carries_the_policy_config_and_meta(exported):
    policy, onnx = exported
    assert onnx.config == policy.config
    assert onnx.meta == policy.meta
    assert onnx.source_sha256 is not None


@pytest.mark.parametrize('name', SHIPPED)
def test_shipped_onnx__is_the_export_of_the_shipped_pt(name):
    pt = policy_path(f'{name}.pt')
    onnx = OnnxPolicy.load(onnx_beside(pt))
    assert onnx.source_sha256 == _sha256(pt), f're-export: gnn-rl-nav export --policy {pt}'
    policy = GnnPolicy.load(pt)
    diffs = _max_differences(policy, onnx, _random_observations(policy.config.obs, 200, 5))
    assert max(diffs.values()) <= TOLERANCE, diffs


@pytest.mark.parametrize('name', SHIPPED)
def test_single_row_session__decides_one_robot_as_the_dynamic_graph_does(name):
    """The node's fixed-shape batch-1 session: the same numbers, row by row, every shipped file."""
    pt = policy_path(f'{name}.pt')
    dynamic = OnnxPolicy.load(onnx_beside(pt))
    single = OnnxPolicy.load(onnx_beside(pt), single_row=True)
    assert dynamic.single is None and single.single is not None
    policy = GnnPolicy.load(pt)
    for obs in (_random_observations(policy.config.obs, 300, 9),
                _simulator_observations(policy, 1000)):
        fields = [getattr(obs, f).numpy() for f in ('scan', 'goal', 'vel', 'nbr', 'nbr_mask')]
        worst = 0.0
        for i in range(obs.batch):
            row = [x[i:i + 1] for x in fields]
            for got, want in zip(single.act(*row), dynamic.act(*row), strict=True):
                worst = max(worst, float(np.abs(got - want).max()))
        assert worst <= TOLERANCE, worst  # fused kernels: ~1e-6 apart
    assert single._session is None  # one row a call: the dynamic session was never built
    # other shapes (a batch, fewer neighbours) still go to the dynamic session, built for them
    obs = _random_observations(ObservationSpec(max_neighbours=2), 3, seed=4)
    diffs = _max_differences(policy, single, obs)
    assert max(diffs.values()) <= TOLERANCE, diffs
    assert single._session is not None


@pytest.mark.parametrize('name', SHIPPED)
def test_shipped_model_card__names_the_file_the_robot_runs(name):
    card = policy_path(f'{name}.md').read_text()
    assert f'`{name}.onnx`' in card and 'robot' in card


def test_onnx_policy__refuses_a_pt_file_and_a_mismatched_spec(tmp_path):
    with pytest.raises(PolicyFileError, match='not a readable ONNX'):
        OnnxPolicy.load(policy_path('gnn-rl-apf.pt'))
    with pytest.raises(PolicyFileError, match='does not exist'):
        OnnxPolicy.load(tmp_path / 'missing.onnx')
    out = export_onnx(GnnPolicy(PolicyConfig(obs=ObservationSpec(beams=90))), tmp_path / 'a.onnx')
    with pytest.raises(PolicyFileError, match='beams: file 90 != expected 180'):
        OnnxPolicy.load(out, expect=ObservationSpec())
    with pytest.raises(PolicyFileError, match='has 5 path points, expected 4'):
        OnnxPolicy.load(out, path_points=4)


def test_export_cli__writes_the_onnx_beside_or_where_asked(tmp_path):
    pt = tmp_path / 'p.pt'
    GnnPolicy().save(pt, meta={'method': 'gnn-rl-apf'})
    run = [sys.executable, '-m', 'gnn_rl_nav.cli', 'export', '--policy', str(pt)]
    done = subprocess.run(run, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / 'p.onnx').is_file() and 'wrote' in done.stdout
    done = subprocess.run(run + ['--out', str(tmp_path / 'x' / 'q.onnx')], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 2 and 'does not exist' in done.stderr
    done = subprocess.run([sys.executable, '-m', 'gnn_rl_nav.cli', 'export', '--policy',
                           str(tmp_path / 'none.pt')], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 2 and 'neither a file nor a shipped policy' in done.stderr
    meta = OnnxPolicy.load(tmp_path / 'p.onnx').meta
    assert json.loads(json.dumps(meta)) == {'method': 'gnn-rl-apf'}
