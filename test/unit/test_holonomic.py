# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Invariants of the omni3 and mecanum4 models (reference §5, §6)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import integrators, models

RNG = np.random.default_rng(11)
DT = 1e-3


def test_mecanum_jacobian_is_example_3_4():
    robot = models.create('mecanum4')
    k = 0.20 + 0.18
    expected = np.array([[1, -1, -k], [1, 1, k], [1, 1, -k], [1, -1, k]]) / 0.05
    np.testing.assert_allclose(robot.J, expected, atol=1e-12)
    twist = np.array([0.3, -0.2, 0.7])
    wheels = robot.inverse_kinematics(twist)
    assert wheels[0] + wheels[1] - wheels[2] - wheels[3] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(robot.forward_kinematics(wheels), twist, atol=1e-12)


@pytest.mark.parametrize('kind', ['mecanum4', 'omni3'])
@pytest.mark.parametrize('actuator', [{}, {'actuator': 'dc_motor'},
                                      {'actuator': 'dc_motor',
                                       'motor': {'armature_inductance': 1e-3}}])
def test_power_balance(kind, actuator):
    robot = models.create(kind, friction_x=0.3, friction_yaw=0.01, **actuator)
    for _ in range(10):
        x = RNG.normal(size=len(robot.state_names))
        u = RNG.normal(size=len(robot.input_names))
        dx, h = robot.f(x, u), 1e-6
        rate = (robot.energy(x + h * dx) - robot.energy(x - h * dx)) / (2 * h)
        assert rate == pytest.approx(np.subtract(*robot.power(x, u)), rel=1e-7, abs=1e-9)


def test_mecanum_pure_strafe_stays_pure_and_reaches_the_closed_form_speed():
    robot = models.create('mecanum4')
    tau = 0.02
    t, X = integrators.simulate(robot, robot.default_state(), [-tau, tau, tau, -tau], DT, 25.0)
    assert np.max(np.abs(X[:, [0, 2, 3, 5]])) < 1e-12  # no x motion, no rotation
    # v_y = F_y r² / (4 β) with F_y = 4 τ / r (reference §6, textbook eq. 3.90).
    assert X[-1, 4] == pytest.approx(tau * 0.05 / 2e-3, rel=1e-3)
    assert X[-1, 1] > 0  # left strafe: +y


def test_mecanum_null_space_torques_do_nothing():
    robot = models.create('mecanum4')
    x = robot.default_state()
    x[3:6] = 0.2, -0.1, 0.3
    base = robot.f(x, np.zeros(4))
    pushed = robot.f(x, 0.5 * np.array([1.0, 1.0, -1.0, -1.0]))
    np.testing.assert_allclose(pushed[3:6], base[3:6], atol=1e-12)


def test_mecanum_mirror_symmetry():
    robot = models.create('mecanum4')
    u = np.array([0.05, 0.01, 0.03, -0.02])
    mirrored = u[[1, 0, 3, 2]]  # swap left and right wheels
    a = integrators.simulate(robot, robot.default_state(), u, DT, 1.0)[1]
    b = integrators.simulate(robot, robot.default_state(), mirrored, DT, 1.0)[1]
    # Mirroring y: left/right swap, roller handedness swaps too, so vx is kept, vy and ω flip.
    np.testing.assert_allclose(b[:, [0, 3]], a[:, [0, 3]], atol=1e-12)
    np.testing.assert_allclose(b[:, [1, 2, 4, 5]], -a[:, [1, 2, 4, 5]], atol=1e-12)


def test_omni_steady_states():
    beta, r, d = 1e-3, 0.03, 0.15
    robot = models.create('omni3')
    u = np.array([0.0, 0.004, -0.004])  # Σu = 0: pure translation
    x = integrators.simulate(robot, robot.default_state(), u, DT, 25.0)[1][-1]  # τ = 2 s
    np.testing.assert_allclose(robot.wheel_speeds(x), u / beta, rtol=1e-3, atol=1e-9)
    assert abs(x[5]) < 1e-12
    x = integrators.simulate(robot, robot.default_state(), [0.001] * 3, DT, 25.0)[1][-1]
    assert x[5] == pytest.approx(r * 0.001 / (beta * d), rel=1e-3)
    assert np.max(np.abs(x[3:5])) < 1e-12


def test_omni_input_pattern_rotated_by_120_degrees_rotates_the_motion():
    robot = models.create('omni3')
    u = np.array([0.01, -0.004, 0.002])
    a = integrators.simulate(robot, robot.default_state(), u, DT, 1.0)[1][-1]
    b = integrators.simulate(robot, robot.default_state(), np.roll(u, 1), DT, 1.0)[1][-1]
    c, s = math.cos(2 * math.pi / 3), math.sin(2 * math.pi / 3)
    np.testing.assert_allclose(b[:2], [c * a[0] - s * a[1], s * a[0] + c * a[1]], atol=1e-12)
    assert b[2] == pytest.approx(a[2], abs=1e-12)


def watanabe_world(robot, u):
    """Tzafestas eq. 3.77 in world coordinates, state (X, Y, φ, Ẋ, Ẏ, φ̇), k = 1."""
    params = robot.params
    m, iv, r, d = params.mass, params.inertia, params.wheel_radius, params.robot_radius
    iw, c = robot.total_wheel_inertia, params.viscous_friction  # I_w: wheel + rotor
    theta = params.wheel_angles
    a1, a2 = 3 * c / (3 * iw + 2 * m * r * r), 3 * iw / (3 * iw + 2 * m * r * r)
    a3 = 3 * c * d * d / (3 * iw * d * d + iv * r * r)
    b1, b2 = r / (3 * iw + 2 * m * r * r), r * d / (3 * iw * d * d + iv * r * r)

    def f(x, _u):
        phi, xd, yd, wd = x[2], x[3], x[4], x[5]
        return np.array([xd, yd, wd,
                         -a1 * xd - a2 * wd * yd + 2 * b1 * sum(
                             -math.sin(phi + t) * ui for t, ui in zip(theta, u)),
                         -a1 * yd + a2 * wd * xd + 2 * b1 * sum(
                             math.cos(phi + t) * ui for t, ui in zip(theta, u)),
                         -a3 * wd + b2 * sum(u)])
    return f


def test_omni_body_form_agrees_with_the_world_form_3_77():
    robot = models.create('omni3')
    u = np.array([0.01, -0.006, 0.003])
    _, X = integrators.simulate(robot, robot.default_state(), u, DT, 5.0)
    f = watanabe_world(robot, u)
    w = np.zeros(6)
    for _ in range(5000):
        w = integrators.step(f, w, u, DT)
    np.testing.assert_allclose(np.unwrap(X[:, 2])[-1], w[2], atol=1e-8)
    np.testing.assert_allclose(X[-1, :2], w[:2], atol=1e-8)


def test_voltage_driven_omni_without_wheel_inertia_is_kalmar_nagy():
    robot = models.create('omni3', wheel_inertia=0.0, viscous_friction=0.0, actuator='dc_motor',
                          motor={'rotor_inertia': 0.0, 'gear_ratio': 19.0,
                                 'gear_efficiency': 1.0})
    mot, p = robot.params.motor, robot.params
    alpha = mot.gear_ratio * mot.torque_constant / (mot.armature_resistance * p.wheel_radius)
    beta_v = mot.gear_ratio ** 2 * (mot.torque_constant * mot.back_emf_constant
                                    / mot.armature_resistance + mot.viscous_damping) \
        / p.wheel_radius ** 2
    volts = np.array([3.0, -1.0, 2.0])
    x = robot.default_state()
    x[2], x[3:6] = 0.4, (0.2, -0.1, 0.5)
    dx = robot.f(x, volts)
    phi = x[2]
    columns = np.array([[-math.sin(phi + t), math.cos(phi + t), p.robot_radius]
                        for t in p.wheel_angles]).T  # P(φ)
    c, s = math.cos(phi), math.sin(phi)
    qdot = np.array([c * x[3] - s * x[4], s * x[3] + c * x[4], x[5]])
    qddot = np.linalg.solve(np.diag([p.mass, p.mass, p.inertia]),
                            alpha * columns @ volts - beta_v * columns @ columns.T @ qdot)
    # World acceleration from the body-frame derivatives: d/dt (R ν) = R (ν̇ + ω × ν).
    body = np.array([dx[3] - x[5] * x[4], dx[4] + x[5] * x[3]])
    np.testing.assert_allclose([c * body[0] - s * body[1], s * body[0] + c * body[1], dx[5]],
                               qddot, rtol=1e-9)


@pytest.mark.parametrize('kind, params', [
    ('mecanum4', {'roller_angle': 0.0}), ('mecanum4', {'roller_angle': math.pi / 2}),
    ('omni3', {'wheel_angles': [0.0, 0.0, 0.0]}), ('omni3', {'wheel_angles': [0.0, 1.0]}),
    ('omni3', {'wheel_angles': [0.0, math.nan, 1.0]}),
])
def test_bad_geometry_is_rejected(kind, params):
    name = next(iter(params))
    with pytest.raises(ValueError, match=f'{kind}.{name} = '):
        models.create(kind, **params)


@pytest.mark.parametrize('kind', ['mecanum4', 'omni3'])
def test_inverse_kinematics_through_the_wheel_servo_translates_without_rotating(kind):
    from mr_dynamics.simulation import Simulation
    robot = models.create(kind)
    sim = Simulation(robot, robot.wheel_joint_names, 1e-3, command_timeout=100.0,
                     velocity_servo_gain=0.2)  # below the 2.88 N·m effort limit
    twist = [0.2, -0.3, 0.0]
    sim.hold_velocity(robot.inverse_kinematics(twist))
    for _ in range(4000):
        sim.step()
    assert abs(sim.x[2]) < 1e-9  # heading unchanged
    np.testing.assert_allclose(robot.body_twist(sim.x), twist, atol=0.02 * 0.3)


#: Configurations whose fused steppers take other branches: actuator, friction, saturation.
FUSED_VARIANTS = [
    ('omni3', {}), ('omni3', {'actuator': 'dc_motor', 'wheel_angles': (0.3, 2.2, 4.0)}),
    ('omni3', {'torque': {'effort_limit': math.inf}, 'friction_x': 0.4, 'friction_yaw': 0.05}),
    ('mecanum4', {}), ('mecanum4', {'actuator': 'dc_motor', 'roller_angle': 0.6}),
    ('mecanum4', {'friction_x': 0.5, 'friction_y': 0.3, 'friction_yaw': 0.08})]


@pytest.mark.parametrize('kind, params', FUSED_VARIANTS)
@pytest.mark.parametrize('wrap', [False, True])
def test_fused_steppers_give_the_reference_loops_doubles(kind, params, wrap):
    robot = models.create(kind, **params)
    assert robot.fused_stepper('rk4', wrap) is not None
    assert robot.fused_stepper('euler', wrap) is None
    rng = np.random.default_rng(5)
    high = robot.input_limits()[1]
    limits = np.where(np.isfinite(high), high, 0.5)  # unlimited torques: 1.5 × 0.5 N·m
    advance = integrators.list_stepper(robot, 'rk4', wrap=wrap)
    x = robot.moving_state((0.8, -0.4, -3.0)).tolist()
    x[2] = -math.pi + 1e-3  # about to pass -π (at ω = -3 rad/s, within the first step)
    y, turned = x, 0.0
    for k in range(300):
        # Saturated, then new values each step (a servo's), on and off the limits.
        u = (1.5 * limits).tolist() if k < 100 else \
            (rng.uniform(-1.5, 1.5, limits.size) * limits).tolist()
        x, before = advance(x, u, DT), y[2]
        y = integrators._rk4_list(robot.f_list, y, u, DT)
        if wrap:
            y[2] = models.wrap_angle(y[2])
        assert x == y, f'step {k}'
        turned = max(turned, abs(y[2] - before))
    assert (turned > math.pi) == wrap  # yaw went past ±π: a wrap shows as a jump of 2π
    assert np.ptp(np.array(y)[6:]) > 0.0  # the wheels turned apart


@pytest.mark.parametrize('kind', ['mecanum4', 'omni3'])
def test_motor_current_states_step_through_the_general_loop(kind):
    robot = models.create(kind, actuator='dc_motor', motor={'armature_inductance': 1e-3})
    assert robot.fused_stepper('rk4', True) is None  # the currents are states of their own
    x = robot.moving_state((0.3, 0.2, 1.0), np.full(len(robot.input_names), 2.0)).tolist()
    u = [2.0, -1.0, 3.0, 0.5][:len(robot.input_names)]
    assert integrators.list_stepper(robot, 'rk4')(x, u, DT) == \
        integrators._rk4_list(robot.f_list, x, u, DT)
