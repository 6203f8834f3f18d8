# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Integrator order and API."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from mr_dynamics import integrators, models
from mr_dynamics.models import one_wheel_equations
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


#: Every kind that declares a fused RK4 step, with its default parameters.
FUSED_KINDS = [(kind, {}) for kind in models.KINDS
               if models.create(kind).fused_stepper('rk4', False) is not None]
#: Configurations whose fused steppers take other branches: actuator, friction, saturation.
FUSED_BRANCHES = [
    ('diff_drive', {'actuator': 'dc_motor', 'coulomb_friction': 0.02}),
    ('diff_drive', {'rolling_resistance': 0.02, 'torque': {'effort_limit': math.inf}}),
    ('first_order', {'linear_gain': 1.3, 'angular_time_constant': 0.05}),
    ('diff_drive_slip', {'torque': {'effort_limit': math.inf}, 'friction_coefficient': 0.3}),
    ('diff_drive_slip', {'actuator': 'dc_motor'}),
    ('omni3', {'torque': {'effort_limit': math.inf}}), ('mecanum4', {'actuator': 'dc_motor'})]


def test_the_fused_kinds_are_found():
    assert {'diff_drive', 'unicycle', 'omni3'} <= {kind for kind, _ in FUSED_KINDS}


@pytest.mark.parametrize('kind, params', FUSED_KINDS + FUSED_BRANCHES)
@pytest.mark.parametrize('wrap', [False, True])
def test_fused_steppers_give_the_reference_loops_doubles(kind, params, wrap):
    robot = models.create(kind, **params)
    assert robot.fused_stepper('rk4', wrap) is not None
    rng = np.random.default_rng(11)
    high = robot.input_limits()[1]
    limits = np.where(np.isfinite(high), high, 0.5)  # unlimited torques: 1.5 × 0.5 N·m
    advance = integrators.list_stepper(robot, 'rk4', wrap=wrap)
    held = (1.5 * limits).tolist()  # saturated, and the same objects step after step
    x = robot.moving_state((0.8, 0.0, -2.5)).tolist()
    x[2] = math.copysign(math.pi - 0.01, robot.f_list(x, held)[2])  # about to pass ±π
    y, turned = x, 0.0
    for k in range(300):
        # Held, then fresh objects of equal values, then new values each step (a servo's).
        u = held if k < 100 else list(held) if k < 200 else \
            (rng.uniform(-1.5, 1.5, limits.size) * limits).tolist()
        x, before = advance(x, u, 1e-3), y[2]
        y = integrators._rk4_list(robot.f_list, y, u, 1e-3)
        if wrap:
            y[2] = models.wrap_angle(y[2])
        assert x == y, f'step {k}'
        turned = max(turned, abs(y[2] - before))
    assert (turned > math.pi) == wrap  # yaw went past ±π: a wrap shows as a jump of 2π


def test_a_step_that_cannot_be_computed_is_refused_naming_it():
    # ω diverges (RK4 at 1 ms on a 10 µs time constant); a stage's yaw becomes inf, cos(inf)
    robot = models.create('first_order', angular_time_constant=1e-5)
    with pytest.raises(ValueError, match=r'first_order: step \d+ \(from t = 0\.0\d+ s\) '
                                         r'cannot be computed \(math domain error\)'):
        integrators.simulate(robot, robot.default_state(), np.array([0.0, 1.0]), 1e-3, 1.0)


@pytest.mark.parametrize('kind', models.KINDS)
def test_simulate_refuses_bad_inputs_naming_them(kind):
    robot = models.create(kind)
    x0, m = robot.default_state(), len(robot.input_names)
    bad = [(np.zeros(m + 1), f'u = {[0.0] * (m + 1)!r}'), (np.zeros(m - 1), 'u = '),
           (np.full(m, math.nan), 'finite inputs'), (0.0, 'u = 0.0'),
           (lambda t, x: np.zeros(m + 1), 'u(0 s, x) = ')]
    for u, named in bad:
        with pytest.raises(ValueError, match=re.escape(named)):
            integrators.simulate(robot, x0, u, 1e-3, 0.01)
    for t_end in (math.inf, math.nan, -1.0):
        with pytest.raises(ValueError, match='t_end'):
            integrators.simulate(robot, x0, np.zeros(m), 1e-3, t_end)
    x0[0] = math.nan
    with pytest.raises(ValueError, match='x0 = '):
        integrators.simulate(robot, x0, np.zeros(m), 1e-3, 0.01)


def test_a_fused_stepper_follows_a_changed_step_size():
    robot = models.create('unicycle')
    advance = integrators.list_stepper(robot, 'rk4')
    x, u = robot.default_state().tolist(), [0.5, 1.0]
    for dt in (1e-3, 2e-3, 1e-3):
        assert advance(x, u, dt) == integrators._rk4_list(robot.f_list, x, u, dt)


def test_wrapping_steppers_wrap_what_the_model_wraps():
    for kind in models.KINDS:
        robot = models.create(kind)
        x0, u = driving_start(robot)
        x0[robot.pose_indices[2]] = math.pi - 1e-4  # about to turn past +π
        for method in integrators.METHODS:
            plain = integrators.list_stepper(robot, method)(x0.tolist(), u.tolist(), 0.05)
            wrapped = integrators.list_stepper(robot, method, wrap=True)(
                x0.tolist(), u.tolist(), 0.05)
            assert wrapped == robot.wrap(np.array(plain)).tolist(), (kind, method)


def test_one_wheel_dynamics_are_the_generated_equations_to_rounding():
    rng = np.random.default_rng(4)
    for params in ({}, {'rolling_resistance': 0.04}):
        robot = models.create('one_wheel', **params)
        for _ in range(200):
            x = rng.normal(0.0, 3.0, 10)
            x[3] = rng.uniform(-1.3, 1.3)  # lean within ±75°
            u = rng.normal(0.0, 1.5, 2)
            lean, yaw_rate, lean_rate, spin_rate = x[3], x[6], x[7], x[8]
            sin_lean, cos_lean = math.sin(lean), math.cos(lean)
            u3 = yaw_rate * cos_lean
            drive, reaction = np.clip(u, -2.0, 2.0)
            u1_dot, u2_dot, u3_dot, u4_dot = one_wheel_equations.accelerations(
                lean, lean_rate, spin_rate + yaw_rate * sin_lean, u3, x[9], drive, reaction,
                robot.rolling_torque(spin_rate), robot._constants)
            yaw_accel = (u3_dot + u3 * sin_lean * lean_rate / cos_lean) / cos_lean
            expected = [yaw_accel, u1_dot, u2_dot - yaw_accel * sin_lean
                        - yaw_rate * cos_lean * lean_rate, u4_dot]
            got = robot.f_list(x.tolist(), u.tolist())[6:]
            np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize('kind', models.KINDS)
def test_simulation_readings_are_those_of_the_last_odometry_update(kind):
    robot = models.create(kind)
    x0, u = driving_start(robot)
    sim = Simulation(robot, robot.wheel_joint_names, 1e-3, command_timeout=10.0,
                     odometry_every=5)
    sim.x = x0
    sim.hold(u)
    for _ in range(5):
        assert sim.step()
    at_update, applied = sim.x.copy(), sim.applied_input()
    sim.hold(-u)  # a new command and two more steps before anyone reads
    assert sim.step() and sim.step()
    assert sim.joint_positions.tolist() == robot.wheel_positions(at_update).tolist()
    assert sim.joint_velocities.tolist() == robot.wheel_speeds(at_update, applied).tolist()
    assert sim.joint_positions.tolist() != robot.wheel_positions(sim.x).tolist()


def test_fused_rk4_writes_out_the_reference_rk4():
    # A damped oscillator driven by u, with a state (its energy-like integral) that feeds
    # nothing back: the written-out step has the reference loop's doubles.
    advance = models.base.fused_rk4(
        ('q', 'p', 'e'), ('p{k}', 'acc{k}', 'p{k} * p{k}'), (0, 1),
        ['acc{k} = force - stiffness * q{k} - 0.3 * p{k}'], {'stiffness': 4.0},
        prelude=['force = 2.0 * u[0]'])

    def f(x, u):
        return [x[1], 2.0 * u[0] - 4.0 * x[0] - 0.3 * x[1], x[1] * x[1]]
    x = y = [1.0, -0.5, 0.0]
    for _ in range(100):
        x, y = advance(x, [0.7], 0.01), integrators._rk4_list(f, y, [0.7], 0.01)
        assert x == y
    assert x[2] > 0.0
