"""The navigator's parameter file, parameter table and launch file (no DDS involved)."""

import importlib.util
from pathlib import Path
import py_compile
import sys
import types

import pytest
import yaml

from gnn_rl_nav.ros import navigator_node as nn
from gnn_rl_nav.ros.health_output import OUTPUT_PARAMETERS
from gnn_rl_nav.ros.navigator_params import robot_limits
from gnn_rl_nav.ros.pose_input import POSE_PARAMETERS

REPO = Path(__file__).resolve().parents[1]
LAUNCH = REPO / 'launch' / 'fleet.launch.py'


def _yaml_parameters() -> dict:
    data = yaml.safe_load((REPO / 'config' / 'navigator.yaml').read_text())
    assert list(data) == ['/**'], 'one file for every namespace'
    return data['/**']['ros__parameters']


def test_navigator_yaml__lists_every_parameter_with_its_declared_type():
    params = _yaml_parameters()
    tables = nn.PARAMETERS + POSE_PARAMETERS + OUTPUT_PARAMETERS
    assert sorted(params) == sorted(spec.name for spec in tables)
    for spec in tables:
        value = params[spec.name]
        # ROS parameters are typed: 10 for a double parameter is refused at start-up.
        assert type(value) is type(spec.default), (spec.name, value, spec.default)
        if isinstance(value, list):
            assert all(type(v) is float for v in value), spec.name


def test_navigator_yaml__values_build_valid_settings():
    settings = nn.settings_from_values(_yaml_parameters(), 'tb3_0')
    assert settings.robot_name == 'tb3_0'
    assert settings.control_rate_hz == 10.0
    assert settings.cmd_vel_stamped is True
    assert settings.navigator.follower.max_lookahead == 0.8  # the yaml's value reaches the core
    assert settings.navigator.apf_max_shift == 0.3
    assert settings.navigator.apf_predict_s == 1.0


def test_parameters__every_descriptor_has_a_description_and_numbers_a_range_and_units():
    for spec in nn.PARAMETERS:
        desc = nn.describe(spec)
        assert desc.description, spec.name
        numeric = isinstance(spec.default, (int, float)) and not isinstance(spec.default, bool)
        if numeric:
            assert '[' in desc.description, f'{spec.name}: no units'
            assert desc.floating_point_range or desc.integer_range, f'{spec.name}: no range'
        if spec.choices:
            assert all(c in desc.description for c in spec.choices)


@pytest.mark.parametrize('change, match', [
    ({'d_safe': -1.0}, 'd_safe'),
    ({'method': 'dwa'}, 'method'),
    ({'k_rep_mode': 'auto'}, 'k_rep_mode'),
    ({'refine_solver': 'osqp'}, 'refine_solver'),
    ({'max_lin_vel': 0.3}, 'max_lin_vel'),  # above the burger's 0.22 m/s
    ({'max_ang_vel': 2.0, 'robot_model': 'waffle_pi'}, 'max_ang_vel'),  # waffle pi: 1.82
    ({'robot_model': 'custom'}, 'robot_radius'),  # custom needs its numbers
    ({'sensor_timeout_s': 0.0}, 'sensor_timeout_s'),
    ({'initial_pose': [0.0, 1.0]}, 'initial_pose'),
    ({'scan_mount': [-0.032, 0.0]}, 'scan_mount'),
    ({'scan_mount': [0.2, 0.0, 0.0]}, r'scan_mount .* more than 0\.105 m'),  # off a burger
    ({'scan_mount': [0.0, 0.0, 180.0]}, 'radians, not degrees'),
    ({'comm_radius': 0.0}, 'comm_radius'),
    ({'max_lookahead': 0.2}, 'max_lookahead'),  # below the follower's 0.3 m lookahead
    ({'apf_max_shift': 0.0}, 'apf_max_shift'),
    ({'apf_predict_s': -1.0}, 'apf_predict_s'),
    ({'d_safe': 0.1}, 'does not clear the robot itself'),  # burger R 0.105 m
    ({'d_safe': 0.2, 'robot_model': 'waffle_pi'}, r'radius 0\.22 m of robot_model waffle_pi'),
])
def test_settings_from_values__refuses_bad_values_naming_them(change, match):
    values = {**_yaml_parameters(), **change}
    with pytest.raises(ValueError, match=match):
        nn.settings_from_values(values, 'tb3_0')


def test_fleet_launch__compiles():
    py_compile.compile(str(LAUNCH), doraise=True)


class _Recorded:
    """Stand-in for a launch class: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _Config(_Recorded):
    def perform(self, context):
        return context.launch_configurations[self.args[0]]


class LaunchNode(_Recorded):
    """Stand-in for launch_ros's LifecycleNode."""


def load_launch_file(monkeypatch):
    """Import launch/fleet.launch.py against recording stand-ins of launch / launch_ros."""
    fake = {
        'launch': {'LaunchDescription': _Recorded},
        'launch.actions': {'DeclareLaunchArgument': _Recorded, 'EmitEvent': _Recorded,
                           'OpaqueFunction': _Recorded, 'RegisterEventHandler': _Recorded},
        'launch.events': {'matches_action': lambda action: ('matches', action)},
        'launch.substitutions': {'LaunchConfiguration': _Config},
        'launch_ros.actions': {'LifecycleNode': LaunchNode},
        'launch_ros.event_handlers': {'OnStateTransition': _Recorded},
        'launch_ros.events.lifecycle': {'ChangeState': _Recorded},
        'ament_index_python.packages': {
            'get_package_share_directory': lambda pkg: f'/opt/share/{pkg}'},
    }
    for name, attrs in fake.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('fleet_launch', LAUNCH)
    launch = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(launch)
    return launch


def test_fleet_launch__one_lifecycle_navigator_per_robot_configured_then_activated_once(
        monkeypatch):
    """Run the launch file against recording stand-ins of launch / launch_ros (not here)."""
    from lifecycle_msgs.msg import Transition

    launch = load_launch_file(monkeypatch)
    description = launch.generate_launch_description()
    actions = description.args[0]
    defaults = {a.args[0]: a.kwargs['default_value'] for a in actions[:-1]}
    assert defaults['params_file'] == '/opt/share/gnn_rl_nav/config/navigator.yaml'
    assert defaults['activate'] == 'true'
    context = types.SimpleNamespace(launch_configurations={
        **defaults, 'robots': 'tb3_0:0.0,0.0,0.0; tb3_1:2.0,-1.0,3.14', 'policy': ''})
    out = actions[-1].kwargs['function'](context)
    assert len(out) == 6  # per robot: the node, its activate-once handler, its configure
    for (node, handler, configure), (name, pose) in zip(
            [out[0:3], out[3:6]], [('tb3_0', [0.0, 0.0, 0.0]), ('tb3_1', [2.0, -1.0, 3.14])],
            strict=True):
        assert isinstance(node, LaunchNode) and node.kwargs['executable'] == 'navigator'
        assert node.kwargs['namespace'] == name and node.kwargs['name'] == 'navigator'
        params_file, overrides = node.kwargs['parameters']
        assert params_file == defaults['params_file']
        assert overrides == {'initial_pose': pose, 'robot_name': name, 'autostart': False}
        change = configure.kwargs['event'].kwargs
        assert change['transition_id'] == Transition.TRANSITION_CONFIGURE
        assert change['lifecycle_node_matcher'] == ('matches', node)
        on = handler.args[0].kwargs
        assert (on['target_lifecycle_node'], on['start_state'], on['goal_state'],
                on['handle_once']) == (node, 'configuring', 'inactive', True)
        [activate] = on['entities']
        assert activate.kwargs['event'].kwargs['transition_id'] == \
            Transition.TRANSITION_ACTIVATE
    context.launch_configurations['activate'] = 'false'
    assert len(actions[-1].kwargs['function'](context)) == 4  # nodes and configures only
    with pytest.raises(ValueError, match='name:x,y,yaw'):
        launch.parse_robots('tb3_0:1.0,2.0')


def test_start_up_checks__name_the_closest_parameter_and_match_params_file_keys(tmp_path):
    from gnn_rl_nav.ros.params import check_command_line, unknown_parameter_error

    assert unknown_parameter_error({'d_saef': 0.3}, nn.PARAMETER_NAMES) == \
        "unknown parameter 'd_saef'; did you mean 'd_safe'?"
    assert unknown_parameter_error({'d_safe': 0.3, 'use_sim_time': True},
                                   nn.PARAMETER_NAMES) == ''
    good = tmp_path / 'good.yaml'
    for key in ('/**', '/tb3_0/navigator', '/*/navigator', '/**/navigator'):
        good.write_text(f'{key}:\n  ros__parameters:\n    d_safe: 0.3\n')
        assert check_command_line(['--ros-args', '-r', '__ns:=/tb3_0', '--params-file',
                                   str(good)], 'navigator') == '', key
    good.write_text('/tb3_1/navigator:\n  ros__parameters:\n    d_safe: 0.3\n')
    assert 'no entry for this node (/tb3_0/navigator)' in check_command_line(
        ['--ros-args', '-r', '__ns:=/tb3_0', '--params-file', str(good)], 'navigator')


@pytest.mark.parametrize('model, d_safe', [('burger', 0.2), ('waffle', 0.315),
                                           ('waffle_pi', 0.315)])
def test_d_safe_zero__keeps_the_burgers_margin_beyond_each_models_body(model, d_safe):
    # d_safe is the robot centre's clearance: the waffle pi's 0.22 m radius is above the
    # burger's 0.2 m, so that would let its body touch what the refinement keeps clear of.
    values = {**_yaml_parameters(), 'robot_model': model}
    assert values['d_safe'] == 0.0  # the shipped default: the model's
    settings = nn.settings_from_values(values, 'tb3_0')
    assert settings.navigator.d_safe == pytest.approx(d_safe)
    assert settings.navigator.d_safe - settings.robot.radius == pytest.approx(0.2 - 0.105)
    assert nn.settings_from_values({**values, 'd_safe': 0.4}, 'tb3_0').navigator.d_safe == 0.4


@pytest.mark.parametrize('env, model, radius', [
    ({}, 'burger (TURTLEBOT3_MODEL unset)', 0.105),
    ({'TURTLEBOT3_MODEL': 'waffle_pi'}, 'waffle_pi (TURTLEBOT3_MODEL)', 0.22),
    ({'TURTLEBOT3_MODEL': 'waffle'}, 'waffle (TURTLEBOT3_MODEL)', 0.22),
    ({'TURTLEBOT3_MODEL': ' Burger '}, 'burger (TURTLEBOT3_MODEL)', 0.105),
])
def test_robot_model_auto__takes_the_turtlebot3_model_variable(env, model, radius):
    values = _yaml_parameters()
    assert values['robot_model'] == 'auto'  # the shipped default
    name, hard, lin, ang = robot_limits(values, env)
    assert name == model and hard.radius == radius
    assert (lin, ang) == (hard.max_lin_vel, hard.max_ang_vel)


def test_robot_model_auto__refuses_a_turtlebot3_model_it_does_not_know():
    with pytest.raises(ValueError, match="TURTLEBOT3_MODEL, which is 'waffle_pie'"):
        robot_limits(_yaml_parameters(), {'TURTLEBOT3_MODEL': 'waffle_pie'})
    # an explicit model does not read the variable; a speed above it names where it came from
    assert robot_limits({**_yaml_parameters(), 'robot_model': 'burger'},
                           {'TURTLEBOT3_MODEL': 'waffle_pie'})[0] == 'burger'
    with pytest.raises(ValueError, match=r'robot_model waffle_pi \(TURTLEBOT3_MODEL\)'):
        robot_limits({**_yaml_parameters(), 'max_ang_vel': 2.0},
                        {'TURTLEBOT3_MODEL': 'waffle_pi'})
