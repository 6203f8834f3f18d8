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

from .batch import Batch
from .bridge import AxisSettings
from .control import AXES, InverseDynamicsController
from .models.base import FloatArray, Model

#: (kind, actuator) pairs the vectorised law is exact for: a constant effort-to-twist-rate
#: map (the diff drive's depends on no state) and inputs that are the efforts.
SUPPORTED = (('diff_drive', 'torque'),)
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
        self.pinv = np.array([c.inverse_map for c in scalar])  # (N, drive, rows): constant
        self.gains = np.array([c.gains for c in scalar]).T
        self.integral_gains = np.array([c.integral_gains for c in scalar]).T
        self.low = np.array([c.low for c in scalar]).T
        self.high = np.array([c.high for c in scalar]).T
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

    def reset(self, which: FloatArray) -> None:
        """Clear the reference rate and integral of the robots ``which`` (a mask)."""
        self.rate[:, which] = 0.0
        self.integral[:, which] = 0.0

    def twist(self, x: FloatArray) -> FloatArray:
        """Return each robot's body twist, rows vx, vy, ωz, from its state columns."""
        return np.array([x[i] if i is not None else np.zeros(self.size)
                         for i in self.twist_rows])

    def update_reference(self, target: FloatArray, dt: float) -> None:
        """Every robot's reference toward ``target`` (3, N), within its limits (TwistReference)."""
        goal = np.maximum(np.minimum(target, self.upper_velocity), self.lower_velocity)
        value = self.reference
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
        error = (self.reference - twist) * self.controllable
        wanted = self.rate + self.gains * error + self.integral_gains * self.integral
        drift = self.batch.derivative(x, np.zeros((len(self.low), self.size)))
        c = np.array([drift[i] if i is not None else np.zeros(self.size)
                      for i in self.twist_rows])
        rows = (wanted - c)[self.rate_rows]                     # (rows, N)
        u = np.einsum('ndr,rn->dn', self.pinv, rows)            # efforts = the inputs here
        bound = np.where(u > 0.0, self.high, -self.low)
        over = np.abs(u) > bound
        with np.errstate(divide='ignore', invalid='ignore'):
            scale = np.where(over, bound / np.abs(u), 1.0).min(axis=0)
        settled = ~np.any(self.rate != 0.0, axis=0)
        integrate = settled & (scale >= 1.0)
        self.integral = self.integral + np.where(integrate, error * dt, 0.0)
        inputs: FloatArray = u * scale
        return inputs


__all__ = ['AXES', 'GroupController', 'STOPPED', 'SUPPORTED', 'supported']
