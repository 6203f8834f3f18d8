# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Model-based velocity control: body-twist references to wheel inputs (no ROS).

The controller inverts the body-frame model (course module; reference §8.9). Every wheeled
model's twist rate is affine in its wheel torques (its *efforts*, see
``Model.twist_rate_for_effort``), d(twist)/dt = A(x) e + c(x), so A and c are read off the
model at zero and unit efforts, and the effort for a desired twist rate a_d is the minimum-norm
solution of A e = a_d - c; the model's actuator inverse (``Model.inputs_for_effort``) turns it
into inputs (torques, or DC-motor voltages, exactly, whichever way power flows through the
gear). That one step is computed-torque feed-forward, Coriolis/COG terms and friction
compensation at once. With desired rates a_d = dν_ref/dt + K (ν_ref - ν) + K_i ∫(ν_ref - ν),
the velocity error obeys a first-order (PI: second-order) law set by the gains, whatever the
mass. Inputs beyond the actuator limits are scaled down together (keeping the curvature); the
integrator runs only while the reference is settled and the inputs are not saturated
(anti-windup). Models with slip are inverted through ``Model.no_slip_equivalent()``; a
steering input (``Model.steering_input``) is set from the bicycle geometry instead.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, cast, Protocol, Sequence, Union

import numpy as np
import numpy.typing as npt

from .models.base import FloatArray, Model

AXES = ('linear.x', 'linear.y', 'angular.z')

Floats = Union[FloatArray, Sequence[float]]
"""A state, twist or input vector: an array, or plain floats (the per-tick path's lists)."""

MAP_TOLERANCE = 1e-12
"""Relative change of the effort-to-twist-rate map A below which its pseudo-inverse is reused
(rounding: A of the diff drive is the same at every state, to a few ulp)."""


@dataclasses.dataclass(frozen=True)
class AxisLimits:
    """diff_drive_controller-style limits of one twist axis; NaN disables a limit."""

    max_velocity: float = math.nan
    min_velocity: float = math.nan      # NaN: -max_velocity
    max_acceleration: float = math.nan  # speeding up [unit/s²]
    max_deceleration: float = math.nan  # slowing down; NaN: max_acceleration

    def clamp_velocity(self, value: float) -> float:
        """``value`` within [min_velocity, max_velocity]."""
        low, high, _, _ = self.bounds()
        return max(min(value, high), low)

    def rate_limit(self, current: float, target: float) -> float:
        """Largest allowed |d/dt| moving from ``current`` toward ``target`` (inf: none)."""
        _, _, acceleration, deceleration = self.bounds()
        return deceleration if _slowing(current, target) else acceleration

    def bounds(self) -> tuple[float, float, float, float]:
        """
        Return the limits with the unset ones filled in: (low, high, speeding-up, slowing-down).

        That is the lowest and highest velocity and the acceleration and deceleration limits,
        an unset limit as ±inf (what the NaN defaults mean).
        """
        high = self.max_velocity
        low = -high if math.isnan(self.min_velocity) else self.min_velocity
        deceleration = (self.max_acceleration if math.isnan(self.max_deceleration)
                        else self.max_deceleration)
        return (-math.inf if math.isnan(low) else low, math.inf if math.isnan(high) else high,
                _or_inf(self.max_acceleration), _or_inf(deceleration))


def _or_inf(limit: float) -> float:
    return math.inf if math.isnan(limit) else limit


def _slowing(current: float, target: float) -> bool:
    """Whether moving from ``current`` to ``target`` slows down (toward zero, or reversing)."""
    return abs(target) < abs(current) or target * current < 0.0


class TwistReference:
    """
    The reference twist: follows the commanded one within velocity and acceleration limits.

    ``value`` [m/s, m/s, rad/s] and ``rate`` (its d/dt) are plain lists of floats.
    """

    def __init__(self, limits: Sequence[AxisLimits]) -> None:
        self.limits = tuple(limits)
        self._bounds = [lim.bounds() for lim in self.limits]
        self.value = [0.0, 0.0, 0.0]
        self.rate = [0.0, 0.0, 0.0]

    def reset(self, twist: Sequence[float]) -> None:
        """Start from ``twist`` (e.g. the robot's current one) at rest rate."""
        self.value = [float(v) for v in twist]
        self.rate = [0.0, 0.0, 0.0]

    def update(self, target: Sequence[float], dt: float) -> None:
        """
        Advance ``dt`` [s] toward ``target``; ``rate`` is the feed-forward d(ref)/dt.

        ValueError for a NaN in ``target``, the reference unchanged (it would ramp at full
        acceleration forever).
        """
        if any(map(math.isnan, target)):
            raise ValueError(f'target = {list(target)!r}: not a number in it [m/s, rad/s]')
        value, rate = self.value, self.rate
        for i, ((low, high, acceleration, deceleration), goal, current) in enumerate(
                zip(self._bounds, target, value)):
            goal = min(float(goal), high)
            if goal < low:
                goal = low
            gap = goal - current
            # (inline: this runs three times per control tick)
            slowing = abs(goal) < abs(current) or goal * current < 0.0
            max_rate = deceleration if slowing else acceleration
            if max_rate == math.inf:
                rate[i] = 0.0
                value[i] = goal
            elif abs(gap) <= max_rate * dt:
                rate[i] = gap / dt
                value[i] = goal
            else:
                rate[i] = step = math.copysign(max_rate, gap)
                value[i] = current + step * dt


class Steerable(Protocol):
    """A model with a steering input (``steering_input`` is not None)."""

    def steering_command_for(self, speed: float, yaw_rate: float) -> tuple[float, bool]:
        """Steering command for a yaw rate at a speed, and whether it is reachable."""


def control_model(model: Model[Any]) -> tuple[Model[Any], list[int]]:
    """
    Return the model the controller inverts, and which states of ``model`` are its states.

    That is the model's no-slip equivalent where it declares one, else the model itself.
    """
    equivalent = model.no_slip_equivalent()
    if equivalent is None:
        return model, list(range(len(model.state_names)))
    inverse, indices = equivalent
    return inverse, indices[:len(inverse.state_names)]


class InverseDynamicsController:
    """
    Wheel inputs that make the robot track a body-twist reference (see module docstring).

    The per-tick path (:meth:`compute`, :meth:`inputs_for_rate`) is plain float arithmetic: it
    takes sequences (lists or arrays) and returns lists. numpy serves the re-linearisation
    (:meth:`update_matrix`), which callers run at their state rate, not at every tick.
    """

    def __init__(self, model: Model[Any], gains: Sequence[float],
                 integral_gains: Sequence[float]) -> None:
        self.model = model
        self.inverse, self._indices = control_model(model)
        self.gains = np.array(gains, dtype=float)
        self.integral_gains = np.array(integral_gains, dtype=float)
        self.kinematic = model.kinematic  # the inputs are the twist
        self.low, self.high = model.input_limits()
        self.integral = [0.0, 0.0, 0.0]
        self.saturated = False
        self.unreachable = False
        self._pinv: npt.NDArray[np.floating[Any]] | None = None
        self._pinv_rows: list[list[float]] = []
        self._pinv_of: list[list[float]] = []  # the map _pinv is the pseudo-inverse of
        # Car-like robots steer: the yaw rate goes to the steering command through the bicycle
        # geometry, the affine inverse only drives the speed with the remaining inputs.
        self.steering = model.steering_input
        n = len(model.input_names)
        #: Indices of the inputs the affine inverse solves for (all but the steering).
        self.drive_inputs = [i for i in range(n) if i != self.steering]
        self.controllable = self._controllable_axes()
        #: Twist axes the affine inverse acts on (the yaw rate of a steered robot is steered).
        self.rate_rows = self.controllable.copy()
        if self.steering is not None:
            self.rate_rows[2] = False
        # The same numbers as plain floats, for the per-tick arithmetic.
        self._axes = list(zip(self.controllable.astype(float).tolist(), self.gains.tolist(),
                              self.integral_gains.tolist()))
        self._rows = [axis for axis in range(3) if self.rate_rows[axis]]
        #: The inverted model's states are the robot's own (no no-slip equivalent).
        self._same_state = self._indices == list(range(len(model.state_names)))
        self._zero_effort = [0.0] * len(self.inverse.input_names)
        self._input_limits = list(zip(self.low.tolist(), self.high.tolist()))
        self._drive_limits = [self._input_limits[i] for i in self.drive_inputs]

    def _controllable_axes(self) -> npt.NDArray[np.bool_]:
        if self.kinematic or self.steering is not None:
            return np.array([True, False, True])
        a, _ = self.affine(self.inverse.default_state())
        return np.asarray(np.any(np.abs(a) > 1e-12, axis=1))

    def inverse_state(self, x: Floats) -> list[float]:
        """Return the state of the inverted model that corresponds to the robot state ``x``."""
        if self._same_state:
            return x if isinstance(x, list) else [float(v) for v in x]
        return [float(x[i]) for i in self._indices]

    def affine(self, x: Floats) -> tuple[FloatArray, FloatArray]:
        """Return (A, c): twist_rate_for_effort(x, e) = A e + c at the inverse's state ``x``."""
        n = len(self.inverse.input_names)
        zero = np.zeros(n)
        c = np.array(self.inverse.twist_rate_for_effort(_as_vector(x), zero))
        columns = []
        for i in range(n):
            probe = zero.copy()
            probe[i] = 1.0
            columns.append(np.array(self.inverse.twist_rate_for_effort(_as_vector(x), probe)) - c)
        return np.column_stack(columns), c

    def reset(self) -> None:
        """Clear the integrator."""
        self.integral = [0.0, 0.0, 0.0]

    def _drive_map(self, xi: list[float]) -> list[list[float]]:
        """Return A's rate rows × drive inputs at the inverse's state ``xi``, in plain floats."""
        zero = self._zero_effort
        state, twist_rate = _as_vector(xi), self.inverse.twist_rate_for_effort
        c = twist_rate(state, _as_vector(zero))
        columns = []
        for i in self.drive_inputs:
            probe = list(zero)
            probe[i] = 1.0
            pushed = twist_rate(state, _as_vector(probe))
            columns.append([pushed[axis] - c[axis] for axis in self._rows])
        return [list(row) for row in zip(*columns)]

    def update_matrix(self, x: Floats) -> None:
        """
        Re-linearise at the robot state ``x``: cache the pseudo-inverse of A.

        A is the effort-to-twist-rate map. It depends on the state only through the geometry
        (not at all for the diff drive), so callers refresh it when a new measured state
        arrives, not at every tick. The pseudo-inverse is kept while A stays within
        MAP_TOLERANCE (relative) of the A it was computed for: a change of A by rounding alone
        does not cost an SVD.
        """
        a = self._drive_map(self.inverse_state(x))
        if self._pinv is None or not _within(a, self._pinv_of, MAP_TOLERANCE):
            self._pinv = np.linalg.pinv(np.array(a, dtype=float).reshape(
                len(self._rows), len(self.drive_inputs)))
            self._pinv_rows = self._pinv.tolist()
            self._pinv_of = a

    @property
    def inverse_map(self) -> FloatArray:
        """Pseudo-inverse of A (drive inputs × controlled rate rows) of the last linearisation."""
        if self._pinv is None:
            raise ValueError('inverse_map: no linearisation yet (call update_matrix)')
        inverse: FloatArray = np.asarray(self._pinv, dtype=float)
        return inverse

    def inputs_for_rate(self, x: Floats, rate: Floats,
                        fresh_matrix: bool = True) -> list[float]:
        """
        Minimum-norm efforts giving twist rate ``rate`` on the controllable axes, as inputs.

        ``fresh_matrix=False`` reuses the A of the last :meth:`update_matrix` and evaluates
        only the drift c(x) (one model evaluation instead of n + 1).
        """
        if fresh_matrix or self._pinv is None:
            self.update_matrix(x)
        drift = self.inverse.twist_rate_for_effort(_as_vector(self.inverse_state(x)),
                                                   _as_vector(self._zero_effort))
        wanted = [float(rate[axis]) - drift[axis] for axis in self._rows]
        effort = list(self._zero_effort)
        for i, row in zip(self.drive_inputs, self._pinv_rows):
            effort[i] = _dot(row, wanted)
        inputs: list[float] = self.model.inputs_for_effort(_as_vector(x),
                                                           _as_vector(effort)).tolist()
        return inputs

    def compute(self, x: Floats, reference: Floats, reference_rate: Floats, dt: float,
                fresh_matrix: bool = True) -> list[float]:
        """Saturated inputs for state ``x``, reference twist and its rate; dt for the integral."""
        if self.kinematic:
            return [min(max(float(reference[axis]), low), high)
                    for axis, (low, high) in zip((0, 2), self._input_limits)]
        twist = self.model.body_twist(_as_vector(x))
        error = [(r - t) * on for r, t, (on, _, _) in zip(reference, twist, self._axes)]
        rate = [r + gain * e + integral_gain * i for r, e, i, (_, gain, integral_gain)
                in zip(reference_rate, error, self.integral, self._axes)]
        u = self.inputs_for_rate(x, rate, fresh_matrix)
        if self.steering is not None:
            u[self.steering], reachable = cast(Steerable, self.model).steering_command_for(
                float(reference[0]), float(reference[2]))
            self.unreachable = not reachable
            error[2] = 0.0  # the yaw rate is steered open loop
        drive = self.drive_inputs
        scale = _common_scale([u[i] for i in drive], self._drive_limits)
        self.saturated = scale < 1.0
        # Conditional integration: the integral corrects steady-state errors only; during a
        # reference ramp the feed-forward acts, and while saturated it would wind up.
        settled = not any(reference_rate)
        if settled and not self.saturated:
            self.integral = [i + e * dt for i, e in zip(self.integral, error)]
        for i in drive:
            u[i] *= scale
        return u


def _as_vector(values: Floats) -> FloatArray:
    """
    Return ``values`` unchanged, typed as the models' methods declare their vectors.

    Those methods read a vector element by element, so plain floats go in without a conversion
    to an array (the per-tick path's point).
    """
    return cast(FloatArray, values)


def _within(a: list[list[float]], b: list[list[float]], tolerance: float) -> bool:
    """Whether matrices ``a`` and ``b`` differ by at most ``tolerance`` × b's largest entry."""
    bound = tolerance * max((abs(v) for row in b for v in row), default=0.0)
    return all(abs(p - q) <= bound for row_a, row_b in zip(a, b) for p, q in zip(row_a, row_b))


def _dot(row: Sequence[float], values: Sequence[float]) -> float:
    """Return the dot product of two sequences of floats, summed in order."""
    total = 0.0
    for a, b in zip(row, values):
        total += a * b
    return total


def _common_scale(u: Sequence[float], limits: Sequence[tuple[float, float]]) -> float:
    """Largest s <= 1 with s·u within the (low, high) limits (symmetric about zero)."""
    scale = 1.0
    for ui, (lo, hi) in zip(u, limits):
        bound = hi if ui > 0 else -lo
        if abs(ui) > bound:
            scale = min(scale, bound / abs(ui))
    return scale


def _extreme_inputs(controller: InverseDynamicsController, axis: int) -> FloatArray | None:
    """Pick inputs at their limits pushing the twist along ``axis`` (None: the inputs cannot)."""
    a, _ = controller.affine(controller.inverse.default_state())
    direction = np.zeros(len(controller.high))
    drive = controller.drive_inputs
    direction[drive] = np.sign(np.where(np.abs(a[axis, drive]) > 1e-12, a[axis, drive], 0.0))
    if not controller.rate_rows[axis] or not direction.any():
        return None
    return np.where(direction > 0, controller.high, np.where(direction < 0, controller.low, 0.0))


def actuator_authority(model: Model[Any], axis: int) -> float:
    """Largest twist rate on ``axis`` the actuators give from rest [m/s², rad/s²] (0: none)."""
    controller = InverseDynamicsController(model, [0, 0, 0], [0, 0, 0])
    if controller.kinematic:
        return 0.0
    u = _extreme_inputs(controller, axis)
    if u is None:
        return 0.0
    if np.isinf(u).any():  # an unlimited input pushing along the axis
        return math.inf
    inverse, zero = controller.inverse, 0.0 * u
    pushed = inverse.twist_rate(inverse.moving_state((0.0, 0.0, 0.0), u), u)[axis]
    drift = inverse.twist_rate(inverse.moving_state((0.0, 0.0, 0.0), zero), zero)[axis]
    return abs(pushed - drift)


def reachable_velocity(model: Model[Any], axis: int) -> float:
    """
    Steady body speed on twist ``axis`` that the input limits sustain against the losses.

    ``axis`` 0: vx [m/s], 1: vy [m/s], 2: wz [rad/s]. The robot moves on that axis alone
    against the model's losses: inf if nothing limits it, 0 for an axis the robot cannot move
    on. A steered robot's yaw rate is the steering limit's at its reachable speed.
    """
    if model.kinematic:
        _, high = model.input_limits()
        return abs(model.body_twist(model.default_state(), high)[axis])
    if model.steering_input is not None and axis == 2:
        return _reachable_yaw_rate(cast(Steerable, model), reachable_velocity(model, 0))
    controller = InverseDynamicsController(model, [0, 0, 0], [0, 0, 0])
    u = _extreme_inputs(controller, axis)
    if u is None:
        return 0.0
    if np.isinf(u).any():  # an unlimited input pushing along the axis
        return math.inf
    inverse = controller.inverse

    def accelerates(speed: float) -> bool:
        """Whether the inputs still speed the robot up along ``axis`` at ``speed``."""
        twist = [0.0, 0.0, 0.0]
        twist[axis] = speed
        return inverse.twist_rate(inverse.moving_state(twist, u), u)[axis] > 0.0
    return _largest_true(accelerates)


def _reachable_yaw_rate(model: Steerable, speed: float) -> float:
    if speed == 0.0 or math.isinf(speed):
        return speed
    return _largest_true(lambda yaw_rate: model.steering_command_for(speed, yaw_rate)[1])


def _largest_true(holds: Callable[[float], bool], limit: float = 1e9) -> float:
    """
    Largest s >= 0 with ``holds(s)`` for a condition true from 0 up to a bound.

    0 if it fails at 0, inf if it holds up to ``limit``; bisection to 1e-12 relative.
    """
    if not holds(0.0):
        return 0.0
    high = 1.0
    while holds(high):
        high *= 2.0
        if high > limit:
            return math.inf
    low = 0.0
    while high - low > 1e-12 * high:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if holds(middle) else (low, middle)
    return low


MAX_GAIN = 50.0
"""Default feedback gain [1/s]: a 20 ms velocity time constant, well inside the bandwidth a
1 kHz loop with ~1 ms of transport delay allows (gain × delay = 0.05)."""


def default_gain(model: Model[Any], axis: int, speed_scale: float = 0.5) -> float:
    """Feedback gain [1/s]: MAX_GAIN, or less when the actuators cannot give it × speed_scale."""
    authority = actuator_authority(model, axis)
    return float(np.clip(authority / speed_scale, 2.0, MAX_GAIN)) if authority else 0.0


DEFAULT_ACCELERATION = (2.5, 2.5, 3.2)
"""Default acceleration limits of (linear.x, linear.y, angular.z) [m/s², m/s², rad/s²]: those of
Nav2's velocity_smoother, which ROS users tune against."""


def with_default_acceleration(limits: AxisLimits, model: Model[Any], axis: int,
                              share: float = 0.5) -> AxisLimits:
    """
    Return ``limits`` with an unset (NaN) acceleration set to Nav2's default, capped.

    The cap is ``share`` of the actuators' authority (a weak robot gets what it can do, with
    headroom for feedback).

    A finite ramp keeps the feed-forward smooth: a 20 Hz command step then spreads over several
    1 ms ticks, so one late wheel command cannot throw the robot past its reference.
    """
    if not math.isnan(limits.max_acceleration):
        return limits
    authority = actuator_authority(model, axis)
    if not authority:
        return limits
    return dataclasses.replace(limits, max_acceleration=min(DEFAULT_ACCELERATION[axis],
                                                            share * authority))
