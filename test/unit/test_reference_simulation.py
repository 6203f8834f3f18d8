# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Simulation bookkeeping with expected values written here: commands, teleport, odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import models
from mr_dynamics.actuators import TorqueActuatorParams
from mr_dynamics.simulation import CommandError, Simulation

JOINTS = ('left_wheel_joint', 'right_wheel_joint')


def ideal_torque_source() -> dict[str, float]:
    """Torque actuator without saturation and without a drivetrain inertia of its own."""
    params = {'effort_limit': math.inf}
    if 'reflected_inertia' in TorqueActuatorParams.numeric_names():
        params['reflected_inertia'] = 0.0
    return params


def simulation() -> Simulation:
    robot = models.create('diff_drive', mass=3.0, inertia=0.05, wheel_radius=0.05,
                          wheel_separation=0.3, cog_offset=0.0, wheel_inertia=1e-3,
                          viscous_friction=5e-3, coulomb_friction=0.0, rolling_resistance=0.0,
                          friction_smoothing=0.05, actuator='torque',
                          torque=ideal_torque_source())
    return Simulation(robot, JOINTS, 1e-3, command_timeout=100.0)


def test_parse_command_in_order_and_by_name():
    sim = simulation()
    np.testing.assert_array_equal(sim.parse_command([0.1, 0.2]), [0.1, 0.2])
    np.testing.assert_array_equal(
        sim.parse_command([0.7], names=['right_wheel_joint'], base=np.array([5.0, 6.0])),
        [5.0, 0.7])
    sim.hold(np.array([1.0, 2.0]))
    np.testing.assert_array_equal(sim.parse_command([0.3], names=['left_wheel_joint']),
                                  [0.3, 2.0])


@pytest.mark.parametrize('values, names, message', [
    ([0.1], (), 'command: 1 values, expected 2 (left_wheel_joint, right_wheel_joint)'),
    ([0.1, 0.2], ['left_wheel_joint'], 'command: 1 names but 2 values'),
    ([0.1], ['front_joint'], "command: unknown joint 'front_joint'; joints: left_wheel_joint, "
     'right_wheel_joint'),
    ([0.1, 0.2], ['left_wheel_joint', 'left_wheel_joint'],
     "command: joint 'left_wheel_joint' given twice"),
    ([math.nan], ['right_wheel_joint'], 'command[right_wheel_joint] = nan: not a finite number'),
    ([0.1, math.inf], (), 'command[right_wheel_joint] = inf: not a finite number'),
    (['fast', 0.2], (), "command[left_wheel_joint] = 'fast': not a number"),
    ([0.1, None], (), 'command[right_wheel_joint] = None: not a number'),
    ([True], ['left_wheel_joint'], 'command[left_wheel_joint] = True: not a number'),
])
def test_parse_command_rejections_name_the_field_and_the_value(values, names, message):
    with pytest.raises(CommandError) as err:
        simulation().parse_command(values, names)
    assert str(err.value) == message


def test_teleport_moves_truth_and_odometry_and_keeps_or_stops_the_motion():
    sim = simulation()
    sim.hold(np.array([0.05, 0.05]))
    for _ in range(300):
        sim.step()
    speed = sim.x[3]
    assert speed > 0.0
    sim.teleport(2.0, -1.0, 0.5, zero_velocity=False)
    assert sim.model.pose(sim.x) == (2.0, -1.0, 0.5)
    assert sim.odometry.pose() == (2.0, -1.0, 0.5)
    assert sim.x[3] == speed
    for _ in range(200):  # odometry goes on from the new pose and the current wheel angles
        sim.step()
    assert sim.odometry.pose() == pytest.approx(sim.model.pose(sim.x), abs=1e-9)
    sim.teleport(0.0, 0.0, -1.0, zero_velocity=True)
    assert sim.x[3] == 0.0 and sim.x[4] == 0.0
    assert sim.model.pose(sim.x) == (0.0, 0.0, -1.0)


def test_hold_saturates_counts_and_stamps():
    """Inputs beyond ±effort_limit are clipped and counted, cumulatively; a stamp is kept."""
    robot = models.create('diff_drive', actuator='torque',
                          torque={**ideal_torque_source(), 'effort_limit': 1.0})
    sim = Simulation(robot, JOINTS, 1e-3)
    assert sim.hold(np.array([-3.0, 0.5])) == 1
    np.testing.assert_array_equal(sim.command, [-1.0, 0.5])
    assert sim.hold(np.array([2.0, 2.0])) == 2
    np.testing.assert_array_equal(sim.command, [1.0, 1.0])
    assert sim.hold(np.array([0.2, -0.2]), stamp_ns=7_000_000) == 0
    assert sim.saturated_count == 3
    assert sim.command_time_ns == 7_000_000


@pytest.mark.parametrize('dt', [0.0, -1e-3, math.nan, math.inf])
def test_a_bad_step_is_refused(dt):
    with pytest.raises(ValueError, match=f'dt = {dt!r}: must be a finite number > 0'):
        Simulation(simulation().model, JOINTS, dt)


def test_odometry_twist_is_the_encoder_motion_per_second():
    """The robot rolls without slip: the odometry twist equals the true body twist."""
    sim = simulation()
    sim.hold(np.array([0.03, 0.06]))
    for _ in range(500):
        sim.step()
    vx, _, wz = sim.model.body_twist(sim.x)
    assert sim.odometry.twist == pytest.approx((vx, 0.0, wz), rel=2e-3, abs=1e-9)
