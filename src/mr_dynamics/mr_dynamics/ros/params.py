# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Node parameters: declare with defaults and descriptions, read nested model parameters."""

from __future__ import annotations

import os
import sys
from typing import Any, Mapping, Sequence

from ament_index_python.packages import get_package_share_directory
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from .. import config
from ..models import Model


def declare(node: Node, name: str, default: Any, description: str) -> Any:
    """Declare ``name`` with a default (unless a params file already did) and return its value."""
    if not node.has_parameter(name):
        node.declare_parameter(name, default, ParameterDescriptor(description=description))
    return node.get_parameter(name).value


def nested_parameters(node: Node, prefix: str) -> dict[str, Any]:
    """Parameters under ``prefix.`` as a nested dict (``model.motor.gear_ratio`` -> nested)."""
    flat = {name: param.value for name, param in node.get_parameters_by_prefix(prefix).items()}
    tree: dict[str, Any] = {}
    for dotted, value in flat.items():
        *parents, leaf = dotted.split('.')
        level = tree
        for part in parents:
            level = level.setdefault(part, {})
        level[leaf] = list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') \
            else value
    return tree


def flatten(values: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    """Inverse of :func:`nested_parameters`: dotted names to leaf values."""
    flat: dict[str, Any] = {}
    for key, value in values.items():
        name = f'{prefix}.{key}'
        if isinstance(value, Mapping):
            flat.update(flatten(value, name))
        else:
            flat[name] = value
    return flat


def params_files(args: Sequence[str] | None) -> list[str]:
    """Paths given with ``--params-file`` in the ROS arguments (for error messages)."""
    argv = list(sys.argv if args is None else args)
    return [argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg == '--params-file']


def default_robot_file() -> str:
    """The installed config/robots/diff_drive.yaml (the default robot)."""
    return os.path.join(get_package_share_directory('mr_dynamics'), 'config', 'robots',
                        'diff_drive.yaml')


def model_from_node(node: Node, args: Sequence[str] | None) -> tuple[Model, tuple[str, ...], str]:
    """(model, wheel joints, source) from the node's ``model.*`` and ``joints`` parameters.

    The node must allow undeclared parameters from overrides (a params file). Without
    ``model.*`` it reads ``robot_file`` (default: the installed diff_drive.yaml). Every model
    parameter is then declared with its value, so ``ros2 param`` lists them. Raises
    config.ConfigError naming the source, the field and the problem.
    """
    source = ', '.join(params_files(args)) or 'parameters'
    robot_file = declare(node, 'robot_file', '', 'robot YAML used when no model.* parameters '
                         'are given (default: the installed diff_drive.yaml)')
    spec = nested_parameters(node, 'model')
    if not spec:
        source = robot_file or default_robot_file()
        values = config.ros_parameters(source)
        spec = values.get('model', {})
        if not node.has_parameter('joints') and 'joints' in values:
            node.declare_parameter('joints', values['joints'])
    model = config.model_from_parameters(spec, source)
    for name, value in flatten({'kind': model.kind, **model.params.to_dict()}, 'model').items():
        declare(node, name, value, 'model parameter (read at start-up)')
    joints = config.joints_for(model, declare(node, 'joints', list(model.wheel_joint_names),
                                              'wheel joint names, in model order'), source)
    return model, joints, source
