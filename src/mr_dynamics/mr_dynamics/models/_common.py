# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Parameter fields shared by several models (geometry, actuator selection)."""

from __future__ import annotations

import dataclasses
from typing import Any, TypedDict, Unpack

from ..actuators import ACTUATORS, DCMotorParams, TorqueActuatorParams
from ..params import choice, nested, param, ParamsBase


def wheel_radius_field(default: float = 0.05) -> Any:
    """Wheel radius r [m]."""
    return param(default, 'm', 'wheel radius r', gt=0.0)


def wheel_separation_field(default: float = 0.28) -> Any:
    """Distance between the left and right wheel contact lines, 2a [m]."""
    return param(default, 'm', 'distance between the wheel contact lines (track, 2a)', gt=0.0)


def actuator_field() -> Any:
    """Which actuator drives the wheels."""
    return choice('torque', ACTUATORS, 'wheel actuator: torque (inputs in N·m) or dc_motor '
                  '(inputs in V, motor parameters under motor.*)')


def torque_field(**defaults: float) -> Any:
    """Parameters of the torque actuator (``defaults``: this kind's own defaults)."""
    return nested(TorqueActuatorParams, 'torque actuator parameters (actuator: torque)',
                  **defaults)


def motor_field(**defaults: float) -> Any:
    """Parameters of the DC motors (``defaults``: this kind's own defaults)."""
    return nested(DCMotorParams, 'DC motor parameters, one motor per wheel (actuator: dc_motor)',
                  **defaults)


class Bounds(TypedDict, total=False):
    """Bounds of a numeric parameter, as :func:`~mr_dynamics.params.param` takes them."""

    gt: float
    ge: float
    lt: float
    le: float


def wheel_inertia_field(default: float, **bounds: Unpack[Bounds]) -> Any:
    """Spin inertia of one bare wheel [kg·m²]; the actuator adds the drivetrain's."""
    return param(default, 'kg·m²', 'spin inertia per wheel, bare wheel I_w (the actuator adds '
                 'its reflected inertia: torque.reflected_inertia or N²·motor.rotor_inertia)',
                 **(bounds or {'ge': 0.0}))


@dataclasses.dataclass(frozen=True)
class ActuatedParams(ParamsBase):
    """
    Base of the wheeled models' parameters: which actuator, its parameters, the wheel.

    Each kind redeclares ``wheel_inertia`` with its default; a kind whose drivetrain differs
    from the default motor's redeclares ``torque`` and ``motor`` with its own defaults, so that
    both actuators reflect the same inertia.
    """

    actuator: str = actuator_field()
    torque: TorqueActuatorParams = torque_field()
    motor: DCMotorParams = motor_field()
    wheel_inertia: float = wheel_inertia_field(0.0)
