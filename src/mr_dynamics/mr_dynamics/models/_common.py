# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Parameter fields shared by several models (geometry, actuator selection)."""

from __future__ import annotations

import dataclasses

from ..actuators import ACTUATORS, DCMotorParams, TorqueActuatorParams
from ..params import choice, nested, param, ParamsBase


def wheel_radius_field(default: float = 0.05) -> float:
    """Wheel radius r [m]."""
    return param(default, 'm', 'wheel radius r', gt=0.0)


def wheel_separation_field(default: float = 0.28) -> float:
    """Distance between the left and right wheel contact lines, 2a [m]."""
    return param(default, 'm', 'distance between the wheel contact lines (track, 2a)', gt=0.0)


def actuator_field() -> str:
    """Which actuator drives the wheels."""
    return choice('torque', ACTUATORS, 'wheel actuator: torque (inputs in N·m) or dc_motor '
                  '(inputs in V, motor parameters under motor.*)')


def torque_field() -> TorqueActuatorParams:
    """Parameters of the torque actuator."""
    return nested(TorqueActuatorParams, 'torque actuator parameters (actuator: torque)')


def motor_field() -> DCMotorParams:
    """Parameters of the DC motors."""
    return nested(DCMotorParams, 'DC motor parameters, one motor per wheel (actuator: dc_motor)')


@dataclasses.dataclass(frozen=True)
class ActuatedParams(ParamsBase):
    """Base of the wheeled models' parameters: which actuator, and its parameters."""

    actuator: str = actuator_field()
    torque: TorqueActuatorParams = torque_field()
    motor: DCMotorParams = motor_field()
