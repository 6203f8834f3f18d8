# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Parameter validation with bad values written by hand, field by field (not from metadata).

Each case names a field and a value that the physics forbids; the error must name the field and
repeat the value. The edge cases that are allowed (zero where zero is physical, inf where the
field means "no limit") are listed too, so that a bound made too strict is caught as well.
"""

from __future__ import annotations

import math
import re

import pytest

from mr_dynamics import config, models

NAN, INF = math.nan, math.inf

BAD = [
    # diff_drive
    ('diff_drive', 'mass', -1.0), ('diff_drive', 'mass', 0.0), ('diff_drive', 'mass', NAN),
    ('diff_drive', 'mass', 'heavy'), ('diff_drive', 'mass', True), ('diff_drive', 'mass', None),
    ('diff_drive', 'inertia', 0.0), ('diff_drive', 'inertia', INF),
    ('diff_drive', 'wheel_radius', 0.0), ('diff_drive', 'wheel_radius', -0.05),
    ('diff_drive', 'wheel_separation', 0.0), ('diff_drive', 'wheel_separation', -INF),
    ('diff_drive', 'cog_offset', NAN), ('diff_drive', 'cog_offset', INF),
    ('diff_drive', 'wheel_inertia', -1e-6), ('diff_drive', 'viscous_friction', -0.1),
    ('diff_drive', 'coulomb_friction', -0.01), ('diff_drive', 'rolling_resistance', -0.02),
    ('diff_drive', 'friction_smoothing', 0.0), ('diff_drive', 'friction_smoothing', '0.05'),
    # diff_drive_slip
    ('diff_drive_slip', 'mass', -4.0), ('diff_drive_slip', 'cog_offset', -0.01),
    ('diff_drive_slip', 'caster_offset', 0.0), ('diff_drive_slip', 'wheel_inertia', 0.0),
    ('diff_drive_slip', 'friction_coefficient', 0.0),
    ('diff_drive_slip', 'longitudinal_stiffness', -10.0),
    ('diff_drive_slip', 'cornering_stiffness', 0.0),
    ('diff_drive_slip', 'slip_velocity_floor', 0.0),
    ('diff_drive_slip', 'rolling_resistance', NAN),
    # car_like
    ('car_like', 'mass', 0.0), ('car_like', 'wheelbase', 0.0), ('car_like', 'wheelbase', -0.3),
    ('car_like', 'cog_offset', 0.0), ('car_like', 'wheel_radius', NAN),
    ('car_like', 'front_cornering_stiffness', 0.0), ('car_like', 'rear_cornering_stiffness', -1),
    ('car_like', 'friction_coefficient', -0.8), ('car_like', 'steering_time_constant', 0.0),
    ('car_like', 'steering_gain', 0.0), ('car_like', 'max_steering_angle', 0.0),
    ('car_like', 'max_steering_angle', math.pi / 2), ('car_like', 'max_steering_angle', 2.0),
    ('car_like', 'blend_speed_low', -0.1), ('car_like', 'blend_speed_high', 0.0),
    ('car_like', 'wheel_inertia', -1e-4),
    # omni3
    ('omni3', 'mass', -3.0), ('omni3', 'inertia', 0.0), ('omni3', 'wheel_radius', 0.0),
    ('omni3', 'robot_radius', 0.0), ('omni3', 'viscous_friction', -1e-3),
    ('omni3', 'friction_x', -1.0), ('omni3', 'friction_yaw', NAN),
    # mecanum4
    ('mecanum4', 'mass', 0.0), ('mecanum4', 'wheelbase', 0.0),
    ('mecanum4', 'wheel_separation', -0.36), ('mecanum4', 'roller_angle', 0.0),
    ('mecanum4', 'roller_angle', math.pi / 2), ('mecanum4', 'friction_y', -0.5),
    # unicycle
    ('unicycle', 'wheel_radius', 0.0), ('unicycle', 'max_linear_velocity', 0.0),
    ('unicycle', 'max_angular_velocity', -1.0), ('unicycle', 'mass', -1.0),
    ('unicycle', 'max_linear_velocity', NAN),
    # first_order
    ('first_order', 'linear_time_constant', 0.0), ('first_order', 'angular_time_constant', -0.1),
    ('first_order', 'linear_gain', 0.0), ('first_order', 'angular_gain', INF),
    ('first_order', 'mass', -2.0), ('first_order', 'inertia', NAN),
]


@pytest.mark.parametrize('kind, field, value', BAD)
def test_bad_value_is_rejected_naming_field_and_value(kind, field, value):
    with pytest.raises(ValueError) as err:
        models.create(kind, **{field: value})
    message = str(err.value)
    assert f'{kind}.{field} = {value!r}' in message


MOTOR_BAD = [
    ('armature_resistance', 0.0), ('armature_resistance', -2.0), ('armature_inductance', -1e-3),
    ('torque_constant', 0.0), ('back_emf_constant', -0.02), ('rotor_inertia', -1e-6),
    ('viscous_damping', -1e-6), ('gear_ratio', 0.0), ('gear_efficiency', 0.0),
    ('gear_efficiency', 1.2), ('voltage_limit', 0.0), ('voltage_limit', NAN),
    ('gear_ratio', 'thirty'),
]


@pytest.mark.parametrize('field, value', MOTOR_BAD)
def test_bad_motor_value_is_rejected_for_every_wheeled_kind(field, value):
    for kind in ('diff_drive', 'diff_drive_slip', 'car_like', 'omni3', 'mecanum4'):
        with pytest.raises(ValueError) as err:
            models.create(kind, actuator='dc_motor', motor={field: value})
        assert f'{kind}.motor.{field} = {value!r}' in str(err.value)


@pytest.mark.parametrize('value', [0.0, -1.0, NAN, 'strong'])
def test_bad_effort_limit(value):
    with pytest.raises(ValueError) as err:
        models.create('diff_drive', torque={'effort_limit': value})
    assert f'diff_drive.torque.effort_limit = {value!r}' in str(err.value)


CROSS_FIELD = [
    ('car_like', {'cog_offset': 0.3, 'wheelbase': 0.3}, 'car_like.cog_offset = 0.3'),
    ('car_like', {'cog_offset': 0.4, 'wheelbase': 0.3}, 'car_like.cog_offset = 0.4'),
    ('car_like', {'blend_speed_low': 0.8, 'blend_speed_high': 0.8},
     'car_like.blend_speed_low = 0.8'),
    ('car_like', {'blend_speed_low': 1.0, 'blend_speed_high': 0.5},
     'car_like.blend_speed_low = 1.0'),
    ('diff_drive_slip', {'cog_offset': 0.2, 'caster_offset': 0.2},
     'diff_drive_slip.cog_offset = 0.2: must be < caster_offset = 0.2 [m] (the caster load '
     'm g b / L_c must stay below the weight)'),
    ('omni3', {'wheel_angles': (0.0, 0.0, 0.0)}, 'omni3.wheel_angles'),
    ('omni3', {'wheel_angles': (0.0, 2.0)}, 'omni3.wheel_angles'),
    ('omni3', {'wheel_angles': (0.0, 2.0, NAN)}, 'omni3.wheel_angles'),
    ('omni3', {'wheel_angles': (0.0, True, 4.0)}, 'omni3.wheel_angles'),
    ('omni3', {'wheel_angles': '0 2 4'}, 'omni3.wheel_angles'),
]


@pytest.mark.parametrize('kind, values, expected', CROSS_FIELD)
def test_cross_field_and_vector_rules(kind, values, expected):
    with pytest.raises(ValueError) as err:
        models.create(kind, **values)
    assert expected in str(err.value)


def test_unknown_kind_parameter_and_choice_list_the_valid_ones():
    with pytest.raises(ValueError, match='valid kinds:.*diff_drive'):
        models.create('hovercraft')
    with pytest.raises(ValueError, match='unknown parameter.*wheel_radiu.*valid:.*wheel_radius'):
        models.create('diff_drive', wheel_radiu=0.05)
    with pytest.raises(ValueError, match="diff_drive.actuator = 'stepper': must be one of"):
        models.create('diff_drive', actuator='stepper')
    with pytest.raises(ValueError, match='diff_drive.motor = 5'):
        models.create('diff_drive', motor=5)


ALLOWED_EDGES = [
    ('diff_drive', {'cog_offset': -0.05}), ('diff_drive', {'wheel_inertia': 0.0}),
    ('diff_drive', {'viscous_friction': 0.0, 'coulomb_friction': 0.0, 'rolling_resistance': 0.0}),
    ('diff_drive_slip', {'cog_offset': 0.0, 'rolling_resistance': 0.0, 'viscous_friction': 0.0}),
    ('car_like', {'wheel_inertia': 0.0, 'blend_speed_low': 0.0, 'rolling_resistance': 0.0}),
    ('car_like', {'max_steering_angle': 1.5}),
    ('omni3', {'wheel_inertia': 0.0, 'viscous_friction': 0.0, 'wheel_angles': (0.5, 2.0, 4.0)}),
    ('mecanum4', {'roller_angle': 1.5, 'wheel_inertia': 0.0}),
    ('unicycle', {'max_linear_velocity': INF, 'max_angular_velocity': INF, 'mass': 0.0,
                  'inertia': 0.0}),
    ('first_order', {'mass': 0.0, 'inertia': 0.0}),
    ('diff_drive', {'mass': 4, 'inertia': 1}),  # integers are numbers
]


@pytest.mark.parametrize('kind, values', ALLOWED_EDGES)
def test_physical_edge_values_are_accepted(kind, values):
    robot = models.create(kind, **values)
    for name, value in values.items():
        assert getattr(robot.params, name) == (tuple(value) if isinstance(value, tuple)
                                               else value)


@pytest.mark.parametrize('values', [{'gear_efficiency': 1.0, 'armature_inductance': 0.0,
                                     'rotor_inertia': 0.0, 'viscous_damping': 0.0}])
def test_motor_edge_values_are_accepted(values):
    robot = models.create('diff_drive', actuator='dc_motor', motor=values)
    for name, value in values.items():
        assert getattr(robot.params.motor, name) == value


def test_an_infinite_effort_limit_means_no_limit():
    robot = models.create('diff_drive', torque={'effort_limit': INF})
    low, high = robot.input_limits()
    assert list(high) == [INF, INF] and list(low) == [-INF, -INF]


# --- robot files (config.py) -----------------------------------------------------------------
ROBOT_FILE = """/**:
  ros__parameters:
    model:
      kind: diff_drive
      {field}
    joints: {joints}
"""


def robot_file(tmp_path, field: str = 'mass: 4.0', joints: str = '[l, r]') -> str:
    path = tmp_path / 'robot.yaml'
    path.write_text(ROBOT_FILE.format(field=field, joints=joints), encoding='utf-8')
    return str(path)


def test_a_good_robot_file_loads(tmp_path):
    model, joints = config.load_robot(robot_file(tmp_path, 'wheel_radius: 0.07'))
    assert model.kind == 'diff_drive' and model.params.wheel_radius == 0.07
    assert joints == ('l', 'r')


@pytest.mark.parametrize('field, joints, expected', [
    ('mass: -1.0', '[l, r]', 'model: diff_drive.mass = -1.0'),
    ('mass: .nan', '[l, r]', 'diff_drive.mass = nan'),
    ('mass: heavy', '[l, r]', "diff_drive.mass = 'heavy'"),
    ('wheel_radiu: 0.05', '[l, r]', 'unknown parameter(s) wheel_radiu'),
    ('mass: 4.0', '[l]', 'joints = ['),
    ('mass: 4.0', '[l, l]', 'need 2 distinct names'),
    ('mass: 4.0', '[l, 3]', 'need 2 distinct names'),
])
def test_a_bad_robot_file_names_the_file_and_the_field(tmp_path, field, joints, expected):
    path = robot_file(tmp_path, field, joints)
    with pytest.raises(config.ConfigError) as err:
        config.load_robot(path)
    assert path in str(err.value) and expected in str(err.value)


@pytest.mark.parametrize('text, expected', [
    ('/**:\n  ros__parameters:\n    model: {mass: 4.0}\n', 'model.kind is missing'),
    ('/**:\n  ros__parameters:\n    model: 5\n', 'model: missing or not a mapping'),
    ('model: {kind: diff_drive}\n', 'no "<node or /**>: ros__parameters:" mapping'),
    ('/**: [unclosed\n', 'cannot read parameters'),
])
def test_a_malformed_robot_file_is_rejected(tmp_path, text, expected):
    path = tmp_path / 'robot.yaml'
    path.write_text(text, encoding='utf-8')
    with pytest.raises(config.ConfigError, match=re.escape(expected)):
        config.load_robot(path)


def test_a_missing_robot_file_is_rejected(tmp_path):
    with pytest.raises(config.ConfigError, match='cannot read parameters'):
        config.load_robot(tmp_path / 'absent.yaml')
