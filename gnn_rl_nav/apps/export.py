"""
``gnn-rl-nav export``: a policy's actor as ONNX, the file the robot's navigator runs.

``gnn-rl-nav export --policy gnn_rl_nav/policies/gnn-rl-apf.pt`` writes
``gnn_rl_nav/policies/gnn-rl-apf.onnx`` (``--out`` to write it elsewhere); ``--policy`` also
takes a shipped policy's name (``gnn-rl-apf``). See :mod:`gnn_rl_nav.core.export` for the
graph and :mod:`gnn_rl_nav.core.onnx_policy` for how the node loads it.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def resolve(policy: str) -> Path:
    """Return a policy file, or the shipped policy of that name (``gnn-rl-apf``, ``gnn-rl.pt``)."""
    path = Path(policy).expanduser()
    if path.is_file():
        return path
    from gnn_rl_nav.resources import policy_path

    name = policy if policy.endswith('.pt') else f'{policy}.pt'
    try:
        return policy_path(name)
    except FileNotFoundError:
        raise FileNotFoundError(f'policy {policy!r} is neither a file nor a shipped policy') \
            from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='gnn-rl-nav export', description=__doc__.split('\n')[1])
    parser.add_argument('--policy', required=True, help='policy .pt file or shipped name')
    parser.add_argument('--out', default=None,
                        help='ONNX file to write (default: beside the policy, .onnx)')
    args = parser.parse_args(argv)
    from gnn_rl_nav.core.export import export_onnx
    from gnn_rl_nav.core.onnx_policy import onnx_beside
    from gnn_rl_nav.core.policy import GnnPolicy

    source = resolve(args.policy)
    out = Path(args.out) if args.out else onnx_beside(source)
    if not out.parent.is_dir():
        raise FileNotFoundError(f'output folder {out.parent} does not exist')
    export_onnx(GnnPolicy.load(source), out, source=source)
    print(f'wrote {out} ({out.stat().st_size / 1e6:.2f} MB) from {source}')
    return 0
