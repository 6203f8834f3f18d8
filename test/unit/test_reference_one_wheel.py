# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""one_wheel against models_reference.md §9, the equations written out here.

Kane's speeds u1 = θ̇, u2 = ψ̇ + φ̇ sin θ, u3 = φ̇ cos θ, u4 = β̇ are computed from the state and
the reference's u̇ are mapped back to the state rates; the energy, the sympy rolling-disc limit,
the upright acceleration and the reaction-wheel balance are written in the reference's symbols
(M, R, I_D, J_D, m_c, I_cx, I_cy, I_cz, m_w, J_w, I_w, m_t). Every parameter is given.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import models

if 'one_wheel' not in models.KINDS:
    pytest.skip('no one_wheel kind', allow_module_level=True)

G = 9.81
R, M_D, I_D, J_D = 0.2, 1.6, 0.018, 0.034
M_C, I_CX, I_CY, I_CZ = 0.9, 2e-3, 1.5e-3, 1.2e-3
M_W, J_W, I_W = 0.4, 9e-4, 4.5e-4
M_T = M_D + M_C + M_W
RNG = np.random.default_rng(9)


def robot(carrier: bool = True) -> models.Model:
    """one_wheel with every parameter; without carrier and rotor masses: a bare thin disk."""
    params = {'wheel_radius': R, 'wheel_mass': M_D, 'wheel_diametral_inertia': I_D,
              'wheel_axial_inertia': J_D, 'rolling_resistance': 0.0, 'friction_smoothing': 0.05,
              'drive_torque_limit': math.inf, 'reaction_torque_limit': math.inf}
    if carrier:
        params.update(carrier_mass=M_C, carrier_roll_inertia=I_CX, carrier_pitch_inertia=I_CY,
                      carrier_yaw_inertia=I_CZ, rotor_mass=M_W, rotor_inertia=J_W,
                      rotor_transverse_inertia=I_W)
    else:
        params.update(wheel_diametral_inertia=M_D * R ** 2 / 4,
                      wheel_axial_inertia=M_D * R ** 2 / 2, carrier_mass=0.0,
                      carrier_roll_inertia=0.0, carrier_pitch_inertia=0.0,
                      carrier_yaw_inertia=0.0, rotor_mass=0.0, rotor_inertia=1e-6,
                      rotor_transverse_inertia=0.0)
    return models.create('one_wheel', **params)


def one_wheel_state(yaw: float, lean: float, yaw_rate: float, lean_rate: float,
                    spin_rate: float, rotor_rate: float) -> np.ndarray:
    """[x, y, yaw, lean, spin, rotor, yaw_rate, lean_rate, spin_rate, rotor_rate]."""
    return np.array([0.3, -0.1, yaw, lean, 1.0, 2.0, yaw_rate, lean_rate, spin_rate,
                     rotor_rate])


def speeds(x: np.ndarray) -> tuple[float, float, float, float]:
    """Kane's (u1, u2, u3, u4) of the state."""
    lean, yaw_rate, lean_rate, spin_rate, rotor_rate = x[3], x[6], x[7], x[8], x[9]
    return (lean_rate, spin_rate + yaw_rate * math.sin(lean), yaw_rate * math.cos(lean),
            rotor_rate)


def state_accelerations(x: np.ndarray, u_dot: tuple[float, float, float, float]
                        ) -> np.ndarray:
    """(φ̈, θ̈, ψ̈, β̈) from (u̇1..u̇4): φ̇ = u3 / cos θ, ψ̇ = u2 - u3 tan θ, β̇ = u4."""
    lean = x[3]
    u1, _, u3, _ = speeds(x)
    c, t = math.cos(lean), math.tan(lean)
    yaw_acc = (u_dot[2] * c + u3 * math.sin(lean) * u1) / c ** 2
    spin_acc = u_dot[1] - u_dot[2] * t - u3 * u1 / c ** 2
    return np.array([yaw_acc, u_dot[0], spin_acc, u_dot[3]])


def reference_u_dot(x: np.ndarray, t_d: float, t_w: float) -> tuple[float, ...]:
    """Reference §9.1 equations of motion (no rolling resistance)."""
    lean = x[3]
    u1, u2, u3, _ = speeds(x)
    t, sec2 = math.tan(lean), 1 / math.cos(lean) ** 2
    a1 = I_D + I_CX + M_T * R ** 2
    a3 = I_D + I_CZ + I_W + (I_CY + I_W) * t ** 2
    u1_dot = (M_T * G * R * math.sin(lean) + (J_D + M_T * R ** 2) * u2 * u3
              - (I_D + I_CZ - I_CY) * u3 ** 2 * t - t_w) / a1
    u2_dot = (-M_T * R ** 2 * u1 * u3 + t_d) / (J_D + M_T * R ** 2)
    u3_dot = ((I_D + I_CZ - I_CY) * u1 * u3 * t - (I_CY + I_W) * u1 * u3 * t * sec2
              - J_D * u1 * u2 - t_d * t) / a3
    return u1_dot, u2_dot, u3_dot, t_w / J_W - u1_dot


def reference_energy(x: np.ndarray) -> float:
    """E = ½[A1 u1² + J_w (u1 + u4)² + (J_D + m_t R²) u2² + A3 u3²] + m_t g R cos θ."""
    lean = x[3]
    u1, u2, u3, u4 = speeds(x)
    a1 = I_D + I_CX + M_T * R ** 2
    a3 = I_D + I_CZ + I_W + (I_CY + I_W) * math.tan(lean) ** 2
    return 0.5 * (a1 * u1 ** 2 + J_W * (u1 + u4) ** 2 + (J_D + M_T * R ** 2) * u2 ** 2
                  + a3 * u3 ** 2) + M_T * G * R * math.cos(lean)


def random_state() -> np.ndarray:
    yaw, lean = RNG.uniform(-3, 3), RNG.uniform(-0.8, 0.8)
    return one_wheel_state(yaw, lean, *RNG.normal(size=4))


def test_equations_of_motion_of_the_reference():
    model = robot()
    for _ in range(10):
        x, (t_d, t_w) = random_state(), RNG.normal(size=2)
        dx = model.f(x, np.array([t_d, t_w]))
        np.testing.assert_allclose(dx[6:10], state_accelerations(x, reference_u_dot(x, t_d, t_w)),
                                   rtol=1e-9, atol=1e-9)
        spin_rate = x[8]
        np.testing.assert_allclose(dx[:6], [R * spin_rate * math.cos(x[2]),
                                            R * spin_rate * math.sin(x[2]), x[6], x[7],
                                            spin_rate, x[9]], rtol=1e-12, atol=1e-12)


def test_bare_thin_disk_is_sympys_rolling_disc():
    """u̇1 = (4 g sin θ + 6 R u2 u3 - R u3² tan θ)/(5R), u̇2 = -2 u1 u3 / 3,
    u̇3 = (u3 tan θ - 2 u2) u1."""
    model = robot(carrier=False)
    for _ in range(5):
        x = random_state()
        x[9] = 0.0
        lean = x[3]
        u1, u2, u3, _ = speeds(x)
        u_dot = ((4 * G * math.sin(lean) + 6 * R * u2 * u3 - R * u3 ** 2 * math.tan(lean))
                 / (5 * R), -2 * u1 * u3 / 3, (u3 * math.tan(lean) - 2 * u2) * u1)
        dx = model.f(x, np.zeros(2))
        np.testing.assert_allclose(dx[6:9], state_accelerations(x, (*u_dot, 0.0))[:3],
                                   rtol=1e-6, atol=1e-6)


def test_energy_and_its_rate():
    """dE/dt = T_d ψ̇ + T_w β̇ with E written here."""
    model = robot()
    for _ in range(10):
        x, u = random_state(), RNG.normal(size=2)
        assert model.energy(x) == pytest.approx(reference_energy(x), rel=1e-10)
        dx = model.f(x, u)
        h = 1e-6
        grad = [(reference_energy(x + h * e) - reference_energy(x - h * e)) / (2 * h)
                for e in np.eye(10)]
        assert float(np.dot(grad, dx)) == pytest.approx(u[0] * x[8] + u[1] * x[9], rel=1e-5,
                                                        abs=1e-7)


def test_upright_drive_acceleration():
    """Upright at rest, constant T_d: forward acceleration R T_d / (J_D + m_t R²)."""
    dx = robot().f(one_wheel_state(0.4, 0.0, 0.0, 0.0, 0.0, 0.0), np.array([0.3, 0.0]))
    assert R * dx[8] == pytest.approx(R * 0.3 / (J_D + M_T * R ** 2), rel=1e-12)
    assert dx[7] == pytest.approx(0.0, abs=1e-15)


def test_reaction_wheel_holds_a_lean():
    """No rolling, T_w = m_t g R sin θ: the lean stays, the rotor spins up at T_w / J_w."""
    lean = 0.2
    t_w = M_T * G * R * math.sin(lean)
    dx = robot().f(one_wheel_state(0.0, lean, 0.0, 0.0, 0.0, 0.0), np.array([0.0, t_w]))
    assert dx[7] == pytest.approx(0.0, abs=1e-12)
    assert dx[9] == pytest.approx(t_w / J_W, rel=1e-12)
