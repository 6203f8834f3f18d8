# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
robot_description, /tf_static and the wheel TFs of simulator processes (issue 14).

What robot_state_publisher would give for the robot's URDF: the description latched for late
subscribers, the fixed joints on /tf_static, and (``publish_wheel_tf``) each wheel and steering
link on /tf turned by the joint_states position of the same stamp.
"""

from __future__ import annotations

import io
import math
import os

from harness import call, Latest, ROBOTS, spin_until
from mr_dynamics import config, wheel_tf
from mr_dynamics.urdf import robot_urdf
from mr_dynamics_msgs.msg import WheelCommand
from mr_dynamics_msgs.srv import Step
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
import yaml
import yourdfpy

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
TF = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: Held inputs, in joint order: wheel torques [N·m]; car_like's drive torque and steering.
COMMANDS = {'diff_drive': [0.1, 0.15], 'car_like': [0.2, 0.6]}


def robot_file(kind: str) -> str:
    return os.path.join(ROBOTS, f'{kind}.yaml')


def latched(node, msg_type, topic: str, wanted=lambda msg: True):
    """Subscribe now, transient local, to what was published before: the first wanted message."""
    got = Latest()
    node.create_subscription(msg_type, topic, got, LATCHED)
    return spin_until(node, lambda: next((m for m in got.messages if wanted(m)), None))


def step(node, client, steps: int):
    response = call(node, client, Step.Request(steps=steps), idempotent=steps == 0)
    assert response.success, response.message
    return response


def parse(text: str) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False)


def angle_about(rotation, axis) -> float:
    """Return the angle [rad] of quaternion ``rotation`` (x, y, z, w) about unit ``axis``."""
    q = (rotation.x, rotation.y, rotation.z)
    along = sum(c * a for c, a in zip(q, axis))
    assert math.isclose(math.fsum(c * c for c in q), along * along, abs_tol=1e-15)  # about it
    return 2.0 * math.atan2(along, rotation.w)


def stamped(messages, stamp):
    return next((m for m in messages if m.header.stamp == stamp), None)


def test_description_and_static_joints_are_latched_and_no_wheel_tf_by_default(
        launch, test_node):
    launch('simulator', '-r', '__ns:=/desc', '--params-file', robot_file('diff_drive'),
           '-p', 'mode:=lockstep', '-p', 'tf_frame_prefix:=desc/')
    client = test_node.create_client(Step, '/desc/step')
    step(test_node, client, 0)  # up and published: the subscriptions below come late
    model, joints = config.load_robot(robot_file('diff_drive'))
    description = latched(test_node, String, '/desc/robot_description')
    assert description.data == robot_urdf(model, joints, 'desc/')
    robot = parse(description.data)
    assert set(robot.joint_map) == {'chassis_joint', 'left_wheel_joint', 'right_wheel_joint'}
    assert set(robot.link_map) == {f'desc/{link}' for link in (
        'base_link', 'chassis', 'left_wheel', 'right_wheel')}
    static = latched(test_node, TFMessage, '/tf_static', lambda m: any(
        t.child_frame_id.startswith('desc/') for t in m.transforms))
    [chassis] = static.transforms
    assert (chassis.header.frame_id, chassis.child_frame_id) == ('desc/base_link', 'desc/chassis')
    assert (chassis.transform.rotation.w, chassis.transform.translation.x) == (1.0, 0.0)

    tfs = Latest()
    test_node.create_subscription(TFMessage, '/tf', tfs, TF)
    spin_until(test_node, lambda: step(test_node, client, 10) and len(tfs.messages) >= 3)
    assert {(t.header.frame_id, t.child_frame_id) for m in tfs.messages
            for t in m.transforms} == {('desc/odom', 'desc/base_link')}


@pytest.mark.parametrize('kind', sorted(COMMANDS))
def test_wheel_frames_turn_by_the_joint_states_positions_of_the_same_stamp(launch, test_node,
                                                                           kind):
    ns = f'wheels_{kind}'
    launch('simulator', '-r', f'__ns:=/{ns}', '--params-file', robot_file(kind),
           '-p', 'mode:=lockstep', '-p', 'publish_wheel_tf:=true',
           '-p', 'command_timeout:=100.0')
    client = test_node.create_client(Step, f'/{ns}/step')
    tfs, states = Latest(), Latest()
    test_node.create_subscription(TFMessage, '/tf', tfs, TF)
    test_node.create_subscription(JointState, f'/{ns}/joint_states', states, 100)
    publisher = test_node.create_publisher(WheelCommand, f'/{ns}/wheel_commands', 10)
    spin_until(test_node, lambda: publisher.get_subscription_count())
    step(test_node, client, 0)

    def held():
        publisher.publish(WheelCommand(mode=WheelCommand.EFFORT, values=COMMANDS[kind]))
        effort = step(test_node, client, 0).state.wheel_effort[0]
        return math.isclose(effort, COMMANDS[kind][0], abs_tol=1e-12)
    spin_until(test_node, held)
    response = step(test_node, client, 600)
    stamp = response.sim_time
    message = spin_until(test_node, lambda: next(
        (m for m in tfs.messages if stamped(m.transforms, stamp)), None))
    joint_state = spin_until(test_node, lambda: stamped(states.messages, stamp))
    model, joints = config.load_robot(robot_file(kind))
    urdf_joints = wheel_tf.joint_transforms(robot_urdf(model, joints), joints)
    frames = {t.child_frame_id: t for t in message.transforms}
    assert set(frames) == {'base_link'} | {j.child for j in urdf_joints.rotating}
    assert all(t.header.stamp == stamp for t in message.transforms)
    positions = dict(zip(joint_state.name, joint_state.position))
    for joint in urdf_joints.rotating:
        transform = frames[joint.child]
        position = positions[joint.name]
        assert abs(position) > 0.05, joint.name  # it turned: the check below can fail
        assert transform.header.frame_id == joint.parent == 'base_link'
        t = transform.transform.translation
        assert (t.x, t.y, t.z) == joint.translation
        turned = angle_about(transform.transform.rotation, joint.axis)
        assert abs(math.remainder(turned - position, 2.0 * math.pi)) < 1e-12, joint.name


def test_a_fleet_robot_has_its_namespaced_prefixed_description_and_wheel_frames(
        launch, test_node, tmp_path):
    robots = [{'name': name, 'robot': robot_file('diff_drive'), 'initial_pose': [i, 0.0, 0.0]}
              for i, name in enumerate(('robot1', 'robot2'))]
    fleet = tmp_path / 'fleet.yaml'
    fleet.write_text(yaml.safe_dump({'robots': robots}))
    launch('simulator', '-r', '__ns:=/fleet_d', '-p', f'fleet_file:={fleet}',
           '-p', 'mode:=lockstep', '-p', 'publish_wheel_tf:=true')
    client = test_node.create_client(Step, '/fleet_d/step')
    step(test_node, client, 0)
    model, joints = config.load_robot(robot_file('diff_drive'))
    description = latched(test_node, String, '/fleet_d/robot2/robot_description')
    assert description.data == robot_urdf(model, joints, 'robot2/')
    robot = parse(description.data)
    assert set(robot.joint_map) == {'chassis_joint', 'left_wheel_joint', 'right_wheel_joint'}
    assert all(link.startswith('robot2/') for link in robot.link_map)
    static = latched(test_node, TFMessage, '/tf_static', lambda m: any(
        t.child_frame_id == 'robot1/chassis' for t in m.transforms))
    assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == [
        ('robot1/base_link', 'robot1/chassis'), ('robot2/base_link', 'robot2/chassis')]

    tfs = Latest()
    test_node.create_subscription(TFMessage, '/tf', tfs, TF)
    spin_until(test_node, lambda: step(test_node, client, 10) and len(tfs.messages) >= 2)
    pairs = {(t.header.frame_id, t.child_frame_id) for m in tfs.messages for t in m.transforms}
    assert pairs == {pair for name in ('robot1', 'robot2') for pair in (
        (f'{name}/odom', f'{name}/base_link'), (f'{name}/base_link', f'{name}/left_wheel'),
        (f'{name}/base_link', f'{name}/right_wheel'))}
