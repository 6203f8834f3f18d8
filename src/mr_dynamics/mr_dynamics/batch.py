# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Many robots of one kind integrated together, vectorised with numpy over the robots.

For identification, parameter sweeps and fleets: N robots of one kind, each with its own
parameters, state and inputs, stepped at once (no Python loop over the robots)::

    >>> import numpy as np
    >>> from mr_dynamics import batch, models
    >>> robots = [models.create('diff_drive', mass=m) for m in (3.0, 4.0, 5.0)]
    >>> group = batch.Batch(robots)
    >>> t, X = group.simulate(group.default_states(), np.full((3, 2), 0.1), 1e-3, 1.0)
    >>> X.shape  # (steps + 1, robots, states)
    (1001, 3, 7)

A robot gives the same doubles in a batch as alone (``integrators.simulate``, ``Simulation``):
its kind's vectorised dynamics (``Model.batch_dynamics``) do each robot's arithmetic in the
order of its ``f_list``, with libm's own results where numpy's differ (tanh, atan2, hypot);
the steps are the integrators' expressions and yaw is wrapped after every step, as there.
A kind declares whether it has vectorised dynamics (``Model.vectorised_dynamics``); a batch of
any other kind is refused with a ValueError naming it (no hidden loop over robots).
"""

from __future__ import annotations

import functools
import math
from typing import Any, Callable, cast, Sequence, Union

import numpy as np

from . import integrators
from .models import KINDS, model_class
from .models.base import BatchFunction, BatchStep, FloatArray, Model

#: The kinds :class:`Batch` takes: those that declare vectorised dynamics.
VECTORISED_KINDS: tuple[str, ...] = tuple(k for k in KINDS if model_class(k).vectorised_dynamics)

#: ``u(t, X) -> U``: inputs (N, n_inputs) at time t [s] for the states X (N, n_states).
BatchInput = Callable[[float, FloatArray], FloatArray]


class Batch:
    """N robots of one kind (their own parameters), stepped together; rows are robots."""

    def __init__(self, models: Sequence[Model[Any]]) -> None:
        robots = list(models)
        if not robots:
            raise ValueError('models: empty; a batch needs at least one robot')
        first = robots[0]
        for j, robot in enumerate(robots):
            if not isinstance(robot, Model):
                raise ValueError(f'models[{j}] = {robot!r}: not a model')
            if robot.kind != first.kind:
                raise ValueError(f'models[{j}].kind = {robot.kind!r}: a batch is of one kind, '
                                 f'{first.kind!r} (models[0])')
            if (robot.state_names, robot.input_names) != (first.state_names, first.input_names):
                raise ValueError(f'models[{j}]: states {robot.state_names} and inputs '
                                 f'{robot.input_names} differ from those of models[0] (another '
                                 'actuator?): a batch needs them equal')
        if not first.vectorised_dynamics:
            raise ValueError(f'kind {first.kind!r} has no vectorised dynamics; Batch takes '
                             f'{", ".join(VECTORISED_KINDS)}')
        self.models: tuple[Model[Any], ...] = tuple(robots)
        self.kind = first.kind
        self.size = len(robots)
        self.state_names: tuple[str, ...] = first.state_names
        self.input_names: tuple[str, ...] = first.input_names
        self._derivative = type(first).batch_dynamics(robots)
        self._steppers = {method: _batch_stepper(robots, method, self._derivative)
                          for method in integrators.METHODS}
        self._wrapped = first.wrapped_indices

    def default_states(self) -> FloatArray:
        """Every robot's rest state at the origin, shape (N, n_states)."""
        return np.array([robot.default_state() for robot in self.models])

    def step(self, X: FloatArray, U: FloatArray, dt: float, method: str = 'rk4') -> FloatArray:
        """
        States (N, n_states) after one step of ``dt`` [s] with the inputs ``U`` held.

        Yaw (and every wrapped angle) is wrapped after the step, as ``Simulation.step`` does.
        """
        self._stepper(method)  # validates the name
        _positive_step(dt)
        x = self._columns(self._checked(X, 'X', self.state_names))
        u = self._columns(self._checked(U, 'U', self.input_names))
        return self.advance(x, u, dt, method).T.copy()

    def advance(self, x: FloatArray, u: FloatArray, dt: float, method: str = 'rk4'
                ) -> FloatArray:
        """
        :meth:`step` on the column layout, unchecked: the hot path of a fleet.

        ``x`` (n_states, N) and ``u`` (n_inputs, N), a robot a column; returns the new states
        in that layout, angles wrapped, non-finite values as they come (the caller checks).
        """
        return self._wrap(self._stepper(method)(x, u, dt))

    def derivative(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """dx/dt (n_states, N) of every robot on the column layout, unchecked (as advance)."""
        return self._derivative(x, u)

    def simulate(self, X0: FloatArray, U: Union[FloatArray, BatchInput], dt: float,
                 t_end: float, method: str = 'rk4') -> tuple[FloatArray, FloatArray]:
        """
        Integrate every robot from ``X0`` (N, n_states) for ``t_end`` [s] with steps ``dt``.

        ``U`` is constant inputs (N, n_inputs) or a callable ``U(t, X)`` evaluated at the
        start of each step. Returns ``(t, X)``: the times ``k dt`` (k = 0..n, n =
        round(t_end/dt)) and the states, shape (n + 1, N, n_states), as
        ``integrators.simulate`` gives them robot by robot.
        """
        advance = self._stepper(method)
        _positive_step(dt)
        n = int(round(t_end / dt))
        if n < 0:
            raise ValueError(f't_end = {t_end!r}: must be >= 0 [s]')
        x = self._columns(self._checked(X0, 'X0', self.state_names))
        t = np.arange(n + 1, dtype=float) * dt
        states = np.empty((n + 1, self.size, len(self.state_names)))
        states[0] = x.T
        fixed = None if callable(U) else self._columns(self._checked(U, 'U', self.input_names))
        for k in range(n):
            u = fixed if fixed is not None else self._columns(self._checked(
                cast(BatchInput, U)(float(t[k]), states[k]), 'U(t, X)', self.input_names))
            x = self._wrap(advance(x, u, dt))
            states[k + 1] = x.T
        return t, states

    # --- helpers --------------------------------------------------------------------------
    def _stepper(self, method: str) -> BatchStep:
        """Return the step of ``method``; ValueError listing the methods if unknown."""
        if method not in self._steppers:
            integrators.stepper(method)  # raises, naming the methods
        return self._steppers[method]

    def _checked(self, values: Any, name: str, columns: tuple[str, ...]) -> FloatArray:
        """``values`` as an (N, len(columns)) float array; ValueError naming ``name``."""
        array = np.asarray(values, dtype=float)
        if array.shape != (self.size, len(columns)):
            raise ValueError(f'{name} has shape {array.shape}; expected ({self.size}, '
                             f'{len(columns)}): {self.size} {self.kind} robots by '
                             f'{", ".join(columns)}')
        bad = np.argwhere(~np.isfinite(array))
        if bad.size:
            j, i = (int(v) for v in bad[0])
            raise ValueError(f'{name}[{j}, {i}] ({columns[i]} of robot {j}) = '
                             f'{float(array[j, i])!r}: not a finite number')
        return array

    @staticmethod
    def _columns(rows: FloatArray) -> FloatArray:
        """Robot-per-column layout (n, N), contiguous, as the vectorised dynamics take it."""
        return np.ascontiguousarray(rows.T)

    def _wrap(self, x: FloatArray) -> FloatArray:
        """``x`` with its wrapped angles in [-π, π), in place (as ``wrap_angle``, elementwise)."""
        for i in self._wrapped:
            angle = x[i]
            np.add(angle, _PI, angle)
            np.remainder(angle, _TURN, angle)
            np.subtract(angle, _PI, angle)
        return x


#: π and 2π as numpy scalars (cheaper operands than Python floats; the same doubles).
_PI, _TURN = np.array(math.pi), np.array(2.0 * math.pi)


def _batch_stepper(robots: Sequence[Model[Any]], method: str, derivative: BatchFunction
                   ) -> BatchStep:
    """
    Return the kind's own batch step of ``method`` where it has one, else the integrators'.

    A kind's ``batch_stepper(models, method)`` (diff_drive's fused RK4) returns None for the
    methods it does not fuse.
    """
    step = type(robots[0]).batch_stepper(robots, method)
    if step is None:
        step = functools.partial(integrators.stepper(method), derivative)
    return step


def _positive_step(dt: float) -> None:
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f'dt = {dt!r}: must be a finite number > 0 [s]')
