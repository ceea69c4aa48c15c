"""
``pose_source: localization`` in the navigator process: drifting odometry, late sparse fixes.

Two Turtlebot3 stand-ins whose wheel odometry drifts (it reads 3 % more distance than driven
and turns 0.03 rad/s more than the robot while it moves) drive to goals with the shipped policy:
``tb3_0`` with ``pose_source: localization`` gets ``amcl_pose`` fixes at 1-2 Hz, each the true
pose (plus 1 cm / 0.01 rad of noise) 0.1-0.3 s in the past, as AMCL sends them; ``tb3_1`` runs
on odometry alone. The shared fleet state of ``tb3_0`` stays within 5 cm of the truth and it
stops where it thinks it is; ``tb3_1``'s belief drifts off by more than that.
"""

from __future__ import annotations

import bisect
import math
import random
import threading
import time

from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from ros_helpers import (
    Tb3StandIn,
    wait_until,
    World,
)

from gnn_rl_nav.ros import conversions as conv

pytestmark = pytest.mark.slow

START_TIMEOUT = 90.0  # [s]
SCALE_BIAS = 1.03  # odometry distance / true distance
YAW_RATE_BIAS = 0.03  # [rad/s] added to the odometry's turn rate while the robot moves
FIX_NOISE = 0.01  # [m] and [rad], 1 sigma
TOLERANCE = 0.05  # [m] the fleet state against the truth
# The fleet state carries the pose of the newest odometry the tick had (20 Hz, plus delivery on
# a shared machine): it is compared with the truth of the last LAG_S before its stamp.
LAG_S = 0.3  # [s]


class DriftingStandIn(Tb3StandIn):
    """A stand-in whose odometry integrates a biased copy of the motion; truth kept by ROS time."""

    def __init__(self, *args, **kwargs):
        self._odom_pose = np.zeros(3)
        self._truth_t: list[float] = []
        self._truth: list[np.ndarray] = []
        self._truth_lock = threading.Lock()
        super().__init__(*args, **kwargs)

    def _ros_now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _step(self) -> None:
        before = self._last_step
        super()._step()
        dt = min(self._last_step - before, 0.1)
        with self._lock:
            v, w = self._vel
            pose = self._pose.copy()
        if v or w:
            x, y, yaw = self._odom_pose
            v, w = SCALE_BIAS * v, w + YAW_RATE_BIAS
            self._odom_pose = np.array((x + v * dt * math.cos(yaw + 0.5 * w * dt),
                                        y + v * dt * math.sin(yaw + 0.5 * w * dt),
                                        math.remainder(yaw + w * dt, 2 * math.pi)))
        with self._truth_lock:
            self._truth_t.append(self._ros_now())
            self._truth.append(pose)

    def truth_at(self, t: float) -> np.ndarray | None:
        """Return the true world pose at ROS time t [s] (linear between physics steps)."""
        with self._truth_lock:
            i = bisect.bisect_left(self._truth_t, t)
            if i == 0 or i >= len(self._truth_t):
                return None
            t0, t1 = self._truth_t[i - 1], self._truth_t[i]
            f = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
            a, b = self._truth[i - 1], self._truth[i]
            yaw = a[2] + f * math.remainder(b[2] - a[2], 2 * math.pi)
            return np.array((a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), yaw))

    def truth_between(self, t0: float, t1: float) -> np.ndarray:
        with self._truth_lock:
            i, j = bisect.bisect_left(self._truth_t, t0), bisect.bisect_right(self._truth_t, t1)
            return np.array(self._truth[i:j]).reshape(-1, 3)

    def _publish_odom(self) -> None:
        if not self.odom_enabled:
            return
        with self._lock:
            v, w = self._vel
        x, y, yaw = self._odom_pose
        msg = Odometry()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = 'odom'
        msg.child_frame_id = 'base_footprint'
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
        msg.pose.pose.orientation = conv.quaternion_from_yaw(float(yaw))
        msg.twist.twist.linear.x = SCALE_BIAS * v
        msg.twist.twist.angular.z = w + YAW_RATE_BIAS if (v or w) else 0.0
        self._odom_pub.publish(msg)


class FakeAmcl:
    """Publishes the true pose 0.1-0.3 s late at 1-2 Hz on ``<ns>/amcl_pose`` (a thread)."""

    def __init__(self, node, robot: DriftingStandIn, ns: str, seed: int = 1):
        self._robot = robot
        self._rng = random.Random(seed)
        self._pub = node.create_publisher(PoseWithCovarianceStamped, f'{ns}/amcl_pose', 5)
        self.sent = 0
        self.sent_at: list[float] = []  # time.monotonic() of each fix [s]
        self.enabled = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self._rng.uniform(0.5, 1.0)):
            if not self.enabled.is_set():
                continue
            stamp = self._robot._ros_now() - self._rng.uniform(0.1, 0.3)
            truth = self._robot.truth_at(stamp)
            if truth is None:
                continue
            msg = PoseWithCovarianceStamped()
            msg.header.frame_id = 'map'
            sec = math.floor(stamp)
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, int((stamp - sec) * 1e9)
            msg.pose.pose.position.x = float(truth[0] + self._rng.gauss(0, FIX_NOISE))
            msg.pose.pose.position.y = float(truth[1] + self._rng.gauss(0, FIX_NOISE))
            msg.pose.pose.orientation = conv.quaternion_from_yaw(
                float(truth[2] + self._rng.gauss(0, FIX_NOISE)))
            cov = [0.0] * 36
            cov[0] = cov[7] = cov[35] = FIX_NOISE ** 2
            msg.pose.covariance = cov
            self._pub.publish(msg)
            self.sent += 1
            self.sent_at.append(time.monotonic())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)


def _error(robot: DriftingStandIn, state: conv.FleetState) -> float | None:
    """Distance [m] of a fleet state to the nearest true pose in the LAG_S before its stamp."""
    truth = robot.truth_between(state.stamp - LAG_S, state.stamp + 0.02)
    if not len(truth):
        return None
    return float(np.min(np.hypot(truth[:, 0] - state.pose[0], truth[:, 1] - state.pose[1])))


def test_navigator__localization_fixes_keep_the_shared_state_on_the_truth_against_drift(
        ros, shipped_policy):
    world = World.room()
    robots = {'tb3_0': ((-2.0, 1.0, 0.0), (1.5, 1.0), 'localization'),
              'tb3_1': ((-2.0, -1.0, 0.0), (1.5, -1.0), 'odom')}
    fleet = ros.session.record(Odometry, '/fleet/states', qos_profile_sensor_data,
                               convert=conv.fleet_state_from_msg)
    stand_ins, statuses, procs = {}, {}, {}
    for name, (start, _, source) in robots.items():
        ns = f'/{name}'
        stand_ins[name] = ros.session.add(DriftingStandIn(ros.session.context, world, ns, start))
        statuses[name] = ros.session.status(ns)
        # tb3_0's hand-measured initial_pose is 30 cm off: the first fix replaces it.
        initial = [start[0] + 0.3, start[1], start[2]] if source == 'localization' \
            else list(start)
        procs[name] = ros.navigator(ns, {'policy': str(shipped_policy), 'initial_pose': initial,
                                         'pose_source': source, 'localization_timeout_s': 3.0})
    amcl = FakeAmcl(ros.session.node, stand_ins['tb3_0'], '/tb3_0')
    try:
        for name, status in statuses.items():
            wait_until(lambda s=status, p=procs[name]: s.last() is not None or not p.alive(),
                       START_TIMEOUT, f'the first status of {name}')
            assert procs[name].alive(), procs[name].output()
        # No fix yet: tb3_0 does not drive and does not claim a pose on /fleet/states.
        stand_ins['tb3_0'].send_goal(*robots['tb3_0'][1])
        statuses['tb3_0'].wait_for(
            lambda m: 'waiting for the first localization fix' in m['reason'], timeout=30.0)
        time.sleep(1.0)
        assert not [s for s in fleet.messages() if s.name == 'tb3_0']
        assert all(c[1:] == (0.0, 0.0) for c in stand_ins['tb3_0'].cmds)
        amcl.enabled.set()
        t_fix, _ = fleet.wait_for(lambda s: s.name == 'tb3_0', timeout=30.0)
        stand_ins['tb3_1'].send_goal(*robots['tb3_1'][1])

        def arrived():
            for robot in stand_ins.values():
                assert not robot.trace.collided, f'{robot.name}: {robot.trace.collision_reason}'
            return all(s.last()['state'] == 'reached' for s in statuses.values())

        wait_until(arrived, 120.0, 'both robots at their goals')
        time.sleep(0.5)  # standing: the last fleet states have no lag
        errors = [e for s in fleet.messages(since=t_fix) if s.name == 'tb3_0'
                  for e in [_error(stand_ins['tb3_0'], s)] if e is not None]
        final = {name: fleet.wait_for(lambda s, n=name: s.name == n, since=time.monotonic(),
                                      timeout=15.0)[1] for name in robots}
        truth = {name: stand_ins[name].pose for name in robots}
        belief_error = {name: math.dist(final[name].pose[:2], truth[name][:2])
                        for name in robots}
        gap = max(np.diff(amcl.sent_at), default=math.inf)
        print('fixes sent', amcl.sent, 'longest gap', gap, 'fleet-state errors of tb3_0: max',
              max(errors), 'n', len(errors), 'final belief errors', belief_error)
        assert len(errors) > 50
        # The bound holds for fixes at 1-2 Hz: a loaded machine that starved the fix thread
        # for longer says so here rather than as a localization error.
        assert max(errors) < TOLERANCE, (f'tb3_0 shared a pose {max(errors):.3f} m off; '
                                         f'longest gap between fixes {gap:.2f} s')
        assert belief_error['tb3_0'] < TOLERANCE
        # The goal error: where tb3_0 stopped against where it thinks it stopped.
        goal = robots['tb3_0'][1]
        assert abs(math.dist(truth['tb3_0'][:2], goal)
                   - math.dist(final['tb3_0'].pose[:2], goal)) < TOLERANCE
        assert belief_error['tb3_1'] > TOLERANCE, 'odometry alone should have drifted'

        # Fixes stop: after localization_timeout_s of motion tb3_0 stops and says why.
        amcl.enabled.clear()
        time.sleep(1.2)  # a fix already in flight lands
        t_off = time.monotonic()
        stand_ins['tb3_0'].send_goal(-1.5, 1.0)
        statuses['tb3_0'].wait_for(
            lambda m: m['state'] == 'stopped' and 'localization stale' in m['reason'],
            timeout=30.0, since=t_off)
        wait_until(lambda: stand_ins['tb3_0'].last_cmd() == (0.0, 0.0), 2.0, 'a zero command')
    finally:
        amcl.close()
