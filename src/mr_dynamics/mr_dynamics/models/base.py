# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The model protocol shared by every robot kind, and the wheeled-model base with actuators.

A model is a time-invariant ODE ``dx/dt = f(x, u)`` on flat arrays whose order is fixed by
``state_names`` and ``input_names``. Angles are in rad; yaw is integrated unwrapped by ``f`` and
wrapped by the caller (:meth:`Model.wrap`). Kinematic models (unicycle) have no velocity
states: their twist and wheel speeds come from the input, so those methods take ``u``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import (Any, Callable, cast, ClassVar, Generic, NamedTuple, Protocol, Sequence,
                    TypeVar)

import numpy as np
import numpy.typing as npt

from ._common import ActuatedParams
from ..actuators import Actuator, applied_effort, BatchTorque, make_actuator, WheelTorque
from ..params import ParamsBase

FloatArray = npt.NDArray[np.float64]
P = TypeVar('P', bound=ParamsBase)
AP = TypeVar('AP', bound=ActuatedParams)
ModelClass = TypeVar('ModelClass', bound='type[Model[Any]]')

REGISTRY: dict[str, type[Model[Any]]] = {}
"""Model class by kind name, filled by :func:`register`."""


def register(cls: ModelClass) -> ModelClass:
    """Class decorator: make ``cls`` buildable as ``models.create(cls.kind)``."""
    if cls.kind in REGISTRY:
        raise ValueError(f'model kind {cls.kind!r} is registered twice')
    REGISTRY[cls.kind] = cls
    return cls


def wrap_angle(angle: float) -> float:
    """Angle wrapped to [-π, π) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Return the unit quaternion (x, y, z, w) of a rotation by ``yaw`` about +z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


Twist = tuple[float, float, float]
#: ``f(x, u) -> dx/dt`` on plain lists of floats.
ListFunction = Callable[[list[float], list[float]], list[float]]
#: ``advance(x, u, dt) -> x_next``: one integration step on plain lists of floats.
ListStep = Callable[[list[float], list[float], float], list[float]]
#: ``f(X, U) -> dX/dt`` for N robots: states (n_states, N) and inputs (n_inputs, N), a robot a
#: column, each row a state or input of every robot.
BatchFunction = Callable[[FloatArray, FloatArray], FloatArray]
#: ``advance(x, u, dt) -> x_next`` for N robots on the column layout (see BatchFunction).
BatchStep = Callable[[FloatArray, FloatArray, float], FloatArray]
#: A point or direction (x, y, z) in base_link [m or 1].
Vector3 = tuple[float, float, float]
#: Inertia tensor (ixx, iyy, izz, ixy, ixz, iyz) [kg·m²], base_link axes.
Inertia = tuple[float, float, float, float, float, float]


@dataclasses.dataclass(frozen=True)
class Body:
    """
    A rigid part fixed to base_link (REP-105: x forward, y left, z up), as the model counts it.

    ``mass`` [kg] at ``com`` (x, y, z) [m] in base_link, ``inertia`` about the centre of mass
    in base_link axes. Planar kinds give only the yaw inertia (roll and pitch do not enter
    their equations: 0) and put the centre of mass in the ground plane (its height does not
    either).
    """

    name: str
    mass: float
    com: Vector3
    inertia: Inertia

    @classmethod
    def planar(cls, mass: float, yaw_inertia: float, ahead: float = 0.0) -> Body:
        """
        Return the chassis of a planar kind: ``mass`` [kg], ``yaw_inertia`` [kg·m²].

        The yaw inertia is about the centre of mass, ``ahead`` [m] of base_link on its x axis.
        """
        return cls('chassis', mass, (ahead, 0.0, 0.0), (0.0, 0.0, yaw_inertia, 0.0, 0.0, 0.0))


@dataclasses.dataclass(frozen=True)
class Wheel:
    """
    A spinning part on a continuous joint from base_link: a wheel, or a reaction wheel.

    ``joint`` is its index among the model's ``wheel_joint_names`` (a robot file may rename
    the joints); ``position`` (x, y, z) [m] its centre in base_link; ``axis`` the unit spin
    axis in base_link, positive as the model's wheel speed. ``spin_inertia`` [kg·m²] is the
    inertia about the axle the dynamics use (drivetrain's reflected inertia included);
    ``mass`` [kg] and ``diametral_inertia`` [kg·m²] are 0 where the model lumps them into a
    body. ``radius`` [m]: rolling radius, None for a wheel off the ground.
    """

    joint: int
    link: str
    radius: float | None
    position: Vector3
    axis: Vector3
    spin_inertia: float
    mass: float = 0.0
    diametral_inertia: float = 0.0


@dataclasses.dataclass(frozen=True)
class Steering:
    """
    A steered wheel on a revolute joint from base_link (its spin is not a state of the model).

    ``joint``: index among ``wheel_joint_names``; ``position`` [m] where the steering ``axis``
    (unit, positive turns left) meets the wheel centre; the angle stays within ±``limit``
    [rad], turning at most ``max_rate`` [rad/s]; ``radius`` [m] of the massless wheel, whose
    axle is ``axle`` (unit, base_link) at zero angle.
    """

    joint: int
    link: str
    radius: float
    position: Vector3
    axis: Vector3
    limit: float
    max_rate: float
    axle: Vector3 = (0.0, 1.0, 0.0)


def differential_wheels(radius: float, half_track: float, spin_inertia: float
                        ) -> tuple[Wheel, Wheel]:
    """Left and right wheels (joints 0, 1) at y = ±half_track [m], spinning about +y."""
    y_axis = (0.0, 1.0, 0.0)
    return (Wheel(0, 'left_wheel', radius, (0.0, half_track, radius), y_axis, spin_inertia),
            Wheel(1, 'right_wheel', radius, (0.0, -half_track, radius), y_axis, spin_inertia))


@dataclasses.dataclass(frozen=True)
class RobotDescription:
    """What a model declares about its parts: the bodies, wheels and steering it counts."""

    bodies: tuple[Body, ...]
    wheels: tuple[Wheel, ...]
    steering: tuple[Steering, ...] = ()


def libm_map(function: Callable[..., float], *arrays: FloatArray) -> FloatArray:
    """Apply a ``math`` function element by element: its doubles, bit for bit (e.g. atan2)."""
    return np.fromiter(map(function, *(a.tolist() for a in arrays)), float, arrays[0].size)


def fused_rk4(states: Sequence[str], rates: Sequence[str], feedback: Sequence[int],
              stage: Sequence[str], constants: dict[str, Any], wrapped: Sequence[int] = (),
              prelude: Sequence[str] = ()) -> ListStep:
    """
    Build ``advance(x, u, dt)``: one RK4 step written out from the source of one stage.

    State ``i`` is called ``states[i]``; in stage ``k`` (1 to 4) its value is
    ``states[i] + str(k)`` and its rate the expression ``rates[i]``. ``stage`` is the code
    of a stage (``{k}`` for its number) that computes the rates from the values of the
    ``feedback`` states (the only ones the stages need); ``prelude`` runs once, after ``u``
    and ``dt``, for what depends on the input alone; ``constants`` are the names both read.
    The stages and the update are the expressions of the integrators' reference RK4 state
    for state (the same doubles as it gives over the same rates); the states at ``wrapped``
    are wrapped to [-π, π) after the step.
    """
    def rate(i: int, k: int) -> str:
        return '(' + rates[i].format(k=k) + ')'
    lines = ['half = 0.5 * dt', 'sixth = dt / 6.0',
             ', '.join(f'{name}1' for name in states) + ', = x', *prelude]
    for k, weight in ((1, 'half'), (2, 'half'), (3, 'dt'), (4, '')):
        lines += [line.format(k=k) for line in stage]
        lines += [f'{states[i]}{k + 1} = {states[i]}1 + {weight} * {rate(i, k)}'
                  for i in feedback if weight]
    updates = [f'{name}1 + sixth * ({rate(i, 1)} + 2.0 * ({rate(i, 2)} + {rate(i, 3)}) '
               f'+ {rate(i, 4)})' for i, name in enumerate(states)]
    for i in wrapped:
        updates[i] = f'({updates[i]} + pi) % turn - pi'
    body = '\n    '.join(lines + ['return [' + ', '.join(updates) + ']'])
    namespace: dict[str, Any] = {'pi': math.pi, 'turn': 2.0 * math.pi, **constants}
    exec(_compiled(f'def advance(x, u, dt):\n    {body}\n'), namespace)
    advance: ListStep = namespace['advance']
    return advance


@functools.lru_cache(maxsize=None)
def _compiled(source: str) -> Any:
    """Return the code object of ``source`` (a fused stepper's), compiled once."""
    return compile(source, '<fused rk4>', 'exec')


class Model(Generic[P]):
    """
    Base of every model: the public API of ``mr_dynamics.models``.

    Subclasses set ``kind``, ``Params``, ``state_names``, ``input_names``, ``input_units`` and
    implement ``f``. The planar pose is the states ``x``, ``y``, ``yaw`` at ``pose_indices``;
    the body twist is the states at ``twist_indices``. The class attributes below declare what
    a kind has, so that callers ask instead of guessing from names.
    """

    kind: ClassVar[str]
    Params: ClassVar[type[ParamsBase]]
    description: ClassVar[str] = ''
    pose_indices: ClassVar[tuple[int, int, int]] = (0, 1, 2)
    #: Indices of the body twist (vx, vy, wz) among the states; None: identically zero.
    twist_indices: ClassVar[tuple[int | None, int | None, int | None]] = (None, None, None)
    #: Default joint names of the wheels, in the order of wheel_speeds().
    wheel_joint_names: ClassVar[tuple[str, ...]] = ()
    #: Indices among the states of the joint angles, in the order of ``wheel_joint_names``:
    #: :meth:`wheel_positions` reads these states.
    wheel_angle_indices: ClassVar[tuple[int, ...]] = ()
    #: The body twist is the input (no velocity states): body_twist and friends need ``u``.
    kinematic: ClassVar[bool] = False
    #: Index of the steering command among the inputs (None: no steering).
    steering_input: ClassVar[int | None] = None
    #: Indices among ``wheel_joint_names`` of steering joints (angle limited, read by an
    #: absolute sensor); the others spin continuously and are read by incremental encoders.
    steering_joints: ClassVar[tuple[int, ...]] = ()
    #: One input per wheel joint, each driving that wheel through the actuator.
    inputs_drive_wheels: ClassVar[bool] = False
    #: The robot stays on the ground plane (z = 0, no roll or pitch); kinds that lean do not.
    planar: ClassVar[bool] = True
    #: The wheel encoders do not observe yaw (forward_kinematics gives no yaw rate): odometry
    #: takes its heading from a gyro, in simulation the true yaw rate.
    odometry_yaw_from_gyro: ClassVar[bool] = False
    #: Upright is unstable: a controller must balance the robot all the time (one_wheel).
    balancing: ClassVar[bool] = False
    #: :meth:`fault` can report a state the model cannot go on from (a fall): a simulation
    #: checks it after every step, so that no step runs past it into the singularity.
    has_fault_condition: ClassVar[bool] = False
    #: ``f_list`` is the kind's own list arithmetic (cheaper than arrays for small states);
    #: otherwise the integrators step ``f`` on arrays.
    list_dynamics: ClassVar[bool] = False
    #: The kind's module defines its dynamics vectorised over robots (``batch_dynamics``),
    #: so that :class:`mr_dynamics.batch.Batch` steps many robots of the kind at once.
    vectorised_dynamics: ClassVar[bool] = False

    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    #: Unit of each input, in the order of ``input_names``.
    input_units: tuple[str, ...]

    def __init__(self, params: P) -> None:
        self.params: P = params
        self.wrapped_indices: tuple[int, ...] = (self.pose_indices[2],)

    # --- declared capabilities ----------------------------------------------------------
    @property
    def actuator_kind(self) -> str:
        """'torque', 'dc_motor', or 'none' for kinds without a wheel actuator."""
        return 'none'

    @property
    def input_unit(self) -> str:
        """Input unit, or the inputs' units joined by ', ' when they differ."""
        units = tuple(dict.fromkeys(self.input_units))
        return units[0] if len(units) == 1 else ', '.join(self.input_units)

    def velocity_feedforward(self) -> float:
        """Input per wheel rad/s that holds a wheel's speed unloaded (K_e N for DC motors)."""
        return 0.0

    def robot_description(self) -> RobotDescription:
        """
        Return the parts the model counts: bodies, wheels and steering, in base_link.

        Their masses sum to the model's mass and their inertias to its inertia (each kind
        says where it lumps wheels into the chassis). :mod:`mr_dynamics.urdf` writes it out.
        """
        raise NotImplementedError(f'{self.kind}: no robot description')

    def no_slip_equivalent(self) -> tuple[Model[Any], list[int]] | None:
        """
        Return the rigid model this one tends to without slip, and its states' indices here.

        None when the model has no slip (a controller inverts the equivalent).
        """
        return None

    # --- dynamics -----------------------------------------------------------------------
    def f(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """State derivative dx/dt for state ``x`` and input ``u``."""
        raise NotImplementedError

    def f_list(self, x: list[float], u: list[float]) -> list[float]:
        """:meth:`f` on plain lists of floats (kinds with small states override it)."""
        dx: list[float] = self.f(np.array(x, dtype=float), np.array(u, dtype=float)).tolist()
        return dx

    @classmethod
    def batch_stepper(cls, models: Sequence[Model[Any]], method: str) -> BatchStep | None:
        """Return this kind's own step of ``method`` for ``models`` (None: the integrators')."""
        return None

    @classmethod
    def batch_dynamics(cls, models: Sequence[Model[Any]]) -> BatchFunction:
        """
        Return ``f(X, U)`` for ``models`` (this kind, one robot a column; see BatchFunction).

        For kinds that declare ``vectorised_dynamics``: each column the same IEEE operations,
        in the same order, as that robot's :meth:`f_list`, so a robot gives the same doubles
        in a batch as alone. ValueError for configurations it does not cover.
        """
        raise ValueError(f'{cls.kind}: no vectorised dynamics (vectorised_dynamics is False)')

    def list_derivative(self) -> ListFunction:
        """
        Return ``f_list`` as one function of ``(x, u)``, for the integrators' hot loop.

        Kinds with list dynamics return a closure over their constants (the same doubles as
        :meth:`f_list`, without its method and attribute lookups).
        """
        return self.f_list

    def fused_stepper(self, method: str, wrap: bool) -> ListStep | None:
        """
        Return the kind's own ``advance(x, u, dt)`` for ``method``, or None (the default).

        A fused stepper is one function for the whole step (no call per stage), with the
        same doubles as the integrators' reference loop of ``method`` over :meth:`f_list`;
        ``wrap``: the wrapped angles wrapped after the step (see
        :func:`mr_dynamics.integrators.list_stepper`, which uses it).
        """
        return None

    def default_state(self) -> FloatArray:
        """Return the rest state at the origin."""
        return np.zeros(len(self.state_names))

    def moving_state(self, twist: Sequence[float], u: FloatArray | None = None) -> FloatArray:
        """
        Return a state at the origin moving with body twist (vx, vy, wz), rolling without slip.

        Components the kind cannot have are ignored. With ``u``, actuator states (currents)
        take their steady values under that input.
        """
        x = self.default_state()
        for index, value in zip(self.twist_indices, twist):
            if index is not None:
                x[index] = float(value)
        return x

    def with_twist(self, x: FloatArray, twist: Sequence[float]) -> FloatArray:
        """
        Copy of ``x`` moving with body twist (vx [m/s], vy [m/s], wz [rad/s]), its pose kept.

        The velocity states (:meth:`velocity_indices`) become :meth:`moving_state`'s for that
        twist (rolling without slip, actuator states at rest); the pose, joint angles and any
        lean stay. ValueError naming a non-zero component the kind cannot have: for
        kinematic kinds every one (their twist is the input, not a state).
        """
        labels = ('vx', 'vy', 'wz')
        if self.kinematic:
            for label, value in zip(labels, twist):
                if value != 0.0:
                    raise ValueError(f'{label} = {value!r}: a {self.kind} is kinematic: its '
                                     'twist is its input, not a state (command it instead)')
            return self.zero_velocity(x)
        moving = self.moving_state(twist)
        for label, value, reached in zip(labels, twist, self.body_twist(moving)):
            if not math.isclose(reached, value, rel_tol=1e-12, abs_tol=1e-15):
                raise ValueError(f'{label} = {value!r}: a {self.kind} cannot move so '
                                 f'(its {label} would be {reached!r})')
        y = np.array(x, dtype=float)
        indices = list(self.velocity_indices())
        y[indices] = moving[indices]
        return y

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        """Lower and upper bounds of each input (finite for every kind's defaults)."""
        n = len(self.input_names)
        return np.full(n, -math.inf), np.full(n, math.inf)

    def fault(self, x: FloatArray | Sequence[float]) -> str:
        """
        Say why the model cannot go on from state ``x`` (e.g. 'fallen: ...'); '' while it can.

        A simulator stops integrating with this message instead of running into the model's
        singularity.
        """
        return ''

    def twist_rate(self, x: FloatArray, u: FloatArray) -> Twist:
        """
        Time derivative of :meth:`body_twist` (dvx/dt, dvy/dt, dwz/dt) under input ``u``.

        Zeros for kinematic kinds, whose twist is the held input.
        """
        if self.kinematic:
            return 0.0, 0.0, 0.0
        return self.body_twist(self.f(x, u))

    def twist_rate_for_effort(self, x: FloatArray, effort: FloatArray) -> Twist:
        """
        :meth:`twist_rate` with the actuator replaced by ``effort``: affine in ``effort``.

        Efforts are the wheel torques at the axles [N·m] in place of the actuator inputs (other
        inputs, such as steering, unchanged), unsaturated; for kinds without an actuator the
        inputs themselves, unsaturated. Controllers solve this for the efforts.
        """
        return self.twist_rate(x, effort)

    def inputs_for_effort(self, x: FloatArray, effort: FloatArray) -> FloatArray:
        """
        Return the inputs that apply ``effort`` at state ``x``, unsaturated.

        This is the actuator's inverse; quasi-static for DC motors with inductance.
        """
        return np.array(effort, dtype=float)

    # --- state bookkeeping --------------------------------------------------------------
    def wrap(self, x: FloatArray, in_place: bool = False) -> FloatArray:
        """``x`` (a copy unless ``in_place``) with the yaw and other wrapped angles in [-π, π)."""
        y = x if in_place else np.array(x, dtype=float)
        for i in self.wrapped_indices:
            y[i] = wrap_angle(float(y[i]))
        return y

    def velocity_indices(self) -> tuple[int, ...]:
        """Return the indices of the states :meth:`zero_velocity` clears (velocities, currents)."""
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

    def body_twist(self, x: FloatArray, u: FloatArray | None = None) -> Twist:
        """Base-frame twist (vx [m/s], vy [m/s], wz [rad/s]): the states at twist_indices."""
        values = [0.0 if i is None else float(x[i]) for i in self.twist_indices]
        return values[0], values[1], values[2]

    def body_twist3d(self, x: FloatArray, u: FloatArray | None = None
                     ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Base-frame linear [m/s] and angular [rad/s] velocity vectors."""
        vx, vy, wz = self.body_twist(x, u)
        return (vx, vy, 0.0), (0.0, 0.0, wz)

    def twist_rate3d(self, x: FloatArray, u: FloatArray
                     ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """
        Return the time derivatives of :meth:`body_twist3d` under input ``u``.

        Linear [m/s²] and angular [rad/s²]; for planar kinds :meth:`twist_rate` in 3-D.
        """
        ax, ay, alpha = self.twist_rate(x, u)
        return (ax, ay, 0.0), (0.0, 0.0, alpha)

    def wheel_speeds(self, x: FloatArray, u: FloatArray | None = None) -> FloatArray:
        """Wheel spin rates [rad/s], in the order of ``wheel_joint_names``."""
        return np.zeros(0)

    def wheel_speed_list(self, x: list[float]) -> list[float]:
        """:meth:`wheel_speeds` (without an input) of a state given as a list, as a list."""
        speeds: list[float] = self.wheel_speeds(np.array(x)).tolist()
        return speeds

    def wheel_positions(self, x: FloatArray) -> FloatArray:
        """Unwrapped wheel angles [rad], in the order of ``wheel_joint_names``."""
        return np.asarray(x, dtype=float)[list(self.wheel_angle_indices)]

    def wheel_torques(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """Torque applied at each wheel axle [N·m] for state ``x`` and input ``u``."""
        return np.zeros(0)

    def odometry_increment(self, previous: FloatArray | Sequence[float],
                           current: FloatArray | Sequence[float]) -> tuple[float, float, float]:
        """
        Body-frame motion (dx [m], dy [m], dyaw [rad]) an encoder model infers from two readings.

        The readings are of :meth:`wheel_positions`; by default forward kinematics of the
        increments.
        """
        return self.forward_kinematics([c - p for c, p in zip(current, previous)])

    def forward_kinematics(self, wheel_speeds: FloatArray | Sequence[float]
                           ) -> tuple[float, float, float]:
        """
        Infer the base twist (vx, vy, wz) from wheel rates [rad/s], as a no-slip encoder model.

        Linear, so it also maps wheel-angle increments [rad] to body-frame pose increments.
        """
        raise NotImplementedError

    def motor_currents(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """Motor armature currents [A] (empty without DC motors)."""
        return np.zeros(0)

    def wheel_slip(self, x: FloatArray) -> tuple[list[float], list[float],
                                                 list[tuple[float, float, float]]] | None:
        """
        (slip ratios, slip angles [rad], contact forces (F_x, F_y, F_z) [N]) per wheel.

        None for models without slip.
        """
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


class WheelRadius(Protocol):
    """Parameters that declare a wheel radius."""

    @property
    def wheel_radius(self) -> float:
        """Wheel radius r [m]."""


class TwoWheelGeometry(Protocol):
    """What :class:`DifferentialWheels` needs of its model: wheel radius and half track."""

    @property
    def params(self) -> WheelRadius:
        """Parameters of the model."""

    @property
    def half_track(self) -> float:
        """Half the distance between the wheel contact lines, a [m]."""


class DifferentialWheels:
    """Mixin: two wheels (left, right) at ±half_track from the base origin, rolling, no slip."""

    def forward_kinematics(self: TwoWheelGeometry, wheel_speeds: FloatArray | Sequence[float]
                           ) -> tuple[float, float, float]:
        r, a = self.params.wheel_radius, self.half_track
        w_l, w_r = float(wheel_speeds[0]), float(wheel_speeds[1])
        return 0.5 * r * (w_l + w_r), 0.0, 0.5 * r * (w_r - w_l) / a

    def odometry_increment(self: TwoWheelGeometry, previous: FloatArray | Sequence[float],
                           current: FloatArray | Sequence[float]) -> tuple[float, float, float]:
        """Forward kinematics of the wheel-angle increments (written out: odometry rate)."""
        r, a = self.params.wheel_radius, self.half_track
        d_l, d_r = current[0] - previous[0], current[1] - previous[1]
        return 0.5 * r * (d_l + d_r), 0.0, 0.5 * r * (d_r - d_l) / a

    def inverse_kinematics(self: TwoWheelGeometry, twist: Sequence[float]) -> FloatArray:
        """Wheel rates (left, right) [rad/s] for the body twist (vx, vy, ω); vy is ignored."""
        r, a = self.params.wheel_radius, self.half_track
        v, w = float(twist[0]), float(twist[2])
        return np.array([(v - a * w) / r, (v + a * w) / r])


class ClosureDynamics:
    """``f``, ``f_list`` and ``list_derivative`` of a kind whose derivative is one closure."""

    @property
    def _derivative(self) -> ListFunction:
        """Return the derivative ``(x, u) -> dx/dt`` on lists, its constants bound (cached)."""
        raise NotImplementedError

    def f(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """State derivative dx/dt for state ``x`` and input ``u``."""
        return np.array(self._derivative(np.asarray(x, dtype=float).tolist(),
                                         np.asarray(u, dtype=float).tolist()))

    def f_list(self, x: list[float], u: list[float]) -> list[float]:
        """:meth:`f` on plain lists of floats (the fast path of the fixed-step integrators)."""
        return self._derivative(x, u)

    def list_derivative(self) -> ListFunction:
        """Return the closure itself, for the integrators' hot loop."""
        return self._derivative


class FusedDrive(NamedTuple):
    """The wheel-torque terms of a fused RK4 step (:meth:`WheeledModel._fused_drive`)."""

    torque: WheelTorque  #: ``torque(u_i, w_i)``, the actuator's wheel torque [N·m]
    terms: list[str]  #: wheel i's torque in stage ``{k}``, an expression
    prelude: list[str]  #: the lines run once per step, after ``u`` and ``dt``


class WheeledModel(ClosureDynamics, Model[AP]):
    """
    A model whose inputs drive wheels through an actuator (torque source or DC motor).

    Subclasses define the mechanical part: ``mech_state_names``, ``wheel_labels``,
    ``_wheel_speeds(xm)``, ``_dynamics(torque)`` (the mechanical derivative as a closure
    ``f(xm, u)`` in which wheel i's torque is ``torque(u[i], w_i)``; the inputs after the
    actuator's, e.g. steering, follow in ``u``), ``_kinetic_energy(xm)``,
    ``_dissipation(xm, tau)`` and ``mech_velocity_indices``; the actuator adds its inputs,
    limits and states. ``wheel_angle_indices`` locate the wheel angles in the state.
    """

    inputs_drive_wheels: ClassVar[bool] = True
    list_dynamics: ClassVar[bool] = True
    mech_state_names: ClassVar[tuple[str, ...]]
    wheel_labels: ClassVar[tuple[str, ...]]
    mech_velocity_indices: ClassVar[tuple[int, ...]]

    def __init__(self, params: AP) -> None:
        super().__init__(params)
        self.actuator: Actuator = make_actuator(params.actuator, params.torque, params.motor,
                                                self.wheel_labels)
        self.n_mech = len(self.mech_state_names)
        self.n_drive = len(self.actuator.input_names)
        self.state_names = self.mech_state_names + self.actuator.state_names
        self.input_names = self.actuator.input_names
        self.input_units = (self.actuator.input_unit,) * self.n_drive
        #: Wheel inertia including the actuator's reflected inertia [kg·m²].
        self.total_wheel_inertia = params.wheel_inertia + self.actuator.reflected_inertia

    @property
    def actuator_kind(self) -> str:
        return self.actuator.kind

    def velocity_feedforward(self) -> float:
        return self.actuator.velocity_feedforward()

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        lim = self.actuator.input_limit
        n = len(self.input_names)
        return np.full(n, -lim), np.full(n, lim)

    @staticmethod
    def _values(a: FloatArray | Sequence[float]) -> list[float]:
        return a.tolist() if isinstance(a, np.ndarray) else [float(v) for v in a]

    def _split(self, x: FloatArray | Sequence[float]) -> tuple[list[float], list[float]]:
        values = self._values(x)
        return values[:self.n_mech], values[self.n_mech:]

    @functools.cached_property
    def _derivative(self) -> ListFunction:
        """
        Build the dynamics with the actuator: one closure when it has no states of its own.

        Otherwise the actuator's torques and state derivatives around :attr:`_effort_dynamics`.
        """
        torque = self.actuator.wheel_torque_function()
        if torque is not None:
            return self._dynamics(torque)
        n, k = self.n_mech, self.n_drive
        speeds, torques, effort = self._wheel_speeds, self.actuator.torques, self._effort_dynamics

        def derivative(x: list[float], u: list[float]) -> list[float]:
            xm = x[:n]
            tau, dxa = torques(u[:k], speeds(xm), x[n:])
            return effort(xm, tau + u[k:]) + dxa
        return derivative

    @functools.cached_property
    def _effort_dynamics(self) -> ListFunction:
        """Build the mechanical derivative with the wheel torques given in place of the inputs."""
        return self._dynamics(applied_effort)

    def _fused_drive(self, method: str, rates: Sequence[str]) -> FusedDrive | None:
        """
        Return the wheel-torque terms of a fused RK4 step (``fused_rk4``), or None.

        None unless ``method`` is RK4 and the actuator has no states of its own. ``rates``: wheel
        i's rate in stage ``{k}``. Wheel i's input is ``u{i}``; a torque that does not depend
        on the wheel's rate (a torque source) is saturated once per step, in the prelude.
        """
        torque = self.actuator.wheel_torque_function()
        if method != 'rk4' or torque is None:
            return None
        wheels = range(len(rates))
        prelude = [', '.join(f'u{i}' for i in wheels) + ', = u']
        if self.actuator.torque_depends_on_speed:
            return FusedDrive(torque, [f'torque(u{i}, {rates[i]})' for i in wheels], prelude)
        return FusedDrive(torque, [f'u{i}' for i in wheels],
                          prelude + [f'u{i} = torque(u{i}, 0.0)' for i in wheels])

    @staticmethod
    def _batch_torque(models: Sequence[Model[Any]]) -> BatchTorque:
        """Return the wheel torque of every robot's actuator at once (all of one kind)."""
        actuators = [cast(WheeledModel[Any], m).actuator for m in models]
        return type(actuators[0]).batch_torque(actuators)

    def twist_rate_for_effort(self, x: FloatArray, effort: FloatArray) -> Twist:
        dxm = self._effort_dynamics(self._split(x)[0], self._values(effort))
        return self.body_twist(np.array(dxm))

    def inputs_for_effort(self, x: FloatArray, effort: FloatArray) -> FloatArray:
        xm = self._split(x)[0]
        e, k = self._values(effort), self.n_drive
        return np.array(self.actuator.inputs_for_torques(e[:k], self._wheel_speeds(xm)) + e[k:])

    def moving_state(self, twist: Sequence[float], u: FloatArray | None = None) -> FloatArray:
        x = super().moving_state(twist, u)
        self._roll(x)
        if u is not None and self.actuator.state_names:
            wheels = self._wheel_speeds(x[:self.n_mech].tolist())
            x[self.n_mech:] = self.actuator.steady_state(self._values(u)[:self.n_drive], wheels)
        return x

    def _roll(self, x: FloatArray) -> None:
        """Set wheel-speed states (if any) to roll without slip at the state's twist."""

    def velocity_indices(self) -> tuple[int, ...]:
        return self.mech_velocity_indices + tuple(range(self.n_mech, len(self.state_names)))

    def wheel_speeds(self, x: FloatArray, u: FloatArray | None = None) -> FloatArray:
        return np.array(self._wheel_speeds(self._split(x)[0]))

    def wheel_speed_list(self, x: list[float]) -> list[float]:
        return self._wheel_speeds(x[:self.n_mech])

    def wheel_torques(self, x: FloatArray, u: FloatArray) -> FloatArray:
        xm, xa = self._split(x)
        drive = self._values(u)[:self.n_drive]
        return np.array(self.actuator.torques(drive, self._wheel_speeds(xm), xa)[0])

    def motor_currents(self, x: FloatArray, u: FloatArray) -> FloatArray:
        xm, xa = self._split(x)
        drive = self._values(u)[:self.n_drive]
        return np.array(self.actuator.currents(drive, self._wheel_speeds(xm), xa))

    def kinetic_energy(self, x: FloatArray, u: FloatArray | None = None) -> float:
        return self._kinetic_energy(self._split(x)[0])

    def energy(self, x: FloatArray, u: FloatArray | None = None) -> float:
        xm, xa = self._split(x)
        return self._kinetic_energy(xm) + self.actuator.stored_energy(xa)

    def power(self, x: FloatArray, u: FloatArray) -> tuple[float, float]:
        xm, xa = self._split(x)
        w, drive = self._wheel_speeds(xm), self._values(u)[:self.n_drive]
        supplied, actuator_loss = self.actuator.power(drive, w, xa)
        tau, _ = self.actuator.torques(drive, w, xa)
        return supplied, actuator_loss + self._dissipation(xm, tau)

    # --- to implement -------------------------------------------------------------------
    def _wheel_speeds(self, xm: Sequence[float]) -> list[float]:
        raise NotImplementedError

    def _dynamics(self, torque: WheelTorque) -> ListFunction:
        raise NotImplementedError

    def _kinetic_energy(self, xm: Sequence[float]) -> float:
        raise NotImplementedError

    def _dissipation(self, xm: Sequence[float], tau: Sequence[float]) -> float:
        raise NotImplementedError
