# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Inverse-dynamics velocity control (reference §8.9), offline against the models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import integrators, models
from mr_dynamics.control import (AxisLimits, default_gain, InverseDynamicsController,
                                 reachable_velocity, TwistReference, with_default_acceleration)

RNG = np.random.default_rng(3)
ROBOTS = [
    ('diff_drive', {}),
    ('diff_drive', {'cog_offset': 0.08, 'coulomb_friction': 0.02, 'rolling_resistance': 0.02}),
    ('diff_drive', {'actuator': 'dc_motor'}),
    ('diff_drive', {'actuator': 'dc_motor', 'motor': {'armature_inductance': 1e-3}}),
    ('first_order', {}),
]


def controller_for(model, gain=20.0):
    return InverseDynamicsController(model, [gain] * 3, [gain * gain / 4] * 3)


@pytest.mark.parametrize('kind, params', ROBOTS)
def test_unsaturated_inputs_reproduce_the_desired_twist_rate(kind, params):
    model = models.create(kind, **params)
    controller = controller_for(model)
    low, high = model.input_limits()
    # With inductance the voltages are the quasi-static ones: check them on the L = 0 motor.
    quasi = models.create(kind, **{**params, 'motor': {}}) if 'motor' in params else model
    for _ in range(10):
        x = model.default_state()
        x[3], x[4] = RNG.normal(scale=0.2), RNG.normal(scale=1.0)
        rate = np.array([RNG.normal(), 0.0, RNG.normal(scale=3.0)])
        u = controller.inputs_for_rate(x, rate)
        assert np.all(low < u) and np.all(u < high)  # unsaturated
        achieved = quasi.twist_rate(x[:len(quasi.state_names)], u)
        np.testing.assert_allclose(achieved, rate, atol=1e-9)


def test_reference_model_formula_for_the_diff_drive():
    """τ_r,l = (r/2)(F_d ± T_d/a); F_d = m_v v̇ - m b ω² + β_v v, T_d = I_ω ω̇ + m b v ω + β_ω ω.

    (reference §8.9)
    """
    model = models.create('diff_drive', cog_offset=0.05)
    x = model.default_state()
    x[3], x[4] = 0.4, 1.5
    v_dot, w_dot = 0.7, -2.0
    r, a, beta, mb = 0.05, 0.14, 5e-3, 4.0 * 0.05
    force = model.effective_mass * v_dot - mb * 1.5 ** 2 + 2 * beta / r ** 2 * 0.4
    torque = model.effective_inertia * w_dot + mb * 0.4 * 1.5 + 2 * a * a * beta / r ** 2 * 1.5
    expected = [r / 2 * (force - torque / a), r / 2 * (force + torque / a)]
    u = controller_for(model).inputs_for_rate(x, [v_dot, 0.0, w_dot])
    np.testing.assert_allclose(u, expected, rtol=1e-9)


def closed_loop(model, target, limits, t_end=2.0, dt=1e-3):
    controller = controller_for(model, default_gain(model, 0))
    reference = TwistReference(limits)
    x = model.default_state()
    speeds = []
    for _ in range(int(t_end / dt)):
        reference.update(target, dt)
        u = controller.compute(x, reference.value, reference.rate, dt)
        x = model.wrap(integrators.step(model, x, u, dt))
        speeds.append(model.body_twist(x))
    return np.array(speeds)


@pytest.mark.parametrize('kind, params', ROBOTS)
def test_speed_step_follows_the_acceleration_limit_without_overshoot(kind, params):
    model = models.create(kind, **params)
    limits = [AxisLimits(max_acceleration=1.0), AxisLimits(), AxisLimits(max_acceleration=4.0)]
    speeds = closed_loop(model, [0.5, 0.0, 1.0], limits)
    t = np.arange(1, len(speeds) + 1) * 1e-3
    reached = t[np.argmax(np.abs(speeds[:, 0] - 0.5) < 0.01)]
    assert reached < 0.5 + 0.15  # the ramp takes 0.5 s
    assert speeds[:, 0].max() < 0.5 * 1.05
    assert speeds[-1, 0] == pytest.approx(0.5, abs=1e-3)
    assert speeds[-1, 2] == pytest.approx(1.0, abs=1e-3)


def test_saturation_scales_inputs_together_and_freezes_the_integrator():
    model = models.create('diff_drive', torque={'effort_limit': 0.2})
    controller = controller_for(model)
    x = model.default_state()
    u = controller.compute(x, np.array([2.0, 0.0, 1.0]), np.zeros(3), 1e-3)
    assert controller.saturated and np.max(np.abs(u)) == pytest.approx(0.2)
    free = controller.inputs_for_rate(x, 20.0 * np.array([2.0, 0.0, 1.0]))
    np.testing.assert_allclose(np.divide(u, u[1]), np.divide(free, free[1]))  # curvature kept
    assert not any(controller.integral)


def test_limits_clamp_velocity_and_rate():
    reference = TwistReference([AxisLimits(max_velocity=0.3, max_acceleration=1.0,
                                           max_deceleration=2.0), AxisLimits(),
                                AxisLimits(max_velocity=1.0, min_velocity=-0.5)])
    for _ in range(1000):
        reference.update([0.5, 0.2, -3.0], 1e-3)
    assert reference.value == pytest.approx([0.3, 0.2, -0.5])
    reference.update([0.0, 0.0, 0.0], 0.01)
    assert reference.value[0] == pytest.approx(0.3 - 0.02)  # decelerating at 2 m/s²
    assert math.isinf(AxisLimits().rate_limit(0.0, 1.0))


def test_bounds_fill_in_what_an_unset_limit_means():
    assert AxisLimits().bounds() == (-math.inf, math.inf, math.inf, math.inf)
    assert AxisLimits(max_velocity=1.0, min_velocity=-0.5, max_acceleration=2.0).bounds() == \
        (-0.5, 1.0, 2.0, 2.0)  # deceleration unset: the acceleration limit
    assert AxisLimits(max_velocity=1.0, max_deceleration=3.0).bounds() == \
        (-1.0, 1.0, math.inf, 3.0)  # min_velocity unset: -max_velocity


@pytest.mark.parametrize('kind', [k for k in models.KINDS if not models.create(k).balancing])
def test_the_law_takes_lists_or_arrays_and_gives_the_same_plain_floats(kind):
    """The per-tick path is float arithmetic: lists in (the bridge's), floats out, as on arrays."""
    model = models.create(kind)
    on_lists, on_arrays = controller_for(model), controller_for(model)
    x = model.moving_state((0.3, 0.1, 0.4))
    reference, rate = [0.35, 0.05, 0.3], [0.0, 0.0, 0.0]
    for tick in range(5):
        u = on_lists.compute(x.tolist(), reference, rate, 1e-3, fresh_matrix=tick == 0)
        expected = on_arrays.compute(x, np.array(reference), np.array(rate), 1e-3,
                                     fresh_matrix=tick == 0)
        assert u == expected and all(type(v) is float for v in u), tick
        x = model.wrap(integrators.step(model, x, u, 1e-3))
    assert on_lists.integral == on_arrays.integral


def test_the_pseudo_inverse_is_redone_only_when_the_map_changes():
    """The diff drive's map is the same at every state (to rounding), car_like's steers."""
    diff = controller_for(models.create('diff_drive'))
    diff.update_matrix(diff.model.moving_state((0.3, 0.0, 0.4)))
    first = diff.inverse_map
    moved = diff.model.moving_state((-0.5, 0.0, -1.0))
    diff.update_matrix(moved)
    assert diff.inverse_map is first  # kept: no SVD
    a, _ = diff.affine(moved)
    np.testing.assert_allclose(first, np.linalg.pinv(a[diff.rate_rows][:, diff.drive_inputs]),
                               rtol=1e-12)
    car = models.create('car_like')
    controller = controller_for(car)
    x = car.moving_state((0.5, 0.0, 0.0))
    controller.update_matrix(x)
    straight = controller.inverse_map
    x[car.state_names.index('steering_angle')] = 0.3
    controller.update_matrix(x)
    a, _ = controller.affine(x)
    steered = np.linalg.pinv(a[controller.rate_rows][:, controller.drive_inputs])
    np.testing.assert_allclose(controller.inverse_map, steered, rtol=1e-12)
    assert not np.allclose(steered, straight)


def test_default_gain_is_bounded_by_the_actuators():
    weak = models.create('diff_drive', torque={'effort_limit': 0.01})
    assert default_gain(models.create('diff_drive', torque={'effort_limit': 10.0}), 0) == 50.0
    assert 2.0 <= default_gain(weak, 0) < 50.0
    assert default_gain(models.create('diff_drive'), 1) == 0.0  # vy is not controllable


def test_unset_acceleration_defaults_to_nav2_capped_by_the_actuators():
    model = models.create('diff_drive', torque={'effort_limit': 2.88})
    assert with_default_acceleration(AxisLimits(), model, 0).max_acceleration == 2.5
    assert with_default_acceleration(AxisLimits(), model, 2).max_acceleration == 3.2
    weak = models.create('diff_drive', torque={'effort_limit': 0.02})
    authority = 2 * 0.02 / 0.05 / weak.effective_mass  # both wheels at the torque limit
    assert with_default_acceleration(AxisLimits(), weak, 0).max_acceleration == \
        pytest.approx(0.5 * authority)
    assert with_default_acceleration(AxisLimits(max_acceleration=1.0), model, 0) \
        .max_acceleration == 1.0
    assert math.isnan(with_default_acceleration(AxisLimits(), model, 1).max_acceleration)


def test_slip_robot_is_controlled_through_its_no_slip_equivalent():
    model = models.create('diff_drive_slip', torque={'effort_limit': 2.88})
    limits = [AxisLimits(max_acceleration=1.0), AxisLimits(), AxisLimits(max_acceleration=2.0)]
    speeds = closed_loop(model, [0.3, 0.0, 0.5], limits)
    assert speeds[-1, 0] == pytest.approx(0.3, abs=3e-3)
    assert speeds[-1, 2] == pytest.approx(0.5, abs=5e-3)


def test_reachable_velocity_is_the_steady_speed_at_the_input_limits():
    # Torque source: β ω = τ_max per wheel, v = r τ_max / β.
    assert reachable_velocity(models.create('diff_drive'), 0) == pytest.approx(
        0.05 * 2.88 / 5e-3, rel=1e-9)
    # DC motor: η N K_t (V - K_e N ω) / R_a = (N² b_m + β) ω (reference §8.2 motor).
    drive = 0.8 * 30 * 0.02 / 2.0
    wheel = drive * 12.0 / (drive * 0.02 * 30 + 30 ** 2 * 1e-6 + 5e-3)
    dc = models.create('diff_drive', actuator='dc_motor')
    assert reachable_velocity(dc, 0) == pytest.approx(0.05 * wheel, rel=1e-9)
    assert reachable_velocity(dc, 2) == pytest.approx(0.05 * wheel / 0.14, rel=1e-6)
    assert reachable_velocity(dc, 1) == 0.0  # no sideways motion
    assert reachable_velocity(models.create('first_order'), 0) == pytest.approx(1.0)
    assert [reachable_velocity(models.create('unicycle'), axis) for axis in range(3)] == \
        [1.0, 0.0, 4.0]
    car = models.create('car_like', actuator='dc_motor')
    assert reachable_velocity(models.create('car_like'), 0) == math.inf  # nothing opposes it
    assert reachable_velocity(car, 2) == pytest.approx(
        reachable_velocity(car, 0) * math.tan(0.4) / 0.26, rel=1e-6)
    strafe = models.create('mecanum4', actuator='dc_motor')
    assert 0.5 < reachable_velocity(strafe, 1) < 1.0  # the motors' no-load 1 m/s, less losses


def test_a_nan_target_is_refused_and_the_reference_is_unchanged():
    reference = TwistReference([AxisLimits(max_velocity=1.0, max_acceleration=2.0)] * 3)
    reference.update([0.5, 0.0, 0.2], 0.01)
    before = (list(reference.value), list(reference.rate))
    with pytest.raises(ValueError, match=r'target = \[0\.5, nan, 0\.2\]'):
        reference.update([0.5, math.nan, 0.2], 0.01)
    assert (reference.value, reference.rate) == before
