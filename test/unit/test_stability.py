# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Fixed-step stability limits and speed bounds (mr_dynamics.stability)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import integrators, models, stability
from mr_dynamics.control import reachable_velocity


@pytest.mark.parametrize('tau', [0.01, 0.5])
def test_first_order_limits_are_the_textbook_ones(tau):
    """λ = -1/τ: RK4 is stable up to dt = 2.785 τ, Euler up to 2 τ."""
    robot = models.create('first_order', linear_time_constant=tau, angular_time_constant=tau)
    assert stability.max_stable_dt(robot, 'rk4') == pytest.approx(2.785 * tau, rel=1e-3)
    assert stability.max_stable_dt(robot, 'euler') == pytest.approx(2.0 * tau, rel=1e-6)


@pytest.mark.parametrize('kind', models.KINDS)
def test_one_millisecond_rk4_is_stable_for_every_default_robot(kind):
    assert stability.max_stable_dt(models.create(kind), 'rk4') > 1e-3


def velocity_gap(robot, x, u, dt, steps=200):
    """Largest gap of the velocity states between a run from x and one from x perturbed."""
    advance = integrators.model_stepper(robot, 'rk4')
    velocities = list(robot.velocity_indices())
    a, b = np.array(x, dtype=float), np.array(x, dtype=float)
    b[velocities] += 1e-6 * (1.0 + np.abs(b[velocities]))
    gap0 = np.max(np.abs(b - a)[velocities])
    for _ in range(steps):
        a, b = advance(a, u, dt), advance(b, u, dt)
        if not np.all(np.isfinite(b)):
            return math.inf
    return np.max(np.abs(b - a)[velocities]) / gap0


# Kinds whose limit is a decaying mode near a slowly varying state (the holonomic kinds' and the
# slip model's limits come from states the inputs leave within a few steps).
@pytest.mark.parametrize('kind, params', [('car_like', {}), ('diff_drive', {}),
                                          ('diff_drive', {'actuator': 'dc_motor'}),
                                          ('first_order', {})])
def test_below_the_limit_stays_bounded_and_beyond_it_grows(kind, params):
    robot = models.create(kind, **params)
    dt, x, u = stability.limiting_point(robot, 'rk4')
    assert math.isfinite(dt)  # every dynamic kind is stiffness-limited
    assert velocity_gap(robot, x, u, 0.8 * dt) < 10.0
    assert velocity_gap(robot, x, u, 1.5 * dt) > 100.0


def test_kinematic_models_are_not_limited():
    assert stability.max_stable_dt(models.create('unicycle'), 'euler') == math.inf


def test_stable_step_of_single_eigenvalues():
    assert stability.stable_step(-10.0 + 0j, 'euler') == pytest.approx(0.2)
    assert stability.stable_step(0.0 + 5j, 'rk4') == math.inf  # marginal: does not limit
    # Damped oscillation: RK4 reaches the imaginary-axis bound 2√2 / |λ| nearly.
    assert stability.stable_step(-1e-3 + 100j, 'rk4') == pytest.approx(2 * math.sqrt(2) / 100,
                                                                       rel=1e-3)
    with pytest.raises(ValueError, match="method = 'rk45'"):
        stability.max_stable_dt(models.create('diff_drive'), 'rk45')


@pytest.mark.parametrize('kind', models.KINDS)
def test_speed_bound_is_far_above_the_reachable_speeds(kind):
    robot = models.create(kind)
    bound = stability.speed_bound(robot)
    reach = [reachable_velocity(robot, axis) for axis in range(3)]
    assert bound == pytest.approx(10.0 * max(reach))
    if all(math.isfinite(r) for r in reach):
        _, high = robot.input_limits()
        x = integrators.simulate(robot, robot.default_state(), high, 1e-3, 2.0)[1][-1]
        assert max(abs(v) for v in robot.body_twist(x, high)) < bound / 10.0 * (1 + 1e-6)


def test_stiffness_limit_ignores_the_slow_growth_of_oscillations():
    robot = models.create('diff_drive')
    # Euler amplifies the lightly damped rotating-frame modes at high speed a little each step,
    # but no decaying mode is stiff at 1 ms: the simulator warns instead of refusing.
    assert stability.max_stable_dt(robot, 'euler') < 1e-3
    assert stability.max_stable_dt(robot, 'euler', oscillatory=False) > 1e-2
    first = models.create('first_order', linear_time_constant=0.01, angular_time_constant=0.5)
    # A real eigenvalue: both limits are 2 τ.
    assert stability.max_stable_dt(first, 'euler', oscillatory=False) == \
        pytest.approx(0.02, rel=1e-6)
    assert stability.max_stable_dt(first, 'euler') == pytest.approx(0.02, rel=1e-6)
