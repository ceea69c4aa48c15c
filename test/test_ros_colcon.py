"""
``colcon build`` of the package puts ``navigator`` where ``ros2 run gnn_rl_nav navigator`` looks.

The workspace is a copy of this repository under a temp dir (the build writes nothing here); the
built executable then runs from the sourced install space, against an isolated ROS domain.
"""

import importlib.util
from pathlib import Path
import shutil
import subprocess
import sys

import pytest
from ros_helpers import (
    PLUMBING_METHOD,
    REPO,
    SHIPPED_POLICY,
    wait_until,
)

pytestmark = pytest.mark.slow

COLCON = Path(sys.executable).parent / 'colcon'
IGNORE = shutil.ignore_patterns('.git', '.venv', 'build', 'install', 'log', 'out', 'runs',
                                'checkpoints', '*.egg-info', '__pycache__', '.pytest_cache',
                                '.ruff_cache', '*.so')  # (*.so: colcon compiles its own)


def _workspace(tmp_path: Path) -> Path:
    ws = tmp_path / 'ws'
    shutil.copytree(REPO, ws / 'src' / 'gnn_rl_nav', ignore=IGNORE)
    return ws


def _sourced(ws: Path, command: str, env: dict, timeout: float = 120.0):
    """Run ``command`` in bash after ``source install/setup.bash``, as a user would."""
    return subprocess.run(['bash', '-c', f'source install/setup.bash && {command}'], cwd=ws,
                          env=env, capture_output=True, text=True, timeout=timeout)


@pytest.mark.skipif(importlib.util.find_spec('colcon_core') is None or not COLCON.exists(),
                    reason='colcon is not installed (pip install colcon-common-extensions)')
def test_colcon_build__installs_navigator_under_lib_and_it_runs(ros, tmp_path,
                                                                 untrained_policy):
    ws = _workspace(tmp_path)
    env = {**ros.env, 'COLCON_HOME': str(tmp_path / 'colcon_home')}
    done = subprocess.run(
        [str(COLCON), '--log-base', 'log', 'build', '--base-paths', 'src',
         '--event-handlers', 'console_cohesion+'],
        cwd=ws, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    prefix = ws / 'install' / 'gnn_rl_nav'
    exe = prefix / 'lib' / 'gnn_rl_nav' / 'navigator'
    assert exe.is_file(), sorted(p.name for p in (prefix / 'lib').rglob('*'))
    share = prefix / 'share' / 'gnn_rl_nav'
    for rel in ('package.xml', 'config/navigator.yaml', 'launch/fleet.launch.py'):
        assert (share / rel).is_file(), rel
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'gnn_rl_nav').is_file()

    # The sourced environment imports the installed copy and finds the installed share.
    probe = _sourced(ws, f'{sys.executable} -c "import gnn_rl_nav.ros.navigator_node as m; '
                         'from gnn_rl_nav.resources import config_path; '
                         'from gnn_rl_nav.core.refine import kernels; '
                         "print(m.__file__); print(config_path('navigator.yaml')); "
                         'print(kernels.get().name)"', env)
    assert probe.returncode == 0, probe.stderr
    module_file, config_file, kernel = probe.stdout.split()
    assert Path(module_file).is_relative_to(ws / 'install'), module_file
    assert Path(config_file) == share / 'config' / 'navigator.yaml'
    # the build compiled the refinement's C kernels into the install space (a compiler is here)
    if shutil.which('cc') or shutil.which('gcc'):
        built = sorted((ws / 'install').rglob('_ckernels*.so'))
        assert kernel == 'c' and built, (kernel, done.stdout[-2000:])

    # Self-check: the installed executable starts with the installed parameter file (and the
    # installed shipped policy once there is one), reports its status on the namespaced
    # topic, and ends cleanly on SIGINT.
    shipped = (share / 'policies' / SHIPPED_POLICY.name).is_file()
    policy_args = '' if shipped else f'-p policy:={untrained_policy} -p method:={PLUMBING_METHOD}'
    status = ros.session.status('/tb3_9')
    proc = subprocess.Popen(
        ['bash', '-c', f'source install/setup.bash && exec {exe} --ros-args -r __ns:=/tb3_9 '
                       f'--params-file {share / "config" / "navigator.yaml"} {policy_args}'],
        cwd=ws, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        wait_until(lambda: status.last() is not None or proc.poll() is not None, 90.0,
                   'the status of the colcon-built navigator')
        assert proc.poll() is None, proc.communicate()[0]
        assert status.last()['state'] == 'idle'
        assert status.last()['robot'] == 'tb3_9'
        if shipped:
            # the file it runs: the exported actor installed beside the shipped checkpoint
            assert status.last()['policy'] == str(
                share / 'policies' / SHIPPED_POLICY.with_suffix('.onnx').name)
    finally:
        proc.send_signal(2)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
