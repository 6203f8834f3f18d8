# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Wheel actuators shared by every wheeled model: ideal torque source or geared DC motor.

An actuator turns the model inputs ``u`` (one per wheel) and the wheel rates ``w`` [rad/s] into
wheel torques [N·m] at the axle, after the gearbox, and may carry states of its own. It owns
the drivetrain's inertia reflected onto the wheel (the model's ``wheel_inertia`` is the bare
wheel): ``torque.reflected_inertia``, or N²·J_m for the DC motor. The defaults agree (both
9e-4 kg·m², the reference §8.2 motor), so switching actuators keeps the robot's inertia.

DC motor (course module; reference §8.2), per wheel, with ω_m = N ω_w::

    L di/dt = V - R i - K_e N ω_w            (L = 0: i = (V - K_e N ω_w) / R, quasi-static)
    τ_wheel = k N K_t i - N² b_m ω_w,   k = η when the motor drives the wheel (i ω_w >= 0),
                                        k = 1/η when the wheel back-drives the motor

The gear loses the fraction 1 - η of the power passing through it in either direction, so the
actuator is passive: its loss R i² + (K_e - k K_t) N i ω + N² b_m ω² is never negative, which
needs η K_t <= K_e <= K_t / η (K_e = K_t in SI units). The supply saturates V at
±voltage_limit. L/R of a small motor is ~0.5 ms: with L > 0, RK4 needs dt < 2.78 L/R, so the
default is the quasi-static L = 0.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Callable, cast, Sequence

import numpy as np
import numpy.typing as npt

from .params import param, ParamsBase

#: The reference §8.2 gearmotor's rotor inertia reflected onto the wheel, N² J_m [kg·m²].
DEFAULT_REFLECTED_INERTIA = 30.0 ** 2 * 1e-6

#: The reference §8.2 gearmotor's stall torque at the wheel, η N K_t V / R_a [N·m].
DEFAULT_STALL_TORQUE = 0.8 * 30.0 * 0.02 * 12.0 / 2.0

#: ``torque(u_i, w_i) -> τ_i``: one wheel's axle torque [N·m] from its input and rate [rad/s].
WheelTorque = Callable[[float, float], float]
FloatArray = npt.NDArray[np.float64]
#: :data:`WheelTorque` for N robots: ``torque(u, w)`` on arrays of shape (N,), robot j with
#: its own actuator's parameters.
BatchTorque = Callable[[FloatArray, FloatArray], FloatArray]


def _parameter_rows(values: Sequence[float], wheels: int) -> FloatArray:
    """One value a robot, shape (N,), or repeated for each of ``wheels`` rows, (wheels, N)."""
    row = np.array(values, dtype=float)
    return row if wheels == 1 else np.tile(row, (wheels, 1))


class _TorqueFunctionOnce:
    """``_torque``: an actuator's ``wheel_torque_function()``, built once (at its first use)."""

    def wheel_torque_function(self) -> WheelTorque | None:
        raise NotImplementedError

    @functools.cached_property
    def _torque(self) -> WheelTorque | None:
        return self.wheel_torque_function()  # the parameters never change


def applied_effort(ui: float, wi: float) -> float:
    """Return the input itself as the torque: an unsaturated source, or a given effort."""
    return ui


@dataclasses.dataclass(frozen=True)
class TorqueActuatorParams(ParamsBase):
    """Ideal torque source at each wheel."""

    SECTION = 'torque'
    effort_limit: float = param(DEFAULT_STALL_TORQUE, 'N·m', 'saturation of each wheel torque; '
                                'default: the stall torque of the default DC motor at 12 V',
                                gt=0.0, allow_inf=True)
    reflected_inertia: float = param(DEFAULT_REFLECTED_INERTIA, 'kg·m²', 'drivetrain (rotor) '
                                     'inertia reflected onto each wheel, added to '
                                     'wheel_inertia; default: N²·J_m of the default DC motor',
                                     ge=0.0)


@dataclasses.dataclass(frozen=True)
class DCMotorParams(ParamsBase):
    """Permanent-magnet DC motor with gearbox, one per wheel (defaults: reference §8.2)."""

    SECTION = 'motor'
    armature_resistance: float = param(2.0, 'Ω', 'armature resistance R_a', gt=0.0)
    armature_inductance: float = param(0.0, 'H', 'armature inductance L_a (0: quasi-static '
                                       'current, no current states)', ge=0.0)
    torque_constant: float = param(0.02, 'N·m/A', 'torque constant K_t', gt=0.0)
    back_emf_constant: float = param(0.02, 'V·s/rad', 'back-EMF constant K_e (between η K_t '
                                     'and K_t / η)', gt=0.0)
    rotor_inertia: float = param(1e-6, 'kg·m²', 'rotor inertia J_m about its axis '
                                 '(N²·J_m is added to wheel_inertia)', ge=0.0)
    viscous_damping: float = param(1e-6, 'N·m·s/rad', 'rotor viscous damping b_m', ge=0.0)
    gear_ratio: float = param(30.0, '1', 'gear ratio N = ω_motor / ω_wheel', gt=0.0)
    gear_efficiency: float = param(0.8, '1', 'gear efficiency η: torque × η driving, ÷ η '
                                   'back-driven', gt=0.0, le=1.0)
    voltage_limit: float = param(12.0, 'V', 'supply voltage: |V| is saturated here', gt=0.0)

    def validate(self) -> None:
        low = self.gear_efficiency * self.torque_constant
        high = self.torque_constant / self.gear_efficiency
        if not low * (1.0 - 1e-12) <= self.back_emf_constant <= high * (1.0 + 1e-12):
            raise ValueError(f'motor.back_emf_constant = {self.back_emf_constant!r}: must be '
                             f'between η K_t = {low:g} and K_t / η = {high:g} [V·s/rad] '
                             '(K_e = K_t in SI units; otherwise the motor creates energy)')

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


class TorqueActuator(_TorqueFunctionOnce):
    """Inputs are wheel torques [N·m], saturated at ``effort_limit``."""

    kind = 'torque'
    input_unit = 'N·m'
    #: Whether a wheel's torque depends on its rate (``wheel_torque_function``'s ``w_i``).
    torque_depends_on_speed = False

    def __init__(self, params: TorqueActuatorParams, labels: Sequence[str]) -> None:
        self.params = params
        self.labels = tuple(labels)
        self.input_names = tuple(f'tau_{label}' for label in self.labels)
        self.state_names: tuple[str, ...] = ()
        self.reflected_inertia = params.reflected_inertia
        self.input_limit = params.effort_limit

    def wheel_torque_function(self) -> WheelTorque:
        """Return ``torque(u_i, w_i)``: the input saturated at ``effort_limit``."""
        lim = self.input_limit
        if lim == math.inf:
            return applied_effort
        # A conditional expression rather than min/max calls: this runs 4 times a step a wheel.
        return lambda ui, wi: lim if ui > lim else -lim if ui < -lim else ui

    @staticmethod
    def batch_torque(actuators: Sequence[Actuator], wheels: int = 1) -> BatchTorque:
        """
        :meth:`wheel_torque_function` of each of ``actuators`` at once: the same doubles.

        ``wheels`` > 1: ``u`` and ``w`` are (wheels, N), the parameters too (no broadcasting).
        """
        lim = _parameter_rows([a.input_limit for a in actuators], wheels)
        low = -lim
        return lambda u, w: np.minimum(np.maximum(u, low), lim)

    def torques(self, u: Sequence[float], w: Sequence[float],
                s: Sequence[float]) -> tuple[list[float], list[float]]:
        """Wheel torques and actuator-state derivatives (none)."""
        torque = cast(WheelTorque, self._torque)  # a torque source always has one
        return [torque(ui, wi) for ui, wi in zip(u, w)], []

    def inputs_for_torques(self, tau: Sequence[float], w: Sequence[float]) -> list[float]:
        """Return the inputs that apply the wheel torques ``tau`` (unsaturated): the torques."""
        return list(tau)

    def steady_state(self, u: Sequence[float], w: Sequence[float]) -> list[float]:
        """Actuator states at steady state for inputs ``u`` at wheel rates ``w`` (none)."""
        return []

    def velocity_feedforward(self) -> float:
        """Input per wheel rad/s that holds an unloaded wheel's speed: 0 for a torque."""
        return 0.0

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


class DCMotorActuator(_TorqueFunctionOnce):
    """Inputs are motor voltages [V]; states are armature currents [A] when L_a > 0."""

    kind = 'dc_motor'
    input_unit = 'V'
    #: Whether a wheel's torque depends on its rate (back EMF, gear losses, damping: yes).
    torque_depends_on_speed = True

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
        self.emf_per_wheel_speed = p.back_emf_constant * p.gear_ratio  # V per wheel rad/s
        self._torque_per_amp = p.gear_ratio * p.torque_constant  # N·m per A, before the gear
        self._damping = p.gear_ratio ** 2 * p.viscous_damping  # N·m·s/rad at the wheel

    def _voltages(self, u: Sequence[float]) -> list[float]:
        lim = self.input_limit
        return [min(max(ui, -lim), lim) for ui in u]

    def _gear_factor(self, current: float, w: float) -> float:
        """η while the motor drives the wheel, 1/η while the wheel back-drives the motor."""
        eta = self.params.gear_efficiency
        return eta if current * w >= 0.0 else 1.0 / eta

    def wheel_torque_function(self) -> WheelTorque | None:
        """
        Return ``torque(u_i, w_i)`` through the quasi-static current; None with current states.

        The arithmetic of :meth:`torques`, with the constants bound (the integrators' hot path).
        """
        if self.dynamic_current:
            return None
        lim, r, emf = self.input_limit, self.params.armature_resistance, self.emf_per_wheel_speed
        kt, damping = self._torque_per_amp, self._damping
        eta = self.params.gear_efficiency
        back_driven = 1.0 / eta

        def torque(ui: float, wi: float) -> float:
            current = ((lim if ui > lim else -lim if ui < -lim else ui) - emf * wi) / r
            return (eta if current * wi >= 0.0 else back_driven) * kt * current - damping * wi
        return torque

    def currents(self, u: Sequence[float], w: Sequence[float], s: Sequence[float]) -> list[float]:
        """Armature currents [A]: the states, or quasi-static (V - K_e N ω) / R."""
        if self.dynamic_current:
            return list(s)
        r = self.params.armature_resistance
        emf = self.emf_per_wheel_speed
        return [(v - emf * wi) / r for v, wi in zip(self._voltages(u), w)]

    @staticmethod
    def batch_torque(actuators: Sequence[Actuator], wheels: int = 1) -> BatchTorque:
        """
        :meth:`wheel_torque_function` of each of ``actuators`` at once: the same doubles.

        ``wheels`` > 1: ``u`` and ``w`` are (wheels, N), the parameters too (no broadcasting).
        ValueError for motors with inductance (their currents are states).
        """
        motors = cast(Sequence[DCMotorActuator], actuators)
        if any(m.dynamic_current for m in motors):
            raise ValueError('motor.armature_inductance > 0: the current states of DC motors '
                             'with inductance have no vectorised dynamics (use L = 0)')

        def column(values: Sequence[float]) -> FloatArray:
            return _parameter_rows(values, wheels)
        lim, r = column([m.input_limit for m in motors]), \
            column([m.params.armature_resistance for m in motors])
        emf, kt = column([m.emf_per_wheel_speed for m in motors]), \
            column([m._torque_per_amp for m in motors])
        damping = column([m._damping for m in motors])
        eta = column([m.params.gear_efficiency for m in motors])
        back_driven, low = 1.0 / eta, -lim

        def torque(u: FloatArray, w: FloatArray) -> FloatArray:
            current = (np.minimum(np.maximum(u, low), lim) - emf * w) / r
            gear: FloatArray = np.where(current * w >= 0.0, eta, back_driven)
            return gear * kt * current - damping * w
        return torque

    def torques(self, u: Sequence[float], w: Sequence[float],
                s: Sequence[float]) -> tuple[list[float], list[float]]:
        """Wheel torques [N·m] and current derivatives [A/s]."""
        torque = self._torque
        if torque is not None:
            return [torque(ui, wi) for ui, wi in zip(u, w)], []
        i = self.currents(u, w, s)
        kt, damping = self._torque_per_amp, self._damping
        tau = [self._gear_factor(ik, wi) * kt * ik - damping * wi for ik, wi in zip(i, w)]
        p = self.params
        emf = self.emf_per_wheel_speed
        di = [(v - p.armature_resistance * ik - emf * wi) / p.armature_inductance
              for v, ik, wi in zip(self._voltages(u), i, w)]
        return tau, di

    def inputs_for_torques(self, tau: Sequence[float], w: Sequence[float]) -> list[float]:
        """
        Return the voltages [V] that apply the wheel torques ``tau`` at rates ``w``.

        Through the quasi-static current: the exact inverse of :meth:`torques` for L = 0;
        unsaturated.
        """
        r, emf = self.params.armature_resistance, self.emf_per_wheel_speed
        volts = []
        for t, wi in zip(tau, w):
            gear_out = t + self._damping * wi
            current = gear_out / (self._gear_factor(gear_out, wi) * self._torque_per_amp)
            volts.append(r * current + emf * wi)
        return volts

    def steady_state(self, u: Sequence[float], w: Sequence[float]) -> list[float]:
        """Return the steady-state currents [A] for voltages ``u`` at wheel rates ``w``."""
        if not self.dynamic_current:
            return []
        r, emf = self.params.armature_resistance, self.emf_per_wheel_speed
        return [(v - emf * wi) / r for v, wi in zip(self._voltages(u), w)]

    def velocity_feedforward(self) -> float:
        """Voltage per wheel rad/s that holds an unloaded wheel's speed: K_e N [V·s/rad]."""
        return self.emf_per_wheel_speed

    def power(self, u: Sequence[float], w: Sequence[float],
              s: Sequence[float]) -> tuple[float, float]:
        """
        (electrical power supplied, power lost in windings, gear and rotor damping) [W].

        Loss = V i - τ ω - d(½ L i²)/dt = R i² + K_e N ω i - τ ω, never negative.
        """
        i = self.currents(u, w, s)
        tau, _ = self.torques(u, w, s)
        supplied = sum(v * ik for v, ik in zip(self._voltages(u), i))
        r, emf = self.params.armature_resistance, self.emf_per_wheel_speed
        lost = sum(r * ik * ik + (emf * ik - t) * wi for ik, t, wi in zip(i, tau, w))
        return supplied, lost

    def stored_energy(self, s: Sequence[float]) -> float:
        """Magnetic energy ½ L_a Σ i² [J]."""
        return 0.5 * self.params.armature_inductance * sum(ik * ik for ik in s)


ACTUATORS = ('torque', 'dc_motor')


Actuator = TorqueActuator | DCMotorActuator


def make_actuator(kind: str, torque_params: TorqueActuatorParams, motor: DCMotorParams,
                  labels: Sequence[str]) -> Actuator:
    """Make the actuator called ``kind`` for wheels ``labels``."""
    if kind == 'torque':
        return TorqueActuator(torque_params, labels)
    if kind == 'dc_motor':
        return DCMotorActuator(motor, labels)
    raise ValueError(f'actuator = {kind!r}: must be one of {", ".join(ACTUATORS)}')
