"""
The TF pose source (``pose_source: localization``, ``localization_input: tf``), issue 15.

tf2_ros is not in the PyPI wheels this project is tested with, so its lookups cannot run here:
this tests the conversion of a transform into a fix, and that a navigator asked for the TF
source where tf2_ros is missing refuses to start with one line saying what to install.
"""

import importlib.util
import math

from geometry_msgs.msg import TransformStamped
import pytest

from gnn_rl_nav.ros import conversions as conv
from gnn_rl_nav.ros.tf_pose import fix_from_transform


def test_tf_pose__a_transform_becomes_an_exact_world_fix_at_its_stamp():
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = 'map', 'base_footprint'
    t.header.stamp.sec, t.header.stamp.nanosec = 12, 500_000_000
    t.transform.translation.x, t.transform.translation.y = 1.5, -2.0
    t.transform.rotation = conv.quaternion_from_yaw(2.0)
    fix = fix_from_transform(t)
    assert fix.stamp == 12.5 and fix.pose[:2] == (1.5, -2.0)
    assert fix.pose[2] == pytest.approx(2.0)
    assert fix.var_xy == (0.0, 0.0) and fix.var_yaw == 0.0  # a TF lookup replaces the pose
    t.header.stamp.sec = t.header.stamp.nanosec = 0
    assert math.isnan(fix_from_transform(t).stamp)  # "now", as an unstamped fix
    t.transform.translation.x = math.nan
    with pytest.raises(ValueError, match='non-finite'):
        fix_from_transform(t)


@pytest.mark.skipif(importlib.util.find_spec('tf2_ros') is not None,
                    reason='tf2_ros is installed: the TF source starts instead')
def test_navigator__tf_pose_source_without_tf2_refuses_start_up_saying_what_to_install(ros):
    proc = ros.navigator('/tb3_tf', {'pose_source': 'localization',
                                     'localization_input': 'tf'})
    assert proc.wait(timeout=60.0) == 2
    err = proc.stderr().strip().splitlines()
    assert len(err) == 1 and 'tf2_ros' in err[0] and 'localization_input topic' in err[0], err
