# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The fleet's simulation_interfaces API, spawning and deleting, through real clients (14i)."""

from __future__ import annotations

import math
import os

from geometry_msgs.msg import PoseStamped, Twist, Vector3
from harness import (call, Latest, ROBOTS, spin_for, spin_until,
                     wait_publishers_reach)
from mr_dynamics import models
from mr_dynamics.nodes.sim_api import body_twist
from mr_dynamics_msgs.msg import RobotState, WheelCommand
from mr_dynamics_msgs.srv import SetPose
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from simulation_interfaces.msg import EntityState, Result, SimulationState, SimulatorFeatures
from simulation_interfaces.srv import DeleteEntity, ResetSimulation, SpawnEntity
from std_msgs.msg import String
from test_simulation_api import Api, pose, SERVED, stamp_ns
from tf2_msgs.msg import TFMessage
import yaml

F = SimulatorFeatures
FLEET_SERVED = sorted(SERVED + [F.SPAWNING, F.SPAWNING_RESOURCE_STRING, F.DELETING,
                                F.SIMULATION_RESET_SPAWNED])
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
SPAWN = SpawnEntity.Response


def robot_file(kind: str) -> str:
    return os.path.join(ROBOTS, f'{kind}.yaml')


def fleet_file(tmp_path, robots) -> str:
    path = tmp_path / 'fleet.yaml'
    path.write_text(yaml.safe_dump({'robots': [
        {'name': name, 'robot': robot_file(kind), 'initial_pose': list(at)}
        for name, kind, at in robots]}))
    return str(path)


class FleetApi(Api):
    """The API clients plus spawn_entity and delete_entity."""

    TYPES = {**Api.TYPES, 'spawn_entity': SpawnEntity, 'delete_entity': DeleteEntity}

    def spawn(self, name='', uri='', text='', renaming=False, namespace='', at=None,
              frame=''):
        initial = PoseStamped(pose=at or pose())
        initial.header.frame_id = frame
        request = SpawnEntity.Request(name=name, allow_renaming=renaming, uri=uri,
                                      resource_string=text, entity_namespace=namespace,
                                      initial_pose=initial)
        return call(self.node, self.clients['spawn_entity'], request)

    def names(self):
        return list(self('get_entities').entities)


def test_the_fleet_serves_the_api_spawns_and_deletes(test_node, launch, tmp_path):
    launch('simulator', '-r', '__ns:=/fa', '-p', 'fleet_file:=' + fleet_file(tmp_path, [
        ('robot1', 'diff_drive', (0.0, 0.0, 0.0)), ('robot2', 'unicycle', (1.0, 0.0, 0.0))]),
        '-p', 'mode:=lockstep', '-p', 'cmd_vel_bridge:=true', '-p', 'command_timeout:=100.0')
    api = FleetApi(test_node, 'fa')
    features = api('get_simulator_features').features
    assert sorted(features.features) == FLEET_SERVED
    assert list(features.spawn_formats) == ['yaml']
    assert api.names() == ['robot1', 'robot2']
    before = api.entity('robot1').state

    # Refusals, each with its code and the field named; nothing is spawned by them.
    with open(robot_file('diff_drive'), encoding='utf-8') as stream:
        text = stream.read()
    refused = [
        (api.spawn('robot1', text=text), SPAWN.NAME_NOT_UNIQUE, 'robot1'),
        (api.spawn('a_b/c', text=text), SPAWN.NAME_INVALID, 'a_b/c'),
        (api.spawn(text=text), SPAWN.NAME_INVALID, 'allow_renaming'),
        (api.spawn('x', text=text, namespace='/y'), SPAWN.NAMESPACE_INVALID, 'entity_namespace'),
        (api.spawn('x'), SPAWN.NO_RESOURCE, 'resource_string'),
        (api.spawn('x', uri=os.path.join(ROBOTS, 'omni3.urdf')), SPAWN.UNSUPPORTED_FORMAT,
         'omni3.urdf'),
        (api.spawn('x', uri='http://example.com/r.yaml'), SPAWN.UNSUPPORTED_FORMAT, 'http'),
        (api.spawn('x', text=text.replace('mass: 4.0', 'mass: -4.0')),
         SPAWN.RESOURCE_PARSE_ERROR, 'mass'),
        (api.spawn('x', uri=robot_file('car_like')), Result.RESULT_FEATURE_UNSUPPORTED,
         'car_like'),
        (api.spawn('x', text=text, frame='map'), SPAWN.INVALID_POSE, 'map'),
        (api.spawn('x', text=text, at=pose(z=0.5)), SPAWN.INVALID_POSE, 'position.z'),
    ]
    for response, code, named in refused:
        assert (response.result.result, response.entity_name) == (code, ''), \
            response.result.error_message
        assert named in response.result.error_message and 'spawn_entity' in \
            response.result.error_message
    assert api.names() == ['robot1', 'robot2']

    # By file:// URI, by text with a generated name, and a taken name renamed.
    made = api.spawn('robot3', uri='file://' + robot_file('omni3'), namespace='robot3',
                     at=pose(x=1.0, y=2.0, yaw=0.5), frame='world')
    assert (made.result.result, made.entity_name) == (Result.RESULT_OK, 'robot3')
    assert api.spawn(text=text, renaming=True).entity_name == 'robot4'
    assert api.spawn('robot1', text=text, renaming=True).entity_name == 'robot1_1'
    assert api.names() == ['robot1', 'robot2', 'robot3', 'robot4', 'robot1_1']
    state = api.entity('robot3').state
    assert (state.pose.position.x, state.pose.position.y) == (1.0, 2.0)
    assert math.isclose(2 * math.atan2(state.pose.orientation.z, state.pose.orientation.w), 0.5)

    # A spawned robot has the per-robot interfaces and is driven through the fleet's bridge.
    odom, description, static, tf = Latest(), Latest(), Latest(), Latest()
    test_node.create_subscription(Odometry, '/fa/robot4/odom', odom, 10)
    test_node.create_subscription(TFMessage, '/tf', tf, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE))
    test_node.create_subscription(String, '/fa/robot4/robot_description', description, LATCHED)
    test_node.create_subscription(TFMessage, '/tf_static', static, LATCHED)
    cmd_vel = test_node.create_publisher(Twist, '/fa/robot4/cmd_vel', 10)
    spin_until(test_node, lambda: description.messages and cmd_vel.get_subscription_count()
               and any(t.header.frame_id.startswith('robot4/') for m in static.messages
                       for t in m.transforms), timeout=20.0)
    assert 'robot4/' in description.last.data
    parents = {t.header.frame_id.split('/')[0] for t in static.last.transforms}
    assert parents == {'robot1', 'robot2', 'robot3', 'robot4', 'robot1_1'}

    def driven():
        cmd_vel.publish(Twist(linear=Vector3(x=0.3)))
        spin_for(test_node, 0.1)
        api('step_simulation', steps=200)
        return odom.messages and odom.last.twist.twist.linear.x > 0.1
    spin_until(test_node, driven, timeout=30.0)
    assert odom.last.child_frame_id == 'robot4/base_link'
    assert ('robot4/odom', 'robot4/base_link') in {
        (t.header.frame_id, t.child_frame_id) for m in tf.messages for t in m.transforms}
    set_pose = test_node.create_client(SetPose, '/fa/robot4/set_pose')
    request = SetPose.Request(pose=pose(x=7.0))
    assert call(test_node, set_pose, request).success
    assert api.entity('robot4').state.pose.position.x == 7.0
    kept = api.entity('robot1').state
    assert (kept.pose, kept.twist) == (before.pose, before.twist)  # not driven: untouched

    # Deleting robot4 destroys all it had; the others stay.
    assert api('delete_entity', entity='robot4').result.result == Result.RESULT_OK
    gone = api('delete_entity', entity='robot4').result
    assert gone.result == Result.RESULT_NOT_FOUND and 'robot4' in gone.error_message
    assert api.names() == ['robot1', 'robot2', 'robot3', 'robot1_1']

    def destroyed():
        return (not [t for t in ('odom', 'ground_truth', 'joint_states', 'robot_state',
                                 'robot_description')
                     if test_node.count_publishers(f'/fa/robot4/{t}')]
                and not [t for t in ('wheel_commands', 'commands', 'cmd_vel')
                         if test_node.count_subscribers(f'/fa/robot4/{t}')]
                and not [s for s in ('reset', 'set_pose')
                         if test_node.count_services(f'/fa/robot4/{s}')])
    spin_until(test_node, destroyed, timeout=20.0)
    assert test_node.count_services('/fa/robot3/set_pose') == 1
    spin_until(test_node, lambda: static.last and {
        t.header.frame_id.split('/')[0] for t in static.last.transforms} ==
        {'robot1', 'robot2', 'robot3', 'robot1_1'})
    assert api('step_simulation', steps=10).result.result == Result.RESULT_OK

    # SCOPE_SPAWNED removes what was spawned; the fleet file's robots stay, with their state.
    moved = api('set_entity_state', entity='robot2', state=EntityState(pose=pose(x=3.0)))
    assert moved.result.result == Result.RESULT_OK
    reset = api('reset_simulation', scope=ResetSimulation.Request.SCOPE_SPAWNED).result
    assert reset.result == Result.RESULT_OK
    assert api.names() == ['robot1', 'robot2']
    assert api.entity('robot2').state.pose.position.x == 3.0
    assert api('reset_simulation').result.result == Result.RESULT_OK  # all: state and time
    after = api.entity('robot2').state
    assert after.pose.position.x == 1.0 and stamp_ns(after.header.stamp) == 0

    # The fleet steps through the action too; stopped = reset as if started again.
    feedback, status, outcome = api.simulate(5)
    assert outcome.result == Result.RESULT_OK and [f.completed_steps for f in feedback] == \
        [1, 2, 3, 4, 5]
    assert api.spawn('extra', uri=robot_file('diff_drive')).result.result == Result.RESULT_OK
    assert api.set_state(SimulationState.STATE_STOPPED).result == Result.RESULT_OK
    assert api.names() == ['robot1', 'robot2'] and api.state() == SimulationState.STATE_STOPPED
    assert stamp_ns(api.entity('robot1').state.header.stamp) == 0


def test_a_spawned_robot_follows_the_same_doubles_as_alone(test_node, launch, tmp_path):
    launch('simulator', '-r', '__ns:=/fd', '-p', 'fleet_file:=' + fleet_file(tmp_path, [
        ('robot1', 'diff_drive', (0.0, 0.0, 0.0))]), '-p', 'mode:=lockstep')
    at = (0.5, -1.0, 0.8)
    launch('simulator', '-r', '__ns:=/lone', '--params-file', robot_file('diff_drive'),
           '-p', 'mode:=lockstep', '-p', f'initial_pose:={list(at)}', '-p', 'publish_rate:=1000.0')
    fleet_api, lone_api = FleetApi(test_node, 'fd'), Api(test_node, 'lone')
    assert fleet_api('step_simulation', steps=37).result.result == Result.RESULT_OK
    made = fleet_api.spawn('sp', uri=robot_file('diff_drive'), at=pose(x=at[0], y=at[1],
                                                                       yaw=at[2]))
    assert made.result.result == Result.RESULT_OK
    states = {'sp': Latest(), 'lone': Latest()}
    commands = {}
    for key, ns in (('sp', '/fd/sp'), ('lone', '/lone')):
        test_node.create_subscription(RobotState, f'{ns}/robot_state', states[key], 100)
        commands[key] = test_node.create_publisher(WheelCommand, f'{ns}/wheel_commands', 10)
    spin_until(test_node, lambda: all(p.get_subscription_count() for p in commands.values()),
               timeout=20.0)
    for api in (fleet_api, lone_api):  # their sides too: a command is sent once
        wait_publishers_reach(test_node, api.clients['step_simulation'])
    # The spawned robot is robot 1 of the fleet: it publishes at the steps k % 10 == 1
    # (Fleet.phase); 37 + 704 = 741 is one of them. The lone one publishes at every step.
    for torques, count in (((0.4, 0.25), 300), ((-0.1, 0.3), 404)):
        for publisher in commands.values():
            publisher.publish(WheelCommand(mode=WheelCommand.EFFORT, values=list(torques)))
        spin_for(test_node, 0.3)
        for api in (fleet_api, lone_api):
            assert api('step_simulation', steps=count).result.result == Result.RESULT_OK
    ends = {'sp': 741 * 1_000_000, 'lone': 704 * 1_000_000}
    spin_until(test_node, lambda: all(s.messages and stamp_ns(s.last.header.stamp) >= ends[k]
                                      for k, s in states.items()))
    final = {k: next(m for m in s.messages if stamp_ns(m.header.stamp) == ends[k])
             for k, s in states.items()}
    assert list(final['sp'].state) == list(final['lone'].state)
    assert list(final['sp'].state)[3] > 0.1  # it moved


def test_an_entity_twist_is_set_for_every_kind_that_can_have_it(test_node, launch, tmp_path):
    """The world twist read back equals the one set (1e-9); what a kind cannot have is refused."""
    in_fleet = [k for k in models.KINDS if models.model_class(k).vectorised_dynamics]
    launch('simulator', '-r', '__ns:=/ft', '-p', 'fleet_file:=' + fleet_file(
        tmp_path, [(kind, kind, (0.0, 0.0, 0.0)) for kind in in_fleet]), '-p', 'mode:=lockstep')
    apis = {kind: FleetApi(test_node, 'ft') for kind in in_fleet}
    for kind in models.KINDS:
        if kind not in in_fleet:
            launch('simulator', '-r', f'__ns:=/{kind}', '--params-file', robot_file(kind),
                   '-p', 'mode:=lockstep')
            apis[kind] = Api(test_node, kind)
    yaw = 0.7
    target = pose(x=1.5, y=-0.5, yaw=yaw)
    twist = Twist(linear=Vector3(x=0.3, y=0.2), angular=Vector3(z=0.25))
    forward = Twist(linear=Vector3(x=0.3 * math.cos(yaw), y=0.3 * math.sin(yaw)),
                    angular=Vector3(z=0.25))  # no lateral velocity in the body frame
    set_forward = []
    for kind in models.KINDS:
        api, model = apis[kind], models.create(kind)
        for wanted in (twist, forward):
            response = api('set_entity_state', entity=kind,
                           state=EntityState(pose=target, twist=wanted))
            try:  # the model says which it can have
                model.with_twist(model.default_state(), body_twist(wanted, yaw))
            except ValueError as err:
                component = str(err).split(' = ')[0]
                assert response.result.result == Result.RESULT_FEATURE_UNSUPPORTED, kind
                assert component in response.result.error_message, kind
                continue
            assert response.result.result == Result.RESULT_OK, (kind, response.result)
            state = api.entity(kind).state
            for part in ('linear', 'angular'):
                for axis in 'xyz':
                    got = getattr(getattr(state.twist, part), axis)
                    assert abs(got - getattr(getattr(wanted, part), axis)) < 1e-9, \
                        (kind, part, axis)
            assert (state.pose.position.x, state.pose.position.y) == (1.5, -0.5)
            set_forward += [kind] if wanted is forward else []
    # Every kind with velocity states takes a forward twist (none refused by mistake).
    assert set_forward == [k for k in models.KINDS if not models.model_class(k).kinematic]
    refused = apis['diff_drive']('set_entity_state', entity='diff_drive', state=EntityState(
        pose=target, twist=Twist(angular=Vector3(x=0.1)))).result
    assert refused.result == Result.RESULT_FEATURE_UNSUPPORTED
    assert 'angular.x' in refused.error_message
