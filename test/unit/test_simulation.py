# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The ROS-free simulation core: held commands, timeout, servo, faults, encoder odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import models
from mr_dynamics.odometry import EncoderOdometry
from mr_dynamics.simulation import CommandError, Simulation

JOINTS = ('left_wheel_joint', 'right_wheel_joint')


def make(kind='diff_drive', **kwargs):
    params = kwargs.pop('params', {})
    return Simulation(models.create(kind, **params), JOINTS, 1e-3, **kwargs)


def test_sim_time_is_steps_times_dt():
    sim = make()
    for _ in range(1234):
        sim.step()
    assert sim.time_ns == 1_234_000_000


def test_command_timeout_drops_to_zero_input():
    sim = make(command_timeout=0.1)
    sim.hold(np.array([0.2, 0.2]))
    for _ in range(100):
        sim.step()
    assert sim.applied_input().tolist() == [0.2, 0.2]
    sim.step()
    assert sim.applied_input().tolist() == [0.0, 0.0]


def test_parse_command_by_name_order_and_errors():
    sim = make()
    sim.hold(np.array([0.1, 0.2]))
    assert sim.parse_command([0.5], ['right_wheel_joint']).tolist() == [0.1, 0.5]
    with pytest.raises(CommandError, match=r"unknown joint 'middle'"):
        sim.parse_command([0.5], ['middle'])
    with pytest.raises(CommandError, match=r'\[left_wheel_joint\] = nan'):
        sim.parse_command([math.nan, 0.0])
    with pytest.raises(CommandError, match='1 values, expected 2'):
        sim.parse_command([0.0])
    with pytest.raises(CommandError, match='given twice'):
        sim.parse_command([0.0, 1.0], JOINTS[:1] * 2)


def test_saturation_is_counted():
    sim = make(params={'torque': {'effort_limit': 1.0}})
    assert sim.hold(np.array([3.0, 0.5])) == 1
    assert sim.command.tolist() == [1.0, 0.5] and sim.saturated_count == 1


@pytest.mark.parametrize('params', [{}, {'actuator': 'dc_motor'}])
def test_velocity_servo_reaches_the_target(params):
    sim = make(params=params, velocity_servo_gain=1.0 if not params else 20.0,
               command_timeout=10.0)
    sim.hold_velocity(np.array([6.0, 8.0]))
    for _ in range(3000):
        sim.step()
    np.testing.assert_allclose(sim.model.wheel_speeds(sim.x), [6.0, 8.0], rtol=0.02)


def test_velocity_commands_need_a_servo():
    with pytest.raises(CommandError, match='velocity_servo_gain'):
        make().hold_velocity(np.array([1.0, 1.0]))


def test_non_finite_state_faults_and_reset_recovers():
    sim = make('first_order', params={'linear_time_constant': 1e-5}, command_timeout=10.0)
    sim.hold(np.array([1.0, 0.0]))
    ok = [sim.step() for _ in range(3000)]
    assert not all(ok) and 'non-finite' in sim.fault and 'v' in sim.fault
    assert np.all(np.isfinite(sim.x))
    sim.reset()
    assert sim.step() and not sim.fault


def test_teleport_resets_odometry_to_the_new_pose():
    sim = make(command_timeout=10.0)
    sim.hold(np.array([0.2, 0.2]))
    for _ in range(200):
        sim.step()
    sim.teleport(1.0, 2.0, 0.5, zero_velocity=True)
    assert sim.odometry.pose() == (1.0, 2.0, 0.5)
    assert sim.model.body_twist(sim.x)[0] == 0.0


@pytest.mark.parametrize('v, omega', [(0.4, 0.0), (0.3, 1.2), (-0.2, -2.0)])
def test_encoder_odometry_is_exact_on_arcs(v, omega):
    robot = models.create('unicycle')
    sim = Simulation(robot, JOINTS, 1e-3, command_timeout=10.0)
    sim.hold(np.array([v, omega]))
    for _ in range(2000):
        sim.step()
    assert sim.odometry.pose() == pytest.approx(robot.pose(sim.x), abs=1e-9)


def test_odometry_from_coarse_readings_matches_the_arc():
    robot = models.create('unicycle')
    odom = EncoderOdometry(robot, [0.0, 0.0])
    r, a, v, w = 0.05, 0.14, 0.5, 1.0
    for k in range(1, 11):  # ten 0.1 s readings of a constant arc
        t = 0.1 * k
        odom.update(np.array([(v - a * w) * t / r, (v + a * w) * t / r]))
    assert odom.pose() == pytest.approx((math.sin(1.0) * v / w, (1 - math.cos(1.0)) * v / w,
                                         1.0), abs=1e-12)
