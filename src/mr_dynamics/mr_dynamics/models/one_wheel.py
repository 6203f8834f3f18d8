# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
One-wheel robot: rolling disk, carrier and reaction wheel, by Kane's method (reference §9).

The robot of the IJSETR 2015 paper (seed 002), with the equations corrected in reference §9.3:
a thin disk (mass M, radius R, diametral inertia I_D, axial J_D) rolls without slipping on a
horizontal plane; a carrier (m_c; I_cx, I_cy, I_cz about roll, axle and disk-plane axes) sits at
the disk centre G, does not spin with the disk and keeps the lean frame's attitude (the paper's
α = 0); a reaction wheel (m_w; J_w about the roll axis, I_w transverse) on the carrier spins
about the roll (heading) axis. Every mass centre is at G; m_t = M + m_c + m_w.

State ``[x, y, yaw, lean, spin, rotor, yaw_rate, lean_rate, spin_rate, rotor_rate]``: the contact
point in the world [m], yaw φ [rad], lean θ (about the heading axis, > 0 leaning right,
REP-103) [rad], disk angle ψ about its axle (> 0 rolls forward) and rotor angle β relative to
the carrier [rad], and their rates [rad/s]. Inputs ``(drive_torque, reaction_torque)`` [N·m]:
T_d between carrier and disk about the axle, T_w between carrier and rotor about the roll axis.
With Kane's speeds u1 = θ̇, u2 = ψ̇ + φ̇ sin θ, u3 = φ̇ cos θ (the disk's angular velocity in
the lean frame L) and u4 = β̇ (``tools/derive_one_wheel.py`` derives them by
``sympy.physics.mechanics.KanesMethod``; ``one_wheel_equations.py`` is the generated code)::

    A1 u̇1 = m_t g R sin θ + (J_D + m_t R²) u2 u3 - (I_D + I_cz - I_cy) u3² tan θ - T_w
    (J_D + m_t R²) u̇2 = -m_t R² u1 u3 + T_d - T_rr cos θ
    A3 u̇3 = (I_D + I_cz - I_cy) u1 u3 tan θ - (I_cy + I_w) u1 u3 tan θ sec² θ - J_D u1 u2
            - T_d tan θ + T_rr sin θ
    u̇4 = T_w / J_w - u̇1
    A1 = I_D + I_cx + m_t R²,   A3 = I_D + I_cz + I_w + (I_cy + I_w) tan² θ
    φ̇ = u3 / cos θ,  ψ̇ = u2 - u3 tan θ,  ẋ = R ψ̇ cos φ,  ẏ = R ψ̇ sin φ

Rolling resistance (off by default; ``terrain=`` presets fill it) is the moment of the normal
force m_t g (static load) shifted C_rr R ahead of the contact: T_rr = C_rr m_t g R tanh(ψ̇/ε)
about the horizontal axle direction, dissipating T_rr ψ̇ cos θ. Energy E = T + m_t g R cos θ
obeys dE/dt = T_d ψ̇ + T_w β̇ - T_rr ψ̇ cos θ (:meth:`OneWheel.power`).

The base frame (base_link) is at the contact point with the lean frame's axes (x heading, z
through the disk centre, which is at z = R): :meth:`~OneWheel.pose3d` rotates by yaw, then
lean. The model is singular at |θ| = 90° (the disk flat): :meth:`~OneWheel.fault` reports a
fall at |θ| >= 80°. The encoders (disk spin, rotor) give the distance R ψ but no yaw: odometry
takes yaw from a gyro (``odometry_yaw_from_gyro``).

Upright rolling is stable without control above ψ̇² = m_t g R I3 / (J_D (J_D + m_t R²)),
I3 = I_D + I_cz + I_w (4.39 rad/s, 0.94 m/s, with the defaults); upright at rest, the default
state, is an equilibrium that falls with time constant √(A1 / (m_t g R)) = 0.16 s unless
balanced (:mod:`mr_dynamics.balance`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Callable, Sequence

import numpy as np

from . import one_wheel_equations as equations
from .base import (Body, ClosureDynamics, FloatArray, ListFunction, Model, register,
                   RobotDescription, Twist, Wheel)
from ..friction import GRAVITY
from ..params import param, ParamsBase

#: |lean| at which the robot has fallen [rad] (the equations are singular at 90°).
FALLEN_LEAN = math.radians(80.0)

LEAN, SPIN, ROTOR, YAW_RATE, LEAN_RATE, SPIN_RATE, ROTOR_RATE = range(3, 10)

Vector3 = tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class OneWheelParams(ParamsBase):
    """
    Parameters of ``one_wheel`` (defaults: the paper's robot, reference §9.2).

    Printed in the paper: M = 1.81 kg, R = 0.215 m, m = m_c + m_w = 1.5 kg. Chosen, since the
    paper prints no inertias: a thin uniform disk (I_D = M R²/4, J_D = M R²/2); m split 1.0 kg
    carrier and 0.5 kg rotor; the rotor a uniform disk of radius 0.065 m (the printed 0.65 m
    cannot fit in R; J_w = m_w r²/2, I_w = m_w r²/4); carrier inertias 1e-3 kg·m² (a compact
    1 kg block of ~0.08 m). Input limits: see the fields.
    """

    SECTION = 'one_wheel'
    wheel_radius: float = param(0.215, 'm', 'disk radius R', gt=0.0)
    wheel_mass: float = param(1.81, 'kg', 'disk mass M', gt=0.0)
    wheel_diametral_inertia: float = param(0.020917, 'kg·m²', 'disk inertia about a diameter '
                                           'I_D (default: thin disk, M R²/4)', gt=0.0)
    wheel_axial_inertia: float = param(0.041834, 'kg·m²', 'disk inertia about its axle J_D '
                                       '(default: thin disk, M R²/2)', gt=0.0)
    carrier_mass: float = param(1.0, 'kg', 'carrier mass m_c (centred at the disk centre)',
                                ge=0.0)
    carrier_roll_inertia: float = param(1e-3, 'kg·m²', 'carrier inertia about the roll '
                                        '(heading) axis I_cx', ge=0.0)
    carrier_pitch_inertia: float = param(1e-3, 'kg·m²', 'carrier inertia about the disk axle '
                                         'I_cy', ge=0.0)
    carrier_yaw_inertia: float = param(1e-3, 'kg·m²', 'carrier inertia about the axis in the '
                                       'disk plane through the contact I_cz', ge=0.0)
    rotor_mass: float = param(0.5, 'kg', 'reaction-wheel mass m_w (centred at the disk centre)',
                              ge=0.0)
    rotor_inertia: float = param(1.05625e-3, 'kg·m²', 'reaction-wheel inertia about its spin '
                                 '(roll) axis J_w (default: disk of 0.065 m, m_w r²/2)', gt=0.0)
    rotor_transverse_inertia: float = param(5.28125e-4, 'kg·m²', 'reaction-wheel inertia '
                                            'about a diameter I_w (default: m_w r²/4)', ge=0.0)
    rolling_resistance: float = param(0.0, '1', 'rolling-resistance coefficient C_rr (load '
                                      'm_t g; 0: none, as in the paper)', ge=0.0)
    friction_smoothing: float = param(0.05, 'rad/s', 'spin rate over which rolling resistance '
                                      'ramps up (tanh)', gt=0.0)
    drive_torque_limit: float = param(2.0, 'N·m', 'saturation of |drive_torque| (default: '
                                      "2.2 m/s² upright, a small gearmotor's stall torque)",
                                      gt=0.0, allow_inf=True)
    reaction_torque_limit: float = param(2.0, 'N·m', 'saturation of |reaction_torque| '
                                         '(default: holds a 16.6° lean, m_t g R sin θ)',
                                         gt=0.0, allow_inf=True)


def _bisect(function: Callable[[float], float], low: float, high: float) -> float:
    """Root of ``function`` between ``low`` and ``high``, where its signs differ (to 1e-15)."""
    f_low = function(low)
    for _ in range(200):
        middle = 0.5 * (low + high)
        if abs(high - low) < 1e-15 or middle in (low, high):
            break
        f_middle = function(middle)
        if (f_middle > 0.0) == (f_low > 0.0):
            low, f_low = middle, f_middle
        else:
            high = middle
    return 0.5 * (low + high)


@register
class OneWheel(ClosureDynamics, Model[OneWheelParams]):
    """Rolling disk with a carrier and a roll-axis reaction wheel (see the module docstring)."""

    kind = 'one_wheel'
    Params = OneWheelParams
    description = ("one-wheel robot: rolling disk, carrier and reaction wheel (Kane's method), "
                   'inputs (drive_torque, reaction_torque)')
    state_names = ('x', 'y', 'yaw', 'lean', 'spin', 'rotor', 'yaw_rate', 'lean_rate',
                   'spin_rate', 'rotor_rate')
    input_names = ('drive_torque', 'reaction_torque')
    input_units = ('N·m', 'N·m')
    wheel_joint_names = ('wheel_joint', 'reaction_wheel_joint')
    wheel_angle_indices = (SPIN, ROTOR)  # (disk angle ψ, rotor angle β) [rad], unwrapped
    planar = False
    balancing = True
    has_fault_condition = True
    list_dynamics = True
    odometry_yaw_from_gyro = True

    def __init__(self, params: OneWheelParams) -> None:
        super().__init__(params)
        p = params
        #: Total mass m_t [kg].
        self.total_mass = p.wheel_mass + p.carrier_mass + p.rotor_mass
        self._constants = (p.wheel_radius, p.wheel_mass, p.wheel_diametral_inertia,
                           p.wheel_axial_inertia, p.carrier_mass, p.carrier_roll_inertia,
                           p.carrier_pitch_inertia, p.carrier_yaw_inertia, p.rotor_mass,
                           p.rotor_inertia, p.rotor_transverse_inertia, GRAVITY)
        #: Weight moment m_t g R [N·m]: the reaction torque that holds lean θ is it × sin θ.
        self.weight_moment = self.total_mass * GRAVITY * p.wheel_radius
        self._rolling_torque = p.rolling_resistance * self.weight_moment
        self._limits = (p.drive_torque_limit, p.reaction_torque_limit)

    # --- dynamics -----------------------------------------------------------------------
    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        high = np.array(self._limits)
        return -high, high

    def _saturated(self, u: Sequence[float] | FloatArray) -> tuple[float, float]:
        (drive_max, reaction_max), drive, reaction = self._limits, float(u[0]), float(u[1])
        return (min(max(drive, -drive_max), drive_max),
                min(max(reaction, -reaction_max), reaction_max))

    def rolling_torque(self, spin_rate: float) -> float:
        """Rolling-resistance moment T_rr = C_rr m_t g R tanh(ψ̇/ε) [N·m]."""
        if not self._rolling_torque:
            return 0.0
        return self._rolling_torque * math.tanh(spin_rate / self.params.friction_smoothing)

    @functools.cached_property
    def _derivative(self) -> ListFunction:
        """
        Build the derivative as a closure over the constants (see the module docstring).

        Kane's equations as the module docstring writes them, with their coefficients
        combined once: the generated ``one_wheel_equations.accelerations`` to rounding
        (tests hold them to it), in fewer operations.
        """
        p = self.params
        (drive_max, reaction_max), radius = self._limits, p.wheel_radius
        rolling, smoothing = self._rolling_torque, p.friction_smoothing
        i_d, j_d, j_w = p.wheel_diametral_inertia, p.wheel_axial_inertia, p.rotor_inertia
        i_cy, i_w = p.carrier_pitch_inertia, p.rotor_transverse_inertia
        mr2 = self.total_mass * radius ** 2  # m_t R²
        roll_inertia = i_d + p.carrier_roll_inertia + mr2  # A1
        spin_inertia = j_d + mr2  # J_D + m_t R²
        yaw_spin = i_d + p.carrier_yaw_inertia - i_cy  # I_D + I_cz - I_cy
        upright_yaw, tilt_yaw = i_d + p.carrier_yaw_inertia + i_w, i_cy + i_w  # A3 = a + b tan²
        weight = self.weight_moment
        sin, cos, tanh = math.sin, math.cos, math.tanh

        def derivative(x: list[float], u: list[float]) -> list[float]:
            yaw, lean, yaw_rate, lean_rate, spin_rate, rotor_rate = x[2], x[3], *x[6:10]
            drive, reaction = u[0], u[1]
            drive = drive_max if drive > drive_max else -drive_max if drive < -drive_max \
                else drive
            reaction = reaction_max if reaction > reaction_max else -reaction_max \
                if reaction < -reaction_max else reaction
            sin_lean, cos_lean = sin(lean), cos(lean)
            tan_lean = sin_lean / cos_lean
            u2, u3 = spin_rate + yaw_rate * sin_lean, yaw_rate * cos_lean
            u13 = lean_rate * u3
            resisting = rolling * tanh(spin_rate / smoothing) if rolling else 0.0
            lean_accel = (weight * sin_lean + spin_inertia * u2 * u3
                          - yaw_spin * tan_lean * u3 * u3 - reaction) / roll_inertia
            u2_dot = (drive - mr2 * u13 - resisting * cos_lean) / spin_inertia
            u3_dot = (yaw_spin * tan_lean * u13 - tilt_yaw * u13 * tan_lean / (cos_lean * cos_lean)
                      - j_d * u2 * lean_rate - tan_lean * drive + resisting * sin_lean) / \
                (upright_yaw + tilt_yaw * tan_lean * tan_lean)
            yaw_accel = (u3_dot + u3 * tan_lean * lean_rate) / cos_lean
            spin_accel = u2_dot - yaw_accel * sin_lean - yaw_rate * cos_lean * lean_rate
            speed = radius * spin_rate
            return [speed * cos(yaw), speed * sin(yaw), yaw_rate, lean_rate, spin_rate,
                    rotor_rate, yaw_accel, lean_accel, spin_accel, reaction / j_w - lean_accel]
        return derivative

    def fault(self, x: FloatArray | Sequence[float]) -> str:
        lean = float(x[LEAN])
        if abs(lean) >= FALLEN_LEAN:
            return (f'fallen: lean = {math.degrees(lean):.1f}° is beyond ±80° (the one-wheel '
                    'model is singular when the disk lies flat)')
        return ''

    # --- states -------------------------------------------------------------------------
    def velocity_indices(self) -> tuple[int, ...]:
        return (YAW_RATE, LEAN_RATE, SPIN_RATE, ROTOR_RATE)

    def steady_turn_lean(self, speed: float, yaw_rate: float) -> float:
        """
        Return the lean [rad] of the steady turn at ``speed`` [m/s] and ``yaw_rate`` [rad/s].

        ``speed`` is the forward speed; the turn is without torques (lean acceleration zero,
        §9.1 test 2). ValueError if the lean is beyond 80°.
        """
        spin_rate = speed / self.params.wheel_radius

        def lean_accel(lean: float) -> float:
            state = [0.0, 0.0, 0.0, lean, 0.0, 0.0, yaw_rate, 0.0, spin_rate, 0.0]
            return self.f_list(state, [0.0, 0.0])[LEAN_RATE]
        upright = lean_accel(0.0)
        if upright == 0.0:
            return 0.0
        end = -math.copysign(FALLEN_LEAN, upright)  # the turn leans against the upright push
        if lean_accel(end) * upright > 0.0:
            raise ValueError(f'speed = {speed!r} m/s, yaw_rate = {yaw_rate!r} rad/s: no steady '
                             'turn within ±80° of lean')
        return _bisect(lean_accel, 0.0, end)

    def steady_turn_yaw_rate(self, speed: float, lean: float) -> float:
        """
        Return the yaw rate [rad/s] of the steady turn at ``speed`` [m/s] and ``lean`` [rad].

        ``speed`` is the forward speed. The yaw rate is the smaller root of the lean
        acceleration, a quadratic in the yaw rate (§9.1 test 2); ValueError if there is none
        (too slow to hold that lean).
        """
        spin_rate = speed / self.params.wheel_radius

        def lean_accel(yaw_rate: float) -> float:
            state = [0.0, 0.0, 0.0, lean, 0.0, 0.0, yaw_rate, 0.0, spin_rate, 0.0]
            return self.f_list(state, [0.0, 0.0])[LEAN_RATE]
        c, ahead, behind = lean_accel(0.0), lean_accel(1.0), lean_accel(-1.0)
        a, b = 0.5 * (ahead + behind) - c, 0.5 * (ahead - behind)
        discriminant = b * b - 4.0 * a * c
        if c == 0.0:
            return 0.0
        if discriminant < 0.0 or (a == 0.0 and b == 0.0):
            raise ValueError(f'speed = {speed!r} m/s, lean = {lean!r} rad: no steady turn (too '
                             'slow to hold that lean)')
        return -2.0 * c / (b + math.copysign(math.sqrt(discriminant), b))

    def moving_state(self, twist: Sequence[float], u: FloatArray | None = None) -> FloatArray:
        """
        Return the steady turn at the origin with the forward speed and yaw rate of ``twist``.

        Forward speed twist[0] [m/s] and yaw rate twist[2] [rad/s] (upright rolling when it is
        0); twist[1] is ignored.
        """
        speed, yaw_rate = float(twist[0]), float(twist[2])
        x = self.default_state()
        x[LEAN] = self.steady_turn_lean(speed, yaw_rate)
        x[YAW_RATE] = yaw_rate
        x[SPIN_RATE] = speed / self.params.wheel_radius
        return x

    # --- outputs ------------------------------------------------------------------------
    def pose3d(self, x: FloatArray) -> tuple[Vector3, tuple[float, float, float, float]]:
        """Contact point [m] and the lean frame's quaternion (x, y, z, w): yaw, then lean."""
        px, py, yaw = self.pose(x)
        cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
        cl, sl = math.cos(0.5 * float(x[LEAN])), math.sin(0.5 * float(x[LEAN]))
        return (px, py, 0.0), (cy * sl, sy * sl, sy * cl, cy * cl)

    def body_twist(self, x: FloatArray, u: FloatArray | None = None) -> Twist:
        """(contact-point speed R ψ̇ [m/s], 0, yaw rate φ̇ [rad/s])."""
        return self.params.wheel_radius * float(x[SPIN_RATE]), 0.0, float(x[YAW_RATE])

    def body_twist3d(self, x: FloatArray, u: FloatArray | None = None
                     ) -> tuple[Vector3, Vector3]:
        """
        Return the contact point's velocity [m/s] and the lean frame's angular velocity [rad/s].

        They are (R ψ̇, 0, 0) and (θ̇, φ̇ sin θ, φ̇ cos θ), both in base_link.
        """
        lean, yaw_rate = float(x[LEAN]), float(x[YAW_RATE])
        return ((self.params.wheel_radius * float(x[SPIN_RATE]), 0.0, 0.0),
                (float(x[LEAN_RATE]), yaw_rate * math.sin(lean), yaw_rate * math.cos(lean)))

    def twist_rate3d(self, x: FloatArray, u: FloatArray) -> tuple[Vector3, Vector3]:
        dx = self.f(x, u)
        lean, yaw_rate, lean_rate = float(x[LEAN]), float(x[YAW_RATE]), float(x[LEAN_RATE])
        yaw_accel, sin_lean, cos_lean = float(dx[YAW_RATE]), math.sin(lean), math.cos(lean)
        return ((self.params.wheel_radius * float(dx[SPIN_RATE]), 0.0, 0.0),
                (float(dx[LEAN_RATE]), yaw_accel * sin_lean + yaw_rate * cos_lean * lean_rate,
                 yaw_accel * cos_lean - yaw_rate * sin_lean * lean_rate))

    def wheel_speeds(self, x: FloatArray, u: FloatArray | None = None) -> FloatArray:
        """(disk spin rate ψ̇, rotor rate β̇ relative to the carrier) [rad/s]."""
        return np.array([float(x[SPIN_RATE]), float(x[ROTOR_RATE])])

    def wheel_torques(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """(drive torque T_d, reaction torque T_w) [N·m], saturated."""
        return np.array(list(self._saturated(u)), dtype=float)

    def forward_kinematics(self, wheel_speeds: FloatArray | Sequence[float]
                           ) -> tuple[float, float, float]:
        """(R ψ̇, 0, 0): the disk encoder gives the distance; no encoder sees yaw."""
        return self.params.wheel_radius * float(wheel_speeds[0]), 0.0, 0.0

    def _speeds(self, x: FloatArray) -> tuple[float, float, float, float]:
        """Kane's speeds (u1, u2, u3, u4) [rad/s] of state ``x``."""
        lean, yaw_rate = float(x[LEAN]), float(x[YAW_RATE])
        return (float(x[LEAN_RATE]), float(x[SPIN_RATE]) + yaw_rate * math.sin(lean),
                yaw_rate * math.cos(lean), float(x[ROTOR_RATE]))

    def kinetic_energy(self, x: FloatArray, u: FloatArray | None = None) -> float:
        return equations.kinetic_energy(float(x[LEAN]), *self._speeds(x), self._constants)

    def potential_energy(self, x: FloatArray) -> float:
        """Gravitational energy m_t g R cos θ [J] above the ground plane."""
        return self.weight_moment * math.cos(float(x[LEAN]))

    def energy(self, x: FloatArray, u: FloatArray | None = None) -> float:
        """Kinetic plus gravitational energy [J]."""
        return self.kinetic_energy(x) + self.potential_energy(x)

    def power(self, x: FloatArray, u: FloatArray) -> tuple[float, float]:
        """(T_d ψ̇ + T_w β̇, T_rr ψ̇ cos θ) [W]: d(energy)/dt is their difference."""
        drive, reaction = self._saturated(u)
        spin_rate = float(x[SPIN_RATE])
        supplied = drive * spin_rate + reaction * float(x[ROTOR_RATE])
        return supplied, self.rolling_torque(spin_rate) * spin_rate * math.cos(float(x[LEAN]))

    def robot_description(self) -> RobotDescription:
        """
        Carrier, disk and reaction wheel, every centre of mass at the disk centre (0, 0, R).

        base_link is the lean frame at the contact point: the carrier is fixed to it (I_cx,
        I_cy, I_cz about x, y, z); the disk spins about +y (J_D; I_D about a diameter), the
        rotor about +x (J_w; I_w transverse). Their masses sum to m_t.
        """
        p = self.params
        centre = (0.0, 0.0, p.wheel_radius)
        carrier = Body('carrier', p.carrier_mass, centre,
                       (p.carrier_roll_inertia, p.carrier_pitch_inertia, p.carrier_yaw_inertia,
                        0.0, 0.0, 0.0))
        disk = Wheel(0, 'wheel', p.wheel_radius, centre, (0.0, 1.0, 0.0),
                     p.wheel_axial_inertia, p.wheel_mass, p.wheel_diametral_inertia)
        rotor = Wheel(1, 'reaction_wheel', None, centre, (1.0, 0.0, 0.0), p.rotor_inertia,
                      p.rotor_mass, p.rotor_transverse_inertia)
        return RobotDescription((carrier,), (disk, rotor))
