# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Four mecanum wheels (Tzafestas §3.6, De Villiers & Bright 2010; reference §6).

Wheels front_left, front_right, rear_left, rear_right at (±l_x, ±l_y) with l_x = wheelbase/2,
l_y = wheel_separation/2. Rollers at γ = -roller_angle on front_left/rear_right and
+roller_angle on front_right/rear_left (a left strafe turns front_left and rear_right
backward). No-slip roller constraint: r ω_i = v_cx,i + tan γ_i v_cy,i with the contact velocity
v_c,i = (vx - ω y_i, vy + ω x_i); at 45°, ω_w = (1/r) [[1, -1, -k], [1, 1, k], [1, 1, -k],
[1, -1, k]] ν, k = l_x + l_y (Example 3.4). Dynamics: :mod:`mr_dynamics.models.holonomic`.

State ``[x, y, yaw, vx, vy, omega, <wheel>_wheel_angle × 4]`` (+ motor currents); inputs
``tau_front_left, tau_front_right, tau_rear_left, tau_rear_right`` [N·m] (or voltages).
Steady translation without rotation: vx = r ΣF/… i.e. v = F r² / (4 β) for the strafe
(textbook eq. 3.90 with μ_x = μ_y = 4β/r², μ_φ = 4k²β/r²).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ._common import wheel_radius_field
from .base import Body, FloatArray, register, RobotDescription, Wheel
from .holonomic import HolonomicParams, HolonomicWheeledModel
from ..params import param


@dataclasses.dataclass(frozen=True)
class Mecanum4Params(HolonomicParams):
    """Parameters of ``mecanum4`` (defaults: reference §6, an 8 kg mecanum base)."""

    SECTION = 'mecanum4'
    mass: float = param(8.0, 'kg', 'total mass m', gt=0.0)
    inertia: float = param(0.25, 'kg·m²', 'yaw inertia about the centre I_z', gt=0.0)
    wheel_radius: float = wheel_radius_field(0.05)
    wheelbase: float = param(0.40, 'm', 'distance between front and rear axles (2 l_x)', gt=0.0)
    wheel_separation: float = param(0.36, 'm', 'distance between left and right wheels (2 l_y)',
                                    gt=0.0)
    roller_angle: float = param(math.pi / 4, 'rad', 'roller axis angle to the wheel axis',
                                gt=0.0, lt=math.pi / 2)


@register
class Mecanum4(HolonomicWheeledModel[Mecanum4Params]):
    """Four-mecanum-wheel holonomic base driven by wheel torques."""

    kind = 'mecanum4'
    Params = Mecanum4Params
    description = 'four mecanum wheels, holonomic (Tzafestas §3.6)'
    wheel_labels = ('front_left', 'front_right', 'rear_left', 'rear_right')

    def jacobian(self) -> FloatArray:
        p = self.params
        lx, ly, t = 0.5 * p.wheelbase, 0.5 * p.wheel_separation, math.tan(p.roller_angle)
        rows = []
        for (x, y), sign in zip(((lx, ly), (lx, -ly), (-lx, ly), (-lx, -ly)), (-1, 1, 1, -1)):
            tan_gamma = sign * t
            rows.append([1.0, tan_gamma, -y + tan_gamma * x])
        return np.array(rows) / p.wheel_radius

    def robot_description(self) -> RobotDescription:
        """
        Chassis of the whole mass m (the wheel masses lumped in, as the model counts them).

        Its centre of mass is at base_link (yaw inertia I_z); each wheel, at (±l_x, ±l_y),
        spins about +y (rolling forward) with its spin inertia I_0 (wheel plus the actuator's
        reflected inertia); the rollers have no joints.
        """
        p = self.params
        r, lx, ly = p.wheel_radius, 0.5 * p.wheelbase, 0.5 * p.wheel_separation
        corners = ((lx, ly), (lx, -ly), (-lx, ly), (-lx, -ly))  # the order of wheel_labels
        wheels = tuple(Wheel(i, f'{label}_wheel', r, (x, y, r), (0.0, 1.0, 0.0),
                             self.total_wheel_inertia)
                       for i, (label, (x, y)) in enumerate(zip(self.wheel_labels, corners)))
        return RobotDescription((Body.planar(p.mass, p.inertia),), wheels)
