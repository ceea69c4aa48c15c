"""
The policy's actor as an ONNX graph, for the robot's torch-free navigator.

:func:`export_onnx` traces :meth:`GnnPolicy.act <gnn_rl_nav.core.policy.GnnPolicy.act>`
(deterministic: the Gaussian means, the path generated point by point, Fig. 3b) and
:meth:`GnnPolicy.decode <gnn_rl_nav.core.policy.GnnPolicy.decode>`, so the graph comes from
the one network definition the trainer uses; the critic and the standard deviations stay
behind. The graph:

* inputs ``scan`` (B, F, beams) float32 [m], ``goal`` (B, 2) robot frame [m], ``vel`` (B, 2)
  (v [m/s], w [rad/s]), ``nbr`` (B, K, 4) robot frame (x, y [m], vx, vy [m/s]) and
  ``nbr_mask`` (B, K) bool, exactly the fields of
  :class:`~gnn_rl_nav.core.observation.ObservationBatch`; the batch B and the neighbour count
  K are dynamic (K = 0 works);
* outputs ``raw`` (B, 2n+1) the raw action, ``path`` (B, n, 2) robot frame [m] and ``k_rep``
  (B,) [m^3].

The model's metadata carries ``format`` (:data:`ONNX_FORMAT`), ``config`` (the
:class:`~gnn_rl_nav.core.settings.PolicyConfig` as JSON, checked on load like a ``.pt``),
``meta`` (the policy file's meta: method, training steps, ...) and ``source_sha256`` (of the
``.pt`` it was exported from).

Exporter: torch's TorchScript-based one (``dynamo=False``). The torch.export-based exporter,
the default since torch 2.9, needs ``onnxscript`` on top; the TorchScript one needs nothing
beyond torch and ``onnx`` (to write the metadata), works offline and gives the same graph for
this network (no data-dependent control flow: the n iterations unroll). onnx, like torch, is
needed only to export, never on the robot (:mod:`gnn_rl_nav.core.onnx_policy` runs the file
with onnxruntime alone).
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path
import warnings

import torch
from torch import nn

from gnn_rl_nav.core.observation import ObservationBatch
from gnn_rl_nav.core.onnx_policy import INPUTS, ONNX_FORMAT, OUTPUTS
from gnn_rl_nav.core.policy import GnnPolicy

OPSET = 17


class ActorGraph(nn.Module):
    """The deterministic actor of a :class:`GnnPolicy` with tensor inputs (what gets traced)."""

    def __init__(self, policy: GnnPolicy):
        super().__init__()
        self.policy = policy.eval()

    def forward(self, scan, goal, vel, nbr, nbr_mask):
        raw, _ = self.policy.act(ObservationBatch(scan, goal, vel, nbr, nbr_mask),
                                 deterministic=True)
        decoded = self.policy.decode(raw)
        return raw, decoded['path'], decoded['k_rep']


def _example_inputs(policy: GnnPolicy, batch: int = 2, neighbours: int = 3) -> tuple:
    spec = policy.config.obs
    gen = torch.Generator().manual_seed(0)
    return (
        spec.range_max * torch.rand(batch, spec.frames, spec.beams, generator=gen),
        torch.randn(batch, 2, generator=gen),
        torch.randn(batch, 2, generator=gen),
        torch.randn(batch, neighbours, 4, generator=gen),
        torch.ones(batch, neighbours, dtype=torch.bool),
    )


def export_onnx(policy: GnnPolicy, out: str | Path, source: str | Path | None = None) -> Path:
    """
    Write the actor of ``policy`` as an ONNX file (see the module docstring).

    :param policy: the loaded policy (its ``meta`` is copied into the file).
    :param out: the ``.onnx`` file to write (its folder must exist).
    :param source: the ``.pt`` file the policy came from, to record its SHA-256.
    :return: the path written.
    """
    import onnx  # only the export needs it

    out = Path(out)
    buf = io.BytesIO()
    dynamic = {'scan': {0: 'batch'}, 'goal': {0: 'batch'}, 'vel': {0: 'batch'},
               'nbr': {0: 'batch', 1: 'neighbours'}, 'nbr_mask': {0: 'batch', 1: 'neighbours'},
               'raw': {0: 'batch'}, 'path': {0: 'batch'}, 'k_rep': {0: 'batch'}}
    with torch.no_grad(), warnings.catch_warnings():
        # The TorchScript exporter's deprecation notice, and the tracer's note that the
        # velocity normalisation is a constant (it is: it comes from the config).
        warnings.simplefilter('ignore')
        torch.onnx.export(ActorGraph(policy), _example_inputs(policy), buf, dynamo=False,
                          input_names=list(INPUTS), output_names=list(OUTPUTS),
                          dynamic_axes=dynamic, opset_version=OPSET)
    model = onnx.load_from_string(buf.getvalue())
    meta = {'format': ONNX_FORMAT, 'config': json.dumps(policy.config.to_dict()),
            'meta': json.dumps(getattr(policy, 'meta', {}) or {})}
    if source is not None:
        meta['source_sha256'] = hashlib.sha256(Path(source).read_bytes()).hexdigest()
    for key, value in meta.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    model.producer_name = 'gnn_rl_nav'
    onnx.checker.check_model(model)
    onnx.save(model, str(out))
    return out
