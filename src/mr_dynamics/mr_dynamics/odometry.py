# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Wheel-encoder dead reckoning, computed as a real robot's odometry is (no ROS).

Each update takes the wheel (and steering) angles, maps them through the model's no-slip encoder
model (``Model.odometry_increment``) to a body-frame motion (ds_x, ds_y, dyaw) and composes it
along the exact arc, as
diff_drive_controller's ``integrateExact``. When the model slips, odometry drifts from the truth.
"""

from __future__ import annotations

import math
from math import cos, sin
from typing import Any, Sequence

from .models.base import FloatArray, Model, wrap_angle

PI, TURN = math.pi, 2.0 * math.pi


class EncoderOdometry:
    """Pose (x, y, yaw) in the odom frame and body twist from encoder readings."""

    def __init__(self, model: Model[Any], wheel_positions: FloatArray | Sequence[float],
                 pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.model = model
        self._increment = model.odometry_increment
        self.reset(wheel_positions, pose)

    def reset(self, wheel_positions: FloatArray | Sequence[float],
              pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """Restart from ``pose`` with the current encoder readings as reference."""
        self.x, self.y, self.yaw = (float(p) for p in pose)
        self._last = tuple(map(float, wheel_positions))
        self._gyro_yaw = self.yaw  # the gyro reads the true heading at a reset
        self.twist: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def update(self, wheel_positions: FloatArray | Sequence[float], dt: float = 0.0,
               gyro_yaw: float | None = None) -> None:
        """
        Integrate the motion since the previous readings [rad] taken ``dt`` [s] ago.

        The twist (:attr:`twist`) is that motion over ``dt``, as a robot's odometry computes it.
        A tuple of readings is kept as given (give floats); anything else is copied as floats.
        For a model whose encoders do not see yaw (``odometry_yaw_from_gyro``), the heading
        change is that of ``gyro_yaw`` [rad], an integrated gyro's reading.
        """
        current = wheel_positions if type(wheel_positions) is tuple else \
            tuple(map(float, wheel_positions))  # a tuple is kept as given (it cannot change)
        dx, dy, dyaw = self._increment(self._last, current)
        self._last = current
        if gyro_yaw is not None:
            dyaw = wrap_angle(gyro_yaw - self._gyro_yaw)
            self._gyro_yaw = gyro_yaw
        if dt > 0.0:
            self.twist = (dx / dt, dy / dt, dyaw / dt)
        yaw = self.yaw
        if -1e-9 < dyaw < 1e-9:  # second-order midpoint heading, exact in the limit
            c, s = cos(yaw + 0.5 * dyaw), sin(yaw + 0.5 * dyaw)
            self.x += dx * c - dy * s
            self.y += dx * s + dy * c
        else:  # constant body twist over the interval: an exact circular arc
            sin_d, cos_d = sin(dyaw), cos(dyaw)
            fx = (dx * sin_d + dy * (cos_d - 1.0)) / dyaw
            fy = (dx * (1.0 - cos_d) + dy * sin_d) / dyaw
            c, s = cos(yaw), sin(yaw)
            self.x += fx * c - fy * s
            self.y += fx * s + fy * c
        self.yaw = (yaw + dyaw + PI) % TURN - PI  # wrap_angle, inline

    def pose(self) -> tuple[float, float, float]:
        """(x [m], y [m], yaw [rad]) in the odom frame."""
        return self.x, self.y, self.yaw
