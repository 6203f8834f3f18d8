# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""first_order and unicycle (reference §8.6, §8.7) and the integrators (§8.8), by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import integrators, models
from mr_dynamics.models.unicycle import exact_step

TAU_V, K_V, TAU_W, K_W, R, A, M, I_YAW = 0.12, 0.8, 0.07, 1.3, 0.04, 0.16, 2.5, 0.04


def first_order() -> models.Model:
    return models.create('first_order', linear_time_constant=TAU_V, linear_gain=K_V,
                         angular_time_constant=TAU_W, angular_gain=K_W, wheel_radius=R,
                         wheel_separation=2 * A, mass=M, inertia=I_YAW,
                         linear_command_limit=math.inf, angular_command_limit=math.inf)


def unicycle(v_max: float = math.inf, w_max: float = math.inf) -> models.Model:
    return models.create('unicycle', wheel_radius=R, wheel_separation=2 * A,
                         max_linear_velocity=v_max, max_angular_velocity=w_max, mass=M,
                         inertia=I_YAW)


def test_first_order_derivative():
    """τ_v dv/dt + v = K_v u_v, τ_ω dω/dt + ω = K_ω u_ω; wheels (v ∓ a ω)/r."""
    x = np.array([0.2, 0.1, 0.5, 0.3, -0.4, 0.0, 0.0])
    u = np.array([0.7, 0.2])
    dx = first_order().f(x, u)
    expected = [0.3 * math.cos(0.5), 0.3 * math.sin(0.5), -0.4, (K_V * 0.7 - 0.3) / TAU_V,
                (K_W * 0.2 + 0.4) / TAU_W, (0.3 + A * 0.4) / R, (0.3 - A * 0.4) / R]
    np.testing.assert_allclose(dx, expected, rtol=1e-14)


def test_first_order_step_response_has_its_time_constants_and_gains():
    """At t = τ the response reaches 1 - 1/e of K u; it settles at K u."""
    robot = first_order()
    u = np.array([0.5, -0.3])
    t, X = integrators.simulate(robot, robot.default_state(), u, dt=1e-4, t_end=1.0)
    k_v, k_w = int(round(TAU_V / 1e-4)), int(round(TAU_W / 1e-4))
    assert X[k_v, 3] == pytest.approx(K_V * 0.5 * (1 - math.exp(-1)), rel=1e-9)
    assert X[k_w, 4] == pytest.approx(K_W * -0.3 * (1 - math.exp(-1)), rel=1e-9)
    assert X[-1, 3] == pytest.approx(K_V * 0.5, rel=1e-3)
    assert X[-1, 4] == pytest.approx(K_W * -0.3, rel=1e-5)


def test_first_order_energy_and_power():
    """E = ½ m v² + ½ I_YAW ω²; supplied m v K u/τ (+ angular), lost m v²/τ (+ angular)."""
    robot = first_order()
    x, u = np.array([0.0, 0.0, 0.0, 0.3, -0.4, 0.0, 0.0]), np.array([0.7, 0.2])
    assert robot.energy(x) == pytest.approx(0.5 * M * 0.09 + 0.5 * I_YAW * 0.16, rel=1e-14)
    supplied = M * 0.3 * K_V * 0.7 / TAU_V + I_YAW * -0.4 * K_W * 0.2 / TAU_W
    lost = M * 0.09 / TAU_V + I_YAW * 0.16 / TAU_W
    assert robot.power(x, u) == pytest.approx((supplied, lost), rel=1e-14)
    dx = robot.f(x, u)
    assert M * 0.3 * dx[3] + I_YAW * -0.4 * dx[4] == pytest.approx(supplied - lost, rel=1e-12)


def test_unicycle_derivative_and_saturation():
    robot = unicycle(v_max=0.5, w_max=1.0)
    x = np.array([0.0, 0.0, 1.1, 0.0, 0.0])
    dx = robot.f(x, np.array([0.3, -0.6]))
    np.testing.assert_allclose(dx, [0.3 * math.cos(1.1), 0.3 * math.sin(1.1), -0.6,
                                    (0.3 + A * 0.6) / R, (0.3 - A * 0.6) / R], rtol=1e-14)
    saturated = robot.f(x, np.array([-2.0, 5.0]))
    np.testing.assert_allclose(saturated[:3], [-0.5 * math.cos(1.1), -0.5 * math.sin(1.1), 1.0],
                               rtol=1e-14)
    assert robot.body_twist(x, np.array([-2.0, 5.0])) == (-0.5, 0.0, 1.0)
    assert robot.kinetic_energy(x, np.array([0.3, -0.6])) == \
        pytest.approx(0.5 * M * 0.09 + 0.5 * I_YAW * 0.36, rel=1e-14)
    assert robot.energy(x, np.array([0.3, -0.6])) == \
        pytest.approx(0.5 * M * 0.09 + 0.5 * I_YAW * 0.36, rel=1e-14)
    for method in ('body_twist', 'kinetic_energy', 'wheel_speeds'):
        with pytest.raises(ValueError) as err:
            getattr(robot, method)(x)
        assert str(err.value) == (f'unicycle: {method} needs the input u = (v, omega): the '
                                  'model is kinematic and has no velocity states')


def test_unicycle_exact_step_is_the_circle():
    x = np.array([1.0, 2.0, 0.4])
    v, omega, dt = 0.5, 0.8, 0.3
    np.testing.assert_allclose(exact_step(x, v, omega, dt), [
        1.0 + v / omega * (math.sin(0.4 + omega * dt) - math.sin(0.4)),
        2.0 - v / omega * (math.cos(0.4 + omega * dt) - math.cos(0.4)), 0.4 + omega * dt],
        rtol=1e-14)
    np.testing.assert_allclose(exact_step(x, v, 0.0, dt),
                               [1.0 + v * dt * math.cos(0.4), 2.0 + v * dt * math.sin(0.4), 0.4],
                               rtol=1e-14)


# --- integrators ------------------------------------------------------------------------------
def decay(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    return -2.0 * x + u


def test_one_euler_and_one_rk4_step_of_a_linear_ode():
    """dx/dt = λ x: Euler gives (1 + hλ) x, RK4 the 4th-order Taylor polynomial of e^{hλ}."""
    h, z = 0.1, -0.2  # z = h λ
    x = np.array([1.5])
    assert integrators.step(decay, x, np.zeros(1), h, 'euler')[0] == pytest.approx(1.5 * (1 + z))
    taylor = 1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24
    assert integrators.step(decay, x, np.zeros(1), h, 'rk4')[0] == \
        pytest.approx(1.5 * taylor, rel=1e-15)
    with pytest.raises(ValueError, match="method = 'heun'"):
        integrators.step(decay, x, np.zeros(1), h, 'heun')


def test_model_step_with_a_constant_input_matches_the_array_form():
    """For a Model, step() takes the list fast path; it must equal RK4 on f by hand."""
    robot = first_order()
    x, u, h = np.array([0.0, 0.0, 0.3, 0.2, 0.1, 0.0, 0.0]), np.array([0.5, 0.4]), 0.01
    k1 = robot.f(x, u)
    k2 = robot.f(x + h / 2 * k1, u)
    k3 = robot.f(x + h / 2 * k2, u)
    k4 = robot.f(x + h * k3, u)
    np.testing.assert_allclose(integrators.step(robot, x, u, h),
                               x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(integrators.step(robot, x, u, h, 'euler'), x + h * k1,
                               rtol=1e-14, atol=1e-16)


def test_simulate_holds_the_input_from_the_start_of_each_step():
    """u(t) = t as the unicycle's v at yaw 0: Euler gives x_n = Σ dt t_k, u held from t_k."""
    robot = unicycle()
    dt, n = 0.01, 50
    t, X = integrators.simulate(robot, np.zeros(5), lambda tk, _x: np.array([tk, 0.0]), dt,
                                n * dt, 'euler')
    np.testing.assert_allclose(t, np.arange(n + 1) * dt, rtol=1e-15)
    assert X.shape == (n + 1, 5)
    # x_n = Σ dt · t_k = dt² n (n - 1) / 2 with the zero-order hold at t_k.
    assert X[-1, 0] == pytest.approx(dt * dt * n * (n - 1) / 2, rel=1e-12)


def test_simulate_wraps_yaw_after_every_step():
    robot = unicycle()
    _, X = integrators.simulate(robot, np.zeros(5), np.array([0.0, 3.0]), 0.01, 2.0)
    assert np.all(X[:, 2] >= -math.pi) and np.all(X[:, 2] < math.pi)
    assert X[-1, 2] == pytest.approx(6.0 - 2 * math.pi, abs=1e-9)


@pytest.mark.parametrize('dt, t_end, x0, match', [
    (0.0, 1.0, np.zeros(5), 'dt = 0.0'), (math.nan, 1.0, np.zeros(5), 'dt = nan'),
    (0.01, -1.0, np.zeros(5), 't_end = -1.0'), (0.01, 1.0, np.zeros(4), 'shape')])
def test_simulate_rejects_bad_arguments(dt, t_end, x0, match):
    with pytest.raises(ValueError, match=match):
        integrators.simulate(unicycle(), x0, np.zeros(2), dt, t_end)


def test_unicycle_outputs_come_from_the_saturated_input():
    robot = unicycle(v_max=0.5, w_max=1.0)
    x = np.array([0.3, 0.1, 0.2, 4.0, -5.0])
    np.testing.assert_allclose(robot.wheel_speeds(x, np.array([0.3, -0.6])),
                               [(0.3 + A * 0.6) / R, (0.3 - A * 0.6) / R], rtol=1e-14)
    np.testing.assert_allclose(robot.wheel_speeds(x, np.array([2.0, -3.0])),
                               [(0.5 + A * 1.0) / R, (0.5 - A * 1.0) / R], rtol=1e-14)
    np.testing.assert_allclose(robot.wheel_positions(x), [4.0, -5.0])
    assert robot.body_twist(x, np.array([0.3, -0.6])) == (0.3, 0.0, -0.6)
    assert robot.power(x, np.array([0.3, -0.6])) == (0.0, 0.0)  # kinematic: no energy flow
    with pytest.raises(ValueError, match='unicycle: wheel_speeds needs the input'):
        robot.wheel_speeds(x)


def test_first_order_outputs_and_rest_state():
    robot = first_order()
    x = np.array([0.3, 0.1, 0.2, 0.4, -0.5, 4.0, -5.0])
    np.testing.assert_allclose(robot.wheel_speeds(x), [(0.4 + A * 0.5) / R, (0.4 - A * 0.5) / R],
                               rtol=1e-14)
    np.testing.assert_allclose(robot.wheel_positions(x), [4.0, -5.0])
    assert robot.body_twist(x) == (0.4, 0.0, -0.5)
    np.testing.assert_allclose(robot.zero_velocity(x), [0.3, 0.1, 0.2, 0.0, 0.0, 4.0, -5.0])
