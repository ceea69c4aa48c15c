"""
Latency benchmark of the navigator node: scan in -> cmd_vel out, with a fleet around it.

:func:`run` starts one navigator process (``navigator``) on an
isolated ROS domain (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, a free ``ROS_DOMAIN_ID``, logs
in a temp dir) and plays, from this process, a Turtlebot3 standing in a room (LDS-01 scans at
5 Hz, best effort; odometry at 20 Hz), a latched goal it keeps driving toward, and ``neighbours``
fake robots publishing on ``/fleet/states`` at 10 Hz within the communication radius.

Latency of a scan = arrival here of the ``cmd_vel`` computed from it, minus the time the scan
was published: each tick's status names the newest scan it used (``scan_stamp``) and the header
stamp of the command it sent (``stamp``), so the first tick that used a scan identifies its
command. This is scan-in -> cmd_vel-out over DDS, including any wait behind a tick already
running. "Arrival" is the command's reception by this process's DDS reader (the middleware's
``received_timestamp``, system clock, against the system time just before the scan was
published): ``latency_*``. The same measured when this process's executor runs the command's
callback is ``callback_latency_*``; it adds this bench's own Python (its executor also serves the
status, the timers and ten fleet publishers), which is not the navigator's. Tick compute times
and overruns come from the status.

``python -m gnn_rl_nav.apps.bench_latency --seconds 20 [--policy FILE] [--json OUT]`` prints the
result as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import sys
import tempfile
import threading
import time

from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from gnn_rl_nav.apps.launch import node_command, Process, ros_args, ros_domain, ros_env
from gnn_rl_nav.core.robot import BURGER
from gnn_rl_nav.core.status import NavigatorStatus
from gnn_rl_nav.ros import conversions as conv

TARGET_P99_MS = 10.0  # [ms] scan-in to cmd_vel-out p99 of issue 14 (was the 20 ms of issue 5)


def _room_ranges(angles: np.ndarray, box=(-1.0, -0.7, 3.0, 1.2)) -> np.ndarray:
    """Ranges [m] from the origin to the inside of an axis-aligned box (xmin, ymin, xmax, ymax)."""
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide='ignore'):
        tx = np.where(c > 0, box[2] / c, np.where(c < 0, box[0] / c, np.inf))
        ty = np.where(s > 0, box[3] / s, np.where(s < 0, box[1] / s, np.inf))
    return np.minimum(tx, ty)


def _disc_ranges(angles: np.ndarray, centres: list, radius: float) -> np.ndarray:
    """Ranges [m] from the origin to the nearest of the discs at ``centres`` (inf: no hit)."""
    d = np.stack([np.cos(angles), np.sin(angles)], axis=-1)  # (A, 2) beam directions
    out = np.full(len(angles), np.inf)
    for cx, cy in centres:
        along = d @ np.array([cx, cy])  # [m] closest approach of the beam to the centre
        miss2 = cx * cx + cy * cy - along * along
        hit = (along > 0) & (miss2 <= radius * radius)
        t = along - np.sqrt(np.maximum(radius * radius - miss2, 0.0))
        out = np.where(hit, np.minimum(out, t), out)
    return out


def _percentile(values: list, q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def run(seconds: float = 20.0, neighbours: int = 10, policy: str | Path | None = None,
        params: dict | None = None, warmup_s: float = 2.0, start_timeout_s: float = 90.0) -> dict:
    """
    Measure scan-in -> cmd_vel-out latency and tick overruns of one navigator process.

    :param seconds: measuring time [s] after the warm-up.
    :param neighbours: fake robots on ``/fleet/states`` (within the communication radius).
    :param policy: policy file; None = the node's default (the shipped policy).
    :param params: extra navigator parameters (e.g. ``{'refine_solver': 'dual'}``).
    :param warmup_s: [s] of driving before the measurement starts.
    :param start_timeout_s: [s] to wait for the node's first status.
    :return: latency percentiles [ms], tick compute times [ms], overruns, counts, settings.
    """
    params = {'control_rate_hz': 10.0, **(params or {})}
    if policy is not None:
        params['policy'] = str(policy)
    with ros_domain(os.getpid() * 7919 + time.monotonic_ns() // 1000) as domain_id, \
            tempfile.TemporaryDirectory(prefix='bench_') as tmp:
        env = ros_env(domain_id, Path(tmp))
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        os.environ.setdefault('ROS_LOG_DIR', tmp)
        proc = Process('navigator', node_command('navigator', 'gnn_rl_nav.ros.navigator_node')
                       + ros_args(namespace='/bench', params=params), env, Path(tmp),
                       split_output=True)
        context = Context()
        rclpy.init(args=[], context=context, domain_id=domain_id)
        node = rclpy.create_node('bench_latency', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        lock = threading.Lock()
        # scan stamp [s] -> publish time: (monotonic [s], system clock [ns])
        sent: dict[float, tuple[float, int]] = {}
        first_cmd: dict[float, float] = {}  # scan stamp -> stamp of the first command using it
        # command stamp -> (callback time (monotonic) [s], DDS reception (system clock) [ns])
        cmd_arrival: dict[float, tuple[float, int]] = {}
        statuses: list[tuple[float, dict]] = []
        measuring = threading.Event()

        def on_status(msg):
            now = time.monotonic()
            status = NavigatorStatus.from_json(msg.data)
            with lock:
                statuses.append((now, status))
                scan = status.scan_stamp
                if status.cmd is not None and scan in sent and scan not in first_cmd:
                    first_cmd[scan] = status.stamp

        def on_cmd(msg, info):
            now = time.monotonic()
            with lock:
                cmd_arrival[round(conv.stamp_to_sec(msg.header.stamp), 9)] = (
                    now, int(info['received_timestamp']))

        node.create_subscription(String, '/bench/navigator/status', on_status, 50)
        node.create_subscription(TwistStamped, '/bench/cmd_vel', on_cmd, 50)
        scan_pub = node.create_publisher(LaserScan, '/bench/scan', qos_profile_sensor_data)
        odom_pub = node.create_publisher(Odometry, '/bench/odom', 10)
        fleet_pub = node.create_publisher(Odometry, '/fleet/states', 50)
        goal_pub = node.create_publisher(PoseStamped, '/bench/goal_pose', QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        angles = np.arange(360) * (2.0 * math.pi / 360)
        ring = [(1.0 + 2.0 * k / max(neighbours - 1, 1), 2.0 * math.pi * k / max(neighbours, 1))
                for k in range(neighbours)]
        # The room's walls and the fake robots' discs: a neighbour the LiDAR does not see where
        # it claims to be is refused as a phantom by the navigator.
        ranges = np.minimum(_room_ranges(angles), _disc_ranges(
            angles, [(r * math.cos(a), r * math.sin(a)) for r, a in ring], BURGER.radius))
        ranges = np.where(ranges <= 3.5, ranges, 0.0).astype(np.float32).tolist()

        def publish_scan():
            msg = LaserScan()
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.header.frame_id = 'base_scan'
            msg.angle_min, msg.angle_max = 0.0, 2.0 * math.pi
            msg.angle_increment = 2.0 * math.pi / 360
            msg.range_min, msg.range_max = 0.12, 3.5
            msg.scan_time = 0.2
            msg.ranges = ranges
            stamp = round(conv.stamp_to_sec(msg.header.stamp), 9)
            with lock:
                if measuring.is_set():
                    sent[stamp] = (time.monotonic(), time.time_ns())
            scan_pub.publish(msg)

        def publish_odom():
            msg = Odometry()
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.header.frame_id = 'odom'
            msg.child_frame_id = 'base_footprint'
            msg.pose.pose.orientation.w = 1.0
            odom_pub.publish(msg)

        def publish_fleet():
            stamp = node.get_clock().now().to_msg()
            for k, (r, a) in enumerate(ring):
                fleet_pub.publish(conv.fleet_state_to_msg(
                    f'fake_{k}', stamp, (r * math.cos(a), r * math.sin(a), a + math.pi),
                    (0.1 * math.cos(a + math.pi), 0.1 * math.sin(a + math.pi)), 0.0, 'map'))

        goal = PoseStamped()
        goal.header.frame_id = 'map'
        goal.pose.position.x = 2.5
        goal.pose.orientation.w = 1.0
        goal_pub.publish(goal)
        node.create_timer(0.2, publish_scan)
        node.create_timer(0.05, publish_odom)
        node.create_timer(0.1, publish_fleet)
        stop = threading.Event()

        def spin():
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.02)

        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
        try:
            deadline = time.monotonic() + start_timeout_s
            while not statuses:
                if not proc.alive() or time.monotonic() > deadline:
                    raise RuntimeError('navigator did not start: ' + proc.stderr()[-2000:])
                time.sleep(0.05)
            time.sleep(warmup_s)
            with lock:
                before = statuses[-1][1]
            measuring.set()
            t0 = time.monotonic()
            time.sleep(seconds)
            measuring.clear()
            time.sleep(0.3)  # the last scans' answers
            with lock:
                after = statuses[-1][1]
                window = [s for t, s in statuses if t >= t0]
                answered = [(sent[k], cmd_arrival[first_cmd[k]]) for k in sent
                            if first_cmd.get(k) in cmd_arrival]
                lost = len(sent) - len(answered)
        finally:
            stop.set()
            spinner.join(timeout=5.0)
            proc.stop(timeout=15.0, resend=False)  # SIGINT, SIGKILL after 15 s
            node.destroy_node()
            executor.shutdown()
            rclpy.try_shutdown(context=context)
    latencies = [(cmd[1] - scan[1]) * 1e-6 for scan, cmd in answered]  # DDS reception [ms]
    callback = [(cmd[0] - scan[0]) * 1e3 for scan, cmd in answered]  # this bench's callback
    tick_ms = [s.tick_ms for s in window if s.tick_ms is not None]
    core_ms = [s.core_ms for s in window if s.core_ms is not None]
    states = sorted({s.state for s in window})
    result = {
        'seconds': seconds, 'scans': len(latencies) + lost, 'answered': len(latencies),
        'unanswered': lost,
        'latency_p50_ms': _percentile(latencies, 50), 'latency_p99_ms': _percentile(latencies, 99),
        'latency_max_ms': max(latencies) if latencies else None,
        'callback_latency_p50_ms': _percentile(callback, 50),
        'callback_latency_p99_ms': _percentile(callback, 99),
        'tick_ms_p50': _percentile(tick_ms, 50), 'tick_ms_p99': _percentile(tick_ms, 99),
        'tick_ms_max': max(tick_ms) if tick_ms else None,
        'core_ms_p50': _percentile(core_ms, 50), 'core_ms_p99': _percentile(core_ms, 99),
        'ticks': after.ticks - before.ticks,
        'overruns': after.overruns - before.overruns,
        'neighbours_heard': len(after.fleet), 'states': states,
        'control_rate_hz': params['control_rate_hz'], 'params': params,
        'target_p99_ms': TARGET_P99_MS,
    }
    result['meets_target'] = bool(
        latencies and result['latency_p99_ms'] <= TARGET_P99_MS and result['overruns'] == 0)
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--seconds', type=float, default=20.0)
    parser.add_argument('--neighbours', type=int, default=10)
    parser.add_argument('--policy', default=None, help='policy file (default: the shipped one)')
    parser.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='extra navigator parameter, e.g. refine_solver:=dual')
    parser.add_argument('--json', default=None, help='also write the result here')
    opts = parser.parse_args(argv)
    params = dict(p.split(':=', 1) for p in opts.param)
    result = run(opts.seconds, opts.neighbours, opts.policy, params)
    text = json.dumps(result, indent=2)
    print(text)
    if opts.json:
        Path(opts.json).parent.mkdir(parents=True, exist_ok=True)
        Path(opts.json).write_text(text + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
