# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Three-wheel omnidirectional robot (Tzafestas §3.5; Watanabe 1998, Kalmar-Nagy; reference §5).

Wheel i sits at robot_radius D from the centre at angle θ_i and rolls along (-sin θ_i, cos θ_i):
r ω_i = -sin θ_i vx + cos θ_i vy + D ω. Default θ = (0, 2π/3, 4π/3), wheel 1 on +x. Dynamics:
:mod:`mr_dynamics.models.holonomic` (the body-frame form of Watanabe's eq. 3.77 with k = 1). With
``actuator: dc_motor`` and massless wheels it is the voltage-driven model of Example 3.2
(Kalmar-Nagy): drive force α E_i - β_v r ω_i with α = η N K_t/(R_a r), β_v = N²(η K_t K_e/R_a +
b_m)/r².

State ``[x, y, yaw, vx, vy, omega, wheel_1..3 angles]`` (+ currents); inputs ``tau_1..3`` [N·m].
Steady states: translation (Σu = 0) gives ω_i = u_i/β; rotation (equal u) ω = r u/(β D).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ._common import motor_field, torque_field, wheel_inertia_field, wheel_radius_field
from .base import Body, FloatArray, register, RobotDescription, Wheel
from .holonomic import HolonomicParams, HolonomicWheeledModel
from ..actuators import DCMotorParams, TorqueActuatorParams
from ..params import param, vector


@dataclasses.dataclass(frozen=True)
class Omni3Params(HolonomicParams):
    """Parameters of ``omni3`` (defaults: reference §5)."""

    SECTION = 'omni3'
    mass: float = param(3.0, 'kg', 'total mass m', gt=0.0)
    inertia: float = param(0.05, 'kg·m²', 'yaw inertia about the centre I_v', gt=0.0)
    wheel_radius: float = wheel_radius_field(0.03)
    robot_radius: float = param(0.15, 'm', 'wheel distance from the centre D', gt=0.0)
    wheel_angles: tuple[float, ...] = vector((0.0, 2 * math.pi / 3, 4 * math.pi / 3), 'rad',
                                             'mounting angle θ_i of each wheel from +x')
    wheel_inertia: float = wheel_inertia_field(1.1e-4)
    # The reference's 2e-4 kg·m² per wheel (wheel + rotor) split as 1.1e-4 wheel and 9e-5
    # drivetrain, for either actuator (J_m = 9e-5 / 30²).
    torque: TorqueActuatorParams = torque_field(reflected_inertia=9e-5)
    motor: DCMotorParams = motor_field(rotor_inertia=1e-7)
    viscous_friction: float = param(1e-3, 'N·m·s/rad', 'viscous friction c per wheel', ge=0.0)

    def validate(self) -> None:
        rank = np.linalg.matrix_rank(np.array([[-math.sin(t), math.cos(t), 1.0]
                                               for t in self.wheel_angles]))
        if rank < 3:
            raise ValueError(f'omni3.wheel_angles = {self.wheel_angles!r}: the wheels must not '
                             'make the base uncontrollable (rank 3 needed)')


@register
class Omni3(HolonomicWheeledModel[Omni3Params]):
    """Three omni wheels at configurable angles: holonomic base driven by wheel torques."""

    kind = 'omni3'
    Params = Omni3Params
    description = 'three-wheel omnidirectional robot (Tzafestas §3.5)'
    wheel_labels = ('wheel_1', 'wheel_2', 'wheel_3')
    wheel_name_format = '{label}'

    def jacobian(self) -> FloatArray:
        p = self.params
        return np.array([[-math.sin(t), math.cos(t), p.robot_radius]
                         for t in p.wheel_angles]) / p.wheel_radius

    def robot_description(self) -> RobotDescription:
        """
        Chassis of the whole mass m (the wheel masses lumped in, as the model counts them).

        Its centre of mass is at base_link (yaw inertia I_v); wheel i, at D (cos θ_i, sin θ_i),
        spins about -(cos θ_i, sin θ_i) (towards the centre: positive spin rolls it along
        (-sin θ_i, cos θ_i)) with its spin inertia I_0 (wheel plus the actuator's reflected
        inertia); the rollers have no joints.
        """
        p = self.params
        r, d = p.wheel_radius, p.robot_radius
        wheels = tuple(Wheel(i, label, r, (d * math.cos(t), d * math.sin(t), r),
                             (-math.cos(t), -math.sin(t), 0.0), self.total_wheel_inertia)
                       for i, (label, t) in enumerate(zip(self.wheel_labels, p.wheel_angles)))
        return RobotDescription((Body.planar(p.mass, p.inertia),), wheels)
