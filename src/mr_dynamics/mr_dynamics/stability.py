# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Fixed-step stability limits of a model, for start-up checks (no ROS).

:func:`max_stable_dt` estimates the eigenvalues λ of the Jacobian ∂f/∂x (central differences)
over the model's operating envelope: at rest and moving at fractions of the speeds the inputs
can sustain (:func:`mr_dynamics.control.reachable_velocity`, forward and backward on each twist
axis), with the inputs at zero and at their limits. A method with stability polynomial R is
stable at step dt when |R(λ dt)| <= 1 for every decaying eigenvalue (Re λ < 0): Euler
R = 1 + z, RK4 R = 1 + z + z²/2 + z³/6 + z⁴/24 (real-axis limits 2/|λ| and 2.785/|λ|).
Eigenvalues with Re λ >= 0 (pose and wheel angles, rotating frames, physical instability) do not
limit: the exact solution does not decay there either.

:func:`speed_bound` is a bound on the body twist components far above what the actuators can
reach, so that a simulator can treat a state beyond it as a diverged integration.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import numpy as np
import numpy.typing as npt

from .control import reachable_velocity
from .models.base import FloatArray, Model

ComplexArray = npt.NDArray[np.complex128]

#: Stability polynomial coefficients (lowest order first) of each fixed-step method.
POLYNOMIALS: dict[str, tuple[float, ...]] = {
    'euler': (1.0, 1.0),
    'rk4': (1.0, 1.0, 1.0 / 2.0, 1.0 / 6.0, 1.0 / 24.0),
}

#: Fractions of the reachable speed at which the envelope samples each axis (both signs).
SPEED_FRACTIONS = (0.1, 0.5, 1.0)

#: Sampled speed on an axis whose reachable speed is infinite [m/s or rad/s].
UNBOUNDED_SPEED = 10.0

#: speed_bound is this many times the largest reachable speed.
SPEED_MARGIN = 10.0


def _polynomial(method: str) -> tuple[float, ...]:
    try:
        return POLYNOMIALS[method]
    except KeyError:
        raise ValueError(f'method = {method!r}: unknown; valid: '
                         f'{", ".join(POLYNOMIALS)}') from None


def envelope(model: Model[Any]) -> list[tuple[FloatArray, FloatArray]]:
    """
    (state, input) pairs spanning the operating range.

    At rest and moving on each twist axis at :data:`SPEED_FRACTIONS` of its reachable speed,
    both ways, inputs zero and at the limits.
    """
    low, high = model.input_limits()
    inputs = [np.zeros(len(high)), np.where(np.isfinite(high), high, 0.0),
              np.where(np.isfinite(low), low, 0.0)]
    twists: list[Sequence[float]] = [(0.0, 0.0, 0.0)]
    for axis in range(3):
        reach = reachable_velocity(model, axis)
        speed = UNBOUNDED_SPEED if math.isinf(reach) else reach
        for fraction in SPEED_FRACTIONS:
            for sign in (1.0, -1.0):
                if speed > 0.0:
                    twist = [0.0, 0.0, 0.0]
                    twist[axis] = sign * fraction * speed
                    twists.append(twist)
    return [(model.moving_state(twist, u), u) for twist in twists for u in inputs]


def jacobians(f: Callable[[FloatArray, FloatArray], FloatArray], x: FloatArray,
              u: FloatArray) -> tuple[FloatArray, FloatArray]:
    """
    Forward- and backward-difference ∂f/∂x at (x, u) (steps h = 1e-7 relative, >= 1e-7).

    One-sided and clear of x itself (differences between x ± h and x ± 2h), so that on a
    switching surface of f (a gear changing the direction of power flow at zero wheel speed)
    each is the Jacobian of one side's branch, not the jump across the surface.
    """
    forward, backward = [], []
    for i in range(len(x)):
        h = 1e-7 * max(1.0, abs(float(x[i])))

        def shifted(steps: float, index: int = i, step: float = h) -> FloatArray:
            y = np.array(x, dtype=float)
            y[index] += steps * step
            return f(y, u)
        forward.append((shifted(2.0) - shifted(1.0)) / h)
        backward.append((shifted(-1.0) - shifted(-2.0)) / h)
    return np.column_stack(forward), np.column_stack(backward)


def eigenvalues(model: Model[Any]) -> list[tuple[ComplexArray, FloatArray, FloatArray]]:
    """
    Eigenvalues of ∂f/∂x [1/s] (both one-sided Jacobians) at each point (x, u) of the envelope.

    Each comes with its point of :func:`envelope`.
    """
    found = []
    for x, u in envelope(model):
        values = [np.linalg.eigvals(j) for j in jacobians(model.f, x, u)]
        found.append((np.concatenate(values).astype(np.complex128), x, u))
    return found


def stable_step(eigenvalue: complex, method: str) -> float:
    """Largest dt [s] with |R(λ t)| <= 1 for all 0 < t <= dt (inf when λ does not decay)."""
    coefficients = _polynomial(method)
    if eigenvalue.real >= -1e-9 * max(1.0, abs(eigenvalue)):
        return math.inf
    if len(coefficients) == 2:  # Euler: |1 + λ t| <= 1  <=>  t <= -2 Re λ / |λ|²
        return -2.0 * eigenvalue.real / abs(eigenvalue) ** 2
    # Scan the ray z = λ t out past the region (|z| <= 3 contains RK4's), then bisect.
    scale = 3.2 / abs(eigenvalue)
    steps = np.linspace(0.0, scale, 4001)[1:]
    gains = np.abs(np.polyval(coefficients[::-1], eigenvalue * steps))
    outside = np.nonzero(gains > 1.0)[0]
    if not len(outside):
        return scale
    high = float(steps[outside[0]])
    low = float(steps[outside[0] - 1]) if outside[0] else 0.0
    for _ in range(60):
        middle = 0.5 * (low + high)
        inside = abs(np.polyval(coefficients[::-1], eigenvalue * middle)) <= 1.0
        low, high = (middle, high) if inside else (low, middle)
    return low


def limiting_point(model: Model[Any], method: str, oscillatory: bool = True
                   ) -> tuple[float, FloatArray, FloatArray]:
    """
    (largest stable dt [s], state, input) at the envelope point that limits ``method``.

    ``oscillatory=False`` keeps only the decay rate Re λ of each eigenvalue: the stiffness
    limit, beyond which a decaying mode blows up at once, as opposed to the slow growth a
    method gives a lightly damped oscillation (Euler amplifies every undamped one).
    """
    _polynomial(method)
    best = (math.inf, model.default_state(), np.zeros(len(model.input_names)))
    for values, x, u in eigenvalues(model):
        lams = values if oscillatory else values.real.astype(np.complex128)
        dt = min((stable_step(complex(lam), method) for lam in lams), default=math.inf)
        if dt < best[0]:
            best = (dt, x, u)
    return best


def max_stable_dt(model: Model[Any], method: str, oscillatory: bool = True) -> float:
    """
    Largest fixed step [s] for which ``method`` is stable over the model's envelope.

    inf when no eigenvalue limits it, e.g. kinematic models; see :func:`limiting_point`.
    """
    return limiting_point(model, method, oscillatory)[0]


def speed_bound(model: Model[Any]) -> float:
    """
    Bound on every |body twist component| [m/s or rad/s].

    :data:`SPEED_MARGIN` times the largest steady speed the input limits sustain on any axis;
    inf when nothing limits the speed (no losses against the drive).
    """
    return SPEED_MARGIN * max(reachable_velocity(model, axis) for axis in range(3))
