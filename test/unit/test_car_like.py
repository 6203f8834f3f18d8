# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Invariants of the car_like model (reference §4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import integrators, models
from mr_dynamics.control import AxisLimits, InverseDynamicsController, TwistReference

RNG = np.random.default_rng(9)


def rolling(robot, speed, steer=0.0):
    x = robot.default_state()
    x[3], x[6] = speed, steer
    x[5] = speed * math.tan(steer) / robot.params.wheelbase
    return x


def test_steering_step_is_a_first_order_lag():
    robot = models.create('car_like')
    _, X = integrators.simulate(robot, robot.default_state(), [0.0, 0.5], 1e-3, 0.4)
    t = np.arange(len(X)) * 1e-3
    np.testing.assert_allclose(X[:, 6], 0.4 * 0.5 * (1 - np.exp(-t / 0.08)), atol=1e-9)


def test_steering_target_is_clamped_at_the_limit():
    robot = models.create('car_like')
    x = integrators.simulate(robot, robot.default_state(), [0.0, 5.0], 1e-3, 1.0)[1][-1]
    assert x[6] == pytest.approx(0.4, abs=1e-4)


def test_power_balance_in_the_dynamic_regime():
    robot = models.create('car_like', rolling_resistance=0.02)
    for _ in range(20):
        x = rolling(robot, RNG.uniform(1.0, 3.0), RNG.uniform(-0.3, 0.3))
        x[4], x[5] = RNG.normal(scale=0.1), RNG.normal(scale=0.5)
        u = np.array([RNG.normal(scale=0.2), RNG.normal()])
        dx, h = robot.f(x, u), 1e-7
        rate = (robot.energy(x + h * dx) - robot.energy(x - h * dx)) / (2 * h)
        supplied, dissipated = robot.power(x, u)
        assert dissipated >= -1e-12
        assert rate == pytest.approx(supplied - dissipated, rel=1e-6, abs=1e-8)


def test_kinematic_regime_conserves_the_4a_energy():
    """4a: d/dt[½(m + I_Q tan²ψ / L²) v²] = F_d v (constraint forces do no work)."""
    robot = models.create('car_like', wheel_inertia=0.0, torque={'reflected_inertia': 0.0})
    p = robot.params
    for _ in range(10):
        x = rolling(robot, RNG.uniform(-0.25, 0.25), RNG.uniform(-0.3, 0.3))
        u = np.array([RNG.normal(scale=0.2), RNG.normal()])
        dx = robot.f(x, u)
        v, steer, v_dot, steer_dot = x[3], x[6], dx[3], dx[6]
        ratio = robot.inertia_about_axle / p.wheelbase ** 2
        energy_rate = (p.mass + ratio * math.tan(steer) ** 2) * v * v_dot + \
            ratio * math.tan(steer) / math.cos(steer) ** 2 * steer_dot * v * v
        assert energy_rate == pytest.approx(u[0] / p.wheel_radius * v, rel=1e-9, abs=1e-12)


def test_constant_steering_circles_with_radius_l_over_tan_psi_at_low_speed():
    robot = models.create('car_like', rolling_resistance=0.0)
    steer = 0.3
    x0 = rolling(robot, 0.2, steer)
    _, X = integrators.simulate(robot, x0, [0.0, steer / 0.4], 1e-3, 3.0)
    assert X[-1, 3] == pytest.approx(0.2, rel=1e-9)  # no drive, no loss: speed kept
    assert X[-1, 5] == pytest.approx(0.2 * math.tan(steer) / 0.26, rel=1e-6)


def test_steady_cornering_matches_the_linear_bicycle_understeer_formula():
    params = dict(cog_offset=0.16, front_cornering_stiffness=30.0, rear_cornering_stiffness=90.0,
                  friction_coefficient=10.0, rolling_resistance=0.0)
    robot = models.create('car_like', **params)
    steer, speed = math.radians(5), 2.0
    x = rolling(robot, speed, steer)
    # Hold the speed with the drive torque that balances the front tyre's drag.
    for _ in range(3000):
        drag = robot.lateral_forces(x)[0] * math.sin(x[6])
        x = integrators.step(robot, x, [drag * 0.05 + 5.0 * (speed - x[3]) * 0.05,
                                        steer / 0.4], 1e-3)
    m, length, b = 3.0, 0.26, 0.16  # b: rear axle to G (l_r), d = L - b: G to front (l_f)
    understeer = (m / length) * (b / 30.0 - (length - b) / 90.0)  # K_us, reference §4
    assert understeer * speed ** 2 > 0.5 * length  # strongly understeering: a real test
    expected = x[3] * steer / (length + understeer * x[3] ** 2)
    assert x[5] == pytest.approx(expected, rel=0.01)


def test_stiff_tyres_tend_to_the_kinematic_bicycle():
    def yaw_rate(stiffness):
        robot = models.create('car_like', front_cornering_stiffness=stiffness,
                              rear_cornering_stiffness=stiffness, friction_coefficient=100.0,
                              rolling_resistance=0.0)
        x = integrators.simulate(robot, rolling(robot, 2.0, 0.1), [0.0, 0.25], 1e-4, 1.0)[1][-1]
        return x[5] / (x[3] * math.tan(x[6]) / 0.26)
    assert abs(yaw_rate(1e4) - 1.0) < abs(yaw_rate(100.0) - 1.0) / 10
    assert yaw_rate(1e4) == pytest.approx(1.0, abs=5e-3)


def test_starts_from_rest_and_mirror_symmetry():
    robot = models.create('car_like')
    a = integrators.simulate(robot, robot.default_state(), [0.1, 0.6], 1e-3, 3.0)[1]
    b = integrators.simulate(robot, robot.default_state(), [0.1, -0.6], 1e-3, 3.0)[1]
    assert a[-1, 3] > 1.0 and np.all(np.isfinite(a))
    np.testing.assert_allclose(b[:, [0, 3]], a[:, [0, 3]], atol=1e-12)
    np.testing.assert_allclose(b[:, [1, 2, 4, 5, 6]], -a[:, [1, 2, 4, 5, 6]], atol=1e-12)


def test_bridge_law_steers_for_the_yaw_rate_and_drives_the_speed():
    robot = models.create('car_like', torque={'effort_limit': 0.5})
    controller = InverseDynamicsController(robot, [10.0] * 3, [25.0] * 3)
    reference = TwistReference([AxisLimits(max_acceleration=1.0), AxisLimits(), AxisLimits()])
    x = robot.default_state()
    for _ in range(4000):
        reference.update([1.0, 0.0, 0.8], 1e-3)
        u = controller.compute(x, reference.value, reference.rate, 1e-3)
        x = integrators.step(robot, x, u, 1e-3)
    assert x[3] == pytest.approx(1.0, abs=0.01)
    assert x[5] == pytest.approx(0.8, rel=0.05)  # open-loop steering: understeer remains
    assert robot.steering_command_for(0.0, 0.5) == (0.0, False)  # not reachable at rest
    assert not robot.steering_command_for(0.2, 5.0)[1]  # beyond the steering limit


@pytest.mark.parametrize('params', [{'cog_offset': 0.3}, {'blend_speed_low': 1.0},
                                    {'max_steering_angle': 1.6}])
def test_bad_geometry_is_rejected(params):
    with pytest.raises(ValueError, match=f'car_like.{next(iter(params))} = '):
        models.create('car_like', **params)


def test_reverse_steering_turns_as_the_kinematic_bicycle_reversed():
    """0.1 rad at -1 m/s: yaw rate about v tan ψ / L = -0.39 rad/s (was 0: α_f near ±π)."""
    robot = models.create('car_like', rolling_resistance=0.0)
    x = integrators.simulate(robot, rolling(robot, -1.0, 0.1), [0.0, 0.25], 1e-3, 2.0)[1][-1]
    assert x[5] == pytest.approx(-1.0 * math.tan(0.1) / 0.26, rel=0.05)


def test_straight_reverse_has_no_lateral_acceleration():
    robot = models.create('car_like')
    dx = robot.f(rolling(robot, -2.0), np.array([0.0, 0.0]))
    assert dx[4] == 0.0 and dx[5] == 0.0  # was -7.85 m/s²: both tyres saturated sideways
    assert robot.slip_angles(rolling(robot, -2.0)) == (0.0, 0.0)


def test_stiff_tyres_in_reverse_turn_at_the_kinematic_rate():
    robot = models.create('car_like', front_cornering_stiffness=1e4, rear_cornering_stiffness=1e4,
                          friction_coefficient=100.0, rolling_resistance=0.0)
    x = integrators.simulate(robot, rolling(robot, -2.0, 0.1), [0.0, 0.25], 1e-4, 1.0)[1][-1]
    assert x[3] < -1.9  # still reversing
    assert x[5] == pytest.approx(x[3] * math.tan(x[6]) / 0.26, rel=5e-3)


def test_mirror_symmetry_in_reverse():
    robot = models.create('car_like')
    a = integrators.simulate(robot, rolling(robot, -1.5), [-0.05, 0.6], 1e-3, 2.0)[1]
    b = integrators.simulate(robot, rolling(robot, -1.5), [-0.05, -0.6], 1e-3, 2.0)[1]
    assert np.all(np.isfinite(a)) and abs(a[-1, 5]) > 0.5  # it turns
    np.testing.assert_allclose(b[:, [0, 3]], a[:, [0, 3]], atol=1e-12)
    np.testing.assert_allclose(b[:, [1, 2, 4, 5, 6]], -a[:, [1, 2, 4, 5, 6]], atol=1e-12)
