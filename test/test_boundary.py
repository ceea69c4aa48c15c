"""The ROS-free core never imports rclpy or message packages."""

import importlib
import pkgutil
import subprocess
import sys

import gnn_rl_nav

ROS_FREE = ('core', 'sim', 'train', 'eval')


def test_core_sim_train_eval__import_without_rclpy_or_messages():
    modules = []
    for sub in ROS_FREE:
        pkg = importlib.import_module(f'gnn_rl_nav.{sub}')
        modules += [f'gnn_rl_nav.{sub}.{m.name}' for m in pkgutil.iter_modules(pkg.__path__)]
    assert any(m.startswith('gnn_rl_nav.core.') for m in modules)
    blocked = ['rclpy', 'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'std_msgs',
               'visualization_msgs', 'rcl_interfaces']
    code = (
        'import sys\n'
        + ''.join(f'sys.modules[{b!r}] = None\n' for b in blocked)
        + ''.join(f'import {m}\n' for m in modules)
    )
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert gnn_rl_nav.__version__
