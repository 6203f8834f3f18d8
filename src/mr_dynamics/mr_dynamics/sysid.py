# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
System-identification experiments, as WPILib SysId runs them (no ROS).

:func:`standard_tests` lists the tests for a robot: a quasistatic ramp and a dynamic step of the
wheel inputs, each forward and backward, plus the same as pure rotations where the robot can
turn on the spot. Each :class:`Experiment` gives the input vector at a time since its start and
says when a safety limit (distance travelled, speed) ends it early.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .models.base import FloatArray, Model

DEFAULT_RAMP = {'dc_motor': 1.0, 'torque': 0.5}  # [V/s], [N·m/s], as SysId's defaults
DEFAULT_STEP = {'dc_motor': 7.0}  # [V]; a torque robot's step is half its torque limit
KINDS = ('quasistatic', 'dynamic')


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One test: a ramp (``rate`` per second) or a step (``step``) along ``direction``."""

    name: str
    kind: str
    direction: tuple[float, ...]  # per input, largest magnitude 1
    rate: float = 0.0  # [input unit / s] (quasistatic)
    step: float = 0.0  # [input unit] (dynamic)
    duration: float = 10.0  # [s] of sim time at most

    def command(self, t: float) -> FloatArray:
        """Return the inputs at ``t`` [s] after the start (zero before it)."""
        size = self.rate * t if self.kind == 'quasistatic' else self.step
        return np.array(self.direction) * (size if t >= 0.0 else 0.0)


def _unit(vector: FloatArray) -> tuple[float, ...]:
    largest = float(np.max(np.abs(vector)))
    return tuple(float(v) / largest for v in vector)


def directions(model: Model[Any]) -> dict[str, tuple[float, ...]]:
    """
    Input directions that drive ``model`` straight ahead and turn it on the spot.

    Taken from the wheel rates its inverse kinematics gives for a unit twist; a robot whose
    wheels cannot turn it on the spot (or that has no inverse kinematics) gets no rotation.
    """
    if not (model.inputs_drive_wheels and hasattr(model, 'inverse_kinematics')):
        raise ValueError(f'{model.kind}: sysid needs one input per wheel and inverse '
                         'kinematics (diff drives, omni3, mecanum4)')
    found = {'forward': _unit(model.inverse_kinematics((1.0, 0.0, 0.0)))}
    spin = model.inverse_kinematics((0.0, 0.0, 1.0))
    if np.max(np.abs(spin)) > 0.0:
        found['rotation'] = _unit(spin)
    return found


def standard_tests(model: Model[Any], ramp: float | None = None, step: float | None = None,
                   duration: float = 10.0, rotation: bool = True) -> list[Experiment]:
    """
    The SysId tests for ``model``: quasistatic and dynamic, forward and backward, and turning.

    ``ramp`` [input unit/s] and ``step`` [input unit] default to 1 V/s and 7 V for DC motors,
    0.5 N·m/s and half the torque limit for torque-driven wheels.
    """
    actuator = model.actuator_kind
    ramp = DEFAULT_RAMP.get(actuator, 0.5) if ramp is None else ramp
    if step is None:
        step = DEFAULT_STEP.get(actuator, 0.5 * float(np.min(model.input_limits()[1])))
    for name, value in (('ramp', ramp), ('step', step), ('duration', duration)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f'{name} = {value!r}: must be a finite number > 0')
    tests = []
    for motion, direction in directions(model).items():
        if motion == 'rotation' and not rotation:
            continue
        for sign, label in ((1.0, 'forward'), (-1.0, 'backward')):
            signed = tuple(sign * d for d in direction)
            suffix = label if motion == 'forward' else f'rotation-{label}'
            tests.append(Experiment(f'quasistatic-{suffix}', 'quasistatic', signed, rate=ramp,
                                    duration=duration))
            tests.append(Experiment(f'dynamic-{suffix}', 'dynamic', signed, step=step,
                                    duration=duration))
    return tests


@dataclasses.dataclass(frozen=True)
class SafetyLimits:
    """What ends a test early: the distance from its start [m] and the speeds reached."""

    max_distance: float = 3.0  # [m]
    max_speed: float = math.inf  # [m/s]
    max_turn_rate: float = math.inf  # [rad/s]

    def reason(self, distance: float, speed: float, turn_rate: float) -> str:
        """Why the test must stop now, or '' when it may go on."""
        if distance > self.max_distance:
            return f'distance {distance:.2f} m > max_distance {self.max_distance:g} m'
        if abs(speed) > self.max_speed:
            return f'speed {abs(speed):.2f} m/s > max_speed {self.max_speed:g} m/s'
        if abs(turn_rate) > self.max_turn_rate:
            return f'turn rate {abs(turn_rate):.2f} rad/s > max_turn_rate ' \
                   f'{self.max_turn_rate:g} rad/s'
        return ''
