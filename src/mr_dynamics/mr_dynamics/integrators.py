# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Fixed-step integrators, kept apart from the models (course module; reference §8.8).

``step`` advances one step with the input held constant over it (zero-order hold).
``simulate`` repeats it and wraps yaw after each step, exactly as the simulator node does, so
an offline run and a lockstep run of the node give the same numbers.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Union

import numpy as np

from .models.base import FloatArray, Model

METHODS = ('euler', 'rk4')
InputFunction = Callable[[float, FloatArray], FloatArray]
ListFunction = Callable[[list[float], list[float]], list[float]]


def _euler(f: Callable[[FloatArray, FloatArray], FloatArray], x: FloatArray, u: FloatArray,
           dt: float) -> FloatArray:
    return x + dt * f(x, u)


def _rk4(f: Callable[[FloatArray, FloatArray], FloatArray], x: FloatArray, u: FloatArray,
         dt: float) -> FloatArray:
    half = 0.5 * dt
    k1 = f(x, u)
    k2 = f(x + half * k1, u)
    k3 = f(x + half * k2, u)
    k4 = f(x + dt * k3, u)
    return x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def _euler_list(f: ListFunction, x: list[float], u: list[float], dt: float) -> list[float]:
    return [xi + dt * ki for xi, ki in zip(x, f(x, u))]


def _rk4_list(f: ListFunction, x: list[float], u: list[float], dt: float) -> list[float]:
    half, sixth = 0.5 * dt, dt / 6.0
    k1 = f(x, u)
    k2 = f([a + half * b for a, b in zip(x, k1)], u)
    k3 = f([a + half * b for a, b in zip(x, k2)], u)
    k4 = f([a + dt * b for a, b in zip(x, k3)], u)
    return [a + sixth * (b1 + 2.0 * (b2 + b3) + b4)
            for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]


_STEPPERS = {'euler': _euler, 'rk4': _rk4}
_LIST_STEPPERS = {'euler': _euler_list, 'rk4': _rk4_list}


def stepper(method: str) -> Callable[..., FloatArray]:
    """Return the step function of ``method``; ValueError listing the methods if unknown."""
    try:
        return _STEPPERS[method]
    except KeyError:
        raise ValueError(f'method = {method!r}: unknown; valid: {", ".join(METHODS)}') from None


def list_stepper(model: Model[Any], method: str
                 ) -> Callable[[list[float], list[float], float], list[float]]:
    """
    Return ``advance(x, u, dt) -> x_next`` for ``model`` on plain lists of floats.

    It goes through the model's own ``f_list`` where it declares one (``list_dynamics``: the
    same arithmetic as the array path, several times less overhead for small systems), else
    through ``f`` on arrays.
    """
    stepper(method)  # validates the name
    if not model.list_dynamics:
        array_step = _STEPPERS[method]
        return lambda x, u, dt: array_step(model.f, np.array(x, dtype=float),
                                           np.array(u, dtype=float), dt).tolist()
    list_step = _LIST_STEPPERS[method]
    return lambda x, u, dt: list_step(model.f_list, x, u, dt)


def model_stepper(model: Model[Any], method: str
                  ) -> Callable[[FloatArray, FloatArray, float], FloatArray]:
    """``advance(x, u, dt) -> x_next`` for ``model`` on arrays (see :func:`list_stepper`)."""
    advance = list_stepper(model, method)
    return lambda x, u, dt: np.array(advance(np.asarray(x, dtype=float).tolist(),
                                             np.asarray(u, dtype=float).tolist(), dt))


def step(model: Model[Any] | Callable[[FloatArray, FloatArray], FloatArray], x: FloatArray,
         u: FloatArray, dt: float, method: str = 'rk4') -> FloatArray:
    """
    State after one step of ``dt`` [s] from ``x`` with ``u`` held; no angle wrapping.

    ``model`` is a :class:`Model` or any ``f(x, u) -> dx/dt``.
    """
    if isinstance(model, Model):
        return model_stepper(model, method)(x, u, dt)
    return stepper(method)(model, np.asarray(x, dtype=float), np.asarray(u, dtype=float), dt)


def _constant_input(u: FloatArray) -> InputFunction:
    """Make the input function ``u(t, x)`` that always returns ``u``."""
    return lambda _t, _x: u


def simulate(model: Model[Any], x0: FloatArray, u: Union[FloatArray, InputFunction], dt: float,
             t_end: float, method: str = 'rk4') -> tuple[FloatArray, FloatArray]:
    """
    Integrate from ``x0`` for ``t_end`` [s] with steps ``dt`` [s].

    ``u`` is a constant input array or a callable ``u(t, x)`` evaluated at the start of each
    step. Returns ``(t, X)``: times ``k dt`` (k = 0..n, n = round(t_end/dt)) and the states
    (shape (n + 1, len(state_names))), yaw wrapped after every step.
    """
    if not dt > 0.0 or not math.isfinite(dt):
        raise ValueError(f'dt = {dt!r}: must be a finite number > 0 [s]')
    n = int(round(t_end / dt))
    if n < 0:
        raise ValueError(f't_end = {t_end!r}: must be >= 0 [s]')
    advance = model_stepper(model, method)
    x = np.asarray(x0, dtype=float).copy()
    if x.shape != (len(model.state_names),):
        raise ValueError(f'x0 has shape {x.shape}; {model.kind} has {len(model.state_names)} '
                         f'states {model.state_names}')
    u_of = u if callable(u) else _constant_input(np.asarray(u, dtype=float))
    t = np.arange(n + 1, dtype=float) * dt
    states = np.empty((n + 1, x.size))
    states[0] = x
    for k in range(n):
        x = model.wrap(advance(x, np.asarray(u_of(t[k], x), dtype=float), dt), in_place=True)
        states[k + 1] = x
    return t, states
