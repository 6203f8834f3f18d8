# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""omni3 and mecanum4 against models_reference.md §5 and §6, the equations written out here.

omni3: Watanabe's world-frame form (3.77) with a1, a2, a3, b1, b2 (k = 1), the inverse
kinematics rows and the steady wheel speeds u_i / c. mecanum4: the body-frame equations with
k = l_x + l_y, the Jacobian of Example 3.4 and its inverse, the strafe steady state. Every
parameter is given explicitly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import integrators, models
from mr_dynamics.actuators import TorqueActuatorParams

RNG = np.random.default_rng(5)
SQRT3 = math.sqrt(3.0)


def ideal_torque_source() -> dict[str, float]:
    """Torque actuator without saturation and without a drivetrain inertia of its own."""
    params = {'effort_limit': math.inf}
    if 'reflected_inertia' in TorqueActuatorParams.numeric_names():
        params['reflected_inertia'] = 0.0
    return params


# --- omni3 (§5) ------------------------------------------------------------------------------
M3, I_V, R3, D3, I_W3, C3 = 2.7, 0.045, 0.035, 0.17, 3e-4, 0.012
THETA = (0.0, 2 * math.pi / 3, 4 * math.pi / 3)


def omni(friction: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> models.Model:
    return models.create(
        'omni3', mass=M3, inertia=I_V, wheel_radius=R3, robot_radius=D3, wheel_angles=THETA,
        wheel_inertia=I_W3, viscous_friction=C3, friction_x=friction[0],
        friction_y=friction[1], friction_yaw=friction[2], actuator='torque',
        torque=ideal_torque_source())


def omni_state(yaw: float, vx: float, vy: float, omega: float) -> np.ndarray:
    return np.array([0.1, 0.2, yaw, vx, vy, omega, 0.0, 0.0, 0.0])


def omni_wheel_rates(vx: float, vy: float, omega: float) -> np.ndarray:
    """Reference §5 inverse kinematics: rows [0, 1, D], [-√3/2, -1/2, D], [√3/2, -1/2, D]."""
    return np.array([vy + D3 * omega, -SQRT3 / 2 * vx - vy / 2 + D3 * omega,
                     SQRT3 / 2 * vx - vy / 2 + D3 * omega]) / R3


def test_omni3_inverse_and_forward_kinematics():
    robot = omni()
    twist = (0.3, -0.2, 0.9)
    np.testing.assert_allclose(robot.inverse_kinematics(twist), omni_wheel_rates(*twist),
                               rtol=1e-12)
    assert robot.forward_kinematics(omni_wheel_rates(*twist)) == pytest.approx(twist, rel=1e-12)
    x = omni_state(0.4, *twist)
    np.testing.assert_allclose(robot.wheel_speeds(x), omni_wheel_rates(*twist), rtol=1e-12)


def test_omni3_follows_watanabes_world_frame_form():
    """Ẍ = -a1 Ẋ - a2 φ̇ Ẏ + 2 b1 Σ -sin(φ+θ_i) u_i, Ÿ likewise, φ̈ = -a3 φ̇ + b2 Σ u_i."""
    a1 = 3 * C3 / (3 * I_W3 + 2 * M3 * R3 ** 2)
    a2 = 3 * I_W3 / (3 * I_W3 + 2 * M3 * R3 ** 2)
    a3 = 3 * C3 * D3 ** 2 / (3 * I_W3 * D3 ** 2 + I_V * R3 ** 2)
    b1 = R3 / (3 * I_W3 + 2 * M3 * R3 ** 2)
    b2 = R3 * D3 / (3 * I_W3 * D3 ** 2 + I_V * R3 ** 2)
    robot = omni()
    for _ in range(10):
        yaw = RNG.uniform(-math.pi, math.pi)
        vx, vy, omega = RNG.normal(size=3)
        u = RNG.normal(size=3)
        dx = robot.f(omni_state(yaw, vx, vy, omega), u)
        c, s = math.cos(yaw), math.sin(yaw)
        x_dot, y_dot = vx * c - vy * s, vx * s + vy * c
        assert dx[0] == pytest.approx(x_dot, rel=1e-12, abs=1e-14)
        assert dx[1] == pytest.approx(y_dot, rel=1e-12, abs=1e-14)
        # World accelerations from the body-frame derivative of f.
        x_ddot = dx[3] * c - dx[4] * s - omega * y_dot
        y_ddot = dx[3] * s + dx[4] * c + omega * x_dot
        angles = yaw + np.array(THETA)
        assert x_ddot == pytest.approx(-a1 * x_dot - a2 * omega * y_dot
                                       + 2 * b1 * float(-np.sin(angles) @ u), rel=1e-10)
        assert y_ddot == pytest.approx(-a1 * y_dot + a2 * omega * x_dot
                                       + 2 * b1 * float(np.cos(angles) @ u), rel=1e-10)
        assert dx[5] == pytest.approx(-a3 * omega + b2 * u.sum(), rel=1e-10)
        np.testing.assert_allclose(dx[6:9], omni_wheel_rates(vx, vy, omega), rtol=1e-12)


def test_omni3_steady_translation_has_wheel_speeds_u_over_c():
    """Σ u_i = 0: the robot translates and each wheel settles at u_i / c."""
    robot = omni()
    u = np.array([0.02, -0.005, -0.015])
    _, X = integrators.simulate(robot, robot.default_state(), u, dt=2e-3, t_end=3.0)
    np.testing.assert_allclose(robot.wheel_speeds(X[-1]), u / C3, rtol=1e-6)
    assert X[-1, 5] == pytest.approx(0.0, abs=1e-12)


def test_omni3_steady_rotation_rate():
    """Equal torques u: ω = r u / (c D), no translation."""
    robot = omni()
    u = 0.004
    _, X = integrators.simulate(robot, robot.default_state(), np.full(3, u), dt=2e-3, t_end=3.0)
    assert X[-1, 5] == pytest.approx(R3 * u / (C3 * D3), rel=1e-6)
    np.testing.assert_allclose(X[-1, 3:5], 0.0, atol=1e-12)


def test_omni3_power_balance_against_the_reference_energy():
    """K = ½ m (vx² + vy²) + ½ I_v ω² + ½ I_w Σ ω_i²; dK/dt = τ·ω_w - c|ω_w|² - body drag."""
    drag = (0.4, 0.6, 0.01)
    robot = omni(drag)
    for _ in range(10):
        nu = RNG.normal(size=3)
        u = RNG.normal(size=3)
        dx = robot.f(omni_state(0.7, *nu), u)
        w = omni_wheel_rates(*nu)
        w_dot = omni_wheel_rates(*dx[3:6])
        dk = M3 * (nu[0] * dx[3] + nu[1] * dx[4]) + I_V * nu[2] * dx[5] + I_W3 * w @ w_dot
        lost = C3 * w @ w + drag[0] * nu[0] ** 2 + drag[1] * nu[1] ** 2 + drag[2] * nu[2] ** 2
        assert dk == pytest.approx(u @ w - lost, rel=1e-10)
        assert robot.energy(omni_state(0.7, *nu)) == pytest.approx(
            0.5 * M3 * (nu[0] ** 2 + nu[1] ** 2) + 0.5 * I_V * nu[2] ** 2 + 0.5 * I_W3 * w @ w,
            rel=1e-12)


# --- mecanum4 (§6) ---------------------------------------------------------------------------
M4, I_Z, R4, LX, LY, I_W4, B_W = 7.5, 0.3, 0.04, 0.22, 0.17, 2.5e-4, 1e-2
K4 = LX + LY


def mecanum(roller_angle: float = math.pi / 4) -> models.Model:
    return models.create(
        'mecanum4', mass=M4, inertia=I_Z, wheel_radius=R4, wheelbase=2 * LX,
        wheel_separation=2 * LY, roller_angle=roller_angle, wheel_inertia=I_W4,
        viscous_friction=B_W, friction_x=0.0, friction_y=0.0, friction_yaw=0.0,
        actuator='torque', torque=ideal_torque_source())


def mecanum_state(yaw: float, vx: float, vy: float, omega: float) -> np.ndarray:
    return np.array([0.0, 0.0, yaw, vx, vy, omega, 0.0, 0.0, 0.0, 0.0])


JACOBIAN_45 = np.array([[1, -1, -K4], [1, 1, K4], [1, 1, -K4], [1, -1, K4]]) / R4
"""Example 3.4: wheel rates (FL, FR, RL, RR) from (vx, vy, ω), 45° rollers."""


def test_mecanum4_kinematics_of_example_3_4():
    robot = mecanum()
    twist = np.array([0.4, -0.25, 0.6])
    np.testing.assert_allclose(robot.inverse_kinematics(twist), JACOBIAN_45 @ twist, rtol=1e-12)
    forward = (R4 / 4) * np.array([[1, 1, 1, 1], [-1, 1, 1, -1],
                                   [-1 / K4, 1 / K4, -1 / K4, 1 / K4]])
    wheels = JACOBIAN_45 @ twist
    np.testing.assert_allclose(robot.forward_kinematics(wheels), forward @ wheels, rtol=1e-12)
    np.testing.assert_allclose(robot.wheel_speeds(mecanum_state(0.0, *twist)), wheels,
                               rtol=1e-12)


def test_mecanum4_roller_constraint_at_another_roller_angle():
    """r ω_i = v_cx + tan γ_i v_cy with v_c = (vx - ω y_i, vy + ω x_i), γ = ∓γ_0."""
    gamma = 0.5
    robot = mecanum(gamma)
    vx, vy, omega = 0.3, 0.2, -0.7
    wheels = []
    for (px, py), sign in (((LX, LY), -1), ((LX, -LY), 1), ((-LX, LY), 1), ((-LX, -LY), -1)):
        wheels.append((vx - omega * py + sign * math.tan(gamma) * (vy + omega * px)) / R4)
    np.testing.assert_allclose(robot.inverse_kinematics((vx, vy, omega)), wheels, rtol=1e-12)


def test_mecanum4_follows_the_body_frame_equations():
    robot = mecanum()
    m_e = M4 + 4 * I_W4 / R4 ** 2
    i_e = I_Z + 4 * K4 ** 2 * I_W4 / R4 ** 2
    for _ in range(10):
        yaw = RNG.uniform(-math.pi, math.pi)
        vx, vy, omega = RNG.normal(size=3)
        fl, fr, rl, rr = tau = RNG.normal(size=4)
        dx = robot.f(mecanum_state(yaw, vx, vy, omega), tau)
        vx_dot = (M4 * omega * vy + (fl + fr + rl + rr) / R4 - 4 * B_W / R4 ** 2 * vx) / m_e
        vy_dot = (-M4 * omega * vx + (-fl + fr + rl - rr) / R4 - 4 * B_W / R4 ** 2 * vy) / m_e
        w_dot = (K4 * (-fl + fr - rl + rr) / R4 - 4 * K4 ** 2 * B_W / R4 ** 2 * omega) / i_e
        c, s = math.cos(yaw), math.sin(yaw)
        expected = [vx * c - vy * s, vx * s + vy * c, omega, vx_dot, vy_dot, w_dot,
                    *(JACOBIAN_45 @ [vx, vy, omega])]
        np.testing.assert_allclose(dx, expected, rtol=1e-10, atol=1e-12)


def test_mecanum4_null_space_torques_do_not_accelerate():
    robot = mecanum()
    dx = robot.f(mecanum_state(0.3, 0.0, 0.0, 0.0), np.array([0.2, 0.2, -0.2, -0.2]))
    np.testing.assert_allclose(dx[3:6], 0.0, atol=1e-13)


def test_mecanum4_steady_left_strafe():
    """τ = τ_0 (-1, 1, 1, -1): v_y = F_y r² / (4 b_w) with F_y = 4 τ_0 / r; no x or yaw."""
    robot = mecanum()
    tau0 = 0.01
    _, X = integrators.simulate(robot, robot.default_state(), tau0 * np.array([-1, 1, 1, -1]),
                                dt=2e-3, t_end=6.0)
    assert X[-1, 4] == pytest.approx((4 * tau0 / R4) * R4 ** 2 / (4 * B_W), rel=1e-6)
    np.testing.assert_allclose(X[-1, [3, 5]], 0.0, atol=1e-12)
    assert X[-1, 1] > 0.0  # a left strafe moves to +y


def test_omni3_power_terms():
    """Supplied τ·ω_w; dissipated c |ω_w|² + d_x vx² + d_y vy² + d_ψ ω² (written here)."""
    drag = (0.4, 0.6, 0.01)
    robot = omni(drag)
    nu, u = np.array([0.3, -0.2, 0.5]), np.array([0.1, -0.2, 0.05])
    w = omni_wheel_rates(*nu)
    supplied, dissipated = robot.power(omni_state(0.2, *nu), u)
    assert supplied == pytest.approx(float(u @ w), rel=1e-12)
    assert dissipated == pytest.approx(C3 * w @ w + drag[0] * 0.09 + drag[1] * 0.04
                                       + drag[2] * 0.25, rel=1e-12)
