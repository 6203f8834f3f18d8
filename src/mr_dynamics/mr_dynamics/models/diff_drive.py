# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Differential drive: the general Lagrange model (Tzafestas Example 3.1; reference §2).

State ``[x, y, yaw, v, omega, left_wheel_angle, right_wheel_angle]`` (+ motor currents): the
pose of the axle midpoint Q (= base_link) in the world [m, m, rad], forward speed of Q [m/s],
yaw rate [rad/s], wheel angles [rad]. Inputs ``(tau_left, tau_right)`` [N·m] at the wheel axles,
or ``(voltage_left, voltage_right)`` [V] with ``actuator='dc_motor'``.

With the centre of mass G a distance b ahead of Q, I_Q = I_G + m b², wheel inertia I_0 (the bare
wheel_inertia plus the actuator's reflected drivetrain inertia, 3.75e-4 + 9e-4 by default) and the
per-wheel resisting torque τ_f,i = β ω_i + (τ_c + r C_rr m g / 2) sgn_ε(ω_i)::

    (m + 2 I_0/r²) dv/dt     = (τ_l + τ_r - τ_f,l - τ_f,r)/r + m b ω²
    (I_Q + 2a² I_0/r²) dω/dt = a (τ_r - τ_f,r - τ_l + τ_f,l)/r - m b v ω
    dx/dt = v cos(yaw),  dy/dt = v sin(yaw),  dyaw/dt = ω,  dθ_i/dt = ω_i
    ω_l = (v - a ω)/r,   ω_r = (v + a ω)/r

With b = 0, I_0 = 0 and no friction it is exactly the Newton–Euler model (Tzafestas eq. 3.23):
m dv/dt = (τ_r + τ_l)/r, I dω/dt = a (τ_r - τ_l)/r.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, cast, Sequence

import numpy as np

from ._common import (ActuatedParams, wheel_inertia_field, wheel_radius_field,
                      wheel_separation_field)
from .base import (BatchFunction, BatchStep, Body, differential_wheels, DifferentialWheels,
                   FloatArray, fused_rk4, ListFunction, ListStep, Model, register,
                   RobotDescription, WheeledModel)
from ..actuators import WheelTorque
from ..friction import BatchCoulomb, GRAVITY, smooth_sign
from ..params import param


@dataclasses.dataclass(frozen=True)
class DiffDriveParams(ActuatedParams):
    """Parameters of ``diff_drive`` (defaults: the small indoor robot of reference §2)."""

    SECTION = 'diff_drive'
    mass: float = param(4.0, 'kg', 'total mass m, wheels included', gt=0.0)
    inertia: float = param(0.0558, 'kg·m²', 'yaw inertia about the centre of mass G', gt=0.0)
    wheel_radius: float = wheel_radius_field()
    wheel_separation: float = wheel_separation_field()
    cog_offset: float = param(0.0255, 'm', 'centre of mass ahead of the axle midpoint (b)')
    wheel_inertia: float = wheel_inertia_field(3.75e-4)
    viscous_friction: float = param(5e-3, 'N·m·s/rad', 'viscous friction β per wheel', ge=0.0)
    coulomb_friction: float = param(0.0, 'N·m', 'Coulomb friction torque per wheel', ge=0.0)
    rolling_resistance: float = param(0.0, '1', 'rolling-resistance coefficient C_rr '
                                      '(load m g / 2 per wheel)', ge=0.0)
    friction_smoothing: float = param(0.05, 'rad/s', 'wheel speed over which Coulomb and rolling '
                                      'friction ramp up (tanh)', gt=0.0)


@register
class DiffDrive(DifferentialWheels, WheeledModel[DiffDriveParams]):
    """Differential drive, general Lagrange model with COG offset, wheel inertia, friction."""

    kind = 'diff_drive'
    Params = DiffDriveParams
    description = ('differential drive, Lagrange model with COG offset, wheel inertia and '
                   'friction (Tzafestas Ex. 3.1)')
    mech_state_names = ('x', 'y', 'yaw', 'v', 'omega', 'left_wheel_angle', 'right_wheel_angle')
    wheel_labels = ('left', 'right')
    wheel_joint_names = ('left_wheel_joint', 'right_wheel_joint')
    wheel_angle_indices = (5, 6)
    mech_velocity_indices = (3, 4)
    twist_indices = (3, None, 4)
    vectorised_dynamics = True

    def __init__(self, params: DiffDriveParams) -> None:
        super().__init__(params)
        p = params
        self.half_track = 0.5 * p.wheel_separation
        r, a, i0 = p.wheel_radius, self.half_track, self.total_wheel_inertia
        self.inertia_about_axle = p.inertia + p.mass * p.cog_offset ** 2       # I_Q
        self.effective_mass = p.mass + 2.0 * i0 / r ** 2                      # m_v
        self.effective_inertia = self.inertia_about_axle + 2.0 * a * a * i0 / r ** 2  # I_ω
        self.mass_offset = p.mass * p.cog_offset                              # m b
        self._breakaway = p.coulomb_friction + r * p.rolling_resistance * p.mass * GRAVITY / 2.0

    def _wheel_speeds(self, xm: Sequence[float]) -> list[float]:
        v, w = xm[3], xm[4]
        r, a = self.params.wheel_radius, self.half_track
        return [(v - a * w) / r, (v + a * w) / r]

    def resisting_torques(self, wheel_speeds: Sequence[float]) -> list[float]:
        """Friction torque opposing each wheel's rotation [N·m]."""
        beta, eps = self.params.viscous_friction, self.params.friction_smoothing
        return [beta * wi + self._breakaway * smooth_sign(wi, eps) for wi in wheel_speeds]

    def _dynamics(self, torque: WheelTorque) -> ListFunction:
        p = self.params
        r, a, mb = p.wheel_radius, self.half_track, self.mass_offset
        mass, inertia = self.effective_mass, self.effective_inertia
        beta, stick, eps = p.viscous_friction, self._breakaway, p.friction_smoothing
        cos, sin, tanh = math.cos, math.sin, math.tanh

        def derivative(x: list[float], u: list[float]) -> list[float]:
            yaw, v, w = x[2], x[3], x[4]
            w_l, w_r = (v - a * w) / r, (v + a * w) / r
            net_l, net_r = torque(u[0], w_l) - beta * w_l, torque(u[1], w_r) - beta * w_r
            if stick:  # resisting_torques, inlined on this hot path (tests check they agree)
                net_l -= stick * tanh(w_l / eps)
                net_r -= stick * tanh(w_r / eps)
            v_dot = ((net_l + net_r) / r + mb * w * w) / mass
            w_dot = (a * (net_r - net_l) / r - mb * v * w) / inertia
            return [v * cos(yaw), v * sin(yaw), w, v_dot, w_dot, w_l, w_r]
        return derivative

    def fused_stepper(self, method: str, wrap: bool) -> ListStep | None:
        """
        RK4 written out (no actuator states): :meth:`_dynamics`' arithmetic in each stage.

        Only yaw, v and ω feed back; a torque that does not depend on the wheel's rate (a
        torque source) is saturated once per step.
        """
        drive = self._fused_drive(method, ('wl{k}', 'wr{k}'))
        if drive is None:
            return None
        p, (drive_l, drive_r) = self.params, drive.terms
        stage = ['wl{k}, wr{k} = (v{k} - a * w{k}) / r, (v{k} + a * w{k}) / r',
                 f'nl, nr = {drive_l} - beta * wl{{k}}, {drive_r} - beta * wr{{k}}']
        if self._breakaway:
            stage.append('nl, nr = nl - stick * tanh(wl{k} / eps), nr - stick * tanh(wr{k} / eps)')
        stage += ['vd{k} = ((nl + nr) / r + mb * w{k} * w{k}) / mass',
                  'wd{k} = (a * (nr - nl) / r - mb * v{k} * w{k}) / inertia']
        return fused_rk4(
            ('px', 'py', 'yaw', 'v', 'w', 'left', 'right'),
            ('v{k} * cos(yaw{k})', 'v{k} * sin(yaw{k})', 'w{k}', 'vd{k}', 'wd{k}', 'wl{k}',
             'wr{k}'), (2, 3, 4), stage,
            {'a': self.half_track, 'r': p.wheel_radius, 'mb': self.mass_offset,
             'mass': self.effective_mass, 'inertia': self.effective_inertia,
             'beta': p.viscous_friction, 'stick': self._breakaway, 'eps': p.friction_smoothing,
             'torque': drive.torque, 'cos': math.cos, 'sin': math.sin, 'tanh': math.tanh},
            self.wrapped_indices if wrap else (), drive.prelude)

    @classmethod
    def batch_dynamics(cls, models: Sequence[Model[Any]]) -> BatchFunction:
        kernel = _BatchKernel(cast(Sequence[DiffDrive], models), stages=1)
        rates: FloatArray = kernel.rates[0]

        def derivative(x: FloatArray, u: FloatArray) -> FloatArray:
            kernel.load(x)
            kernel.stages[0](kernel.drive(u), False)
            kernel.finish()
            return rates.copy()
        return derivative

    @classmethod
    def batch_stepper(cls, models: Sequence[Model[Any]], method: str) -> BatchStep | None:
        """
        RK4 over the robots (column layout), as :meth:`fused_stepper` is for one; else None.

        ``advance(x, u, dt)``: only v and ω feed back into the stages; the pose rates of the
        four stages are computed together at the end; the update is the integrators'
        expression (yaw is not wrapped: the caller wraps). Not reentrant (shared buffers).

        Friction is speculated saturated (±level, no tanh) after a step where every wheel
        was beyond the tanh ramp at every stage; a step that finds a wheel on the ramp is
        computed again with the tanh, so the doubles are always those of ``_dynamics``.
        """
        if method != 'rk4':
            return None
        kernel = _BatchKernel(cast(Sequence[DiffDrive], models), stages=4)
        k1, k2, k3, k4 = kernel.rates
        stages, drive, load, check, finish = (kernel.stages, kernel.drive, kernel.load,
                                              kernel.friction_saturated, kernel.finish)
        add, multiply, two, sixth = np.add, np.multiply, np.array(2.0), np.array(0.0)
        has_friction = speculate = kernel.has_friction
        weighted = math.nan  # the dt of the weights

        def run(effort: FloatArray, saturated: bool) -> None:
            for stage in stages:
                stage(effort, saturated)

        def advance(x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
            nonlocal speculate, weighted
            if dt != weighted:
                weighted = dt
                for weight, value in zip(kernel.weights, (0.5 * dt, 0.5 * dt, dt)):
                    weight[...] = value
                sixth[...] = dt / 6.0
            effort = drive(u)
            load(x)
            run(effort, speculate)
            if has_friction:
                exact = check()
                if speculate and not exact:
                    run(effort, False)
                speculate = exact
            finish()
            total = add(k2, k3)
            multiply(total, two, total)
            add(total, k1, total)
            add(total, k4, total)
            multiply(total, sixth, total)
            add(total, x, total)
            return total
        return advance

    def _kinetic_energy(self, xm: Sequence[float]) -> float:
        v, w = xm[3], xm[4]
        return 0.5 * self.effective_mass * v * v + 0.5 * self.effective_inertia * w * w

    def _dissipation(self, xm: Sequence[float], tau: Sequence[float]) -> float:
        wheels = self._wheel_speeds(xm)
        return sum(fi * wi for fi, wi in zip(self.resisting_torques(wheels), wheels))

    def wheel_space_matrices(self) -> tuple[FloatArray, float]:
        """
        Wheel-rate form M ω̇_w + c_b (ω_r - ω_l) [[0, 1], [-1, 0]] ω_w + τ_f = τ.

        Returns the mass matrix M (wheel order right, left, as in reference §2) and c_b =
        m b r³ / (4 a²); an independent derivation from the kinetic energy in wheel rates.
        """
        p = self.params
        r, a, i0 = p.wheel_radius, self.half_track, self.total_wheel_inertia
        iq = self.inertia_about_axle
        m1 = p.mass * r * r / 4.0 + iq * r * r / (4.0 * a * a) + i0
        m2 = p.mass * r * r / 4.0 - iq * r * r / (4.0 * a * a)
        return np.array([[m1, m2], [m2, m1]]), p.mass * p.cog_offset * r ** 3 / (4.0 * a * a)

    def robot_description(self) -> RobotDescription:
        """
        Chassis of the whole mass m (the wheel masses lumped in, as the model counts them).

        Its centre of mass G is b ahead of base_link with yaw inertia I_G; the wheels carry
        only their spin inertia I_0 (bare wheel plus the actuator's reflected inertia).
        """
        p = self.params
        return RobotDescription((Body.planar(p.mass, p.inertia, p.cog_offset),),
                                differential_wheels(p.wheel_radius, self.half_track,
                                                    self.total_wheel_inertia))


def _rows(values: Sequence[float], *more: Sequence[float]) -> FloatArray:
    """Rows of per-robot values, (2, N): ``values`` twice (both wheels), or then ``more``."""
    return np.array([values, *more] if more else [values, values], dtype=float)


class _BatchKernel:
    """
    :meth:`DiffDrive._dynamics` for N robots at a few stages, on preallocated rows.

    ``states`` (stages, 7, N) holds each stage's yaw, v, ω and copies of them, rows ``yaw v
    ω ω ω v v``, so that every operand is a block of rows: ω ω ω v against the factors -a,
    a, m b, -m b, then v v and ω ω. ``stages[i](drive(u), saturated)`` writes stage i's
    rates of yaw, v and ω into ``rates[i]`` ((stages, 7, N), the state order) and its wheel
    rates into a contiguous block, from ``states[i]``, then (but the last) stage i + 1's
    yaw, v, ω: stage 0's plus ``weights[i]`` times those rates; ``saturated``: friction
    ±level without tanh (exact only if :meth:`friction_saturated` then holds).
    :meth:`finish` copies the wheel rates into ``rates`` and fills the rates of x and y of
    every stage at once (they do not feed back). Each element is the arithmetic of
    ``_dynamics`` for its robot and wheel (v - a ω as v + (-a) ω: the same double); the
    wheels are (2, N) rows, left then right; every operand is contiguous and has the shape
    of its result, and every output is preallocated (numpy's broadcasting, strided
    operands, Python-float operands and new views cost more than the arithmetic at N ~ 100).
    """

    def __init__(self, robots: Sequence[DiffDrive], stages: int) -> None:
        n = len(robots)
        self.states = np.empty((stages, 7, n))
        self.rates = np.empty((stages, 7, n))
        self._first = self.states[0]
        # The wheel rates of every stage, contiguous (for the saturation check), and the
        # strided rows of ``rates`` they are copied to.
        self._wheels, self._wheels_to = np.empty((stages, 2, n)), self.rates[:, 5:7]
        # Yaw and v of every stage, then their cos and sin, as (2, stages, N) blocks, and
        # the strided views they are copied from and to.
        pose, self._trig = np.empty((2, stages, n)), np.empty((2, stages, n))
        self._yaw, self._speed = pose
        self._pose_from, self._pose_to = self.states[:, :2], pose.transpose(1, 0, 2)
        self._xy_from, self._xy_to = self._trig.transpose(1, 0, 2), self.rates[:, :2]
        self._radius = _rows([m.params.wheel_radius for m in robots])
        a = [m.half_track for m in robots]
        self._half_track = np.array(a)
        self._beta = _rows([m.params.viscous_friction for m in robots])
        mb = [m.mass_offset for m in robots]
        # [-a, a, m b, -m b] [ω, ω, ω, v]: the levers ∓a ω of the wheels, the m b ω of dv/dt
        # and the -m b v of dω/dt (each then times ω)
        self._factors = np.array([[-h for h in a], a, mb, [-b for b in mb]], dtype=float)
        self._masses = _rows([m.effective_mass for m in robots],
                             [m.effective_inertia for m in robots])
        # Robots without Coulomb or rolling friction take level 0: 0 · tanh(ω/ε) is ±0 with
        # the sign of ω, and subtracting it leaves the net torque's doubles as they are.
        self._friction = BatchCoulomb(_rows([m._breakaway for m in robots]),
                                      _rows([m.params.friction_smoothing for m in robots]))
        # The same friction over the wheels of every stage (shaped so, not broadcast).
        self._every_stage = BatchCoulomb(*(np.tile(p, (stages, 1, 1)) for p in (
            self._friction.level, self._friction.eps)))
        self.has_friction = bool((self._friction.level != 0.0).any())
        actuators = [m.actuator for m in robots]
        self._torque = type(actuators[0]).batch_torque(actuators, wheels=2)
        self._per_stage = actuators[0].torque_depends_on_speed
        self._rest = np.zeros((2, n))
        #: The weight (0-d) of stage i's rates in stage i + 1's yaw, v, ω (the caller sets it).
        self.weights = [np.array(math.nan) for _ in range(stages - 1)]
        self.stages = [self._stage(i) for i in range(stages)]

    def drive(self, u: FloatArray) -> FloatArray:
        """Return the inputs (2, N) as the stages take them: torques saturated if rate-free."""
        return u if self._per_stage else self._torque(u, self._rest)

    def load(self, x: FloatArray) -> None:
        """Take the first stage's yaw, v, ω (and their copies) from the states ``x`` (7, N)."""
        first = self._first
        first[:3] = x[2:5]
        first[3:5] = first[2]
        first[5:7] = first[1]

    def friction_saturated(self) -> bool:
        """Whether every wheel of every stage was beyond the tanh ramp (friction ±level)."""
        return self._every_stage.saturated(self._wheels)

    def finish(self) -> None:
        """Complete ``rates``: the wheel rates and dx/dt = v cos(yaw), dy/dt = v sin(yaw)."""
        self._wheels_to[...] = self._wheels
        yaw, v, (cos, sin) = self._yaw, self._speed, self._trig
        self._pose_to[...] = self._pose_from
        np.cos(yaw, cos)
        np.sin(yaw, sin)
        np.multiply(v, cos, cos)
        np.multiply(v, sin, sin)
        self._xy_to[...] = self._xy_from

    def _stage(self, i: int) -> Callable[[FloatArray, bool], None]:
        """Build stage ``i`` (see the class), every view and buffer bound once."""
        radius, half_track, beta, factors, masses = (self._radius, self._half_track,
                                                     self._beta, self._factors, self._masses)
        friction, level = self._friction, self._friction.level
        has_friction, torque, per_stage = self.has_friction, self._torque, self._per_stage
        state = self.states[i]
        w, spins, w_w, v_v = state[2], state[2:6], state[3:5], state[5:7]
        wheels, accelerations, yaw_rate = self._wheels[i], self.rates[i, 3:5], self.rates[i, 2]
        n = len(half_track)
        products, net, forces, rubbing = (np.empty((4, n)), np.empty((2, n)), np.empty((2, n)),
                                          np.empty((2, n)))
        levers, coupling = products[:2], products[2:]
        net_l, net_r, sum_lr, diff_rl = net[0], net[1], forces[0], forces[1]
        add, subtract, multiply, divide, copysign = (np.add, np.subtract, np.multiply,
                                                     np.divide, np.copysign)
        stepping = i + 1 < len(self.states)
        if stepping:  # to the next stage: its yaw, v, ω, then its copies of ω and v
            weight, rates, first, scaled = (self.weights[i], self.rates[i, 2:5],
                                            self.states[0, :3], np.empty((3, n)))
            following = self.states[i + 1]
            ahead, next_w, next_w_w, next_v, next_v_v = (following[:3], following[2],
                                                         following[3:5], following[1],
                                                         following[5:7])

        def stage(effort: FloatArray, saturated: bool) -> None:
            multiply(factors, spins, products)
            add(v_v, levers, wheels)
            divide(wheels, radius, wheels)
            multiply(beta, wheels, net)
            subtract(torque(effort, wheels) if per_stage else effort, net, net)
            if has_friction:
                subtract(net, copysign(level, wheels, rubbing) if saturated else
                         friction(wheels, rubbing), net)
            add(net_l, net_r, sum_lr)
            subtract(net_r, net_l, diff_rl)
            multiply(half_track, diff_rl, diff_rl)
            divide(forces, radius, forces)
            multiply(coupling, w_w, coupling)
            add(forces, coupling, forces)
            divide(forces, masses, accelerations)
            yaw_rate[...] = w
            if stepping:
                add(first, multiply(weight, rates, scaled), ahead)
                next_w_w[...] = next_w
                next_v_v[...] = next_v
        return stage
