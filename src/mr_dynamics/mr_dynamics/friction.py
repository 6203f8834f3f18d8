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

import numpy as np
import numpy.typing as npt

GRAVITY = 9.81
"""Standard gravity used by the models [m/s²]."""

#: From this |x| on, libm's tanh is exactly ±1: fdlibm's 1 - 2/(expm1(2|x|) + 2) has
#: 2/(expm1(39) + 2) < 2.4e-17, under half the spacing of doubles below 1 (2⁻⁵⁴ = 5.6e-17).
TANH_ONE_FROM = 19.5

FloatArray = npt.NDArray[np.float64]


def smooth_sign(v: float, eps: float) -> float:
    """tanh(v/eps), a smooth sgn(v); ``eps <= 0`` gives the hard sign (0 at v = 0)."""
    if eps <= 0.0:
        return math.copysign(1.0, v) if v != 0.0 else 0.0
    return math.tanh(v / eps)


def coulomb(v: float, level: float, eps: float = 0.0) -> float:
    """Coulomb friction ``level * sgn(v)`` [N or N·m], smoothed over ``eps`` [m/s or rad/s]."""
    return level * smooth_sign(v, eps)


def libm_tanh(values: FloatArray, out: FloatArray | None = None) -> FloatArray:
    """
    ``math.tanh`` of each element, bit for bit (``np.tanh`` differs in the last bit).

    Exactly ±1 where |x| >= :data:`TANH_ONE_FROM`, as libm returns there; ``math.tanh``
    element by element elsewhere (NaN included). Written into ``out`` if given (the shape
    of ``values``), which is returned.
    """
    far = np.abs(values) >= TANH_ONE_FROM
    near = values.size - int(np.count_nonzero(far))
    if near == values.size:  # every element on the ramp: no mask
        tanh = _libm_tanh(values.ravel(), near).reshape(values.shape)
        if out is None:
            return tanh
        out[...] = tanh
        return out
    out = np.copysign(1.0, values, out)
    if near:
        ramp = ~far
        out[ramp] = _libm_tanh(values[ramp], near)
    return out


def _libm_tanh(values: FloatArray, count: int) -> FloatArray:
    """``math.tanh`` of each of the ``count`` values (1-D), element by element."""
    return np.fromiter(map(math.tanh, values.data), float, count)


class BatchCoulomb:
    """
    :func:`coulomb` of each element of arrays, bit for bit: ``level * math.tanh(v / eps)``.

    ``level`` (>= 0) and ``eps`` (> 0) have the shape of the speeds (no broadcasting: numpy
    runs same-shaped operands fastest); the tanh is :func:`libm_tanh`'s.
    """

    def __init__(self, level: FloatArray, eps: FloatArray) -> None:
        self.level, self.eps = level, eps
        #: |v| at least this: friction ``copysign(level, v)``; |v / eps| >= 19.5 (1 - 2⁻⁵²)
        #: where level > 0, any speed where level = 0 (0 · tanh is ±0, the sign of v).
        self.saturation_speed = np.where(level > 0.0, TANH_ONE_FROM * eps, 0.0)
        self._ratio, self._tanh, self._magnitude = (np.empty(level.shape) for _ in range(3))
        self._reached = np.empty(level.shape, dtype=bool)

    def saturated(self, v: FloatArray) -> bool:
        """Whether every |v| reaches :attr:`saturation_speed` (the friction is ±level)."""
        np.greater_equal(np.abs(v, self._magnitude), self.saturation_speed, self._reached)
        return int(np.count_nonzero(self._reached)) == v.size

    def __call__(self, v: FloatArray, out: FloatArray | None = None) -> FloatArray:
        """Friction at the speeds ``v`` [N or N·m], into ``out`` if given (then returned)."""
        ratio = np.divide(v, self.eps, self._ratio)
        return np.multiply(self.level, libm_tanh(ratio, self._tanh), out)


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
    except (KeyError, TypeError):  # TypeError: not a name at all (a list, a mapping)
        raise ValueError(f'terrain = {name!r}: unknown; valid: {", ".join(TERRAINS)}') from None
