# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Balance controller of the one-wheel robot: gain-scheduled LQR about steady turns (no ROS).

The error state is z = (lean θ, lean rate θ̇, yaw rate φ̇, spin rate ψ̇, rotor rate β̇); yaw,
position and wheel angles do not enter the dynamics. The reference for a commanded forward
speed v and yaw rate Ω is the steady turn ψ̇ = v/R, φ̇ = Ω at the lean of the steady-turn
relation (``OneWheel.steady_turn_lean``), rotor at rest: forward speed goes through the drive
torque, turning through the lean it commands, balance through the reaction wheel.

The yaw rate is not controllable to first order. Linearised about upright rolling, A3 φ̈ =
-J_D ψ̇ θ̇, so H = A3 φ̇ + J_D ψ̇ θ (to first order the vertical angular momentum about the
contact point, on which neither internal torque nor the contact force acts) stays constant
whatever the inputs; about a leaning turn the drive torque moves φ̇ and ψ̇ only together. Only
second-order effects (driving while leaning: dH/dt ≈ -m_t R² T_d θ / (J_D + m_t R²)) turn the
robot. So the gain is scheduled on the commanded speed and the current lean: A, B are central
differences of the model about the steady turn at that speed and lean (upright rolling where
that lean has no steady turn), and K = R⁻¹ Bᵀ P with P from
``scipy.linalg.solve_continuous_are`` for Bryson weights Q = diag(1/z_max²) (:data:`ERROR_SCALES`),
R = diag(1/u_max²). The Riccati equation needs the uncontrollable mode stable, so it is solved
for A - ε w wᵀ, w the unit left null vector of [A B] (:func:`invariant_direction`); by Brauer's
theorem the true closed loop A - B K then has the design's eigenvalues, except that mode at
exactly 0. Designs are cached on a grid of speed and lean. The drive torque feeds forward the
rolling resistance at the reference; the inputs are saturated at the model's limits.

What cannot be controlled is traded: a yaw-rate error costs ten times a speed error of the same
number (0.1 rad/s against 0.5 m/s), so a turn's yaw rate is followed closely and the speed
settles where the heading momentum allows (1 m/s, 0.3 rad/s: 0.99 m/s, 0.300 rad/s; 2 m/s,
-0.5 rad/s: 1.45 m/s, -0.515 rad/s). A 5° lean disturbance at 1 m/s is upright within 1° in
about a second; its heading momentum goes into speed (the robot rolls on at ~1.9 m/s).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt
import scipy.linalg  # type: ignore[import-untyped]

from .models.base import FloatArray
from .models.one_wheel import (FALLEN_LEAN, LEAN, LEAN_RATE, OneWheel, ROTOR_RATE, SPIN_RATE,
                               YAW_RATE)

#: The states z of the design, as indices of the model's state.
STATES = (LEAN, LEAN_RATE, YAW_RATE, SPIN_RATE, ROTOR_RATE)

#: Largest expected error of each state in STATES, for the Bryson weights [rad, rad/s, rad/s,
#: m/s (forward speed, divided by R), rad/s].
ERROR_SCALES = (0.05, 0.5, 0.1, 0.5, 300.0)

#: Decay ε given to the uncontrollable heading-momentum mode in the design model [1/s].
INVARIANT_DECAY = 0.1


@dataclasses.dataclass(frozen=True)
class BalanceDesign:
    """One LQR design: the linearisation point, A, B, the gain and the closed loop."""

    speed: float                 # forward speed of the linearisation [m/s]
    lean: float                  # lean of the linearisation [rad]
    a: FloatArray                # ∂ż/∂z [1/s]
    b: FloatArray                # ∂ż/∂u
    gain: FloatArray             # K, u = u_ref - K (z - z_ref), one row per input
    closed_loop_eigenvalues: npt.NDArray[np.complex128]  # of A - B K [1/s]


def linearise(model: OneWheel, x: FloatArray, states: tuple[int, ...]
              ) -> tuple[FloatArray, FloatArray]:
    """Return (A, B) of the states ``states`` at ``x`` with zero input, by central differences."""
    zero = np.zeros(len(model.input_names))
    columns = []
    for i in states:
        step = 1e-6 * max(1.0, abs(float(x[i])))
        up, down = np.array(x, dtype=float), np.array(x, dtype=float)
        up[i] += step
        down[i] -= step
        columns.append((model.f(up, zero)[list(states)] - model.f(down, zero)[list(states)])
                       / (2.0 * step))
    inputs = []
    for k in range(len(zero)):
        probe = zero.copy()
        probe[k] = 1e-3
        inputs.append((model.f(x, probe)[list(states)] - model.f(x, -probe)[list(states)])
                      / 2e-3)
    return np.column_stack(columns), np.column_stack(inputs)


def invariant_direction(a: FloatArray, b: FloatArray) -> FloatArray:
    """
    Return the unit w with wᵀA = 0 and wᵀB = 0 (the uncontrollable heading momentum).

    Zeros if [A B] has full rank.
    """
    left, values, _ = np.linalg.svd(np.hstack([a, b]))
    if values[-1] > 1e-9 * values[0]:
        return np.zeros(len(a))
    return np.asarray(left[:, -1], dtype=float)


def design(model: OneWheel, speed: float, lean: float = 0.0) -> BalanceDesign:
    """
    Design the LQR about the steady turn at forward ``speed`` [m/s] and ``lean`` [rad].

    The linearisation point is upright rolling by default, and where that lean has no steady
    turn.
    """
    x = model.default_state()
    x[SPIN_RATE] = speed / model.params.wheel_radius
    try:
        x[YAW_RATE] = model.steady_turn_yaw_rate(speed, lean)
        x[LEAN] = lean
    except ValueError:
        pass
    scales = np.array(ERROR_SCALES)
    scales[3] /= model.params.wheel_radius
    _, high = model.input_limits()
    q, r = np.diag(1.0 / scales ** 2), np.diag(1.0 / high ** 2)
    a, b = linearise(model, x, STATES)
    damped = a - INVARIANT_DECAY * np.outer(*(2 * [invariant_direction(a, b)]))
    gain = np.linalg.solve(r, b.T @ scipy.linalg.solve_continuous_are(damped, b, q, r))
    return BalanceDesign(speed, float(x[LEAN]), a, b, gain,
                         np.linalg.eigvals(a - b @ gain).astype(np.complex128))


class BalanceController:
    """Drive and reaction torques for a commanded forward speed and yaw rate, each tick."""

    def __init__(self, model: OneWheel, max_lean: float = math.radians(20.0),
                 speed_step: float = 0.05, lean_step: float = math.radians(0.25)) -> None:
        if not 0.0 < max_lean < FALLEN_LEAN:
            raise ValueError(f'max_lean = {max_lean!r}: must be in (0, {FALLEN_LEAN:.4f}) rad')
        for name, step in (('speed_step', speed_step), ('lean_step', lean_step)):
            if not (step > 0.0 and math.isfinite(step)):
                raise ValueError(f'{name} = {step!r}: must be a finite number > 0')
        self.model = model
        self.max_lean = max_lean
        self.speed_step = speed_step
        self.lean_step = lean_step
        self.low, self.high = model.input_limits()
        self._designs: dict[tuple[int, int], BalanceDesign] = {}
        self._reference: tuple[float, float, float] = (0.0, 0.0, 0.0)  # speed, yaw rate, lean

    def design_for(self, speed: float, lean: float) -> BalanceDesign:
        """Return the cached design nearest to (``speed`` [m/s], ``lean`` [rad]) on the grid."""
        key = (round(speed / self.speed_step), round(lean / self.lean_step))
        if key not in self._designs:
            self._designs[key] = design(self.model, key[0] * self.speed_step,
                                        key[1] * self.lean_step)
        return self._designs[key]

    def reference_lean(self, speed: float, yaw_rate: float) -> float:
        """Lean [rad] of the steady turn, within ±max_lean (the last one is kept)."""
        if self._reference[:2] == (speed, yaw_rate):
            return self._reference[2]
        try:
            lean = self.model.steady_turn_lean(speed, yaw_rate)
        except ValueError:  # no steady turn this tight: lean as far as allowed
            lean = -math.copysign(self.max_lean, speed * yaw_rate)
        lean = min(max(lean, -self.max_lean), self.max_lean)
        self._reference = (speed, yaw_rate, lean)
        return lean

    def command(self, x: FloatArray, speed: float, yaw_rate: float) -> FloatArray:
        """
        Return (drive_torque, reaction_torque) [N·m] at state ``x`` for a commanded twist.

        The command is the forward ``speed`` [m/s] and ``yaw_rate`` [rad/s]; the torques are
        saturated at the input limits.
        """
        model = self.model
        lean_ref = self.reference_lean(speed, yaw_rate)
        spin_ref = speed / model.params.wheel_radius
        reference = model.default_state()
        reference[LEAN], reference[YAW_RATE], reference[SPIN_RATE] = lean_ref, yaw_rate, spin_ref
        chosen = self.design_for(speed, float(x[LEAN]))
        error = (np.asarray(x, dtype=float) - reference)[list(STATES)]
        feed_forward = np.array([model.rolling_torque(spin_ref) * math.cos(lean_ref), 0.0])
        return np.clip(feed_forward - chosen.gain @ error, self.low, self.high)


class TwistBalance:
    """The balance controller behind the cmd_vel bridge's twist-controller interface."""

    #: The twist axes a cmd_vel drives: forward speed and yaw rate.
    controllable = np.array([True, False, True])
    #: Every commanded yaw rate is tried (the lean it needs is capped at max_lean).
    unreachable = False

    def __init__(self, model: OneWheel) -> None:
        self.balance = BalanceController(model)

    def reset(self) -> None:
        """Nothing to clear: the balance loop has no integrator."""

    def compute(self, x: FloatArray, reference: FloatArray, reference_rate: FloatArray,
                dt: float, fresh_matrix: bool = True) -> FloatArray:
        """Return the torques for the reference twist (vx, vy, wz) at state ``x``."""
        return self.balance.command(x, float(reference[0]), float(reference[2]))
