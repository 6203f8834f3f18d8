# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The model protocol shared by every robot kind, and the wheeled-model base with actuators.

A model is a time-invariant ODE ``dx/dt = f(x, u)`` on flat arrays whose order is fixed by
``state_names`` and ``input_names``. Angles are in rad; yaw is integrated unwrapped by ``f`` and
wrapped by the caller (:meth:`Model.wrap`). Kinematic models (unicycle) have no velocity
states: their twist and wheel speeds come from the input, so those methods take ``u``.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Sequence

import numpy as np
import numpy.typing as npt

from ..actuators import make_actuator
from ..params import ParamsBase

FloatArray = npt.NDArray[np.float64]


def wrap_angle(angle: float) -> float:
    """Angle wrapped to [-π, π) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a rotation by ``yaw`` about +z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


class Model:
    """Base of every model: the public API of ``mr_dynamics.models``.

    Subclasses set ``kind``, ``Params``, ``state_names``, ``input_names`` and implement ``f``.
    The planar pose is the states ``x``, ``y``, ``yaw`` at ``pose_indices``.
    """

    kind: ClassVar[str]
    Params: ClassVar[type[ParamsBase]]
    description: ClassVar[str] = ''
    pose_indices: ClassVar[tuple[int, int, int]] = (0, 1, 2)
    #: Default joint names of the wheels, in the order of wheel_speeds().
    wheel_joint_names: ClassVar[tuple[str, ...]] = ()

    state_names: tuple[str, ...]
    input_names: tuple[str, ...]

    def __init__(self, params: ParamsBase) -> None:
        self.params = params
        self.wrapped_indices: tuple[int, ...] = (self.pose_indices[2],)

    # --- dynamics -----------------------------------------------------------------------
    def f(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """State derivative dx/dt for state ``x`` and input ``u``."""
        raise NotImplementedError

    def default_state(self) -> FloatArray:
        """The rest state at the origin."""
        return np.zeros(len(self.state_names))

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        """Lower and upper bounds of each input (±inf where unbounded)."""
        n = len(self.input_names)
        return np.full(n, -math.inf), np.full(n, math.inf)

    @property
    def input_unit(self) -> str:
        """Unit of the inputs ('N·m', 'V', or a mixed description)."""
        return ''

    # --- state bookkeeping --------------------------------------------------------------
    def wrap(self, x: FloatArray, in_place: bool = False) -> FloatArray:
        """``x`` (a copy unless ``in_place``) with the yaw and other wrapped angles in [-π, π)."""
        y = x if in_place else np.array(x, dtype=float)
        for i in self.wrapped_indices:
            y[i] = wrap_angle(float(y[i]))
        return y

    def velocity_indices(self) -> tuple[int, ...]:
        """Indices of the states that :meth:`zero_velocity` clears (velocities, currents)."""
        return ()

    def zero_velocity(self, x: FloatArray) -> FloatArray:
        """Copy of ``x`` at rest: velocities and actuator currents zeroed, poses kept."""
        y = np.array(x, dtype=float)
        y[list(self.velocity_indices())] = 0.0
        return y

    def with_pose(self, x: FloatArray, px: float, py: float, yaw: float) -> FloatArray:
        """Copy of ``x`` teleported to the planar pose (px [m], py [m], yaw [rad])."""
        y = np.array(x, dtype=float)
        ix, iy, iyaw = self.pose_indices
        y[ix], y[iy], y[iyaw] = px, py, yaw
        return y

    # --- outputs ------------------------------------------------------------------------
    def pose(self, x: FloatArray) -> tuple[float, float, float]:
        """Planar pose of the base frame (x [m], y [m], yaw [rad]) in the world frame."""
        ix, iy, iyaw = self.pose_indices
        return float(x[ix]), float(x[iy]), float(x[iyaw])

    def pose3d(self, x: FloatArray) -> tuple[tuple[float, float, float],
                                             tuple[float, float, float, float]]:
        """Base-frame position [m] and orientation quaternion (x, y, z, w) in the world frame."""
        px, py, yaw = self.pose(x)
        return (px, py, 0.0), yaw_quaternion(yaw)

    def body_twist(self, x: FloatArray, u: FloatArray | None = None) -> tuple[float, float, float]:
        """Base-frame twist (vx [m/s], vy [m/s], wz [rad/s])."""
        raise NotImplementedError

    def body_twist3d(self, x: FloatArray, u: FloatArray | None = None
                     ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Base-frame linear [m/s] and angular [rad/s] velocity vectors."""
        vx, vy, wz = self.body_twist(x, u)
        return (vx, vy, 0.0), (0.0, 0.0, wz)

    def twist_rate(self, x: FloatArray, u: FloatArray) -> tuple[float, float, float]:
        """Time derivative of :meth:`body_twist` (dvx/dt, dvy/dt, dwz/dt) under input ``u``.

        The default reads it from ``f`` the way ``body_twist`` reads the state, which holds
        whenever the twist components are states; kinematic models raise ValueError.
        """
        return self.body_twist(self.f(x, u))

    def wheel_speeds(self, x: FloatArray, u: FloatArray | None = None) -> FloatArray:
        """Wheel spin rates [rad/s], in the order of ``wheel_joint_names``."""
        return np.zeros(0)

    def wheel_positions(self, x: FloatArray) -> FloatArray:
        """Unwrapped wheel angles [rad], in the order of ``wheel_joint_names``."""
        return np.zeros(0)

    def wheel_torques(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """Torque applied at each wheel axle [N·m] for state ``x`` and input ``u``."""
        return np.zeros(0)

    def odometry_increment(self, previous: FloatArray, current: FloatArray
                           ) -> tuple[float, float, float]:
        """Body-frame motion (dx [m], dy [m], dyaw [rad]) an encoder model infers from two
        readings of :meth:`wheel_positions`; by default forward kinematics of the increments."""
        return self.forward_kinematics(np.asarray(current) - np.asarray(previous))

    def forward_kinematics(self, wheel_speeds: Sequence[float]) -> tuple[float, float, float]:
        """Base twist (vx, vy, wz) a no-slip encoder model infers from wheel rates [rad/s].

        Linear, so it also maps wheel-angle increments [rad] to body-frame pose increments.
        """
        raise NotImplementedError

    def motor_currents(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """Motor armature currents [A] (empty without DC motors)."""
        return np.zeros(0)

    def wheel_slip(self, x: FloatArray) -> tuple[list[float], list[float],
                                                 list[tuple[float, float, float]]] | None:
        """(slip ratios, slip angles [rad], contact forces (F_x, F_y, F_z) [N]) per wheel, or
        None for models without slip."""
        return None

    def kinetic_energy(self, x: FloatArray, u: FloatArray | None = None) -> float:
        """Kinetic energy of the whole robot [J]."""
        raise NotImplementedError

    def energy(self, x: FloatArray, u: FloatArray | None = None) -> float:
        """Total stored energy [J]: kinetic plus potential and actuator (magnetic) energy."""
        return self.kinetic_energy(x, u)

    def power(self, x: FloatArray, u: FloatArray) -> tuple[float, float]:
        """(power supplied by the inputs, power dissipated) [W]: d(energy)/dt = their gap."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f'{type(self).__name__}({self.params!r})'


class DifferentialWheels:
    """Mixin: two wheels (left, right) at ±half_track from the base origin, rolling, no slip."""

    params: Any
    half_track: float

    def forward_kinematics(self, wheel_speeds: Sequence[float]) -> tuple[float, float, float]:
        r, a = self.params.wheel_radius, self.half_track
        w_l, w_r = float(wheel_speeds[0]), float(wheel_speeds[1])
        return 0.5 * r * (w_l + w_r), 0.0, 0.5 * r * (w_r - w_l) / a

    def inverse_kinematics(self, twist: Sequence[float]) -> FloatArray:
        """Wheel rates (left, right) [rad/s] for the body twist (vx, vy, ω); vy is ignored."""
        r, a = self.params.wheel_radius, self.half_track
        v, w = float(twist[0]), float(twist[2])
        return np.array([(v - a * w) / r, (v + a * w) / r])


class WheeledModel(Model):
    """A model whose inputs drive wheels through an actuator (torque source or DC motor).

    Subclasses define the mechanical part: ``mech_state_names``, ``wheel_labels``,
    ``_wheel_speeds(xm)``, ``_f_mech(xm, wheel_speeds, tau) -> list``, ``_kinetic_energy(xm)``,
    ``_dissipation(xm, tau)`` and ``mech_velocity_indices``; the actuator adds its inputs,
    limits and states. ``wheel_angle_indices`` locate the wheel angles in the state.
    """

    mech_state_names: ClassVar[tuple[str, ...]]
    wheel_labels: ClassVar[tuple[str, ...]]
    wheel_angle_indices: ClassVar[tuple[int, ...]]
    mech_velocity_indices: ClassVar[tuple[int, ...]]

    def __init__(self, params: Any) -> None:
        super().__init__(params)
        self.actuator = make_actuator(params.actuator, params.torque, params.motor,
                                      self.wheel_labels)
        self.n_mech = len(self.mech_state_names)
        self.state_names = self.mech_state_names + self.actuator.state_names
        self.input_names = self.actuator.input_names
        #: Wheel inertia including the reflected rotor [kg·m²].
        self.total_wheel_inertia = params.wheel_inertia + self.actuator.reflected_inertia

    @property
    def input_unit(self) -> str:
        return self.actuator.input_unit

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        lim = self.actuator.input_limit
        n = len(self.input_names)
        return np.full(n, -lim), np.full(n, lim)

    @staticmethod
    def _values(a: FloatArray) -> list[float]:
        return a.tolist() if isinstance(a, np.ndarray) else [float(v) for v in a]

    def _split(self, x: FloatArray) -> tuple[list[float], list[float]]:
        values = self._values(x)
        return values[:self.n_mech], values[self.n_mech:]

    def f(self, x: FloatArray, u: FloatArray) -> FloatArray:
        return np.array(self.f_list(self._values(x), self._values(u)))

    def f_list(self, x: list[float], u: list[float]) -> list[float]:
        """:meth:`f` on plain lists of floats (the fast path of the fixed-step integrators)."""
        n = self.n_mech
        xm = x[:n]
        wheels = self._wheel_speeds(xm)
        tau, dxa = self.actuator.torques(u, wheels, x[n:])
        return self._f_mech(xm, wheels, tau) + dxa

    def velocity_indices(self) -> tuple[int, ...]:
        return self.mech_velocity_indices + tuple(range(self.n_mech, len(self.state_names)))

    def wheel_speeds(self, x: FloatArray, u: FloatArray | None = None) -> FloatArray:
        return np.array(self._wheel_speeds(self._split(x)[0]))

    def wheel_positions(self, x: FloatArray) -> FloatArray:
        return np.asarray(x, dtype=float)[list(self.wheel_angle_indices)]

    def wheel_torques(self, x: FloatArray, u: FloatArray) -> FloatArray:
        xm, xa = self._split(x)
        return np.array(self.actuator.torques(self._values(u), self._wheel_speeds(xm), xa)[0])

    def motor_currents(self, x: FloatArray, u: FloatArray) -> FloatArray:
        xm, xa = self._split(x)
        return np.array(self.actuator.currents(self._values(u), self._wheel_speeds(xm), xa))

    def kinetic_energy(self, x: FloatArray, u: FloatArray | None = None) -> float:
        return self._kinetic_energy(self._split(x)[0])

    def energy(self, x: FloatArray, u: FloatArray | None = None) -> float:
        xm, xa = self._split(x)
        return self._kinetic_energy(xm) + self.actuator.stored_energy(xa)

    def power(self, x: FloatArray, u: FloatArray) -> tuple[float, float]:
        xm, xa = self._split(x)
        w, uu = self._wheel_speeds(xm), self._values(u)
        supplied, actuator_loss = self.actuator.power(uu, w, xa)
        tau, _ = self.actuator.torques(uu, w, xa)
        return supplied, actuator_loss + self._dissipation(xm, tau)

    # --- to implement -------------------------------------------------------------------
    def _wheel_speeds(self, xm: Sequence[float]) -> list[float]:
        raise NotImplementedError

    def _f_mech(self, xm: Sequence[float], wheels: Sequence[float],
                tau: Sequence[float]) -> list[float]:
        raise NotImplementedError

    def _kinetic_energy(self, xm: Sequence[float]) -> float:
        raise NotImplementedError

    def _dissipation(self, xm: Sequence[float], tau: Sequence[float]) -> float:
        raise NotImplementedError
