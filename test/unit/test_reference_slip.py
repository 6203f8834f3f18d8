# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""diff_drive_slip against models_reference.md §3, the equations written out here.

Loads N = (m g - m g b / L_c) / 2 per wheel; slip ratio κ = (r ω_i - v_cx) / max(|r ω_i|,
|v_cx|, v_ε), slip angle α = atan2(v_cy, max(|v_cx|, v_ε)); linear tyre F_x = c_κ N κ,
F_y = -c_α N α inside the friction circle μ N. Traction forces are recovered from ``f``
through the wheel equations I_0 dω_i/dt = τ_i - β ω_i - r F_xi and the lateral equation
m (dv_yG/dt + vx ω) = ΣF_y, never read from the model. Every parameter is given explicitly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import friction, integrators, models
from mr_dynamics.actuators import TorqueActuatorParams

G = 9.81
M, I_G, R, A, B, L_C, I_0, BETA = 3.6, 0.06, 0.05, 0.15, 0.03, 0.22, 1.5e-3, 4e-3
C_KAPPA, C_ALPHA, V_EPS, EPS = 9.0, 7.0, 0.15, 0.01
LOAD = (M * G - M * G * B / L_C) / 2
RNG = np.random.default_rng(3)


def ideal_torque_source() -> dict[str, float]:
    """Torque actuator without saturation and without a drivetrain inertia of its own."""
    params = {'effort_limit': math.inf}
    if 'reflected_inertia' in TorqueActuatorParams.numeric_names():
        params['reflected_inertia'] = 0.0
    return params


def slip_drive(mu: float = 0.8, rolling: float = 0.0, **terrain: str) -> models.Model:
    params = {'mass': M, 'inertia': I_G, 'wheel_radius': R, 'wheel_separation': 2 * A,
              'cog_offset': B, 'caster_offset': L_C, 'wheel_inertia': I_0,
              'viscous_friction': BETA, 'longitudinal_stiffness': C_KAPPA,
              'cornering_stiffness': C_ALPHA, 'slip_velocity_floor': V_EPS,
              'friction_smoothing': EPS, 'actuator': 'torque', 'torque': ideal_torque_source()}
    if not terrain:
        params.update(friction_coefficient=mu, rolling_resistance=rolling)
    return models.create('diff_drive_slip', **params, **terrain)


def slip_state(vx: float, vy: float, omega: float, w_l: float, w_r: float) -> np.ndarray:
    return np.array([0.0, 0.0, 0.2, vx, vy, omega, w_l, w_r, 0.0, 0.0])


def recovered_forces(dx: np.ndarray, x: np.ndarray, tau: np.ndarray
                     ) -> tuple[np.ndarray, float]:
    """((F_xl, F_xr), F_yl + F_yr) from the wheel and lateral equations of motion."""
    wheels, wheel_acc = x[6:8], dx[6:8]
    fx = (tau - BETA * wheels - I_0 * wheel_acc) / R
    vx, omega = x[3], x[5]
    fy = M * (dx[4] + B * dx[5] + vx * omega)
    return fx, fy


def reference_tyre(v_cx: float, v_cy: float, spin: float, mu: float) -> tuple[float, float]:
    kappa = (R * spin - v_cx) / max(abs(R * spin), abs(v_cx), V_EPS)
    alpha = math.atan2(v_cy, max(abs(v_cx), V_EPS))
    fx, fy = C_KAPPA * LOAD * kappa, -C_ALPHA * LOAD * alpha
    scale = min(1.0, mu * LOAD / math.hypot(fx, fy)) if fx or fy else 1.0
    return fx * scale, fy * scale


@pytest.mark.parametrize('case', [
    (1.0, 0.02, 0.3, 1.0 / R, 1.03 / R),      # small slip, linear tyres
    (0.05, 0.0, 0.0, 0.06 / R, 0.06 / R),     # below the slip velocity floor
    (0.5, 0.2, -0.4, 2.0 / R, -1.0 / R),      # large slip: friction circle
])
def test_tyre_forces_follow_the_linear_law_and_the_friction_circle(case):
    mu = 0.8
    robot = slip_drive(mu)
    vx, vy, omega, w_l, w_r = case
    x = slip_state(*case)
    tau = np.array([0.1, -0.05])
    fx, fy_total = recovered_forces(robot.f(x, tau), x, tau)
    left = reference_tyre(vx - A * omega, vy, w_l, mu)
    right = reference_tyre(vx + A * omega, vy, w_r, mu)
    np.testing.assert_allclose(fx, [left[0], right[0]], rtol=1e-9, atol=1e-12)
    assert fy_total == pytest.approx(left[1] + right[1], rel=1e-9, abs=1e-12)


def test_yaw_equation_of_the_reference():
    """I_G dω/dt = a (F_xr - F_xl) - b ΣF_y."""
    robot = slip_drive()
    for _ in range(5):
        vx, vy, omega = RNG.normal(scale=0.5, size=3)
        w = RNG.normal(scale=10.0, size=2)
        x = slip_state(vx, vy, omega, *w)
        tau = RNG.normal(scale=0.2, size=2)
        dx = robot.f(x, tau)
        fx, fy = recovered_forces(dx, x, tau)
        assert I_G * dx[5] == pytest.approx(A * (fx[1] - fx[0]) - B * fy, rel=1e-9, abs=1e-12)


def test_traction_never_exceeds_mu_n():
    """Symmetric spin-up with a huge torque: |F_x| per wheel saturates at μ N, not above."""
    mu = 0.6
    robot = slip_drive(mu)
    x = slip_state(0.2, 0.0, 0.0, 30.0, 30.0)
    tau = np.array([5.0, 5.0])
    fx, fy = recovered_forces(robot.f(x, tau), x, tau)
    np.testing.assert_allclose(fx, mu * LOAD, rtol=1e-9)
    assert fy == pytest.approx(0.0, abs=1e-12)


def test_acceleration_on_ice_is_at_most_mu_g():
    robot = slip_drive(terrain='ice')
    mu_ice = friction.TERRAINS['ice'].friction_coefficient
    _, X = integrators.simulate(robot, robot.default_state(), np.array([2.0, 2.0]), dt=2e-4,
                                t_end=0.5)
    accel = np.diff(X[:, 3]) / 2e-4
    assert accel.max() <= mu_ice * G * (1 - B / L_C) * (1 + 1e-9)
    assert accel.max() >= 0.9 * mu_ice * G * (1 - B / L_C)  # the wheels spin: traction-limited


def reference_energy(x: np.ndarray) -> float:
    """½ m (vx² + (vy + b ω)²) + ½ I_G ω² + ½ I_0 (ω_l² + ω_r²)."""
    vx, vy, omega, w_l, w_r = x[3:8]
    return 0.5 * M * (vx ** 2 + (vy + B * omega) ** 2) + 0.5 * I_G * omega ** 2 + \
        0.5 * I_0 * (w_l ** 2 + w_r ** 2)


def test_power_balance_against_the_reference_energy():
    """dE/dt = Σ τ_i ω_i - β Σ ω_i² - F_rr vx + Σ F_xi (v_cx,i - r ω_i) + ΣF_y vy ≤ supply."""
    c_rr = 0.02
    robot = slip_drive(rolling=c_rr)
    for _ in range(10):
        vx, vy, omega = RNG.normal(scale=0.5, size=3)
        w = RNG.normal(scale=10.0, size=2)
        x = slip_state(vx, vy, omega, *w)
        tau = RNG.normal(scale=0.2, size=2)
        dx = robot.f(x, tau)
        h = 1e-6
        grad = [(reference_energy(x + h * e) - reference_energy(x - h * e)) / (2 * h)
                for e in np.eye(10)[3:8]]
        de_dt = float(np.dot(grad, dx[3:8]))
        left = reference_tyre(vx - A * omega, vy, w[0], 0.8)
        right = reference_tyre(vx + A * omega, vy, w[1], 0.8)
        slip_power = left[0] * (vx - A * omega - R * w[0]) + right[0] * (vx + A * omega - R * w[1])
        slip_power += (left[1] + right[1]) * vy
        drag = c_rr * M * G * math.tanh(vx / EPS)
        supplied = float(tau @ w)
        expected = supplied - BETA * float(w @ w) - drag * vx + slip_power
        assert slip_power <= 0.0
        assert de_dt == pytest.approx(expected, rel=1e-6, abs=1e-8)
        assert robot.power(x, tau) == pytest.approx((supplied, supplied - expected), rel=1e-9)


def test_symmetric_straight_drive_stays_straight():
    robot = slip_drive()
    _, X = integrators.simulate(robot, robot.default_state(), np.array([0.08, 0.08]), dt=1e-3,
                                t_end=1.0)
    np.testing.assert_allclose(X[:, [1, 2, 4, 5]], 0.0, atol=1e-12)
    assert X[-1, 3] > 0.1


def test_moving_state_rolls_without_slip():
    robot = slip_drive()
    x = robot.moving_state((0.5, 0.2, 0.3))
    np.testing.assert_allclose(x[3:8], [0.5, 0.2, 0.3, (0.5 - A * 0.3) / R, (0.5 + A * 0.3) / R],
                               rtol=1e-14)
    ratios, _, _ = robot.wheel_slip(x)
    np.testing.assert_allclose(ratios, 0.0, atol=1e-14)


def test_no_slip_equivalent_is_the_diff_drive_of_the_same_robot():
    """The rigid model of reference §2 with the same m, I_G, r, a, b, I_0, β, C_rr."""
    robot = slip_drive(rolling=0.02)
    equivalent, indices = robot.no_slip_equivalent()
    assert equivalent.kind == 'diff_drive'
    assert indices == [0, 1, 2, 3, 5, 8, 9]
    by_hand = models.create(
        'diff_drive', mass=M, inertia=I_G, wheel_radius=R, wheel_separation=2 * A, cog_offset=B,
        wheel_inertia=I_0, viscous_friction=BETA, coulomb_friction=0.0, rolling_resistance=0.02,
        friction_smoothing=equivalent.params.friction_smoothing, actuator='torque',
        torque=ideal_torque_source())
    x = slip_state(0.4, 0.0, 0.6, 0.0, 0.0)[indices]
    u = np.array([0.05, 0.09])
    np.testing.assert_allclose(equivalent.f(x, u), by_hand.f(x, u), rtol=1e-14)


def test_pose_rates_and_contact_forces_of_the_slip_model():
    """World velocity R(yaw)(vx, vy); wheel_slip gives (κ, α, (F_x, F_y, N)) per wheel."""
    mu = 0.8
    robot = slip_drive(mu)
    vx, vy, omega, w_l, w_r = 0.6, 0.05, 0.4, 11.0, 13.5
    x = slip_state(vx, vy, omega, w_l, w_r)
    x[2] = 0.9
    dx = robot.f(x, np.array([0.0, 0.0]))
    c, s = math.cos(0.9), math.sin(0.9)
    np.testing.assert_allclose(dx[[0, 1, 2, 8, 9]], [vx * c - vy * s, vx * s + vy * c, omega,
                                                     w_l, w_r], rtol=1e-12)
    ratios, angles, forces = robot.wheel_slip(x)
    for i, (v_cx, spin) in enumerate(((vx - A * omega, w_l), (vx + A * omega, w_r))):
        assert ratios[i] == pytest.approx((R * spin - v_cx) / max(R * spin, v_cx), rel=1e-12)
        assert angles[i] == pytest.approx(math.atan2(vy, v_cx), rel=1e-12)
        fx, fy = reference_tyre(v_cx, vy, spin, mu)
        assert forces[i] == pytest.approx((fx, fy, LOAD), rel=1e-9)


def test_no_slip_equivalent_keeps_the_wheel_radius_and_the_motors():
    """A 6 cm wheel and inductive DC motors: the equivalent has both, current states last."""
    motor = {'armature_resistance': 2.0, 'armature_inductance': 1e-3, 'torque_constant': 0.02,
             'back_emf_constant': 0.02, 'rotor_inertia': 2e-6, 'viscous_damping': 0.0,
             'gear_ratio': 25.0, 'gear_efficiency': 0.85, 'voltage_limit': 11.0}
    robot = models.create('diff_drive_slip', wheel_radius=0.06, actuator='dc_motor',
                          motor=motor)
    equivalent, indices = robot.no_slip_equivalent()
    assert equivalent.params.wheel_radius == 0.06
    assert equivalent.params.actuator == 'dc_motor'
    assert equivalent.params.motor.to_dict() == robot.params.motor.to_dict()
    assert indices == [0, 1, 2, 3, 5, 8, 9, 10, 11]
    assert [robot.state_names[i] for i in indices[-2:]] == ['current_left', 'current_right']
    assert equivalent.state_names[-2:] == ('current_left', 'current_right')
