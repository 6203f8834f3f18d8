# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Integrator order and API."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import integrators, models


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
