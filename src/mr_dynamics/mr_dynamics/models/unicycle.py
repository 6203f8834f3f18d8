# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Unicycle: the kinematic model of the course module (reference §8.7).

State ``[x, y, yaw, left_wheel_angle, right_wheel_angle]`` [m, m, rad, rad, rad]; inputs
``(v, omega)`` [m/s, rad/s], applied instantly (no inertia)::

    dx/dt = v cos(yaw),  dy/dt = v sin(yaw),  dyaw/dt = omega,
    dθ_l/dt = (v - a omega)/r,  dθ_r/dt = (v + a omega)/r

The twist and wheel speeds are the input's, so ``body_twist``, ``wheel_speeds`` and
``kinetic_energy`` need ``u``. ``mass`` and ``inertia`` only serve the energy report.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, cast, Sequence

import numpy as np

from ._common import wheel_radius_field, wheel_separation_field
from .base import (BatchFunction, Body, ClosureDynamics, differential_wheels, DifferentialWheels,
                   FloatArray, ListFunction, ListStep, Model, register, RobotDescription, Twist)
from ..params import param, ParamsBase


@dataclasses.dataclass(frozen=True)
class UnicycleParams(ParamsBase):
    """Parameters of ``unicycle``."""

    SECTION = 'unicycle'
    wheel_radius: float = wheel_radius_field()
    wheel_separation: float = wheel_separation_field()
    max_linear_velocity: float = param(1.0, 'm/s', 'saturation of |v| (default: the no-load speed '
                                       'of the reference gearmotor, 20 rad/s × 0.05 m)',
                                       gt=0.0, allow_inf=True)
    max_angular_velocity: float = param(4.0, 'rad/s', 'saturation of |omega| (default: about '
                                        'half of what opposite wheels at 1 m/s give on the '
                                        '0.28 m track)', gt=0.0, allow_inf=True)
    mass: float = param(4.0, 'kg', 'mass, for the kinetic-energy report only', ge=0.0)
    inertia: float = param(0.0558, 'kg·m²', 'yaw inertia, for the kinetic-energy report only',
                           ge=0.0)


def _need_input(u: FloatArray | None, what: str) -> FloatArray:
    if u is None:
        raise ValueError(f'unicycle: {what} needs the input u = (v, omega): the model is '
                         'kinematic and has no velocity states')
    return u


@register
class Unicycle(DifferentialWheels, ClosureDynamics, Model[UnicycleParams]):
    """Kinematic unicycle driven by (v, omega)."""

    kind = 'unicycle'
    Params = UnicycleParams
    description = 'kinematic unicycle, inputs (v, omega)'
    state_names = ('x', 'y', 'yaw', 'left_wheel_angle', 'right_wheel_angle')
    input_names = ('v', 'omega')
    input_units = ('m/s', 'rad/s')
    wheel_joint_names = ('left_wheel_joint', 'right_wheel_joint')
    wheel_angle_indices = (3, 4)
    kinematic = True
    list_dynamics = True
    vectorised_dynamics = True

    def __init__(self, params: UnicycleParams) -> None:
        super().__init__(params)
        self.half_track = 0.5 * params.wheel_separation

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        hi = np.array([self.params.max_linear_velocity, self.params.max_angular_velocity])
        return -hi, hi

    def _saturated(self, u: FloatArray) -> tuple[float, float]:
        vmax, wmax = self.params.max_linear_velocity, self.params.max_angular_velocity
        return min(max(float(u[0]), -vmax), vmax), min(max(float(u[1]), -wmax), wmax)

    @functools.cached_property
    def _derivative(self) -> ListFunction:
        """Build the pose and wheel-angle rates under the saturated input, constants bound."""
        r, a = self.params.wheel_radius, self.half_track
        vmax, wmax = self.params.max_linear_velocity, self.params.max_angular_velocity
        cos, sin = math.cos, math.sin

        def derivative(x: list[float], u: list[float]) -> list[float]:
            v, w, yaw = u[0], u[1], x[2]
            v = vmax if v > vmax else -vmax if v < -vmax else v
            w = wmax if w > wmax else -wmax if w < -wmax else w
            return [v * cos(yaw), v * sin(yaw), w, (v - a * w) / r, (v + a * w) / r]
        return derivative

    def fused_stepper(self, method: str, wrap: bool) -> ListStep | None:
        """
        RK4 in one function: the stages' arithmetic of the reference loop, state for state.

        All but the x and y rates depend on the input alone (the yaw and wheel-angle steps,
        the stages' yaw offsets): they are computed for the input last seen and reused while
        the same input objects come back, as a held command's do. Identity, not equality, so
        that a reused value is exactly that input's. The two middle stages have the same yaw,
        so the same rates k: ``2.0 * (k + k)`` is ``4.0 * k`` exactly (powers of two scale
        without rounding), one cos and one sin fewer.
        """
        if method != 'rk4':
            return None
        r, a = self.params.wheel_radius, self.half_track
        vmax, wmax = self.params.max_linear_velocity, self.params.max_angular_velocity
        cos, sin, pi, turn = math.cos, math.sin, math.pi, 2.0 * math.pi

        def input_terms(u_v: float, u_w: float, dt: float) -> tuple[float, ...]:
            v = vmax if u_v > vmax else -vmax if u_v < -vmax else u_v
            w = wmax if u_w > wmax else -wmax if u_w < -wmax else u_w
            w_l, w_r = (v - a * w) / r, (v + a * w) / r
            sixth = dt / 6.0
            return (u_v, u_w, dt, v, 0.5 * dt * w, dt * w, sixth,
                    sixth * (w + 2.0 * (w + w) + w),
                    sixth * (w_l + 2.0 * (w_l + w_l) + w_l),
                    sixth * (w_r + 2.0 * (w_r + w_r) + w_r))
        held = input_terms(0.0, 0.0, 0.0)  # one tuple, replaced whole: consistent

        def advance(x: list[float], u: list[float], dt: float) -> list[float]:
            nonlocal held
            terms = held
            if u[0] is not terms[0] or u[1] is not terms[1] or dt is not terms[2]:
                terms = held = input_terms(u[0], u[1], dt)
            _, _, _, v, half_turn, full_turn, sixth, d_yaw, d_left, d_right = terms
            px, py, yaw, left, right = x
            mid, end, yaw_next = yaw + half_turn, yaw + full_turn, yaw + d_yaw
            return [px + sixth * (v * cos(yaw) + 4.0 * (v * cos(mid)) + v * cos(end)),
                    py + sixth * (v * sin(yaw) + 4.0 * (v * sin(mid)) + v * sin(end)),
                    (yaw_next + pi) % turn - pi if wrap else yaw_next,
                    left + d_left, right + d_right]
        return advance

    @classmethod
    def batch_dynamics(cls, models: Sequence[Model[Any]]) -> BatchFunction:
        robots = cast(Sequence[Unicycle], models)
        r = np.array([m.params.wheel_radius for m in robots])
        a = np.array([m.half_track for m in robots])
        vmax = np.array([m.params.max_linear_velocity for m in robots])
        wmax = np.array([m.params.max_angular_velocity for m in robots])

        def derivative(x: FloatArray, u: FloatArray) -> FloatArray:
            v = np.minimum(np.maximum(u[0], -vmax), vmax)
            w = np.minimum(np.maximum(u[1], -wmax), wmax)
            return np.array([v * np.cos(x[2]), v * np.sin(x[2]), w, (v - a * w) / r,
                             (v + a * w) / r])
        return derivative

    def body_twist(self, x: FloatArray, u: FloatArray | None = None) -> Twist:
        v, w = self._saturated(_need_input(u, 'body_twist'))
        return v, 0.0, w

    def wheel_speeds(self, x: FloatArray, u: FloatArray | None = None) -> FloatArray:
        v, w = self._saturated(_need_input(u, 'wheel_speeds'))
        r, a = self.params.wheel_radius, self.half_track
        return np.array([(v - a * w) / r, (v + a * w) / r])

    def kinetic_energy(self, x: FloatArray, u: FloatArray | None = None) -> float:
        v, w = self._saturated(_need_input(u, 'kinetic_energy'))
        return 0.5 * self.params.mass * v * v + 0.5 * self.params.inertia * w * w

    def power(self, x: FloatArray, u: FloatArray) -> tuple[float, float]:
        return 0.0, 0.0

    def robot_description(self) -> RobotDescription:
        """
        Chassis with the energy report's mass and yaw inertia, and two massless wheels.

        Kinematic: nothing here has dynamics; a chassis of mass 0 has no inertial in the URDF
        (see :mod:`mr_dynamics.urdf`). The wheels have no spin inertia.
        """
        p = self.params
        return RobotDescription((Body.planar(p.mass, p.inertia),),
                                differential_wheels(p.wheel_radius, self.half_track, 0.0))


def exact_step(x: FloatArray, v: float, omega: float, dt: float) -> FloatArray:
    """Closed-form pose after ``dt`` at constant (v, omega) (reference §8.7); poses only."""
    px, py, yaw = float(x[0]), float(x[1]), float(x[2])
    if abs(omega * dt) < 1e-9:
        return np.array([px + v * dt * math.cos(yaw), py + v * dt * math.sin(yaw), yaw])
    k = v / omega
    return np.array([px + k * (math.sin(yaw + omega * dt) - math.sin(yaw)),
                     py - k * (math.cos(yaw + omega * dt) - math.cos(yaw)), yaw + omega * dt])
