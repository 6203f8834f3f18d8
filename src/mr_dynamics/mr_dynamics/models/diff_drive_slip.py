# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Differential drive with longitudinal and lateral wheel slip (Tzafestas §3.3.3; reference §3).

State ``[x, y, yaw, vx, vy, omega, left_wheel_speed, right_wheel_speed, left_wheel_angle,
right_wheel_angle]`` (+ motor currents): pose and body twist of the axle midpoint Q (base_link),
wheel rates [rad/s] and angles [rad]. The wheels are free states: traction comes from slip.

Contact velocities (x forward, y left) v_cx,l/r = vx ∓ a ω, v_cy = vy (the axle's lateral
velocity). Per wheel, slip ratio κ = (r ω_i - v_cx)/max(|r ω_i|, |v_cx|, v_ε) and slip angle
α = atan2(v_cy, max(|v_cx|, v_ε)); the floor v_ε keeps both finite at rest (a brush-damper law
there). Linear tyre with a friction circle: F_x = c_κ N κ, F_y = -c_α N α, both scaled down to
μ N when longer. Loads: a caster caster_offset ahead of Q carries N_c = m g b / L_c, each
wheel (m g - N_c)/2. With the centre of mass G a distance b ahead of Q (v_yG = vy + b ω)::

    m (dvx/dt - v_yG ω) = F_xl + F_xr - F_rr          (F_rr: rolling resistance, m g C_rr)
    m (dv_yG/dt + vx ω) = F_yl + F_yr,   dvy/dt = dv_yG/dt - b dω/dt
    I_G dω/dt = a (F_xr - F_xl) - b (F_yl + F_yr)
    I_0 dω_i/dt = τ_i - β ω_i - r F_xi

As the tyre stiffnesses grow it tends to ``diff_drive``. Fixed-step stability: the stiffest
eigenvalue is about r² c_κ N / (v_ε I_0), so RK4 needs dt below 2.78 v_ε I_0 / (r² c_κ N)
(1.6 ms with the defaults).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Callable, cast, Sequence

import numpy as np

from ._common import (ActuatedParams, wheel_inertia_field, wheel_radius_field,
                      wheel_separation_field)
from .base import (BatchFunction, Body, differential_wheels, DifferentialWheels, FloatArray,
                   fused_rk4, libm_map, ListFunction, ListStep, Model, register,
                   RobotDescription, WheeledModel)
from ..actuators import WheelTorque
from ..friction import GRAVITY, libm_tanh
from ..params import param

#: One tyre's (F_x [N], F_y [N], slip ratio κ, slip angle α [rad]).
TyreForce = tuple[float, float, float, float]

#: A tyre force numpy's hypot puts below this fraction of the friction limit is inside the
#: circle by math.hypot too (both are within an ulp, 1.1e-16 relative, of the exact value).
CIRCLE_MARGIN = 1.0 - 1e-9


@dataclasses.dataclass(frozen=True)
class DiffDriveSlipParams(ActuatedParams):
    """Parameters of ``diff_drive_slip`` (defaults: reference §3, the robot of diff_drive)."""

    SECTION = 'diff_drive_slip'
    mass: float = param(4.0, 'kg', 'total mass m, wheels included', gt=0.0)
    inertia: float = param(0.0558, 'kg·m²', 'yaw inertia about the centre of mass G', gt=0.0)
    wheel_radius: float = wheel_radius_field()
    wheel_separation: float = wheel_separation_field()
    cog_offset: float = param(0.0255, 'm', 'centre of mass ahead of the axle midpoint (b)', ge=0.0)
    caster_offset: float = param(0.20, 'm', 'caster ahead of the axle midpoint (L_c)', gt=0.0)
    wheel_inertia: float = wheel_inertia_field(3.75e-4, gt=0.0)
    viscous_friction: float = param(5e-3, 'N·m·s/rad', 'viscous friction β per wheel', ge=0.0)
    rolling_resistance: float = param(0.015, '1', 'rolling-resistance coefficient C_rr', ge=0.0)
    friction_coefficient: float = param(0.75, '1', 'tyre-ground friction coefficient μ',
                                        gt=0.0)
    longitudinal_stiffness: float = param(10.0, '1 per unit load', 'c_κ: F_x = c_κ N κ', gt=0.0)
    cornering_stiffness: float = param(8.0, '1/rad per unit load', 'c_α: F_y = -c_α N α',
                                       gt=0.0)
    slip_velocity_floor: float = param(0.2, 'm/s', 'v_ε: floor of the slip denominators',
                                       gt=0.0)
    friction_smoothing: float = param(0.01, 'm/s', 'speed over which rolling resistance ramps '
                                      'up (tanh)', gt=0.0)

    def validate(self) -> None:
        if not self.cog_offset < self.caster_offset:
            raise ValueError(f'diff_drive_slip.cog_offset = {self.cog_offset!r}: must be < '
                             f'caster_offset = {self.caster_offset!r} [m] (the caster load '
                             'm g b / L_c must stay below the weight)')


@register
class DiffDriveSlip(DifferentialWheels, WheeledModel[DiffDriveSlipParams]):
    """Differential drive whose wheels slip: traction forces from slip ratio and angle."""

    kind = 'diff_drive_slip'
    Params = DiffDriveSlipParams
    description = 'differential drive with longitudinal and lateral slip (Tzafestas §3.3.3)'
    mech_state_names = ('x', 'y', 'yaw', 'vx', 'vy', 'omega', 'left_wheel_speed',
                        'right_wheel_speed', 'left_wheel_angle', 'right_wheel_angle')
    wheel_labels = ('left', 'right')
    wheel_joint_names = ('left_wheel_joint', 'right_wheel_joint')
    wheel_angle_indices = (8, 9)
    mech_velocity_indices = (3, 4, 5, 6, 7)
    twist_indices = (3, 4, 5)
    vectorised_dynamics = True

    def __init__(self, params: DiffDriveSlipParams) -> None:
        super().__init__(params)
        p = params
        self.half_track = 0.5 * p.wheel_separation
        weight = p.mass * GRAVITY
        self.caster_load = weight * p.cog_offset / p.caster_offset
        self.wheel_load = 0.5 * (weight - self.caster_load)
        self._rolling = p.rolling_resistance * weight

    def _wheel_speeds(self, xm: Sequence[float]) -> list[float]:
        return [xm[6], xm[7]]

    @functools.cached_property
    def _tyre(self) -> Callable[[float, float, float], TyreForce]:
        """``tyre(v_cx, v_cy, spin)``: one wheel's (F_x, F_y [N], κ, α [rad]) (linear, circle)."""
        p = self.params
        r, eps = p.wheel_radius, p.slip_velocity_floor
        limit = p.friction_coefficient * self.wheel_load
        longitudinal = p.longitudinal_stiffness * self.wheel_load
        lateral = -p.cornering_stiffness * self.wheel_load
        atan2, hypot = math.atan2, math.hypot

        def tyre(v_cx: float, v_cy: float, spin: float) -> TyreForce:
            rolling = r * spin
            kappa = (rolling - v_cx) / max(abs(rolling), abs(v_cx), eps)
            alpha = atan2(v_cy, max(abs(v_cx), eps))
            fx, fy = longitudinal * kappa, lateral * alpha
            total = hypot(fx, fy)
            if total > limit:  # friction circle
                fx, fy = fx * limit / total, fy * limit / total
            return fx, fy, kappa, alpha
        return tyre

    def tyre_forces(self, xm: Sequence[float]) -> list[TyreForce]:
        """Per wheel (left, right): (F_x, F_y [N], slip ratio κ, slip angle α [rad])."""
        vx, vy, w, a = xm[3], xm[4], xm[5], self.half_track
        return [self._tyre(vx - a * w, vy, xm[6]), self._tyre(vx + a * w, vy, xm[7])]

    def _dynamics(self, torque: WheelTorque) -> ListFunction:
        p = self.params
        m, b, a, r, inertia = p.mass, p.cog_offset, self.half_track, p.wheel_radius, p.inertia
        rolling, smoothing = self._rolling, p.friction_smoothing
        i0, beta, tyre = self.total_wheel_inertia, p.viscous_friction, self._tyre
        cos, sin, tanh = math.cos, math.sin, math.tanh

        def derivative(x: list[float], u: list[float]) -> list[float]:
            yaw, vx, vy, w, spin_l, spin_r = x[2], x[3], x[4], x[5], x[6], x[7]
            fxl, fyl, _, _ = tyre(vx - a * w, vy, spin_l)
            fxr, fyr, _, _ = tyre(vx + a * w, vy, spin_r)
            drag = rolling * tanh(vx / smoothing)
            lateral = fyl + fyr
            w_dot = (a * (fxr - fxl) - b * lateral) / inertia
            vx_dot = (fxl + fxr - drag) / m + (vy + b * w) * w
            vy_dot = lateral / m - vx * w - b * w_dot
            c, s = cos(yaw), sin(yaw)
            return [vx * c - vy * s, vx * s + vy * c, w, vx_dot, vy_dot, w_dot,
                    (torque(u[0], spin_l) - beta * spin_l - r * fxl) / i0,
                    (torque(u[1], spin_r) - beta * spin_r - r * fxr) / i0, spin_l, spin_r]
        return derivative

    def fused_stepper(self, method: str, wrap: bool) -> ListStep | None:
        """
        RK4 written out (no actuator states): :meth:`_dynamics`' arithmetic in each stage.

        The tyre forces stay one call per wheel and stage (the same function); a torque that
        does not depend on the wheel's rate (a torque source) is saturated once per step.
        """
        drive = self._fused_drive(method, ('sl{k}', 'sr{k}'))
        if drive is None:
            return None
        p, (drive_l, drive_r) = self.params, drive.terms
        stage = ['fxl, fyl, _, _ = tyre(vx{k} - a * w{k}, vy{k}, sl{k})',
                 'fxr, fyr, _, _ = tyre(vx{k} + a * w{k}, vy{k}, sr{k})',
                 'drag = rolling * tanh(vx{k} / smoothing)',
                 'lateral = fyl + fyr',
                 'wd{k} = (a * (fxr - fxl) - b * lateral) / inertia',
                 'vxd{k} = (fxl + fxr - drag) / m + (vy{k} + b * w{k}) * w{k}',
                 'vyd{k} = lateral / m - vx{k} * w{k} - b * wd{k}',
                 'c{k}, s{k} = cos(yaw{k}), sin(yaw{k})',
                 f'sld{{k}} = ({drive_l} - beta * sl{{k}} - r * fxl) / i0',
                 f'srd{{k}} = ({drive_r} - beta * sr{{k}} - r * fxr) / i0']
        return fused_rk4(
            ('px', 'py', 'yaw', 'vx', 'vy', 'w', 'sl', 'sr', 'left', 'right'),
            ('vx{k} * c{k} - vy{k} * s{k}', 'vx{k} * s{k} + vy{k} * c{k}', 'w{k}', 'vxd{k}',
             'vyd{k}', 'wd{k}', 'sld{k}', 'srd{k}', 'sl{k}', 'sr{k}'), (2, 3, 4, 5, 6, 7), stage,
            {'a': self.half_track, 'b': p.cog_offset, 'm': p.mass, 'r': p.wheel_radius,
             'inertia': p.inertia, 'i0': self.total_wheel_inertia,
             'beta': p.viscous_friction, 'rolling': self._rolling,
             'smoothing': p.friction_smoothing, 'tyre': self._tyre, 'torque': drive.torque,
             'cos': math.cos, 'sin': math.sin, 'tanh': math.tanh},
            self.wrapped_indices if wrap else (), drive.prelude)

    @classmethod
    def batch_dynamics(cls, models: Sequence[Model[Any]]) -> BatchFunction:
        robots = cast(Sequence[DiffDriveSlip], models)

        def column(values: Sequence[float]) -> FloatArray:
            return np.array(values, dtype=float)
        m, b = column([s.params.mass for s in robots]), \
            column([s.params.cog_offset for s in robots])
        a, r = column([s.half_track for s in robots]), \
            column([s.params.wheel_radius for s in robots])
        inertia = column([s.params.inertia for s in robots])
        rolling = column([s._rolling for s in robots])
        smoothing = column([s.params.friction_smoothing for s in robots])
        i0 = column([s.total_wheel_inertia for s in robots])
        beta = column([s.params.viscous_friction for s in robots])
        tyres = cls._batch_tyre(robots)
        torque = cls._batch_torque(models)

        def derivative(x: FloatArray, u: FloatArray) -> FloatArray:
            yaw, vx, vy, w, spins = x[2], x[3], x[4], x[5], x[6:8]
            fx, fy = tyres(np.stack((vx - a * w, vx + a * w)), vy, spins)  # rows: left, right
            drag = rolling * libm_tanh(vx / smoothing)
            lateral = fy[0] + fy[1]
            w_dot = (a * (fx[1] - fx[0]) - b * lateral) / inertia
            vx_dot = (fx[0] + fx[1] - drag) / m + (vy + b * w) * w
            vy_dot = lateral / m - vx * w - b * w_dot
            c, s = np.cos(yaw), np.sin(yaw)
            spin_dots = (torque(u[:2], spins) - beta * spins - r * fx) / i0
            return np.concatenate(([vx * c - vy * s, vx * s + vy * c, w, vx_dot, vy_dot, w_dot],
                                   spin_dots, spins))
        return derivative

    @staticmethod
    def _batch_tyre(robots: Sequence[DiffDriveSlip]) -> Callable[
            [FloatArray, FloatArray, FloatArray], tuple[FloatArray, FloatArray]]:
        """
        ``tyres(v_cx, v_cy, spins)``: :attr:`_tyre`'s (F_x, F_y) of both wheels of every robot.

        ``v_cx`` and ``spins`` are (2, N) (left, right rows), ``v_cy`` (N,); the same doubles
        as :attr:`_tyre`, atan2 and hypot from libm.
        """
        def column(values: Sequence[float]) -> FloatArray:
            return np.array(values, dtype=float)
        r = column([s.params.wheel_radius for s in robots])
        eps = column([s.params.slip_velocity_floor for s in robots])
        limit = column([s.params.friction_coefficient * s.wheel_load for s in robots])
        longitudinal = column([s.params.longitudinal_stiffness * s.wheel_load for s in robots])
        lateral = column([-s.params.cornering_stiffness * s.wheel_load for s in robots])
        atan2, hypot = math.atan2, math.hypot

        def tyres(v_cx: FloatArray, v_cy: FloatArray, spins: FloatArray
                  ) -> tuple[FloatArray, FloatArray]:
            rolling = r * spins
            kappa = (rolling - v_cx) / np.maximum(np.maximum(np.abs(rolling), np.abs(v_cx)), eps)
            floor = np.maximum(np.abs(v_cx), eps)
            alpha = libm_map(atan2, np.concatenate((v_cy, v_cy)), floor.ravel())
            fx, fy = longitudinal * kappa, lateral * alpha.reshape(floor.shape)
            # math.hypot only where numpy's (within an ulp of it) does not clear the circle.
            total = np.hypot(fx, fy)
            near = total > limit * CIRCLE_MARGIN
            if near.any():
                total[near] = libm_map(hypot, fx[near], fy[near])
            # Friction circle: f * limit / total where total > limit; f * 1.0 / 1.0 = f elsewhere.
            over = near & (total > limit)
            scale, length = np.where(over, limit, 1.0), np.where(over, total, 1.0)
            return fx * scale / length, fy * scale / length
        return tyres

    def _kinetic_energy(self, xm: Sequence[float]) -> float:
        p = self.params
        vx, vy, w = xm[3], xm[4], xm[5]
        vy_g = vy + p.cog_offset * w
        return (0.5 * p.mass * (vx * vx + vy_g * vy_g) + 0.5 * p.inertia * w * w
                + 0.5 * self.total_wheel_inertia * (xm[6] ** 2 + xm[7] ** 2))

    def _dissipation(self, xm: Sequence[float], tau: Sequence[float]) -> float:
        p = self.params
        vx, vy, w = xm[3], xm[4], xm[5]
        a, r = self.half_track, p.wheel_radius
        slip = 0.0
        for (fx, fy, _, _), v_cx, spin in zip(self.tyre_forces(xm), (vx - a * w, vx + a * w),
                                              (xm[6], xm[7])):
            slip -= fx * (v_cx - r * spin) + fy * vy
        drag = self._rolling * math.tanh(vx / p.friction_smoothing)
        return p.viscous_friction * (xm[6] ** 2 + xm[7] ** 2) + drag * vx + slip

    def _roll(self, x: FloatArray) -> None:
        x[6:8] = self.inverse_kinematics((float(x[3]), 0.0, float(x[5])))

    def no_slip_equivalent(self) -> tuple[Model[Any], list[int]]:
        """
        Return the ``diff_drive`` this model tends to with stiff tyres, and its states' indices.

        The indices are those of its states here (the cmd_vel bridge inverts it).
        """
        from .diff_drive import DiffDrive, DiffDriveParams
        p = self.params
        params = DiffDriveParams(
            mass=p.mass, inertia=p.inertia, wheel_radius=p.wheel_radius,
            wheel_separation=p.wheel_separation, cog_offset=p.cog_offset,
            wheel_inertia=p.wheel_inertia, viscous_friction=p.viscous_friction,
            rolling_resistance=p.rolling_resistance, actuator=p.actuator, torque=p.torque,
            motor=p.motor)
        currents = list(range(10, len(self.state_names)))
        return DiffDrive(params), [0, 1, 2, 3, 5, 8, 9] + currents

    def wheel_slip(self, x: FloatArray) -> tuple[list[float], list[float],
                                                 list[tuple[float, float, float]]]:
        """(slip ratios, slip angles [rad], contact forces (F_x, F_y, N) [N]) per wheel."""
        forces = self.tyre_forces(self._split(x)[0])
        return ([f[2] for f in forces], [f[3] for f in forces],
                [(f[0], f[1], self.wheel_load) for f in forces])

    def robot_description(self) -> RobotDescription:
        """
        Chassis of the whole mass m (the wheel masses lumped in, as the model counts them).

        Its centre of mass G is b ahead of base_link with yaw inertia I_G; the wheels carry
        only their spin inertia I_0 (bare wheel plus the actuator's reflected inertia). The
        caster only carries load: it has no mass or joint of its own.
        """
        p = self.params
        return RobotDescription((Body.planar(p.mass, p.inertia, p.cog_offset),),
                                differential_wheels(p.wheel_radius, self.half_track,
                                                    self.total_wheel_inertia))
