# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Friction laws and terrain presets (course module §§ friction, terrain; reference §8.3, §8.5).

Every law returns the resisting force (or torque) with the sign of the velocity, so the
dissipated power is ``law(v) * v >= 0``. The hard sign function makes an ODE discontinuous at
v = 0; the smooth forms replace sgn(v) by tanh(v/eps), which integrates well with a fixed step
as long as dt * F_c / (m * eps) < 2.5 (RK4 stability of the added eigenvalue).
"""

from __future__ import annotations

import dataclasses
import math

GRAVITY = 9.81
"""Standard gravity used by the models [m/s²]."""


def smooth_sign(v: float, eps: float) -> float:
    """tanh(v/eps), a smooth sgn(v); ``eps <= 0`` gives the hard sign (0 at v = 0)."""
    if eps <= 0.0:
        return math.copysign(1.0, v) if v != 0.0 else 0.0
    return math.tanh(v / eps)


def coulomb(v: float, level: float, eps: float = 0.0) -> float:
    """Coulomb friction ``level * sgn(v)`` [N or N·m], smoothed over ``eps`` [m/s or rad/s]."""
    return level * smooth_sign(v, eps)


def viscous(v: float, coefficient: float) -> float:
    """Viscous friction ``coefficient * v`` [N or N·m]."""
    return coefficient * v


def combined(v: float, coulomb_level: float, viscous_coefficient: float,
             eps: float = 0.0) -> float:
    """Coulomb plus viscous friction: ``F_c sgn(v) + b v``."""
    return coulomb(v, coulomb_level, eps) + viscous(v, viscous_coefficient)


def stribeck(v: float, coulomb_level: float, static_level: float, stribeck_velocity: float,
             viscous_coefficient: float = 0.0, eps: float = 0.0) -> float:
    """Coulomb + Stribeck + viscous: ``[F_c + (F_s - F_c) exp(-(v/v_s)^2)] sgn(v) + b v``."""
    peak = coulomb_level + (static_level - coulomb_level) * math.exp(-(v / stribeck_velocity) ** 2)
    return peak * smooth_sign(v, eps) + viscous_coefficient * v


def rolling_resistance(v: float, coefficient: float, normal_force: float,
                       eps: float = 0.0) -> float:
    """Return the rolling resistance ``C_rr * N * sgn(v)`` [N]."""
    return coefficient * normal_force * smooth_sign(v, eps)


@dataclasses.dataclass(frozen=True)
class Terrain:
    """Ground surface: peak tyre-ground friction coefficient and rolling-resistance coefficient."""

    name: str
    friction_coefficient: float  # peak μ [1]
    rolling_resistance: float    # C_rr [1]


TERRAINS: dict[str, Terrain] = {
    # Mid-range values of the reference table (§8.5: Noon 1994, Engineering ToolBox, Carvill).
    'concrete': Terrain('concrete', 0.75, 0.015),
    'carpet': Terrain('carpet', 0.7, 0.04),
    'grass': Terrain('grass', 0.35, 0.1),
    'sand': Terrain('sand', 0.45, 0.2),
    'ice': Terrain('ice', 0.1, 0.015),
}
"""Terrain presets by name: rubber wheels, indicative values (identify per robot)."""


def terrain(name: str) -> Terrain:
    """Return the preset called ``name``; ValueError listing the presets if unknown."""
    try:
        return TERRAINS[name]
    except KeyError:
        raise ValueError(f'terrain = {name!r}: unknown; valid: {", ".join(TERRAINS)}') from None
