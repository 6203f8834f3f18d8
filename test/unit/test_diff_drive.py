# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Physics invariants of the diff_drive model (reference §1, §2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import integrators, models

DT = 1e-3
RNG = np.random.default_rng(7)


def newton_euler(**overrides):
    """diff_drive reduced to the Newton–Euler model: b = 0, I_0 = 0, no friction."""
    params = dict(cog_offset=0.0, wheel_inertia=0.0, viscous_friction=0.0,
                  torque={'reflected_inertia': 0.0, 'effort_limit': math.inf})
    params.update(overrides)
    return models.create('diff_drive', **params)


def random_state(model):
    x = RNG.normal(size=len(model.state_names))
    x[2] = RNG.uniform(-math.pi, math.pi)
    return x


def test_reduces_exactly_to_newton_euler():
    robot = newton_euler(mass=3.0, inertia=0.07, wheel_radius=0.06, wheel_separation=0.3)
    r, a, m, inertia = 0.06, 0.15, 3.0, 0.07
    for _ in range(20):
        x, (tau_l, tau_r) = random_state(robot), RNG.normal(size=2)
        dx = robot.f(x, np.array([tau_l, tau_r]))
        assert dx[3] == pytest.approx((tau_r + tau_l) / (m * r), rel=1e-14, abs=1e-15)
        assert dx[4] == pytest.approx(a * (tau_r - tau_l) / (inertia * r), rel=1e-14, abs=1e-15)
        assert dx[0] == pytest.approx(x[3] * math.cos(x[2]), rel=1e-14, abs=1e-15)
        assert dx[1] == pytest.approx(x[3] * math.sin(x[2]), rel=1e-14, abs=1e-15)


def test_constant_torques_from_rest_trace_the_closed_form_arc():
    robot = newton_euler()
    m, inertia, r, a = 4.0, 0.0558, 0.05, 0.14
    tau_l, tau_r = 0.05, 0.08
    t, X = integrators.simulate(robot, robot.default_state(), [tau_l, tau_r], DT, 1.5)
    v = (tau_l + tau_r) / (m * r) * t
    omega = a * (tau_r - tau_l) / (inertia * r) * t
    np.testing.assert_allclose(X[:, 3], v, atol=1e-12)
    np.testing.assert_allclose(X[:, 4], omega, atol=1e-12)
    curvature = m * a * (tau_r - tau_l) / (inertia * (tau_r + tau_l))
    np.testing.assert_allclose(X[1:, 4] / X[1:, 3], curvature, rtol=1e-9)
    # Arc length s = v t / 2 and heading φ = κ s: the pose of a circle of curvature κ.
    s = 0.5 * v * t
    phi = curvature * s
    np.testing.assert_allclose(X[:, 0], np.sin(phi) / curvature, atol=1e-9)
    np.testing.assert_allclose(X[:, 1], (1 - np.cos(phi)) / curvature, atol=1e-9)


@pytest.mark.parametrize('cog_offset', [0.0, 0.0255, -0.05])
def test_straight_line_closed_form_with_friction(cog_offset):
    robot = models.create('diff_drive', cog_offset=cog_offset, viscous_friction=5e-3)
    tau = 0.1
    t, X = integrators.simulate(robot, robot.default_state(), [tau, tau], DT, 2.0)
    r, beta = 0.05, 5e-3
    m_v = robot.effective_mass
    v_ss, time_constant = tau * r / beta, m_v * r * r / (2 * beta)
    v = v_ss * (1 - np.exp(-t / time_constant))
    x = v_ss * (t - time_constant * (1 - np.exp(-t / time_constant)))
    np.testing.assert_allclose(X[:, 3], v, atol=1e-10)
    np.testing.assert_allclose(X[:, 0], x, atol=1e-10)
    assert np.all(X[:, [1, 2, 4]] == 0.0)


def test_pure_rotation_closed_form_without_cog_offset():
    robot = models.create('diff_drive', cog_offset=0.0)
    tau = 0.04
    t, X = integrators.simulate(robot, robot.default_state(), [-tau, tau], DT, 2.0)
    r, a, beta = 0.05, 0.14, 5e-3
    omega_ss = tau * r / (a * beta)
    time_constant = robot.effective_inertia * r * r / (2 * a * a * beta)
    np.testing.assert_allclose(X[:, 4], omega_ss * (1 - np.exp(-t / time_constant)), atol=1e-9)
    yaw = omega_ss * (t - time_constant * (1 - np.exp(-t / time_constant)))
    assert yaw[-1] > math.pi  # it has wrapped at least once
    assert np.all(np.abs(X[:, 2]) <= math.pi)
    np.testing.assert_allclose(np.unwrap(X[:, 2]), yaw, atol=1e-9)
    assert np.all(X[:, [0, 1, 3]] == 0.0)


def test_cog_offset_makes_a_spinning_robot_creep_forward():
    b = 0.0255
    robot = models.create('diff_drive', cog_offset=b, viscous_friction=0.0)
    x = robot.default_state()
    x[4] = 2.0  # spinning in place
    dx = robot.f(x, np.array([-0.01, 0.01]))
    assert dx[3] == pytest.approx(4.0 * b * 4.0 / robot.effective_mass, rel=1e-12)
    # Holding v = 0 needs tau_r + tau_l = -r m b ω² (reference §2, invariant 4).
    hold = -0.05 * 4.0 * b * 4.0
    assert robot.f(x, np.array([hold / 2, hold / 2]))[3] == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize('overrides', [
    {}, {'cog_offset': -0.08}, {'coulomb_friction': 0.02, 'rolling_resistance': 0.02},
    {'actuator': 'dc_motor'}, {'actuator': 'dc_motor', 'motor': {'armature_inductance': 1e-3}},
    {'actuator': 'dc_motor', 'motor': {'gear_efficiency': 1.0}, 'cog_offset': 0.1},
])
def test_power_balance_instantaneous(overrides):
    """d(energy)/dt along f equals supplied minus dissipated power, to rounding."""
    robot = models.create('diff_drive', **overrides)
    for _ in range(10):
        x, u = random_state(robot), RNG.normal(size=2) * 3
        dx = robot.f(x, u)
        h = 1e-6
        rate = (robot.energy(x + h * dx) - robot.energy(x - h * dx)) / (2 * h)
        supplied, dissipated = robot.power(x, u)
        assert rate == pytest.approx(supplied - dissipated, rel=1e-7, abs=1e-9)


def energy_audit_error(robot, u, dt, t_end=3.0):
    """Largest |E(t) - E(0) - ∫(P_in - P_loss) dt| along a run, trapezoidal work per step."""
    t, X = integrators.simulate(robot, robot.default_state(), u, dt, t_end)
    # The input is held over each step, so each step's work uses that step's input at both ends.
    held = [u(tk, x) for tk, x in zip(t[:-1], X[:-1])]
    start = np.array([np.subtract(*robot.power(x, uk)) for x, uk in zip(X[:-1], held)])
    end = np.array([np.subtract(*robot.power(x, uk)) for x, uk in zip(X[1:], held)])
    energy = np.array([robot.energy(x) for x in X])
    work = np.concatenate([[0.0], np.cumsum(0.5 * (start + end) * dt)])
    return np.max(np.abs(energy - work)), energy.max()


@pytest.mark.parametrize('cog_offset', [0.0, 0.03, -0.06])
def test_power_balance_along_a_trajectory(cog_offset):
    robot = models.create('diff_drive', cog_offset=cog_offset, coulomb_friction=0.01)

    def u(t, _x):
        return np.array([0.2 * math.sin(3 * t), 0.15 * math.cos(2 * t) + 0.05])

    error, peak = energy_audit_error(robot, u, DT)
    assert error < 1e-5 * peak
    # The residual is the quadrature's O(dt²), not a leak: it falls ~4x when dt halves.
    assert error / energy_audit_error(robot, u, DT / 2)[0] > 3.5


def test_mirror_symmetry():
    robot = models.create('diff_drive', coulomb_friction=0.01)

    def run(u):
        return integrators.simulate(robot, robot.default_state(), u, DT, 2.0)[1]

    a, b = run([0.05, 0.12]), run([0.12, 0.05])
    np.testing.assert_allclose(b[:, [0, 3]], a[:, [0, 3]], atol=1e-12)
    np.testing.assert_allclose(b[:, [1, 2, 4]], -a[:, [1, 2, 4]], atol=1e-12)
    np.testing.assert_allclose(b[:, [5, 6]], a[:, [6, 5]], atol=1e-12)


def test_wheel_rate_form_agrees_with_body_form():
    robot = models.create('diff_drive', cog_offset=0.04, coulomb_friction=0.01)
    mass_matrix, c_b = robot.wheel_space_matrices()
    for _ in range(10):
        x, tau = random_state(robot), RNG.normal(size=2)
        w_l, w_r = robot.wheel_speeds(x)
        f_l, f_r = robot.resisting_torques([w_l, w_r])
        wheels = np.array([w_r, w_l])
        coriolis = c_b * (w_r - w_l) * np.array([[0, 1], [-1, 0]]) @ wheels
        w_dot = np.linalg.solve(mass_matrix, np.array([tau[1] - f_r, tau[0] - f_l]) - coriolis)
        dx = robot.f(x, tau)
        r, a = 0.05, 0.14
        assert dx[3] == pytest.approx(r * (w_dot[0] + w_dot[1]) / 2, rel=1e-10, abs=1e-12)
        assert dx[4] == pytest.approx(r * (w_dot[0] - w_dot[1]) / (2 * a), rel=1e-10, abs=1e-12)


def test_coulomb_and_rolling_friction_steady_state():
    c_rr, tau_c, beta, tau = 0.02, 0.01, 5e-3, 0.08
    robot = models.create('diff_drive', coulomb_friction=tau_c, rolling_resistance=c_rr,
                          viscous_friction=beta, cog_offset=0.0)
    breakaway = tau_c + 0.05 * c_rr * 4.0 * 9.81 / 2
    expected = (tau - breakaway) / beta
    x0 = robot.default_state()
    x0[3] = 0.9 * expected * 0.05  # start near it: the time constant is 1.25 s
    x = integrators.simulate(robot, x0, [tau, tau], DT, 15.0)[1][-1]
    assert robot.wheel_speeds(x)[0] == pytest.approx(expected, rel=1e-5)


def test_torque_below_breakaway_barely_moves():
    robot = models.create('diff_drive', coulomb_friction=0.05, friction_smoothing=0.01)
    x = integrators.simulate(robot, robot.default_state(), [0.03, 0.03], DT, 2.0)[1][-1]
    # Smooth Coulomb friction creeps: ω ≈ ε atanh(τ/τ_c) at most, here 0.007 rad/s.
    assert abs(robot.wheel_speeds(x)[0]) < 0.01 * math.atanh(0.6) * 1.5 + 1e-3


def test_actuator_effort_limit_saturates_torque():
    robot = models.create('diff_drive', torque={'effort_limit': 0.5})
    x = robot.default_state()
    np.testing.assert_allclose(robot.wheel_torques(x, np.array([3.0, -7.0])), [0.5, -0.5])
    low, high = robot.input_limits()
    np.testing.assert_allclose(high, [0.5, 0.5])
    np.testing.assert_allclose(low, [-0.5, -0.5])
