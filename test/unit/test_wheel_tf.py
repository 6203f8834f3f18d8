# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The URDF's transforms (:mod:`mr_dynamics.wheel_tf`) for the simulator's /tf_static and wheel TFs.

Checked against ``yourdfpy``'s forward kinematics of the same URDF (what robot_state_publisher
computes from it and the joint positions), against what each model declares in
``robot_description()``, and, for ``one_wheel``, against the lean frame it reports on
odom -> base_link.
"""

from __future__ import annotations

import io
import math

from mr_dynamics import models, wheel_tf
from mr_dynamics.urdf import BASE_LINK, robot_urdf
import numpy as np
import pytest
import yourdfpy

PREFIX = 'robot7/'
#: A URDF with an origin rotation, a non-unit axis and a default axis (x).
TILTED = """<robot name="tilted">
  <link name="base_link"/><link name="arm"/><link name="hub"/><link name="tool"/>
  <joint name="arm_joint" type="fixed"><parent link="base_link"/><child link="arm"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.3 -0.7 1.1"/></joint>
  <joint name="hub_joint" type="continuous"><parent link="arm"/><child link="hub"/>
    <origin xyz="0.5 -0.1 0.05" rpy="-0.4 0.2 2.5"/><axis xyz="1 2 -2"/></joint>
  <joint name="tool_joint" type="revolute"><parent link="hub"/><child link="tool"/>
    <origin xyz="0 0 0.2"/><limit lower="-3" upper="3" effort="0" velocity="1"/></joint>
</robot>
"""


def matrix(transform: wheel_tf.Transform) -> np.ndarray:
    """Homogeneous 4x4 matrix of a (translation, quaternion (x, y, z, w)) transform."""
    (tx, ty, tz), (x, y, z, w) = transform
    out = np.eye(4)
    out[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                   [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                   [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    out[:3, 3] = tx, ty, tz
    return out


def rodrigues(axis: tuple[float, float, float], angle: float) -> np.ndarray:
    """Rotation matrix by ``angle`` [rad] about the unit ``axis``."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]],
                  [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * k @ k


def in_chain(joints: wheel_tf.JointTransforms, positions: list[float], child: str) -> np.ndarray:
    """Pose of link ``child`` in the root, composed joint by joint up the tree."""
    transforms = {j.child: (j.parent, matrix(j.transform)) for j in joints.fixed}
    transforms.update({j.child: (j.parent, matrix(t)) for j, t in zip(
        joints.rotating, joints.rotating_transforms(positions))})
    pose = np.eye(4)
    while child in transforms:
        child, step = transforms[child]
        pose = step @ pose
    return pose


def check_against_yourdfpy(urdf: str, names: tuple[str, ...], positions: list[float]) -> None:
    """Every link's pose in the root equals yourdfpy's at ``positions``."""
    robot = yourdfpy.URDF.load(io.StringIO(urdf), build_scene_graph=True, load_meshes=False)
    robot.update_cfg(dict(zip(names, positions)))
    joints = wheel_tf.joint_transforms(urdf, names)
    for link in robot.link_map:
        np.testing.assert_allclose(in_chain(joints, positions, link),
                                   robot.get_transform(link, robot.base_link),
                                   rtol=0, atol=1e-12, err_msg=link)


@pytest.mark.parametrize('kind', models.KINDS)
def test_every_link_is_where_yourdfpy_puts_it(kind: str) -> None:
    model = models.create(kind)
    names = model.wheel_joint_names
    limits = {s.joint: s.limit for s in model.robot_description().steering}
    rng = np.random.default_rng(sum(map(ord, kind)))
    for _ in range(3):
        positions = [float(rng.uniform(-limits[i], limits[i])) if i in limits
                     else float(rng.uniform(-20.0, 20.0)) for i in range(len(names))]
        check_against_yourdfpy(robot_urdf(model, names, PREFIX), names, positions)


def test_origin_rotations_and_axes_are_composed_as_yourdfpy_does() -> None:
    names = ('tool_joint', 'hub_joint')
    for positions in ([0.0, 0.0], [0.7, -2.9], [-2.2, 11.0]):
        check_against_yourdfpy(TILTED, names, positions)


@pytest.mark.parametrize('root', [BASE_LINK, 'base_footprint'])
@pytest.mark.parametrize('kind', models.KINDS)
def test_the_joints_are_the_declared_parts(kind: str, root: str) -> None:
    """Fixed: each body at the root link; rotating: each wheel and steered wheel at its place."""
    model = models.create(kind)
    names = tuple(f'{name}_renamed' for name in model.wheel_joint_names)
    joints = wheel_tf.joint_transforms(robot_urdf(model, names, PREFIX, root), names)
    description = model.robot_description()
    base = PREFIX + root
    assert {(j.name, j.parent, j.child, j.transform) for j in joints.fixed} == {
        (f'{b.name}_joint', base, PREFIX + b.name, ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)))
        for b in description.bodies}
    declared = {names[p.joint]: p for p in (*description.wheels, *description.steering)}
    assert {(j.name, j.parent, j.child, j.index, j.translation) for j in joints.rotating} == {
        (name, base, PREFIX + p.link, p.joint, p.position) for name, p in declared.items()}
    for joint in joints.rotating:  # the unit axis, normalised again as KDL does
        np.testing.assert_allclose(joint.axis, declared[joint.name].axis, rtol=0, atol=1e-15)
    assert joints.joint_count == len(names)


@pytest.mark.parametrize('kind', models.KINDS)
def test_a_joint_turns_its_link_by_its_position_about_its_axis(kind: str) -> None:
    model = models.create(kind)
    names = model.wheel_joint_names
    joints = wheel_tf.joint_transforms(robot_urdf(model, names), names)
    positions = [0.4 + 0.9 * i for i in range(len(names))]
    for joint, (translation, rotation) in zip(joints.rotating,
                                              joints.rotating_transforms(positions)):
        angle = positions[joint.index]
        assert translation == joint.translation
        assert math.isclose(math.fsum(q * q for q in rotation), 1.0, abs_tol=1e-15)
        np.testing.assert_allclose(matrix((translation, rotation))[:3, :3],
                                   rodrigues(joint.axis, angle), rtol=0, atol=1e-15)
        # The quaternion's angle about the axis is the position (what a TF reader recovers).
        along = sum(q * a for q, a in zip(rotation[:3], joint.axis))
        assert math.isclose(2.0 * math.atan2(along, rotation[3]), angle, abs_tol=1e-15)


def test_one_wheel_frames_agree_with_the_lean_frame_of_odom_to_base_link() -> None:
    """
    Odom -> base_link (the lean frame) then base_link -> wheel put the disk at its centre.

    The centre is R along the leaned z from the contact, R (sin θ right + cos θ up), and the
    disk axle is the leaned y axis, the disk turned by ψ about it.
    """
    model = models.create('one_wheel')
    names = model.wheel_joint_names
    joints = wheel_tf.joint_transforms(robot_urdf(model, names), names)
    x = model.default_state()
    x[:6] = [1.0, -2.0, 0.8, 0.3, 1.7, -0.6]  # x, y, yaw, lean, spin, rotor
    px, py, yaw, lean = x[:4]
    base = matrix(model.pose3d(x))
    positions = model.wheel_positions(x).tolist()
    r = model.params.wheel_radius
    right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    centre = np.array([px, py, 0.0]) + r * (math.sin(lean) * right + [0.0, 0.0, math.cos(lean)])
    disk = base @ in_chain(joints, positions, 'wheel')
    np.testing.assert_allclose(disk[:3, 3], centre, rtol=0, atol=1e-12)
    axle = -right * math.cos(lean) + np.array([0.0, 0.0, math.sin(lean)])  # leaned +y (left)
    np.testing.assert_allclose(disk[:3, 1], axle, rtol=0, atol=1e-12)
    np.testing.assert_allclose(disk[:3, :3], base[:3, :3] @ rodrigues((0.0, 1.0, 0.0),
                                                                      x[4]), atol=1e-12)
    rotor = base @ in_chain(joints, positions, 'reaction_wheel')
    np.testing.assert_allclose(rotor[:3, 3], centre, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rotor[:3, :3], base[:3, :3] @ rodrigues((1.0, 0.0, 0.0),
                                                                       x[5]), atol=1e-12)


def test_bad_urdf_and_positions_are_refused_by_name() -> None:
    model = models.create('diff_drive')
    urdf = robot_urdf(model, model.wheel_joint_names)
    with pytest.raises(ValueError, match="'right_wheel_joint' .continuous.: not among the "
                                         "joint_states names \\['left_wheel_joint'\\]"):
        wheel_tf.joint_transforms(urdf, ['left_wheel_joint'])
    joints = wheel_tf.joint_transforms(urdf, model.wheel_joint_names)
    with pytest.raises(ValueError, match=r'positions = \[0.0\]: need 2'):
        joints.rotating_transforms([0.0])
    slider = TILTED.replace('type="continuous"', 'type="prismatic"')
    with pytest.raises(ValueError, match="'hub_joint': type 'prismatic'"):
        wheel_tf.joint_transforms(slider, ['hub_joint', 'tool_joint'])
    with pytest.raises(ValueError, match="'hub_joint' axis = '0 0 0'"):
        wheel_tf.joint_transforms(TILTED.replace('1 2 -2', '0 0 0'), ['hub_joint', 'tool_joint'])
    with pytest.raises(ValueError, match="'arm_joint' origin rpy = '0.3 -0.7': need three"):
        wheel_tf.joint_transforms(TILTED.replace('0.3 -0.7 1.1', '0.3 -0.7'), [])
