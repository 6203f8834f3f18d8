# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The public API of mr_dynamics.models: create, KINDS, parameter validation."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from mr_dynamics import integrators, models
from mr_dynamics.params import describe

WHEELED = [k for k in models.KINDS if issubclass(models.REGISTRY[k], models.WheeledModel)]


@pytest.mark.parametrize('kind', models.KINDS)
def test_every_kind_implements_the_api(kind):
    robot = models.create(kind)
    x = robot.default_state()
    u = np.full(len(robot.input_names), 0.1)
    assert robot.kind == kind
    assert isinstance(robot.state_names, tuple) and isinstance(robot.input_names, tuple)
    assert robot.f(x, u).shape == x.shape
    assert len(robot.pose(x)) == 3
    assert len(robot.body_twist(x, u)) == 3
    assert robot.wheel_speeds(x, u).shape == (len(robot.wheel_joint_names),)
    assert robot.wheel_positions(x).shape == (len(robot.wheel_joint_names),)
    assert robot.kinetic_energy(x, u) >= 0.0
    if not robot.kinematic:  # dynamic models at rest
        assert robot.kinetic_energy(x) == 0.0
    assert dataclasses.is_dataclass(robot.params)
    with pytest.raises(dataclasses.FrozenInstanceError):
        robot.params.wheel_radius = 1.0


def test_unknown_kind_lists_the_valid_ones():
    with pytest.raises(ValueError, match='valid kinds: ' + ', '.join(models.KINDS)):
        models.create('tank')


def test_unknown_parameter_lists_the_valid_ones():
    with pytest.raises(ValueError, match=r'unknown parameter\(s\) weight; valid: mass, inertia'):
        models.create('diff_drive', weight=3.0)


def bad_values(row):
    """Values that must be rejected for a numeric field, from its declared range."""
    text = row['range']
    values = [float('nan'), 'heavy', True]
    if not row['allow_inf']:
        values.append(float('inf'))
    if '> 0' in text or '>= 0' in text:
        values.append(-1e-3)
    if '<= 1' in text:
        values.append(1.5)
    return values


def numeric_rows(kind):
    rows = describe(models.REGISTRY[kind].Params)
    for row in rows:
        if row['kind'] == 'number':
            yield row['name'], row


CASES = [(kind, name, value) for kind in models.KINDS for name, row in numeric_rows(kind)
         for value in bad_values(row)]


@pytest.mark.parametrize('kind, name, value', CASES)
def test_every_bad_parameter_is_rejected_naming_field_value_and_range(kind, name, value):
    with pytest.raises(ValueError) as err:
        models.create(kind, **{name: value})
    message = str(err.value)
    assert f'.{name} = {value!r}' in message
    assert 'must be' in message


@pytest.mark.parametrize('kind', WHEELED)
@pytest.mark.parametrize('section, name, value', [
    ('motor', 'armature_resistance', 0.0), ('motor', 'gear_efficiency', 1.2),
    ('motor', 'voltage_limit', -12.0), ('motor', 'armature_inductance', -1e-3),
    ('torque', 'effort_limit', 0.0),
])
def test_bad_nested_actuator_parameters_are_rejected(kind, section, name, value):
    with pytest.raises(ValueError, match=rf'{kind}.{section}.{name} = {value!r}'):
        models.create(kind, actuator='dc_motor', **{section: {name: value}})


def test_bad_choice_and_unknown_nested_parameter():
    with pytest.raises(ValueError,
                       match="actuator = 'hydraulic': must be one of torque, dc_motor"):
        models.create('diff_drive', actuator='hydraulic')
    with pytest.raises(ValueError, match='diff_drive.motor: unknown parameter'):
        models.create('diff_drive', motor={'kv': 3})


def test_terrain_preset_fills_rolling_resistance():
    assert models.create('diff_drive', terrain='sand').params.rolling_resistance == 0.2
    assert models.create('diff_drive', terrain='sand',
                         rolling_resistance=0.1).params.rolling_resistance == 0.1
    with pytest.raises(ValueError, match='terrain'):
        models.create('diff_drive', terrain='lava')


def test_parameter_vectors_round_trip():
    params = models.create('diff_drive').params
    names = ('mass', 'inertia')
    changed = params.from_vector(np.array([5.0, 0.1]), names)
    assert changed.to_vector(names).tolist() == [5.0, 0.1]
    with pytest.raises(ValueError, match='mass'):
        params.from_vector(np.array([-5.0, 0.1]), names)
    assert params.to_dict()['motor']['gear_ratio'] == 30.0


def test_yaw_wrapping_and_teleport():
    robot = models.create('diff_drive')
    x = robot.default_state()
    x[2], x[3], x[5] = 3 * math.pi, 0.4, 12.0
    wrapped = robot.wrap(x)
    assert wrapped[2] == pytest.approx(-math.pi) and wrapped[5] == 12.0
    moved = robot.zero_velocity(robot.with_pose(x, 1.0, 2.0, 0.5))
    assert robot.pose(moved) == (1.0, 2.0, 0.5) and moved[3] == 0.0 and moved[5] == 12.0
    (px, py, pz), (qx, qy, qz, qw) = robot.pose3d(moved)
    assert (pz, qx, qy) == (0.0, 0.0, 0.0) and 2 * math.atan2(qz, qw) == pytest.approx(0.5)


def test_model_layer_imports_without_ros():
    code = ('import sys; import mr_dynamics.models, mr_dynamics.integrators, '
            'mr_dynamics.friction, mr_dynamics.inertia; '
            'bad = [m for m in sys.modules if m.startswith(("rclpy", "rosidl")) or '
            'm.endswith("_msgs")]; print(bad); sys.exit(1 if bad else 0)')
    subprocess.run([sys.executable, '-c', code], check=True)


@pytest.mark.parametrize('kind', models.KINDS)
def test_every_kind_declares_its_capabilities(kind):
    robot = models.create(kind)
    assert models.REGISTRY[kind] is type(robot)
    assert len(robot.input_units) == len(robot.input_names)
    assert robot.actuator_kind in ('torque', 'dc_motor', 'none')
    assert robot.kinematic == (kind == 'unicycle')
    assert robot.steering_input == (1 if kind == 'car_like' else None)
    assert robot.inputs_drive_wheels == (robot.actuator_kind != 'none'
                                         and robot.steering_input is None)
    assert robot.velocity_feedforward() == 0.0
    assert (robot.no_slip_equivalent() is None) == (kind != 'diff_drive_slip')
    if robot.actuator_kind != 'none':
        motor = models.create(kind, actuator='dc_motor')
        assert motor.actuator_kind == 'dc_motor' and motor.velocity_feedforward() > 0.0
        assert motor.input_units[0] == 'V' and robot.input_units[0] == 'N·m'


@pytest.mark.parametrize('kind', models.KINDS)
def test_default_input_limits_are_finite(kind):
    low, high = models.create(kind).input_limits()
    assert np.all(np.isfinite(low)) and np.all(np.isfinite(high))
    assert np.all(low < 0.0) and np.all(high > 0.0)


@pytest.mark.parametrize('kind', models.KINDS)
@pytest.mark.parametrize('actuator', ['torque', 'dc_motor'])
def test_twist_rate_is_the_derivative_of_the_body_twist(kind, actuator):
    robot = models.create(kind)
    if robot.actuator_kind != 'none':
        robot = models.create(kind, actuator=actuator)
    elif actuator == 'dc_motor':
        pytest.skip('no actuator')
    _, high = robot.input_limits()
    u = 0.3 * high
    x0 = robot.moving_state((0.6, 0.1, 0.8), u)
    dt = 1e-5
    _, X = integrators.simulate(robot, x0, u, dt, 2 * dt)
    twist = np.array([robot.body_twist(x, u) for x in X])
    np.testing.assert_allclose(robot.twist_rate(X[1], u), (twist[2] - twist[0]) / (2 * dt),
                               rtol=1e-5, atol=1e-4)
    if robot.kinematic:
        assert robot.twist_rate(X[1], u) == (0.0, 0.0, 0.0)
    else:
        assert np.any(np.abs(robot.twist_rate(X[1], u)) > 1e-3)  # a real test
