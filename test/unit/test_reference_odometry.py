# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Wheel-encoder odometry of every kind against the true pose on a path without slip.

The simulation integrates the dynamics; its odometry sees only the wheel (and steering) joint
angles. Where the model declares no slip (``wheel_slip`` is None) the two must agree to the
integration error; the slip model's odometry must over-read a spinning-up drive, as a real
robot's does. A balancing kind starts in a steady turn. A kind missing from ``PARAMS`` runs
with its defaults (the facts checked here do not depend on parameter values), so a new kind
is covered without editing this file.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import models
from mr_dynamics.actuators import TorqueActuatorParams
from mr_dynamics.models.base import wrap_angle
from mr_dynamics.simulation import Simulation

DT = 1e-3
START = (1.0, -0.5, 0.7)


def ideal_torque_source() -> dict[str, float]:
    """Torque actuator without saturation and without a drivetrain inertia of its own."""
    params = {'effort_limit': math.inf}
    if 'reflected_inertia' in TorqueActuatorParams.numeric_names():
        params['reflected_inertia'] = 0.0
    return params


TORQUE = {'actuator': 'torque', 'torque': ideal_torque_source()}
PARAMS = {
    'diff_drive': {
        'mass': 3.0, 'inertia': 0.05, 'wheel_radius': 0.05, 'wheel_separation': 0.3,
        'cog_offset': 0.02, 'wheel_inertia': 1e-3, 'viscous_friction': 5e-3,
        'coulomb_friction': 0.0, 'rolling_resistance': 0.0, 'friction_smoothing': 0.05,
        **TORQUE},
    'diff_drive_slip': {
        'mass': 3.0, 'inertia': 0.05, 'wheel_radius': 0.05, 'wheel_separation': 0.3,
        'cog_offset': 0.02, 'caster_offset': 0.2, 'wheel_inertia': 1e-3,
        'viscous_friction': 5e-3, 'rolling_resistance': 0.0, 'friction_coefficient': 0.8,
        'longitudinal_stiffness': 10.0, 'cornering_stiffness': 8.0,
        'slip_velocity_floor': 0.1, 'friction_smoothing': 0.01, **TORQUE},
    'car_like': {
        'mass': 2.6, 'inertia': 0.05, 'wheelbase': 0.3, 'cog_offset': 0.12,
        'wheel_radius': 0.045, 'wheel_inertia': 2e-4, 'front_cornering_stiffness': 80.0,
        'rear_cornering_stiffness': 80.0, 'friction_coefficient': 0.8,
        'rolling_resistance': 0.0, 'steering_time_constant': 0.05, 'steering_gain': 0.5,
        'max_steering_angle': 0.45, 'blend_speed_low': 5.0, 'blend_speed_high': 6.0,
        'friction_smoothing': 0.01, **TORQUE},
    'omni3': {
        'mass': 2.7, 'inertia': 0.045, 'wheel_radius': 0.035, 'robot_radius': 0.17,
        'wheel_angles': (0.0, 2.0, 4.0), 'wheel_inertia': 3e-4, 'viscous_friction': 1e-2,
        'friction_x': 0.0, 'friction_y': 0.0, 'friction_yaw': 0.0, **TORQUE},
    'mecanum4': {
        'mass': 7.5, 'inertia': 0.3, 'wheel_radius': 0.04, 'wheelbase': 0.44,
        'wheel_separation': 0.34, 'roller_angle': 0.7, 'wheel_inertia': 2.5e-4,
        'viscous_friction': 1e-2, 'friction_x': 0.0, 'friction_y': 0.0, 'friction_yaw': 0.0,
        **TORQUE},
    'unicycle': {
        'wheel_radius': 0.05, 'wheel_separation': 0.3, 'max_linear_velocity': math.inf,
        'max_angular_velocity': math.inf, 'mass': 3.0, 'inertia': 0.05},
    'one_wheel': {
        'wheel_radius': 0.2, 'wheel_mass': 1.6, 'wheel_diametral_inertia': 0.016,
        'wheel_axial_inertia': 0.032, 'carrier_mass': 0.9, 'carrier_roll_inertia': 2e-3,
        'carrier_pitch_inertia': 1.5e-3, 'carrier_yaw_inertia': 1.2e-3, 'rotor_mass': 0.4,
        'rotor_inertia': 9e-4, 'rotor_transverse_inertia': 4.5e-4, 'rolling_resistance': 0.0,
        'friction_smoothing': 0.05, 'drive_torque_limit': math.inf,
        'reaction_torque_limit': math.inf},
    'first_order': {
        'linear_time_constant': 0.1, 'linear_gain': 1.0, 'angular_time_constant': 0.08,
        'angular_gain': 1.0, 'wheel_radius': 0.05, 'wheel_separation': 0.3, 'mass': 3.0,
        'inertia': 0.05, 'linear_command_limit': math.inf, 'angular_command_limit': math.inf},
}
INPUTS = {
    'diff_drive': [0.03, 0.05], 'diff_drive_slip': [0.03, 0.05], 'car_like': [0.05, 0.4],
    'omni3': [0.02, -0.01, 0.005], 'mecanum4': [0.03, 0.01, 0.02, 0.005],
    'unicycle': [0.3, 0.5], 'first_order': [0.3, 0.5], 'one_wheel': [0.0, 0.0],
}
BALANCING_START = (3.0, 0.0, 0.5)
"""A balancing kind starts in this steady turn (vx [m/s], vy, wz [rad/s]), not at rest."""


def build(kind: str) -> models.Model:
    return models.create(kind, **PARAMS.get(kind, {}))


def constant_input(model: models.Model) -> np.ndarray:
    """The input of ``INPUTS``, or small distinct values inside the limits for a new kind."""
    if model.kind in INPUTS:
        return np.array(INPUTS[model.kind], dtype=float)
    low, high = model.input_limits()
    guess = 0.02 * (1.0 + 0.5 * np.arange(len(model.input_names)))
    return np.clip(guess, 0.5 * low, 0.5 * high)


def run(model: models.Model, seconds: float) -> Simulation:
    sim = Simulation(model, model.wheel_joint_names, DT, command_timeout=100.0,
                     initial_pose=START)
    if model.balancing:  # declared: it falls from rest
        sim.x = model.moving_state(BALANCING_START)
        sim.teleport(*START, zero_velocity=False)
    sim.hold(constant_input(model))
    for _ in range(int(round(seconds / DT))):
        assert sim.step(), sim.fault
    return sim


def travelled(model: models.Model, sim: Simulation) -> float:
    px, py, _ = model.pose(sim.x)
    return math.hypot(px - START[0], py - START[1])


def assert_odometry_is_the_truth(model: models.Model, sim: Simulation) -> None:
    px, py, yaw = model.pose(sim.x)
    ox, oy, oyaw = sim.odometry.pose()
    assert abs(wrap_angle(yaw - START[2])) > 0.05  # it turned as well
    assert math.hypot(ox - px, oy - py) < 1e-5 * max(1.0, travelled(model, sim))
    assert abs(wrap_angle(oyaw - yaw)) < 1e-6


def assert_odometry_over_reads(model: models.Model, sim: Simulation) -> None:
    ox, oy, _ = sim.odometry.pose()
    odometry_distance = math.hypot(ox - START[0], oy - START[1])
    true_distance = travelled(model, sim)
    assert true_distance < odometry_distance < 1.2 * true_distance


@pytest.mark.parametrize('kind', models.KINDS)
def test_odometry_against_the_true_pose(kind):
    """Exact where the model declares no slip; over-reading where the driven wheels slip."""
    model = build(kind)
    sim = run(model, 2.0)
    assert travelled(model, sim) > 0.05  # the robot really went somewhere
    if model.wheel_slip(sim.x) is None:
        assert_odometry_is_the_truth(model, sim)
    else:
        assert_odometry_over_reads(model, sim)


def test_car_ackermann_odometry_on_a_circle():
    """Steady steering ψ = k_s u: both the truth and the odometry turn at ds tan ψ / L."""
    model = build('car_like')
    sim = run(model, 2.5)
    steer = 0.5 * 0.4
    assert sim.x[6] == pytest.approx(steer, rel=1e-9)
    px, py, yaw = model.pose(sim.x)
    ox, oy, oyaw = sim.odometry.pose()
    assert abs(wrap_angle(yaw - START[2])) > 0.5  # a real turn, not a straight line
    assert (ox, oy) == pytest.approx((px, py), abs=1e-5)
    assert wrap_angle(oyaw - yaw) == pytest.approx(0.0, abs=1e-6)
    # The joint positions the odometry reads: rear wheel angle, then the steering angle.
    np.testing.assert_allclose(model.wheel_positions(sim.x), [sim.x[7], sim.x[6]])


def test_unicycle_odometry_and_truth_on_the_closed_form_arc():
    """Constant (v, ω) from START: a circle of radius v/ω (reference §8.7)."""
    model = build('unicycle')
    v, omega = INPUTS['unicycle']
    sim = run(model, 3.0)
    t = 3.0
    x0, y0, yaw0 = START
    expected = (x0 + v / omega * (math.sin(yaw0 + omega * t) - math.sin(yaw0)),
                y0 - v / omega * (math.cos(yaw0 + omega * t) - math.cos(yaw0)))
    assert model.pose(sim.x)[:2] == pytest.approx(expected, abs=1e-9)
    assert sim.odometry.pose()[:2] == pytest.approx(expected, abs=1e-9)
    assert sim.odometry.pose()[2] == pytest.approx(wrap_angle(yaw0 + omega * t), abs=1e-9)
