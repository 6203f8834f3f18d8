# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The one-wheel robot (reference §9) and its balance controller, checked against hand-derived
closed forms: every expected number below comes from §9's equations and parameters."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from mr_dynamics import balance, integrators, models
from mr_dynamics.models import one_wheel_equations
from mr_dynamics.models.one_wheel import FALLEN_LEAN

G = 9.81
# §9.2 parameters (thin disk, 1.0 kg carrier, 0.5 kg rotor of radius 0.065 m).
M, R = 1.81, 0.215
I_D, J_D = 0.25 * M * R * R, 0.5 * M * R * R
M_C, I_CX, I_CY, I_CZ = 1.0, 1e-3, 1e-3, 1e-3
M_W, J_W, I_W = 0.5, 0.5 * 0.5 * 0.065 ** 2, 0.25 * 0.5 * 0.065 ** 2
M_T = M + M_C + M_W
A1 = I_D + I_CX + M_T * R * R       # lean inertia (the free rotor's J_w drops out)
I3 = I_D + I_CZ + I_W              # A3 upright
ROLL = J_D + M_T * R * R           # spin inertia about the contact
PAPER = {'wheel_diametral_inertia': I_D, 'wheel_axial_inertia': J_D, 'rotor_inertia': J_W,
         'rotor_transverse_inertia': I_W}
DT = 1e-3


def robot(**params):
    return models.create('one_wheel', **{**PAPER, **params})


def state(lean=0.0, yaw_rate=0.0, spin_rate=0.0, lean_rate=0.0, rotor_rate=0.0, yaw=0.0):
    return np.array([0.0, 0.0, yaw, lean, 0.0, 0.0, yaw_rate, lean_rate, spin_rate, rotor_rate])


def kane_speeds(x):
    """(u1, u2, u3, u4) of §9.1 from a public state."""
    lean, yaw_rate = x[3], x[6]
    return x[7], x[8] + yaw_rate * math.sin(lean), yaw_rate * math.cos(lean), x[9]


def kane_rates(x, dx):
    """(u̇1, u̇2, u̇3) from a public state and its derivative."""
    lean, yaw_rate, lean_rate = x[3], x[6], x[7]
    s, c = math.sin(lean), math.cos(lean)
    return (dx[7], dx[8] + dx[6] * s + yaw_rate * c * lean_rate,
            dx[6] * c - yaw_rate * s * lean_rate)


def run_until_fault(model, x, u, t_end):
    """States every step until t_end or the model's fault; (times, states, fault)."""
    advance = integrators.model_stepper(model, 'rk4')
    states = [np.array(x, dtype=float)]
    while len(states) <= round(t_end / DT) and not model.fault(states[-1]):
        states.append(model.wrap(advance(states[-1], u, DT), in_place=True))
    return np.arange(len(states)) * DT, np.array(states), model.fault(states[-1])


RANDOM = np.random.default_rng(7)
POINTS = [state(lean=RANDOM.uniform(-1.2, 1.2), yaw_rate=RANDOM.uniform(-3, 3),
                spin_rate=RANDOM.uniform(-20, 20), lean_rate=RANDOM.uniform(-2, 2),
                rotor_rate=RANDOM.uniform(-50, 50)) for _ in range(20)]


@pytest.mark.parametrize('x', POINTS)
def test_without_carrier_and_rotor_it_is_the_textbook_rolling_disk(x):
    """The SymPy rolling disc (thin disk, no torques): u̇1 = (4 g sin θ + 6 R u2 u3 - R u3² tan θ)
    / (5 R), u̇2 = -2 u1 u3 / 3, u̇3 = (u3 tan θ - 2 u2) u1."""
    disk = robot(carrier_mass=0.0, carrier_roll_inertia=0.0, carrier_pitch_inertia=0.0,
                 carrier_yaw_inertia=0.0, rotor_mass=0.0, rotor_transverse_inertia=0.0)
    u1, u2, u3, _ = kane_speeds(x)
    lean = x[3]
    expected = ((4 * G * math.sin(lean) + 6 * R * u2 * u3 - R * u3 * u3 * math.tan(lean))
                / (5 * R), -2 * u1 * u3 / 3, (u3 * math.tan(lean) - 2 * u2) * u1)
    np.testing.assert_allclose(kane_rates(x, disk.f(x, np.zeros(2))), expected,
                               rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize('x', POINTS[:5])
def test_kinetic_energy_is_the_reference_quadratic_form(x):
    """§9.1 test 1: T = ½[A1 u1² + J_w (u1 + u4)² + (J_D + m_t R²) u2² + A3 u3²]."""
    u1, u2, u3, u4 = kane_speeds(x)
    a3 = I3 + (I_CY + I_W) * math.tan(x[3]) ** 2
    expected = 0.5 * (A1 * u1 ** 2 + J_W * (u1 + u4) ** 2 + ROLL * u2 ** 2 + a3 * u3 ** 2)
    assert robot().kinetic_energy(x) == pytest.approx(expected, rel=1e-12)
    assert robot().energy(x) == pytest.approx(expected + M_T * G * R * math.cos(x[3]),
                                              rel=1e-12)


def test_the_checked_in_equations_are_a_fresh_derivation():
    """Kane's method from scratch (about 5 s) prints exactly the checked-in module."""
    pytest.importorskip('sympy')
    from mr_dynamics.tools import derive_one_wheel
    with open(one_wheel_equations.__file__, encoding='utf-8') as stream:
        assert derive_one_wheel.render() == stream.read()


def test_paper_case_does_not_fall_and_circles_right():
    """§9.2: lean 20°, spin 15 rad/s, no torques: lean stays within about 20°-24°, the robot
    circles right (yaw falls), and energy is conserved to 1e-8 over 10 s at 1 ms RK4."""
    model = robot()
    t, X, fault = run_until_fault(model, state(lean=math.radians(20.0), spin_rate=15.0),
                                  np.zeros(2), 10.0)
    lean = np.degrees(X[:, 3])
    assert not fault and t[-1] == pytest.approx(10.0)
    assert lean.min() > 19.99 and 23.0 < lean.max() < 24.0
    assert np.all(X[1:, 6] < 0.0)  # turning right (clockwise) all the way
    yaw_5s = np.unwrap(X[:, 2])[5000]
    assert -300.0 < math.degrees(yaw_5s) < -250.0  # §9.2: -275° in 5 s
    energy = np.array([model.energy(x) for x in X])
    assert energy[0] == pytest.approx(M_T * G * R * math.cos(math.radians(20.0))
                                      + 0.5 * ROLL * 15.0 ** 2, rel=1e-12)
    assert np.max(np.abs(energy - energy[0])) / energy[0] < 1e-8


def test_with_rolling_resistance_it_loses_energy_and_falls():
    """Concrete (C_rr = 0.015): the paper's "falling"; energy only decreases, by the
    dissipated power, and the fall is reported as a fault, not NaN (7.7 s)."""
    model = robot(rolling_resistance=0.015)
    t, X, fault = run_until_fault(model, state(lean=math.radians(20.0), spin_rate=15.0),
                                  np.zeros(2), 20.0)
    assert 'fallen' in fault and np.all(np.isfinite(X))
    assert 5.0 < t[-1] < 10.0 and abs(X[-1, 3]) >= FALLEN_LEAN
    energy = np.array([model.energy(x) for x in X])
    assert np.all(np.diff(energy) < 0.0)
    lost = np.array([model.power(x, np.zeros(2))[1] for x in X])
    assert energy[0] - energy[-1] == pytest.approx(np.trapezoid(lost, dx=DT), rel=1e-4)


def test_terrain_presets_fill_rolling_resistance():
    assert models.create('one_wheel', terrain='carpet').params.rolling_resistance == 0.04
    assert models.create('one_wheel').params.rolling_resistance == 0.0


@pytest.mark.parametrize('x', POINTS[:8])
def test_energy_rate_is_supplied_minus_dissipated(x):
    """dE/dt = T_d ψ̇ + T_w β̇ - T_rr ψ̇ cos θ, through the chain rule along f."""
    model = robot(rolling_resistance=0.2, friction_smoothing=0.5)
    u = np.array([RANDOM.uniform(-2, 2), RANDOM.uniform(-2, 2)])
    h = 1e-6
    dx = model.f(x, u)
    rate = (model.energy(x + h * dx) - model.energy(x - h * dx)) / (2 * h)
    supplied, dissipated = model.power(x, u)
    assert supplied == pytest.approx(u[0] * x[8] + u[1] * x[9], rel=1e-12)
    assert dissipated >= 0.0
    assert rate == pytest.approx(supplied - dissipated, rel=1e-6, abs=1e-8)


def test_steady_turn_has_zero_lean_acceleration():
    """§9.1 test 2 at θ = 10°, ψ̇ = 15 rad/s: the yaw rate Ω solves m_t g R sin θ + (J_D + m_t R²)
    (ψ̇ + Ω sin θ) Ω cos θ = (I_D + I_cz - I_cy) Ω² cos θ sin θ (-0.423 rad/s, ρ = -7.62 m)."""
    lean, spin = math.radians(10.0), 15.0
    s, c = math.sin(lean), math.cos(lean)
    quadratic = (ROLL * s * c - (I_D + I_CZ - I_CY) * c * s, ROLL * spin * c, M_T * G * R * s)
    yaw_rate = max(np.roots(quadratic).real)  # the slow turn
    assert yaw_rate == pytest.approx(-0.423, abs=1e-3)
    assert R * spin / yaw_rate == pytest.approx(-7.62, abs=0.01)
    model = robot()
    x = state(lean=lean, yaw_rate=yaw_rate, spin_rate=spin)
    assert model.f(x, np.zeros(2))[7] == pytest.approx(0.0, abs=1e-12)
    _, X, _ = run_until_fault(model, x, np.zeros(2), 5.0)
    assert np.max(np.abs(X[:, 3] - lean)) < 1e-8
    assert model.steady_turn_lean(R * spin, yaw_rate) == pytest.approx(lean, abs=1e-12)
    assert model.steady_turn_yaw_rate(R * spin, lean) == pytest.approx(yaw_rate, rel=1e-9)


CRITICAL_SPIN = math.sqrt(M_T * G * R * I3 / (J_D * ROLL))  # §9.1 test 3: 4.39 rad/s


def test_critical_spin_rate_is_the_reference_value():
    assert CRITICAL_SPIN == pytest.approx(4.39, abs=0.01)  # 4.385 (§9 prints 4.39)


@pytest.mark.parametrize('factor, falls', [(1.2, False), (0.8, True)])
def test_upright_rolling_is_stable_only_above_the_critical_spin_rate(factor, falls):
    """A 1° lean stays within 10° for 10 s above ψ̇_crit (it wobbles about the steady turn its
    heading momentum allows), and grows past 40° below it."""
    _, X, fault = run_until_fault(robot(), state(lean=math.radians(1.0),
                                                 spin_rate=factor * CRITICAL_SPIN),
                                  np.zeros(2), 10.0)
    largest = math.degrees(np.max(np.abs(X[:, 3])))
    assert (largest > 40.0) == falls
    if not falls:
        assert largest < 10.0 and not fault


def test_wobble_frequency_is_the_closed_form():
    """§9.1 test 3 at 15 rad/s: ω_n² = [(J_D + m_t R²) J_D ψ̇² / I3 - m_t g R] / A1
    (20.67 rad/s), measured from the lean's zero crossings after a 0.01° push."""
    omega = math.sqrt((ROLL * J_D * 15.0 ** 2 / I3 - M_T * G * R) / A1)
    assert omega == pytest.approx(20.67, abs=0.01)
    t, X, _ = run_until_fault(robot(), state(lean_rate=1e-3, spin_rate=15.0), np.zeros(2), 3.0)
    lean = X[:, 3]
    crossing = np.nonzero(np.diff(np.sign(lean[1:])) != 0)[0] + 1
    times = t[crossing] - lean[crossing] * DT / (lean[crossing + 1] - lean[crossing])
    measured = math.pi * (len(times) - 1) / (times[-1] - times[0])
    assert measured == pytest.approx(omega, rel=0.01)


def test_reaction_torque_holds_a_lean_while_the_rotor_spins_up():
    """§9.1 test 4: at rest at 10°, T_w = m_t g R sin θ holds the lean; β̈ = T_w / J_w."""
    lean = math.radians(10.0)
    torque = M_T * G * R * math.sin(lean)
    _, X, fault = run_until_fault(robot(), state(lean=lean), np.array([0.0, torque]), 1.0)
    assert not fault and np.max(np.abs(X[:, 3] - lean)) < 1e-9
    assert X[-1, 9] == pytest.approx(torque / J_W * 1.0, rel=1e-9)


def test_drive_torque_accelerates_upright_by_the_rolling_inertia():
    """§9.1 test 5: upright, T_d gives dv/dt = R T_d / (J_D + m_t R²), nothing else."""
    model = robot()
    for x in (state(), state(spin_rate=10.0)):
        (accel, _, _), (roll_rate, _, _) = model.twist_rate3d(x, np.array([1.5, 0.0]))
        assert accel == pytest.approx(R * 1.5 / ROLL, rel=1e-12)
        assert model.twist_rate(x, np.array([1.5, 0.0])) == pytest.approx(
            (R * 1.5 / ROLL, 0.0, 0.0), abs=1e-15)
        assert roll_rate == 0.0


def test_inputs_saturate_at_the_declared_limits():
    model = robot()
    low, high = model.input_limits()
    assert list(high) == [2.0, 2.0] and list(low) == [-2.0, -2.0]
    x = state(spin_rate=3.0, rotor_rate=10.0)
    assert model.wheel_torques(x, np.array([9.0, -9.0])).tolist() == [2.0, -2.0]
    assert model.power(x, np.array([9.0, -9.0]))[0] == pytest.approx(2.0 * 3.0 - 2.0 * 10.0)


def test_a_fall_is_a_fault_at_80_degrees():
    model = robot()
    assert model.fault(state(lean=math.radians(79.9))) == ''
    assert 'fallen' in model.fault(state(lean=-math.radians(80.0)))
    assert models.create('diff_drive').fault(np.zeros(7)) == ''  # the base default


def test_positive_lean_falls_right_and_the_pose_carries_yaw_then_lean():
    """REP-103: lean > 0 is a rotation about +x (the right side down); from rest it grows.
    The disk centre is R along the base frame's z, i.e. (sin φ sin θ, -cos φ sin θ, cos θ) R."""
    model = robot()
    _, X, _ = run_until_fault(model, state(lean=0.01), np.zeros(2), 0.5)
    assert X[-1, 3] > 0.08  # 0.01 cosh(√(m_t g R / A1) t) = 0.118
    yaw, lean = 0.7, 0.3
    (px, py, pz), (qx, qy, qz, qw) = model.pose3d(state(lean=lean, yaw=yaw))
    assert (px, py, pz) == (0.0, 0.0, 0.0)
    assert qx * qx + qy * qy + qz * qz + qw * qw == pytest.approx(1.0)
    # Rotate +z by the quaternion: the third column of its rotation matrix.
    up = (2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy))
    np.testing.assert_allclose(up, (math.sin(yaw) * math.sin(lean),
                                    -math.cos(yaw) * math.sin(lean), math.cos(lean)),
                               atol=1e-12)
    assert not model.planar


def test_twists_and_joints():
    model = robot()
    x = state(lean=0.2, yaw_rate=-0.5, spin_rate=8.0, lean_rate=0.3, rotor_rate=40.0)
    assert model.body_twist(x) == (R * 8.0, 0.0, -0.5)
    linear, angular = model.body_twist3d(x)
    assert linear == (R * 8.0, 0.0, 0.0)
    np.testing.assert_allclose(angular, (0.3, -0.5 * math.sin(0.2), -0.5 * math.cos(0.2)))
    assert model.wheel_joint_names == ('wheel_joint', 'reaction_wheel_joint')
    assert model.wheel_speeds(x).tolist() == [8.0, 40.0]
    x[4], x[5] = 12.0, -3.0
    assert model.wheel_positions(x).tolist() == [12.0, -3.0]
    # 3-D twist rate: the derivative of body_twist3d's components along the motion.
    u, h = np.array([0.4, -0.3]), 1e-6
    dx = model.f(x, u)
    ahead, behind = model.body_twist3d(x + h * dx), model.body_twist3d(x - h * dx)
    np.testing.assert_allclose(np.concatenate(model.twist_rate3d(x, u)),
                               (np.concatenate(ahead) - np.concatenate(behind)) / (2 * h),
                               rtol=1e-6, atol=1e-8)


def test_encoder_odometry_gives_distance_and_declares_yaw_from_a_gyro():
    model = robot()
    assert model.odometry_increment(np.array([1.0, 5.0]), np.array([3.0, 50.0])) == \
        (2.0 * R, 0.0, 0.0)
    assert model.odometry_yaw_from_gyro and not models.create('diff_drive').odometry_yaw_from_gyro


def test_default_state_is_upright_at_rest_and_moving_states_are_steady_turns():
    model = robot()
    rest = model.default_state()
    assert rest.tolist() == [0.0] * 10 and model.kinetic_energy(rest) == 0.0
    assert np.all(model.f(rest, np.zeros(2)) == 0.0)  # an (unstable) equilibrium
    x = model.moving_state((1.0, 0.0, 0.3))
    assert model.body_twist(x) == pytest.approx((1.0, 0.0, 0.3))
    assert model.f(x, np.zeros(2))[6:] == pytest.approx(np.zeros(4), abs=1e-12)
    assert x[3] < 0.0  # a left turn leans left
    moved = model.zero_velocity(model.with_pose(x, 1.0, 2.0, 0.5))
    assert moved[:4].tolist() == [1.0, 2.0, 0.5, x[3]] and not np.any(moved[6:])
    with pytest.raises(ValueError, match='no steady turn'):
        model.moving_state((10.0, 0.0, 10.0))


# --- balance controller -------------------------------------------------------------------
def test_lqr_design_at_one_metre_per_second():
    """Gains and the closed loop: stable except the heading momentum, which no input moves to
    first order (w: wᵀA = 0, wᵀB = 0) and which stays at exactly 0."""
    design = balance.design(robot(), 1.0)
    assert design.gain.shape == (2, 5) and np.all(np.isfinite(design.gain))
    values = design.closed_loop_eigenvalues
    assert np.sum(np.abs(values) < 1e-6) == 1
    assert np.all(values[np.abs(values) >= 1e-6].real < -0.01)
    w = balance.invariant_direction(design.a, design.b)
    np.testing.assert_allclose(w @ design.a, 0.0, atol=1e-7)
    np.testing.assert_allclose(w @ design.b, 0.0, atol=1e-7)
    assert abs(w[2]) > 0.1 and abs(w[0]) > 0.1  # it mixes yaw rate and lean


def closed_loop(speed, yaw_rate, lean, t_end):
    model = robot()
    controller = balance.BalanceController(model)
    x = model.moving_state((speed, 0.0, 0.0))
    x[3] = lean

    def inputs(_t, x):
        u = controller.command(x, speed, yaw_rate)
        low, high = model.input_limits()
        assert np.all(u >= low) and np.all(u <= high)
        return u
    t, X = integrators.simulate(model, x, inputs, DT, t_end)
    return model, t, X


def test_balance_recovers_a_five_degree_lean_within_three_seconds():
    model, t, X = closed_loop(1.0, 0.0, math.radians(5.0), 6.0)
    assert np.all(np.abs(X[t >= 3.0, 3]) < math.radians(1.0))
    assert not any(model.fault(x) for x in X)


def test_balance_follows_a_commanded_turn_for_sixty_seconds():
    model, t, X = closed_loop(1.0, 0.3, 0.0, 60.0)
    assert not any(model.fault(x) for x in X[::100])
    late = X[t >= 30.0]
    assert np.all(np.abs(late[:, 6] - 0.3) < 0.03)                 # yaw rate within 10 %
    assert np.all(np.abs(late[:, 8] * R - 1.0) < 0.1)              # speed within 10 %
    assert np.all(np.abs(late[:, 9]) < 50.0)                       # the rotor does not run away
    assert math.degrees(np.unwrap(X[:, 2])[-1]) > 0.9 * math.degrees(0.3 * 60.0)


def test_balance_holds_the_robot_at_rest():
    model, t, X = closed_loop(0.0, 0.0, math.radians(5.0), 5.0)
    assert abs(X[-1, 3]) < math.radians(0.1) and abs(X[-1, 8]) < 1e-6


@pytest.mark.parametrize('name, value', [('max_lean', math.radians(85.0)),
                                         ('speed_step', 0.0), ('lean_step', math.nan)])
def test_balance_refuses_bad_settings_naming_them(name, value):
    with pytest.raises(ValueError, match=f'{name} = {value!r}: must be'):
        balance.BalanceController(robot(), **{name: value})


def test_robot_file_builds_the_default_robot():
    import yaml
    path = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'robots',
                        'one_wheel.yaml')
    with open(path, encoding='utf-8') as stream:
        section = yaml.safe_load(stream)['/**']['ros__parameters']
    params = dict(section['model'])
    assert params.pop('kind') == 'one_wheel'
    assert models.create('one_wheel', **params).params == models.create('one_wheel').params
    assert section['joints'] == ['wheel_joint', 'reaction_wheel_joint']


def test_planar_kinds_report_their_twist_rate_in_three_dimensions():
    model = models.create('diff_drive')
    x, u = model.moving_state((0.5, 0.0, 0.4)), np.array([0.3, -0.2])
    ax, ay, alpha = model.twist_rate(x, u)
    assert model.twist_rate3d(x, u) == ((ax, ay, 0.0), (0.0, 0.0, alpha))
