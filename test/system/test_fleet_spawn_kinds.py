# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Spawning a robot of every kind into one fleet, and a SimulateSteps goal of 0 steps."""

from __future__ import annotations

import os
import time

from action_msgs.msg import GoalStatus
from harness import Latest, spin_until
from mr_dynamics import config, models
from nav_msgs.msg import Odometry
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import Result, SimulationState
from test_fleet_api import fleet_file, FleetApi, robot_file
from test_simulation_api import Api, DIFF_DRIVE, DT_NS, pose, stamp_ns

#: [s] a goal of 0 steps must be answered within (it does no work: anything longer is a hang).
ZERO_STEPS_DEADLINE = 5.0


def robot_document(kind: str) -> str:
    """Return the text of ``config/robots/KIND.yaml``, else a robot file of its defaults."""
    path = robot_file(kind)
    if os.path.exists(path):
        with open(path, encoding='utf-8') as stream:
            return stream.read()
    model = models.create(kind)
    return config.robot_file_text(model, model.wheel_joint_names)


def test_every_vectorised_kind_spawns_into_a_fleet_and_the_others_are_refused(
        test_node, launch, tmp_path):
    launch('simulator', '-r', '__ns:=/fk', '-p', 'fleet_file:=' + fleet_file(tmp_path, [
        ('robot1', 'diff_drive', (0.0, 0.0, 0.0))]), '-p', 'mode:=lockstep')
    api = FleetApi(test_node, 'fk')
    assert api('step_simulation', steps=37).result.result == Result.RESULT_OK
    spawned_at = api.entity('robot1').state.header.stamp

    spawned = []
    for i, kind in enumerate(models.KINDS):
        made = api.spawn(kind, text=robot_document(kind), at=pose(x=float(i)))
        if models.model_class(kind).vectorised_dynamics:
            assert (made.result.result, made.entity_name) == (Result.RESULT_OK, kind), \
                made.result.error_message
            spawned.append(kind)
        else:
            assert (made.result.result, made.entity_name) == \
                (Result.RESULT_FEATURE_UNSUPPORTED, ''), kind
            assert kind in made.result.error_message
    assert spawned  # the sweep spawned something: a fleet can step some kind
    assert api.names() == ['robot1', *spawned]

    odom = {name: Latest() for name in spawned}
    for name, messages in odom.items():
        test_node.create_subscription(Odometry, f'/fk/{name}/odom', messages, 10)

    def all_published():
        api('step_simulation', steps=20)
        return all(messages.messages for messages in odom.values())
    spin_until(test_node, all_published, timeout=15.0)
    now = stamp_ns(api.entity('robot1').state.header.stamp)
    for name, messages in odom.items():
        message = messages.last
        assert stamp_ns(spawned_at) < stamp_ns(message.header.stamp) <= now, name
        assert (message.header.frame_id, message.child_frame_id) == \
            (f'{name}/odom', f'{name}/base_link')

    for name in spawned:
        assert api('delete_entity', entity=name).result.result == Result.RESULT_OK, name
    assert api.names() == ['robot1']


def test_a_goal_of_zero_steps_succeeds_at_once_and_leaves_the_time(test_node, launch):
    """The .action: feedback after each complete step, so none; OK; the sim time unchanged."""
    launch('simulator', '-r', '__ns:=/zero', '--params-file', DIFF_DRIVE, '-p', 'mode:=lockstep')
    api = Api(test_node, 'zero')
    assert api('step_simulation', steps=5).result.result == Result.RESULT_OK
    before = stamp_ns(api.entity('zero').state.header.stamp)
    assert before == 5 * DT_NS
    assert api.action.wait_for_server(10.0)

    feedback = []
    started = time.monotonic()
    sent = api.action.send_goal_async(SimulateSteps.Goal(steps=0),
                                      feedback_callback=lambda f: feedback.append(f.feedback))
    handle = spin_until(test_node, lambda: sent.done() and sent.result(), ZERO_STEPS_DEADLINE)
    assert handle.accepted
    done = handle.get_result_async()
    spin_until(test_node, done.done, ZERO_STEPS_DEADLINE)
    assert time.monotonic() - started < ZERO_STEPS_DEADLINE
    assert done.result().status == GoalStatus.STATUS_SUCCEEDED
    assert done.result().result.result.result == Result.RESULT_OK
    assert feedback == []
    assert stamp_ns(api.entity('zero').state.header.stamp) == before
    assert api.state() == SimulationState.STATE_PAUSED

    # The service agrees: StepSimulation of 0 steps is OK and takes no time either.
    assert api('step_simulation', steps=0).result.result == Result.RESULT_OK
    assert stamp_ns(api.entity('zero').state.header.stamp) == before
