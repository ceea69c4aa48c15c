"""
The shared GCN actor-critic (Section 4.2, 4.4, Fig. 3): one definition for trainer and node.

Actor (Fig. 3b). Per robot, the 3 x 180 scan goes through two Conv1d layers (circular padding,
the scan wraps around) and one FC layer. The neighbours enter through a GCN over the robot's
local graph (itself + its K nearest neighbours, Eq. 7): node features are robot-frame
(x, y, vx, vy), the weighted adjacency is ``c_ij = exp(-||p_i - p_j||_2)`` (Section 3.2, with
c_ii = 1), normalised as ``D^-1/2 A_c D^-1/2``; the ego node's output is the aggregated feature.
Scan feature, goal, own velocity, GCN feature and the previous path point ``q_{i-1}`` (zero for
the first) feed one hidden FC layer with leaky ReLU that outputs the Gaussian mean of point i;
iterated n times, each point in polar form relative to the previous one (Section 3.1). The
standard deviations are learned, state-independent parameters. A separate head outputs the
Gaussian of the APF coefficient ``k_rep`` (Section 4.3).

Critic (Fig. 3c): its own Conv1d scan encoder (the actor's shape) and GCN, then a hidden and
an output FC layer.
It takes the state only (not the generated path as Fig. 3c draws it): PPO needs V(s), and a
value conditioned on the action would be a Q-function.

The raw action is ``a = (u_rho_1, u_phi_1, ..., u_rho_n, u_phi_n, u_k)``, unbounded Gaussian
samples; :meth:`GnnPolicy.decode` maps it deterministically to ``rho_i = rho_max * sigmoid``,
``phi_i = phi_max_i * tanh`` (the first step may point anywhere, ``phi_max_1 = pi``) and
``k_rep = k_rep_max * sigmoid``.
"""

from __future__ import annotations

from dataclasses import asdict
import math
from pathlib import Path

import torch
from torch import nn
from torch.distributions import Normal

from gnn_rl_nav.core.geometry import polar_to_path
from gnn_rl_nav.core.observation import ObservationBatch, ObservationSpec
from gnn_rl_nav.core.settings import POLICY_FORMAT as FORMAT  # noqa: F401 - also imported from here by callers
from gnn_rl_nav.core.settings import (
    PolicyConfig,
    PolicyFileError,
)


class ScanEncoder(nn.Module):
    """Two Conv1d layers and one FC layer over the (F, beams) scan (Fig. 3a)."""

    def __init__(self, frames: int, beams: int, channels: int, out: int):
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv1d(frames, channels, 5, stride=2, padding=2, padding_mode='circular'),
            nn.LeakyReLU(),
            nn.Conv1d(channels, channels, 3, stride=2, padding=1, padding_mode='circular'),
            nn.LeakyReLU(),
        )
        with torch.no_grad():
            flat = self.conv(torch.zeros(1, frames, beams)).numel()
        self.fc = nn.Sequential(nn.Linear(flat, out), nn.LeakyReLU())

    def forward(self, scan: torch.Tensor) -> torch.Tensor:
        return self.fc(self.conv(scan).flatten(1))


class GcnLayer(nn.Module):
    """H' = sigma(D^-1/2 A_c D^-1/2 H W) (Eq. 7)."""

    def __init__(self, dim_in: int, dim_out: int):
        super().__init__()
        self.lin = nn.Linear(dim_in, dim_out)
        self.act = nn.LeakyReLU()

    def forward(self, h: torch.Tensor, a_norm: torch.Tensor) -> torch.Tensor:
        return self.act(a_norm @ self.lin(h))


def local_graph(obs: ObservationBatch) -> tuple[torch.Tensor, torch.Tensor]:
    """
    Node features and normalised weighted adjacency of each robot's local graph.

    Node 0 is the robot itself at the origin with velocity (v, 0); nodes 1..K its neighbours.

    :return: ``h`` (B, K+1, 4) and ``a_norm`` (B, K+1, K+1) = D^-1/2 A_c D^-1/2 (Eq. 7), with
        ``c_ij = exp(-||p_i - p_j||)`` between real nodes and 0 to padding nodes.
    """
    b = obs.batch
    ego = torch.zeros(b, 1, 4, dtype=obs.nbr.dtype, device=obs.nbr.device)
    ego[:, 0, 2] = obs.vel[:, 0]
    h = torch.cat((ego, obs.nbr), dim=1)
    mask = torch.cat((torch.ones(b, 1, dtype=torch.bool, device=h.device), obs.nbr_mask), 1)
    pos = h[..., :2]
    # a_ij (Section 3.2). Not torch.cdist: its ONNX form expands ||a||^2 + ||b||^2 - 2ab and
    # loses ~1e-3 at zero distance; this form equals cdist bit for bit here and exports exactly.
    dist = torch.linalg.vector_norm(pos[:, :, None] - pos[:, None], dim=-1)
    pair = mask[:, :, None] & mask[:, None, :]
    a_c = torch.where(pair, torch.exp(-dist), torch.zeros_like(dist))
    deg = a_c.sum(-1).clamp_min(1e-6)  # d_ii = sum_j c_ij
    inv_sqrt = deg.rsqrt()
    a_norm = inv_sqrt[:, :, None] * a_c * inv_sqrt[:, None, :]
    h = h * mask[..., None]
    return h, a_norm


class GraphEncoder(nn.Module):
    """Two GCN layers over the local graph; returns the ego node's feature."""

    def __init__(self, out: int):
        super().__init__()
        self.g1 = GcnLayer(4, out)
        self.g2 = GcnLayer(out, out)

    def forward(self, obs: ObservationBatch) -> torch.Tensor:
        h, a_norm = local_graph(obs)
        return self.g2(self.g1(h, a_norm), a_norm)[:, 0]


class GnnPolicy(nn.Module):
    """Shared actor-critic; every robot of the fleet runs the same weights."""

    def __init__(self, config: PolicyConfig = PolicyConfig()):
        super().__init__()
        self.config = config
        c, s = config, config.obs
        n = c.path_points
        ctx = c.scan_features + 3 + 2 + c.gcn_features
        self.actor_scan = ScanEncoder(s.frames, s.beams, c.conv_channels, c.scan_features)
        self.actor_graph = GraphEncoder(c.gcn_features)
        # The hidden FC layer of Fig. 3b over [context, q_{i-1}, one-hot(i)], split so the
        # context part is computed once per decision and only q_{i-1} changes per iteration.
        self.point_ctx = nn.Linear(ctx, c.hidden)
        self.point_prev = nn.Linear(2, c.hidden, bias=False)
        self.point_index = nn.Parameter(torch.zeros(n, c.hidden))
        self.point_out = nn.Linear(c.hidden, 2)
        self.k_head = nn.Sequential(nn.Linear(ctx, c.hidden // 2), nn.LeakyReLU(),
                                    nn.Linear(c.hidden // 2, 1))
        self.log_std = nn.Parameter(torch.full((c.action_dim,), c.log_std_init))
        self.critic_scan = ScanEncoder(s.frames, s.beams, c.conv_channels, c.scan_features)
        self.critic_graph = GraphEncoder(c.gcn_features)
        self.critic = nn.Sequential(nn.Linear(ctx, c.hidden), nn.LeakyReLU(),
                                    nn.Linear(c.hidden, 1))
        phi_max = torch.full((n,), c.phi_max)
        phi_max[0] = math.pi
        self.register_buffer('phi_max', phi_max, persistent=False)
        nn.init.zeros_(self.point_out.bias)
        nn.init.normal_(self.point_out.weight, std=0.01)

    # -- features ---------------------------------------------------------------------------
    def _inputs(self, obs: ObservationBatch) -> tuple[torch.Tensor, torch.Tensor]:
        c = self.config
        scan = obs.scan / c.obs.range_max
        dist = torch.linalg.vector_norm(obs.goal, dim=-1, keepdim=True)
        unit = obs.goal / dist.clamp_min(1e-6)
        goal = torch.cat(((dist / c.goal_scale).clamp(max=1.0), unit), dim=-1)
        vel = obs.vel / torch.tensor([c.max_lin_vel, c.max_ang_vel], dtype=scan.dtype)
        return scan, torch.cat((goal, vel), dim=-1)

    def _actor_context(self, obs: ObservationBatch) -> torch.Tensor:
        scan, low = self._inputs(obs)
        return torch.cat((self.actor_scan(scan), low, self.actor_graph(obs)), dim=-1)

    def value(self, obs: ObservationBatch) -> torch.Tensor:
        """(B,) state value."""
        scan, low = self._inputs(obs)
        x = torch.cat((self.critic_scan(scan), low, self.critic_graph(obs)), dim=-1)
        return self.critic(x).squeeze(-1)

    # -- action mapping ---------------------------------------------------------------------
    def decode(self, raw: torch.Tensor) -> dict[str, torch.Tensor]:
        """
        Map a raw action (B, 2n+1) to the path.

        :return: ``rho`` (B, n) [m], ``phi`` (B, n) [rad], ``path`` (B, n, 2) robot frame [m]
            and ``k_rep`` (B,) [m^3].
        """
        n = self.config.path_points
        u = raw[:, : 2 * n].reshape(-1, n, 2)
        rho = self.config.rho_max * torch.sigmoid(u[..., 0])
        phi = self.phi_max * torch.tanh(u[..., 1])
        k_rep = self.config.k_rep_max * torch.sigmoid(raw[:, 2 * n])
        return {'rho': rho, 'phi': phi, 'path': polar_to_path(rho, phi), 'k_rep': k_rep}

    def _prev_points(self, raw: torch.Tensor) -> torch.Tensor:
        """(B, n, 2) the input q_{i-1} of each iteration (zero for i = 1), scaled."""
        path = self.decode(raw)['path']
        scale = 1.0 / (self.config.path_points * self.config.rho_max)
        return torch.cat((torch.zeros_like(path[:, :1]), path[:, :-1]), dim=1) * scale

    def _point_mean(self, base: torch.Tensor, prev: torch.Tensor, i) -> torch.Tensor:
        h = nn.functional.leaky_relu(base + self.point_prev(prev) + self.point_index[i])
        return self.point_out(h)

    # -- acting and evaluation --------------------------------------------------------------
    def act(
        self, obs: ObservationBatch, deterministic: bool = True, generator=None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """
        Generate a path point by point (Fig. 3b).

        :return: raw action (B, 2n+1) and its log-probability (B,) under the current policy.
        """
        n = self.config.path_points
        ctx = self._actor_context(obs)
        base = self.point_ctx(ctx)
        std = self.log_std.exp()
        b = ctx.shape[0]
        raw = torch.zeros(b, 2 * n + 1, dtype=ctx.dtype)
        means = torch.zeros_like(raw)
        prev_xy = torch.zeros(b, 2, dtype=ctx.dtype)
        heading = torch.zeros(b, dtype=ctx.dtype)
        scale = 1.0 / (n * self.config.rho_max)
        for i in range(n):
            mean = self._point_mean(base, prev_xy * scale, i)
            means[:, 2 * i: 2 * i + 2] = mean
            u = mean if deterministic else mean + std[2 * i: 2 * i + 2] * torch.randn(
                mean.shape, generator=generator, dtype=mean.dtype)
            raw[:, 2 * i: 2 * i + 2] = u
            rho = self.config.rho_max * torch.sigmoid(u[:, 0])
            heading = heading + self.phi_max[i] * torch.tanh(u[:, 1])
            prev_xy = prev_xy + torch.stack((rho * torch.cos(heading),
                                             rho * torch.sin(heading)), -1)
        k_mean = self.k_head(ctx).squeeze(-1)
        means[:, -1] = k_mean
        raw[:, -1] = k_mean if deterministic else k_mean + std[-1] * torch.randn(
            k_mean.shape, generator=generator, dtype=k_mean.dtype)
        logp = Normal(means, std).log_prob(raw).sum(-1)
        return raw, logp

    def means(self, obs: ObservationBatch, raw: torch.Tensor) -> torch.Tensor:
        """
        Gaussian means (B, 2n+1) of every output, given the previous points of ``raw``.

        All n iterations run at once (teacher forcing): each point's input q_{i-1} is known
        from ``raw``. Used by PPO (log-probabilities) and behaviour cloning (regression).
        """
        n = self.config.path_points
        ctx = self._actor_context(obs)
        base = self.point_ctx(ctx)[:, None, :]  # (B, 1, H)
        prev = self._prev_points(raw)  # (B, n, 2)
        h = nn.functional.leaky_relu(base + self.point_prev(prev) + self.point_index[None])
        point_means = self.point_out(h).reshape(-1, 2 * n)
        return torch.cat((point_means, self.k_head(ctx)), dim=-1)

    def evaluate(
        self, obs: ObservationBatch, raw: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Log-probability (B,), entropy (B,) and value (B,) of given raw actions (for PPO)."""
        dist = Normal(self.means(obs, raw), self.log_std.exp())
        return dist.log_prob(raw).sum(-1), dist.entropy().sum(-1), self.value(obs)

    # -- files ------------------------------------------------------------------------------
    def save(self, path: str | Path, meta: dict | None = None) -> None:
        """Write ``{'format', 'state_dict', 'config', 'meta'}`` (loadable with weights_only)."""
        torch.save(
            {
                'format': FORMAT,
                'state_dict': self.state_dict(),
                'config': self.config.to_dict(),
                'meta': meta or {},
            },
            str(path),
        )

    @classmethod
    def load(cls, path: str | Path, expect: ObservationSpec | None = None,
             path_points: int | None = None) -> 'GnnPolicy':
        """
        Load a policy file; refuse one that is corrupt or does not match ``expect``.

        :param expect: the observation spec the caller will feed; every field must match.
        :param path_points: the number of path points the caller expects, if it cares.
        :raises PolicyFileError: naming the file and what is wrong or differs.
        """
        path = Path(path)
        if not path.is_file():
            raise PolicyFileError(f'policy file {path} does not exist')
        try:
            blob = torch.load(str(path), map_location='cpu', weights_only=True)
        except Exception as exc:  # noqa: BLE001 - any unreadable file gets the same clear error
            raise PolicyFileError(f'policy file {path} is not readable: {exc}') from exc
        if not isinstance(blob, dict) or blob.get('format') != FORMAT:
            raise PolicyFileError(f'policy file {path} is not a {FORMAT} file')
        try:
            config = PolicyConfig(**blob['config'])
        except (TypeError, ValueError) as exc:
            raise PolicyFileError(f'policy file {path} has a bad config: {exc}') from exc
        if expect is not None and config.obs != expect:
            diffs = [f'{k}: file {v} != expected {getattr(expect, k)}'
                     for k, v in asdict(config.obs).items() if getattr(expect, k) != v]
            raise PolicyFileError(
                f'policy file {path} has a different observation spec ({"; ".join(diffs)})')
        if path_points is not None and config.path_points != path_points:
            raise PolicyFileError(
                f'policy file {path} has {config.path_points} path points, '
                f'expected {path_points}')
        policy = cls(config)
        try:
            policy.load_state_dict(blob['state_dict'])
        except (RuntimeError, KeyError) as exc:
            raise PolicyFileError(f'policy file {path} has mismatched weights: {exc}') from exc
        policy.meta = blob.get('meta', {})
        policy.eval()
        return policy
