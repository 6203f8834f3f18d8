# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Robot parameter files (ROS 2 ``--params-file`` YAML) to models, without ROS.

A robot file holds one ``ros__parameters`` section (under ``/**`` or a node name) with a
``model`` mapping (``kind`` plus the kind's parameters, nested ones as mappings) and the
``joints`` list naming the wheel joints in the model's wheel order.
"""

from __future__ import annotations

import os
from typing import Any, Mapping, Sequence

import yaml

from . import models
from .params import describe, ordered_fields, ParamsBase


class ConfigError(ValueError):
    """A bad robot file: the message names the file, the field and the problem."""


def ros_parameters(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Return the first ``ros__parameters`` mapping of a params file."""
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError(f'{path}: cannot read parameters: {err}'.replace('\n', ' ')) from None
    values = document_parameters(document)
    if values is None:
        raise ConfigError(f'{path}: no "<node or /**>: ros__parameters:" mapping found')
    return dict(values)


def document_parameters(document: Any) -> Mapping[str, Any] | None:
    """Return the first ``ros__parameters`` mapping of a parsed params document, or None."""
    if isinstance(document, Mapping):
        for section in document.values():
            values = section.get('ros__parameters') if isinstance(section, Mapping) else None
            if isinstance(values, Mapping):
                return values
    return None


def model_from_parameters(values: Mapping[str, Any], source: str = 'parameters'
                          ) -> models.Model[Any]:
    """Build the model from a ``model`` mapping (``kind`` + parameters)."""
    spec = dict(values)
    kind = spec.pop('kind', None)
    if kind is None:
        raise ConfigError(f'{source}: model.kind is missing; valid kinds: '
                          f'{", ".join(models.KINDS)}')
    if not isinstance(kind, str):
        raise ConfigError(f'{source}: model.kind = {kind!r}: need one of '
                          f'{", ".join(models.KINDS)}')
    _need_string_keys(spec, f'{source}: model')
    try:
        return models.create(kind, **spec)
    except ValueError as err:
        raise ConfigError(f'{source}: model: {err}') from None


def _need_string_keys(mapping: Mapping[Any, Any], where: str) -> None:
    """Refuse (ConfigError) a key of ``mapping``, or of a mapping in it, that is no string."""
    for key, value in mapping.items():
        if not isinstance(key, str):
            raise ConfigError(f'{where}: key {key!r} is not a parameter name')
        if isinstance(value, Mapping):
            _need_string_keys(value, f'{where}.{key}')


def joints_for(model: models.Model[Any], joints: Any, source: str = 'parameters'
               ) -> tuple[str, ...]:
    """Return the validated wheel joint names (default: the model's), one per wheel."""
    if joints in (None, [], ()):
        return model.wheel_joint_names
    names = tuple(joints) if isinstance(joints, (list, tuple)) else (joints,)
    if (len(names) != len(model.wheel_joint_names)
            or not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names)):
        raise ConfigError(f'{source}: joints = {joints!r}: need '
                          f'{len(model.wheel_joint_names)} distinct names, in the order '
                          f'{list(model.wheel_joint_names)}')
    return names


def load_robot(path: str | os.PathLike[str]) -> tuple[models.Model[Any], tuple[str, ...]]:
    """(model, wheel joint names) from a robot file; ConfigError naming file and field."""
    values = ros_parameters(path)
    spec = values.get('model')
    if not isinstance(spec, Mapping):
        raise ConfigError(f'{path}: model: missing or not a mapping')
    model = model_from_parameters(spec, str(path))
    return model, joints_for(model, values.get('joints'), str(path))


def _flat(values: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, Mapping):
            flat.update(_flat(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = value
    return flat


def _units(cls: type[ParamsBase], prefix: str = '') -> dict[str, str]:
    units: dict[str, str] = {}
    for row in describe(cls):
        if row['kind'] == 'nested':
            units.update(_units(type(row['default']), f'{prefix}{row["name"]}.'))
        else:
            units[f'{prefix}{row["name"]}'] = row['unit']
    return units


def non_defaults(params: ParamsBase) -> list[str]:
    """``name = value unit`` for every parameter that differs from its kind's default."""
    given, default = _flat(params.to_dict()), _flat(type(params)().to_dict())
    units = _units(type(params))
    return [f'{name} = {value:g}{" " + units[name] if units.get(name, "1") != "1" else ""}'
            if isinstance(value, float) else f'{name} = {value}'
            for name, value in given.items() if value != default.get(name)]


def robot_file_text(model: models.Model[Any], joints: Sequence[str],
                    comments: Sequence[str] = ()) -> str:
    """
    Render a robot file (the layout :func:`load_robot` reads) with every parameter of ``model``.

    ``joints``: the wheel joint names in the model's wheel order; ``comments``: lines of the
    comment block at the top. Parameters appear in listing order, nested ones as mappings;
    floats are written so that they load back exactly.
    """
    def ordered(params: ParamsBase) -> dict[str, Any]:
        values = {f.name: getattr(params, f.name) for f in ordered_fields(type(params))}
        return {name: ordered(value) if isinstance(value, ParamsBase)
                else list(value) if isinstance(value, tuple) else value
                for name, value in values.items()}

    spec = {'kind': model.kind, **ordered(model.params)}
    document = {'/**': {'ros__parameters': {'model': spec, 'joints': list(joints)}}}
    header = ''.join(f'# {line}'.rstrip() + '\n' for text in comments
                     for line in str(text).splitlines() or [''])
    body = yaml.safe_dump(document, sort_keys=False, allow_unicode=True,
                          default_flow_style=False, width=99)
    return header + body
