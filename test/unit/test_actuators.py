# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""DC motor actuator: stall torque, no-load speed, current dynamics, first-order equivalence."""

from __future__ import annotations

import numpy as np
import pytest

from mr_dynamics import integrators, models
from mr_dynamics.actuators import DCMotorParams
from mr_dynamics.models.first_order import from_dc_drive


def dc_drive(**motor):
    return models.create('diff_drive', actuator='dc_motor', motor=motor)


def test_stall_torque_at_rest():
    robot = dc_drive()
    torque = robot.wheel_torques(robot.default_state(), np.array([12.0, -6.0]))
    # η N K_t V / R_a = 0.8 · 30 · 0.02 · 12 / 2 = 2.88 N·m (reference §8.2).
    np.testing.assert_allclose(torque, [2.88, -1.44], rtol=1e-12)
    assert DCMotorParams().stall_torque() == pytest.approx(2.88)


def test_voltage_is_saturated_at_the_supply():
    robot = dc_drive()
    torque = robot.wheel_torques(robot.default_state(), np.array([40.0, -40.0]))
    np.testing.assert_allclose(torque, [2.88, -2.88], rtol=1e-12)
    np.testing.assert_allclose(robot.input_limits()[1], [12.0, 12.0])


@pytest.mark.parametrize('inductance', [0.0, 1e-3])
def test_no_load_speed(inductance):
    robot = models.create('diff_drive', actuator='dc_motor', viscous_friction=0.0,
                          motor={'viscous_damping': 0.0, 'armature_inductance': inductance})
    x = integrators.simulate(robot, robot.default_state(), [12.0, 12.0], 1e-4 if inductance
                             else 1e-3, 3.0)[1][-1]
    # ω_0 = V / (K_e N) = 12 / 0.6 = 20 rad/s at the wheel, 1.0 m/s (reference §8.2).
    np.testing.assert_allclose(robot.wheel_speeds(x), [20.0, 20.0], rtol=1e-6)
    assert DCMotorParams(viscous_damping=0.0).no_load_speed() == pytest.approx(20.0)


def test_current_states_settle_to_the_quasi_static_current():
    robot = dc_drive(armature_inductance=1e-3)
    assert robot.state_names[-2:] == ('current_left', 'current_right')
    u = np.array([6.0, 3.0])
    x = integrators.simulate(robot, robot.default_state(), u, 1e-4, 0.5)[1][-1]
    quasi = models.create('diff_drive', actuator='dc_motor')
    expected = quasi.motor_currents(x[:7], u)
    np.testing.assert_allclose(x[7:], expected, rtol=1e-3)


def test_rotor_inertia_is_reflected_through_the_gear():
    robot = dc_drive(rotor_inertia=2e-6, gear_ratio=20.0)
    assert robot.total_wheel_inertia == pytest.approx(3.75e-4 + 400 * 2e-6)


def test_first_order_model_is_exact_for_a_centred_dc_drive():
    drive = models.create('diff_drive', actuator='dc_motor', cog_offset=0.0)
    first = models.create('first_order', **from_dc_drive(drive).to_dict())
    volts_l, volts_r = 4.0, 9.0
    _, xd = integrators.simulate(drive, drive.default_state(), [volts_l, volts_r], 1e-3, 1.0)
    _, xf = integrators.simulate(first, first.default_state(),
                                 [(volts_r + volts_l) / 2, (volts_r - volts_l) / 2], 1e-3, 1.0)
    np.testing.assert_allclose(xf, xd, atol=1e-10)
    # Reference §8.6 defaults, η = 1: τ_v = 34 ms, K_v = 0.081, τ_ω = 27 ms, K_ω = 0.58.
    ideal = models.create('diff_drive', actuator='dc_motor', cog_offset=0.0,
                          wheel_inertia=3.75e-4, motor={'gear_efficiency': 1.0})
    params = from_dc_drive(ideal)
    assert params.linear_time_constant == pytest.approx(0.034, abs=1e-3)
    assert params.linear_gain == pytest.approx(0.081, abs=1e-3)
    assert params.angular_time_constant == pytest.approx(0.027, abs=1e-3)
    assert params.angular_gain == pytest.approx(0.58, abs=0.01)


def test_from_dc_drive_needs_a_dc_motor():
    with pytest.raises(ValueError, match='dc_motor'):
        from_dc_drive(models.create('diff_drive'))


WHEELED = [kind for kind in models.KINDS if models.create(kind).actuator_kind != 'none']


@pytest.mark.parametrize('kind', WHEELED)
def test_default_dc_motor_robot_has_the_torque_robots_wheel_inertia(kind):
    """The rotor is counted once: by whichever actuator drives the wheel."""
    torque, motor = models.create(kind), models.create(kind, actuator='dc_motor')
    assert motor.total_wheel_inertia == pytest.approx(torque.total_wheel_inertia, rel=1e-12)
    assert torque.total_wheel_inertia > torque.params.wheel_inertia  # the drivetrain is there


def test_readme_dc_motor_robot_has_the_reference_wheel_inertia():
    """Reference §2: I_0 = I_w + N² J_m = 3.75e-4 + 9e-4 (it was 71 % too high)."""
    robot = models.create('diff_drive', actuator='dc_motor', motor={'gear_ratio': 30.0})
    assert robot.total_wheel_inertia == pytest.approx(1.275e-3, rel=1e-12)


SWEEP = [(volts, speed) for volts in np.linspace(-12.0, 12.0, 25)
         for speed in np.linspace(-40.0, 40.0, 33)]


@pytest.mark.parametrize('inductance', [0.0, 1e-3])
def test_the_motor_is_passive_and_its_power_adds_up(inductance):
    """Over voltages and wheel speeds, regeneration included: loss >= 0, and
    supplied = loss + wheel power + d(½ L i²)/dt exactly."""
    robot = dc_drive(armature_inductance=inductance)
    motor = robot.actuator
    for volts, speed in SWEEP:
        current = [(volts - 0.6 * speed) / 2.0 + 0.3] if inductance else []
        supplied, lost = motor.power([volts], [speed], current)
        tau, di = motor.torques([volts], [speed], current)
        magnetic = inductance * current[0] * di[0] if inductance else 0.0
        assert lost >= 0.0
        assert supplied == pytest.approx(lost + tau[0] * speed + magnetic, abs=1e-12)


def test_a_lightly_regenerating_motor_returns_less_than_the_wheel_gives():
    motor = dc_drive().actuator
    volts, speed = 11.8, 20.0  # just below the 12 V back-EMF: the wheel drives the motor
    supplied, _ = motor.power([volts], [speed], [])
    (tau,), _ = motor.torques([volts], [speed], [])
    assert supplied < 0.0 and tau * speed < 0.0
    assert abs(supplied) < abs(tau * speed) * 0.8 ** 2 * (1 + 1e-9)  # η on the way back


def test_voltages_for_torques_invert_the_motor_both_ways():
    motor = dc_drive().actuator
    checked = 0
    for speed in (-20.0, -3.0, 0.0, 5.0, 20.0):
        for tau in (-2.0, -0.1, 0.0, 0.1, 2.0):
            volts = motor.inputs_for_torques([tau], [speed])
            if abs(volts[0]) <= 12.0:  # within the supply, where the inverse is exact
                checked += 1
                assert motor.torques(volts, [speed], [])[0][0] == pytest.approx(tau, abs=1e-12)
    assert checked >= 15


def test_velocity_feedforward_is_the_back_emf():
    assert dc_drive().velocity_feedforward() == pytest.approx(0.02 * 30.0)
    assert models.create('diff_drive').velocity_feedforward() == 0.0


def test_a_motor_that_would_create_energy_is_rejected():
    with pytest.raises(ValueError, match='diff_drive.motor.back_emf_constant = 0.01: must be'):
        dc_drive(back_emf_constant=0.01)
