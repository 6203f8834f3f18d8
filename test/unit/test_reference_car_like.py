# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""car_like against models_reference.md §4 (4a, 4b, 4c), the equations written out here.

Symbols: m, I_G, I_Q = I_G + m b², L = b + d, r, I_0 (drive-wheel spin inertia), C_f, C_r, μ,
τ_s, k_s, ψ_max. The state is taken at the rear-axle midpoint Q: [x, y, yaw, vx, vy, ω, ψ, θ].
Tyre forces are recovered from ``f`` through the Newton–Euler equations, never read from the
model. Every parameter is given explicitly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import fsolve

from mr_dynamics import integrators, models

G = 9.81
M, I_G, L, B, R, I_0 = 2.6, 0.05, 0.3, 0.12, 0.045, 2e-4
D = L - B
C_F, C_R, MU = 60.0, 150.0, 1.0
TAU_S, K_S, PSI_MAX = 0.05, 0.5, 0.45


def ideal_torque_source() -> dict[str, float]:
    """Torque actuator without saturation and without a drivetrain inertia of its own."""
    return {'effort_limit': math.inf, 'reflected_inertia': 0.0}


def car(blend_low: float = 0.5, blend_high: float = 1.0, rolling: float = 0.0,
        front: float = C_F, rear: float = C_R, mu: float = MU) -> models.Model:
    """car_like with every parameter given."""
    return models.create(
        'car_like', mass=M, inertia=I_G, wheelbase=L, cog_offset=B, wheel_radius=R,
        wheel_inertia=I_0, front_cornering_stiffness=front, rear_cornering_stiffness=rear,
        friction_coefficient=mu, rolling_resistance=rolling, steering_time_constant=TAU_S,
        steering_gain=K_S, max_steering_angle=PSI_MAX, blend_speed_low=blend_low,
        blend_speed_high=blend_high, friction_smoothing=0.01, actuator='torque',
        torque=ideal_torque_source())


def car_state(vx: float, vy: float, omega: float, steer: float) -> np.ndarray:
    return np.array([0.0, 0.0, 0.0, vx, vy, omega, steer, 0.0])


def hold_steering(steer: float) -> float:
    """The steering command whose servo target is ``steer`` (so dψ/dt = 0 there)."""
    return steer / K_S


def tyre_forces_from_f(dx: np.ndarray, vx: float, omega: float, steer: float
                       ) -> tuple[float, float]:
    """(F_yf, F_yr) solved from m (dv_yG/dt + vx ω) = F_yr + F_yf cos ψ and
    I_G dω/dt = d F_yf cos ψ - b F_yr, with v_yG = vy + b ω."""
    w_dot = dx[5]
    vyg_dot = dx[4] + B * w_dot
    lateral = M * (vyg_dot + vx * omega)        # F_yr + F_yf cos ψ
    moment = I_G * w_dot                         # d F_yf cos ψ - b F_yr
    front_cos = (moment + B * lateral) / (D + B)
    return front_cos / math.cos(steer), lateral - front_cos


def test_straight_acceleration_includes_the_wheel_inertia():
    """ψ = 0: dv/dt = (τ/r - C_rr m g tanh(v/ε)) / (m + I_0/r²), in both blend regimes."""
    c_rr = 0.02
    tau = 0.3
    for vx in (0.0, 0.2, 2.0):
        dx = car(rolling=c_rr).f(car_state(vx, 0.0, 0.0, 0.0), np.array([tau, 0.0]))
        drive = tau / R - c_rr * M * G * math.tanh(vx / 0.01)
        assert dx[3] == pytest.approx(drive / (M + I_0 / R ** 2), rel=1e-12)
        assert dx[7] == pytest.approx(vx / R, rel=1e-14)


def test_steering_servo_step_and_limit():
    """ψ(t) = k_s u (1 - exp(-t/τ_s)), target clamped at ±ψ_max."""
    robot = car()
    for command, target in ((0.4, K_S * 0.4), (-3.0, -PSI_MAX)):
        t, X = integrators.simulate(robot, robot.default_state(), np.array([0.0, command]),
                                    dt=1e-3, t_end=0.2)
        np.testing.assert_allclose(X[:, 6], target * (1 - np.exp(-t / TAU_S)), atol=1e-9)


@pytest.mark.parametrize('vx', [0.3, -0.3])
def test_kinematic_bicycle_energy_rate_is_the_drive_power(vx):
    """4a: d/dt[½ (m + I_0/r² + I_Q tan²ψ / L²) v²] = F_d v while ψ moves."""
    robot = car()
    steer, tau = 0.25, 0.15
    omega = vx * math.tan(steer) / L
    dx = robot.f(car_state(vx, 0.0, omega, steer), np.array([tau, -0.6]))
    i_q = I_G + M * B ** 2
    m_e = M + I_0 / R ** 2
    de_dv = (m_e + i_q * math.tan(steer) ** 2 / L ** 2) * vx
    de_dpsi = i_q * vx ** 2 * math.tan(steer) / (L ** 2 * math.cos(steer) ** 2)
    assert dx[6] != pytest.approx(0.0)
    assert de_dv * dx[3] + de_dpsi * dx[6] == pytest.approx(tau / R * vx, rel=1e-10)
    # The book's closed form and the constraint-consistent yaw acceleration.
    delta = m_e * math.cos(steer) ** 2 + i_q / L ** 2 * math.sin(steer) ** 2
    v_dot = (tau / R * math.cos(steer) ** 2 - i_q / L ** 2 * vx * dx[6] * math.tan(steer)) / delta
    assert dx[3] == pytest.approx(v_dot, rel=1e-12)
    w_dot = (v_dot * math.tan(steer) + vx * dx[6] / math.cos(steer) ** 2) / L
    assert dx[5] == pytest.approx(w_dot, rel=1e-10)
    assert dx[4] == pytest.approx(0.0, abs=1e-12)


def test_constant_steering_circles_with_radius_wheelbase_over_tan_psi():
    robot = car()
    steer, v = 0.3, 0.25
    x0 = car_state(v, 0.0, v * math.tan(steer) / L, steer)
    _, X = integrators.simulate(robot, x0, np.array([0.0, hold_steering(steer)]), dt=1e-3,
                                t_end=4.0)
    radius = L / math.tan(steer)
    centre = np.array([0.0, radius])
    np.testing.assert_allclose(np.hypot(X[:, 0] - centre[0], X[:, 1] - centre[1]), radius,
                               rtol=1e-9)
    np.testing.assert_allclose(X[:, 3], v, rtol=1e-12)


def lateral_steady_state(robot: models.Model, vx: float, steer: float) -> tuple[float, float]:
    """(vy, ω) with dvy/dt = dω/dt = 0 at forward speed vx and steering ψ held."""
    u = np.array([0.0, hold_steering(steer)])

    def residual(z: np.ndarray) -> np.ndarray:
        return robot.f(car_state(vx, z[0], z[1], steer), u)[4:6]
    guess = np.array([0.0, vx * math.tan(steer) / L])
    vy, omega = fsolve(residual, guess, xtol=1e-13)
    assert np.max(np.abs(residual(np.array([vy, omega])))) < 1e-9
    return vy, omega


def test_dynamic_bicycle_understeer_gradient():
    """4b steady state ω = vx ψ / (L + K_us vx²), K_us = (m/L)(b/C_f - d/C_r)."""
    k_us = (M / L) * (B / C_F - D / C_R)
    assert k_us > 1e-3  # understeer, large enough to be seen
    robot = car()
    vx, steer = 2.5, 0.02
    _, omega = lateral_steady_state(robot, vx, steer)
    assert omega == pytest.approx(vx * steer / (L + k_us * vx ** 2), rel=2e-3)
    assert omega < 0.95 * vx * math.tan(steer) / L  # distinguishable from the kinematic rate


def test_stiff_tyres_tend_to_the_kinematic_yaw_rate():
    robot = car(front=1e6, rear=1e6, mu=100.0)
    vx, steer = 2.5, 0.1
    _, omega = lateral_steady_state(robot, vx, steer)
    assert omega == pytest.approx(vx * math.tan(steer) / L, rel=1e-4)


def test_dynamic_bicycle_linear_tyre_forces():
    """F_yf = C_f α_f, F_yr = C_r α_r with α_f = ψ - atan((vy + L ω)/vx), α_r = -atan(vy/vx)."""
    robot = car()
    vx, vy, omega, steer = 2.0, 0.03, 0.4, 0.05
    dx = robot.f(car_state(vx, vy, omega, steer), np.array([0.0, hold_steering(steer)]))
    f_front, f_rear = tyre_forces_from_f(dx, vx, omega, steer)
    assert f_front == pytest.approx(C_F * (steer - math.atan((vy + L * omega) / vx)), rel=1e-9)
    assert f_rear == pytest.approx(C_R * -math.atan(vy / vx), rel=1e-9)


def test_dynamic_bicycle_friction_limit():
    """|F_yf| ≤ μ m g b / L and |F_yr| ≤ μ m g d / L: saturated at a large side slip."""
    robot = car(mu=0.3)
    vx, vy, omega, steer = 2.0, -1.5, 0.0, 0.3
    dx = robot.f(car_state(vx, vy, omega, steer), np.array([0.0, hold_steering(steer)]))
    f_front, f_rear = tyre_forces_from_f(dx, vx, omega, steer)
    assert f_front == pytest.approx(0.3 * M * G * B / L, rel=1e-9)
    assert f_rear == pytest.approx(0.3 * M * G * D / L, rel=1e-9)


@pytest.mark.parametrize('vx', [2.0, -2.0])
def test_no_tyre_force_on_the_kinematic_path_forward_and_in_reverse(vx):
    """At ω = vx tan ψ / L, vy = 0 neither axle slips sideways (4b, slip angles in each wheel's
    frame with |v_lon|), so F_yf = F_yr = 0 in reverse as well as forward."""
    robot = car()
    steer = 0.1
    omega = vx * math.tan(steer) / L
    dx = robot.f(car_state(vx, 0.0, omega, steer), np.array([0.0, hold_steering(steer)]))
    f_front, f_rear = tyre_forces_from_f(dx, vx, omega, steer)
    assert f_front == pytest.approx(0.0, abs=1e-9)
    assert f_rear == pytest.approx(0.0, abs=1e-9)


def test_pose_rates_twist_and_joint_outputs():
    """World velocity R(yaw)(vx, vy), yaw rate ω, rear wheel vx/r, steering joint rate."""
    robot = car()
    yaw, vx, vy, omega, steer = 0.7, 1.2, 0.1, 0.3, 0.1
    x = np.array([0.5, -0.4, yaw, vx, vy, omega, steer, 2.0])
    u = np.array([0.2, 0.6])
    dx = robot.f(x, u)
    c, s = math.cos(yaw), math.sin(yaw)
    np.testing.assert_allclose(dx[[0, 1, 2, 6, 7]], [vx * c - vy * s, vx * s + vy * c, omega,
                                                     (K_S * 0.6 - steer) / TAU_S, vx / R],
                               rtol=1e-12)
    assert robot.body_twist(x) == (vx, vy, omega)
    np.testing.assert_allclose(robot.wheel_speeds(x), [vx / R, 0.0], rtol=1e-14)
    np.testing.assert_allclose(robot.wheel_speeds(x, u), [vx / R, (K_S * 0.6 - steer) / TAU_S],
                               rtol=1e-14)
    np.testing.assert_allclose(robot.wheel_torques(x, u), [0.2, 0.0], rtol=1e-14)
    assert robot.forward_kinematics([10.0, 0.3]) == pytest.approx((10.0 * R, 0.0, 0.0))


def test_input_limits_are_the_drive_limit_and_the_steering_limit():
    robot = models.create('car_like', wheelbase=L, cog_offset=B, steering_gain=K_S,
                          max_steering_angle=PSI_MAX, actuator='torque',
                          torque={**ideal_torque_source(), 'effort_limit': 1.5})
    low, high = robot.input_limits()
    np.testing.assert_allclose(low, [-1.5, -PSI_MAX / K_S], rtol=1e-14)
    np.testing.assert_allclose(high, [1.5, PSI_MAX / K_S], rtol=1e-14)


def test_blend_between_the_kinematic_and_the_dynamic_bicycle():
    """4c: f = λ f_dyn + (1 - λ) f_kin, λ = 3 s² - 2 s³, s = (|vx| - v_lo) / (v_hi - v_lo)."""
    low, high = 0.5, 1.0
    blended, dynamic, kinematic = car(low, high), car(0.0, 1e-3), car(50.0, 60.0)
    x, u = car_state(0.6, 0.02, 0.3, 0.12), np.array([0.1, 0.1])
    s = (0.6 - low) / (high - low)
    weight = 3 * s * s - 2 * s ** 3
    expected = weight * dynamic.f(x, u) + (1 - weight) * kinematic.f(x, u)
    np.testing.assert_allclose(blended.f(x, u), expected, rtol=1e-12, atol=1e-12)
    assert abs(dynamic.f(x, u)[5] - kinematic.f(x, u)[5]) > 0.1  # the two forms differ here


def test_kinematic_regime_pulls_the_lateral_states_to_no_slip():
    """Below v_lo vy decays to 0 and ω to vx tan ψ / L within a few tens of milliseconds."""
    robot = car()
    steer = 0.2
    x0 = car_state(0.2, 0.05, 0.0, steer)
    _, X = integrators.simulate(robot, x0, np.array([0.0, hold_steering(steer)]), dt=1e-3,
                                t_end=0.15)
    assert abs(X[-1, 4]) < 0.01 * 0.05
    assert X[-1, 5] == pytest.approx(X[-1, 3] * math.tan(steer) / L, rel=0.01)
    assert np.all(np.diff(np.abs(X[:, 4])) <= 0.0)


def test_dynamic_regime_power_is_drive_minus_rolling_and_tyre_slip():
    """Dissipated: C_rr m g tanh(vx/ε) vx - F_yf v_lat,f - F_yr vy (lateral slip velocities)."""
    c_rr = 0.02
    robot = car(rolling=c_rr)
    vx, vy, omega, steer, tau = 2.0, 0.05, 0.4, 0.08, 0.3
    x = car_state(vx, vy, omega, steer)
    u = np.array([tau, hold_steering(steer)])
    f_front, f_rear = tyre_forces_from_f(robot.f(x, u), vx, omega, steer)
    front_lateral = -vx * math.sin(steer) + (vy + L * omega) * math.cos(steer)
    rolling = c_rr * M * G * math.tanh(vx / 0.01) * vx
    supplied, dissipated = robot.power(x, u)
    assert supplied == pytest.approx(tau * vx / R, rel=1e-12)
    assert dissipated == pytest.approx(rolling - f_front * front_lateral - f_rear * vy,
                                       rel=1e-9)


def test_dc_motor_drive_of_the_rear_wheel():
    """L di/dt = V - R_a i - K_e N vx/r; η N K_t i accelerates m + (I_0 + N² J_m)/r²."""
    r_a, l_a, k_t, n, eta, j_m = 2.0, 1e-3, 0.02, 20.0, 0.9, 1e-6
    robot = models.create(
        'car_like', mass=M, inertia=I_G, wheelbase=L, cog_offset=B, wheel_radius=R,
        wheel_inertia=I_0, rolling_resistance=0.0, steering_time_constant=TAU_S,
        steering_gain=K_S, max_steering_angle=PSI_MAX, blend_speed_low=0.5,
        blend_speed_high=1.0, actuator='dc_motor',
        motor={'armature_resistance': r_a, 'armature_inductance': l_a, 'torque_constant': k_t,
               'back_emf_constant': k_t, 'rotor_inertia': j_m, 'viscous_damping': 0.0,
               'gear_ratio': n, 'gear_efficiency': eta, 'voltage_limit': 12.0})
    vx, current, volts = 0.2, 1.5, 6.0
    dx = robot.f(np.append(car_state(vx, 0.0, 0.0, 0.0), current), np.array([volts, 0.0]))
    assert len(dx) == 9
    assert dx[8] == pytest.approx((volts - r_a * current - k_t * n * vx / R) / l_a, rel=1e-12)
    assert dx[3] == pytest.approx(eta * n * k_t * current / R
                                  / (M + (I_0 + n * n * j_m) / R ** 2), rel=1e-12)


def test_steering_command_for_a_yaw_rate():
    """Kinematic bicycle: ψ = atan(ω L / v), command ψ / k_s, clamped at ψ_max."""
    robot = car()
    command, reachable = robot.steering_command_for(1.5, 0.8)
    assert command == pytest.approx(math.atan(0.8 * L / 1.5) / K_S, rel=1e-14) and reachable
    command, reachable = robot.steering_command_for(-0.5, 3.0)
    assert command == pytest.approx(-PSI_MAX / K_S, rel=1e-14) and not reachable
    assert robot.steering_command_for(0.0, 0.0) == (0.0, True)
    assert robot.steering_command_for(0.0, 0.5) == (0.0, False)


def test_rolling_loss_at_a_crawl_in_the_dynamic_model():
    """F_rr = C_rr m g tanh(vx/ε): at vx = 0.4 ε it is tanh(0.4) of the full value."""
    c_rr = 0.05
    robot = car(blend_low=0.0, blend_high=1e-3, rolling=c_rr)
    vx = 0.004
    _, dissipated = robot.power(car_state(vx, 0.0, 0.0, 0.0), np.array([0.0, 0.0]))
    assert dissipated == pytest.approx(c_rr * M * G * math.tanh(0.4) * vx, rel=1e-9)
