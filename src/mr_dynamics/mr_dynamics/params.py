# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Validated, frozen parameter dataclasses: one source of truth for defaults, units and bounds.

A field is declared with :func:`param` (a number with a unit, a description and bounds, in the
spirit of generate_parameter_library's ``gt<>``/``bounds<>`` validators), :func:`choice` (a string
from a fixed set) or :func:`nested` (another parameter dataclass). ``__post_init__`` of
:class:`ParamsBase` converts and checks every field and raises ``ValueError`` naming the field,
the value and the allowed range.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar, Mapping, TypeVar

import numpy as np
import numpy.typing as npt

P = TypeVar('P', bound='ParamsBase')


def param(default: float, unit: str, description: str, *, gt: float | None = None,
          ge: float | None = None, lt: float | None = None, le: float | None = None,
          allow_inf: bool = False) -> Any:
    """Declare a numeric parameter field with a unit, a description and bounds."""
    meta = {'kind': 'number', 'unit': unit, 'description': description, 'gt': gt, 'ge': ge,
            'lt': lt, 'le': le, 'allow_inf': allow_inf}
    return dataclasses.field(default=default, metadata=meta)


def vector(default: tuple[float, ...], unit: str, description: str) -> Any:
    """Declare a fixed-length tuple of finite floats (e.g. wheel mounting angles)."""
    meta = {'kind': 'vector', 'unit': unit, 'description': description, 'length': len(default)}
    return dataclasses.field(default=tuple(default), metadata=meta)


def choice(default: str, choices: tuple[str, ...], description: str) -> Any:
    """Declare a string parameter field restricted to ``choices``."""
    meta = {'kind': 'choice', 'choices': choices, 'description': description, 'unit': ''}
    return dataclasses.field(default=default, metadata=meta)


def nested(cls: type[ParamsBase], description: str, **defaults: Any) -> Any:
    """
    Declare a field holding another parameter dataclass (a dict is converted on init).

    ``defaults`` override the nested class's own defaults for this owner (a kind's drivetrain),
    also when a partial dict is given.
    """
    meta = {'kind': 'nested', 'cls': cls, 'description': description, 'unit': '',
            'defaults': dict(defaults)}
    return dataclasses.field(default_factory=lambda: cls(**defaults), metadata=meta)


def _range_text(meta: Mapping[str, Any]) -> str:
    parts = []
    for key, sym in (('gt', '>'), ('ge', '>='), ('lt', '<'), ('le', '<=')):
        if meta.get(key) is not None:
            parts.append(f'{sym} {meta[key]:g}')
    text = ' and '.join(parts) if parts else 'any finite number'
    return f'{text} [{meta["unit"]}]' if meta.get('unit') else text


def _check_number(owner: str, name: str, value: Any, meta: Mapping[str, Any]) -> float:
    where = f'{owner}.{name}'
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f'{where} = {value!r}: must be a number, {_range_text(meta)}')
    number = float(value)
    if math.isnan(number) or (math.isinf(number) and not meta['allow_inf']):
        raise ValueError(f'{where} = {value!r}: must be finite, {_range_text(meta)}')
    bad = ((meta['gt'] is not None and not number > meta['gt'])
           or (meta['ge'] is not None and not number >= meta['ge'])
           or (meta['lt'] is not None and not number < meta['lt'])
           or (meta['le'] is not None and not number <= meta['le']))
    if bad:
        raise ValueError(f'{where} = {value!r}: out of range, must be {_range_text(meta)}')
    return number


@dataclasses.dataclass(frozen=True)
class ParamsBase:
    """Base of every parameter dataclass: validation, vectors for identification, dict I/O."""

    SECTION: ClassVar[str] = 'params'

    def __post_init__(self) -> None:
        for fld in dataclasses.fields(self):
            object.__setattr__(self, fld.name, self._checked(fld, getattr(self, fld.name)))
        self.validate()

    @classmethod
    def check_field(cls, name: str, value: Any) -> Any:
        """Return ``value`` checked as field ``name`` alone (no rule across fields)."""
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if name not in fields:
            raise ValueError(f'{cls.SECTION}: unknown parameter {name}; valid: '
                             f'{", ".join(cls.names())}')
        return cls._checked(fields[name], value)

    @classmethod
    def _checked(cls, fld: dataclasses.Field[Any], value: Any) -> Any:
        owner, meta = cls.SECTION, fld.metadata
        if meta.get('kind') == 'number':
            return _check_number(owner, fld.name, value, meta)
        if meta.get('kind') == 'choice':
            if value not in meta['choices']:
                raise ValueError(f'{owner}.{fld.name} = {value!r}: must be one of '
                                 f'{", ".join(meta["choices"])}')
            return value
        if meta.get('kind') == 'vector':
            return _check_vector(owner, fld.name, value, meta)
        if 'check' in meta:  # field kinds declared elsewhere (e.g. node_params)
            return meta['check'](f'{owner}.{fld.name}', value)
        if meta.get('kind') == 'nested':
            return _as_nested(owner, fld.name, value, meta)
        return value

    def validate(self) -> None:
        """Cross-field checks; override in subclasses (raise ValueError naming the fields)."""

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Names of the fields, in declaration order."""
        return tuple(f.name for f in ordered_fields(cls))

    @classmethod
    def from_dict(cls: type[P], values: Mapping[str, Any]) -> P:
        """Build from a mapping; unknown keys raise ValueError listing the valid ones."""
        names = list(cls.names())
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise ValueError(f'{cls.SECTION}: unknown parameter(s) {", ".join(unknown)}; '
                             f'valid: {", ".join(names)}')
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict of every field (inverse of :meth:`from_dict`)."""
        return {f.name: (getattr(self, f.name).to_dict() if f.metadata.get('kind') == 'nested'
                         else getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def numeric_names(cls) -> tuple[str, ...]:
        """Names of the numeric (identifiable) top-level fields, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls) if f.metadata.get('kind') == 'number')

    def to_vector(self, names: tuple[str, ...] | None = None) -> npt.NDArray[np.float64]:
        """Values of the numeric fields ``names`` (default: all) as a float array."""
        return np.array([getattr(self, n) for n in names or self.numeric_names()], dtype=float)

    def from_vector(self: P, vector: npt.NDArray[np.float64],
                    names: tuple[str, ...] | None = None) -> P:
        """Copy with the numeric fields ``names`` (default: all) replaced, validated."""
        names = names or self.numeric_names()
        if len(vector) != len(names):
            raise ValueError(f'{self.SECTION}: vector has {len(vector)} values for '
                             f'{len(names)} parameters {names}')
        return dataclasses.replace(self, **{n: float(v) for n, v in zip(names, vector)})


def _check_vector(owner: str, name: str, value: Any, meta: Mapping[str, Any]
                  ) -> tuple[float, ...]:
    where, length = f'{owner}.{name}', meta['length']
    try:
        values = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f'{where} = {value!r}: must be {length} finite numbers '
                         f'[{meta["unit"]}]') from None
    if len(values) != length or not all(math.isfinite(v) for v in values) or \
            any(isinstance(v, bool) for v in value):
        raise ValueError(f'{where} = {value!r}: must be {length} finite numbers [{meta["unit"]}]')
    return values


def _as_nested(owner: str, name: str, value: Any, meta: Mapping[str, Any]) -> Any:
    cls = meta['cls']
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        try:
            return cls.from_dict({**meta['defaults'], **value})
        except ValueError as err:
            raise ValueError(f'{owner}.{err}') from None
    raise ValueError(f'{owner}.{name} = {value!r}: must be a mapping of {cls.SECTION} parameters')


def ordered_fields(cls: type[ParamsBase]) -> list[dataclasses.Field[Any]]:
    """
    Return the fields of ``cls`` in the order listings show them.

    The class's own numbers first, then inherited numbers, then choices and nested sections
    (dataclasses put inherited fields first).
    """
    own = list(vars(cls).get('__annotations__', {}))

    def rank(f: dataclasses.Field[Any]) -> tuple[int, int]:
        if f.metadata.get('kind') == 'number' and f.name in own:
            return 0, own.index(f.name)  # as the class declares them (also redeclared fields)
        return (1 if f.metadata.get('kind') in ('number', 'vector') else 2), 0
    return sorted(dataclasses.fields(cls), key=rank)


def describe(cls: type[ParamsBase]) -> list[dict[str, Any]]:
    """One row per field: name, default, unit, description and allowed range (for docs/ROS)."""
    rows = []
    for fld in ordered_fields(cls):
        meta = fld.metadata
        default = (fld.default_factory() if fld.default_factory is not dataclasses.MISSING
                   else fld.default)
        rng = (_range_text(meta) if meta.get('kind') == 'number' else
               f'{meta["length"]} numbers' if meta.get('kind') == 'vector'
               else meta['range'] if 'range' in meta else ' | '.join(meta.get('choices', ())))
        rows.append({'name': fld.name, 'default': default, 'unit': meta.get('unit', ''),
                     'description': meta.get('description', ''), 'range': rng,
                     'kind': meta.get('kind'), 'allow_inf': bool(meta.get('allow_inf'))})
    return rows
