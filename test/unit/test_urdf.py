# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The URDF of every kind and robot file (:mod:`mr_dynamics.urdf`), read back by ``yourdfpy``.

The URDF must hold the model's mass properties: its link masses sum to the model's mass, its
composite yaw inertia about base_link's z axis (parallel-axis theorem) is the model's, and its
rigid-body kinetic energy at a moving state is the model's ``kinetic_energy``, which checks
every centre of mass, tensor, joint position and spin axis at once. Wheels roll the way the
model's wheel speeds say, along axis × z.
"""

from __future__ import annotations

import glob
import io
import os
import subprocess
import sys
from typing import Any, Callable

from mr_dynamics import config, models
from mr_dynamics.tools import urdf as urdf_tool
from mr_dynamics.urdf import robot_urdf
import numpy as np
import pytest
import yourdfpy

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROBOT_FILES = sorted(glob.glob(os.path.join(ROOT, 'config', 'robots', '*.yaml')))
TWIST = (0.8, 0.3, 0.5)  # a moving state's body twist (vx [m/s], vy [m/s], wz [rad/s])

#: The model's mass [kg] as it counts it, chassis and wheels.
TOTAL_MASS: dict[str, Callable[[Any], float]] = {
    'car_like': lambda m: m.params.mass,
    'diff_drive': lambda m: m.params.mass,
    'diff_drive_slip': lambda m: m.params.mass,
    'first_order': lambda m: m.params.mass,   # the effective m_v of its energy report
    'mecanum4': lambda m: m.params.mass,
    'omni3': lambda m: m.params.mass,
    'one_wheel': lambda m: m.total_mass,
    'unicycle': lambda m: m.params.mass,
}
#: The model's yaw inertia about base_link's z axis [kg·m²].
YAW_INERTIA: dict[str, Callable[[Any], float]] = {
    'car_like': lambda m: m.inertia_about_axle,
    'diff_drive': lambda m: m.inertia_about_axle,
    'diff_drive_slip': lambda m: m.params.inertia + m.params.mass * m.params.cog_offset ** 2,
    'first_order': lambda m: m.params.inertia,
    'mecanum4': lambda m: m.params.inertia,
    'omni3': lambda m: m.params.inertia,
    'one_wheel': lambda m: (m.params.wheel_diametral_inertia + m.params.carrier_yaw_inertia
                            + m.params.rotor_transverse_inertia),  # upright: I3 of §9.1
    'unicycle': lambda m: m.params.inertia,
}


def parse(text: str) -> yourdfpy.URDF:
    """Read a URDF with yourdfpy (tree built, no meshes); fail unless it validates."""
    robot = yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False)
    assert robot.validate(), robot.errors
    return robot


def link_frames(robot: yourdfpy.URDF) -> dict[str, np.ndarray]:
    """Each link's pose (4×4) in base_link at zero joint angles."""
    return {name: robot.get_transform(name, robot.base_link) for name in robot.link_map}


def mass_properties(robot: yourdfpy.URDF) -> list[tuple[str, float, np.ndarray, np.ndarray]]:
    """(link, mass [kg], centre of mass [m], inertia tensor [kg·m²]), all in base_link."""
    frames, parts = link_frames(robot), []
    for name, link in robot.link_map.items():
        if link.inertial is not None:
            pose = frames[name] @ link.inertial.origin
            rotation = pose[:3, :3]
            parts.append((name, link.inertial.mass, pose[:3, 3],
                          rotation @ link.inertial.inertia @ rotation.T))
    return parts


def joint_axes(robot: yourdfpy.URDF) -> dict[str, np.ndarray]:
    """Each movable joint's axis in base_link."""
    frames = link_frames(robot)
    return {joint.name: frames[joint.child][:3, :3] @ joint.axis
            for joint in robot.robot.joints if joint.type != 'fixed'}


def kinetic_energy(robot: yourdfpy.URDF, linear: np.ndarray, angular: np.ndarray,
                   joint_rates: dict[str, float]) -> float:
    """Kinetic energy [J] of the URDF's links with base_link's twist and the joint rates."""
    parents = {joint.child: joint.name for joint in robot.robot.joints}
    axes, energy = joint_axes(robot), 0.0
    for name, mass, com, inertia in mass_properties(robot):
        spin = angular.copy()
        joint = parents.get(name)
        if joint in axes:
            spin += joint_rates[joint] * axes[joint]
        velocity = linear + np.cross(angular, com)
        energy += 0.5 * mass * velocity @ velocity + 0.5 * spin @ inertia @ spin
    return float(energy)


def moving(model: models.Model[Any], twist: tuple[float, float, float]
           ) -> tuple[np.ndarray, np.ndarray]:
    """Return a state and an input moving at ``twist`` (a kinematic kind's input is v, ω)."""
    u = np.array([twist[0], twist[2]]) if model.kinematic else np.zeros(len(model.input_names))
    return model.moving_state(twist), u


@pytest.fixture(params=models.KINDS)
def robot(request: pytest.FixtureRequest) -> tuple[models.Model[Any], yourdfpy.URDF]:
    """Build the default model of a kind and parse its URDF."""
    model = models.create(request.param)
    return model, parse(robot_urdf(model))


def test_the_expectations_cover_every_kind():
    assert set(TOTAL_MASS) == set(YAW_INERTIA) == set(models.KINDS)


def test_link_masses_sum_to_the_model_mass(robot):
    model, urdf = robot
    total = sum(mass for _, mass, _, _ in mass_properties(urdf))
    assert total == pytest.approx(TOTAL_MASS[model.kind](model), rel=1e-12)


def test_composite_yaw_inertia_is_the_model_yaw_inertia(robot):
    model, urdf = robot
    yaw = sum(inertia[2, 2] + mass * (com[0] ** 2 + com[1] ** 2)
              for _, mass, com, inertia in mass_properties(urdf))
    assert yaw == pytest.approx(YAW_INERTIA[model.kind](model), rel=1e-12)


def test_kinetic_energy_is_the_model_kinetic_energy(robot):
    model, urdf = robot
    x, u = moving(model, TWIST)
    linear, angular = (np.array(v) for v in model.body_twist3d(x, u))
    rates = dict(zip(model.wheel_joint_names, model.wheel_speeds(x, u).tolist()))
    energy = model.kinetic_energy(x, u)
    assert energy > 0.1
    assert kinetic_energy(urdf, linear, angular, rates) == pytest.approx(energy, rel=1e-12)


def test_joints_are_the_model_joints_continuous_or_steering(robot):
    model, urdf = robot
    movable = [j for j in urdf.robot.joints if j.type != 'fixed']
    assert sorted(j.name for j in movable) == sorted(model.wheel_joint_names)
    steering = {model.wheel_joint_names[i] for i in model.steering_joints}
    for joint in movable:
        assert joint.type == ('revolute' if joint.name in steering else 'continuous')
        assert np.linalg.norm(joint.axis) == pytest.approx(1.0)
        assert joint.parent == urdf.base_link == 'base_link'


def test_wheels_roll_along_their_axis_cross_z(robot):
    """A forward translation at 1 m/s turns each rolling wheel at (axis × z)·x / r."""
    model, urdf = robot
    x, u = moving(model, (1.0, 0.0, 0.0))
    speeds = dict(zip(model.wheel_joint_names, model.wheel_speeds(x, u).tolist()))
    axes, rolling = joint_axes(urdf), 0
    for joint in urdf.robot.joints:
        if joint.type != 'continuous':
            continue
        visuals = urdf.link_map[joint.child].visuals
        if not visuals:  # off the ground (the reaction wheel)
            continue
        radius = visuals[0].geometry.cylinder.radius
        heading = np.cross(axes[joint.name], [0.0, 0.0, 1.0])[0]
        assert speeds[joint.name] * radius == pytest.approx(heading, abs=1e-12), joint.name
        rolling += 1
    assert rolling >= 1


def test_car_like_steering_joint_has_the_steering_limit():
    model = models.create('car_like', max_steering_angle=0.3, steering_time_constant=0.1)
    urdf = parse(robot_urdf(model))
    joint = urdf.joint_map['front_steering_joint']
    assert joint.type == 'revolute' and list(joint.axis) == [0.0, 0.0, 1.0]
    assert (joint.limit.lower, joint.limit.upper) == (-0.3, 0.3)
    assert joint.limit.velocity == pytest.approx(2 * 0.3 / 0.1)
    assert joint.origin[0, 3] == model.params.wheelbase


def test_one_wheel_robot_file_has_its_reaction_wheel():
    model, joints = config.load_robot(os.path.join(ROOT, 'config', 'robots', 'one_wheel.yaml'))
    urdf = parse(robot_urdf(model, joints))
    joint = urdf.joint_map['reaction_wheel_joint']
    assert joint.type == 'continuous' and list(joint.axis) == [1.0, 0.0, 0.0]
    inertial = urdf.link_map[joint.child].inertial
    p = model.params
    assert inertial.mass == p.rotor_mass > 0.0
    assert np.diag(inertial.inertia).tolist() == [p.rotor_inertia, p.rotor_transverse_inertia,
                                                  p.rotor_transverse_inertia]


@pytest.mark.parametrize('kind', ['unicycle', 'first_order'])
def test_massless_kinematic_chassis_has_no_inertial(kind):
    """A chassis of mass 0 is left without inertial (valid URDF), not given a zero mass."""
    urdf = parse(robot_urdf(models.create(kind, mass=0.0, inertia=0.0)))
    assert all(link.inertial is None for link in urdf.robot.links)
    assert urdf.link_map['chassis'].inertial is None
    default = parse(robot_urdf(models.create(kind)))
    assert default.link_map['chassis'].inertial.mass == models.create(kind).params.mass


def test_prefix_starts_every_link_and_no_joint():
    model = models.create('mecanum4')
    urdf = parse(robot_urdf(model, prefix='robot1/'))
    assert urdf.base_link == 'robot1/base_link'
    assert all(name.startswith('robot1/') for name in urdf.link_map)
    assert not any(name.startswith('robot1/') for name in urdf.joint_map)
    plain = parse(robot_urdf(model))
    assert sorted(urdf.link_map) == sorted('robot1/' + name for name in plain.link_map)


@pytest.mark.parametrize('kind', models.KINDS)
def test_the_root_link_takes_the_given_name_and_nothing_else_changes(kind):
    model = models.create(kind)
    renamed = robot_urdf(model, prefix='robot1/', base_link='base_footprint')
    assert renamed == robot_urdf(model, prefix='robot1/').replace('"robot1/base_link"',
                                                                   '"robot1/base_footprint"')
    urdf = parse(renamed)
    assert urdf.base_link == 'robot1/base_footprint'
    assert 'robot1/base_link' not in urdf.link_map
    assert {joint.parent for joint in urdf.robot.joints} == {'robot1/base_footprint'}


@pytest.mark.parametrize('kind, name, reason', [
    ('diff_drive', '', 'not empty'),
    ('diff_drive', 'base link', 'without white space'),
    ('diff_drive', 'chassis', 'the name of a link of the model'),
    ('car_like', 'front_wheel', 'the name of a link of the model'),
    ('one_wheel', 'reaction_wheel', 'the name of a link of the model'),
])
def test_a_bad_root_link_name_is_refused_naming_it(kind, name, reason):
    with pytest.raises(ValueError, match=f'base_link = {name!r}: .*{reason}'):
        robot_urdf(models.create(kind), base_link=name)


def test_renamed_joints_name_the_urdf_joints(tmp_path):
    source = os.path.join(ROOT, 'config', 'robots', 'diff_drive.yaml')
    model, _ = config.load_robot(source)
    path = tmp_path / 'renamed.yaml'
    path.write_text(config.robot_file_text(model, ['wheel_l', 'wheel_r']))
    model, joints = config.load_robot(path)
    urdf = parse(robot_urdf(model, joints))
    assert urdf.joint_map['wheel_l'].origin[1, 3] == 0.5 * model.params.wheel_separation
    assert urdf.joint_map['wheel_r'].origin[1, 3] == -0.5 * model.params.wheel_separation


def test_wrong_joint_count_is_refused_naming_the_joints():
    with pytest.raises(ValueError, match=r"joints = \['only'\]: need 2 distinct names"):
        robot_urdf(models.create('diff_drive'), ['only'])


@pytest.mark.parametrize('path', ROBOT_FILES, ids=os.path.basename)
def test_every_shipped_robot_file_gives_a_valid_urdf(path):
    model, joints = config.load_robot(path)
    urdf = parse(robot_urdf(model, joints))
    assert urdf.robot.name == model.kind
    assert sorted(j.name for j in urdf.robot.joints if j.type != 'fixed') == sorted(joints)
    total = sum(mass for _, mass, _, _ in mass_properties(urdf))
    assert total == pytest.approx(TOTAL_MASS[model.kind](model), rel=1e-12)


def test_tool_prints_the_urdf_with_prefix(capsys):
    path = os.path.join(ROOT, 'config', 'robots', 'car_like.yaml')
    assert urdf_tool.main([path, '--prefix', 'car/']) == 0
    model, joints = config.load_robot(path)
    assert capsys.readouterr().out == robot_urdf(model, joints, 'car/')


def test_tool_names_the_root_link_with_base_link(capsys):
    path = os.path.join(ROOT, 'config', 'robots', 'omni3.yaml')
    assert urdf_tool.main([path, '--prefix', 'r2/', '--base-link', 'base_footprint']) == 0
    model, joints = config.load_robot(path)
    out = capsys.readouterr().out
    assert out == robot_urdf(model, joints, 'r2/', 'base_footprint')
    assert parse(out).base_link == 'r2/base_footprint'
    assert urdf_tool.main([path, '--base-link', 'chassis']) == 2
    out, err = capsys.readouterr()
    assert out == '' and err.count('\n') == 1 and "base_link = 'chassis'" in err


@pytest.mark.parametrize('content, field', [
    ('/**:\n  ros__parameters:\n    model: {kind: diff_drive, mass: -1.0}\n', 'mass'),
    ('/**:\n  ros__parameters:\n    model: {kind: tank}\n', 'kind'),
    ('/**:\n  ros__parameters:\n    model: {kind: omni3}\n    joints: [a, b]\n', 'joints'),
])
def test_tool_names_file_and_field_of_a_bad_robot_file(tmp_path, capsys, content, field):
    path = tmp_path / 'bad.yaml'
    path.write_text(content)
    assert urdf_tool.main([str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == '' and err.count('\n') == 1
    assert str(path) in err and field in err


def test_tool_runs_as_a_module():
    path = os.path.join(ROOT, 'config', 'robots', 'one_wheel.yaml')
    result = subprocess.run([sys.executable, '-m', 'mr_dynamics.tools.urdf', path],
                            capture_output=True, text=True, timeout=60, check=True)
    assert parse(result.stdout).link_map['reaction_wheel'].inertial.mass == 0.5
    missing = subprocess.run([sys.executable, '-m', 'mr_dynamics.tools.urdf', 'none.yaml'],
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode == 2 and 'none.yaml' in missing.stderr
    assert missing.stderr.count('\n') == 1
