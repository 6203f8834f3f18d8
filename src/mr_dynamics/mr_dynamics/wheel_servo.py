# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Wheel-speed loop of a motor drive: velocity joint commands and the watchdog brake (no ROS).

A motor drive with a velocity interface runs a PI loop per wheel,
``u = K (ω* - ω) + K_i ∫(ω* - ω) dt + k_ff ω*``, saturated at the input limits. The gains follow
from the wheel's own response: with b = ∂(dω/dt)/∂u (rad/s² per input unit, read off the
model at rest, so the reflected chassis mass and the motor are included), ``K = 1 / (b τ)``
gives the wheel speed a first-order response with time constant τ, and ``K_i = K / (4 τ)``
makes the PI loop critically damped, so a constant load leaves no steady-state lag. ``k_ff`` is
the model's :meth:`~mr_dynamics.models.base.Model.velocity_feedforward` (the back-EMF for DC
motors). The brake is the same loop to ω* = 0 without the integral.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .models.base import FloatArray, Model

DEFAULT_TIME_CONSTANT = 0.02
"""Closed-loop time constant of the wheel-speed loop [s] (20 dt at 1 kHz)."""


def drive_inputs(model: Model[Any]) -> list[int]:
    """
    Return the indices of the inputs that drive wheels.

    Every input of an actuated model but its steering command; input k drives wheel joint k
    (empty for kinds without an actuator).
    """
    if model.actuator_kind == 'none':
        return []
    return [i for i in range(len(model.input_names)) if i != model.steering_input]


def wheel_response(model: Model[Any]) -> FloatArray:
    """
    b_k = ∂(dω_k/dt)/∂u_k at rest for each drive input k [rad/s² per input unit].

    Actuator states (a motor's current under inductance) are at their steady values for the
    input (:meth:`~mr_dynamics.models.base.Model.moving_state`): the response the loop sees
    once the electrical transient, much faster than the loop, has settled.
    """
    inputs = drive_inputs(model)
    zero = np.zeros(len(model.input_names))
    _, high = model.input_limits()

    def wheel_accel(u: FloatArray) -> FloatArray:
        # Wheel speeds are linear in the state, so one unit Euler step gives their rate.
        x0 = model.moving_state((0.0, 0.0, 0.0), u)
        return model.wheel_speeds(x0 + model.f(x0, u), u) - model.wheel_speeds(x0, u)

    base = wheel_accel(zero)
    response = []
    for k in inputs:
        probe = zero.copy()
        probe[k] = min(1.0, 0.5 * float(high[k]))
        response.append((wheel_accel(probe)[k] - base[k]) / probe[k])
    return np.array(response)


class WheelServo:
    """PI wheel-speed loop on the drive inputs of ``model``."""

    def __init__(self, model: Model[Any], time_constant: float = DEFAULT_TIME_CONSTANT,
                 gain: float | None = None) -> None:
        if not (time_constant > 0.0 and math.isfinite(time_constant)):
            raise ValueError(f'velocity_servo_time_constant = {time_constant!r}: must be a '
                             'finite number > 0 [s]')
        self.model = model
        self.inputs = drive_inputs(model)
        self.low, self.high = model.input_limits()
        self.time_constant = time_constant
        response = wheel_response(model) if self.inputs else np.zeros(0)
        if np.any(response <= 0.0):
            raise ValueError(f'{model.kind}: an input does not accelerate its wheel '
                             f'(response {response.tolist()}); no wheel servo possible')
        derived = 1.0 / (response * time_constant)
        self.gains = derived if gain is None else np.full(len(self.inputs), float(gain))
        self.integral_gains = self.gains / (4.0 * time_constant)
        self.feedforward = model.velocity_feedforward()
        self.integral = np.zeros(len(self.inputs))
        self._brake_gains = (-self.gains).tolist()
        self._drive_low = self.low[self.inputs].tolist()
        self._drive_high = self.high[self.inputs].tolist()
        self._drive_is_every_input = self.inputs == list(range(len(model.input_names)))

    @property
    def full(self) -> bool:
        """Whether every wheel joint is driven, so wheel velocity commands can be taken."""
        return bool(self.inputs) and len(self.inputs) == len(self.model.wheel_joint_names)

    def reset(self) -> None:
        """Clear the integral."""
        self.integral = np.zeros(len(self.inputs))

    def command(self, x: FloatArray, target: FloatArray) -> FloatArray:
        """Return inputs holding the wheel speeds at ``target`` [rad/s] (integral not advanced)."""
        return self._inputs(self._unsaturated(x, target))

    def integrate(self, x: FloatArray, target: FloatArray, dt: float) -> None:
        """Advance the integral over a step of ``dt`` [s]; not while saturated (anti-windup)."""
        wanted = self._unsaturated(x, target)
        if np.array_equal(self._inputs(wanted)[self.inputs], wanted):
            self.integral += (target - self._speeds(x)) * dt

    def _unsaturated(self, x: FloatArray, target: FloatArray) -> FloatArray:
        error = target - self._speeds(x)
        return self.gains * error + self.integral_gains * self.integral + \
            self.feedforward * target

    def brake_inputs(self, x: list[float]) -> list[float]:
        """Return inputs that stop the wheels within the input limits (other inputs zero)."""
        drive = []  # a loop of conditional expressions: this runs every step of a stale command
        for gain, low, high, speed in zip(self._brake_gains, self._drive_low, self._drive_high,
                                          self.model.wheel_speed_list(x)):
            ui = gain * speed
            drive.append(low if ui < low else high if ui > high else ui)
        if self._drive_is_every_input:
            return drive
        u = [0.0] * len(self.model.input_names)
        for i, ui in zip(self.inputs, drive):
            u[i] = ui
        return u

    def _speeds(self, x: FloatArray) -> FloatArray:
        return self.model.wheel_speeds(x)[:len(self.inputs)]

    def _inputs(self, u_drive: FloatArray) -> FloatArray:
        u = np.zeros(len(self.model.input_names))
        u[self.inputs] = np.clip(u_drive, self.low[self.inputs], self.high[self.inputs])
        return u
