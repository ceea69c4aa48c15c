"""
Start one gnn_rl_nav navigator per Turtlebot3 namespace (ROS 2 Jazzy).

    ros2 launch gnn_rl_nav fleet.launch.py robots:='tb3_0:0.0,0.0,0.0;tb3_1:2.0,0.0,3.1416'

``robots`` lists ``name:x,y,yaw`` entries separated by ``;``: each robot's namespace (which is
also its name on ``/fleet/states``) and its ``initial_pose`` in the shared world frame [m, m,
rad]. Every navigator reads the same parameter file (keyed ``/**``, default
``share/gnn_rl_nav/config/navigator.yaml``). On a fleet each robot usually runs its own
navigator (``ros2 run gnn_rl_nav navigator --ros-args -r __ns:=/tb3_0 ...``); this file starts
several from one machine, e.g. for a simulator or a shared base station.

The navigators are managed (lifecycle) nodes: this file starts each with ``autostart: false``,
configures it at once and activates it when it reaches ``inactive`` (once: an operator's later
``ros2 lifecycle set /tb3_0/navigator deactivate`` is not undone). ``activate:=false`` leaves
them configured and inactive, for an operator or a fleet manager to activate in step.
Untested here (no launch on this machine): the tests run it against stand-ins of launch.

``pose_source:=localization`` makes every navigator take its world pose from its localizer's
fixes (``/<robot>/amcl_pose``; ``localization_topic:=pose`` for slam_toolbox) instead of
``initial_pose`` composed with odometry; the poses in ``robots`` are then only used until the
first fix (no motion before it). '' (default) leaves both to the parameter file.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition

PACKAGE = 'gnn_rl_nav'
DEFAULT_ROBOTS = 'tb3_0:0.0,0.0,0.0;tb3_1:2.0,0.0,3.141593'


def parse_robots(text: str) -> list:
    """Parse ``'name:x,y,yaw;name:x,y,yaw'`` into ``[(name, [x, y, yaw]), ...]``."""
    robots = []
    for entry in filter(None, (e.strip() for e in text.split(';'))):
        name, sep, pose = entry.partition(':')
        values = [float(v) for v in pose.split(',')] if sep else []
        if not name.strip() or len(values) != 3:
            raise ValueError(f'robot entry {entry!r} is not name:x,y,yaw')
        robots.append((name.strip().strip('/'), values))
    if not robots:
        raise ValueError('robots is empty')
    names = [n for n, _ in robots]
    if len(set(names)) != len(names):
        raise ValueError(f'robot names must be unique, got {names}')
    return robots


def _navigators(context, *args, **kwargs):
    params_file = LaunchConfiguration('params_file').perform(context)
    policy = LaunchConfiguration('policy').perform(context)
    pose_source = LaunchConfiguration('pose_source').perform(context)
    localization_topic = LaunchConfiguration('localization_topic').perform(context)
    activate = LaunchConfiguration('activate').perform(context).lower() in ('true', '1')
    actions = []
    for name, pose in parse_robots(LaunchConfiguration('robots').perform(context)):
        overrides = {'initial_pose': pose, 'robot_name': name, 'autostart': False}
        if policy:
            overrides['policy'] = policy
        if pose_source:
            overrides['pose_source'] = pose_source
        if localization_topic:
            overrides['localization_topic'] = localization_topic
        node = LifecycleNode(package=PACKAGE, executable='navigator', name='navigator',
                             namespace=name, output='screen',
                             parameters=[params_file, overrides])
        actions.append(node)
        if activate:  # configuring -> inactive, once: then activate
            actions.append(RegisterEventHandler(OnStateTransition(
                target_lifecycle_node=node, start_state='configuring', goal_state='inactive',
                handle_once=True, entities=[_transition(node, Transition.TRANSITION_ACTIVATE)])))
        actions.append(_transition(node, Transition.TRANSITION_CONFIGURE))
    return actions


def _transition(node, transition_id: int):
    return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node),
                                       transition_id=transition_id))


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)
    return LaunchDescription([
        DeclareLaunchArgument('robots', default_value=DEFAULT_ROBOTS,
                              description='name:x,y,yaw entries separated by ;'),
        DeclareLaunchArgument('params_file',
                              default_value=os.path.join(share, 'config', 'navigator.yaml'),
                              description='navigator parameter file (keyed /**)'),
        DeclareLaunchArgument('policy', default_value='',
                              description="policy file; '' = the shipped one"),
        DeclareLaunchArgument('pose_source', default_value='',
                              description="odom | localization; '' = the parameter file's"),
        DeclareLaunchArgument('localization_topic', default_value='',
                              description="fix topic of each robot (amcl_pose, slam_toolbox: "
                                          "pose); '' = the parameter file's"),
        DeclareLaunchArgument('activate', default_value='true',
                              description='activate each navigator once configured; false: '
                                          'leave them inactive'),
        OpaqueFunction(function=_navigators),
    ])
