# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Node parameters: declare with defaults and descriptions, read nested model parameters."""

from __future__ import annotations

import sys
from typing import Any, Mapping, Sequence

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node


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
