# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Wheel actuators shared by every wheeled model: ideal torque source or geared DC motor.

An actuator turns the model inputs ``u`` (one per wheel) and the wheel rates ``w`` [rad/s] into
wheel torques [N·m] at the axle, after the gearbox, and may carry states of its own.

DC motor (course module; reference §8.2), per wheel, with ω_m = N ω_w::

    L di/dt = V - R i - K_e N ω_w            (L = 0: i = (V - K_e N ω_w) / R, quasi-static)
    τ_wheel = η N K_t i - N² b_m ω_w          (rotor inertia N² J_m is added to the wheel's)

The supply saturates V at ±voltage_limit. Gear efficiency η is a torque factor (so it
also scales torque when the wheel back-drives the motor). L/R of a small motor is ~0.5 ms: with
L > 0, RK4 needs dt < 2.78 L/R, so the default is the quasi-static L = 0.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

from .params import param, ParamsBase


@dataclasses.dataclass(frozen=True)
class TorqueActuatorParams(ParamsBase):
    """Ideal torque source at each wheel."""

    SECTION = 'torque'
    effort_limit: float = param(math.inf, 'N·m', 'saturation of each wheel torque (inf: none)',
                                gt=0.0, allow_inf=True)


@dataclasses.dataclass(frozen=True)
class DCMotorParams(ParamsBase):
    """Permanent-magnet DC motor with gearbox, one per wheel (defaults: reference §8.2)."""

    SECTION = 'motor'
    armature_resistance: float = param(2.0, 'Ω', 'armature resistance R_a', gt=0.0)
    armature_inductance: float = param(0.0, 'H', 'armature inductance L_a (0: quasi-static '
                                       'current, no current states)', ge=0.0)
    torque_constant: float = param(0.02, 'N·m/A', 'torque constant K_t', gt=0.0)
    back_emf_constant: float = param(0.02, 'V·s/rad', 'back-EMF constant K_e', gt=0.0)
    rotor_inertia: float = param(1e-6, 'kg·m²', 'rotor inertia J_m about its axis', ge=0.0)
    viscous_damping: float = param(1e-6, 'N·m·s/rad', 'rotor viscous damping b_m', ge=0.0)
    gear_ratio: float = param(30.0, '1', 'gear ratio N = ω_motor / ω_wheel', gt=0.0)
    gear_efficiency: float = param(0.8, '1', 'gear efficiency η (torque factor)', gt=0.0, le=1.0)
    voltage_limit: float = param(12.0, 'V', 'supply voltage: |V| is saturated here', gt=0.0)

    def stall_torque(self, voltage: float | None = None) -> float:
        """Wheel torque at zero speed [N·m]: η N K_t V / R_a."""
        v = self.voltage_limit if voltage is None else voltage
        return self.gear_efficiency * self.gear_ratio * self.torque_constant * v / \
            self.armature_resistance

    def no_load_speed(self, voltage: float | None = None) -> float:
        """Wheel speed with no load [rad/s]: V / (K_e N) scaled down by b_m."""
        v = self.voltage_limit if voltage is None else voltage
        n, kt, ke, r = (self.gear_ratio, self.torque_constant, self.back_emf_constant,
                        self.armature_resistance)
        drive = self.gear_efficiency * n * kt / r
        return drive * v / (drive * ke * n + n * n * self.viscous_damping)


class TorqueActuator:
    """Inputs are wheel torques [N·m], saturated at ``effort_limit``."""

    kind = 'torque'
    input_unit = 'N·m'

    def __init__(self, params: TorqueActuatorParams, labels: Sequence[str]) -> None:
        self.params = params
        self.labels = tuple(labels)
        self.input_names = tuple(f'tau_{label}' for label in self.labels)
        self.state_names: tuple[str, ...] = ()
        self.reflected_inertia = 0.0
        self.input_limit = params.effort_limit

    def torques(self, u: Sequence[float], w: Sequence[float],
                s: Sequence[float]) -> tuple[list[float], list[float]]:
        """Wheel torques and actuator-state derivatives (none)."""
        lim = self.input_limit
        if lim == math.inf:
            return list(u), []
        return [min(max(ui, -lim), lim) for ui in u], []

    def power(self, u: Sequence[float], w: Sequence[float],
              s: Sequence[float]) -> tuple[float, float]:
        """(power delivered to the wheels, power lost in the actuator) [W]."""
        tau, _ = self.torques(u, w, s)
        return sum(t * wi for t, wi in zip(tau, w)), 0.0

    def currents(self, u: Sequence[float], w: Sequence[float], s: Sequence[float]) -> list[float]:
        """Motor currents [A]: none for a torque source."""
        return []

    def stored_energy(self, s: Sequence[float]) -> float:
        """Energy stored in the actuator [J]."""
        return 0.0


class DCMotorActuator:
    """Inputs are motor voltages [V]; states are armature currents [A] when L_a > 0."""

    kind = 'dc_motor'
    input_unit = 'V'

    def __init__(self, params: DCMotorParams, labels: Sequence[str]) -> None:
        self.params = params
        self.labels = tuple(labels)
        self.input_names = tuple(f'voltage_{label}' for label in self.labels)
        self.dynamic_current = params.armature_inductance > 0.0
        self.state_names = (tuple(f'current_{label}' for label in self.labels)
                            if self.dynamic_current else ())
        p = params
        self.reflected_inertia = p.gear_ratio ** 2 * p.rotor_inertia
        self.input_limit = p.voltage_limit
        self._emf = p.back_emf_constant * p.gear_ratio        # V per wheel rad/s
        self._drive = p.gear_efficiency * p.gear_ratio * p.torque_constant  # N·m per A
        self._damping = p.gear_ratio ** 2 * p.viscous_damping  # N·m·s/rad at the wheel

    def _voltages(self, u: Sequence[float]) -> list[float]:
        lim = self.input_limit
        return [min(max(ui, -lim), lim) for ui in u]

    def currents(self, u: Sequence[float], w: Sequence[float], s: Sequence[float]) -> list[float]:
        """Armature currents [A]: the states, or quasi-static (V - K_e N ω) / R."""
        if self.dynamic_current:
            return list(s)
        r = self.params.armature_resistance
        return [(v - self._emf * wi) / r for v, wi in zip(self._voltages(u), w)]

    def torques(self, u: Sequence[float], w: Sequence[float],
                s: Sequence[float]) -> tuple[list[float], list[float]]:
        """Wheel torques [N·m] and current derivatives [A/s]."""
        i = self.currents(u, w, s)
        tau = [self._drive * ik - self._damping * wi for ik, wi in zip(i, w)]
        if not self.dynamic_current:
            return tau, []
        p = self.params
        di = [(v - p.armature_resistance * ik - self._emf * wi) / p.armature_inductance
              for v, ik, wi in zip(self._voltages(u), i, w)]
        return tau, di

    def power(self, u: Sequence[float], w: Sequence[float],
              s: Sequence[float]) -> tuple[float, float]:
        """(electrical power supplied, power lost in windings, gear and rotor damping) [W]."""
        i = self.currents(u, w, s)
        volts = self._voltages(u)
        supplied = sum(v * ik for v, ik in zip(volts, i))
        # Conversion loss: back-EMF power K_e N ω i minus the mechanical η N K_t i ω.
        conversion = self._emf - self._drive
        lost = sum(self.params.armature_resistance * ik * ik + conversion * ik * wi
                   + self._damping * wi * wi for ik, wi in zip(i, w))
        return supplied, lost

    def stored_energy(self, s: Sequence[float]) -> float:
        """Magnetic energy ½ L_a Σ i² [J]."""
        return 0.5 * self.params.armature_inductance * sum(ik * ik for ik in s)


ACTUATORS = ('torque', 'dc_motor')


def make_actuator(kind: str, torque_params: TorqueActuatorParams, motor: DCMotorParams,
                  labels: Sequence[str]) -> TorqueActuator | DCMotorActuator:
    """The actuator called ``kind`` for wheels ``labels``."""
    if kind == 'torque':
        return TorqueActuator(torque_params, labels)
    if kind == 'dc_motor':
        return DCMotorActuator(motor, labels)
    raise ValueError(f'actuator = {kind!r}: must be one of {", ".join(ACTUATORS)}')
