# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Integrator order and API."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import integrators, models
from mr_dynamics.simulation import Simulation


def end_error(method, dt, robot, u, reference):
    x0 = robot.default_state()
    x0[3:5] = 0.5, 2.0
    x = integrators.simulate(robot, x0, u, dt, 1.0, method=method)[1][-1]
    return np.max(np.abs(x[:5] - reference[:5]))


@pytest.mark.parametrize('method, ratio', [('rk4', 16.0), ('euler', 2.0)])
def test_error_falls_with_the_order_of_the_method(method, ratio):
    robot = models.create('diff_drive', cog_offset=0.05)
    u = np.array([0.3, -0.1])  # constant: a time-varying input held per step is first order

    x0 = robot.default_state()
    x0[3:5] = 0.5, 2.0
    reference = integrators.simulate(robot, x0, u, 1e-4, 1.0)[1][-1]
    coarse = end_error(method, 0.02, robot, u, reference)
    fine = end_error(method, 0.01, robot, u, reference)
    assert coarse / fine == pytest.approx(ratio, rel=0.15)


def test_step_accepts_a_plain_function():
    x = integrators.step(lambda x, u: -x + u, np.array([1.0]), np.array([0.0]), 0.1)
    assert x[0] == pytest.approx(math.exp(-0.1), rel=1e-6)


def test_simulate_rejects_bad_arguments():
    robot = models.create('diff_drive')
    with pytest.raises(ValueError, match='method'):
        integrators.simulate(robot, robot.default_state(), [0, 0], 1e-3, 1.0, method='rk45')
    with pytest.raises(ValueError, match='dt'):
        integrators.simulate(robot, robot.default_state(), [0, 0], 0.0, 1.0)
    with pytest.raises(ValueError, match='7 states'):
        integrators.simulate(robot, np.zeros(5), [0, 0], 1e-3, 1.0)


def test_simulate_time_grid_and_callable_input():
    robot = models.create('unicycle')
    seen = []

    def u(t, x):
        seen.append(t)
        return np.array([1.0, 0.0])

    t, X = integrators.simulate(robot, robot.default_state(), u, 0.01, 0.1)
    assert len(t) == 11 and t[-1] == pytest.approx(0.1)
    assert seen == pytest.approx(list(t[:-1]))
    assert X[-1, 0] == pytest.approx(0.1)


def driving_start(robot):
    """A moving start (balancing kinds roll self-stable) and inputs at 30 % of the limits."""
    x0 = robot.moving_state((2.0, 0.0, 0.0)) if robot.balancing else \
        robot.moving_state((0.4, 0.0, 1.5))
    u = np.zeros(len(robot.input_names)) if robot.balancing else 0.3 * robot.input_limits()[1]
    return x0, u


@pytest.mark.parametrize('kind', models.KINDS)
@pytest.mark.parametrize('method', integrators.METHODS)
def test_unrolled_steppers_give_the_reference_loops_doubles(kind, method):
    robot = models.create(kind)
    x0, u = driving_start(robot)
    reference = {'rk4': integrators._rk4_list, 'euler': integrators._euler_list}[method]
    advance = integrators.list_stepper(robot, method)
    x = y = x0.tolist()
    for _ in range(50):
        x = advance(x, u.tolist(), 1e-3)
        y = reference(robot.f_list, y, u.tolist(), 1e-3)
    assert x == y


@pytest.mark.parametrize('kind', models.KINDS)
def test_simulate_and_simulation_steps_give_the_same_doubles(kind):
    robot = models.create(kind)
    x0, u = driving_start(robot)
    _, X = integrators.simulate(robot, x0, u, 1e-3, 0.5)
    sim = Simulation(robot, robot.wheel_joint_names, 1e-3, command_timeout=10.0,
                     odometry_every=7)
    sim.x = x0
    sim.hold(u)
    states = [sim.x.tolist()]
    for _ in range(500):
        assert sim.step()
        states.append(sim.x.tolist())
    assert np.array(states).tobytes() == X.tobytes()
    assert not np.array_equal(X[0], X[-1])  # the robot moved
