# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Shared dynamics of rigid bases on n driven wheels with ideal rollers (omni, mecanum).

Body twist ν = (vx, vy, ω) at the centre of mass (= base_link), wheel rates ω_w = J ν with a
constant n×3 Jacobian J (each wheel rolls without slip along its drive direction, its rollers
turn freely across it). With wheel + drivetrain inertia I_0 and viscous friction β per wheel, body
viscous friction D = diag(friction_x, friction_y, friction_yaw) and wheel torques τ, Lagrange's
equations in the body frame are (reference §5 and §6)::

    (diag(m, m, I) + I_0 JᵀJ) dν/dt = Jᵀ(τ - β ω_w) - D ν + [m ω vy, -m ω vx, 0]
    dX/dt = vx cos φ - vy sin φ,  dY/dt = vx sin φ + vy cos φ,  dφ/dt = ω,  dθ_i/dt = ω_i
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, cast, ClassVar, Sequence, TYPE_CHECKING, TypeVar

import numpy as np

from ._common import ActuatedParams, motor_field, torque_field, wheel_inertia_field
from .base import (BatchFunction, FloatArray, fused_rk4, ListFunction, ListStep, Model,
                   WheeledModel)
from ..actuators import DCMotorParams, TorqueActuatorParams, WheelTorque
from ..params import param


@dataclasses.dataclass(frozen=True)
class HolonomicParams(ActuatedParams):
    """Wheel and body friction parameters shared by omni3 and mecanum4."""

    wheel_inertia: float = wheel_inertia_field(1.2e-4)
    # The reference's 3e-4 kg·m² per wheel (wheel + rotor) split as 1.2e-4 wheel and 1.8e-4
    # drivetrain, for either actuator (J_m = 1.8e-4 / 30²).
    torque: TorqueActuatorParams = torque_field(reflected_inertia=1.8e-4)
    motor: DCMotorParams = motor_field(rotor_inertia=2e-7)
    viscous_friction: float = param(2e-3, 'N·m·s/rad', 'viscous friction β per wheel', ge=0.0)
    friction_x: float = param(0.0, 'N·s/m', 'body viscous friction along x', ge=0.0)
    friction_y: float = param(0.0, 'N·s/m', 'body viscous friction along y', ge=0.0)
    friction_yaw: float = param(0.0, 'N·m·s/rad', 'body viscous friction about z', ge=0.0)

    if TYPE_CHECKING:  # fields of each kind, declared there with its defaults and order
        @property
        def mass(self) -> float:
            """Total mass m [kg]."""

        @property
        def inertia(self) -> float:
            """Yaw inertia about the centre [kg·m²]."""


HP = TypeVar('HP', bound=HolonomicParams)


def _dot(row: Sequence[float], values: Sequence[float]) -> float:
    """Σ row_i values_i, summed left to right (as the vectorised dynamics sum)."""
    total = row[0] * values[0]
    for a, b in zip(row[1:], values[1:]):
        total += a * b
    return total


class HolonomicWheeledModel(WheeledModel[HP]):
    """Base of omni3 and mecanum4: subclasses define ``wheel_labels`` and ``jacobian()``."""

    pose_indices: ClassVar[tuple[int, int, int]] = (0, 1, 2)
    mech_velocity_indices = (3, 4, 5)
    twist_indices = (3, 4, 5)
    vectorised_dynamics = True

    #: Wheel name from its label: states '<name>_angle', joints '<name>_joint'.
    wheel_name_format: ClassVar[str] = '{label}_wheel'

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        names = [cls.wheel_name_format.format(label=label) for label in cls.wheel_labels]
        cls.mech_state_names = ('x', 'y', 'yaw', 'vx', 'vy', 'omega') + tuple(
            f'{name}_angle' for name in names)
        cls.wheel_angle_indices = tuple(range(6, 6 + len(names)))
        cls.wheel_joint_names = tuple(f'{name}_joint' for name in names)

    def jacobian(self) -> FloatArray:
        """J with ω_w = J (vx, vy, ω) [rad/s per m/s, rad/s per rad/s]."""
        raise NotImplementedError

    def __init__(self, params: HP) -> None:
        super().__init__(params)
        p = self.params
        self.J = self.jacobian()
        self.mass_matrix = np.diag([p.mass, p.mass, p.inertia]) + \
            self.total_wheel_inertia * self.J.T @ self.J
        self._j = self.J.tolist()
        self._jt = self.J.T.tolist()
        self._m_inv = np.linalg.inv(self.mass_matrix).tolist()
        self._pinv = np.linalg.pinv(self.J)
        self._body_friction = (p.friction_x, p.friction_y, p.friction_yaw)

    def _wheel_speeds(self, xm: Sequence[float]) -> list[float]:
        vx, vy, w = xm[3], xm[4], xm[5]
        return [a * vx + b * vy + c * w for a, b, c in self._j]

    def _dynamics(self, torque: WheelTorque) -> ListFunction:
        p = self.params
        beta, m, jacobian = p.viscous_friction, p.mass, self._j
        dx, dy, dw = self._body_friction
        force_rows, accel_rows = self._jt, self._m_inv
        cos, sin = math.cos, math.sin

        def derivative(x: list[float], u: list[float]) -> list[float]:
            yaw, vx, vy, w = x[2], x[3], x[4], x[5]
            wheels = [a * vx + b * vy + c * w for a, b, c in jacobian]
            net = [torque(ui, wi) - beta * wi for ui, wi in zip(u, wheels)]
            f0, f1, f2 = [_dot(row, net) for row in force_rows]
            force = [f0 + (m * w * vy - dx * vx), f1 + (-m * w * vx - dy * vy), f2 - dw * w]
            accel = [_dot(row, force) for row in accel_rows]
            c, s = cos(yaw), sin(yaw)
            return [vx * c - vy * s, vx * s + vy * c, w, *accel, *wheels]
        return derivative

    def fused_stepper(self, method: str, wrap: bool) -> ListStep | None:
        """
        RK4 written out (no actuator states): :meth:`_dynamics`' arithmetic in each stage.

        The entries of J and M⁻¹ are constants of the step, the sums unrolled in the order of
        :func:`_dot`; only yaw and the twist feed back; a torque that does not depend on the
        wheel's rate (a torque source) is saturated once per step.
        """
        rates = [f'rate{i}_{{k}}' for i in range(len(self.wheel_labels))]
        drive = self._fused_drive(method, rates)
        if drive is None:
            return None
        wheels = range(len(rates))
        p, (dx, dy, dw) = self.params, self._body_friction
        constants = {f'j{i}_{c}': self._j[i][c] for i in wheels for c in range(3)}
        constants.update({f'minv{r}{c}': self._m_inv[r][c] for r in range(3) for c in range(3)})
        constants.update(m=p.mass, beta=p.viscous_friction, dx=dx, dy=dy, dw=dw,
                         torque=drive.torque, cos=math.cos, sin=math.sin)
        return fused_rk4(
            ('px', 'py', 'yaw', 'vx', 'vy', 'wz', *(f'angle{i}_' for i in wheels)),
            ('vx{k} * c{k} - vy{k} * s{k}', 'vx{k} * s{k} + vy{k} * c{k}', 'wz{k}', 'a0_{k}',
             'a1_{k}', 'a2_{k}', *rates), (2, 3, 4, 5),
            self._fused_stage(drive.terms), constants, self.wrapped_indices if wrap else (),
            drive.prelude)

    def _fused_stage(self, drives: Sequence[str]) -> list[str]:
        """
        Return the source of one stage {k} of :meth:`fused_stepper` (see ``fused_rk4``).

        Wheel i's rate is ``rate{i}_{k}`` and its torque ``drives[i]``; J's entries are
        ``j{i}_{c}``, M⁻¹'s ``minv{r}{c}``.
        """
        wheels = range(len(self.wheel_labels))
        return [*(f'rate{i}_{{k}} = j{i}_0 * vx{{k}} + j{i}_1 * vy{{k}} + j{i}_2 * wz{{k}}'
                  for i in wheels),
                *(f'n{i} = {drives[i]} - beta * rate{i}_{{k}}' for i in wheels),
                *(f'f{c} = ' + ' + '.join(f'j{i}_{c} * n{i}' for i in wheels) for c in range(3)),
                # (m ω) v, as the derivative's m * w * v; -(m ω) is its (-m) ω exactly.
                'mw = m * wz{k}',
                'f0 = f0 + (mw * vy{k} - dx * vx{k})', 'f1 = f1 + (-mw * vx{k} - dy * vy{k})',
                'f2 = f2 - dw * wz{k}',
                *(f'a{r}_{{k}} = minv{r}0 * f0 + minv{r}1 * f1 + minv{r}2 * f2' for r in range(3)),
                'c{k}, s{k} = cos(yaw{k}), sin(yaw{k})']

    @classmethod
    def batch_dynamics(cls, models: Sequence[Model[Any]]) -> BatchFunction:
        robots = cast(Sequence[HolonomicWheeledModel[Any]], models)
        n = len(robots[0].wheel_labels)
        # Per-robot constants, a robot a column: J (n, 3, N), Jᵀ (3, n, N), M⁻¹ (3, 3, N).
        jacobian = np.stack([m.J for m in robots], axis=-1)
        force_rows = np.ascontiguousarray(jacobian.transpose(1, 0, 2))
        accel_rows = np.stack([np.array(m._m_inv) for m in robots], axis=-1)
        beta = np.array([m.params.viscous_friction for m in robots])
        mass = np.array([m.params.mass for m in robots])
        dx, dy, dw = np.array([m._body_friction for m in robots]).T
        torque = cls._batch_torque(models)

        def derivative(x: FloatArray, u: FloatArray) -> FloatArray:
            yaw, vx, vy, w = x[2], x[3], x[4], x[5]
            wheels = jacobian[:, 0] * vx + jacobian[:, 1] * vy + jacobian[:, 2] * w
            net = torque(u[:n], wheels) - beta * wheels
            force = force_rows[:, 0] * net[0]  # Jᵀ net, summed left to right as _dot
            for i in range(1, n):
                force = force + force_rows[:, i] * net[i]
            force[0] = force[0] + (mass * w * vy - dx * vx)
            force[1] = force[1] + (-mass * w * vx - dy * vy)
            force[2] = force[2] - dw * w
            accel = accel_rows[:, 0] * force[0] + accel_rows[:, 1] * force[1] + \
                accel_rows[:, 2] * force[2]
            c, s = np.cos(yaw), np.sin(yaw)
            return np.concatenate(([vx * c - vy * s, vx * s + vy * c, w], accel, wheels))
        return derivative

    def _kinetic_energy(self, xm: Sequence[float]) -> float:
        nu = np.array(xm[3:6])
        return 0.5 * float(nu @ self.mass_matrix @ nu)

    def _dissipation(self, xm: Sequence[float], tau: Sequence[float]) -> float:
        wheels = self._wheel_speeds(xm)
        dx, dy, dw = self._body_friction
        return (self.params.viscous_friction * sum(wi * wi for wi in wheels)
                + dx * xm[3] ** 2 + dy * xm[4] ** 2 + dw * xm[5] ** 2)

    def forward_kinematics(self, wheel_speeds: FloatArray | Sequence[float]
                           ) -> tuple[float, float, float]:
        vx, vy, w = self._pinv @ np.asarray(wheel_speeds, dtype=float)
        return float(vx), float(vy), float(w)

    def inverse_kinematics(self, twist: Sequence[float]) -> FloatArray:
        """Wheel rates [rad/s] that realise the body twist (vx, vy, ω) without slip."""
        return self.J @ np.asarray(twist, dtype=np.float64)
