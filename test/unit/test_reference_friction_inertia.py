# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Friction laws, terrain presets and inertia helpers: values computed by hand (reference §8)."""

from __future__ import annotations

import math

import pytest

from mr_dynamics import friction, inertia, models
from mr_dynamics.actuators import TorqueActuatorParams

TANH_HALF = 0.46211715726000974  # tanh(0.5)


def ideal_torque_source() -> dict[str, float]:
    """Torque actuator without saturation and without a drivetrain inertia of its own."""
    params = {'effort_limit': math.inf}
    if 'reflected_inertia' in TorqueActuatorParams.numeric_names():
        params['reflected_inertia'] = 0.0
    return params


@pytest.mark.parametrize('v, expected', [(0.5, 0.3), (-0.2, -0.3), (0.0, 0.0), (1e-9, 0.3)])
def test_hard_coulomb(v, expected):
    assert friction.coulomb(v, 0.3) == expected


@pytest.mark.parametrize('v, expected', [(0.01, 0.3 * TANH_HALF), (-0.01, -0.3 * TANH_HALF),
                                         (0.0, 0.0)])
def test_smooth_coulomb(v, expected):
    assert friction.coulomb(v, 0.3, eps=0.02) == pytest.approx(expected, rel=1e-14, abs=1e-300)


@pytest.mark.parametrize('v, expected', [(2.0, 0.4), (-1.5, -0.3), (0.0, 0.0)])
def test_viscous(v, expected):
    assert friction.viscous(v, 0.2) == pytest.approx(expected, rel=1e-14)


def test_combined():
    """F_c sgn(v) + b v: hard by default, tanh(v/ε) when smoothed."""
    assert friction.combined(0.5, 0.3, 0.2) == pytest.approx(0.3 + 0.1, rel=1e-14)
    assert friction.combined(-0.5, 0.3, 0.2) == pytest.approx(-0.4, rel=1e-14)
    assert friction.combined(0.01, 0.3, 0.2, eps=0.02) == \
        pytest.approx(0.3 * TANH_HALF + 0.002, rel=1e-14)


@pytest.mark.parametrize('v, expected', [
    (0.1, 0.3 + 0.2 * math.exp(-1.0) + 0.02),        # (F_s - F_c) e^{-(v/v_s)²} at v = v_s
    (0.05, 0.3 + 0.2 * math.exp(-0.25) + 0.01),
    (-0.2, -(0.3 + 0.2 * math.exp(-4.0)) - 0.04),
    (0.0, 0.0),
])
def test_stribeck(v, expected):
    assert friction.stribeck(v, 0.3, 0.5, 0.1, 0.2) == pytest.approx(expected, rel=1e-14)


def test_stribeck_smoothed_and_without_viscous_term():
    assert friction.stribeck(0.01, 0.3, 0.5, 0.1, eps=0.02) == \
        pytest.approx((0.3 + 0.2 * math.exp(-0.01)) * TANH_HALF, rel=1e-14)


@pytest.mark.parametrize('v, normal, expected', [(0.5, 30.0, 0.6), (-0.5, 30.0, -0.6),
                                                 (0.5, 60.0, 1.2), (1e-6, 30.0, 0.6)])
def test_rolling_resistance_is_c_rr_times_the_normal_force(v, normal, expected):
    assert friction.rolling_resistance(v, 0.02, normal) == pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize('v, expected', [(0.005, 0.6 * TANH_HALF), (0.0, 0.0)])
def test_smooth_rolling_resistance(v, expected):
    assert friction.rolling_resistance(v, 0.02, 30.0, eps=0.01) == \
        pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize('v, eps, expected', [(0.05, 0.1, TANH_HALF), (-3.0, 0.0, -1.0),
                                              (2.0, -1.0, 1.0), (0.0, 0.0, 0.0)])
def test_smooth_sign(v, eps, expected):
    assert friction.smooth_sign(v, eps) == pytest.approx(expected, rel=1e-14)


# Reference §8.5 table: (peak μ range, C_rr range) per surface.
TERRAIN_TABLE = {
    'concrete': ((0.65, 0.9), (0.01, 0.02)),
    'carpet': ((0.5, 1.0), (0.02, 0.06)),
    'grass': ((0.2, 0.5), (0.05, 0.15)),
    'sand': ((0.3, 0.6), (0.1, 0.3)),
    'ice': ((0.05, 0.15), (0.01, 0.02)),
}


def test_every_preset_is_in_the_reference_table():
    assert set(friction.TERRAINS) == set(TERRAIN_TABLE)
    for name, ((mu_lo, mu_hi), (c_lo, c_hi)) in TERRAIN_TABLE.items():
        preset = friction.terrain(name)
        assert preset.name == name
        assert mu_lo <= preset.friction_coefficient <= mu_hi, name
        assert c_lo <= preset.rolling_resistance <= c_hi, name


# Coasting deceleration C_rr g of a rolling robot on each preset [m/s²], by hand (g = 9.81).
COAST_DECELERATION = {'concrete': 0.015 * 9.81, 'carpet': 0.04 * 9.81, 'grass': 0.1 * 9.81,
                      'sand': 0.2 * 9.81, 'ice': 0.015 * 9.81}


@pytest.mark.parametrize('name', sorted(COAST_DECELERATION))
def test_terrain_rolling_resistance_decelerates_a_car_by_c_rr_g(name):
    robot = models.create('car_like', terrain=name, mass=2.0, inertia=0.04, wheelbase=0.3,
                          cog_offset=0.15, wheel_radius=0.05, wheel_inertia=0.0,
                          blend_speed_low=5.0, blend_speed_high=6.0, friction_smoothing=0.01,
                          actuator='torque', torque=ideal_torque_source())
    assert robot.params.friction_coefficient == friction.TERRAINS[name].friction_coefficient
    dx = robot.f([0, 0, 0, 1.0, 0, 0, 0, 0], [0.0, 0.0])
    assert -dx[3] == pytest.approx(COAST_DECELERATION[name] * math.tanh(100.0), rel=1e-9)


def test_terrain_fills_only_missing_fields_and_only_existing_ones():
    robot = models.create('diff_drive_slip', terrain='sand', friction_coefficient=0.9)
    assert robot.params.friction_coefficient == 0.9
    assert robot.params.rolling_resistance == 0.2
    drive = models.create('diff_drive', terrain='grass')  # no friction_coefficient field
    assert drive.params.rolling_resistance == 0.1
    with pytest.raises(ValueError, match="terrain = 'mud'"):
        models.create('diff_drive', terrain='mud')


def test_box_yaw_inertia():
    assert inertia.box_yaw_inertia(3.4, 0.25, 0.30) == pytest.approx(3.4 * 0.1525 / 12,
                                                                     rel=1e-14)
    assert inertia.box_yaw_inertia(2.0, 0.1, 0.0) == pytest.approx(0.02 / 12, rel=1e-14)


def test_disk_wheel_inertia():
    """m_w = 0.3 kg, r = 0.05 m, t = 0.025 m: I_w = 3.75e-4, I_wd = 1.875e-4 + 1.5625e-5."""
    spin, diametral = inertia.disk_wheel_inertia(0.3, 0.05, 0.025)
    assert spin == pytest.approx(3.75e-4, rel=1e-14)
    assert diametral == pytest.approx(2.03125e-4, rel=1e-14)


def test_reflected_inertia():
    assert inertia.reflected_inertia(1e-6, 30.0) == pytest.approx(9e-4, rel=1e-14)
    assert inertia.reflected_inertia(2e-6, -5.0) == pytest.approx(5e-5, rel=1e-14)


def test_lumping_the_reference_robot():
    """Reference §2 defaults: m = 4.0, m b = 0.102, I_Q = 0.05843, I_0 = 1.275e-3."""
    lumped = inertia.lump_diff_drive(
        chassis_mass=3.4, chassis_inertia=0.0432, chassis_cog_offset=0.03, wheel_mass=0.3,
        wheel_spin_inertia=3.75e-4, wheel_diametral_inertia=2.03e-4, half_track=0.14,
        rotor_inertia=1e-6, gear_ratio=30.0)
    i_q = 0.0432 + 3.4 * 0.03 ** 2 + 2 * (0.3 * 0.14 ** 2 + 2.03e-4)
    assert lumped.mass == pytest.approx(4.0, rel=1e-14)
    assert lumped.cog_offset == pytest.approx(0.102 / 4.0, rel=1e-14)
    assert lumped.inertia_about_axle == pytest.approx(i_q, rel=1e-14)
    assert i_q == pytest.approx(0.05843, abs=1e-5)
    assert lumped.inertia == pytest.approx(i_q - 4.0 * (0.102 / 4.0) ** 2, rel=1e-14)
    assert lumped.wheel_inertia == pytest.approx(1.275e-3, rel=1e-14)


def test_lumping_with_a_caster():
    """A 0.2 kg caster 0.2 m ahead adds m_c L_c to m b and m_c L_c² to I_Q."""
    lumped = inertia.lump_diff_drive(
        chassis_mass=3.0, chassis_inertia=0.04, chassis_cog_offset=-0.01, wheel_mass=0.25,
        wheel_spin_inertia=3e-4, wheel_diametral_inertia=1.5e-4, half_track=0.12,
        caster_mass=0.2, caster_offset=0.2)
    mass = 3.0 + 0.5 + 0.2
    first_moment = -0.03 + 0.04
    i_q = 0.04 + 3.0 * 1e-4 + 2 * (0.25 * 0.0144 + 1.5e-4) + 0.2 * 0.04
    assert lumped.mass == pytest.approx(mass, rel=1e-14)
    assert lumped.cog_offset == pytest.approx(first_moment / mass, rel=1e-12)
    assert lumped.inertia_about_axle == pytest.approx(i_q, rel=1e-14)
    assert lumped.inertia == pytest.approx(i_q - first_moment ** 2 / mass, rel=1e-12)
    assert lumped.wheel_inertia == pytest.approx(3e-4, rel=1e-14)
