# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Everything the simulator reports about a robot at one step, asked of its model (no ROS).

The node turns a :class:`RobotSnapshot` into ``mr_dynamics_msgs/RobotState`` field by field;
each value comes from a member every model declares, never from a state name.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .simulation import Simulation

Vector3 = tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class RobotSnapshot:
    """The true state of one robot at one step (SI units, body-frame twist and acceleration)."""

    time_ns: int
    step: int
    kind: str
    position: Vector3                           # [m], world frame
    orientation: tuple[float, float, float, float]  # unit quaternion (x, y, z, w)
    linear_velocity: Vector3                    # [m/s], body frame
    angular_velocity: Vector3                   # [rad/s], body frame
    linear_acceleration: Vector3                # [m/s²], body frame
    angular_acceleration: Vector3               # [rad/s²], body frame
    joint_names: tuple[str, ...]
    wheel_position: list[float]                 # [rad]
    wheel_velocity: list[float]                 # [rad/s]
    wheel_effort: list[float]                   # [N·m]
    motor_voltage: list[float]                  # [V]; empty without DC motors
    motor_current: list[float]                  # [A]; empty without DC motors
    slip_ratio: list[float]                     # [1]; empty without slip
    slip_angle: list[float]                     # [rad]; empty without slip
    contact_force: list[Vector3]                # [N]; empty without slip
    kinetic_energy: float                       # [J]
    dissipated_power: float                     # [W]
    state_names: tuple[str, ...]
    state: list[float]


def wheel_efforts(sim: Simulation, u: np.ndarray) -> list[float]:
    """Torque at each wheel joint [N·m] under input ``u`` (zeros for kinds without torques)."""
    torques = sim.model.wheel_torques(sim.x, u)
    return torques.tolist() if torques.size else [0.0] * len(sim.joint_names)


def take(sim: Simulation, u: np.ndarray | None = None,
         efforts: list[float] | None = None) -> RobotSnapshot:
    """
    Snapshot of ``sim`` under the input its next step applies.

    ``u`` (that input) and ``efforts`` (:func:`wheel_efforts` under it) are computed unless
    given (a caller that already has them for this step).
    """
    model, x = sim.model, sim.x
    u = sim.applied_input() if u is None else u
    state = x.tolist()
    finite = all(map(math.isfinite, state))
    position, orientation = model.pose3d(x)
    linear, angular = model.body_twist3d(x, u)
    nan = (math.nan,) * 3
    linear_rate, angular_rate = model.twist_rate3d(x, u) if finite else (nan, nan)
    slip = model.wheel_slip(x) if finite else None
    dc_motor = model.actuator_kind == 'dc_motor'
    return RobotSnapshot(
        time_ns=sim.time_ns, step=sim.step_count, kind=model.kind,
        position=position, orientation=orientation,
        linear_velocity=linear, angular_velocity=angular,
        linear_acceleration=linear_rate, angular_acceleration=angular_rate,
        joint_names=sim.joint_names,
        wheel_position=model.wheel_positions(x).tolist(),
        wheel_velocity=model.wheel_speeds(x, u).tolist(),
        wheel_effort=wheel_efforts(sim, u) if efforts is None else efforts,
        motor_voltage=np.clip(u, sim.low, sim.high)[sim.servo.inputs].tolist() if dc_motor else [],
        motor_current=model.motor_currents(x, u).tolist() if dc_motor else [],
        slip_ratio=list(slip[0]) if slip else [], slip_angle=list(slip[1]) if slip else [],
        contact_force=list(slip[2]) if slip else [],
        kinetic_energy=float(model.kinetic_energy(x, u)) if finite else math.nan,
        dissipated_power=float(model.power(x, u)[1]) if finite else math.nan,
        state_names=model.state_names, state=state)
