"""
A result of :func:`gnn_rl_nav.eval.harness.run_eval` on its way out.

The plain-text table in the paper's column order (:func:`format_table`) and the JSON
(:func:`to_json`, :func:`save_json`: trajectories left out, NaN written as null).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np


def _pct(x) -> str:
    return '-' if x is None or (isinstance(x, float) and math.isnan(x)) else f'{100 * x:.2f}'


def _num(x, fmt: str) -> str:
    return '-' if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


TABLE_COLUMNS = (
    'Method', 'Success Rate (%) (collision)', 'Average Trajectory Length (m)',
    'Average Time Step', 'Average Time Cost (ms/decision)', 'Timeout (%)',
    'Episode Success (%)', 'Extra Distance (%)', 'Decision p50 / p99 (ms)',
)


def table_row(r: dict) -> list[str]:
    """One result as the cells of :data:`TABLE_COLUMNS`."""
    return [
        r['method'],
        f'{_pct(r["success_rate"])} ({_pct(r["collision_rate"])})',
        _num(r['avg_trajectory_length_m'], '.3f'),
        _num(r['avg_time_steps'], '.1f'),
        _num(r['decision_ms_mean'], '.3f'),
        _pct(r['timeout_rate']),
        _pct(r['episode_success_rate']),
        _pct(r['extra_distance_ratio']),
        f'{_num(r["decision_ms_p50"], ".3f")} / {_num(r["decision_ms_p99"], ".3f")}',
    ]


def format_table(results: list[dict]) -> str:
    """Plain-text table in the paper's column order, then the other metrics."""
    rows = [list(TABLE_COLUMNS)] + [table_row(r) for r in results]
    widths = [max(len(row[i]) for row in rows) for i in range(len(TABLE_COLUMNS))]
    lines = ['  '.join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
             for row in rows]
    lines.insert(1, '  '.join('-' * w for w in widths))
    return '\n'.join(lines)


def _jsonable(value):
    if isinstance(value, float):
        return None if math.isnan(value) or math.isinf(value) else value
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return _jsonable(value.item())
    return value


def to_json(result: dict) -> str:
    """Serialise a result as JSON (trajectories left out, NaN written as null)."""
    data = {k: v for k, v in result.items() if k != 'trajectories'}
    return json.dumps(_jsonable(data), indent=2, allow_nan=False) + '\n'


def save_json(result: dict, path: str | Path) -> Path:
    """Write :func:`to_json` to ``path`` (parent folders created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(to_json(result), encoding='utf-8')
    return path
