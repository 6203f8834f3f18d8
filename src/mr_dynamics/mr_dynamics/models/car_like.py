# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Car-like robot: rear drive, front steer, bicycle model (Tzafestas §3.4, Ex. 3.3; ref. §4).

State ``[x, y, yaw, vx, vy, omega, steering_angle, rear_wheel_angle]`` (+ motor current): pose
and body twist of the rear-axle midpoint Q (base_link), steering angle ψ [rad] and drive-wheel
angle [rad]. Inputs ``(tau_rear, steering_command)``: drive torque [N·m] (or voltage) and a
steering command; the servo is a first-order lag τ_s dψ/dt + ψ = k_s u (target clamped at ±
max_steering_angle). G is b ahead of Q, the front axle L = b + d ahead.

Dynamic bicycle (4b), with v_yG = vy + b ω and F_d = τ/r; slip angles in each wheel's frame,
(v_lon,f, v_lat,f) = R(-ψ) (vx, vy + L ω), so that reverse driving works::

    α_f = -atan2(v_lat,f, |v_lon,f|),  α_r = -atan2(vy, |vx|),  F_y = sat(C α, μ N),
    N_f = m g b / L, N_r = m g d / L
    (m + I_0/r²) dvx/dt = F_d - F_yf sin ψ - F_rr + m v_yG ω
    m (dv_yG/dt + vx ω) = F_yr + F_yf cos ψ,     I_G dω/dt = d F_yf cos ψ - b F_yr

Slip angles are ill-defined at low speed, so below blend_speed_high the derivative blends
smoothly (smoothstep) into the kinematic bicycle without lateral slip (4a), in which
dvx/dt = [F_d cos²ψ - (I_Q/L²) vx ψ' tan ψ] / (m cos²ψ + (I_Q/L²) sin²ψ), yaw rate follows
vx tan ψ / L and vy relaxes to zero. Starting from rest therefore works.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from ._common import (ActuatedParams, motor_field, torque_field, wheel_inertia_field,
                      wheel_radius_field)
from .base import (Body, FloatArray, ListFunction, register, RobotDescription, Steering, Wheel,
                   WheeledModel)
from ..actuators import DCMotorParams, TorqueActuatorParams, WheelTorque
from ..friction import GRAVITY
from ..params import param

RELAXATION = 0.02  # time constant pulling vy and ω to the kinematic values at low speed [s]


@dataclasses.dataclass(frozen=True)
class CarLikeParams(ActuatedParams):
    """Parameters of ``car_like`` (defaults: reference §4, a 1:10 scale car)."""

    SECTION = 'car_like'
    mass: float = param(3.0, 'kg', 'total mass m', gt=0.0)
    inertia: float = param(0.06, 'kg·m²', 'yaw inertia about the centre of mass I_G', gt=0.0)
    wheelbase: float = param(0.26, 'm', 'rear to front axle L', gt=0.0)
    cog_offset: float = param(0.13, 'm', 'centre of mass ahead of the rear axle (b)', gt=0.0)
    wheel_radius: float = wheel_radius_field(0.05)
    wheel_inertia: float = wheel_inertia_field(5.5e-5)
    # The reference's 1e-4 kg·m² (driven wheels and drivetrain) split as 5.5e-5 wheels and
    # 4.5e-5 drivetrain, for either actuator (J_m = 4.5e-5 / 30²).
    torque: TorqueActuatorParams = torque_field(reflected_inertia=4.5e-5)
    motor: DCMotorParams = motor_field(rotor_inertia=5e-8)
    front_cornering_stiffness: float = param(100.0, 'N/rad', 'C_f', gt=0.0)
    rear_cornering_stiffness: float = param(100.0, 'N/rad', 'C_r', gt=0.0)
    friction_coefficient: float = param(0.8, '1', 'tyre-ground friction coefficient μ', gt=0.0)
    rolling_resistance: float = param(0.0, '1', 'rolling-resistance coefficient C_rr', ge=0.0)
    steering_time_constant: float = param(0.08, 's', 'steering servo lag τ_s', gt=0.0)
    steering_gain: float = param(0.4, 'rad per unit command', 'steering servo gain k_s', gt=0.0)
    max_steering_angle: float = param(0.4, 'rad', 'steering limit ψ_max', gt=0.0,
                                      lt=math.pi / 2)
    blend_speed_low: float = param(0.3, 'm/s', 'below: kinematic bicycle', ge=0.0)
    blend_speed_high: float = param(0.8, 'm/s', 'above: dynamic bicycle', gt=0.0)
    friction_smoothing: float = param(0.01, 'm/s', 'speed over which rolling resistance ramps '
                                      'up (tanh)', gt=0.0)

    def validate(self) -> None:
        if not self.cog_offset < self.wheelbase:
            raise ValueError(f'car_like.cog_offset = {self.cog_offset!r}: must be < wheelbase '
                             f'= {self.wheelbase!r} [m]')
        if not self.blend_speed_low < self.blend_speed_high:
            raise ValueError(f'car_like.blend_speed_low = {self.blend_speed_low!r}: must be < '
                             f'blend_speed_high = {self.blend_speed_high!r} [m/s]')


@register
class CarLike(WheeledModel[CarLikeParams]):
    """Rear-drive, front-steer bicycle with lateral tyre forces and a steering servo."""

    kind = 'car_like'
    Params = CarLikeParams
    description = 'car-like bicycle model, lateral tyre forces, steering lag (Tzafestas §3.4)'
    mech_state_names = ('x', 'y', 'yaw', 'vx', 'vy', 'omega', 'steering_angle',
                        'rear_wheel_angle')
    wheel_labels = ('rear',)
    wheel_joint_names = ('rear_wheel_joint', 'front_steering_joint')
    steering_joints = (1,)
    wheel_angle_indices = (7, 6)
    mech_velocity_indices = (3, 4, 5)
    twist_indices = (3, 4, 5)
    steering_input = 1
    inputs_drive_wheels = False  # the second input steers

    def __init__(self, params: CarLikeParams) -> None:
        super().__init__(params)
        p = params
        self.input_names = self.actuator.input_names + ('steering_command',)
        self.input_units = (self.actuator.input_unit, '1')
        self.rear_offset = p.wheelbase - p.cog_offset  # d: G to the front axle
        weight = p.mass * GRAVITY
        self.front_load = weight * p.cog_offset / p.wheelbase
        self.rear_load = weight * self.rear_offset / p.wheelbase
        self.inertia_about_axle = p.inertia + p.mass * p.cog_offset ** 2
        self.effective_mass = p.mass + self.total_wheel_inertia / p.wheel_radius ** 2
        self._rolling = p.rolling_resistance * weight

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        low, high = super().input_limits()
        steer = self.params.max_steering_angle / self.params.steering_gain
        return np.append(low[:-1], -steer), np.append(high[:-1], steer)

    def _wheel_speeds(self, xm: Sequence[float]) -> list[float]:
        return [xm[3] / self.params.wheel_radius]

    def wheel_speeds(self, x: FloatArray, u: FloatArray | None = None) -> FloatArray:
        """Rear wheel rate [rad/s] and steering rate [rad/s] (for the steering joint)."""
        xm = self._split(x)[0]
        steer_rate = 0.0 if u is None else self._steering_rate(xm[6], float(u[1]))
        return np.array([xm[3] / self.params.wheel_radius, steer_rate])

    def wheel_speed_list(self, x: list[float]) -> list[float]:
        return [x[3] / self.params.wheel_radius, 0.0]

    def wheel_torques(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """Rear axle torque [N·m], and 0 for the steering joint."""
        return np.append(super().wheel_torques(x, u), 0.0)

    def _steering_rate(self, steer: float, command: float) -> float:
        p = self.params
        target = min(max(p.steering_gain * command, -p.max_steering_angle), p.max_steering_angle)
        return (target - steer) / p.steering_time_constant

    def slip_angles(self, xm: Sequence[float]) -> tuple[float, float]:
        """
        Front and rear slip angles (α_f, α_r) [rad], each in its wheel's own frame.

        Each uses |v_longitudinal|, so that it stays small in reverse (reference §4b,
        corrected).
        """
        p = self.params
        vx, vy, w, steer = xm[3], xm[4], xm[5], xm[6]
        front_lateral = vy + p.wheelbase * w  # at the front axle, in the body frame
        c, s = math.cos(steer), math.sin(steer)
        front_long, front_lat = vx * c + front_lateral * s, -vx * s + front_lateral * c
        return -math.atan2(front_lat, abs(front_long)), -math.atan2(vy, abs(vx))

    def lateral_forces(self, xm: Sequence[float]) -> tuple[float, float]:
        """Front and rear lateral tyre forces (F_yf, F_yr) [N], saturated at μ N."""
        p = self.params
        alpha_f, alpha_r = self.slip_angles(xm)
        lim_f, lim_r = p.friction_coefficient * self.front_load, \
            p.friction_coefficient * self.rear_load
        return (min(max(p.front_cornering_stiffness * alpha_f, -lim_f), lim_f),
                min(max(p.rear_cornering_stiffness * alpha_r, -lim_r), lim_r))

    def _dynamics(self, torque: WheelTorque) -> ListFunction:
        """
        Build the derivative: the dynamic bicycle (4b) blended into the kinematic one (4a).

        The blend is smoothstep((|vx| - blend_speed_low) / (high - low)); the steering rate
        and tyre forces are those of :meth:`_steering_rate` and :meth:`lateral_forces`,
        written out with the constants bound (the integrators' hot path).
        """
        p = self.params
        r, rolling, smoothing = p.wheel_radius, self._rolling, p.friction_smoothing
        low, span = p.blend_speed_low, p.blend_speed_high - p.blend_speed_low
        gain, steer_max, lag = p.steering_gain, p.max_steering_angle, p.steering_time_constant
        big_l, b, d, m, iz = p.wheelbase, p.cog_offset, self.rear_offset, p.mass, p.inertia
        m_eff, ratio = self.effective_mass, self.inertia_about_axle / p.wheelbase ** 2
        c_f, c_r = p.front_cornering_stiffness, p.rear_cornering_stiffness
        lim_f, lim_r = p.friction_coefficient * self.front_load, \
            p.friction_coefficient * self.rear_load
        cos, sin, tan, tanh, atan2 = math.cos, math.sin, math.tan, math.tanh, math.atan2

        def derivative(x: list[float], u: list[float]) -> list[float]:
            yaw, vx, vy, w, steer = x[2], x[3], x[4], x[5], x[6]
            target = gain * u[1]
            target = steer_max if target > steer_max else -steer_max if target < -steer_max \
                else target
            steer_rate = (target - steer) / lag
            drive = torque(u[0], vx / r) / r - rolling * tanh(vx / smoothing)
            g = (abs(vx) - low) / span
            g = 1.0 if g > 1.0 else 0.0 if g < 0.0 else g
            blend = g * g * (3.0 - 2.0 * g)
            vx_dyn = vy_dyn = w_dyn = vx_kin = vy_kin = w_kin = 0.0
            if blend > 0.0:  # the dynamic bicycle
                front_lateral = vy + big_l * w
                c, s = cos(steer), sin(steer)
                alpha_f = -atan2(-vx * s + front_lateral * c, abs(vx * c + front_lateral * s))
                fyf, fyr = c_f * alpha_f, c_r * -atan2(vy, abs(vx))
                fyf = lim_f if fyf > lim_f else -lim_f if fyf < -lim_f else fyf
                fyr = lim_r if fyr > lim_r else -lim_r if fyr < -lim_r else fyr
                vx_dyn = (drive - fyf * sin(steer) + m * (vy + b * w) * w) / m_eff
                w_dyn = (d * fyf * cos(steer) - b * fyr) / iz
                vy_dyn = ((fyr + fyf * cos(steer)) / m - vx * w) - b * w_dyn
            if blend < 1.0:  # the kinematic bicycle, vy and ω relaxed to it
                tan_s, cos2 = tan(steer), cos(steer) ** 2
                vx_kin = (drive * cos2 - ratio * vx * steer_rate * tan_s) / \
                    (m_eff * cos2 + ratio * (1.0 - cos2))
                vy_kin = -vy / RELAXATION
                w_kin = (vx_kin * tan_s + vx * steer_rate / cos2) / big_l + \
                    (vx * tan_s / big_l - w) / RELAXATION
            rest = 1.0 - blend
            c, s = cos(yaw), sin(yaw)
            return [vx * c - vy * s, vx * s + vy * c, w, blend * vx_dyn + rest * vx_kin,
                    blend * vy_dyn + rest * vy_kin, blend * w_dyn + rest * w_kin, steer_rate,
                    vx / r]
        return derivative

    def _kinetic_energy(self, xm: Sequence[float]) -> float:
        p = self.params
        vx, vy, w = xm[3], xm[4], xm[5]
        vy_g = vy + p.cog_offset * w
        return 0.5 * (self.effective_mass * vx * vx + p.mass * vy_g * vy_g + p.inertia * w * w)

    def _dissipation(self, xm: Sequence[float], tau: Sequence[float]) -> float:
        """Tyre slip and rolling losses of the dynamic model (exact where blend = 1)."""
        p = self.params
        vx, vy, w, steer = xm[3], xm[4], xm[5], xm[6]
        fyf, fyr = self.lateral_forces(xm)
        front_lateral = -vx * math.sin(steer) + (vy + p.wheelbase * w) * math.cos(steer)
        rolling = self._rolling * math.tanh(vx / p.friction_smoothing) * vx
        return rolling - fyf * front_lateral - fyr * vy

    def forward_kinematics(self, wheel_speeds: FloatArray | Sequence[float]
                           ) -> tuple[float, float, float]:
        """
        Map the rear wheel rate to forward speed.

        The yaw rate needs the steering angle (see :meth:`odometry_increment`), so it is 0 here.
        """
        return float(wheel_speeds[0]) * self.params.wheel_radius, 0.0, 0.0

    def odometry_increment(self, previous: FloatArray | Sequence[float],
                           current: FloatArray | Sequence[float]) -> tuple[float, float, float]:
        """Ackermann odometry: distance from the rear wheel, heading change ds tan ψ / L."""
        ds = (float(current[0]) - float(previous[0])) * self.params.wheel_radius
        steer = 0.5 * (float(current[1]) + float(previous[1]))
        return ds, 0.0, ds * math.tan(steer) / self.params.wheelbase

    def steering_command_for(self, speed: float, yaw_rate: float) -> tuple[float, bool]:
        """
        Steering command for a yaw rate at a speed (kinematic bicycle), clamped.

        Returned with whether the yaw rate is reachable (False at zero speed or beyond the
        steering limit).
        """
        p = self.params
        if abs(speed) < 1e-3:
            return 0.0, yaw_rate == 0.0
        angle = math.atan(yaw_rate * p.wheelbase / speed)
        clamped = min(max(angle, -p.max_steering_angle), p.max_steering_angle)
        return clamped / p.steering_gain, clamped == angle

    def robot_description(self) -> RobotDescription:
        """
        Chassis of the whole mass m, the rear wheel and the steered front wheel (bicycle).

        The chassis holds every mass (G b ahead of base_link, yaw inertia I_G); the rear wheel,
        on the centre line at base_link, stands for the driven axle with its spin inertia I_0
        (wheels plus the actuator's reflected inertia); the front wheel, L ahead, is massless
        and does not spin in the model: it turns on the steering joint within the steering
        limit, at most 2 ψ_max / τ_s (the servo's rate from one limit to the other).
        """
        p = self.params
        r = p.wheel_radius
        rear = Wheel(0, 'rear_wheel', r, (0.0, 0.0, r), (0.0, 1.0, 0.0), self.total_wheel_inertia)
        front = Steering(self.steering_joints[0], 'front_wheel', r, (p.wheelbase, 0.0, r),
                         (0.0, 0.0, 1.0), p.max_steering_angle,
                         2.0 * p.max_steering_angle / p.steering_time_constant)
        return RobotDescription((Body.planar(p.mass, p.inertia, p.cog_offset),), (rear,),
                                (front,))
