"""ament_python package gnn_rl_nav: installs with pip or colcon."""

from glob import glob
import os

from setuptools import Extension, find_packages, setup

PACKAGE = 'gnn_rl_nav'

# What the navigator node needs on a robot (`pip install .[robot]`, requirements-robot.txt): the
# exported policy on onnxruntime, numpy, the refinement (DAQP for the default
# `refine_solver: sqp`, CasADi/Ipopt for `ipopt`), YAML for the parameter-file check. No torch:
# it stays with training, the simulator and the tools below.
ROBOT_REQUIRES = ['numpy', 'onnxruntime', 'casadi', 'daqp', 'pyyaml']
# Training, simulator, evaluation, export, bags and figures (a workstation; `make` installs it).
FULL_REQUIRES = [
    'setuptools',
    'torch==2.13.0',
    'onnx',
    'matplotlib',
    'tqdm',
    'mcap',
    'mcap-ros2-support',
    'rosbags',
]


# The sqp refinement's inner loops in C (gnn_rl_nav/core/refine/_ckernels.c): built where a C
# compiler and the Python headers are (optional: without them the install goes on and the
# refinement runs its numpy kernels, the same answers, slower). No fused multiply-add, so that
# the C loops give numpy's values bit for bit on every platform (aarch64 contracts by default).
CKERNELS = Extension(PACKAGE + '.core.refine._ckernels', ['gnn_rl_nav/core/refine/_ckernels.c'],
                     extra_compile_args=['-O2', '-ffp-contract=off', '-fno-fast-math'],
                     optional=True)


def _tree(src: str, dst_root: str) -> list:
    """List (install_dir, [files]) pairs that mirror the folder ``src`` under ``dst_root``."""
    pairs = []
    for folder, _, files in os.walk(src):
        paths = [os.path.join(folder, f) for f in sorted(files)]
        if paths:
            pairs.append((os.path.join(dst_root, folder), paths))
    return pairs


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    ext_modules=[CKERNELS],
    package_data={PACKAGE: ['policies/*.pt', 'policies/*.onnx', 'policies/*.md',
                           'policies/*.json']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/launch', glob('launch/*.py')),
        ('share/' + PACKAGE + '/policies', glob(PACKAGE + '/policies/*')),
    ]
    + [(os.path.join('share', PACKAGE, d), f) for d, f in _tree('config', '')],
    install_requires=ROBOT_REQUIRES,
    extras_require={
        'robot': [],  # the navigator node alone: install_requires is that set already
        'full': FULL_REQUIRES,
        'test': FULL_REQUIRES + ['pytest', 'ruff', 'colcon-common-extensions'],
        'orca': ['pyrvo2-danieldugas'],
        'train': FULL_REQUIRES + ['tensorboard'],
    },
    zip_safe=False,
    maintainer='gnn_rl_nav developers',
    maintainer_email='dev@gnn-rl-nav.invalid',
    description='Decentralized GNN + PPO + APF + Lagrangian navigation for Turtlebot3 fleets.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'navigator = gnn_rl_nav.ros.navigator_main:main',
            'fake_robot = gnn_rl_nav.ros.fake_robot_node:main',
            'gnn-rl-nav = gnn_rl_nav.cli:main',
        ],
    },
)
