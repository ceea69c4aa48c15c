"""
What a navigator's control tick runs: the policy file, the observation spec and the core objects.

No ROS entities here (only the settings from :mod:`gnn_rl_nav.ros.navigator_params`): the node
builds a :class:`Pipeline` when it is configured and
swaps it as one object when a parameter change is accepted; a change the core refuses leaves
the running pipeline untouched.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from gnn_rl_nav.core.detour import Detours, DetourSettings
from gnn_rl_nav.core.observation import ObservationSpec
from gnn_rl_nav.core.runtime import load_navigator, OnnxNavigator, TorchNavigator, warm_up
from gnn_rl_nav.core.settings import default_policy_file, PolicyFileError
from gnn_rl_nav.ros.navigator_params import NodeSettings


def resolve_policy_file(policy: str, method: str) -> Path:
    """
    Return the policy file a setting names: the given path, or the shipped one.

    :raises PolicyFileError: when the shipped policy cannot be found (the message names it).
    """
    if policy:
        return Path(policy).expanduser()
    from gnn_rl_nav.resources import policy_path

    name = default_policy_file(method)
    try:
        return policy_path(name)
    except FileNotFoundError as exc:
        raise PolicyFileError(f'shipped policy file {name} not found: {exc}') from exc


@dataclass(frozen=True)
class Pipeline:
    """What a tick uses, swapped as one object when a parameter change is accepted."""

    settings: NodeSettings
    policy_file: Path
    spec: ObservationSpec  # the policy's scan spec with the node's K and comm radius
    navigator: OnnxNavigator | TorchNavigator  # numpy in, numpy out (core.runtime)
    detours: Detours | None  # the robot's detour state (core.detour); None when off


def build_pipeline(settings: NodeSettings, current: Pipeline | None = None) -> Pipeline:
    """
    Load (or reuse) the policy and build the core objects for ``settings``.

    :raises PolicyFileError: a missing or unusable policy file (the message names the file).
    :raises ValueError: settings the core refuses.
    """
    path = resolve_policy_file(settings.policy, settings.navigator.method)
    same = current is not None and current.settings.inference == settings.inference and \
        resolve_policy_file(current.settings.policy, current.settings.navigator.method) == path
    if same:
        navigator, used = current.navigator.with_settings(settings.navigator), current.policy_file
    else:
        navigator, used = load_navigator(path, settings.navigator, settings.inference)
        if navigator.backend == 'torch':
            import torch

            torch.set_num_threads(1)  # B = 1: threads cost more than they bring
    spec = replace(navigator.policy.config.obs, comm_radius=settings.comm_radius,
                   max_neighbours=settings.max_neighbours)
    warm_up(navigator, spec)  # kernels and solver now, not in the first tick; settings checked
    nav = settings.navigator
    detours = None
    if nav.detour:  # a parameter change keeps the robot's memory and detour when it can
        keep = current is not None and current.detours is not None \
            and current.detours.settings.robot_radius == nav.robot_radius \
            and current.spec == spec
        detours = current.detours if keep else \
            Detours(1, DetourSettings(robot_radius=nav.robot_radius), spec)
    return Pipeline(settings, used, spec, navigator, detours)
