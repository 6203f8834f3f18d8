# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The transforms robot_state_publisher broadcasts for a URDF, as plain floats (no ROS).

Read from the URDF text (:func:`mr_dynamics.urdf.robot_urdf`): each fixed joint gives one
constant transform, parent link -> child link, for ``/tf_static``; each continuous or revolute
joint (a wheel, a steering joint) gives its joint origin rotated about its axis by the joint
position, for ``/tf`` with the ``joint_states`` positions. As robot_state_publisher (KDL) does:
the child frame is the origin's translation and ``rpy`` rotation (fixed axes: R = Rz Ry Rx),
then the rotation by the position [rad] about the unit axis (default x) in that frame; a
revolute joint's limits are not applied. Quaternions are (x, y, z, w).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence
import xml.etree.ElementTree as ET

Vector3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]
#: A child frame in its parent: translation [m] and rotation quaternion (x, y, z, w).
Transform = tuple[Vector3, Quaternion]
#: URDF joint types that rotate about their axis.
ROTATING = ('continuous', 'revolute')


@dataclasses.dataclass(frozen=True)
class FixedJoint:
    """A fixed joint: ``child`` at ``transform`` in ``parent`` (link names, prefix included)."""

    name: str
    parent: str
    child: str
    transform: Transform


@dataclasses.dataclass(frozen=True)
class RotatingJoint:
    """
    A continuous or revolute joint from ``parent`` to ``child`` (link names).

    ``translation`` [m] and ``rotation`` of the joint origin, ``axis`` the unit rotation axis in
    the origin's frame; ``index``: the joint's position among the ``joint_states`` names.
    """

    name: str
    parent: str
    child: str
    index: int
    translation: Vector3
    rotation: Quaternion
    axis: Vector3

    def transform(self, position: float) -> Transform:
        """Return the child link in the parent at joint ``position`` [rad]."""
        s, c = math.sin(0.5 * position), math.cos(0.5 * position)
        ax, ay, az = self.axis
        return self.translation, multiply(self.rotation, (ax * s, ay * s, az * s, c))


@dataclasses.dataclass(frozen=True)
class JointTransforms:
    """A URDF's fixed joints (constant) and rotating joints (at the joint positions)."""

    fixed: tuple[FixedJoint, ...]
    rotating: tuple[RotatingJoint, ...]
    #: How many positions :meth:`rotating_transforms` takes (the ``joint_states`` names).
    joint_count: int

    @property
    def fixed_frames(self) -> list[tuple[str, str]]:
        """(parent, child) of each fixed joint."""
        return [(joint.parent, joint.child) for joint in self.fixed]

    @property
    def fixed_transforms(self) -> list[Transform]:
        """Transform of each fixed joint, in the order of :attr:`fixed_frames`."""
        return [joint.transform for joint in self.fixed]

    @property
    def rotating_frames(self) -> list[tuple[str, str]]:
        """(parent, child) of each rotating joint."""
        return [(joint.parent, joint.child) for joint in self.rotating]

    def rotating_transforms(self, positions: Sequence[float]) -> list[Transform]:
        """Transform of each rotating joint at ``positions`` [rad] (``joint_states`` order)."""
        if len(positions) != self.joint_count:
            raise ValueError(f'positions = {list(positions)!r}: need {self.joint_count}, one '
                             'per joint_states name')
        return [joint.transform(positions[joint.index]) for joint in self.rotating]


def joint_transforms(urdf: str, joint_names: Sequence[str]) -> JointTransforms:
    """
    Read the joints of ``urdf`` (XML text); ``joint_names``: the ``joint_states`` names.

    ValueError for a rotating joint not among ``joint_names``, a joint type other than fixed,
    continuous or revolute, or a malformed origin or axis.
    """
    names = list(joint_names)
    fixed, rotating = [], []
    for joint in ET.fromstring(urdf).iter('joint'):
        name, kind = joint.get('name', ''), joint.get('type', '')
        parent, child = _link(joint, 'parent', name), _link(joint, 'child', name)
        translation, rotation = _origin(joint, name)
        if kind == 'fixed':
            fixed.append(FixedJoint(name, parent, child, (translation, rotation)))
        elif kind in ROTATING:
            if name not in names:
                raise ValueError(f'URDF joint {name!r} ({kind}): not among the joint_states '
                                 f'names {names}')
            rotating.append(RotatingJoint(name, parent, child, names.index(name), translation,
                                          rotation, _axis(joint, name)))
        else:
            raise ValueError(f'URDF joint {name!r}: type {kind!r}; only fixed, continuous and '
                             'revolute joints are supported')
    return JointTransforms(tuple(fixed), tuple(rotating), len(names))


def multiply(a: Quaternion, b: Quaternion) -> Quaternion:
    """Hamilton product a b of quaternions (x, y, z, w): rotation b, then a."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def rpy_quaternion(roll: float, pitch: float, yaw: float) -> Quaternion:
    """Quaternion of URDF's fixed-axis roll, pitch, yaw [rad]: Rz(yaw) Ry(pitch) Rx(roll)."""
    sr, cr = math.sin(0.5 * roll), math.cos(0.5 * roll)
    sp, cp = math.sin(0.5 * pitch), math.cos(0.5 * pitch)
    sy, cy = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    return multiply((0.0, 0.0, sy, cy), multiply((0.0, sp, 0.0, cp), (sr, 0.0, 0.0, cr)))


def _link(joint: ET.Element, tag: str, name: str) -> str:
    element = joint.find(tag)
    link = element.get('link') if element is not None else None
    if not link:
        raise ValueError(f'URDF joint {name!r}: no <{tag} link="..."/>')
    return link


def _vector(text: str | None, default: Vector3, field: str) -> Vector3:
    """Three numbers from a URDF attribute (``default`` when absent)."""
    if text is None:
        return default
    try:
        x, y, z = (float(v) for v in text.split())
    except ValueError:
        raise ValueError(f'{field} = {text!r}: need three numbers') from None
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise ValueError(f'{field} = {text!r}: need finite numbers')
    return x, y, z


def _origin(joint: ET.Element, name: str) -> Transform:
    """Return the joint origin's translation [m] and rotation (identity when absent)."""
    origin = joint.find('origin')
    xyz, rpy = (None, None) if origin is None else (origin.get('xyz'), origin.get('rpy'))
    translation = _vector(xyz, (0.0, 0.0, 0.0), f'URDF joint {name!r} origin xyz')
    return translation, rpy_quaternion(*_vector(rpy, (0.0, 0.0, 0.0),
                                                f'URDF joint {name!r} origin rpy'))


def _axis(joint: ET.Element, name: str) -> Vector3:
    """Return the joint's unit axis (URDF's default: x)."""
    element = joint.find('axis')
    text = element.get('xyz') if element is not None else None
    field = f'URDF joint {name!r} axis'
    x, y, z = _vector(text, (1.0, 0.0, 0.0), field)
    norm = math.sqrt(x * x + y * y + z * z)
    if norm == 0.0:
        raise ValueError(f'{field} = {text!r}: need a non-zero axis')
    return x / norm, y / norm, z / norm
