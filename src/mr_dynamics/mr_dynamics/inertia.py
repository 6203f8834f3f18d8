# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Mass and inertia helpers of the course module (reference §8.1, Example 3.1 lumping).

All inertias in kg·m², masses in kg, lengths in m.
"""

from __future__ import annotations

import dataclasses


def box_yaw_inertia(mass: float, width: float, length: float) -> float:
    """Yaw inertia of a solid box about its centre: m (w² + l²) / 12."""
    return mass * (width ** 2 + length ** 2) / 12.0


def disk_wheel_inertia(mass: float, radius: float, width: float) -> tuple[float, float]:
    """Solid-disk wheel: (spin inertia m r²/2, diametral inertia m r²/4 + m t²/12)."""
    return mass * radius ** 2 / 2.0, mass * radius ** 2 / 4.0 + mass * width ** 2 / 12.0


def reflected_inertia(rotor_inertia: float, gear_ratio: float) -> float:
    """Rotor inertia seen at the wheel through a gear of ratio N (ω_m = N ω_w): N² J_m."""
    return gear_ratio ** 2 * rotor_inertia


@dataclasses.dataclass(frozen=True)
class LumpedDiffDrive:
    """
    Lumped parameters of a two-wheel differential drive (the ``diff_drive`` model's inputs).

    Its ``wheel_inertia`` is the bare ``wheel_spin_inertia``; the actuator adds the rotor.
    """

    mass: float            # whole robot [kg]
    inertia: float         # yaw inertia about the centre of mass G [kg·m²]
    cog_offset: float      # G ahead of the axle midpoint Q [m]
    wheel_inertia: float   # per wheel: spin + reflected rotor, I_0 [kg·m²]
    inertia_about_axle: float  # I_Q = inertia + mass * cog_offset² [kg·m²]
    wheel_spin_inertia: float = 0.0  # the bare wheel: the model's wheel_inertia [kg·m²]
    rotor_reflected_inertia: float = 0.0  # N² J_m: torque.reflected_inertia [kg·m²]


def lump_diff_drive(chassis_mass: float, chassis_inertia: float, chassis_cog_offset: float,
                    wheel_mass: float, wheel_spin_inertia: float, wheel_diametral_inertia: float,
                    half_track: float, caster_mass: float = 0.0, caster_offset: float = 0.0,
                    rotor_inertia: float = 0.0, gear_ratio: float = 1.0) -> LumpedDiffDrive:
    """
    Lump chassis, two wheels (at ±half_track from Q) and a caster into the model parameters.

    m = m_c + 2 m_w + m_caster; m b = m_c b_c + m_caster L_c;
    I_Q = I_c + m_c b_c² + 2 (m_w a² + I_wd) + m_caster L_c²; I_0 = I_w + N² J_m.
    """
    mass = chassis_mass + 2.0 * wheel_mass + caster_mass
    first_moment = chassis_mass * chassis_cog_offset + caster_mass * caster_offset
    cog_offset = first_moment / mass
    inertia_q = (chassis_inertia + chassis_mass * chassis_cog_offset ** 2
                 + 2.0 * (wheel_mass * half_track ** 2 + wheel_diametral_inertia)
                 + caster_mass * caster_offset ** 2)
    return LumpedDiffDrive(
        mass=mass, inertia=inertia_q - mass * cog_offset ** 2, cog_offset=cog_offset,
        wheel_inertia=wheel_spin_inertia + reflected_inertia(rotor_inertia, gear_ratio),
        inertia_about_axle=inertia_q, wheel_spin_inertia=wheel_spin_inertia,
        rotor_reflected_inertia=reflected_inertia(rotor_inertia, gear_ratio))
