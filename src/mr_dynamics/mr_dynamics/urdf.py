# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
A URDF of a model's declared parts (:meth:`~mr_dynamics.models.Model.robot_description`).

Links and joints (REP-105 base_link: x forward, y left, z up):

- the root link (``base_link`` unless named otherwise, as the simulator's ``base_frame_id``),
  with no inertial: KDL, which robot_state_publisher uses, ignores a root link's inertia and
  warns about it, so each body hangs on a fixed joint ``<body>_joint``;
- one link per wheel on a continuous joint named as the robot file's joints (the model's
  ``wheel_joint_names`` unless renamed), its axis the wheel's spin axis;
- one link per steered wheel on a revolute joint, limited to the model's steering limit and
  rate (effort 0: the steering servo is kinematic).

Every link name takes ``prefix`` (e.g. ``robot1/``, as the simulator's ``tf_frame_prefix``);
joint names do not, as ``joint_states`` carries them (in the robot's namespace).

A link has an inertial unless its mass and inertia are all zero: a massless part (a
kinematic kind's chassis of mass 0, its wheels) gets none, which is valid URDF, rather than the
``<mass value="0"/>`` that simulators reject. A wheel's tensor about its centre is that of a
body symmetric about its axis a: I_d (1 - a aᵀ) + J a aᵀ. Masses and inertias are the model's,
so they sum to its mass and, by the parallel-axis theorem, to its yaw inertia; where a kind
lumps its wheels' masses into the chassis, the wheel links carry only their spin inertia.
Visuals: a cylinder per rolling wheel (the models declare no width: ``WIDTH_PER_RADIUS``).
"""

from __future__ import annotations

import math
from typing import Any, Sequence
import xml.etree.ElementTree as ET

from .config import joints_for
from .models import Model
from .models.base import Inertia, RobotDescription, Vector3

#: Width of a wheel's visual cylinder per unit radius (display only).
WIDTH_PER_RADIUS = 0.5
BASE_LINK = 'base_link'
ORIGIN = (0.0, 0.0, 0.0)


def robot_urdf(model: Model[Any], joints: Sequence[str] | None = None, prefix: str = '',
               base_link: str = BASE_LINK) -> str:
    """
    Return the URDF (XML text) of ``model``; ``joints``: the wheel joint names (None: defaults).

    ``joints`` are in the model's wheel order, as :func:`mr_dynamics.config.load_robot`
    returns them; ``prefix`` starts every link name; ``base_link`` names the root link, the
    frame every part hangs from. ValueError for bad joint names, or a root link name that is
    empty, holds white space or is the name of one of the model's links.
    """
    names = joints_for(model, joints, 'robot_urdf')
    description = model.robot_description()
    _check_root(base_link, description)
    robot = ET.Element('robot', name=model.kind)
    robot.append(ET.Comment(f' {model.kind} model of mr_dynamics: the masses and inertias are '
                            "the model's (mr_dynamics.urdf) "))
    base = prefix + base_link
    ET.SubElement(robot, 'link', name=base)
    for body in description.bodies:
        _link(robot, prefix + body.name, body.mass, body.com, body.inertia)
        _joint(robot, f'{body.name}_joint', 'fixed', base, prefix + body.name, ORIGIN)
    for wheel in description.wheels:
        link = _link(robot, prefix + wheel.link, wheel.mass, ORIGIN,
                     axisymmetric_inertia(wheel.spin_inertia, wheel.diametral_inertia,
                                          wheel.axis))
        if wheel.radius is not None:
            _cylinder(link, wheel.radius, wheel.axis)
        joint = _joint(robot, names[wheel.joint], 'continuous', base, prefix + wheel.link,
                       wheel.position)
        ET.SubElement(joint, 'axis', xyz=_numbers(wheel.axis))
    for steering in description.steering:
        link = _link(robot, prefix + steering.link, 0.0, ORIGIN, (0.0,) * 6)
        _cylinder(link, steering.radius, steering.axle)
        joint = _joint(robot, names[steering.joint], 'revolute', base, prefix + steering.link,
                       steering.position)
        ET.SubElement(joint, 'axis', xyz=_numbers(steering.axis))
        ET.SubElement(joint, 'limit', lower=_number(-steering.limit),
                      upper=_number(steering.limit), effort='0',
                      velocity=_number(steering.max_rate))
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding='unicode') + '\n'


def axisymmetric_inertia(axial: float, diametral: float, axis: Vector3) -> Inertia:
    """Tensor (ixx, iyy, izz, ixy, ixz, iyz) [kg·m²] of I_d (1 - a aᵀ) + J a aᵀ, a = ``axis``."""
    ax, ay, az = axis
    spread = axial - diametral
    return (diametral + spread * ax * ax, diametral + spread * ay * ay,
            diametral + spread * az * az, spread * ax * ay, spread * ax * az, spread * ay * az)


def _check_root(base_link: str, description: RobotDescription) -> None:
    """Refuse (ValueError) a ``base_link`` the URDF's root link cannot be named."""
    parts = [*(body.name for body in description.bodies),
             *(wheel.link for wheel in description.wheels),
             *(steering.link for steering in description.steering)]
    if not base_link or any(c.isspace() for c in base_link):
        raise ValueError(f'robot_urdf: base_link = {base_link!r}: need a link name, not empty '
                         'and without white space')
    if base_link in parts:
        raise ValueError(f'robot_urdf: base_link = {base_link!r}: the name of a link of the '
                         f'model (its links: {parts})')


def _link(robot: ET.Element, name: str, mass: float, com: Vector3, inertia: Inertia
          ) -> ET.Element:
    """Add a link, with an inertial unless ``mass`` and ``inertia`` are all zero."""
    link = ET.SubElement(robot, 'link', name=name)
    if mass or any(inertia):
        inertial = ET.SubElement(link, 'inertial')
        ET.SubElement(inertial, 'origin', xyz=_numbers(com), rpy='0 0 0')
        ET.SubElement(inertial, 'mass', value=_number(mass))
        ixx, iyy, izz, ixy, ixz, iyz = (_number(value) for value in inertia)
        ET.SubElement(inertial, 'inertia', ixx=ixx, ixy=ixy, ixz=ixz, iyy=iyy, iyz=iyz,
                      izz=izz)
    return link


def _joint(robot: ET.Element, name: str, kind: str, parent: str, child: str,
           position: Vector3) -> ET.Element:
    """Add a joint of type ``kind`` from ``parent`` to ``child`` at ``position`` [m]."""
    joint = ET.SubElement(robot, 'joint', name=name, type=kind)
    ET.SubElement(joint, 'parent', link=parent)
    ET.SubElement(joint, 'child', link=child)
    ET.SubElement(joint, 'origin', xyz=_numbers(position), rpy='0 0 0')
    return joint


def _cylinder(link: ET.Element, radius: float, axis: Vector3) -> None:
    """Add a wheel's visual: a cylinder of ``radius`` [m] along ``axis`` (URDF's is along z)."""
    ax, ay, az = axis
    pitch, yaw = math.atan2(math.hypot(ax, ay), az), math.atan2(ay, ax)  # z to the axis
    visual = ET.SubElement(link, 'visual')
    ET.SubElement(visual, 'origin', xyz='0 0 0', rpy=_numbers((0.0, pitch, yaw)))
    geometry = ET.SubElement(visual, 'geometry')
    ET.SubElement(geometry, 'cylinder', radius=_number(radius),
                  length=_number(WIDTH_PER_RADIUS * radius))


def _number(value: float) -> str:
    """Shortest text that reads back as ``value`` (-0.0 written as 0.0)."""
    return repr(float(value) + 0.0)


def _numbers(values: Sequence[float]) -> str:
    """Space-separated :func:`_number` of each value (a URDF vector)."""
    return ' '.join(_number(v) for v in values)
