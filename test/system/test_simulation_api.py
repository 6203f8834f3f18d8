# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The simulator's simulation_interfaces API through real rclpy clients (issue 14)."""

from __future__ import annotations

import math
import os

from action_msgs.msg import GoalStatus
from geometry_msgs.msg import Point, Pose, Quaternion, Twist, Vector3
from harness import call, Latest, ROBOTS, spin_until
from mr_dynamics.nodes import sim_api
from mr_dynamics_msgs.msg import WheelCommand
from nav_msgs.msg import Odometry
from rclpy.action import ActionClient
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import EntityFilters, EntityState, Result, SimulationState, \
    SimulatorFeatures
from simulation_interfaces.srv import GetEntities, GetEntityState, GetSimulationState, \
    GetSimulatorFeatures, ResetSimulation, SetEntityState, SetSimulationState, StepSimulation

DIFF_DRIVE = os.path.join(ROBOTS, 'diff_drive.yaml')
DT_NS = 1_000_000  # the simulator's default step [ns]
F = SimulatorFeatures
SERVED = [F.ENTITY_STATE_GETTING, F.ENTITY_STATE_SETTING, F.SIMULATION_RESET,
          F.SIMULATION_RESET_TIME, F.SIMULATION_RESET_STATE, F.SIMULATION_STATE_GETTING,
          F.SIMULATION_STATE_SETTING, F.SIMULATION_STATE_PAUSE, F.STEP_SIMULATION_SINGLE,
          F.STEP_SIMULATION_MULTIPLE, F.STEP_SIMULATION_ACTION]
S = SimulationState


class Api:
    """Clients of the simulation_interfaces services of the simulator in namespace ``ns``."""

    TYPES = {'get_simulator_features': GetSimulatorFeatures,
             'get_simulation_state': GetSimulationState,
             'set_simulation_state': SetSimulationState, 'step_simulation': StepSimulation,
             'reset_simulation': ResetSimulation, 'get_entities': GetEntities,
             'get_entity_state': GetEntityState, 'set_entity_state': SetEntityState}

    def __init__(self, node, ns):
        self.node, self.ns = node, ns
        self.clients = {name: node.create_client(srv, f'/{ns}/{name}')
                        for name, srv in self.TYPES.items()}
        self.action = ActionClient(node, SimulateSteps, f'/{ns}/simulate_steps')

    def __call__(self, name, **fields):
        return call(self.node, self.clients[name], self.TYPES[name].Request(**fields))

    def state(self):
        response = self('get_simulation_state')
        assert response.result.result == Result.RESULT_OK
        return response.state.state

    def set_state(self, state):
        return self('set_simulation_state', state=SimulationState(state=state)).result

    def entity(self, name):
        return self('get_entity_state', entity=name)

    def simulate(self, steps, cancel_after_feedback=False):
        """Send a SimulateSteps goal; (feedback received, goal status, result)."""
        assert self.action.wait_for_server(10.0)
        feedback = []
        sent = self.action.send_goal_async(SimulateSteps.Goal(steps=steps),
                                           feedback_callback=lambda f: feedback.append(f.feedback))
        handle = spin_until(self.node, lambda: sent.done() and sent.result())
        if cancel_after_feedback:
            spin_until(self.node, lambda: feedback)
            handle.cancel_goal_async()
        elif steps:  # rclpy's client drops feedback taken after the result: ask for it only
            # then (a goal of 0 steps sends none)
            spin_until(self.node, lambda: (feedback and feedback[-1].remaining_steps == 0)
                       or handle.status in (GoalStatus.STATUS_ABORTED,
                                            GoalStatus.STATUS_CANCELED), 30.0)
        done = handle.get_result_async()
        spin_until(self.node, done.done, 30.0)
        return feedback, done.result().status, done.result().result.result


def pose(x=0.0, y=0.0, z=0.0, yaw=0.0, q=None):
    qx, qy, qz, qw = q or (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    return Pose(position=Point(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_features_state_machine_and_stepping(launch, test_node):
    launch('simulator', '-r', '__ns:=/api', '--params-file', DIFF_DRIVE)
    api = Api(test_node, 'api')
    features = api('get_simulator_features').features
    assert sorted(features.features) == sorted(SERVED)
    assert list(features.spawn_formats) == [] and 'README' in features.custom_info

    assert api.state() == S.STATE_PLAYING
    refused = api('step_simulation', steps=1).result
    assert refused.result == Result.RESULT_OPERATION_FAILED and 'pause the simulator first' in \
        refused.error_message
    feedback, status, outcome = api.simulate(10)
    assert outcome.result == Result.RESULT_OPERATION_FAILED and not feedback
    assert api.set_state(S.STATE_PLAYING).result == SetSimulationState.Response \
        .ALREADY_IN_TARGET_STATE
    quit_ = api.set_state(S.STATE_QUITTING)
    assert quit_.result == Result.RESULT_FEATURE_UNSUPPORTED and 'process' in quit_.error_message

    assert api.set_state(S.STATE_PAUSED).result == Result.RESULT_OK
    assert api.state() == S.STATE_PAUSED
    assert api.set_state(S.STATE_STOPPED).result == Result.RESULT_OK
    assert api.state() == S.STATE_STOPPED
    assert stamp_ns(api.entity('api').state.header.stamp) == 0  # stopped = reset to the start
    assert api.set_state(S.STATE_STOPPED).result == SetSimulationState.Response \
        .ALREADY_IN_TARGET_STATE
    assert api.set_state(S.STATE_PAUSED).result == SetSimulationState.Response \
        .INCORRECT_TRANSITION

    assert api('step_simulation', steps=7).result.result == Result.RESULT_OK
    assert stamp_ns(api.entity('api').state.header.stamp) == 7 * DT_NS
    assert api.state() == S.STATE_PAUSED  # stepped: no longer at the start

    too_many = api('step_simulation', steps=1_000_001).result
    assert too_many.result == Result.RESULT_OPERATION_FAILED
    assert too_many.error_message.startswith('step_simulation: steps = 1000001')

    # Feedback after every step for goals of up to 100 steps (8 here: fewer than the feedback
    # queue's depth of 10, so none can be overwritten); longer goals about 100 times, at most
    # 1000 steps apart, the last at the end.
    feedback, status, outcome = api.simulate(8)
    assert outcome.result == Result.RESULT_OK and status == 4  # GoalStatus.STATUS_SUCCEEDED
    assert [(f.completed_steps, f.remaining_steps) for f in feedback] == \
        [(k, 8 - k) for k in range(1, 9)]
    assert [sim_api.feedback_every(n) for n in (1, 100, 101, 2500, 99_999, 10 ** 6)] == \
        [1, 1, 2, 25, 1000, 1000]
    feedback, status, outcome = api.simulate(2500)
    assert outcome.result == Result.RESULT_OK and status == 4
    done = [f.completed_steps for f in feedback]
    assert done[-1] == 2500 and feedback[-1].remaining_steps == 0
    # Every 25 steps, in order (a reader that falls behind the queue of 10 may miss some).
    assert all(k % 25 == 0 for k in done) and done == sorted(set(done)) and len(done) >= 10
    assert all(f.completed_steps + f.remaining_steps == 2500 for f in feedback)
    assert stamp_ns(api.entity('api').state.header.stamp) == 2515 * DT_NS

    feedback, status, outcome = api.simulate(1_000_000, cancel_after_feedback=True)
    assert status == 5 and outcome.result == Result.RESULT_OK  # GoalStatus.STATUS_CANCELED
    done = feedback[-1].completed_steps
    assert 0 < done < 1_000_000
    assert stamp_ns(api.entity('api').state.header.stamp) == (2515 + done) * DT_NS

    assert api.set_state(S.STATE_PLAYING).result == Result.RESULT_OK
    first = stamp_ns(api.entity('api').state.header.stamp)
    spin_until(test_node, lambda: stamp_ns(api.entity('api').state.header.stamp) > first)


def test_entities_entity_state_and_reset(launch, test_node):
    launch('simulator', '-r', '__ns:=/ent', '--params-file', DIFF_DRIVE, '-p', 'mode:=lockstep',
           '-p', 'command_timeout:=100.0')
    api = Api(test_node, 'ent')
    assert list(api('get_entities').entities) == ['ent']
    assert list(api('get_entities', filters=EntityFilters(filter='^e.t$')).entities) == ['ent']
    assert list(api('get_entities', filters=EntityFilters(filter='^x')).entities) == []
    filters = EntityFilters()
    filters.tags.tags = ['robot']
    tags = api('get_entities', filters=filters).result
    assert tags.result == Result.RESULT_FEATURE_UNSUPPORTED and 'tags' in tags.error_message

    def set_entity(name, target, twist=None, frame=''):
        state = EntityState(pose=target, twist=twist or Twist())
        state.header.frame_id = frame
        return api('set_entity_state', entity=name, state=state).result

    invalid = SetEntityState.Response.INVALID_POSE
    assert set_entity('ent', pose(q=(0.0, 0.0, 0.0, 2.0))).result == invalid
    assert set_entity('ent', pose(x=math.nan)).result == invalid
    assert set_entity('ent', pose(z=0.5)).result == invalid
    assert set_entity('other', pose()).result == Result.RESULT_NOT_FOUND
    assert api.entity('other').result.result == Result.RESULT_NOT_FOUND
    elsewhere = set_entity('ent', pose(), frame='odom')
    assert elsewhere.result == Result.RESULT_OPERATION_FAILED and "'odom'" in \
        elsewhere.error_message
    for twist, component in ((Twist(linear=Vector3(x=1.0, y=0.5)), 'vy'),
                             (Twist(angular=Vector3(x=0.1)), 'angular.x'),
                             (Twist(linear=Vector3(z=0.1)), 'linear.z')):
        refused = set_entity('ent', pose(), twist)
        assert refused.result == Result.RESULT_FEATURE_UNSUPPORTED, component
        assert component in refused.error_message
    # A world twist along the heading: the diff_drive can have it, and reads it back.
    heading = Twist(linear=Vector3(x=0.4 * math.cos(0.5), y=0.4 * math.sin(0.5)),
                    angular=Vector3(z=-0.3))
    assert set_entity('ent', pose(x=1.0, y=2.0, yaw=0.5), heading, 'world').result == \
        Result.RESULT_OK
    moving = api.entity('ent').state
    assert math.isclose(moving.twist.linear.x, heading.linear.x, abs_tol=1e-9)
    assert math.isclose(moving.twist.linear.y, heading.linear.y, abs_tol=1e-9)
    assert math.isclose(moving.twist.angular.z, -0.3, abs_tol=1e-9)
    assert set_entity('ent', pose(x=1.0, y=2.0, yaw=0.5)).result == Result.RESULT_OK
    assert api.entity('ent').state.twist == Twist()  # a zero twist stops it

    truth = Latest()
    test_node.create_subscription(Odometry, '/ent/ground_truth', truth, 10)
    commands = test_node.create_publisher(WheelCommand, '/ent/wheel_commands', 10)

    def driven():
        commands.publish(WheelCommand(mode=WheelCommand.EFFORT, values=[0.2, 0.3]))
        api('step_simulation', steps=50)
        return api.entity('ent').state.twist.linear.x != 0.0
    spin_until(test_node, driven)

    def published():
        api('step_simulation', steps=1)
        state = api.entity('ent').state
        spin_until(test_node, lambda: truth.last is not None)
        same = [m for m in truth.messages
                if stamp_ns(m.header.stamp) == stamp_ns(state.header.stamp)]
        return same and (same[-1], state)
    message, state = spin_until(test_node, published)
    assert state.header.frame_id == 'world'
    body = message.twist.twist
    yaw = 2 * math.atan2(state.pose.orientation.z, state.pose.orientation.w)
    # The world-frame twist is the ground truth's body twist turned by the yaw.
    assert math.isclose(state.twist.linear.x, body.linear.x * math.cos(yaw), abs_tol=1e-9)
    assert math.isclose(state.twist.linear.y, body.linear.x * math.sin(yaw), abs_tol=1e-9)
    assert state.twist.angular.z == body.angular.z != 0.0
    assert state.pose.position.x == message.pose.pose.position.x != 1.0

    spawned = api('reset_simulation', scope=ResetSimulation.Request.SCOPE_SPAWNED).result
    assert spawned.result == Result.RESULT_FEATURE_UNSUPPORTED
    before = stamp_ns(state.header.stamp)
    assert api('reset_simulation', scope=ResetSimulation.Request.SCOPE_STATE).result.result == \
        Result.RESULT_OK
    kept = api.entity('ent').state
    assert stamp_ns(kept.header.stamp) == before and kept.pose.position.x == 0.0
    assert kept.twist.linear.x == 0.0
    api('step_simulation', steps=3)
    assert api('reset_simulation', scope=ResetSimulation.Request.SCOPE_TIME).result.result == \
        Result.RESULT_OK
    assert stamp_ns(api.entity('ent').state.header.stamp) == 0
    api('step_simulation', steps=3)
    assert api('reset_simulation').result.result == Result.RESULT_OK  # SCOPE_DEFAULT: all
    assert stamp_ns(api.entity('ent').state.header.stamp) == 0
