# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
First-order velocity model of the course module (reference §8.6).

State ``[x, y, yaw, v, omega, left_wheel_angle, right_wheel_angle]``; inputs
``(linear_command, angular_command)`` in command units (with unit gains: target velocities
in m/s and rad/s)::

    τ_v dv/dt + v = K_v u_v,     τ_ω dω/dt + ω = K_ω u_ω

It is exact for the ``diff_drive`` model with b = 0, quasi-static DC motors and no Coulomb
friction, with u_v = (V_r + V_l)/2 and u_ω = (V_r - V_l)/2 [V]: :func:`from_dc_drive` gives
τ_v = m_v r² / (2 b_e), K_v = η N K_t r / (R_a b_e), τ_ω = I_ω r² / (2 a² b_e),
K_ω = η N K_t r / (a R_a b_e), with b_e = η N² K_t K_e / R_a + N² b_m + β.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, cast, Sequence, TYPE_CHECKING

import numpy as np

from ._common import wheel_radius_field, wheel_separation_field
from .base import (BatchFunction, Body, ClosureDynamics, differential_wheels, DifferentialWheels,
                   FloatArray, fused_rk4, ListFunction, ListStep, Model, register,
                   RobotDescription, Twist)
from ..params import param, ParamsBase

if TYPE_CHECKING:
    from .diff_drive import DiffDrive


@dataclasses.dataclass(frozen=True)
class FirstOrderParams(ParamsBase):
    """Parameters of ``first_order``."""

    SECTION = 'first_order'
    linear_time_constant: float = param(0.034, 's', 'time constant τ_v of v', gt=0.0)
    linear_gain: float = param(1.0, 'm/s per command unit', 'steady-state gain K_v', gt=0.0)
    angular_time_constant: float = param(0.027, 's', 'time constant τ_ω of ω', gt=0.0)
    angular_gain: float = param(1.0, 'rad/s per command unit', 'steady-state gain K_ω', gt=0.0)
    wheel_radius: float = wheel_radius_field()
    wheel_separation: float = wheel_separation_field()
    linear_command_limit: float = param(1.0, 'command units', 'saturation of |linear_command| '
                                        '(default: 1 m/s with unit gain, the no-load speed '
                                        '20 rad/s × r of the reference gearmotor)', gt=0.0,
                                        allow_inf=True)
    angular_command_limit: float = param(4.0, 'command units', 'saturation of '
                                         '|angular_command| (default: 4 rad/s with unit gain)',
                                         gt=0.0, allow_inf=True)
    mass: float = param(5.02, 'kg', 'effective translational mass m_v = m + 2 I_0 / r², for '
                        'the energy report (default: that of diff_drive)', ge=0.0)
    inertia: float = param(0.0784, 'kg·m²', 'effective yaw inertia I_ω = I_Q + 2 a² I_0 / r², '
                           'for the energy report (default: that of diff_drive)', ge=0.0)


@register
class FirstOrder(DifferentialWheels, ClosureDynamics, Model[FirstOrderParams]):
    """First-order (v, ω) velocity response, e.g. an identified velocity-controlled base."""

    kind = 'first_order'
    Params = FirstOrderParams
    description = 'first-order velocity model, inputs (linear_command, angular_command)'
    state_names = ('x', 'y', 'yaw', 'v', 'omega', 'left_wheel_angle', 'right_wheel_angle')
    input_names = ('linear_command', 'angular_command')
    input_units = ('command units', 'command units')
    wheel_joint_names = ('left_wheel_joint', 'right_wheel_joint')
    wheel_angle_indices = (5, 6)
    twist_indices = (3, None, 4)
    list_dynamics = True
    vectorised_dynamics = True

    def __init__(self, params: FirstOrderParams) -> None:
        super().__init__(params)
        self.half_track = 0.5 * params.wheel_separation

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        high = np.array([self.params.linear_command_limit, self.params.angular_command_limit])
        return -high, high

    def _saturated(self, u: FloatArray) -> tuple[float, float]:
        vmax, wmax = self.params.linear_command_limit, self.params.angular_command_limit
        return min(max(float(u[0]), -vmax), vmax), min(max(float(u[1]), -wmax), wmax)

    def _dynamics(self, saturate: bool) -> ListFunction:
        """Return the derivative as a closure over the constants (commands saturated or not)."""
        p = self.params
        r, a = p.wheel_radius, self.half_track
        k_v, tau_v, k_w, tau_w = (p.linear_gain, p.linear_time_constant, p.angular_gain,
                                  p.angular_time_constant)
        vmax, wmax = (p.linear_command_limit, p.angular_command_limit) if saturate else \
            (math.inf, math.inf)
        cos, sin = math.cos, math.sin

        def derivative(x: list[float], u: list[float]) -> list[float]:
            yaw, v, w, u_v, u_w = x[2], x[3], x[4], u[0], u[1]
            u_v = vmax if u_v > vmax else -vmax if u_v < -vmax else u_v
            u_w = wmax if u_w > wmax else -wmax if u_w < -wmax else u_w
            return [v * cos(yaw), v * sin(yaw), w, (k_v * u_v - v) / tau_v,
                    (k_w * u_w - w) / tau_w, (v - a * w) / r, (v + a * w) / r]
        return derivative

    @functools.cached_property
    def _derivative(self) -> ListFunction:
        return self._dynamics(saturate=True)

    def fused_stepper(self, method: str, wrap: bool) -> ListStep | None:
        """RK4 written out: the derivative's arithmetic in each stage, for yaw, v and ω."""
        if method != 'rk4':
            return None
        p = self.params
        return fused_rk4(
            ('px', 'py', 'yaw', 'v', 'w', 'left', 'right'),
            ('v{k} * cos(yaw{k})', 'v{k} * sin(yaw{k})', 'w{k}', 'vd{k}', 'wd{k}',
             '(v{k} - a * w{k}) / r', '(v{k} + a * w{k}) / r'), (2, 3, 4),
            ['vd{k}, wd{k} = (drive_v - v{k}) / tau_v, (drive_w - w{k}) / tau_w'],
            {'a': self.half_track, 'r': p.wheel_radius, 'k_v': p.linear_gain,
             'tau_v': p.linear_time_constant, 'k_w': p.angular_gain,
             'tau_w': p.angular_time_constant, 'vmax': p.linear_command_limit,
             'wmax': p.angular_command_limit, 'cos': math.cos, 'sin': math.sin},
            self.wrapped_indices if wrap else (),
            ['u_v, u_w = u[0], u[1]',
             'u_v = vmax if u_v > vmax else -vmax if u_v < -vmax else u_v',
             'u_w = wmax if u_w > wmax else -wmax if u_w < -wmax else u_w',
             'drive_v, drive_w = k_v * u_v, k_w * u_w'])

    @classmethod
    def batch_dynamics(cls, models: Sequence[Model[Any]]) -> BatchFunction:
        robots = cast(Sequence[FirstOrder], models)

        def column(values: Sequence[float]) -> FloatArray:
            return np.array(values, dtype=float)
        r, a = column([m.params.wheel_radius for m in robots]), \
            column([m.half_track for m in robots])
        k_v, tau_v = column([m.params.linear_gain for m in robots]), \
            column([m.params.linear_time_constant for m in robots])
        k_w, tau_w = column([m.params.angular_gain for m in robots]), \
            column([m.params.angular_time_constant for m in robots])
        vmax, wmax = column([m.params.linear_command_limit for m in robots]), \
            column([m.params.angular_command_limit for m in robots])

        def derivative(x: FloatArray, u: FloatArray) -> FloatArray:
            yaw, v, w = x[2], x[3], x[4]
            u_v = np.minimum(np.maximum(u[0], -vmax), vmax)
            u_w = np.minimum(np.maximum(u[1], -wmax), wmax)
            return np.array([v * np.cos(yaw), v * np.sin(yaw), w, (k_v * u_v - v) / tau_v,
                             (k_w * u_w - w) / tau_w, (v - a * w) / r, (v + a * w) / r])
        return derivative

    def twist_rate_for_effort(self, x: FloatArray, effort: FloatArray) -> Twist:
        dx = self._dynamics(saturate=False)(np.asarray(x, dtype=float).tolist(),
                                            np.asarray(effort, dtype=float).tolist())
        return self.body_twist(np.array(dx))

    def velocity_indices(self) -> tuple[int, ...]:
        return (3, 4)

    def wheel_speeds(self, x: FloatArray, u: FloatArray | None = None) -> FloatArray:
        r, a = self.params.wheel_radius, self.half_track
        v, w = float(x[3]), float(x[4])
        return np.array([(v - a * w) / r, (v + a * w) / r])

    def kinetic_energy(self, x: FloatArray, u: FloatArray | None = None) -> float:
        v, w = float(x[3]), float(x[4])
        return 0.5 * self.params.mass * v * v + 0.5 * self.params.inertia * w * w

    def power(self, x: FloatArray, u: FloatArray) -> tuple[float, float]:
        """Power of the equivalent mass-dampers: in m_v v K_v u_v/τ_v + …, lost m_v v²/τ_v."""
        p = self.params
        v, w = float(x[3]), float(x[4])
        u_v, u_w = self._saturated(u)
        supplied = (p.mass * v * p.linear_gain * u_v / p.linear_time_constant
                    + p.inertia * w * p.angular_gain * u_w / p.angular_time_constant)
        lost = (p.mass * v * v / p.linear_time_constant
                + p.inertia * w * w / p.angular_time_constant)
        return supplied, lost

    def robot_description(self) -> RobotDescription:
        """
        Chassis with the energy report's effective mass m_v and yaw inertia I_ω, at base_link.

        These lump the wheels' spin (m_v = m + 2 I_0/r², I_ω = I_Q + 2 a² I_0/r²), so the two
        wheels are massless and have no spin inertia: the URDF's kinetic energy is the
        model's. A chassis of mass 0 has no inertial in the URDF (see :mod:`mr_dynamics.urdf`).
        """
        p = self.params
        return RobotDescription((Body.planar(p.mass, p.inertia),),
                                differential_wheels(p.wheel_radius, self.half_track, 0.0))


def from_dc_drive(model: DiffDrive) -> FirstOrderParams:
    """
    First-order parameters equivalent to a ``diff_drive`` with ``actuator='dc_motor'``.

    Exact when the drive has cog_offset = 0, no Coulomb or rolling friction, quasi-static
    current (armature_inductance = 0) and every wheel driven (not back-driven: the gear
    efficiency differs then); the commands are (V_r + V_l)/2 and (V_r - V_l)/2, each limited
    at the supply voltage (the drive's true bound is |u_v| + |u_ω| <= voltage_limit).
    """
    p = model.params
    if model.actuator_kind != 'dc_motor':
        raise ValueError(f'from_dc_drive needs a diff_drive model with actuator = dc_motor, '
                         f'not {model.actuator_kind!r}')
    m = p.motor
    b_e = (m.gear_efficiency * m.gear_ratio ** 2 * m.torque_constant * m.back_emf_constant
           / m.armature_resistance + m.gear_ratio ** 2 * m.viscous_damping + p.viscous_friction)
    drive = m.gear_efficiency * m.gear_ratio * m.torque_constant / m.armature_resistance
    r, a = p.wheel_radius, 0.5 * p.wheel_separation
    m_v, i_w = model.effective_mass, model.effective_inertia
    return FirstOrderParams(
        linear_command_limit=m.voltage_limit, angular_command_limit=m.voltage_limit,
        linear_time_constant=m_v * r * r / (2.0 * b_e), linear_gain=drive * r / b_e,
        angular_time_constant=i_w * r * r / (2.0 * a * a * b_e),
        angular_gain=drive * r / (a * b_e),
        wheel_radius=r, wheel_separation=p.wheel_separation, mass=m_v, inertia=i_w)
