# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The simulator node in process, for every kind: what it publishes is what its model says."""

from __future__ import annotations

from mr_dynamics_msgs.msg import RobotState
from mr_dynamics_msgs.srv import Step
import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rcl_interfaces.srv import DescribeParameters, SetParameters
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from mr_dynamics import models
from mr_dynamics.nodes.simulator_node import SimulatorNode


def start(in_process, kind, *extra):
    ros = in_process('-r', f'__ns:=/{kind}', '-p', f'model.kind:={kind}',
                     '-p', 'mode:=lockstep', '-p', 'command_timeout:=100.0', *extra)
    node = ros.add(SimulatorNode(context=ros.context))
    return ros, node


def command_for(model):
    """A third of each input's limit (0.3 where unbounded), turning as well as driving."""
    _, high = model.input_limits()
    u = np.where(np.isfinite(high), high / 3.0, 0.3)
    u[-1] *= 0.5
    return u


def held_state(ros, node, kind, u, steps=300):
    """Publish ``u`` until the node holds it, then step ``steps``; the Step response."""
    commands = ros.client.create_publisher(Float64MultiArray, f'/{kind}/commands', 10)
    step = ros.client.create_client(Step, f'/{kind}/step')

    def holding():
        commands.publish(Float64MultiArray(data=u.tolist()))
        return np.allclose(node.sim.command, u)
    ros.spin_until(holding)
    return ros.call(step, Step.Request(steps=steps))


@pytest.mark.parametrize('kind', models.KINDS)
def test_robot_state_fields_are_the_models_for_every_kind(in_process, kind):
    ros, node = start(in_process, kind)
    model = models.create(kind)
    u = command_for(model)
    response = held_state(ros, node, kind, u)
    assert response.success, response.message
    msg: RobotState = response.state
    x = np.array(msg.state)
    assert tuple(msg.state_names) == model.state_names and msg.model_kind == kind
    assert msg.step == 300
    a, alpha = msg.accel.linear, msg.accel.angular
    np.testing.assert_allclose([a.x, a.y, a.z, alpha.x, alpha.y, alpha.z],
                               np.concatenate(model.twist_rate3d(x, u)), rtol=1e-12, atol=1e-12)
    v, w = msg.twist.linear, msg.twist.angular
    np.testing.assert_allclose([v.x, v.y, v.z, w.x, w.y, w.z],
                               np.concatenate(model.body_twist3d(x, u)), rtol=1e-12, atol=1e-12)
    position, orientation = model.pose3d(x)
    p, q = msg.pose.position, msg.pose.orientation
    np.testing.assert_allclose([p.x, p.y, p.z, q.x, q.y, q.z, q.w], [*position, *orientation])
    np.testing.assert_allclose(msg.wheel_velocity, model.wheel_speeds(x, u))
    np.testing.assert_allclose(msg.wheel_position, model.wheel_positions(x))
    assert msg.kinetic_energy == pytest.approx(model.kinetic_energy(x, u))
    assert msg.dissipated_power == pytest.approx(model.power(x, u)[1])
    moving = max(abs(v) for v in model.body_twist(x, u))
    assert moving > 1e-3  # the command really drove it


@pytest.mark.parametrize('kind', models.KINDS)
def test_parameters_are_declared_read_only_with_descriptions(in_process, kind):
    ros, node = start(in_process, kind)
    describe = ros.client.create_client(DescribeParameters,
                                        f'/{kind}/simulator/describe_parameters')
    names = ['dt', 'model.kind', 'joints', 'mode']
    model = models.create(kind)
    numeric = model.params.numeric_names()[0]
    names.append(f'model.{numeric}')
    descriptors = ros.call(describe, DescribeParameters.Request(names=names)).descriptors
    for descriptor in descriptors:
        assert descriptor.read_only and descriptor.description, descriptor.name
    dt = descriptors[0]
    assert '[s]' in dt.description and dt.additional_constraints == '>= 1e-06'
    setter = ros.client.create_client(SetParameters, f'/{kind}/simulator/set_parameters')
    result = ros.call(setter, SetParameters.Request(
        parameters=[Parameter('dt', value=0.002).to_parameter_msg()])).results[0]
    assert not result.successful and 'read-only' in result.reason


@pytest.mark.parametrize('kind', models.KINDS)
def test_a_hosted_bridges_bad_input_is_refused_and_the_node_steps_on(in_process, kind):
    ros, node = start(in_process, kind)
    before = node.sim.command.tolist()
    with node.lock:
        node.apply_input([float('nan')] * len(before))  # what a diverging controller would give
        if node.sim.velocity_commands:
            node.apply_wheel_speeds(np.full(len(node.sim.joint_names) + 1, 1.0))
    assert node.sim.command.tolist() == before and node.sim.velocity_target is None
    step = ros.client.create_client(Step, f'/{kind}/step')
    assert ros.call(step, Step.Request(steps=10)).success


def test_a_fault_right_after_a_reset_is_reported_again(in_process):
    ros, node = start(in_process, 'diff_drive')
    stopped: list[str] = []
    ros.client.create_subscription(
        Log, '/rosout', lambda m: stopped.append(m.msg) if 'integration stopped' in m.msg
        else None, 100)
    step = ros.client.create_client(Step, '/diff_drive/step')
    for attempt in (1, 2):  # the first step after the reset faults too
        with node.lock:
            node.sim.x = np.full(len(node.sim.model.state_names), np.nan)
        assert not ros.call(step, Step.Request(steps=1)).success
        ros.spin_until(lambda: len(stopped) == attempt)
        node.reset_simulation(reset_state=True, reset_time=True)
