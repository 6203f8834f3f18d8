# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""A fixed-step simulation of one robot: held command, timeout, odometry, faults (no ROS).

Sim time is exactly ``step * dt``. The command is held between updates (zero-order hold) and
applied from the next step; one older than ``command_timeout`` is replaced by zeros. A step
whose result is not finite is not taken: the simulation stops in a fault until :meth:`reset`.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from . import integrators
from .models.base import FloatArray, Model, wrap_angle
from .odometry import EncoderOdometry


class CommandError(ValueError):
    """A rejected command; the message names the field and the value."""


class Simulation:
    """State, clock and command of one simulated robot."""

    def __init__(self, model: Model, joint_names: Sequence[str], dt: float, method: str = 'rk4',
                 command_timeout: float = 0.5,
                 initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 velocity_servo_gain: float = 0.0, odometry_every: int = 1) -> None:
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f'dt = {dt!r}: must be a finite number > 0 [s]')
        self.model = model
        self.joint_names = tuple(joint_names)
        self.dt = dt
        self.dt_ns = int(round(dt * 1e9))
        self.method = method
        self._advance = integrators.list_stepper(model, method)
        self.command_timeout_ns = int(round(command_timeout * 1e9))
        self.initial_state = model.with_pose(model.default_state(), *initial_pose)
        self._wrapped = model.wrapped_indices
        self._x_array: FloatArray | None = None
        self.low, self.high = model.input_limits()
        self.zero_input = np.zeros(len(model.input_names))
        self.saturated_count = 0
        if not (velocity_servo_gain >= 0.0 and math.isfinite(velocity_servo_gain)):
            raise ValueError(f'velocity_servo_gain = {velocity_servo_gain!r}: must be >= 0')
        self.velocity_servo_gain = velocity_servo_gain
        #: Steps between encoder-odometry updates (a robot's odometry runs at its control rate).
        self.odometry_every = max(1, int(odometry_every))
        self._feedforward = self._velocity_feedforward()
        self.fault = ''
        self.odometry = EncoderOdometry(model, model.wheel_positions(self.initial_state),
                                        initial_pose)
        self.reset(reset_time=True)

    # --- time and state -------------------------------------------------------------------
    @property
    def x(self) -> FloatArray:
        """The state (an array; kept as a list internally, converted once per change)."""
        if self._x_array is None:
            self._x_array = np.array(self._state)
        return self._x_array

    @x.setter
    def x(self, value: FloatArray) -> None:
        self._state = [float(v) for v in value]
        self._x_array = None

    @property
    def time_ns(self) -> int:
        """Sim time [ns] = step × dt."""
        return self.step_count * self.dt_ns

    def reset(self, reset_time: bool = False) -> None:
        """Back to the initial state; the held command and any fault are cleared."""
        self.x = self.initial_state.copy()
        if reset_time:
            self.step_count = 0
        self.command = self.zero_input.copy()
        self.command_time_ns: int | None = None
        self.velocity_target: FloatArray | None = None
        self.fault = ''
        self.odometry.reset(self.model.wheel_positions(self.x), self.model.pose(self.x))

    def teleport(self, px: float, py: float, yaw: float, zero_velocity: bool) -> None:
        """Set the true planar pose (and odometry to it), optionally stopping the robot."""
        x = self.model.with_pose(self.x, px, py, yaw)
        self.x = self.model.zero_velocity(x) if zero_velocity else x
        self.odometry.reset(self.model.wheel_positions(self.x), (px, py, yaw))

    def applied_input(self) -> FloatArray:
        """The input the next step applies: the held command, or zeros once it is stale."""
        if self.command_time_ns is None or \
                self.time_ns - self.command_time_ns > self.command_timeout_ns:
            return self.zero_input
        if self.velocity_target is not None:
            return self._servo(self.velocity_target)
        return self.command

    # --- velocity servo ---------------------------------------------------------------------
    @property
    def accepts_velocity(self) -> bool:
        """Whether wheel velocity commands are taken (a servo gain is set, inputs drive wheels)."""
        return self.velocity_servo_gain > 0.0 and \
            len(self.model.input_names) == len(self.model.wheel_joint_names) and \
            hasattr(self.model, 'actuator') and getattr(self.model, 'steering_input', None) is None

    def _velocity_feedforward(self) -> float:
        """Input per rad/s that holds a wheel speed unloaded: the back-EMF for DC motors."""
        motor = getattr(self.model, 'actuator', None)
        return getattr(motor, '_emf', 0.0) if getattr(motor, 'kind', '') == 'dc_motor' else 0.0

    def _servo(self, target: FloatArray) -> FloatArray:
        """Wheel speed loop of a motor drive: u = K (ω* - ω) + k_ff ω*, saturated."""
        speeds = self.model.wheel_speeds(self.x)
        u = self.velocity_servo_gain * (target - speeds) + self._feedforward * target
        return np.clip(u, self.low, self.high)

    def hold_velocity(self, target: FloatArray) -> None:
        """Servo the wheels to ``target`` [rad/s] from now (needs :attr:`accepts_velocity`)."""
        if not self.accepts_velocity:
            raise CommandError('velocity command: this robot has no velocity servo (set '
                               'velocity_servo_gain > 0 on a wheeled model)')
        self.velocity_target = np.array(target, dtype=float)
        self.command_time_ns = self.time_ns

    def step(self) -> bool:
        """Advance one step; False (and ``fault`` set) if the result is not finite."""
        if self.fault:
            return False
        x = self._advance(self._state, self.applied_input().tolist(), self.dt)
        if not math.isfinite(sum(x)):  # any nan or inf makes the sum non-finite
            bad = [n for n, v in zip(self.model.state_names, x) if not math.isfinite(v)]
            self.fault = (f'state became non-finite at step {self.step_count + 1} '
                          f'(t = {self.time_ns / 1e9:.3f} s): {", ".join(bad)}')
            return False
        for i in self._wrapped:
            x[i] = wrap_angle(x[i])
        self._state, self._x_array = x, None
        self.step_count += 1
        if self.step_count % self.odometry_every == 0:
            self.odometry.update(self.model.wheel_positions(self.x),
                                 self.odometry_every * self.dt)
        return True

    # --- commands ---------------------------------------------------------------------------
    def command_names(self) -> tuple[str, ...]:
        """Names that address the inputs: the wheel joints, or the input names if none."""
        if len(self.joint_names) == len(self.model.input_names):
            return self.joint_names
        return self.model.input_names

    def parse_command(self, values: Sequence[float], names: Sequence[str] = (),
                      source: str = 'command', base: FloatArray | None = None) -> FloatArray:
        """Input array from values (by name, or in order if ``names`` is empty).

        Raises CommandError for unknown or repeated names, wrong lengths or non-finite values.
        Named subsets update only those entries of ``base`` (default: the held command).
        """
        order = self.command_names()
        values = list(values)
        if names:
            if len(names) != len(values):
                raise CommandError(f'{source}: {len(names)} names but {len(values)} values')
            u = (base if base is not None else self.command).copy()
            seen = set()
            for name, value in zip(names, values):
                if name not in order:
                    raise CommandError(f'{source}: unknown joint {name!r}; joints: '
                                       f'{", ".join(order)}')
                if name in seen:
                    raise CommandError(f'{source}: joint {name!r} given twice')
                seen.add(name)
                u[order.index(name)] = self._finite(value, f'{source}[{name}]')
            return u
        if len(values) != len(order):
            raise CommandError(f'{source}: {len(values)} values, expected {len(order)} '
                               f'({", ".join(order)})')
        return np.array([self._finite(v, f'{source}[{n}]') for n, v in zip(order, values)])

    @staticmethod
    def _finite(value: float, where: str) -> float:
        number = float(value)
        if not math.isfinite(number):
            raise CommandError(f'{where} = {value!r}: not a finite number')
        return number

    def hold(self, u: FloatArray, stamp_ns: int | None = None) -> int:
        """Hold ``u`` (saturated at the input limits) from now; returns how many were clipped."""
        clipped = np.clip(u, self.low, self.high)
        count = int(np.count_nonzero(clipped != u))
        self.saturated_count += count
        self.command = clipped
        self.velocity_target = None
        self.command_time_ns = self.time_ns if stamp_ns is None else stamp_ns
        return count
