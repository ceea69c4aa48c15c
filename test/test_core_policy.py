"""Policy network: shapes, Eq. 7 adjacency, determinism, log-prob consistency, save/load."""

import math

import pytest
import torch

from gnn_rl_nav.core.geometry import path_to_polar
from gnn_rl_nav.core.observation import ObservationBatch, ObservationSpec
from gnn_rl_nav.core.policy import GnnPolicy, local_graph, PolicyConfig, PolicyFileError


def _obs(b: int = 4, seed: int = 0) -> ObservationBatch:
    g = torch.Generator().manual_seed(seed)
    return ObservationBatch(
        scan=torch.rand(b, 3, 180, generator=g) * 3.5,
        goal=torch.randn(b, 2, generator=g) * 3,
        vel=torch.rand(b, 2, generator=g) * 0.2,
        nbr=torch.randn(b, 6, 4, generator=g),
        nbr_mask=torch.rand(b, 6, generator=g) > 0.4,
    )


def test_policy__shapes_and_decoded_path_within_limits():
    torch.manual_seed(0)
    policy = GnnPolicy()
    obs = _obs(8)
    raw, logp = policy.act(obs, deterministic=False)
    cfg = policy.config
    assert raw.shape == (8, cfg.action_dim) and logp.shape == (8,)
    out = policy.decode(raw)
    assert out['path'].shape == (8, cfg.path_points, 2)
    assert torch.all((out['rho'] >= 0) & (out['rho'] <= cfg.rho_max))
    assert torch.all(out['phi'][:, 1:].abs() <= cfg.phi_max + 1e-6)
    assert torch.all((out['k_rep'] >= 0) & (out['k_rep'] <= cfg.k_rep_max))
    rho, phi = path_to_polar(out['path'])
    assert torch.allclose(rho, out['rho'], atol=1e-5)
    assert torch.allclose(phi, out['phi'], atol=1e-4)


def test_policy__deterministic_act_is_repeatable_and_batch_independent():
    torch.manual_seed(0)
    policy = GnnPolicy().eval()
    obs = _obs(5)
    with torch.no_grad():
        a1, _ = policy.act(obs)
        a2, _ = policy.act(obs)
        single, _ = policy.act(obs.index(slice(2, 3)))
    assert torch.equal(a1, a2)
    assert torch.allclose(a1[2:3], single, atol=1e-5)


def test_policy__evaluate_matches_the_log_prob_of_sequential_sampling():
    torch.manual_seed(0)
    policy = GnnPolicy()
    obs = _obs(16)
    with torch.no_grad():
        raw, logp = policy.act(obs, deterministic=False,
                               generator=torch.Generator().manual_seed(3))
        logp2, entropy, value = policy.evaluate(obs, raw)
    assert torch.allclose(logp, logp2, atol=1e-4)
    assert entropy.shape == value.shape == (16,)


def test_gcn__weighted_adjacency_is_exp_minus_distance_normalised():
    obs = ObservationBatch(
        scan=torch.ones(1, 3, 180), goal=torch.ones(1, 2), vel=torch.zeros(1, 2),
        nbr=torch.tensor([[[1.0, 0.0, 0, 0], [0.0, 2.0, 0, 0], [9.0, 9.0, 0, 0]]]),
        nbr_mask=torch.tensor([[True, True, False]]),
    )
    _, a_norm = local_graph(obs)
    d01, d02, d12 = 1.0, 2.0, math.sqrt(5.0)
    c = torch.tensor([[1, math.exp(-d01), math.exp(-d02)],
                      [math.exp(-d01), 1, math.exp(-d12)],
                      [math.exp(-d02), math.exp(-d12), 1]])
    deg = c.sum(1)
    expected = c / torch.sqrt(deg[:, None] * deg[None, :])  # D^-1/2 A_c D^-1/2 (Eq. 7)
    assert torch.allclose(a_norm[0, :3, :3], expected, atol=1e-6)
    assert torch.all(a_norm[0, 3] == 0) and torch.all(a_norm[0, :, 3] == 0)


def test_policy__masked_neighbours_do_not_change_the_output():
    torch.manual_seed(0)
    policy = GnnPolicy().eval()
    obs = _obs(2)
    obs.nbr_mask[:] = False
    other = ObservationBatch(obs.scan, obs.goal, obs.vel, obs.nbr * 7 + 3, obs.nbr_mask)
    with torch.no_grad():
        assert torch.allclose(policy.act(obs)[0], policy.act(other)[0])


def test_policy__save_load_round_trip(tmp_path):
    torch.manual_seed(0)
    policy = GnnPolicy(PolicyConfig(path_points=4)).eval()
    path = tmp_path / 'p.pt'
    policy.save(path, meta={'steps': 12})
    loaded = GnnPolicy.load(path, expect=ObservationSpec(), path_points=4)
    obs = _obs(3)
    with torch.no_grad():
        assert torch.equal(policy.act(obs)[0], loaded.act(obs)[0])
    assert loaded.meta == {'steps': 12}


def test_policy__mismatched_or_corrupt_files_are_refused_naming_the_file(tmp_path):
    path = tmp_path / 'p.pt'
    GnnPolicy().save(path)
    with pytest.raises(PolicyFileError, match=r'p\.pt.*beams: file 180 != expected 360'):
        GnnPolicy.load(path, expect=ObservationSpec(beams=360))
    with pytest.raises(PolicyFileError, match='5 path points, expected 8'):
        GnnPolicy.load(path, path_points=8)
    broken = tmp_path / 'broken.pt'
    broken.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(PolicyFileError, match='broken.pt is not readable'):
        GnnPolicy.load(broken)
    with pytest.raises(PolicyFileError, match='missing.pt does not exist'):
        GnnPolicy.load(tmp_path / 'missing.pt')
    other = tmp_path / 'other.pt'
    torch.save({'hello': 1}, str(other))
    with pytest.raises(PolicyFileError, match='not a gnn_rl_nav.policy/1 file'):
        GnnPolicy.load(other)
