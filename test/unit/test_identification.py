# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Identification round trips (issue 12; reference §7.2, §8.2, §8.6) on data the library makes.

Each robot is driven by :class:`Simulation` through SysId's tests (quasistatic ramps and
dynamic steps, forward and backward, straight and turning on the spot, each followed by a
coast-down), commands held for 10 ms; the wheel angles are quantised to 4096 ticks per
revolution and the speeds at the 100 Hz samples are their central differences over 10 ms,
plus seeded Gaussian noise. The true parameters are unlike every default.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np
import pytest

from mr_dynamics import identification, models
from mr_dynamics.identification import Record
from mr_dynamics.models import first_order
from mr_dynamics.simulation import Simulation

PHYSICS_DT = 0.0025   # [s]
STEPS_PER_SAMPLE = 4  # samples (and command updates) at 100 Hz
TICKS = 4096          # encoder ticks per revolution
SPEED_NOISE = 0.02    # [rad/s], Gaussian, on top of the quantisation
TRUE_TORQUE = {'mass': 7.3, 'inertia': 0.21, 'viscous_friction': 0.011,
               'coulomb_friction': 0.04}
TRUE_MOTOR = {'motor.torque_constant': 0.026, 'motor.armature_resistance': 2.7,
              'viscous_friction': 0.011, 'coulomb_friction': 0.04}
MOTOR_NAMES = tuple(TRUE_MOTOR)
GEOMETRY = {'wheel_radius': 0.055, 'wheel_separation': 0.3, 'cog_offset': 0.02,
            'wheel_inertia': 4e-4, 'friction_smoothing': 0.05}
MOTOR = {'gear_ratio': 30.0, 'gear_efficiency': 0.8, 'viscous_damping': 1e-6,
         'rotor_inertia': 1e-6, 'armature_inductance': 0.0, 'voltage_limit': 12.0}

Command = Callable[[float, np.ndarray], np.ndarray]


def torque_robot(**values: float) -> models.Model:
    """The torque-driven diff_drive with the given (default: true) mechanical parameters."""
    return models.create('diff_drive', **GEOMETRY, **{**TRUE_TORQUE, **values})


def motor_robot(**values: float) -> models.Model:
    """The DC-motor diff_drive: true motor and friction, mechanical parameters as given."""
    params = {**TRUE_MOTOR, **values}
    motor = {**MOTOR, 'torque_constant': params.pop('motor.torque_constant'),
             'armature_resistance': params.pop('motor.armature_resistance')}
    motor['back_emf_constant'] = motor['torque_constant']
    return models.create('diff_drive', actuator='dc_motor', motor=motor,
                         **{**GEOMETRY, 'mass': 7.3, 'inertia': 0.21, **params})


def run(model: models.Model, command: Command, duration: float, name: str,
        seed: int) -> tuple[Record, Record]:
    """Drive ``model`` with ``command(t, wheel_speeds)``: (noisy record, exact record)."""
    sim = Simulation(model, model.wheel_joint_names, PHYSICS_DT, command_timeout=1.0,
                     odometry_every=10 ** 6)
    steps = int(round(duration / PHYSICS_DT))
    angles, speeds, inputs = [], [], []
    for k in range(steps + 1):
        if k % STEPS_PER_SAMPLE == 0:
            sim.hold(command(k * PHYSICS_DT, model.wheel_speeds(sim.x)))
        angles.append(model.wheel_positions(sim.x))
        speeds.append(model.wheel_speeds(sim.x))
        inputs.append(sim.command.copy())
        sim.step()
    angles, speeds, inputs = np.array(angles), np.array(speeds), np.array(inputs)
    half = STEPS_PER_SAMPLE // 2
    index = np.arange(STEPS_PER_SAMPLE, steps - half, STEPS_PER_SAMPLE)
    ticks = np.round(angles * TICKS / (2 * math.pi)) * 2 * math.pi / TICKS
    measured = (ticks[index + half] - ticks[index - half]) / (2 * half * PHYSICS_DT)
    measured += np.random.default_rng(seed).normal(0.0, SPEED_NOISE, measured.shape)
    t = index * PHYSICS_DT
    return (Record(t, inputs[index], measured, name=name),
            Record(t, inputs[index], speeds[index], name=name))


def sysid_command(level: float, ramp: bool, sign: float, turn: bool, limit: float,
                  drive_time: float, model: models.Model) -> Command:
    """SysId test: ramp (level per s) or step for drive_time or to the speed limit, then 0."""
    stop = [drive_time]

    def command(t: float, wheels: np.ndarray) -> np.ndarray:
        _, _, yaw_rate = model.forward_kinematics(wheels)
        speed = abs(yaw_rate if turn else model.forward_kinematics(wheels)[0])
        if speed > limit:
            stop[0] = min(stop[0], t)
        if t >= stop[0]:
            return np.zeros(2)
        value = sign * (level * t if ramp else level)
        return np.array([-value, value] if turn else [value, value])
    return command


def sysid_records(model: models.Model, ramp_rate: float, step: float, ramp_time: float,
                  seed: int, turn: bool = True) -> list[tuple[Record, Record]]:
    """SysId's tests (the four straight ones without ``turn``), each (noisy, exact)."""
    tests = []
    for turning in ((False, True) if turn else (False,)):
        for ramp in (True, False):
            for sign in (1.0, -1.0):
                drive_time = ramp_time if ramp else 1.0
                command = sysid_command(ramp_rate if ramp else step, ramp, sign, turning,
                                        3.0 if turning else 0.6, drive_time, model)
                name = (f'{"rotation" if turning else "linear"}-'
                        f'{"ramp" if ramp else "step"}-{"forward" if sign > 0 else "backward"}')
                tests.append(run(model, command, drive_time + 1.5, name, seed + len(tests)))
    return tests


def figure_eight(model: models.Model, mean: float, swing: float, seed: int) -> Record:
    """Held-out test: mean input with a slow differential sinusoid (a figure-eight path)."""
    def command(t: float, _wheels: np.ndarray) -> np.ndarray:
        turn = swing * math.sin(2 * math.pi * t / 8.0) * min(t, 1.0)
        return np.array([mean * min(t, 1.0) - turn, mean * min(t, 1.0) + turn])
    return run(model, command, 16.0, 'figure-eight', seed)[0]
