# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Node parameters: declare with defaults and descriptions, read nested model parameters."""

from __future__ import annotations

import dataclasses
import os
import sys
from typing import Any, Mapping, Sequence, TypeVar

from ament_index_python.packages import get_package_share_directory
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.node import Node

from .. import config
from ..models import Model
from ..params import ParamsBase

P = TypeVar('P', bound=ParamsBase)

#: Parameters every rclpy node declares itself.
RCLPY_OWN = ('use_sim_time', 'start_type_description_service')


def declare(node: Node, name: str, default: Any, description: str) -> Any:
    """Declare ``name`` with a default (unless a params file already did) and return its value."""
    if not node.has_parameter(name):
        node.declare_parameter(name, default, ParameterDescriptor(description=description))
    return node.get_parameter(name).value


def declare_read_only(node: Node, name: str, default: Any, description: str) -> Any:
    """
    Declare ``name`` read-only, with the value given (params file, ``-p``) or ``default``.

    Return that value.
    """
    value = node.get_parameter(name).value if node.has_parameter(name) else default
    if node.has_parameter(name):
        node.undeclare_parameter(name)
    node.declare_parameter(name, value, ParameterDescriptor(description=description,
                                                            read_only=True))
    return value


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


def _ros_value(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _descriptor(meta: Mapping[str, Any]) -> ParameterDescriptor:
    """Read-only descriptor with the field's description, unit and range."""
    unit = meta.get('unit', '')
    descriptor = ParameterDescriptor(
        description=meta.get('description', '') + (f' [{unit}]' if unit and unit != '1' else ''),
        read_only=True)
    if meta.get('kind') == 'number':
        signs = (('gt', '>'), ('ge', '>='), ('lt', '<'), ('le', '<='))
        bounds = [f'{sym} {meta[key]:g}' for key, sym in signs if meta.get(key) is not None]
        descriptor.additional_constraints = ' and '.join(bounds) or 'finite'
    elif meta.get('kind') == 'choice':
        descriptor.additional_constraints = 'one of ' + ', '.join(meta['choices'])
    elif meta.get('kind') == 'integer':
        descriptor.integer_range = [IntegerRange(from_value=meta['ge'], to_value=meta['le'],
                                                 step=1)]
    return descriptor


def _source_of(name: str, args: Sequence[str] | None) -> str:
    """Where the value of parameter ``name`` came from: the command line or the files."""
    typed = list(command_line_overrides(args, f'{name}:='))
    if typed:
        return f'command line (-p {typed[-1]})'
    return ', '.join(params_files(args)) or 'parameters'


def node_parameters(node: Node, cls: type[P], args: Sequence[str] | None,
                    other_prefixes: tuple[str, ...] = ('model.',),
                    others: tuple[str, ...] = ()) -> P:
    """
    Return the node's parameters validated against its schema ``cls``, declared to ROS.

    They are (re)declared read-only with their descriptions and ranges.

    The node must declare parameters from overrides, so that every given name is seen:
    a name that is neither in ``cls`` nor under ``other_prefixes`` (the robot's ``model.*``)
    nor rclpy's own nor one of ``others`` (a co-hosted node's, accepted and ignored) is
    refused with the list of valid ones; a wrong type or value is refused
    with the field, the value and where it came from (config.ConfigError).
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}
    given = {name: _plain(p.value) for name, p in node.get_parameters_by_prefix('').items()}
    unknown = sorted(n for n in given if n not in fields and n not in RCLPY_OWN
                     and n not in others and not n.startswith(other_prefixes))
    if unknown:
        raise config.ConfigError(
            f'{_source_of(unknown[0], args)}: unknown parameter(s) {", ".join(unknown)}; valid: '
            f'{", ".join(fields)} and model.*')
    values = {n: v for n, v in given.items() if n in fields}
    try:
        params = cls.from_dict(values)
    except ValueError as err:
        raise _refusal(cls, values, args, err) from None
    for name, fld in fields.items():
        value = getattr(params, name)
        if fld.metadata.get('kind') == 'names':
            continue  # joint names: declared once the model gives the defaults
        if node.has_parameter(name):
            node.undeclare_parameter(name)
        node.declare_parameter(name, _ros_value(value), _descriptor(fld.metadata))
    return params


def _refusal(cls: type[P], values: Mapping[str, Any], args: Sequence[str] | None,
             err: ValueError) -> config.ConfigError:
    """
    Return the error for ``values`` refused by ``cls``, naming where the bad value came from.

    A value wrong on its own is named with its source (command line or file); otherwise a
    rule across fields refused the combination (checked together, so valid combinations pass).
    """
    for name, value in values.items():
        try:
            cls.check_field(name, value)
        except ValueError as alone:
            return config.ConfigError(f'{_source_of(name, args)}: {alone}')
    return config.ConfigError(f'{", ".join(params_files(args)) or "parameters"}: {err}')


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') else value


def params_files(args: Sequence[str] | None) -> list[str]:
    """Paths given with ``--params-file`` in the ROS arguments (for error messages)."""
    argv = list(sys.argv if args is None else args)
    return [argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg == '--params-file']


def command_line_overrides(args: Sequence[str] | None, prefix: str) -> list[str]:
    """Return the ``-p name:=value`` arguments whose name starts with ``prefix`` (as typed)."""
    argv = list(sys.argv if args is None else args)
    return [argv[i + 1] for i, arg in enumerate(argv[:-1])
            if arg in ('-p', '--param') and argv[i + 1].startswith(prefix)]


def default_robot_file() -> str:
    """Return the installed config/robots/diff_drive.yaml (the default robot)."""
    return os.path.join(get_package_share_directory('mr_dynamics'), 'config', 'robots',
                        'diff_drive.yaml')


def _file_model_spec(paths: Sequence[str]) -> dict[str, Any]:
    """Return the ``model`` mapping the parameter files give (the last file wins, as in rcl)."""
    spec: dict[str, Any] = {}
    for path in paths:
        values = config.ros_parameters(path).get('model')
        if isinstance(values, Mapping):
            spec = dict(values)
    return spec


def _field_metadata(cls: type[ParamsBase], prefix: str) -> dict[str, Mapping[str, Any]]:
    """Metadata of every leaf field of ``cls`` by dotted name (nested sections expanded)."""
    found: dict[str, Mapping[str, Any]] = {}
    for fld in dataclasses.fields(cls):
        if fld.metadata.get('kind') == 'nested':
            found.update(_field_metadata(fld.metadata['cls'], f'{prefix}{fld.name}.'))
        else:
            found[f'{prefix}{fld.name}'] = fld.metadata
    return found


def declare_model(node: Node, model: Model) -> None:
    """
    Declare every model parameter read-only with its value, description, unit and range.

    Then ``ros2 param list/describe`` show the robot in force.
    """
    metadata = _field_metadata(type(model.params), 'model.')
    values = flatten({'kind': model.kind, **model.params.to_dict()}, 'model')
    for name, value in values.items():
        if node.has_parameter(name):
            node.undeclare_parameter(name)
        meta = metadata.get(name, {'description': 'model kind, as models.create takes it'})
        node.declare_parameter(name, _ros_value(value), _descriptor(meta))


def model_from_node(node: Node, args: Sequence[str] | None, robot_file: str | None = None,
                    joints: Sequence[str] | None = None
                    ) -> tuple[Model, tuple[str, ...], str]:
    """
    (model, wheel joints, source) from the node's ``model.*`` and ``joints`` parameters.

    The node must allow undeclared parameters from overrides (a params file). Without
    ``model.*`` it reads ``robot_file`` (default: the installed diff_drive.yaml). Every model
    parameter is then declared read-only with its value, so ``ros2 param`` lists them. Raises
    config.ConfigError naming where the bad value came from: the file, or the ``-p`` override
    on the command line. ``robot_file`` and ``joints`` default to the node's parameters.
    """
    files = params_files(args)
    source = ', '.join(files) or 'parameters'
    if robot_file is None:
        robot_file = declare(node, 'robot_file', '', 'robot YAML used when no model.* '
                             'parameters are given (default: the installed diff_drive.yaml)')
    if joints is None:
        joints = node.get_parameter('joints').value if node.has_parameter('joints') else ()
    spec = nested_parameters(node, 'model')
    if not spec:
        source = robot_file or default_robot_file()
        values = config.ros_parameters(source)
        spec = values.get('model', {})
        files = [source]
        joints = joints or values.get('joints') or ()
    overrides = command_line_overrides(args, 'model.')
    if overrides and files:
        config.model_from_parameters(_file_model_spec(files), source)  # the files alone are fine
        source = f'command line ({" ".join("-p " + o for o in overrides)}) over {source}'
    model = config.model_from_parameters(spec, source)
    declare_model(node, model)
    names = config.joints_for(model, list(joints), source)
    if node.has_parameter('joints'):
        node.undeclare_parameter('joints')
    node.declare_parameter('joints', list(names), ParameterDescriptor(
        description="wheel joint names, in the model's wheel order", read_only=True))
    return model, names, source
