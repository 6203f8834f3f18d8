# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""A fleet of robots in one simulator process (``-p fleet_file:=``): real processes over DDS."""

from __future__ import annotations

import os

from geometry_msgs.msg import Pose, Twist
from harness import (call, Latest, ROBOTS, spin_for, spin_until,
                     wait_publishers_reach)
from mr_dynamics_msgs.msg import RobotState, WheelCommand
from mr_dynamics_msgs.srv import SetPose, Step
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
from tf2_msgs.msg import TFMessage
import yaml

DIFF_DRIVE = os.path.join(ROBOTS, 'diff_drive.yaml')
UNICYCLE = os.path.join(ROBOTS, 'unicycle.yaml')
POSES = {'robot1': [0.0, 0.0, 0.0], 'robot2': [1.5, -0.5, 0.7], 'robot3': [-1.0, 2.0, -2.0]}


def fleet_file(tmp_path) -> str:
    robots = [{'name': name, 'robot': UNICYCLE if name == 'robot3' else DIFF_DRIVE,
               'initial_pose': pose} for name, pose in POSES.items()]
    path = tmp_path / 'fleet.yaml'
    path.write_text(yaml.safe_dump({'robots': robots}))
    return str(path)


def ns_of(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_a_robot_in_the_fleet_follows_the_same_doubles_as_alone(test_node, launch, tmp_path):
    # The fleet publishes at 100 Hz (every 10 steps), robot k of the file at the steps
    # k % 10 (Fleet.phase): robot2 at 1, 11, ...; the lone robot publishes at every step, so
    # both publish at the last step, 701 (compared by stamp).
    launch('simulator', '-r', '__ns:=/fleet_a', '-p', f'fleet_file:={fleet_file(tmp_path)}',
           '-p', 'mode:=lockstep')
    launch('simulator', '-r', '__ns:=/alone', '--params-file', DIFF_DRIVE, '-p', 'mode:=lockstep',
           '-p', f'initial_pose:={POSES["robot2"]}', '-p', 'publish_rate:=1000.0')
    states = {'fleet': Latest(), 'alone': Latest()}
    topics = {'fleet': '/fleet_a/robot2', 'alone': '/alone'}
    commands, steps = {}, {}
    for key, ns in topics.items():
        test_node.create_subscription(RobotState, f'{ns}/robot_state', states[key], 100)
        commands[key] = test_node.create_publisher(WheelCommand, f'{ns}/wheel_commands', 10)
    steps = {'fleet': test_node.create_client(Step, '/fleet_a/step'),
             'alone': test_node.create_client(Step, '/alone/step')}
    spin_until(test_node, lambda: all(p.get_subscription_count() for p in commands.values()),
               timeout=20.0)
    for client in steps.values():  # their sides too: a command is sent once
        wait_publishers_reach(test_node, client)
    for torques, count in (((0.4, 0.25), 300), ((-0.1, 0.3), 401)):
        for publisher in commands.values():
            publisher.publish(WheelCommand(mode=WheelCommand.EFFORT, values=list(torques)))
        spin_for(test_node, 0.3)
        for client in steps.values():
            assert call(test_node, client, Step.Request(steps=count)).success
    end_ns = 701 * 1_000_000
    spin_until(test_node, lambda: all(s.messages and ns_of(s.last.header.stamp) >= end_ns
                                      for s in states.values()))
    final = {key: next(m for m in s.messages if ns_of(m.header.stamp) == end_ns)
             for key, s in states.items()}
    assert list(final['fleet'].state) == list(final['alone'].state)
    assert list(final['fleet'].state)[3] > 0.1  # it moved


def test_fleet_namespaces_frames_and_robots_kept_apart(test_node, launch, tmp_path):
    proc = launch('simulator', '-p', f'fleet_file:={fleet_file(tmp_path)}',
                  '-p', 'cmd_vel_bridge:=true', '-p', 'publish_rate:=50.0')
    odoms = {name: Latest() for name in POSES}
    for name in POSES:
        test_node.create_subscription(Odometry, f'/{name}/odom', odoms[name], 10)
    tfs = Latest()
    test_node.create_subscription(TFMessage, '/tf', tfs, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE))
    cmd_vel = test_node.create_publisher(Twist, '/robot1/cmd_vel', 10)
    bad = test_node.create_publisher(Float64MultiArray, '/robot2/commands', 10)
    bad_twist = test_node.create_publisher(Twist, '/robot2/cmd_vel', 10)
    spin_until(test_node, lambda: all(len(o.messages) > 2 for o in odoms.values()) and
               len(tfs.messages) > 6 and cmd_vel.get_subscription_count(), timeout=20.0)
    # Each robot publishes every 20 steps (50 Hz) at its own phase, robot k of the file at
    # the steps k % 20: a /tf message per phase, with the transforms of its robots.
    transforms = [t for m in tfs.messages for t in m.transforms]
    assert {(t.header.frame_id, t.child_frame_id) for t in transforms} == {
        (f'{n}/odom', f'{n}/base_link') for n in POSES}
    for k, name in enumerate(POSES):
        stamps = {ns_of(m.header.stamp) // 1_000_000 % 20 for m in odoms[name].messages} | {
            ns_of(t.header.stamp) // 1_000_000 % 20 for t in transforms
            if t.child_frame_id == f'{name}/base_link'}
        assert stamps == {k}, name
    for name, pose in POSES.items():  # odometry starts at each robot's initial pose
        p = odoms[name].messages[0].pose.pose.position
        assert abs(p.x - pose[0]) < 1e-9 and abs(p.y - pose[1]) < 1e-9
        assert odoms[name].last.child_frame_id == f'{name}/base_link'

    twist = Twist()
    twist.linear.x = 0.3

    def driving():
        cmd_vel.publish(twist)
        bad.publish(Float64MultiArray(data=[float('nan'), 0.0]))  # refused, robot2 keeps still
        nan_turn = Twist()
        nan_turn.linear.x, nan_turn.angular.z = 0.3, float('nan')
        bad_twist.publish(nan_turn)  # refused by field, robot2 keeps still
        return abs(odoms['robot1'].last.twist.twist.linear.x - 0.3) < 0.01
    spin_until(test_node, driving, timeout=20.0)
    spin_for(test_node, 0.5)
    assert abs(odoms['robot2'].last.twist.twist.linear.x) < 1e-9
    assert abs(odoms['robot3'].last.twist.twist.linear.x) < 1e-9
    assert 'robot2/commands.data' in proc.output() and proc.alive()
    assert 'robot2/cmd_vel: angular.z = nan' in proc.output()

    set_pose = test_node.create_client(SetPose, '/robot3/set_pose')
    request = SetPose.Request(pose=Pose())
    request.pose.position.x, request.pose.orientation.w = 5.0, 1.0
    assert call(test_node, set_pose, request).success
    spin_until(test_node, lambda: abs(odoms['robot3'].last.pose.pose.position.x - 5.0) < 1e-9)
    assert abs(odoms['robot2'].last.pose.pose.position.x - POSES['robot2'][0]) < 1e-9


def test_a_bad_fleet_file_is_refused_by_name(launch, tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump({'robots': [{'name': 'r1', 'robot': DIFF_DRIVE,
                                                'initial_pose': [0.0, 1.0]}]}))
    proc = launch('simulator', '-p', f'fleet_file:={path}')
    assert proc.proc.wait(20) == 2
    assert 'robots[0].initial_pose' in proc.output()
    per_robot = launch('simulator', '-p', f'fleet_file:={fleet_file(tmp_path)}',
                       '-p', 'robot_file:=' + DIFF_DRIVE)
    assert per_robot.proc.wait(20) == 2
    assert 'robot_file' in per_robot.output()
