# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Invariants of the diff_drive_slip model (reference §3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import integrators, models

RNG = np.random.default_rng(5)


def slip_model(**params):
    return models.create('diff_drive_slip', **params)


@pytest.mark.parametrize('params', [{}, {'terrain': 'ice'}, {'cog_offset': 0.0},
                                    {'actuator': 'dc_motor'}])
def test_power_balance_with_slip_losses(params):
    robot = slip_model(**params)
    for _ in range(20):
        x = RNG.normal(size=len(robot.state_names)) * 0.5
        u = RNG.normal(size=2)
        dx, h = robot.f(x, u), 1e-7
        rate = (robot.energy(x + h * dx) - robot.energy(x - h * dx)) / (2 * h)
        supplied, dissipated = robot.power(x, u)
        assert dissipated >= -1e-12  # the tyres and friction only take energy
        assert rate == pytest.approx(supplied - dissipated, rel=1e-5, abs=1e-7)


def test_tyre_forces_stay_inside_the_friction_circle():
    robot = slip_model(friction_coefficient=0.3)
    limit = 0.3 * robot.wheel_load
    for _ in range(200):
        xm = list(RNG.normal(size=10) * 3)
        for fx, fy, _, _ in robot.tyre_forces(xm):
            assert math.hypot(fx, fy) <= limit * (1 + 1e-12)


def test_symmetric_straight_drive_stays_straight():
    robot = slip_model()
    _, X = integrators.simulate(robot, robot.default_state(), [0.2, 0.2], 1e-3, 2.0)
    assert np.max(np.abs(X[:, [1, 2, 4, 5]])) < 1e-12
    assert X[-1, 3] > 0.5


def test_on_ice_acceleration_is_bounded_by_mu_g():
    robot = slip_model(terrain='ice')  # μ = 0.1
    _, X = integrators.simulate(robot, robot.default_state(), [2.0, 2.0], 1e-3, 1.0)
    accel = np.diff(X[:, 3]) / 1e-3
    # Traction ≤ μ N on the driven wheels (the caster carries part of the weight).
    assert accel.max() <= 0.1 * 9.81 * (2 * robot.wheel_load) / (4.0 * 9.81) + 1e-9
    assert X[-1, 6] * 0.05 > 3 * X[-1, 3]  # the wheels spin far faster than the robot moves
    slip, _, forces = robot.wheel_slip(X[-1])
    assert slip[0] > 0.5 and forces[0][0] == pytest.approx(0.1 * robot.wheel_load)


def test_sharp_turn_on_ice_skids_sideways():
    def lateral_peak(terrain):
        robot = slip_model(terrain=terrain)
        x0 = robot.default_state()
        x0[3], x0[6], x0[7] = 1.0, 20.0, 20.0  # rolling at 1 m/s
        _, X = integrators.simulate(robot, x0, [-0.15, 0.15], 1e-3, 1.0)  # 3 N per wheel
        return np.max(np.abs(X[:, 4]))
    assert lateral_peak('ice') > 10 * lateral_peak('concrete')


def test_tends_to_the_no_slip_model_as_the_tyres_stiffen():
    params = dict(cog_offset=0.02, rolling_resistance=0.0, friction_coefficient=100.0)
    reference = models.create('diff_drive', cog_offset=0.02)
    u = [0.05, 0.08]
    _, R = integrators.simulate(reference, reference.default_state(), u, 1e-4, 1.0)
    errors = []
    for stiffness in (25.0, 100.0):
        robot = slip_model(longitudinal_stiffness=stiffness, cornering_stiffness=stiffness,
                           **params)
        _, X = integrators.simulate(robot, robot.default_state(), u, 1e-4, 1.0)
        errors.append(np.hypot(X[-1, 0] - R[-1, 0], X[-1, 1] - R[-1, 1]))
    assert errors[1] < errors[0] / 3  # O(1/stiffness)
    assert errors[1] < 2e-3


def test_mirror_symmetry():
    robot = slip_model()
    a = integrators.simulate(robot, robot.default_state(), [0.05, 0.12], 1e-3, 1.0)[1]
    b = integrators.simulate(robot, robot.default_state(), [0.12, 0.05], 1e-3, 1.0)[1]
    np.testing.assert_allclose(b[:, [0, 3]], a[:, [0, 3]], atol=1e-12)
    np.testing.assert_allclose(b[:, [1, 2, 4, 5]], -a[:, [1, 2, 4, 5]], atol=1e-12)
    np.testing.assert_allclose(b[:, [6, 8]], a[:, [7, 9]], atol=1e-12)


def test_caster_load_must_stay_below_the_weight():
    with pytest.raises(ValueError, match='cog_offset = 0.3: must be < caster_offset'):
        slip_model(cog_offset=0.3, caster_offset=0.2)
