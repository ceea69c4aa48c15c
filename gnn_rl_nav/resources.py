"""
Find the package's shared files (config/, policies/) however it was installed.

Lookup order, first hit wins:

1. the ament index (``share/gnn_rl_nav`` under ``AMENT_PREFIX_PATH``: colcon, or a venv whose
   prefix is on that path);
2. ``<sys.prefix>/share/gnn_rl_nav`` (``pip install .`` installs the data_files there);
3. the source tree next to this file (``pip install -e .`` installs no data_files).

Policies are package data as well, so ``gnn_rl_nav/policies`` is always a fallback for them.
This module never imports rclpy; ``ament_index_python`` is optional.
"""

from __future__ import annotations

import os
from pathlib import Path
import sys

PACKAGE = 'gnn_rl_nav'
_HERE = Path(__file__).resolve().parent
SOURCE_ROOT = _HERE.parent


def _share_dirs() -> list[Path]:
    dirs: list[Path] = []
    try:
        from ament_index_python.packages import get_package_share_directory

        dirs.append(Path(get_package_share_directory(PACKAGE)))
    except Exception:  # noqa: BLE001 - not found or ament_index missing: try the next place
        pass
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / 'share' / PACKAGE)
    dirs.append(Path(sys.prefix) / 'share' / PACKAGE)
    dirs.append(SOURCE_ROOT)
    return dirs


def find_file(relative: str) -> Path:
    """
    Return the first existing ``share/gnn_rl_nav/<relative>`` (see the module docstring).

    :param relative: a path such as ``config/navigator.yaml`` or ``policies/gnn-rl-apf.pt``.
    :raises FileNotFoundError: naming every place that was searched.
    """
    candidates = [d / relative for d in _share_dirs()]
    if relative.startswith('policies/'):
        candidates.append(_HERE / relative)
    for path in candidates:
        if path.exists():
            return path
    searched = ', '.join(str(c) for c in candidates)
    raise FileNotFoundError(f'{relative} not found; searched: {searched}')


def config_path(name: str) -> Path:
    """Path of ``config/<name>``, e.g. ``config_path('scenarios/circle.yaml')``."""
    return find_file(f'config/{name}')


def policy_path(name: str) -> Path:
    """Path of a shipped policy, e.g. ``policy_path('gnn-rl-apf.pt')``."""
    return find_file(f'policies/{name}')
