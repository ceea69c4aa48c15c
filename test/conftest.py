"""
Fixtures of every test module (pytest finds them here: no imports in the test files).

* ``ros``: one test's isolated ROS (a held domain id, the pytest process's rclpy session, the
  processes it starts, stopped and their output printed at the end; see ``ros_helpers.Ros``);
* ``session``: the pytest process's rclpy session in a held domain id, for tests that build
  their own nodes (``ros_helpers.RosSession``);
* ``untrained_policy``: a real policy file with untrained weights (plumbing tests);
* ``shipped_policy``: the shipped trained policy, or ``GNN_RL_NAV_TEST_POLICY``; skips the test
  when there is none.

rclpy is imported only by the tests that use ``ros`` (through ``ros_helpers``).
"""

import os
from pathlib import Path

import pytest

# On this project's VMs a halted vCPU wakes up late: with the machine idle, a navigator's
# commands reached a test in bursts 0.6-0.75 s apart and the watchdog and replay tests failed;
# with one core kept busy they passed (measured 2026-12-15 on test_ros_node's sensor-timeout
# test). The DDS tests time the node, not the hypervisor, so while they run one nice-19
# spinner keeps a vCPU awake (it yields to every other process). GNN_RL_NAV_NO_SPINNER=1
# turns it off.
SPINNER = 'import os\nos.nice(19)\nwhile True:\n    pass\n'


@pytest.fixture(scope='session')
def _awake_cpu():
    if os.environ.get('GNN_RL_NAV_NO_SPINNER'):
        yield
        return
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, '-c', SPINNER])
    try:
        yield
    finally:
        proc.kill()
        proc.wait(timeout=10)


@pytest.fixture
def ros(tmp_path, _awake_cpu):
    """Give one test an isolated ROS domain (see ``ros_helpers.Ros``)."""
    from ros_helpers import isolated_domain, Ros

    with isolated_domain() as domain_id:
        env = Ros(domain_id, tmp_path)
        try:
            yield env
        finally:
            env.close()


@pytest.fixture
def session(_awake_cpu):
    """Give one test an rclpy session in an isolated ROS domain (see ``ros_helpers``)."""
    from ros_helpers import isolated_domain, RosSession

    with isolated_domain() as domain_id:
        s = RosSession(domain_id)
        try:
            yield s
        finally:
            s.close()


@pytest.fixture(scope='session')
def untrained_policy(tmp_path_factory) -> Path:
    """Write a real policy file with untrained weights: for plumbing tests, not driving ones."""
    import torch

    from gnn_rl_nav.core.policy import GnnPolicy, PolicyConfig

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp('policy') / 'untrained.pt'
    GnnPolicy(PolicyConfig()).save(path, meta={'note': 'untrained, for ROS plumbing tests'})
    return path


@pytest.fixture
def shipped_policy() -> Path:
    """
    Return the shipped trained policy; the driving tests skip until it exists.

    ``GNN_RL_NAV_TEST_POLICY=FILE`` drives with a candidate policy instead (to check a trained
    policy before shipping it).
    """
    candidate = os.environ.get('GNN_RL_NAV_TEST_POLICY')
    if candidate:
        return Path(candidate)
    from gnn_rl_nav.apps.fleet import shipped_policy as shipped

    path = shipped()
    if path is None:
        pytest.skip('no shipped policy yet')
    return path
