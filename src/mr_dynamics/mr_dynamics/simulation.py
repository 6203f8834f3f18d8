# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
A fixed-step simulation of one robot: held command, timeout, odometry, faults (no ROS).

Sim time is exactly ``anchor + step * dt`` in integer nanoseconds. The command is held between
updates (zero-order hold) and applied from the next step; once older than ``command_timeout``
the watchdog brakes or coasts. A step whose result is not finite, or whose speed is beyond the
physical bound, is not kept: the simulation stops in a fault until :meth:`reset`.
"""

from __future__ import annotations

import copy
import math
import operator
from typing import Any, Callable, Sequence

import numpy as np

from . import integrators
from .models.base import FloatArray, Model, wrap_angle, yaw_quaternion
from .odometry import EncoderOdometry
from .sensors import Sensors, SensorSpec
from .wheel_servo import DEFAULT_TIME_CONSTANT, WheelServo


class CommandError(ValueError):
    """A rejected command; the message names the field and the value."""


TIMEOUT_BEHAVIORS = ('brake', 'coast')


def check_timing(dt: float, command_timeout: float, odometry_every: int,
                 timeout_behavior: str) -> None:
    """Refuse a bad step [s], command timeout [s], odometry period [steps] or timeout behaviour."""
    if not (isinstance(dt, (int, float)) and dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f'dt = {dt!r}: must be a finite number > 0 [s]')
    if round(dt * 1e9) < 1:
        raise ValueError(f'dt = {dt!r}: below 1 ns (sim time counts whole nanoseconds)')
    if not (isinstance(command_timeout, (int, float)) and command_timeout > 0.0
            and math.isfinite(command_timeout)):
        raise ValueError(f'command_timeout = {command_timeout!r}: must be a finite number > 0 '
                         '[s]')
    if isinstance(odometry_every, bool) or not isinstance(odometry_every, (int, float)) or \
            not (int(odometry_every) == odometry_every >= 1):
        raise ValueError(f'odometry_every = {odometry_every!r}: must be a whole number >= 1 '
                         '[steps]')
    if timeout_behavior not in TIMEOUT_BEHAVIORS:
        raise ValueError(f'timeout_behavior = {timeout_behavior!r}: must be one of '
                         f'{", ".join(TIMEOUT_BEHAVIORS)}')


class Simulation:
    """
    State, clock and command of one simulated robot.

    Once the held command is older than ``command_timeout`` the watchdog acts as a motor
    driver's does: ``timeout_behavior='brake'`` stops the wheels within the input limits
    (:meth:`WheelServo.brake`; kinds without an actuator get zero input), ``'coast'`` applies
    zero input. Velocity commands go through a PI :class:`WheelServo` whose gains follow from
    ``velocity_servo_time_constant`` (or a fixed ``velocity_servo_gain``; 0 refuses them).
    ``speed_limit`` bounds the body twist components [m/s, rad/s]: a state beyond it is a fault,
    as a non-finite one is. ``sensors`` makes the encoder readings, the joint velocities and
    the odometry twist realistic (:mod:`~mr_dynamics.sensors`); they are read at the odometry
    rate into :attr:`joint_positions`, :attr:`joint_velocities` and :attr:`odometry_twist`.
    """

    def __init__(self, model: Model[Any], joint_names: Sequence[str], dt: float,
                 method: str = 'rk4', command_timeout: float = 0.5,
                 initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 velocity_servo_gain: float | None = None, odometry_every: int = 1,
                 timeout_behavior: str = 'brake',
                 velocity_servo_time_constant: float = DEFAULT_TIME_CONSTANT,
                 speed_limit: float = math.inf, sensors: SensorSpec = SensorSpec()) -> None:
        check_timing(dt, command_timeout, odometry_every, timeout_behavior)
        if not speed_limit > 0.0:
            raise ValueError(f'speed_limit = {speed_limit!r}: must be > 0 (inf: none) '
                             '[m/s, rad/s]')
        if isinstance(joint_names, str) or len(set(joint_names)) != len(joint_names):
            raise ValueError(f'joint_names = {joint_names!r}: need distinct names')
        if not all(math.isfinite(v) for v in initial_pose) or len(initial_pose) != 3:
            raise ValueError(f'initial_pose = {list(initial_pose)!r}: need 3 finite numbers '
                             '[x m, y m, yaw rad]')
        if velocity_servo_gain is not None and not (velocity_servo_gain >= 0.0
                                                    and math.isfinite(velocity_servo_gain)):
            raise ValueError(f'velocity_servo_gain = {velocity_servo_gain!r}: must be >= 0')
        self.model = model
        self.joint_names = tuple(joint_names)
        self.dt = dt
        self.dt_ns = int(round(dt * 1e9))
        self.method = method
        self._advance = integrators.list_stepper(model, method, wrap=True)
        self.command_timeout_ns = int(round(command_timeout * 1e9))
        self.timeout_behavior = timeout_behavior
        self.speed_limit = speed_limit
        self.initial_state = model.with_pose(model.default_state(), *initial_pose)
        self._x_array: FloatArray | None = None
        self._gyro_index = model.pose_indices[2] if model.odometry_yaw_from_gyro else None
        self.low, self.high = model.input_limits()
        self._low, self._high = self.low.tolist(), self.high.tolist()
        self.zero_input = np.zeros(len(model.input_names))
        self._zero_list = self.zero_input.tolist()
        self.saturated_count = 0
        self.servo = WheelServo(model, velocity_servo_time_constant,
                                velocity_servo_gain or None)
        self.velocity_commands = self.servo.full and velocity_servo_gain != 0.0
        #: Steps between encoder-odometry updates (a robot's odometry runs at its control rate).
        self.odometry_every = int(odometry_every)
        self._fault = ''
        self.start_ns = self.step_count = 0
        self._odometry_from = 0  # the step of the odometry's last reading
        joints = len(model.wheel_positions(self.initial_state))
        self.sensors = Sensors(sensors, [i not in model.steering_joints for i in range(joints)],
                               lateral=model.twist_indices[1] is not None)
        self.odometry = EncoderOdometry(model, model.wheel_positions(self.initial_state),
                                        initial_pose)
        self._wheel_angles = _items(model.wheel_angle_indices)
        self.reset(reset_time=True)
        #: Advance one step; False once in a fault (see :meth:`_stepper`). Bound to this
        #: instance (a hot path): a subclass overrides :meth:`_stepper`; a copy binds its own.
        self.step: Callable[[], bool] = self._stepper()

    def __copy__(self) -> Simulation:
        """Return a shallow copy whose :attr:`step` steps the copy."""
        clone = object.__new__(type(self))
        clone.__dict__.update(self.__dict__)
        clone.step = clone._stepper()
        return clone

    def __deepcopy__(self, memo: dict[int, Any]) -> Simulation:
        """Return a deep copy whose :attr:`step` steps the copy."""
        clone = object.__new__(type(self))
        memo[id(self)] = clone
        clone.__dict__.update({name: copy.deepcopy(value, memo)
                               for name, value in self.__dict__.items() if name != 'step'})
        clone.step = clone._stepper()
        return clone

    # --- time and state -------------------------------------------------------------------
    @property
    def x(self) -> FloatArray:
        """State (an array; kept as a list internally, converted once per change)."""
        if self._x_array is None:
            self._x_array = np.array(self._state)
        return self._x_array

    @x.setter
    def x(self, value: FloatArray) -> None:
        state = [float(v) for v in value]  # a non-finite one faults at the next step
        if len(state) != len(self.model.state_names):
            raise ValueError(f'x = {state!r}: {self.model.kind} has '
                             f'{len(self.model.state_names)} states {self.model.state_names}')
        self._state = state
        self._x_array = None

    @property
    def command_time_ns(self) -> int | None:
        """Stamp of the held command [ns] (None: none held); it goes stale after the timeout."""
        return self._command_time_ns

    @command_time_ns.setter
    def command_time_ns(self, value: int | None) -> None:
        self._command_time_ns = value
        #: The last step count at which the held input command applies as it is (-1: none
        #: does: none held, a velocity held for the wheel servo, or in a fault).
        self._fresh_until = -1 if value is None or self.velocity_target is not None or \
            self._fault else (value + self.command_timeout_ns - self.start_ns) // self.dt_ns

    @property
    def fault(self) -> str:
        """Why the simulation stopped ('' while it runs); it steps no more until a reset."""
        return self._fault

    @fault.setter
    def fault(self, reason: str) -> None:
        self._fault = reason
        if reason:
            self._fresh_until = -1  # step's common case, a fresh command, is one no more

    @property
    def time_ns(self) -> int:
        """Sim time [ns]: the anchor time plus steps × dt (steps counted since the anchor)."""
        return self.start_ns + self.step_count * self.dt_ns

    def anchor(self, time_ns: int) -> None:
        """
        Restart the timeline at ``time_ns`` (step count 0), keeping the state.

        The held command is dropped, since its stamp belongs to the old timeline; the odometry
        goes on, its last reading counted on the new timeline.
        """
        self._odometry_from -= self.step_count
        self.start_ns, self.step_count = int(time_ns), 0
        self.command_time_ns = None

    def reset(self, reset_time: bool = False) -> None:
        """Back to the initial state; the held command and any fault are cleared."""
        self.x = self.initial_state.copy()
        if reset_time:
            self.anchor(0)
        self.command = self.zero_input.copy()
        self.velocity_target: FloatArray | None = None
        self.command_time_ns = None
        self.servo.reset()
        self.fault = ''
        self._restart_odometry(self.model.pose(self.x))

    def teleport(self, px: float, py: float, yaw: float, zero_velocity: bool) -> None:
        """Set the true planar pose (and odometry to it), optionally stopping the robot."""
        if not all(math.isfinite(v) for v in (px, py, yaw)):
            raise ValueError(f'teleport: pose = {[px, py, yaw]!r}: need 3 finite numbers '
                             '[x m, y m, yaw rad]')
        x = self.model.with_pose(self.x, px, py, yaw)
        self.x = self.model.zero_velocity(x) if zero_velocity else x
        self._restart_odometry((px, py, yaw))

    def _restart_odometry(self, pose: tuple[float, float, float]) -> None:
        """Odometry from ``pose`` with the current readings as reference; sensors restarted."""
        self.sensors.reset()
        angles = self._read_angles()
        self.odometry.reset(angles, pose)
        self._odometry_from = self.step_count  # the step of the odometry's last reading
        self._read_sensors(angles)

    def _read_angles(self) -> Sequence[float]:
        """Return the joint angles [rad] as the encoders read them now."""
        return self.sensors.encoder(self._wheel_angles(self._state))

    def _read_sensors(self, angles: Sequence[float]) -> None:
        """
        Take the joint readings and the odometry twist (after an odometry update).

        Exact joint velocities are the model's wheel speeds at this state and input, computed
        when first read (:attr:`joint_velocities`); sensor noise is drawn now, read or not.
        """
        self._reading: tuple[list[float], FloatArray] = (
            self._state, self._command if self.step_count <= self._fresh_until else
            self.applied_input())  # the held command, as applied_input says, without the call
        self._joint_angles = angles
        self._joint_speeds: FloatArray | None = None
        if not self.sensors.exact_velocities:
            self._joint_speeds = self.sensors.joint_velocities(
                self.time_ns, angles, self.model.wheel_speeds(self.x, self._reading[1]))
        twist = self.odometry.twist
        self.odometry_twist = twist if self.sensors.exact_twist else \
            self.sensors.odometry_twist(twist)

    @property
    def joint_positions(self) -> FloatArray:
        """Joint angles [rad] as read at the last odometry update (whole encoder ticks)."""
        return np.array(self._joint_angles)

    @property
    def joint_velocities(self) -> FloatArray:
        """Joint velocities [rad/s] as the drivers reported them at the last odometry update."""
        if self._joint_speeds is None:
            state, u = self._reading
            self._joint_speeds = self.model.wheel_speeds(np.array(state), u)
        return self._joint_speeds

    def odometry_pose3d(self) -> tuple[tuple[float, float, float],
                                       tuple[float, float, float, float]]:
        """
        Return the odometry pose: position [m] and orientation quaternion (x, y, z, w).

        The heading is odometry's; a robot that leans reports its true tilt (an IMU's), so
        the orientation is the true one turned about the vertical by odometry's yaw error.
        """
        px, py, yaw = self.odometry.pose()
        if self.model.planar:
            return (px, py, 0.0), yaw_quaternion(yaw)
        _, (qx, qy, qz, qw) = self.model.pose3d(self.x)
        _, _, ez, ew = yaw_quaternion(wrap_angle(yaw - self.model.pose(self.x)[2]))
        # (0, 0, ez, ew) ⊗ (qx, qy, qz, qw): a rotation about the world z applied after q.
        return (px, py, 0.0), (ew * qx - ez * qy, ew * qy + ez * qx, ew * qz + ez * qw,
                               ew * qw - ez * qz)

    @property
    def command_stale(self) -> bool:
        """Whether no command is held, or the held one is older than ``command_timeout``."""
        return self.command_time_ns is None or \
            self.time_ns - self.command_time_ns > self.command_timeout_ns

    def applied_input(self) -> FloatArray:
        """Return the input the next step applies: the held command, or the watchdog's if stale."""
        if self.step_count <= self._fresh_until:
            return self.command  # the common case: a fresh held command (as in step)
        return np.array(self._unheld_input())

    def _unheld_input(self) -> list[float]:
        """Return the input when no fresh command is held: the watchdog's or the wheel servo's."""
        if self.command_stale:
            if self.timeout_behavior == 'brake' and self.servo.inputs:
                return self.servo.brake_inputs(self._state)
            return self._zero_list
        if self.velocity_target is not None:
            servo: list[float] = self.servo.command(self.x, self.velocity_target).tolist()
            return servo
        return self._command_list

    def hold_velocity(self, target: FloatArray) -> None:
        """Servo the wheels to ``target`` [rad/s] from now (needs :attr:`velocity_commands`)."""
        if not self.velocity_commands:
            raise CommandError(f'velocity command: {self.model.kind} takes none (it needs one '
                               'actuated input per wheel joint, and velocity_servo_gain != 0)')
        speeds = self._numbers(target, self.command_names(), 'velocity command')
        if self.velocity_target is None:
            self.servo.reset()
        self.velocity_target = np.array(speeds)
        self.command_time_ns = self.time_ns

    @property
    def command(self) -> FloatArray:
        """Return the inputs held (saturated): applied while fresh, unless a velocity is held."""
        return self._command

    @command.setter
    def command(self, value: FloatArray) -> None:
        self._command = value
        self._command_list: list[float] = value.tolist()

    def _stepper(self) -> Callable[[], bool]:
        """Build :attr:`step` with this simulation's stepper, dt and odometry period bound."""
        advance, dt, every = self._advance, self.dt, self.odometry_every
        odometry_update = self._odometry_update

        def step() -> bool:
            """
            Advance one step; False once in a fault (``fault`` says why).

            Non-finite results are not kept; the model's own fault (a robot that fell) is
            checked after every step, the physical speed bound at the odometry rate.
            """
            count = self.step_count
            if count <= self._fresh_until:  # the common case: a fresh held command, no fault
                u = self._command_list
            else:
                if self._fault:
                    return False
                u = self._unheld_input()
                if self.velocity_target is not None and not self.command_stale:
                    self.servo.integrate(self.x, self.velocity_target, dt)
            try:
                x = advance(self._state, u, dt)
            except (ArithmeticError, ValueError) as err:  # e.g. cos(inf) in a diverging stage
                return self._refuse_diverged(err, count)
            total = sum(x, 0.0)  # from a float: sum's float path at once
            # total - total is nan (true) exactly when a value is not finite or the sum
            # overflows (then nothing is refused and the step is kept)
            if total - total and self._refuse_non_finite(x, count):
                return False
            self._state, self._x_array = x, None
            self.step_count = count = count + 1
            if count % every:  # the speed bound is checked at the odometry rate
                return True
            odometry_update()
            return not self._fault

        if not self.model.has_fault_condition:
            return step

        def step_to_a_fall() -> bool:
            """Advance one step as :attr:`step` does; a fall is found at the step it happens."""
            return step() and not self._model_fault(self._state)
        return step_to_a_fall

    def _model_fault(self, state: list[float]) -> bool:
        """Take the model's fault at ``state`` (a fall), if it has one; say whether it has."""
        reason = self.model.fault(state)
        if reason:
            self.fault = reason
        return bool(reason)

    def _refuse_diverged(self, err: Exception, count: int) -> bool:
        """Fault: step ``count`` + 1 could not be computed (``err``: a math error); False."""
        self._fault_non_finite(count, f'the step failed ({err})')
        return False

    def _refuse_non_finite(self, x: list[float], count: int) -> bool:
        """Say whether a value of ``x`` (after step ``count``) is not finite; fault if so."""
        bad = [n for n, v in zip(self.model.state_names, x) if not math.isfinite(v)]
        if bad:
            self._fault_non_finite(count, ', '.join(bad))
        return bool(bad)

    def _fault_non_finite(self, count: int, detail: str) -> None:
        """Fault: the state after step ``count`` is not finite (``detail``: which, or why)."""
        self.fault = (f'state became non-finite at step {count + 1} '
                      f'(t = {self.time_ns / 1e9:.3f} s): {detail}')

    def take_state(self, state: list[float], step_count: int) -> None:
        """
        Take the state ``state`` reached at ``step_count`` by another stepper (a fleet's).

        The state is as :attr:`step` leaves it (finite, angles wrapped); nothing else runs: at
        an odometry step, call :meth:`odometry_step` next.
        """
        self._state, self._x_array = state, None
        self.step_count = step_count

    def odometry_step(self) -> bool:
        """Do what :attr:`step` does at the odometry rate; False once in a fault."""
        self._odometry_update()
        return not self._fault

    def _odometry_update(self) -> None:
        """Update the encoder odometry and sensor readings; check the speed bound and faults."""
        state, count = self._state, self.step_count
        angles = self.sensors.encoder(self._wheel_angles(state))  # _read_angles, inline
        # The time since the last reading: a period, but after a reset or at a fleet phase.
        self.odometry.update(angles, (count - self._odometry_from) * self.dt,
                             None if self._gyro_index is None else state[self._gyro_index])
        self._odometry_from = count
        self._read_sensors(angles)
        if self.speed_limit < math.inf:
            self._check_speed()
        if self.model.has_fault_condition and not self._fault:
            self._model_fault(state)

    def _check_speed(self) -> None:
        """Fault when a twist component exceeds ``speed_limit`` (a diverging integration)."""
        twist = self.model.body_twist(self.x, self._reading[1])
        if max(abs(v) for v in twist) > self.speed_limit:
            self.fault = (f'body twist {[round(v, 3) for v in twist]} beyond the physical '
                          f'bound {self.speed_limit:g} at t = {self.time_ns / 1e9:.3f} s '
                          '(integration diverging: reduce dt)')

    # --- commands ---------------------------------------------------------------------------
    def command_names(self) -> tuple[str, ...]:
        """Names that address the inputs: the wheel joints, or the input names if none."""
        if len(self.joint_names) == len(self.model.input_names):
            return self.joint_names
        return self.model.input_names

    def parse_command(self, values: Sequence[float], names: Sequence[str] = (),
                      source: str = 'command', base: FloatArray | None = None) -> FloatArray:
        """
        Input array from values (by name, or in order if ``names`` is empty).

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
        try:
            if isinstance(value, bool):  # a flag is not an input, though float() takes it
                raise TypeError
            number = float(value)
        except (TypeError, ValueError):
            raise CommandError(f'{where} = {value!r}: not a number') from None
        if not math.isfinite(number):
            raise CommandError(f'{where} = {value!r}: not a finite number')
        return number

    def _numbers(self, values: Any, names: Sequence[str], source: str) -> list[float]:
        """Return ``values`` as floats, one finite number per name; CommandError if not."""
        try:
            fast = isinstance(values, np.ndarray) and values.dtype == float and values.ndim == 1
            numbers: list[float] = values.tolist() if fast else [float(v) for v in values]
        except (TypeError, ValueError) as err:
            raise CommandError(f'{source}: {values!r} is not a list of numbers ({err})') from None
        if len(numbers) != len(names):
            raise CommandError(f'{source}: {len(numbers)} values, {self.model.kind} takes '
                               f'{len(names)} ({", ".join(names)})')
        for name, number in zip(names, numbers):
            if not math.isfinite(number):
                raise CommandError(f'{source}[{name}] = {number!r}: not a finite number')
        return numbers

    def hold(self, u: FloatArray | Sequence[float], stamp_ns: int | None = None) -> int:
        """Hold ``u`` (saturated at the input limits) from now; returns how many were clipped."""
        values = self._numbers(u, self.model.input_names, 'hold')
        clipped = [min(max(v, low), high) for v, low, high in zip(values, self._low, self._high)]
        count = sum(1 for c, v in zip(clipped, values) if c != v)
        self.saturated_count += count
        self.command = np.array(clipped)
        self.velocity_target = None
        self.command_time_ns = self.time_ns if stamp_ns is None else stamp_ns
        return count


def _items(indices: Sequence[int]) -> Callable[[Sequence[float]], tuple[float, ...]]:
    """Return a function taking the items at ``indices`` of a sequence, as a tuple."""
    if len(indices) > 1:
        return operator.itemgetter(*indices)
    return lambda values: tuple(values[i] for i in indices)
