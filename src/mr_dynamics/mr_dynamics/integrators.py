# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Fixed-step integrators, kept apart from the models (course module; reference §8.8).

``step`` advances one step with the input held constant over it (zero-order hold).
``simulate`` repeats it and wraps yaw after each step, exactly as the simulator node does, so
an offline run and a lockstep run of the node give the same numbers.
"""

from __future__ import annotations

import functools
import math
from typing import Any, Callable, Union

import numpy as np

from .models.base import FloatArray, ListFunction, ListStep, Model, wrap_angle

METHODS = ('euler', 'rk4')
InputFunction = Callable[[float, FloatArray], FloatArray]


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
    """Euler on lists, the reference form of the unrolled steppers (tests hold them to it)."""
    return [xi + dt * ki for xi, ki in zip(x, f(x, u))]


def _rk4_list(f: ListFunction, x: list[float], u: list[float], dt: float) -> list[float]:
    """RK4 on lists, the reference form of the unrolled steppers (tests hold them to it)."""
    half, sixth = 0.5 * dt, dt / 6.0
    k1 = f(x, u)
    k2 = f([a + half * b for a, b in zip(x, k1)], u)
    k3 = f([a + half * b for a, b in zip(x, k2)], u)
    k4 = f([a + dt * b for a, b in zip(x, k3)], u)
    return [a + sixth * (b1 + 2.0 * (b2 + b3) + b4)
            for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]


_STEPPERS = {'euler': _euler, 'rk4': _rk4}


def _terms(template: str, n: int) -> str:
    """``template`` (with ``{i}``) for i = 0..n-1, joined by ', '."""
    return ', '.join(template.format(i=i) for i in range(n))


#: The bodies of the unrolled steppers: _euler_list and _rk4_list with one name per state.
_UNROLLED_BODIES = {
    'euler': ['{x} = x', '{a} = f(x, u)', 'return [{update}]'],
    'rk4': ['half = 0.5 * dt', 'sixth = dt / 6.0', '{x} = x', '{a} = f(x, u)',
            '{b} = f([{stage_a}], u)', '{c} = f([{stage_b}], u)', '{d} = f([{stage_c}], u)',
            'return [{update}]'],
}
#: The step of one state in each method (before any wrapping).
_UPDATES = {'euler': 'x{i} + dt * a{i}',
            'rk4': 'x{i} + sixth * (a{i} + 2.0 * (b{i} + c{i}) + d{i})'}


@functools.lru_cache(maxsize=None)
def _unrolled_binder(method: str, n: int, wrapped: tuple[int, ...] = ()
                     ) -> Callable[[ListFunction], ListStep]:
    """
    ``bind(f) -> advance(x, u, dt)``: the list step of ``method`` unrolled for ``n`` states.

    The same expressions, state for state and in the same order, as :func:`_euler_list` and
    :func:`_rk4_list` (so the same doubles), without their per-stage loops, which cost
    CPython more than the arithmetic of a small model. The states at ``wrapped`` are wrapped
    to [-π, π) after the step, as :func:`~mr_dynamics.models.wrap_angle` does.
    """
    updates = [_UPDATES[method].format(i=i) for i in range(n)]
    for i in wrapped:
        updates[i] = f'({updates[i]} + pi) % turn - pi'
    fields = {name: _terms(f'{name}{{i}}', n) + ',' for name in 'xabcd'}
    fields.update(stage_a=_terms('x{i} + half * a{i}', n), stage_b=_terms('x{i} + half * b{i}', n),
                  stage_c=_terms('x{i} + dt * c{i}', n), update=', '.join(updates))
    body = '\n        '.join(line.format(**fields) for line in _UNROLLED_BODIES[method])
    source = f'def bind(f):\n    def advance(x, u, dt):\n        {body}\n    return advance\n'
    namespace: dict[str, Any] = {'pi': math.pi, 'turn': 2.0 * math.pi}
    exec(compile(source, f'<unrolled {method} for {n} states>', 'exec'), namespace)
    binder: Callable[[ListFunction], ListStep] = namespace['bind']
    return binder


def stepper(method: str) -> Callable[..., FloatArray]:
    """Return the step function of ``method``; ValueError listing the methods if unknown."""
    try:
        return _STEPPERS[method]
    except KeyError:
        raise ValueError(f'method = {method!r}: unknown; valid: {", ".join(METHODS)}') from None


def list_stepper(model: Model[Any], method: str, wrap: bool = False) -> ListStep:
    """
    Return ``advance(x, u, dt) -> x_next`` for ``model`` on plain lists of floats.

    ``wrap``: the model's wrapped angles (yaw) are wrapped to [-π, π) after the step, as
    :func:`simulate` and :class:`~mr_dynamics.simulation.Simulation` do. The step is the
    model's own fused stepper where it declares one (:meth:`Model.fused_stepper`: the same
    doubles as the reference loops, in one function); else the method unrolled for the
    model's state count around its list dynamics where it declares them (``list_dynamics``:
    :meth:`~mr_dynamics.models.Model.list_derivative`); else ``f`` on arrays.
    """
    stepper(method)  # validates the name
    wrapped = model.wrapped_indices if wrap else ()
    fused = model.fused_stepper(method, wrap)
    if fused is not None:
        return fused
    if model.list_dynamics:
        return _unrolled_binder(method, len(model.state_names), wrapped)(model.list_derivative())
    array_step = _STEPPERS[method]

    def advance(x: list[float], u: list[float], dt: float) -> list[float]:
        y: list[float] = array_step(model.f, np.array(x, dtype=float),
                                    np.array(u, dtype=float), dt).tolist()
        for i in wrapped:
            y[i] = wrap_angle(y[i])
        return y
    return advance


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


def _inputs(model: Model[Any], u: Any, name: str) -> list[float]:
    """Return ``u`` as the model's finite inputs; ValueError naming ``name`` if it is not."""
    values = np.asarray(u, dtype=float)
    if values.shape != (len(model.input_names),) or not np.all(np.isfinite(values)):
        raise ValueError(f'{name} = {values.tolist()!r}: {model.kind} needs '
                         f'{len(model.input_names)} finite inputs {model.input_names}')
    inputs: list[float] = values.tolist()
    return inputs


def simulate(model: Model[Any], x0: FloatArray, u: Union[FloatArray, InputFunction], dt: float,
             t_end: float, method: str = 'rk4') -> tuple[FloatArray, FloatArray]:
    """
    Integrate from ``x0`` for ``t_end`` [s] with steps ``dt`` [s].

    ``u`` is a constant input array or a callable ``u(t, x)`` (``x`` an array) evaluated at
    the start of each step. Returns ``(t, X)``: times ``k dt`` (k = 0..n, n = round(t_end/dt))
    and the states (shape (n + 1, len(state_names))), yaw wrapped after every step. The steps
    run on plain lists (:func:`list_stepper`), the same doubles as :class:`Simulation` steps.
    Values that overflow are returned as computed (inf, nan); a step that cannot be computed
    at all (a math error) raises ValueError naming the step and its time.
    """
    if not dt > 0.0 or not math.isfinite(dt):
        raise ValueError(f'dt = {dt!r}: must be a finite number > 0 [s]')
    if not (isinstance(t_end, (int, float)) and 0.0 <= t_end < math.inf):
        raise ValueError(f't_end = {t_end!r}: must be a finite number >= 0 [s]')
    n = int(round(t_end / dt))
    advance = list_stepper(model, method, wrap=True)
    start = np.asarray(x0, dtype=float)
    if start.shape != (len(model.state_names),):
        raise ValueError(f'x0 has shape {start.shape}; {model.kind} has '
                         f'{len(model.state_names)} states {model.state_names}')
    if not np.all(np.isfinite(start)):
        raise ValueError(f'x0 = {start.tolist()!r}: the states must be finite')
    t = np.arange(n + 1, dtype=float) * dt
    x = start.tolist()
    flat = list(x)  # one flat list of floats: no container per step for the collector to scan
    extend = flat.extend
    try:
        if callable(u):
            for k in range(n):
                x = advance(x, _inputs(model, u(t[k], np.array(x)), f'u({t[k]:g} s, x)'), dt)
                extend(x)
        else:
            held = _inputs(model, u, 'u')
            for _ in range(n):
                x = advance(x, held, dt)
                extend(x)
    except (ArithmeticError, ValueError) as err:  # e.g. cos(inf) in a diverging stage
        done = len(flat) // start.size - 1
        raise ValueError(f'{model.kind}: step {done + 1} (from t = {done * dt:g} s) cannot be '
                         f'computed ({err}): the integration diverged (reduce dt) or the input '
                         'failed') from err
    return t, np.fromiter(flat, float, len(flat)).reshape(n + 1, start.size)
