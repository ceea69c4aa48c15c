"""The shipped policies load with the spec their model cards state."""

import json
import re

import pytest

from gnn_rl_nav.core.navigator import default_policy_file, METHODS
from gnn_rl_nav.core.observation import ObservationSpec
from gnn_rl_nav.core.policy import GnnPolicy
from gnn_rl_nav.resources import policy_path


@pytest.mark.parametrize('name', ['gnn-rl', 'gnn-rl-apf'])
def test_shipped_policy__loads_and_matches_its_model_card(name):
    path = policy_path(f'{name}.pt')
    card = path.with_suffix('.md').read_text()
    policy = GnnPolicy.load(path, expect=ObservationSpec())
    spec = json.loads(re.search(r'\*\*Observation spec:\*\* (\{.*\})', card).group(1))
    assert spec == policy.config.to_dict()['obs']
    points = int(re.search(r'\*\*Path:\*\* (\d+) points', card).group(1))
    assert points == policy.config.path_points
    assert policy.meta['method'] == name
    assert f'{policy.meta["robot_steps"]:,} robot-steps' in card
    assert path.stat().st_size < 5_000_000  # a few MB at most


def test_shipped_policy__every_method_has_a_default_file():
    for method in METHODS:
        assert policy_path(default_policy_file(method)).is_file()
