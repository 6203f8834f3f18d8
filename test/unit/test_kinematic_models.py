# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Unicycle and first-order velocity models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import integrators, models
from mr_dynamics.models.unicycle import exact_step


@pytest.mark.parametrize('v, omega', [(0.5, 0.8), (0.3, 0.0), (-0.2, -1.5)])
def test_unicycle_rk4_follows_the_exact_arc(v, omega):
    robot = models.create('unicycle')
    t, X = integrators.simulate(robot, robot.default_state(), [v, omega], 1e-3, 2.0)
    expected = exact_step(robot.default_state(), v, omega, 2.0)
    np.testing.assert_allclose(np.unwrap(X[:, 2])[-1], expected[2], atol=1e-12)
    np.testing.assert_allclose(X[-1, :2], expected[:2], atol=1e-12)
    a, r = 0.14, 0.05
    np.testing.assert_allclose(X[-1, 3:], [(v - a * omega) * 2 / r, (v + a * omega) * 2 / r],
                               atol=1e-10)


def test_unicycle_needs_the_input_for_its_twist():
    robot = models.create('unicycle', max_linear_velocity=0.4)
    with pytest.raises(ValueError, match='kinematic'):
        robot.body_twist(robot.default_state())
    assert robot.body_twist(robot.default_state(), np.array([1.0, 0.2])) == (0.4, 0.0, 0.2)


def test_first_order_step_response_reaches_63_percent_at_the_time_constant():
    robot = models.create('first_order', linear_time_constant=0.05, linear_gain=0.5,
                          angular_time_constant=0.1, angular_gain=2.0)
    t, X = integrators.simulate(robot, robot.default_state(), [1.0, 0.5], 1e-3, 1.0)
    assert X[50, 3] == pytest.approx(0.5 * (1 - math.exp(-1)), rel=1e-9)
    assert X[100, 4] == pytest.approx(1.0 * (1 - math.exp(-1)), rel=1e-9)
    assert X[-1, 3] == pytest.approx(0.5, rel=1e-6)


def test_first_order_power_balance():
    robot = models.create('first_order')
    x, u = np.array([0, 0, 0, 0.3, -0.4, 0, 0]), np.array([0.7, 0.2])
    dx = robot.f(x, u)
    rate = robot.params.mass * x[3] * dx[3] + robot.params.inertia * x[4] * dx[4]
    assert rate == pytest.approx(np.subtract(*robot.power(x, u)), rel=1e-12)


def test_first_order_energy_defaults_are_the_reference_robots_effective_values():
    """m_v = m + 2 I_0/r², I_ω = I_G + m b² + 2 a² I_0/r² (reference §2, §8.6)."""
    m, i_g, b, r, a, i_0 = 4.0, 0.0558, 0.0255, 0.05, 0.14, 3.75e-4 + 30 ** 2 * 1e-6
    params = models.create('first_order').params
    assert params.mass == pytest.approx(m + 2 * i_0 / r ** 2, abs=1e-9)  # 5.02 kg
    assert params.inertia == pytest.approx(i_g + m * b * b + 2 * a * a * i_0 / r ** 2, abs=1e-4)
    drive = models.create('diff_drive')
    assert (params.mass, params.inertia) == pytest.approx(
        (drive.effective_mass, drive.effective_inertia), abs=1e-4)


@pytest.mark.parametrize('kind', ['first_order', 'unicycle'])
def test_commands_beyond_the_default_limits_are_saturated(kind):
    robot = models.create(kind)
    x = integrators.simulate(robot, robot.default_state(), [1e12, -1e12], 1e-3, 1.0)[1][-1]
    low, high = robot.input_limits()
    np.testing.assert_allclose(high, [1.0, 4.0])
    np.testing.assert_allclose(robot.body_twist(x, np.array([1e12, -1e12])), [1.0, 0.0, -4.0],
                               rtol=1e-6)


@pytest.mark.parametrize('v', [1e308, -1e308, 5e-324, 1e-310, 0.7])
def test_unicycle_fused_step_has_the_reference_doubles_at_the_ends_of_the_float_range(v):
    # The middle stages' rates are summed as 4.0 * k: exact even where k + k overflows or k is
    # subnormal, so the step is the reference RK4's there too.
    robot = models.create('unicycle', max_linear_velocity=math.inf)
    advance = integrators.list_stepper(robot, 'rk4', wrap=True)
    for yaw in (0.3, -2.9, 1e-300):
        for omega in (0.0, 2.5, -4.0):
            x, u = [1.0, -2.0, yaw, 0.0, 0.0], [v, omega]
            expected = integrators._rk4_list(robot.f_list, x, u, 1e-3)
            expected[2] = models.wrap_angle(expected[2])
            assert advance(x, u, 1e-3) == expected, (yaw, omega)
