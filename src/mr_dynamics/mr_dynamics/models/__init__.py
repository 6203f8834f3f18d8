# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The model library: ``create(kind, **params)`` builds any robot model by name.

>>> from mr_dynamics import models
>>> robot = models.create('diff_drive', mass=4.0, wheel_radius=0.05)
>>> robot.state_names[:5]
('x', 'y', 'yaw', 'v', 'omega')
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Any

from .base import FloatArray, Model, register, REGISTRY, WheeledModel, wrap_angle, yaw_quaternion
from .car_like import CarLike, CarLikeParams
from .diff_drive import DiffDrive, DiffDriveParams
from .diff_drive_slip import DiffDriveSlip, DiffDriveSlipParams
from .first_order import FirstOrder, FirstOrderParams
from .mecanum4 import Mecanum4, Mecanum4Params
from .omni3 import Omni3, Omni3Params
from .unicycle import Unicycle, UnicycleParams
from ..friction import terrain as terrain_preset

# Every module of this package is imported, so a kind registers itself (``@register``) by
# existing: a new kind is one module, one robot file and its tests.
for _module in pkgutil.iter_modules(__path__):
    importlib.import_module(f'{__name__}.{_module.name}')

KINDS: tuple[str, ...] = tuple(REGISTRY)
"""The kinds ``create`` accepts, in registration order."""


def model_class(kind: str) -> type[Model[Any]]:
    """Return the class of ``kind``; ValueError listing the valid kinds if unknown."""
    try:
        return REGISTRY[kind]
    except (KeyError, TypeError):  # TypeError: not a name at all (a list, a mapping)
        raise ValueError(f'unknown model kind {kind!r}; valid kinds: {", ".join(KINDS)}') from None


def create(kind: str, **params: Any) -> Model[Any]:
    """
    Build the model ``kind`` from keyword parameters (nested ones as dicts).

    ``terrain='carpet'`` (any preset of :data:`mr_dynamics.friction.TERRAINS`) fills the
    model's ``rolling_resistance`` and ``friction_coefficient`` fields that are not given.
    Unknown kinds or parameters and out-of-range values raise ``ValueError``.
    """
    cls = model_class(kind)
    name = params.pop('terrain', None)
    if name:
        preset = terrain_preset(name)
        fields = set(cls.Params.numeric_names())
        for key in ('rolling_resistance', 'friction_coefficient'):
            if key in fields:
                params.setdefault(key, getattr(preset, key))
    return cls(cls.Params.from_dict(params))


__all__ = ['KINDS', 'REGISTRY', 'CarLike', 'CarLikeParams', 'FloatArray', 'Model', 'WheeledModel',
           'create', 'model_class', 'register',
           'wrap_angle', 'yaw_quaternion', 'DiffDrive', 'DiffDriveParams', 'DiffDriveSlip',
           'DiffDriveSlipParams', 'FirstOrder',
           'FirstOrderParams', 'Mecanum4', 'Mecanum4Params', 'Omni3', 'Omni3Params', 'Unicycle',
           'UnicycleParams']
