# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Realistic wheel encoders and odometry for the simulator: seeded, deterministic, off by default.

:class:`Sensors` turns the true wheel angles and speeds into what a robot's drivers report:
encoder angles quantised to whole ticks (``encoder_resolution`` per revolution; steering joints
are read exactly, as by an absolute sensor), wheel velocities derived from consecutive quantised
readings (as a driver differentiates its counter) plus Gaussian noise, and an odometry twist with
Gaussian noise. The draws come from one seeded generator, taken at the odometry rate whether
anyone listens or not, so a run (and a replay of it) is reproducible.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from .models.base import FloatArray


@dataclasses.dataclass(frozen=True)
class SensorSpec:
    """What the sensors get wrong; the defaults make them ideal."""

    encoder_resolution: int = 0  # ticks per wheel revolution; 0: exact angles
    joint_velocity_noise: float = 0.0  # standard deviation on wheel velocities [rad/s]
    odometry_twist_noise: tuple[float, float] = (0.0, 0.0)  # on (linear [m/s], angular [rad/s])
    seed: int = 0

    def __post_init__(self) -> None:
        """Refuse negative, non-finite or ill-typed values, naming the field."""
        if not _whole(self.encoder_resolution):
            raise ValueError(f'encoder_resolution = {self.encoder_resolution!r}: must be a '
                             'whole number >= 0 [ticks per revolution]')
        if not _whole(self.seed):
            raise ValueError(f'seed = {self.seed!r}: must be a whole number >= 0')
        twist = self.odometry_twist_noise
        if not (isinstance(twist, (tuple, list)) and len(twist) == 2):
            raise ValueError(f'odometry_twist_noise = {twist!r}: need 2 numbers (linear [m/s], '
                             'angular [rad/s])')
        for name, value in (('joint_velocity_noise', self.joint_velocity_noise),
                            *(('odometry_twist_noise', v) for v in twist)):
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} = {value!r}: must be a finite number >= 0')


def _whole(value: object) -> bool:
    """Whether ``value`` is a whole number >= 0 (an int, not a bool)."""
    return bool(isinstance(value, (int, np.integer)) and not isinstance(value, bool)
                and value >= 0)


class Sensors:
    """Readings of the wheel joints and the odometry twist for one robot."""

    def __init__(self, spec: SensorSpec, encoder_joints: Sequence[bool],
                 lateral: bool = False) -> None:
        """
        ``encoder_joints[i]``: whether joint ``i`` is read by an incremental encoder.

        ``lateral``: the robot can move sideways (odometry noise on vy too).
        """
        self.spec, self.lateral = spec, lateral
        self._encoders = np.array(encoder_joints, dtype=bool)
        self._tick = 2.0 * math.pi / spec.encoder_resolution if spec.encoder_resolution else 0.0
        #: The joint velocities are the true speeds (no ticks to differentiate, no noise).
        self.exact_velocities = not (self._tick or spec.joint_velocity_noise)
        #: The odometry twist is the encoder odometry's own (no noise).
        self.exact_twist = not any(spec.odometry_twist_noise)
        self.reset()

    def reset(self) -> None:
        """Forget the previous reading and restart the noise sequence from the seed."""
        self._rng = np.random.default_rng(self.spec.seed)
        self._previous: tuple[int, FloatArray] | None = None

    def encoder(self, angles: Sequence[float]) -> Sequence[float]:
        """Return the angles [rad] as the encoders count them (whole ticks, toward −∞)."""
        if not self._tick:
            return angles
        read = np.array(angles, dtype=float)
        read[self._encoders] = np.floor(read[self._encoders] / self._tick) * self._tick
        counted: list[float] = read.tolist()
        return counted

    def joint_velocities(self, time_ns: int, read_angles: Sequence[float],
                         true_speeds: FloatArray) -> FloatArray:
        """
        Wheel velocities [rad/s] as the drivers report them at ``time_ns``.

        With an encoder resolution: the change of the quantised angles since the previous
        reading over the time between (the true speed at the first reading). Then noise.
        """
        speeds = np.array(true_speeds, dtype=float)
        if self._tick:
            if self._previous is not None and time_ns > self._previous[0]:
                elapsed = (time_ns - self._previous[0]) * 1e-9
                derived = (np.array(read_angles) - self._previous[1]) / elapsed
                speeds[self._encoders] = derived[self._encoders]
            self._previous = (time_ns, np.array(read_angles, dtype=float))
        sigma = self.spec.joint_velocity_noise
        if sigma:
            speeds[self._encoders] += self._rng.normal(0.0, sigma, int(self._encoders.sum()))
        return speeds

    def odometry_twist(self, twist: tuple[float, float, float]) -> tuple[float, float, float]:
        """Return the odometry twist (vx, vy [m/s], ω [rad/s]) with its noise."""
        linear, angular = self.spec.odometry_twist_noise
        if not (linear or angular):
            return twist
        nx, ny, nw = self._rng.normal(0.0, 1.0, 3)
        vy = twist[1] + linear * ny if self.lateral else twist[1]
        return twist[0] + linear * nx, vy, twist[2] + angular * nw
