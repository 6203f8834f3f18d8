# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Friction laws, terrain presets and the mass/inertia helpers."""

from __future__ import annotations

import numpy as np
import pytest

from mr_dynamics import friction, inertia

SPEEDS = np.linspace(-2, 2, 41)


@pytest.mark.parametrize('law', [
    lambda v: friction.coulomb(v, 0.3),
    lambda v: friction.coulomb(v, 0.3, eps=0.01),
    lambda v: friction.viscous(v, 0.2),
    lambda v: friction.combined(v, 0.3, 0.2, eps=0.05),
    lambda v: friction.stribeck(v, 0.3, 0.5, 0.1, 0.2, eps=0.01),
    lambda v: friction.rolling_resistance(v, 0.02, 20.0, eps=0.01),
])
def test_every_law_dissipates(law):
    assert all(law(v) * v >= 0.0 for v in SPEEDS)
    assert law(0.0) == 0.0


def test_smooth_coulomb_tends_to_the_hard_law():
    for v in (-0.5, -0.1, 0.1, 0.5):
        assert friction.coulomb(v, 0.3, eps=1e-4) == pytest.approx(friction.coulomb(v, 0.3))


def test_stribeck_peaks_at_breakaway():
    assert friction.stribeck(1e-9, 0.3, 0.5, 0.1) == pytest.approx(0.5)
    assert friction.stribeck(1.0, 0.3, 0.5, 0.1) == pytest.approx(0.3)


def test_terrain_presets_lie_in_the_reference_ranges():
    ranges = {'concrete': (0.65, 0.9, 0.01, 0.02), 'carpet': (0.5, 1.0, 0.02, 0.06),
              'grass': (0.2, 0.5, 0.05, 0.15), 'sand': (0.3, 0.6, 0.1, 0.3),
              'ice': (0.05, 0.15, 0.01, 0.02)}
    for name, (mu_lo, mu_hi, c_lo, c_hi) in ranges.items():
        preset = friction.terrain(name)
        assert mu_lo <= preset.friction_coefficient <= mu_hi
        assert c_lo <= preset.rolling_resistance <= c_hi
    with pytest.raises(ValueError, match='valid: concrete, carpet'):
        friction.terrain('mud')


def test_lumping_reproduces_the_reference_robot():
    spin, diametral = inertia.disk_wheel_inertia(0.3, 0.05, 0.025)
    assert spin == pytest.approx(3.75e-4) and diametral == pytest.approx(2.03e-4, rel=0.01)
    lumped = inertia.lump_diff_drive(
        chassis_mass=3.4, chassis_inertia=inertia.box_yaw_inertia(3.4, 0.25, 0.30),
        chassis_cog_offset=0.03, wheel_mass=0.3, wheel_spin_inertia=spin,
        wheel_diametral_inertia=diametral, half_track=0.14, rotor_inertia=1e-6, gear_ratio=30)
    assert lumped.mass == pytest.approx(4.0)
    assert lumped.mass * lumped.cog_offset == pytest.approx(0.102)
    assert lumped.inertia_about_axle == pytest.approx(0.0584, abs=1e-4)
    assert lumped.wheel_inertia == pytest.approx(1.275e-3)
    assert lumped.inertia == pytest.approx(0.0558, abs=1e-4)
