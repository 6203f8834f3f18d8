# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Two robots as the README describes them: separate processes, one /clock, a bridge each."""

from __future__ import annotations

import os

from geometry_msgs.msg import Twist
from harness import Latest, ROBOTS, spin_until
from mr_dynamics_msgs.msg import RobotState
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

ROBOT = os.path.join(ROBOTS, 'diff_drive.yaml')


def seconds(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


def start_robot(launch, name, *simulator_args):
    launch('simulator', '-r', f'__ns:=/{name}', '--params-file', ROBOT,
           '-p', f'tf_frame_prefix:={name}/', *simulator_args)
    launch('cmd_vel_bridge', '-r', f'__ns:=/{name}', '--params-file', ROBOT)


def test_two_robots_started_seconds_apart_both_track_cmd_vel(launch, test_node):
    clocks = Latest()
    test_node.create_subscription(Clock, '/clock', clocks, QoSProfile(
        depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    start_robot(launch, 'robot1')
    spin_until(test_node, lambda: clocks.last and seconds(clocks.last.clock) > 3.0, 20.0)
    start_robot(launch, 'robot2', '-p', 'publish_clock:=false')
    states = {name: Latest() for name in ('robot1', 'robot2')}
    gaps = {name: [] for name in states}  # /clock at arrival minus the state's stamp [s]

    def record(name):
        def callback(msg):
            states[name](msg)
            gaps[name].append(seconds(clocks.last.clock) - seconds(msg.header.stamp))
        return callback
    for name in states:
        test_node.create_subscription(RobotState, f'/{name}/robot_state', record(name), 10)
    spin_until(test_node, lambda: all(s.last for s in states.values()), 20.0)
    publishers = [test_node.create_publisher(Twist, f'/{name}/cmd_vel', 10) for name in states]
    spin_until(test_node, lambda: all(p.get_subscription_count() for p in publishers), 20.0)
    command = Twist()
    command.linear.x, command.angular.z = 0.4, 0.2
    moving_since = {}  # the sim time at which each robot started to move [s]
    tracked = {name: [] for name in states}

    def drive():
        for publisher in publishers:
            publisher.publish(command)
        for name, latest in states.items():
            now, twist = seconds(latest.last.header.stamp), latest.last.twist
            if abs(twist.linear.x) > 0.01:
                moving_since.setdefault(name, now)
            if name in moving_since and 2.0 < now - moving_since[name] <= 4.0:  # past the ramps
                tracked[name].append((twist.linear.x, twist.angular.z))
        return all(name in moving_since and seconds(states[name].last.header.stamp)
                   - moving_since[name] > 4.0 for name in states)
    spin_until(test_node, drive, 40.0)
    for name, samples in tracked.items():
        assert samples, name
        v = sum(s[0] for s in samples) / len(samples)
        w = sum(s[1] for s in samples) / len(samples)
        assert abs(v - 0.4) < 0.02 * 0.4 and abs(w - 0.2) < 0.02 * 0.2, (name, v, w)
        assert max(abs(s[1]) for s in samples) < 0.3, name  # never spinning
        ordered = sorted(gaps[name])
        # On the one timeline: an own timeline would be 3 s or more off. The follower stamps
        # with the /clock time it stepped to; what is left at the receiver is CPU and delivery
        # lag (with two simulators and two 1 kHz bridges on 2 cores: tens of ms).
        assert abs(ordered[len(ordered) // 2]) < 0.1, (name, ordered[len(ordered) // 2])
