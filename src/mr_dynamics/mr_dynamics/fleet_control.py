# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The cmd_vel bridge's control law for every robot of a fleet group at once (no ROS).

The same law as :class:`~mr_dynamics.control.InverseDynamicsController` behind
:class:`~mr_dynamics.control.TwistReference` and the bridge's start/stop logic, written over
arrays of robots: the reference follows cmd_vel within each robot's limits, PI feedback on the
velocity error, the minimum-norm efforts through the pseudo-inverse of the effort-to-twist-rate
map, inputs scaled together at the limits, conditional integration. It is exact for a group
whose map does not depend on the state and whose inputs are the efforts: ``diff_drive`` with
the torque actuator (:data:`SUPPORTED`); tests compare it with the scalar controller.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

from .batch import Batch
from .bridge import AxisSettings
from .control import AXES, InverseDynamicsController
from .models.base import FloatArray, Model

#: (kind, actuator) pairs the vectorised law is exact for: a constant effort-to-twist-rate
#: map (the diff drive's depends on no state) and inputs that are the efforts.
SUPPORTED = (('diff_drive', 'torque'),)
#: A flag per robot.
Mask = npt.NDArray[np.bool_]
STOPPED = 1e-3  # below this |twist| a robot counts as stopped [m/s, rad/s], as the bridge's


def supported(model: Model[Any]) -> bool:
    """Whether the vectorised law is exact for ``model``."""
    return (model.kind, model.actuator_kind) in SUPPORTED


def _nan_to(values: FloatArray, fill: float) -> FloatArray:
    return np.where(np.isnan(values), fill, values)


class GroupController:
    """cmd_vel control of N robots of one supported kind; columns are robots."""

    def __init__(self, models: Sequence[Model[Any]], axes: Sequence[Sequence[AxisSettings]]
                 ) -> None:
        for m in models:
            if not supported(m):
                raise ValueError(f'{m.kind} with the {m.actuator_kind} actuator: no vectorised '
                                 'cmd_vel control (it has: '
                                 + ', '.join(f'{k} ({a})' for k, a in SUPPORTED) + ')')
        scalar = [InverseDynamicsController(m, [a.gain for a in ax],
                                            [a.integral_gain for a in ax])
                  for m, ax in zip(models, axes)]
        first = models[0]
        self.batch = Batch(list(models))
        self.size = len(models)
        self.twist_rows = list(first.twist_indices)
        self.controllable = np.array([c.controllable for c in scalar]).T.astype(float)
        self.rate_rows = scalar[0].rate_rows
        for c in scalar:
            c.update_matrix(first.default_state())
        pinv = np.array([c.inverse_map for c in scalar])  # (N, drive, rows): constant
        #: Per controlled axis: the axis, its state row and its column of every robot's
        #: pseudo-inverse, (drive, N).
        self._rate_axes = [
            (int(axis), self.twist_rows[axis], np.ascontiguousarray(pinv[:, :, k].T))
            for k, axis in enumerate(np.flatnonzero(self.rate_rows))]
        self.gains = np.array([c.gains for c in scalar]).T
        self.integral_gains = np.array([c.integral_gains for c in scalar]).T
        self.low = np.array([c.low for c in scalar]).T
        self.high = np.array([c.high for c in scalar]).T
        self._negative_low = -self.low
        self._no_input = np.zeros((len(self.low), self.size))
        self._twist = np.zeros((3, self.size))
        self._scales = np.empty_like(self.low)
        lim = [[a.limits for a in ax] for ax in axes]
        highest = np.array([[a.max_velocity for a in ax] for ax in lim]).T
        lowest = np.array([[a.min_velocity for a in ax] for ax in lim]).T
        #: Velocity bounds (3, N), an unset limit as ±inf (min_velocity unset: -max_velocity).
        self.upper_velocity = _nan_to(highest, math.inf)
        self.lower_velocity = _nan_to(np.where(np.isnan(lowest), -highest, lowest), -math.inf)
        acceleration = np.array([[a.max_acceleration for a in ax] for ax in lim]).T
        deceleration = np.array([[a.max_deceleration for a in ax] for ax in lim]).T
        self.max_acceleration = _nan_to(acceleration, math.inf)
        self.max_deceleration = _nan_to(np.where(np.isnan(deceleration), acceleration,
                                                 deceleration), math.inf)
        self.reference = np.zeros((3, self.size))
        self.rate = np.zeros((3, self.size))
        self.integral = np.zeros((3, self.size))
        self.target = np.zeros((3, self.size))
        self.active = np.zeros(self.size, dtype=bool)

    def reset(self, which: Mask) -> None:
        """Clear the reference rate and integral of the robots ``which`` (a mask)."""
        self.rate[:, which] = 0.0
        self.integral[:, which] = 0.0

    def twist(self, x: FloatArray) -> FloatArray:
        """Return each robot's body twist, rows vx, vy, ωz, from its state columns."""
        twist = self._twist.copy()
        for axis, row in enumerate(self.twist_rows):
            if row is not None:
                twist[axis] = x[row]
        return twist

    def control(self, x: FloatArray, fresh: Mask, dt: float
                ) -> tuple[Mask, FloatArray] | None:
        """
        One tick of the bridge for every robot: (the robots to command, a mask; inputs (m, N)).

        ``fresh`` (a mask): the robots whose cmd_vel is fresh. As the bridge: a robot whose
        cmd_vel turns fresh starts from its own twist; its reference follows the target (zero
        once stale); stale, its reference at zero and stopped, it gets one last zero input and
        no more. None when no robot is driven.
        """
        twist = self.twist(x)
        if fresh.all():  # the common case: every robot driven, none to stop
            if not self.active.all():
                self._start(~self.active, twist)
            self.update_reference(self.target, dt)
            return self.active.copy(), self.compute(x, twist, dt)
        start = fresh & ~self.active
        if start.any():
            self._start(start, twist)
        if not self.active.any():
            return None
        self.update_reference(np.where(fresh, self.target, 0.0), dt)
        u = self.compute(x, twist, dt)
        stop = self.active & ~fresh & ~self.reference.any(axis=0) & \
            (np.abs(twist) < STOPPED).all(axis=0)
        u[:, stop] = 0.0  # one last zero command, then no more
        driven = self.active.copy()
        self.active &= ~stop
        return driven, u

    def _start(self, which: Mask, twist: FloatArray) -> None:
        """(Re)start the robots ``which`` from their own twist."""
        self.reference[:, which] = (twist * self.controllable)[:, which]
        self.reset(which)
        self.active |= which

    def update_reference(self, target: FloatArray, dt: float) -> None:
        """Every robot's reference toward ``target`` (3, N), within its limits (TwistReference)."""
        goal = np.maximum(np.minimum(target, self.upper_velocity), self.lower_velocity)
        value = self.reference
        if not self.rate.any() and (goal == value).all():
            return  # reached and held: the reference stays, its rate zero
        gap = goal - value
        slowing = (np.abs(goal) < np.abs(value)) | (goal * value < 0.0)
        max_rate = np.where(slowing, self.max_deceleration, self.max_acceleration)
        unlimited = np.isinf(max_rate)
        reach = unlimited | (np.abs(gap) <= max_rate * dt)
        with np.errstate(invalid='ignore'):
            ramp = np.copysign(max_rate, gap)
        self.rate = np.where(reach, np.where(unlimited, 0.0, gap / dt), ramp)
        self.reference = np.where(reach, goal, value + ramp * dt)

    def compute(self, x: FloatArray, twist: FloatArray, dt: float) -> FloatArray:
        """Return the inputs (m, N) for states ``x`` (n, N) and their twists (the scalar law)."""
        error = self.reference - twist
        error *= self.controllable
        wanted = self.gains * error
        np.add(self.rate, wanted, out=wanted)
        wanted += self.integral_gains * self.integral
        drift = self.batch.derivative(x, self._no_input)
        u = self._no_input                                      # efforts = the inputs here
        for axis, row, pinv in self._rate_axes:
            u = u + pinv * (wanted[axis] - drift[row])
        scale = self._common_scale(u)
        if not self.rate.any() and (scale >= 1.0).all():  # settled, unsaturated: integrate
            self.integral += error * dt
        else:
            integrate = ~self.rate.any(axis=0) & (scale >= 1.0)
            self.integral += np.where(integrate, error * dt, 0.0)
        inputs: FloatArray = u * scale
        return inputs

    def _common_scale(self, u: FloatArray) -> FloatArray:
        """Per robot, the largest s <= 1 with s·u within the limits (as control's, N)."""
        magnitude = np.abs(u)
        bound = np.where(u > 0.0, self.high, self._negative_low)
        scales = self._scales
        scales.fill(1.0)
        np.divide(bound, magnitude, out=scales, where=magnitude > bound)
        scale: FloatArray = scales.min(axis=0)
        return scale


__all__ = ['AXES', 'GroupController', 'STOPPED', 'SUPPORTED', 'supported']
