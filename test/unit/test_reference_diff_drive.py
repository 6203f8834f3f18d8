# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""diff_drive against the equations of models_reference.md §2 and §8.2, written out here.

Every expected number is computed in this file from the reference's own symbols (m, I_G, I_Q, b,
a, r, I_0, β, N, K_t, K_e, R_a, η, J_m); nothing is read from the model but ``f``, ``energy``,
``power``, ``wheel_speeds``, ``wheel_torques`` and the integrated states. Every parameter is given
explicitly, so changing a default cannot change what these tests check.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import integrators, models
from mr_dynamics.actuators import TorqueActuatorParams
from mr_dynamics.models import first_order

G = 9.81
M, I_G, R, A, B, I_0, BETA = 3.2, 0.071, 0.06, 0.16, 0.04, 2.0e-3, 8.0e-3
RNG = np.random.default_rng(15)


def ideal_torque_source() -> dict[str, float]:
    """Torque actuator without saturation and without a drivetrain inertia of its own."""
    params = {'effort_limit': math.inf}
    if 'reflected_inertia' in TorqueActuatorParams.numeric_names():
        params['reflected_inertia'] = 0.0
    return params


def torque_drive(cog_offset: float = B, viscous: float = BETA, coulomb: float = 0.0,
                 rolling: float = 0.0, smoothing: float = 0.05) -> models.Model:
    """diff_drive with torque inputs and every parameter given."""
    return models.create(
        'diff_drive', mass=M, inertia=I_G, wheel_radius=R, wheel_separation=2 * A,
        cog_offset=cog_offset, wheel_inertia=I_0, viscous_friction=viscous,
        coulomb_friction=coulomb, rolling_resistance=rolling, friction_smoothing=smoothing,
        actuator='torque', torque=ideal_torque_source())


# Motor symbols (reference §8.2), with b_m = 0 so that only η, N, K_t, K_e, R_a matter.
R_A, K_T, K_E, N_GEAR, ETA, J_M, V_MAX = 2.5, 0.021, 0.021, 25.0, 0.8, 2.0e-6, 12.0


def motor_drive(cog_offset: float = 0.0, inductance: float = 0.0, efficiency: float = ETA,
                viscous: float = BETA) -> models.Model:
    """diff_drive with quasi-static (or inductive) DC motors, every parameter given."""
    motor = {'armature_resistance': R_A, 'armature_inductance': inductance,
             'torque_constant': K_T, 'back_emf_constant': K_E, 'rotor_inertia': J_M,
             'viscous_damping': 0.0, 'gear_ratio': N_GEAR, 'gear_efficiency': efficiency,
             'voltage_limit': V_MAX}
    return models.create(
        'diff_drive', mass=M, inertia=I_G, wheel_radius=R, wheel_separation=2 * A,
        cog_offset=cog_offset, wheel_inertia=I_0, viscous_friction=viscous,
        coulomb_friction=0.0, rolling_resistance=0.0, friction_smoothing=0.05,
        actuator='dc_motor', motor=motor)


def state(v: float, omega: float, yaw: float = 0.3) -> np.ndarray:
    """diff_drive state [x, y, yaw, v, omega, θ_l, θ_r] at the given velocities."""
    return np.array([0.4, -0.2, yaw, v, omega, 1.0, -2.0])


def reference_accelerations(v: float, omega: float, tau_l: float, tau_r: float,
                            b: float = B) -> tuple[float, float]:
    """(dv/dt, dω/dt) of reference §2's body-velocity form, β per wheel, no Coulomb."""
    i_q = I_G + M * b * b
    v_dot = ((tau_r + tau_l) / R + M * b * omega ** 2 - 2 * BETA / R ** 2 * v) / \
        (M + 2 * I_0 / R ** 2)
    w_dot = (A * (tau_r - tau_l) / R - M * b * v * omega - 2 * A ** 2 * BETA / R ** 2 * omega) / \
        (i_q + 2 * A ** 2 * I_0 / R ** 2)
    return v_dot, w_dot


def reference_energy(v: float, omega: float, b: float = B, wheel_inertia: float = I_0) -> float:
    """K = ½ m |v_G|² + ½ I_G ω² + ½ I_0 (ω_l² + ω_r²), v_G = (v, b ω) (reference §2)."""
    w_l, w_r = (v - A * omega) / R, (v + A * omega) / R
    return 0.5 * M * (v ** 2 + (b * omega) ** 2) + 0.5 * I_G * omega ** 2 + \
        0.5 * wheel_inertia * (w_l ** 2 + w_r ** 2)


def test_acceleration_from_rest_uses_the_effective_mass_and_inertia_about_the_axle():
    tau_l, tau_r = 0.05, 0.11
    dx = torque_drive().f(state(0.0, 0.0), np.array([tau_l, tau_r]))
    assert dx[3] == pytest.approx((tau_l + tau_r) / (R * (M + 2 * I_0 / R ** 2)), rel=1e-12)
    i_q = I_G + M * B ** 2
    assert dx[4] == pytest.approx(A * (tau_r - tau_l) / (R * (i_q + 2 * A ** 2 * I_0 / R ** 2)),
                                  rel=1e-12)


@pytest.mark.parametrize('b', [0.0, B, -0.03])
def test_accelerations_at_random_states_follow_the_reference_form(b):
    robot = torque_drive(cog_offset=b)
    for _ in range(10):
        v, omega, tau_l, tau_r = RNG.normal(size=4)
        yaw = RNG.uniform(-math.pi, math.pi)
        dx = robot.f(state(v, omega, yaw), np.array([tau_l, tau_r]))
        v_dot, w_dot = reference_accelerations(v, omega, tau_l, tau_r, b)
        expected = [v * math.cos(yaw), v * math.sin(yaw), omega, v_dot, w_dot,
                    (v - A * omega) / R, (v + A * omega) / R]
        np.testing.assert_allclose(dx, expected, rtol=1e-12, atol=1e-12)


def test_cog_offset_creep_from_opposite_torques():
    """Reference §2 test 4: τ_r = -τ_l, v = 0, β = 0: dv/dt = m b ω² / (m + 2 I_0/r²)."""
    omega = 2.5
    dx = torque_drive(viscous=0.0).f(state(0.0, omega), np.array([-0.07, 0.07]))
    assert dx[3] == pytest.approx(M * B * omega ** 2 / (M + 2 * I_0 / R ** 2), rel=1e-12)
    # Holding v = 0 needs τ_r + τ_l = -r m b ω².
    hold = -R * M * B * omega ** 2
    dx = torque_drive(viscous=0.0).f(state(0.0, omega), np.array([hold / 2, hold / 2]))
    assert dx[3] == pytest.approx(0.0, abs=1e-12)


def test_coulomb_and_rolling_friction_per_wheel():
    """Per wheel τ_f = β ω_i + (τ_c + r C_rr m g / 2) tanh(ω_i / ε)."""
    tau_c, c_rr, eps = 0.02, 0.03, 0.05
    robot = torque_drive(coulomb=tau_c, rolling=c_rr, smoothing=eps)
    v, omega, tau_l, tau_r = 0.3, 0.8, 0.04, 0.09
    w_l, w_r = (v - A * omega) / R, (v + A * omega) / R
    stick = tau_c + R * c_rr * M * G / 2
    net_l = tau_l - BETA * w_l - stick * math.tanh(w_l / eps)
    net_r = tau_r - BETA * w_r - stick * math.tanh(w_r / eps)
    i_q = I_G + M * B ** 2
    dx = robot.f(state(v, omega), np.array([tau_l, tau_r]))
    assert dx[3] == pytest.approx(((net_l + net_r) / R + M * B * omega ** 2)
                                  / (M + 2 * I_0 / R ** 2), rel=1e-12)
    assert dx[4] == pytest.approx((A * (net_r - net_l) / R - M * B * v * omega)
                                  / (i_q + 2 * A ** 2 * I_0 / R ** 2), rel=1e-12)


def test_rolling_resistance_scales_with_the_weight():
    """Doubling C_rr doubles the rolling torque r C_rr m g / 2 per wheel, at any speed."""
    low, high = (torque_drive(viscous=0.0, rolling=c) for c in (0.02, 0.04))
    x, u = state(0.5, 0.0), np.zeros(2)
    drag_low = -low.f(x, u)[3] * (M + 2 * I_0 / R ** 2)
    drag_high = -high.f(x, u)[3] * (M + 2 * I_0 / R ** 2)
    w = 0.5 / R
    assert drag_low == pytest.approx(2 * 0.02 * M * G / 2 * math.tanh(w / 0.05), rel=1e-12)
    assert drag_high == pytest.approx(2 * drag_low, rel=1e-12)


def test_energy_is_the_reference_kinetic_energy():
    robot = torque_drive()
    for v, omega in ((0.4, 0.0), (0.0, 1.3), (-0.7, 2.1)):
        assert robot.energy(state(v, omega)) == pytest.approx(reference_energy(v, omega),
                                                              rel=1e-12)


@pytest.mark.parametrize('b', [0.0, B])
def test_power_balance_against_the_reference_energy(b):
    """dE/dt from f (E written here) equals Σ τ_i ω_i minus Σ τ_f,i ω_i (friction written here)."""
    tau_c, c_rr, eps = 0.01, 0.02, 0.05
    robot = torque_drive(cog_offset=b, coulomb=tau_c, rolling=c_rr, smoothing=eps)
    stick = tau_c + R * c_rr * M * G / 2
    for _ in range(10):
        v, omega, tau_l, tau_r = RNG.normal(size=4)
        dx = robot.f(state(v, omega), np.array([tau_l, tau_r]))
        h = 1e-6
        de_dv = (reference_energy(v + h, omega, b) - reference_energy(v - h, omega, b)) / (2 * h)
        de_dw = (reference_energy(v, omega + h, b) - reference_energy(v, omega - h, b)) / (2 * h)
        de_dt = de_dv * dx[3] + de_dw * dx[4]
        wheels = ((v - A * omega) / R, (v + A * omega) / R)
        supplied = tau_l * wheels[0] + tau_r * wheels[1]
        lost = sum(BETA * w * w + stick * math.tanh(w / eps) * w for w in wheels)
        assert de_dt == pytest.approx(supplied - lost, rel=1e-7, abs=1e-9)
        assert robot.power(state(v, omega), np.array([tau_l, tau_r])) == \
            pytest.approx((supplied, lost), rel=1e-12, abs=1e-15)


def test_wheel_rate_form_of_the_reference():
    """M ω̇_w + c_b (ω_r - ω_l) [[0, 1], [-1, 0]] ω_w + β ω_w = τ, wheel order (right, left)."""
    i_q = I_G + M * B ** 2
    m1 = M * R ** 2 / 4 + i_q * R ** 2 / (4 * A ** 2) + I_0
    m2 = M * R ** 2 / 4 - i_q * R ** 2 / (4 * A ** 2)
    c_b = M * B * R ** 3 / (4 * A ** 2)
    robot = torque_drive()
    for _ in range(5):
        v, omega, tau_l, tau_r = RNG.normal(size=4)
        dx = robot.f(state(v, omega), np.array([tau_l, tau_r]))
        w = np.array([(v + A * omega) / R, (v - A * omega) / R])
        w_dot = np.array([(dx[3] + A * dx[4]) / R, (dx[3] - A * dx[4]) / R])
        coriolis = c_b * (w[0] - w[1]) * np.array([w[1], -w[0]])
        lhs = np.array([[m1, m2], [m2, m1]]) @ w_dot + coriolis + BETA * w
        np.testing.assert_allclose(lhs, [tau_r, tau_l], rtol=1e-10, atol=1e-12)


def test_wheel_speeds_and_forward_kinematics_are_the_rolling_constraint():
    robot = torque_drive()
    v, omega = 0.35, -1.2
    np.testing.assert_allclose(robot.wheel_speeds(state(v, omega)),
                               [(v - A * omega) / R, (v + A * omega) / R], rtol=1e-14)
    vx, vy, wz = robot.forward_kinematics([(v - A * omega) / R, (v + A * omega) / R])
    assert (vx, vy, wz) == pytest.approx((v, 0.0, omega), rel=1e-13)
    np.testing.assert_allclose(robot.inverse_kinematics((v, 0.0, omega)),
                               [(v - A * omega) / R, (v + A * omega) / R], rtol=1e-14)


# --- DC motors -------------------------------------------------------------------------------
def test_dc_motor_stall_torque_and_saturated_supply():
    """At rest τ = η N K_t V / R_a per wheel; |V| beyond the supply acts as the supply."""
    robot = motor_drive()
    x = robot.default_state()
    stall = ETA * N_GEAR * K_T * 6.0 / R_A
    np.testing.assert_allclose(robot.wheel_torques(x, np.array([6.0, -6.0])), [stall, -stall],
                               rtol=1e-12)
    full = ETA * N_GEAR * K_T * V_MAX / R_A
    np.testing.assert_allclose(robot.wheel_torques(x, np.array([40.0, -40.0])), [full, -full],
                               rtol=1e-12)


def test_dc_motor_no_load_speed_gives_zero_torque():
    """At ω_w = V / (K_e N) (b_m = 0) the back-EMF cancels the supply: no torque."""
    robot = motor_drive()
    volts = 9.0
    w0 = volts / (K_E * N_GEAR)
    x = state(R * w0, 0.0)
    np.testing.assert_allclose(robot.wheel_torques(x, np.array([volts, volts])), [0.0, 0.0],
                               atol=1e-12)
    half = robot.wheel_torques(state(R * w0 / 2, 0.0), np.array([volts, volts]))
    np.testing.assert_allclose(half, ETA * N_GEAR * K_T * volts / (2 * R_A), rtol=1e-12)


def test_motor_stall_torque_and_no_load_speed_helpers():
    """τ_stall = η N K_t V / R_a; unloaded η N K_t (V - K_e N ω)/R_a = N² b_m ω at ω_0."""
    b_m = 4e-6
    motor = models.create('diff_drive', actuator='dc_motor', motor={
        'armature_resistance': R_A, 'torque_constant': K_T, 'back_emf_constant': K_E,
        'viscous_damping': b_m, 'gear_ratio': N_GEAR, 'gear_efficiency': ETA,
        'voltage_limit': V_MAX}).params.motor
    assert motor.stall_torque(6.0) == pytest.approx(ETA * N_GEAR * K_T * 6.0 / R_A, rel=1e-14)
    assert motor.stall_torque() == pytest.approx(ETA * N_GEAR * K_T * V_MAX / R_A, rel=1e-14)
    drive = ETA * N_GEAR * K_T / R_A
    w0 = drive * 6.0 / (drive * K_E * N_GEAR + N_GEAR ** 2 * b_m)
    assert motor.no_load_speed(6.0) == pytest.approx(w0, rel=1e-14)
    assert w0 < 6.0 / (K_E * N_GEAR)  # damping lowers it below V / (K_e N)
    assert motor.no_load_speed() == pytest.approx(w0 * V_MAX / 6.0, rel=1e-14)


def test_dc_motor_rotor_inertia_is_reflected_onto_the_wheels():
    """From rest: dv/dt = 2 τ_stall / (r (m + 2 (I_0 + N² J_m) / r²))."""
    volts = 5.0
    dx = motor_drive().f(np.zeros(7), np.array([volts, volts]))
    stall = ETA * N_GEAR * K_T * volts / R_A
    i_wheel = I_0 + N_GEAR ** 2 * J_M
    assert dx[3] == pytest.approx(2 * stall / (R * (M + 2 * i_wheel / R ** 2)), rel=1e-12)


def test_dc_motor_steady_speed():
    """Steady straight line: η N K_t (V - K_e N ω)/R_a = β ω per wheel."""
    volts = 4.0
    robot = motor_drive()
    _, X = integrators.simulate(robot, robot.default_state(), np.array([volts, volts]),
                                dt=1e-3, t_end=1.5)
    drive = ETA * N_GEAR * K_T / R_A
    w_ss = drive * volts / (drive * K_E * N_GEAR + BETA)
    assert X[-1, 3] == pytest.approx(R * w_ss, rel=1e-6)
    assert X[-1, 4] == pytest.approx(0.0, abs=1e-12)


def test_dc_motor_power_balance_with_inductance():
    """η = 1, b_m = 0: dE/dt = Σ (V i - R_a i²) - β Σ ω², E = K + ½ L Σ i² (written here)."""
    inductance = 2e-3
    robot = motor_drive(cog_offset=B, inductance=inductance, efficiency=1.0)
    for _ in range(10):
        v, omega = RNG.normal(size=2)
        currents = RNG.normal(size=2)
        volts = RNG.uniform(-10, 10, size=2)
        x = np.concatenate([state(v, omega), currents])
        dx = robot.f(x, volts)
        h = 1e-6
        i_wheel = I_0 + N_GEAR ** 2 * J_M
        de_dv = (reference_energy(v + h, omega, B, i_wheel)
                 - reference_energy(v - h, omega, B, i_wheel)) / (2 * h)
        de_dw = (reference_energy(v, omega + h, B, i_wheel)
                 - reference_energy(v, omega - h, B, i_wheel)) / (2 * h)
        de_dt = de_dv * dx[3] + de_dw * dx[4] + inductance * float(currents @ dx[7:9])
        wheels = np.array([(v - A * omega) / R, (v + A * omega) / R])
        expected = float(volts @ currents - R_A * currents @ currents - BETA * wheels @ wheels)
        assert de_dt == pytest.approx(expected, rel=1e-6, abs=1e-8)
        assert robot.energy(x) == pytest.approx(
            reference_energy(v, omega, B, i_wheel) + 0.5 * inductance * currents @ currents,
            rel=1e-12)


def test_dc_motor_current_follows_the_armature_equation():
    """L di/dt = V - R_a i - K_e N ω_w."""
    inductance = 1e-3
    robot = motor_drive(inductance=inductance)
    v, omega, currents, volts = 0.3, 0.5, np.array([0.4, -0.2]), np.array([3.0, -2.0])
    dx = robot.f(np.concatenate([state(v, omega), currents]), volts)
    wheels = np.array([(v - A * omega) / R, (v + A * omega) / R])
    np.testing.assert_allclose(dx[7:9], (volts - R_A * currents - K_E * N_GEAR * wheels)
                               / inductance, rtol=1e-12)


def test_first_order_equivalent_of_a_dc_drive():
    """Reference §8.6: τ_v = m_v r²/(2 b_e), K_v = η N K_t r/(R_a b_e), τ_ω, K_ω likewise."""
    robot = motor_drive()
    b_e = ETA * N_GEAR ** 2 * K_T * K_E / R_A + BETA
    i_wheel = I_0 + N_GEAR ** 2 * J_M
    m_v = M + 2 * i_wheel / R ** 2
    i_w = I_G + 2 * A ** 2 * i_wheel / R ** 2
    p = first_order.from_dc_drive(robot)
    assert p.linear_time_constant == pytest.approx(m_v * R ** 2 / (2 * b_e), rel=1e-12)
    assert p.linear_gain == pytest.approx(ETA * N_GEAR * K_T * R / (R_A * b_e), rel=1e-12)
    assert p.angular_time_constant == pytest.approx(i_w * R ** 2 / (2 * A ** 2 * b_e), rel=1e-12)
    assert p.angular_gain == pytest.approx(ETA * N_GEAR * K_T * R / (A * R_A * b_e), rel=1e-12)
    assert (p.wheel_radius, p.wheel_separation) == (R, 2 * A)
    assert (p.mass, p.inertia) == pytest.approx((m_v, i_w), rel=1e-12)
    assert (p.linear_command_limit, p.angular_command_limit) == (V_MAX, V_MAX)
    # The drive's own step response has that time constant and gain.
    u_v, u_w = 3.0, 0.5
    tau_v = m_v * R ** 2 / (2 * b_e)
    t, X = integrators.simulate(robot, robot.default_state(), np.array([u_v - u_w, u_v + u_w]),
                                dt=1e-4, t_end=tau_v)
    k_v = ETA * N_GEAR * K_T * R / (R_A * b_e)
    assert X[-1, 3] == pytest.approx(k_v * u_v * (1 - math.exp(-t[-1] / tau_v)), rel=1e-9)


def test_inductive_motor_outputs_read_the_current_states():
    """With L_a > 0 the currents are states: i read back, τ = η N K_t i (motors driving)."""
    robot = motor_drive(inductance=1e-3)
    x = np.concatenate([state(0.2, 0.5), [0.8, 0.3]])  # both wheels turn forward
    volts = np.array([3.0, 4.0])
    np.testing.assert_allclose(robot.motor_currents(x, volts), [0.8, 0.3])
    np.testing.assert_allclose(robot.wheel_torques(x, volts),
                               [ETA * N_GEAR * K_T * 0.8, ETA * N_GEAR * K_T * 0.3], rtol=1e-12)


def test_moving_state_with_steady_currents():
    """moving_state(twist, V): wheels roll at the twist, i = (V - K_e N ω_w) / R_a."""
    robot = motor_drive(inductance=1e-3)
    volts = np.array([3.0, 5.0])
    x = robot.moving_state((0.4, 0.0, 0.6), volts)
    wheels = np.array([(0.4 - A * 0.6) / R, (0.4 + A * 0.6) / R])
    np.testing.assert_allclose(x[3:5], [0.4, 0.6])
    np.testing.assert_allclose(x[7:9], (volts - K_E * N_GEAR * wheels) / R_A, rtol=1e-12)
    np.testing.assert_allclose(robot.f(x, volts)[7:9], 0.0, atol=1e-9)


def test_representation_and_3d_twist():
    robot = torque_drive()
    assert repr(robot).startswith('DiffDrive(DiffDriveParams(') and 'mass=3.2,' in repr(robot)
    assert robot.body_twist3d(state(0.4, -0.7)) == ((0.4, 0.0, 0.0), (0.0, 0.0, -0.7))
