"""
The exported actor (``.onnx``, see :mod:`gnn_rl_nav.core.export`) run with onnxruntime: no torch.

:class:`OnnxPolicy` loads a file written by ``gnn-rl-nav export``, checks it like
:meth:`GnnPolicy.load <gnn_rl_nav.core.policy.GnnPolicy.load>` checks a ``.pt`` (format,
config, observation spec, path points; a mismatch raises
:class:`~gnn_rl_nav.core.settings.PolicyFileError` naming the file), and maps numpy
observations to the deterministic raw action, the path and ``k_rep``. One onnxruntime thread
that does not spin: a robot runs one decision of one row per tick, and a spinning pool would
burn the core it shares with the LiDAR driver.

``load(..., single_row=True)`` (what the navigator node asks for) adds a second session of the
same file with the batch fixed to 1 and the neighbour count to the spec's ``max_neighbours``
(what :func:`~gnn_rl_nav.core.runtime.build_observation` always gives): with every shape known,
onnxruntime folds the graph's shape arithmetic (Shape, Gather, Range, Expand, ... of the dynamic
export) away, ~300 nodes to ~180, and one decision costs ~0.6x the CPU (issue 14). Rows of that
shape go to it, any other shape to the dynamic session, which is then built on first use (a
node never needs it: ~60 ms of start-up CPU saved); both give the same numbers
(``test/test_export.py``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gnn_rl_nav.core.observation import ObservationSpec
from gnn_rl_nav.core.settings import PolicyConfig, PolicyFileError

ONNX_FORMAT = 'gnn_rl_nav.policy.onnx/1'
INPUTS = ('scan', 'goal', 'vel', 'nbr', 'nbr_mask')
OUTPUTS = ('raw', 'path', 'k_rep')


def onnx_beside(path: str | Path) -> Path:
    """Return the ``.onnx`` that ``gnn-rl-nav export`` writes for a ``.pt`` (same stem)."""
    return Path(path).with_suffix('.onnx')


class OnnxPolicy:
    """The actor of a policy file as an onnxruntime session (see the module docstring)."""

    def __init__(self, session, config: PolicyConfig, meta: dict, path: Path,
                 source_sha256: str | None = None, single=None):
        self._session = session  # the dynamic-shape session, or None until first needed
        self.single = single  # the batch-1 session with fixed shapes, or None
        self.config = config
        self.meta = meta
        self.path = path
        self.source_sha256 = source_sha256

    @classmethod
    def load(cls, path: str | Path, expect: ObservationSpec | None = None,
             path_points: int | None = None, single_row: bool = False) -> 'OnnxPolicy':
        """
        Load an exported policy; refuse one that is corrupt or does not match.

        :param expect: the observation spec the caller will feed; every field must match.
        :param path_points: the number of path points the caller expects, if it cares.
        :param single_row: also build the fixed-shape batch-1 session (module docstring).
        :raises PolicyFileError: naming the file and what is wrong or differs.
        """
        path = Path(path)
        if not path.is_file():
            raise PolicyFileError(f'policy file {path} does not exist')
        fixed = None
        if single_row:  # (the sizes are overrides by name: a graph without them ignores them)
            fixed = {'batch': 1, 'neighbours': ObservationSpec().max_neighbours
                     if expect is None else expect.max_neighbours}
        try:
            session = _session(path, fixed)
        except Exception as exc:  # noqa: BLE001 - any unreadable file gets the same clear error
            raise PolicyFileError(f'policy file {path} is not a readable ONNX model: {exc}') \
                from exc
        props = session.get_modelmeta().custom_metadata_map
        if props.get('format') != ONNX_FORMAT:
            raise PolicyFileError(f'policy file {path} is not a {ONNX_FORMAT} file '
                                  f'(write one with gnn-rl-nav export)')
        names_in = tuple(i.name for i in session.get_inputs())
        names_out = tuple(o.name for o in session.get_outputs())
        if names_in != INPUTS or names_out != OUTPUTS:
            raise PolicyFileError(f'policy file {path} has inputs {names_in} and outputs '
                                  f'{names_out}, expected {INPUTS} and {OUTPUTS}')
        try:
            config = PolicyConfig(**json.loads(props['config']))
            meta = json.loads(props.get('meta', '{}'))
        except (KeyError, TypeError, ValueError) as exc:
            raise PolicyFileError(f'policy file {path} has a bad config: {exc}') from exc
        if expect is not None and config.obs != expect:
            diffs = [f'{k}: file {getattr(config.obs, k)} != expected {getattr(expect, k)}'
                     for k in expect.__dataclass_fields__
                     if getattr(expect, k) != getattr(config.obs, k)]
            raise PolicyFileError(
                f'policy file {path} has a different observation spec ({"; ".join(diffs)})')
        if path_points is not None and config.path_points != path_points:
            raise PolicyFileError(f'policy file {path} has {config.path_points} path points, '
                                  f'expected {path_points}')
        if not single_row:
            return cls(session, config, meta, path, props.get('source_sha256'))
        if fixed['neighbours'] != config.obs.max_neighbours:  # (expect is None: the file's)
            session = _session(path, {'batch': 1, 'neighbours': config.obs.max_neighbours})
        return cls(None, config, meta, path, props.get('source_sha256'), single=session)

    @property
    def session(self):
        """The dynamic-shape session (built on first use where ``single_row`` loaded one)."""
        if self._session is None:
            self._session = _session(self.path)
        return self._session

    def act(self, scan: np.ndarray, goal: np.ndarray, vel: np.ndarray, nbr: np.ndarray,
            nbr_mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Deterministic action of B robots (the shapes and units of the module docstring).

        :return: raw action (B, 2n+1), path (B, n, 2) robot frame [m], k_rep (B,) [m^3].
        """
        feed = {'scan': np.ascontiguousarray(scan, dtype=np.float32),
                'goal': np.ascontiguousarray(goal, dtype=np.float32),
                'vel': np.ascontiguousarray(vel, dtype=np.float32),
                'nbr': np.ascontiguousarray(nbr, dtype=np.float32).reshape(len(scan), -1, 4),
                'nbr_mask': np.ascontiguousarray(nbr_mask, dtype=bool).reshape(len(scan), -1)}
        if self.single is not None and feed['nbr'].shape[:2] == (
                1, self.config.obs.max_neighbours):
            session = self.single
        else:
            session = self.session
        raw, path, k_rep = session.run(None, feed)
        return raw, path, k_rep


def _session(path: Path, fixed: dict | None = None):
    """One onnxruntime session of ``path`` on one non-spinning thread; ``fixed``: dim sizes."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.add_session_config_entry('session.intra_op.allow_spinning', '0')
    options.log_severity_level = 3  # errors only
    for name, size in (fixed or {}).items():
        options.add_free_dimension_override_by_name(name, size)
    return ort.InferenceSession(str(path), options, providers=['CPUExecutionProvider'])
