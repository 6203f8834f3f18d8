# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Parameter identification from recorded tests (reference §7.2, §8.2, §8.6), without ROS.

A :class:`Record` is one test: the wheel inputs as held from each sample time to the next and
the measured wheel speeds. :func:`fit` identifies a ``diff_drive`` (torque or DC-motor
actuator) in the integral form of §7.2 extended with Coulomb friction; with I_0 the wheel
inertia including the drivetrain's, τ_f,i = β ω_i + τ_b sgn_ε(ω_i) (τ_b = τ_c + r C_rr m g / 2,
sgn_ε the model's tanh smoothing) and each window [t_k, t_k + T] of a record::

    m_v Δv - m b ∫ω² + (1/r) Σ_i ∫τ_f,i          = (1/r) ∫(τ_l + τ_r)
    I_ω Δω + m b ∫v ω + (a/r) ∫(τ_f,r - τ_f,l)   = (a/r) ∫(τ_r - τ_l)
    m_v = m + 2 I_0/r²,   I_ω = I_G + m b² + 2 a² I_0/r²

so nothing is differentiated. With the geometry, wheel inertia and cog_offset b taken from the
base model the equations are affine in m, I_G, β and τ_c: the regression solves for them
directly, which is the joint (constrained) least-squares solution of the coefficients
[m_v, m b, β_v, I_ω, β_ω] of §7.2. For DC motors the wheel torque (§8.2, quasi-static current)
is τ_i = k_i N (K_t/R_a) V_i - k_i N² (K_t K_e/R_a) ω_i - N² b_m ω_i, k_i = η while the motor
drives the wheel and 1/η while the wheel back-drives it: linear in K/R and K²/R (K = K_t = K_e
is fitted, the gear, efficiency, rotor damping and mechanical parameters are given). The
gear factor depends on the sign of the current, so the linear solve is repeated with each new
K. Every fit is then refined by ``scipy.optimize.least_squares`` on the simulated wheel-speed
error (output error, unbiased by measurement noise); its standard errors are inflated for the
residuals' serial correlation. With η = 1, or without back-driven samples (braking), K²/R
cannot be told from β; even with them β is weakly determined when it is small against the
motor's N² K²/R. A DC robot whose records carry its driver's readings (wheel efforts, motor
currents) is identified without that ill-conditioning (``Fit.route``): K and R first, from one
linear equation per reading, then the mechanical parameters as for a torque-driven robot,
driven by the measured torques.

:func:`fit_first_order` fits the ``first_order`` model per axis from step responses (§8.6):
τ Δy + ∫y = K ∫u, refined on the simulated wheel speeds.

Identifiability is judged on the regressor built from the motion the trial model simulates on
the recorded inputs (noise-free, so a column made of measurement noise shows as such): a
parameter whose term is absent or collinear with others, or whose estimate the data leave
undetermined, is reported with ``value=None`` and the reason, never as a number, and the rest
are refitted without it (at the base model's value).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Sequence

import numpy as np
import numpy.typing as npt
from scipy import optimize, stats  # type: ignore[import-untyped]

from . import integrators
from .friction import GRAVITY
from .models.base import FloatArray, Model
from .models.diff_drive import DiffDrive
from .models.first_order import FirstOrder
from .params import ParamsBase

IntArray = npt.NDArray[np.int64]

#: Parameters :func:`fit` can identify, per actuator of the ``diff_drive``.
DIFF_DRIVE_PARAMETERS = {
    'torque': ('mass', 'inertia', 'viscous_friction', 'coulomb_friction'),
    'dc_motor': ('mass', 'inertia', 'viscous_friction', 'coulomb_friction',
                 'motor.torque_constant', 'motor.armature_resistance'),
}
#: Parameters of the ``first_order`` model :func:`fit_first_order` identifies.
FIRST_ORDER_PARAMETERS = ('linear_time_constant', 'linear_gain', 'angular_time_constant',
                          'angular_gain')
MOTOR_PAIR = ('motor.torque_constant', 'motor.armature_resistance')
MEASUREMENTS = ('wheel_speeds', 'twist')
FIRST_ORDER_INPUTS = ('commands', 'wheels')

#: The smallest residual RMS of a row group, as a fraction of the whole data's RMS.
RESIDUAL_FLOOR = 1e-6
#: A term smaller than this fraction of the largest (inputs included) is not excited.
EXCITATION_FLOOR = 1e-3
#: A term whose simulated size is below this fraction of its measured size is mostly noise.
SIGNAL_FRACTION_FLOOR = 0.5
#: Normalised singular values below this mark collinear parameters.
COLLINEARITY_FLOOR = 1e-7
#: A standard error above this fraction of the value leaves the parameter undetermined.
UNDETERMINED_RELATIVE_ERROR = 0.5
#: A standard error above this fraction of the value is reported as weak excitation.
WEAK_RELATIVE_ERROR = 0.05
#: A record whose simulated-velocity r² is below this gets a warning.
POOR_FIT_R_SQUARED = 0.9
CONFIDENCE = 0.95
#: Length of the record pieces the refinement simulates [s].
REFINE_PIECE = 5.0
#: How :func:`fit` identifies a robot (``Fit.route``).
ROUTES = {
    'inputs': 'the inputs and the measured wheel speeds',
    'effort': 'motor from the measured wheel efforts (gear efficiency given), mechanics '
              'driven by the measured efforts',
    'current': 'motor from V = R i + K N ω (no gear efficiency), mechanics driven by the '
               'measured torques',
}
#: Below this fraction of a record's peak wheel speed the sign of a measured wheel speed is
#: not trusted: such a wheel counts as driven by its motor (as from standstill), not back-driven.
SPEED_SIGN_FLOOR = 0.01


@dataclasses.dataclass(frozen=True)
class Record:
    """
    One test's time series, sampled at times ``t`` [s] (sim time, need not be uniform).

    ``u`` (N × inputs) holds the wheel inputs [N·m or V] as applied from each sample time to
    the next (zero-order hold); ``wheel_speeds`` (N × wheels) [rad/s] in the model's wheel
    order; ``twist`` (N × 2), optional: body (v [m/s], ω [rad/s]) from odometry or ground truth.

    A motor driver's readings, optional (M × wheels): ``effort``, the torque at each wheel joint
    [N·m] (after the gear), and ``current``, each motor's armature current [A], read at the
    times ``drive_t`` [s] (default: ``t``) under the inputs ``drive_u`` (M × inputs) applied at
    those instants (default: ``u``, for inputs that change only at the sample times).
    """

    t: FloatArray
    u: FloatArray
    wheel_speeds: FloatArray
    twist: FloatArray | None = None
    name: str = ''
    effort: FloatArray | None = None
    current: FloatArray | None = None
    drive_t: FloatArray | None = None
    drive_u: FloatArray | None = None

    def __post_init__(self) -> None:
        label = f'record {self.name!r}' if self.name else 'record'
        t = _finite_array(label, 't', self.t, 1)
        if t.size < 3 or not np.all(np.diff(t) > 0.0):
            raise ValueError(f'{label}.t: need at least 3 strictly increasing times [s], got '
                             f'{t.size} samples{"" if t.size < 3 else " not increasing"}')
        object.__setattr__(self, 't', t)
        for name in ('u', 'wheel_speeds', 'twist'):
            value = getattr(self, name)
            if value is None:
                continue
            array = _finite_array(label, name, value, 2)
            if array.shape[0] != t.size:
                raise ValueError(f'{label}.{name}: {array.shape[0]} rows for {t.size} sample '
                                 'times')
            object.__setattr__(self, name, array)
        if self.twist is not None and self.twist.shape[1] != 2:
            raise ValueError(f'{label}.twist: {self.twist.shape[1]} columns, need 2 (v, ω)')
        self._check_drive(label)

    def _check_drive(self, label: str) -> None:
        """Validate the driver's readings against their times and inputs."""
        given = [n for n in ('effort', 'current', 'drive_t', 'drive_u')
                 if getattr(self, n) is not None]
        if given and not {'effort', 'current'} & set(given):
            raise ValueError(f'{label}.{given[0]}: given without effort or current')
        if not given:
            return
        if (self.drive_t is None) != (self.drive_u is None):
            raise ValueError(f'{label}.drive_t and drive_u: give both (the times of the '
                             'readings and the inputs at them) or neither')
        times = self.t if self.drive_t is None else \
            _finite_array(label, 'drive_t', self.drive_t, 1)
        if self.drive_t is not None:
            if times.size < 2 or not np.all(np.diff(times) > 0.0):
                raise ValueError(f'{label}.drive_t: need at least 2 strictly increasing '
                                 f'times [s], got {times.size}')
            object.__setattr__(self, 'drive_t', times)
        for name in ('effort', 'current', 'drive_u'):
            value = getattr(self, name)
            if value is None:
                continue
            array = _finite_array(label, name, value, 2)
            columns = self.u.shape[1] if name == 'drive_u' else self.wheel_speeds.shape[1]
            if array.shape != (times.size, columns):
                raise ValueError(f'{label}.{name}: shape {array.shape}, need '
                                 f'({times.size}, {columns}) (one row per drive sample)')
            object.__setattr__(self, name, array)

    @property
    def has_drive(self) -> bool:
        """Whether the record carries measured wheel efforts or motor currents."""
        return self.effort is not None or self.current is not None

    def drive_samples(self) -> tuple[FloatArray, FloatArray]:
        """Return the times [s] of the driver's readings and the inputs applied at them."""
        if self.drive_t is not None and self.drive_u is not None:
            return self.drive_t, self.drive_u
        return self.t, self.u


def _finite_array(label: str, name: str, value: Any, ndim: int) -> FloatArray:
    """``value`` as a float array of ``ndim`` dimensions; ValueError naming the field."""
    array = np.asarray(value, dtype=float)
    if ndim == 2 and array.ndim == 1:
        array = array[:, None]
    if array.ndim != ndim:
        raise ValueError(f'{label}.{name}: shape {array.shape}, need {ndim} dimension(s)')
    if not np.all(np.isfinite(array)):
        row = int(np.argwhere(~np.isfinite(array))[0][0])
        raise ValueError(f'{label}.{name}[{row}] = {array[row]!r}: not finite')
    return array


@dataclasses.dataclass(frozen=True)
class Estimate:
    """
    One fitted parameter: ``value`` with its standard error and 95 % interval, in ``unit``.

    All three are None when the data do not identify the parameter; ``reason`` says why.
    """

    name: str
    value: float | None
    standard_error: float | None
    interval: tuple[float, float] | None
    unit: str
    reason: str = ''

    @property
    def identified(self) -> bool:
        """Whether the data determine this parameter."""
        return self.value is not None


@dataclasses.dataclass(frozen=True)
class RecordScore:
    """The identified model simulated on one record's inputs, against its wheel speeds."""

    name: str
    r_squared: float
    rmse: float  # [rad/s]


@dataclasses.dataclass(frozen=True)
class Fit:
    """
    Result of :func:`fit` or :func:`fit_first_order`.

    ``estimates`` by parameter name; ``fixed``: the base model's other numeric parameters,
    taken as given; ``condition_number`` of the column-normalised, weighted regressor;
    ``integral_r_squared`` of the window equations; ``scores``: simulated wheel-speed r² and
    RMSE per record; ``refined``: the estimates come from the simulated-velocity refinement;
    ``route``: which measurements identified the robot (a key of :data:`ROUTES`), and
    ``route_summary`` in words with its statistics.
    """

    base: Model[Any]
    estimates: dict[str, Estimate]
    fixed: tuple[str, ...]
    condition_number: float
    integral_r_squared: float
    scores: tuple[RecordScore, ...]
    warnings: tuple[str, ...]
    refined: bool
    inputs: str = 'wheels'
    route: str = 'inputs'
    route_summary: str = ''

    @property
    def not_identifiable(self) -> tuple[str, ...]:
        """Names of the parameters the data do not identify."""
        return tuple(n for n, e in self.estimates.items() if not e.identified)

    def values(self) -> dict[str, float]:
        """Return the identified values by name (parameters not identified are left out)."""
        return {n: e.value for n, e in self.estimates.items() if e.value is not None}

    def params(self) -> ParamsBase:
        """Return the base parameters with the identified values (valid, ready to save)."""
        return _replaced(self.base.params, self.values())

    def model(self) -> Model[Any]:
        """Build the identified model."""
        return type(self.base)(self.params())

    def predict(self, record: Record) -> FloatArray:
        """Wheel speeds [rad/s] the identified model simulates on ``record``'s inputs."""
        return simulate_record(self.model(), record, _model_inputs(self.base, record,
                                                                   self.inputs))

    def validate(self, records: Sequence[Record],
                 measurement: str = 'wheel_speeds') -> tuple[RecordScore, ...]:
        """Score the identified model on held-out ``records``: simulated wheel speeds."""
        model = self.model()
        return tuple(_score(model, r, _model_inputs(self.base, r, self.inputs),
                            _measured_wheels(self.base, r, measurement)) for r in records)


# --- parameter bookkeeping ----------------------------------------------------------------
def _field(params: ParamsBase, name: str) -> tuple[ParamsBase, dataclasses.Field[Any]]:
    """Return the (possibly nested) parameter object holding ``name`` and its field."""
    owner: ParamsBase = params
    *path, leaf = name.split('.')
    for part in path:
        owner = getattr(owner, part)
    fields = {f.name: f for f in dataclasses.fields(owner)}
    return owner, fields[leaf]


def _value(params: ParamsBase, name: str) -> float:
    owner, fld = _field(params, name)
    return float(getattr(owner, fld.name))


def _unit(params: ParamsBase, name: str) -> str:
    return str(_field(params, name)[1].metadata.get('unit', ''))


def _lower_bound(params: ParamsBase, name: str) -> float:
    meta = _field(params, name)[1].metadata
    bounds = [b for b in (meta.get('gt'), meta.get('ge')) if b is not None]
    return float(max(bounds)) if bounds else -math.inf


def _replaced(params: ParamsBase, values: Mapping[str, float]) -> ParamsBase:
    """Copy of ``params`` with ``values`` set; a fitted torque constant sets K_e = K_t too."""
    top: dict[str, Any] = {n: v for n, v in values.items() if '.' not in n}
    motor = {n.split('.', 1)[1]: v for n, v in values.items() if n.startswith('motor.')}
    if 'torque_constant' in motor:
        motor['back_emf_constant'] = motor['torque_constant']
    if motor:
        top['motor'] = dataclasses.replace(getattr(params, 'motor'), **motor)
    return dataclasses.replace(params, **top)


def _numeric_names(params: ParamsBase) -> tuple[str, ...]:
    """Every numeric parameter, nested ones dotted (motor.torque_constant)."""
    names: list[str] = []
    for fld in dataclasses.fields(params):
        kind = fld.metadata.get('kind')
        if kind == 'number':
            names.append(fld.name)
        elif kind == 'nested':
            names += [f'{fld.name}.{n}' for n in getattr(params, fld.name).numeric_names()]
    return tuple(names)


# --- data ------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Data:
    """One record prepared for the regression: inputs as the model takes them, speeds."""

    t: FloatArray
    u: FloatArray          # (N, inputs), clipped at the model's input limits
    wheels: FloatArray     # (N, 2) [rad/s]
    v: FloatArray          # (N,) [m/s]
    w: FloatArray          # (N,) [rad/s]
    starts: IntArray       # first sample of each window
    ends: IntArray         # last sample of each window

    def with_wheels(self, model: Model[Any], wheels: FloatArray) -> _Data:
        """Return the same record with other wheel speeds (a simulation's)."""
        v, w = _body_velocities(model, wheels)
        return dataclasses.replace(self, wheels=wheels, v=v, w=w)

    def integral(self, start_values: FloatArray, end_values: FloatArray) -> FloatArray:
        """
        Window integrals of an integrand given at each interval's start and end [· s].

        Trapezoid per interval: the input held over the interval enters both ends.
        """
        per_interval = 0.5 * np.diff(self.t) * (start_values + end_values)
        cumulative = np.concatenate(([0.0], np.cumsum(per_interval)))
        return np.asarray(cumulative[self.ends] - cumulative[self.starts])

    def state_integral(self, values: FloatArray) -> FloatArray:
        """Window integrals of a function of the state sampled at the sample times."""
        return self.integral(values[:-1], values[1:])

    def held_integral(self, values: FloatArray) -> FloatArray:
        """Window integrals of a held input (its value at each interval's start)."""
        return self.integral(values[:-1], values[:-1])

    def change(self, values: FloatArray) -> FloatArray:
        """Change of a sampled quantity over each window."""
        return np.asarray(values[self.ends] - values[self.starts])


def _kinematics_matrix(model: Model[Any]) -> FloatArray:
    """Return the model's (linear) forward kinematics as M: (v, ω) = M · wheel speeds."""
    columns = [model.forward_kinematics(e) for e in np.eye(2)]
    return np.array([[c[0] for c in columns], [c[2] for c in columns]])


def _body_velocities(model: Model[Any], wheels: FloatArray) -> tuple[FloatArray, FloatArray]:
    twist = wheels @ _kinematics_matrix(model).T
    return np.asarray(twist[:, 0]), np.asarray(twist[:, 1])


def _measured_wheels(model: Model[Any], record: Record, measurement: str) -> FloatArray:
    """Measured wheel speeds: the record's, or the inverse kinematics of its twist."""
    if measurement not in MEASUREMENTS:
        raise ValueError(f'measurement = {measurement!r}: must be one of '
                         f'{", ".join(MEASUREMENTS)}')
    if measurement == 'twist':
        if record.twist is None:
            raise ValueError(f"measurement = 'twist': record {record.name!r} has no twist")
        return np.asarray(record.twist @ np.linalg.inv(_kinematics_matrix(model)).T)
    if record.wheel_speeds.shape[1] != 2:
        raise ValueError(f'record {record.name!r}.wheel_speeds: '
                         f'{record.wheel_speeds.shape[1]} columns, {model.kind} has 2 wheels '
                         f'{model.wheel_joint_names}')
    return record.wheel_speeds


def commands_of(model: Model[Any], u: FloatArray, inputs: str) -> FloatArray:
    """
    Return inputs ``u`` (rows of samples) as ``model`` takes them, before its limits.

    ``inputs='wheels'`` on a ``first_order`` model maps wheel inputs (left, right) to the
    commands ((u_r + u_l)/2, (u_r - u_l)/2) of :func:`models.first_order.from_dc_drive`.
    """
    if inputs == 'wheels' and isinstance(model, FirstOrder):
        return np.column_stack([0.5 * (u[:, 1] + u[:, 0]), 0.5 * (u[:, 1] - u[:, 0])])
    return u


def _model_inputs(model: Model[Any], record: Record, inputs: str) -> FloatArray:
    """Return the record's inputs as ``model`` takes them (:func:`commands_of`), clipped."""
    u = commands_of(model, record.u, inputs)
    if u.shape[1] != len(model.input_names):
        raise ValueError(f'record {record.name!r}.u: {u.shape[1]} columns, {model.kind} takes '
                         f'{len(model.input_names)} inputs {model.input_names}')
    low, high = model.input_limits()
    return np.asarray(np.clip(u, low, high))


def _windows(t: FloatArray, window: float) -> tuple[IntArray, IntArray]:
    """Consecutive windows of about ``window`` [s]: first and last sample of each."""
    if not (window > 0.0 and (t[-1] - t[0]) / window < t.size):
        raise ValueError(f'window = {window!r} s: must be > 0 and leave at least one sample per '
                         f'window ({t.size} samples over {t[-1] - t[0]:.6g} s: are the times '
                         'in seconds?)')
    edges = np.unique(np.searchsorted(t, t[0] + window * np.arange(
        0.0, math.floor((t[-1] - t[0]) / window) + 1.0) - 1e-9 * window))
    edges = edges[edges < t.size]
    if edges[-1] != t.size - 1 and t[-1] - t[edges[-1]] >= 0.5 * window:
        edges = np.append(edges, t.size - 1)
    if edges.size < 2:
        edges = np.array([0, t.size - 1])
    return edges[:-1].astype(np.int64), edges[1:].astype(np.int64)


def _prepare(model: Model[Any], record: Record, inputs: str, measurement: str,
             window: float) -> _Data:
    wheels = _measured_wheels(model, record, measurement)
    v, w = _body_velocities(model, wheels)
    starts, ends = _windows(record.t, window)
    return _Data(record.t, _model_inputs(model, record, inputs), wheels, v, w, starts, ends)


# --- simulation -----------------------------------------------------------------------------
def simulate_record(model: Model[Any], record: Record, u: FloatArray | None = None,
                    max_step: float = 0.01) -> FloatArray:
    """
    Wheel speeds [rad/s] of ``model`` driven by the record's inputs, at its sample times.

    Starts at the record's first measured wheel speeds (rolling, actuator at steady state);
    each input is held over its interval, integrated with RK4 in steps of at most
    ``max_step`` [s] (``integrators.list_stepper``). ``u``: inputs as the model takes them
    (default: the record's).
    """
    inputs = record.u if u is None else u
    v0, w0 = _body_velocities(model, record.wheel_speeds[:1, :2])
    x = model.moving_state((float(v0[0]), 0.0, float(w0[0])), inputs[0]).tolist()
    advance = integrators.list_stepper(model, 'rk4')
    out = np.empty((record.t.size, len(model.wheel_joint_names)))
    out[0] = model.wheel_speeds(np.array(x))
    for j, interval in enumerate(np.diff(record.t)):
        steps = max(1, math.ceil(interval / max_step - 1e-9))
        uj = inputs[j].tolist()
        for _ in range(steps):
            x = advance(x, uj, interval / steps)
        out[j + 1] = model.wheel_speeds(np.array(x))
    return out


def _score(model: Model[Any], record: Record, u: FloatArray, measured: FloatArray,
           simulated: FloatArray | None = None) -> RecordScore:
    predicted = simulate_record(model, record, u) if simulated is None else simulated
    error = predicted - measured
    spread = measured - measured.mean(axis=0)
    total = float(np.sum(spread ** 2))
    r_squared = 1.0 - float(np.sum(error ** 2)) / total if total > 0.0 else math.nan
    return RecordScore(record.name, r_squared, float(np.sqrt(np.mean(error ** 2))))


# --- the two problems -----------------------------------------------------------------------
class _Problem:
    """A model written as window equations Σ_j c_j col_j + known = 0, affine in c."""

    inputs = 'wheels'
    linear_passes = 1

    def __init__(self, base: Model[Any]) -> None:
        self.base = base

    def coefficient_names(self, free: Sequence[str]) -> list[str]:
        """Name the linear coefficients that carry the free parameters."""
        return list(free)

    def coefficients(self, values: Mapping[str, float]) -> dict[str, float]:
        """Every coefficient's value for the physical ``values``."""
        return dict(values)

    def physical(self, free: Sequence[str], coefficients: Mapping[str, float]
                 ) -> dict[str, float]:
        """Recover the free physical parameters from their coefficients."""
        return {n: coefficients[n] for n in free}

    def columns(self, data: Sequence[_Data], values: Mapping[str, float]
                ) -> tuple[dict[str, FloatArray], FloatArray, IntArray]:
        """Column per coefficient, the known column and each row's group."""
        raise NotImplementedError

    def group_weights(self) -> FloatArray:
        """Return the initial weight of each row group (their units differ)."""
        raise NotImplementedError


class _DiffDriveProblem(_Problem):
    """``diff_drive`` with a torque or DC-motor actuator: force and yaw-torque rows."""

    def __init__(self, base: Model[Any]) -> None:
        super().__init__(base)
        assert isinstance(base, DiffDrive)
        self.drive: DiffDrive = base
        self.dc = base.actuator_kind == 'dc_motor'
        self.linear_passes = 4 if self.dc else 1
        p = base.params
        r, a = p.wheel_radius, base.half_track
        #: Weights of the (left, right) wheel torques in the force and yaw-torque rows.
        self.force_map, self.torque_map = (1.0 / r, 1.0 / r), (-a / r, a / r)

    def coefficient_names(self, free: Sequence[str]) -> list[str]:
        names = [n for n in free if n not in MOTOR_PAIR]
        return names + (['drive_gain', 'emf_gain'] if MOTOR_PAIR[0] in free else [])

    def coefficients(self, values: Mapping[str, float]) -> dict[str, float]:
        coefficients = {n: values[n] for n in DIFF_DRIVE_PARAMETERS['torque']}
        if self.dc:
            k_t, k_e = values['motor.torque_constant'], values['motor.back_emf_constant']
            resistance = values['motor.armature_resistance']
            coefficients['drive_gain'] = k_t / resistance
            coefficients['emf_gain'] = k_t * k_e / resistance
        return coefficients

    def physical(self, free: Sequence[str], coefficients: Mapping[str, float]
                 ) -> dict[str, float]:
        values = {n: coefficients[n] for n in free if n not in MOTOR_PAIR}
        if MOTOR_PAIR[0] in free:
            k = coefficients['emf_gain'] / coefficients['drive_gain']
            values[MOTOR_PAIR[0]] = values['motor.back_emf_constant'] = k
            values[MOTOR_PAIR[1]] = k / coefficients['drive_gain']
        return values

    def group_weights(self) -> FloatArray:
        return np.array([1.0, 1.0 / self.drive.half_track])

    def columns(self, data: Sequence[_Data], values: Mapping[str, float]
                ) -> tuple[dict[str, FloatArray], FloatArray, IntArray]:
        parts = [self._record_columns(d, values) for d in data]
        names = parts[0][0].keys()
        columns = {n: np.concatenate([c[n][g] for g in (0, 1) for c, _ in parts])
                   for n in names}
        known = np.concatenate([k[g] for g in (0, 1) for _, k in parts])
        groups = np.concatenate([np.full(c['mass'][g].size, g, dtype=np.int64)
                                 for g in (0, 1) for c, _ in parts])
        return columns, known, groups

    def _rows(self, wheel_terms: Sequence[FloatArray]) -> tuple[FloatArray, FloatArray]:
        """Force and yaw-torque rows of per-wheel (left, right) torque integrals."""
        force = sum(k * t for k, t in zip(self.force_map, wheel_terms))
        torque = sum(k * t for k, t in zip(self.torque_map, wheel_terms))
        return np.asarray(force), np.asarray(torque)

    def _record_columns(self, d: _Data, values: Mapping[str, float]
                        ) -> tuple[dict[str, tuple[FloatArray, FloatArray]],
                                   tuple[FloatArray, FloatArray]]:
        p, model = self.drive.params, self.drive
        r, a, b = p.wheel_radius, model.half_track, p.cog_offset
        i0 = model.total_wheel_inertia
        dv, dw = d.change(d.v), d.change(d.w)
        wheel_angle = [d.state_integral(d.wheels[:, i]) for i in range(2)]
        sign = [d.state_integral(np.tanh(d.wheels[:, i] / p.friction_smoothing))
                for i in range(2)]
        rolling = r * p.rolling_resistance * GRAVITY / 2.0
        sign_f, sign_t = self._rows(sign)
        columns = {
            'mass': (dv - b * d.state_integral(d.w ** 2) + rolling * sign_f,
                     b * b * dw + b * d.state_integral(d.v * d.w) + rolling * sign_t),
            'inertia': (np.zeros_like(dw), dw),
            'viscous_friction': self._rows(wheel_angle),
            'coulomb_friction': (sign_f, sign_t),
        }
        known_f = 2.0 * i0 / r ** 2 * dv
        known_t = 2.0 * a * a * i0 / r ** 2 * dw
        if not self.dc:
            drive_f, drive_t = self._rows([d.held_integral(d.u[:, i]) for i in range(2)])
            return columns, (known_f - drive_f, known_t - drive_t)
        drive, emf, damping = self._motor_terms(d, values)
        drive_f, drive_t = self._rows(drive)
        columns['drive_gain'] = (-drive_f, -drive_t)
        columns['emf_gain'] = self._rows(emf)
        damp_f, damp_t = self._rows(damping)
        return columns, (known_f + damp_f, known_t + damp_t)

    def _motor_terms(self, d: _Data, values: Mapping[str, float]
                     ) -> tuple[list[FloatArray], list[FloatArray], list[FloatArray]]:
        """Per-wheel ∫k N V, ∫k N² ω and ∫N² b_m ω (torque = c_d·first - c_e·second - third)."""
        motor = self.drive.params.motor
        n, eta = motor.gear_ratio, motor.gear_efficiency
        k_e = values['motor.back_emf_constant']
        drive, emf, damping = [], [], []
        for i in range(2):
            volts, w = d.u[:-1, i], d.wheels[:, i]

            def gear(speed: FloatArray) -> FloatArray:
                current_sign = volts - k_e * n * speed
                return np.where(current_sign * speed >= 0.0, eta, 1.0 / eta)
            k_start, k_end = gear(w[:-1]), gear(w[1:])
            drive.append(d.integral(n * k_start * volts, n * k_end * volts))
            emf.append(d.integral(n * n * k_start * w[:-1], n * n * k_end * w[1:]))
            damping.append(n * n * motor.viscous_damping * d.state_integral(w))
        return drive, emf, damping


class _FirstOrderProblem(_Problem):
    """``first_order``: one row per window and axis, τ Δy + ∫y - K ∫u = 0."""

    def __init__(self, base: Model[Any], inputs: str) -> None:
        super().__init__(base)
        self.inputs = inputs

    def group_weights(self) -> FloatArray:
        return np.ones(2)

    def columns(self, data: Sequence[_Data], values: Mapping[str, float]
                ) -> tuple[dict[str, FloatArray], FloatArray, IntArray]:
        columns: dict[str, list[FloatArray]] = {n: [] for n in FIRST_ORDER_PARAMETERS}
        known, groups = [], []
        for axis, prefix in enumerate(('linear', 'angular')):
            for d in data:
                y = d.v if axis == 0 else d.w
                zero = np.zeros(d.starts.size)
                for name in FIRST_ORDER_PARAMETERS:
                    own = name.startswith(prefix)
                    columns[name].append(
                        (d.change(y) if name.endswith('time_constant')
                         else -d.held_integral(d.u[:, axis])) if own else zero)
                known.append(d.state_integral(y))
                groups.append(np.full(zero.size, axis, dtype=np.int64))
        return ({n: np.concatenate(c) for n, c in columns.items()}, np.concatenate(known),
                np.concatenate(groups))


# --- least squares --------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Solution:
    coefficients: FloatArray
    covariance: FloatArray
    weights: FloatArray      # per row
    condition_number: float
    r_squared: float
    dof: int


def _solve(a: FloatArray, y: FloatArray, groups: IntArray, group_weights: FloatArray
           ) -> _Solution:
    """Weighted least squares, rows reweighted by the residual RMS of their group."""
    weights = group_weights[groups]
    rows, count = a.shape
    dof = max(rows - count, 1)
    for _ in range(2):
        aw, yw = a * weights[:, None], y * weights
        norms = np.linalg.norm(aw, axis=0)
        norms[norms == 0.0] = 1.0
        scaled, *_ = np.linalg.lstsq(aw / norms, yw, rcond=None)
        residual = yw - (aw / norms) @ scaled
        # A group with (next to) nothing in it, such as the yaw rows of straight-line data,
        # is not magnified: its residual RMS is floored at a part of the whole data's.
        floor = RESIDUAL_FLOOR * math.sqrt(float(np.mean(yw ** 2)))
        for g in np.unique(groups):
            rms = max(math.sqrt(float(np.mean(residual[groups == g] ** 2)) * rows / dof), floor)
            if rms > 0.0:
                weights[groups == g] /= rms
    aw, yw = a * weights[:, None], y * weights
    norms = np.linalg.norm(aw, axis=0)
    norms[norms == 0.0] = 1.0
    scaled, *_ = np.linalg.lstsq(aw / norms, yw, rcond=None)
    residual = yw - (aw / norms) @ scaled
    variance = float(residual @ residual) / dof
    normal_inverse = np.linalg.pinv((aw / norms).T @ (aw / norms))
    singular = np.linalg.svd(aw / norms, compute_uv=False)
    spread = float(np.sum((yw - yw.mean()) ** 2))
    return _Solution(
        coefficients=scaled / norms,
        covariance=variance * normal_inverse / np.outer(norms, norms),
        weights=weights,
        condition_number=float(singular[0] / singular[-1]) if singular[-1] > 0 else math.inf,
        r_squared=1.0 - float(residual @ residual) / spread if spread > 0 else math.nan,
        dof=dof)


@dataclasses.dataclass
class _Stage:
    """State of one identification: what is free, the values, statistics and findings."""

    free: list[str]
    values: dict[str, float]
    covariance: FloatArray
    solution: _Solution | None = None
    reasons: dict[str, str] = dataclasses.field(default_factory=dict)
    warnings: list[str] = dataclasses.field(default_factory=list)


def _linear(problem: _Problem, data: Sequence[_Data], stage: _Stage) -> None:
    """Solve the window equations for the free parameters (repeated for the gear factor)."""
    names = problem.coefficient_names(stage.free)
    for _ in range(problem.linear_passes):
        columns, known, groups = problem.columns(data, stage.values)
        every = problem.coefficients(stage.values)
        y = -known - sum((every[n] * c for n, c in columns.items() if n not in names),
                         np.zeros_like(known))
        a = np.column_stack([columns[n] for n in names])
        solution = _solve(a, y, groups, problem.group_weights())
        coefficients = dict(zip(names, solution.coefficients.tolist()))
        stage.values.update(problem.physical(stage.free, coefficients))
    stage.solution = solution
    jacobian = _map_jacobian(problem, stage.free, names, solution.coefficients)
    stage.covariance = jacobian @ solution.covariance @ jacobian.T


def _map_jacobian(problem: _Problem, free: Sequence[str], names: Sequence[str],
                  coefficients: FloatArray) -> FloatArray:
    """d(free physical parameters)/d(coefficients), by central differences."""
    jacobian = np.zeros((len(free), len(names)))
    for j in range(len(names)):
        step = 1e-6 * max(abs(float(coefficients[j])), 1e-12)
        up, down = coefficients.copy(), coefficients.copy()
        up[j] += step
        down[j] -= step
        hi = problem.physical(free, dict(zip(names, up.tolist())))
        lo = problem.physical(free, dict(zip(names, down.tolist())))
        jacobian[:, j] = [(hi[n] - lo[n]) / (2.0 * step) for n in free]
    return jacobian


def _trial_model(problem: _Problem, values: Mapping[str, float]) -> Model[Any]:
    """Build the base model with the values that are valid (others stay the base's)."""
    params = problem.base.params
    for name, value in values.items():
        try:
            params = _replaced(params, {name: value})
        except ValueError:
            continue
    return type(problem.base)(params)


def _unidentifiable(problem: _Problem, measured: Sequence[_Data], simulated: Sequence[_Data],
                    stage: _Stage) -> dict[str, str]:
    """Free parameters the data do not identify, with the reason (see the module doc)."""
    assert stage.solution is not None
    names = problem.coefficient_names(stage.free)
    weights = stage.solution.weights
    cols_m = problem.columns(measured, stage.values)[0]
    cols_s, known_s, _ = problem.columns(simulated, stage.values)
    base_coefficients = problem.coefficients(_base_values(problem.base, stage.free))
    coefficients = problem.coefficients(stage.values)
    size = {n: float(np.linalg.norm(weights * cols_s[n])) * max(
        abs(coefficients[n]), abs(base_coefficients[n])) for n in names}
    largest = max([float(np.linalg.norm(weights * known_s))] + list(size.values())) or 1.0
    coefficient_reasons: dict[str, str] = {}
    for n in names:
        measured_norm = float(np.linalg.norm(weights * cols_m[n]))
        simulated_norm = float(np.linalg.norm(weights * cols_s[n]))
        scale = max(abs(coefficients[n]), abs(base_coefficients[n]))
        if simulated_norm == 0.0 or (scale > 0.0 and size[n] <= EXCITATION_FLOOR * largest):
            coefficient_reasons[n] = (f'not excited by the data: its term is '
                                      f'{size[n] / largest:.1e} of the largest in the equations')
        elif simulated_norm < SIGNAL_FRACTION_FLOOR * measured_norm:
            coefficient_reasons[n] = ('not excited by the data: its measured term is mostly '
                                      f'noise (the motion explains '
                                      f'{simulated_norm / measured_norm:.0%} of it)')
    coefficient_reasons.update(_collinear(names, [weights * cols_s[n] for n in names],
                                          coefficient_reasons))
    return _physical_reasons(problem, stage.free, coefficient_reasons)


def _undetermined(base: Model[Any], stage: _Stage) -> dict[str, str]:
    """Free parameters whose standard error is too large a part of their value."""
    reasons = {}
    for i, n in enumerate(stage.free):
        scale = max(abs(stage.values[n]), abs(_value(base.params, n)))
        error = math.sqrt(max(float(stage.covariance[i, i]), 0.0))
        if scale > 0.0 and error > UNDETERMINED_RELATIVE_ERROR * scale:
            reasons[n] = (f'undetermined by the data: standard error {error:.3g} against a '
                          f'value of {stage.values[n]:.3g}')
    return reasons


def _out_of_range(base: Model[Any], stage: _Stage) -> dict[str, str]:
    """Free parameters whose estimate the parameter's own range refuses (a linear solution)."""
    reasons = {}
    for n in stage.free:
        try:
            _replaced(base.params, {n: stage.values[n]})
        except ValueError as err:
            reasons[n] = f'the estimate {err}'
    return reasons


def _collinear(names: Sequence[str], columns: Sequence[FloatArray],
               excluded: Mapping[str, str]) -> dict[str, str]:
    """Coefficients in a near-null direction of the column-normalised regressor."""
    kept = [i for i, n in enumerate(names) if n not in excluded]
    if len(kept) < 2:
        return {}
    matrix = np.column_stack([columns[i] / np.linalg.norm(columns[i]) for i in kept])
    _, singular, vt = np.linalg.svd(matrix, full_matrices=False)
    reasons = {}
    for s, direction in zip(singular, vt):
        if s > COLLINEARITY_FLOOR * singular[0]:
            continue
        involved = [names[kept[i]] for i, c in enumerate(direction) if abs(c) > 0.1]
        for n in involved:
            others = ', '.join(m for m in involved if m != n)
            reasons[n] = f'collinear with {others}: the data determine only a combination'
    return reasons


def _physical_reasons(problem: _Problem, free: Sequence[str],
                      coefficient_reasons: Mapping[str, str]) -> dict[str, str]:
    """Reasons per physical parameter (a motor coefficient flags both motor constants)."""
    reasons = {n: coefficient_reasons[n] for n in free if n in coefficient_reasons}
    motor = [coefficient_reasons[c] for c in ('drive_gain', 'emf_gain')
             if c in coefficient_reasons]
    if motor:
        names = {'drive_gain': 'K/R', 'emf_gain': 'K²/R'}
        which = [names[c] for c in ('drive_gain', 'emf_gain') if c in coefficient_reasons]
        for n in MOTOR_PAIR:
            reasons[n] = f'{" and ".join(which)}: {motor[0]}'
    return reasons


def _base_values(base: Model[Any], names: Sequence[str]) -> dict[str, float]:
    """Return the base's values of ``names`` and of every parameter the equations use."""
    if isinstance(base, FirstOrder):
        every = list(FIRST_ORDER_PARAMETERS)
    elif base.actuator_kind == 'dc_motor':
        every = [*DIFF_DRIVE_PARAMETERS['dc_motor'], 'motor.back_emf_constant']
    else:
        every = list(DIFF_DRIVE_PARAMETERS['torque'])
    return {n: _value(base.params, n) for n in dict.fromkeys([*every, *names])}


def _segments(records: Sequence[Record], inputs: Sequence[FloatArray],
              measured: Sequence[FloatArray], duration: float
              ) -> list[tuple[Record, FloatArray, FloatArray]]:
    """
    Pieces of the records for the refinement, at most ``duration`` [s] in all.

    Records are cut into pieces of ``REFINE_PIECE`` [s], of which evenly spaced ones are kept;
    each piece is simulated from its own first measured state.
    """
    pieces = []
    for record, u, m in zip(records, inputs, measured):
        starts, ends = _windows(record.t, REFINE_PIECE)
        for first, last in zip(starts.tolist(), ends.tolist()):
            cut = slice(first, last + 1)
            pieces.append((Record(record.t[cut], record.u[cut], m[cut], name=record.name),
                           u[cut], m[cut]))
    total = sum(float(p[0].t[-1] - p[0].t[0]) for p in pieces)
    if total <= duration:
        return pieces
    keep = max(1, int(len(pieces) * duration / total))
    return [pieces[i] for i in np.linspace(0, len(pieces) - 1, keep).round().astype(int)]


def _inflation(residuals: Sequence[FloatArray]) -> float:
    """
    Variance inflation (1 + ρ)/(1 - ρ) of serially correlated residuals (lag-1 correlation ρ).

    Simulated-velocity residuals are far from independent; without this factor their
    standard errors would be several times too small.
    """
    products = sum(float(np.sum(r[1:] * r[:-1])) for r in residuals)
    squares = sum(float(np.sum(r * r)) for r in residuals)
    rho = min(max(products / squares, 0.0), 0.99) if squares > 0.0 else 0.0
    return (1.0 + rho) / (1.0 - rho)


def _refine(problem: _Problem, records: Sequence[Record], inputs: Sequence[FloatArray],
            measured: Sequence[FloatArray], stage: _Stage, max_step: float,
            duration: float) -> None:
    """Least squares on the simulated wheel-speed error, from the current values."""
    params = problem.base.params
    pieces = _segments(records, inputs, measured, duration)
    scale = np.array([abs(stage.values[n]) or abs(_value(params, n)) or 1.0
                      for n in stage.free])
    lower = np.array([_lower_bound(params, n) for n in stage.free]) / scale
    lower = np.where(lower > 0.0, lower + 1e-9, lower)
    start = np.maximum(np.array([stage.values[n] for n in stage.free]) / scale, lower + 1e-6)

    def errors(z: FloatArray) -> list[FloatArray]:
        values = {**stage.values, **dict(zip(stage.free, (z * scale).tolist()))}
        model = type(problem.base)(_replaced(params, values))
        return [simulate_record(model, r, u, max_step) - m for r, u, m in pieces]

    result = optimize.least_squares(lambda z: np.concatenate([e.ravel() for e in errors(z)]),
                                    start, bounds=(lower, np.inf), diff_step=1e-5,
                                    ftol=1e-6, xtol=1e-6, gtol=1e-6,
                                    max_nfev=30 * (len(start) + 1))
    stage.values.update(dict(zip(stage.free, (result.x * scale).tolist())))
    dof = max(result.fun.size - len(start), 1)
    final = errors(result.x)
    variance = 2.0 * float(result.cost) / dof * _inflation(
        [e[:, i] for e in final for i in range(e.shape[1])])
    covariance = variance * np.linalg.pinv(result.jac.T @ result.jac)
    stage.covariance = covariance * np.outer(scale, scale)
    if not result.success:
        stage.warnings.append(f'refinement stopped: {result.message}')


# --- DC motors from the driver's readings ----------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Drive:
    """One record's driver readings, at their own times, with what the regressions need."""

    t: FloatArray             # (M,) [s]
    volts: FloatArray         # (M, 2) applied at t, clipped at the supply [V]
    wheels: FloatArray        # (M, 2) measured wheel speeds interpolated to t [rad/s]
    inside: npt.NDArray[np.bool_]   # (M,) within the record's sample times
    trusted: npt.NDArray[np.bool_]  # (M, 2) the speed's sign is trusted (SPEED_SIGN_FLOOR)
    effort: FloatArray | None
    current: FloatArray | None


def _drive(base: Model[Any], record: Record, wheels: FloatArray) -> _Drive:
    t, u = record.drive_samples()
    low, high = base.input_limits()
    speeds = np.column_stack([np.interp(t, record.t, wheels[:, i]) for i in range(2)])
    floor = SPEED_SIGN_FLOOR * float(np.max(np.abs(wheels)))
    return _Drive(t, np.asarray(np.clip(u, low, high)), speeds,
                  (t >= record.t[0]) & (t <= record.t[-1]), np.abs(speeds) > floor,
                  record.effort, record.current)


def _gear_factors(base: Model[Any], force: FloatArray, wheels: FloatArray,
                  trusted: npt.NDArray[np.bool_]) -> FloatArray:
    """η where the motor drives the wheel (N K i ω >= 0, or ω untrusted), 1/η back-driven."""
    eta = base.params.motor.gear_efficiency
    return np.asarray(np.where((force * wheels >= 0.0) | ~trusted, eta, 1.0 / eta))


def _motor_forces(base: Model[Any], drive: _Drive, torque_constant: float) -> FloatArray:
    """N K_t i per sample [N·m], before the gear: from the efforts, else from the currents."""
    motor = base.params.motor
    n = motor.gear_ratio
    if drive.effort is None:
        assert drive.current is not None
        return np.asarray(n * torque_constant * drive.current)
    geared = drive.effort + n * n * motor.viscous_damping * drive.wheels
    return np.asarray(geared / _gear_factors(base, geared, drive.wheels, drive.trusted))


def _motor_stage(base: Model[Any], drives: Sequence[_Drive], route: str
                 ) -> tuple[dict[str, float], FloatArray, _Solution, int]:
    """
    K (= K_t = K_e) and R from the driver's samples, each one equation (quasi-static current).

    ``'current'``: V = R i + K N ω. ``'effort'``: N K i = (τ + N² b_m ω)/k = (N K/R) V -
    (N² K²/R) ω, k the gear factor. Returns the values, their covariance (inflated for the
    residuals' serial correlation), the solution and the number of equations.
    """
    n = base.params.motor.gear_ratio
    blocks = []
    for d in drives:
        force = None if route == 'current' else _motor_forces(base, d, 1.0)
        for i in range(2):
            if route == 'current':
                assert d.current is not None
                use = d.inside
                blocks.append((np.column_stack([d.current[:, i], n * d.wheels[:, i]])[use],
                               d.volts[use, i]))
            else:
                assert force is not None
                use = d.inside & d.trusted[:, i]
                blocks.append((np.column_stack([d.volts[:, i], -d.wheels[:, i]])[use],
                               force[use, i]))
    a = np.vstack([b[0] for b in blocks])
    y = np.concatenate([b[1] for b in blocks])
    solution = _solve(a, y, np.zeros(y.size, dtype=np.int64), np.ones(1))
    first, second = solution.coefficients.tolist()
    if route == 'current':
        values = {MOTOR_PAIR[0]: second, MOTOR_PAIR[1]: first}
        jacobian = np.array([[0.0, 1.0], [1.0, 0.0]])
    else:  # first = N K / R, second = N² K² / R
        values = {MOTOR_PAIR[0]: second / (n * first), MOTOR_PAIR[1]: second / first ** 2}
        jacobian = np.array([[-second / (n * first ** 2), 1.0 / (n * first)],
                             [-2.0 * second / first ** 3, 1.0 / first ** 2]])
    inflation = _inflation([yb - ab @ solution.coefficients for ab, yb in blocks])
    covariance = jacobian @ solution.covariance @ jacobian.T * inflation
    return values, covariance, solution, int(y.size)


def _interval_means(times: FloatArray, values: FloatArray, t: FloatArray) -> FloatArray:
    """
    Mean of the piecewise-linear interpolant of ``values`` (at ``times``) over each [t_k, t_k+1].

    Constant beyond the first and last time; the last row is the value at t[-1].
    """
    cumulative = np.concatenate(([0.0], np.cumsum(0.5 * np.diff(times) * (values[1:]
                                                                          + values[:-1]))))
    at_t = np.interp(t, times, values)
    j = np.clip(np.searchsorted(times, t, side='right') - 1, 0, times.size - 1)
    integral = cumulative[j] + (t - times[j]) * 0.5 * (values[j] + at_t)
    means = np.empty(t.size)
    means[:-1] = np.diff(integral) / np.diff(t)
    means[-1] = at_t[-1]
    return means


def _measured_torques(base: Model[Any], record: Record, drive: _Drive, wheels: FloatArray,
                      motor: Mapping[str, float]) -> FloatArray:
    """
    Mean wheel torque over each sample interval [N·m], from the driver's readings.

    N K i = (N K/R) V + s with s = -(N² K²/R) ω smooth: s is interpolated between the
    readings and the held voltage's mean added, so that an input changing between readings
    (the current and torque jump with it) is counted from when it acts.
    """
    params = base.params.motor
    n, damping = params.gear_ratio, params.gear_ratio ** 2 * params.viscous_damping
    torque_constant = motor[MOTOR_PAIR[0]]
    drive_gain = n * torque_constant / motor[MOTOR_PAIR[1]]
    smooth = _motor_forces(base, drive, torque_constant) - drive_gain * drive.volts
    volts = _model_inputs(base, record, 'wheels')
    mean_wheels = np.vstack([0.5 * (wheels[1:] + wheels[:-1]), wheels[-1:]])
    force = drive_gain * volts + np.column_stack(
        [_interval_means(drive.t, smooth[:, i], record.t) for i in range(2)])
    trusted = np.abs(mean_wheels) > SPEED_SIGN_FLOOR * float(np.max(np.abs(wheels)))
    return np.asarray(_gear_factors(base, force, mean_wheels, trusted) * force
                      - damping * mean_wheels)


def _torque_record(record: Record, drive: _Drive, torques: FloatArray, wheels: FloatArray
                   ) -> Record:
    """Return the record driven by the measured ``torques``, where the readings cover it."""
    first = int(np.searchsorted(record.t, drive.t[0]))
    last = int(np.searchsorted(record.t, drive.t[-1], side='right'))
    if last - first < 3:
        raise ValueError(f'record {record.name!r}: its driver readings ({drive.t[0]:.3f} to '
                         f'{drive.t[-1]:.3f} s) cover fewer than 3 samples')
    cut = slice(first, last)
    return Record(record.t[cut], torques[cut], wheels[cut], name=record.name)


def _torque_twin(base: DiffDrive) -> DiffDrive:
    """Return the robot driven by ideal torques at the wheels (same wheel inertia, no limit)."""
    p = base.params
    torque = dataclasses.replace(p.torque, reflected_inertia=base.actuator.reflected_inertia,
                                 effort_limit=math.inf)
    return DiffDrive(dataclasses.replace(p, actuator='torque', torque=torque))


def _drive_route(records: Sequence[Record]) -> str:
    """Return 'current' when every record has currents, 'effort' when every one has efforts."""
    if all(r.current is not None for r in records):
        return 'current'
    return 'effort' if all(r.effort is not None for r in records) else 'inputs'


def _fit_from_drive(base: DiffDrive, records: Sequence[Record], free: list[str], route: str,
                    refine: bool, window: float, measurement: str, max_step: float,
                    refine_duration: float) -> Fit:
    """DC robot: the motor from the driver's readings, then the mechanics driven by them."""
    wheels = [_measured_wheels(base, r, measurement) for r in records]
    drives = [_drive(base, r, w) for r, w in zip(records, wheels)]
    values, covariance, solution, count = _motor_stage(base, drives, route)
    mechanical = [n for n in free if n not in MOTOR_PAIR]
    estimates: dict[str, Estimate] = {}
    warnings: list[str] = []
    quantile = float(stats.t.ppf(0.5 + CONFIDENCE / 2.0, solution.dof))
    for i, name in enumerate(MOTOR_PAIR):
        if name in free:
            estimates[name], warning = _motor_estimate(base, name, values[name],
                                                       float(covariance[i, i]), quantile)
            warnings += [warning] if warning else []
    motor = {n: _value(base.params, n) for n in MOTOR_PAIR}
    motor.update({n: e.value for n, e in estimates.items() if e.value is not None})
    torques = [_torque_record(r, d, _measured_torques(base, r, d, w, motor), w)
               for r, d, w in zip(records, drives, wheels)]
    mechanics = _identify(_DiffDriveProblem(_torque_twin(base)), torques, mechanical, refine,
                          window, 'wheel_speeds', max_step, refine_duration) \
        if mechanical else None
    if mechanics is not None:
        estimates.update(mechanics.estimates)
        warnings += mechanics.warnings
    fitted = [n for n in free if estimates[n].identified]
    source = 'current' if route == 'current' else 'effort'
    equation = 'V = R i + K N ω' if route == 'current' else 'N K i = (N K/R) V - (N² K²/R) ω'
    driving = 'efforts' if all(r.effort is not None for r in records) else 'currents'
    summary = (f'motor from {count} {source} readings ({equation}, r² '
               f'{solution.r_squared:.6f}, condition number {solution.condition_number:.3g}); '
               f'mechanics driven by the measured {driving}')
    result = Fit(base, {n: estimates[n] for n in free},
                 tuple(n for n in _numeric_names(base.params) if n not in fitted),
                 mechanics.condition_number if mechanics else solution.condition_number,
                 mechanics.integral_r_squared if mechanics else solution.r_squared,
                 (), (), mechanics.refined if mechanics else False, 'wheels', route, summary)
    model = result.model()
    scores = tuple(_score(model, r, _model_inputs(base, r, 'wheels'), w)
                   for r, w in zip(records, wheels))
    warnings += [f'record {s.name!r}: simulated-velocity r² = {s.r_squared:.3f} on its '
                 'inputs: the identified robot does not reproduce it' for s in scores
                 if s.r_squared < POOR_FIT_R_SQUARED]
    return dataclasses.replace(result, scores=scores, warnings=tuple(warnings))


def _motor_estimate(base: Model[Any], name: str, value: float, variance: float,
                    quantile: float) -> tuple[Estimate, str]:
    """Return the estimate of a motor constant (or why there is none) and a warning, or ''."""
    unit = _unit(base.params, name)
    error = math.sqrt(max(variance, 0.0))
    reason = ''
    if not (math.isfinite(value) and value > 0.0):
        reason = f'out of range: the readings give {value:.3g} {unit}, must be > 0'
    elif error > UNDETERMINED_RELATIVE_ERROR * value:
        reason = (f'undetermined by the data: standard error {error:.3g} against a value of '
                  f'{value:.3g}')
    if reason:
        return Estimate(name, None, None, None, unit, reason), \
            f'{name}: not identifiable, {reason}'
    warning = (f'{name}: weakly excited, standard error {error:.3g} {unit} is '
               f'{error / value:.0%} of the value' if error > WEAK_RELATIVE_ERROR * value else '')
    return Estimate(name, value, error, (value - quantile * error, value + quantile * error),
                    unit), warning


# --- the public fits ------------------------------------------------------------------------
def fit(base_model: Model[Any], records: Sequence[Record],
        fit: Sequence[str] = ('mass', 'inertia', 'viscous_friction', 'coulomb_friction'),
        window: float = 0.25, refine: bool = True, measurement: str = 'wheel_speeds',
        max_step: float = 0.01, refine_duration: float = 60.0, use_drive: bool = True) -> Fit:
    """
    Identify the ``fit`` parameters of a ``diff_drive`` from ``records``.

    ``base_model`` gives the actuator and every parameter not fitted (geometry, wheel
    inertia, cog_offset, smoothing; for DC motors the gear, efficiency and rotor damping).
    ``fit`` names any of :data:`DIFF_DRIVE_PARAMETERS` for the actuator
    (``motor.torque_constant`` and ``motor.armature_resistance`` together; K_e is set to the
    fitted K_t). ``window`` [s]: length of the integral-form windows. ``refine``: refine the
    linear solution on the simulated wheel speeds (K and R enter nonlinearly, and the Coulomb
    term of noisy speeds near zero biases the linear solution by several per cent), on at
    most ``refine_duration`` [s] of the records, cut into 5 s pieces. ``measurement``: the
    records' ``wheel_speeds`` or their ``twist``. ``max_step`` [s]: the longest RK4 step of
    the simulations.

    DC motors whose records all carry the driver's readings (``use_drive``; ``Fit.route``):
    with currents, K (= K_e = K_t) and R from V = R i + K N ω per reading, which needs no gear
    efficiency; with efforts only, from (τ + N² b_m ω)/k = (N K/R) V - (N² K²/R) ω, k = η
    driving, 1/η back-driven (given). Both are linear and well conditioned, where voltages and
    speeds alone tell β from the motor's damping N² K²/R only through η. The mechanical
    parameters are then fitted as for a torque-driven robot, driven by the measured torques
    (the efforts, else N K i through the gear), so their refinement cannot move K and R.
    Without readings, or with ``use_drive=False``, the fit uses the voltages and speeds.
    """
    if not isinstance(base_model, DiffDrive):
        raise ValueError(f'fit: base_model is {base_model.kind!r}; fit identifies diff_drive '
                         '(use fit_first_order for first_order)')
    free = _check_names(fit, DIFF_DRIVE_PARAMETERS[base_model.actuator_kind],
                        f'diff_drive with actuator {base_model.actuator_kind}')
    if (MOTOR_PAIR[0] in free) != (MOTOR_PAIR[1] in free):
        raise ValueError(f'fit = {list(fit)!r}: {MOTOR_PAIR[0]} and {MOTOR_PAIR[1]} are fitted '
                         'together (the data determine K/R and K²/R)')
    route = _drive_route(records) if base_model.actuator_kind == 'dc_motor' else 'inputs'
    if use_drive and route != 'inputs':
        return _fit_from_drive(base_model, records, free, route, refine, window, measurement,
                               max_step, refine_duration)
    result = _identify(_DiffDriveProblem(base_model), records, free, refine, window,
                       measurement, max_step, refine_duration)
    partial = [r.name for r in records if r.has_drive] if use_drive and route == 'inputs' \
        and base_model.actuator_kind == 'dc_motor' else []
    if partial:
        return dataclasses.replace(result, warnings=(*result.warnings, (
            f'records {", ".join(map(repr, partial))} carry efforts or currents but the '
            'others do not: fitted from the inputs and speeds alone')))
    return result


def fit_first_order(base_model: Model[Any], records: Sequence[Record],
                    fit: Sequence[str] = FIRST_ORDER_PARAMETERS, inputs: str = 'commands',
                    window: float = 0.25, refine: bool = True,
                    measurement: str = 'wheel_speeds', max_step: float = 0.005,
                    refine_duration: float = 60.0) -> Fit:
    """
    Identify time constant and gain per axis of a ``first_order`` model from step responses.

    ``inputs``: the records' ``u`` are the model's commands (``'commands'``) or wheel inputs
    (left, right) mapped to ((u_r + u_l)/2, (u_r - u_l)/2) (``'wheels'``, e.g. DC-motor
    voltages, as :func:`models.first_order.from_dc_drive` defines the commands). The body
    velocities come from the wheel speeds through the base's kinematics (or the ``twist``).
    ``refine``: refine on the simulated wheel speeds, which removes the trapezoid rule's bias
    of τ, about (Δt/τ)²/12 for samples Δt apart. Other arguments as for :func:`fit`.
    """
    if not isinstance(base_model, FirstOrder):
        raise ValueError(f'fit_first_order: base_model is {base_model.kind!r}, not first_order')
    if inputs not in FIRST_ORDER_INPUTS:
        raise ValueError(f'inputs = {inputs!r}: must be one of {", ".join(FIRST_ORDER_INPUTS)}')
    free = _check_names(fit, FIRST_ORDER_PARAMETERS, 'first_order')
    return _identify(_FirstOrderProblem(base_model, inputs), records, free, refine, window,
                     measurement, max_step, refine_duration)


def _check_names(names: Sequence[str], valid: Sequence[str], what: str) -> list[str]:
    if isinstance(names, str):
        names = [names]
    unknown = [n for n in names if n not in valid]
    if unknown or not names:
        raise ValueError(f'fit = {list(names)!r}: {", ".join(unknown) or "nothing"} cannot be '
                         f'fitted for {what}; valid: {", ".join(valid)}')
    return list(dict.fromkeys(names))


def _identify(problem: _Problem, records: Sequence[Record], free: list[str], refine: bool,
              window: float, measurement: str, max_step: float, refine_duration: float
              ) -> Fit:
    if not records:
        raise ValueError('records: need at least one record')
    if not (window > 0.0 and math.isfinite(window)):
        raise ValueError(f'window = {window!r}: must be a finite number > 0 [s]')
    if not (max_step > 0.0 and math.isfinite(max_step)):
        raise ValueError(f'max_step = {max_step!r}: must be a finite number > 0 [s]')
    base = problem.base
    data = [_prepare(base, r, problem.inputs, measurement, window) for r in records]
    inputs = [d.u for d in data]
    stage = _Stage(list(free), _base_values(base, free), np.zeros((0, 0)))
    refined = False
    while stage.free:
        _linear(problem, data, stage)
        trial = _trial_model(problem, stage.values)
        simulated = [d.with_wheels(base, simulate_record(trial, r, d.u, max_step))
                     for d, r in zip(data, records)]
        reasons = _unidentifiable(problem, data, simulated, stage)
        if not reasons:
            refined = refine
            if refine:
                _refine(problem, records, inputs, [d.wheels for d in data], stage, max_step,
                        refine_duration)
            reasons = {**_undetermined(base, stage), **_out_of_range(base, stage)}
            if not reasons:
                break
        stage.reasons.update(reasons)
        stage.free = [n for n in stage.free if n not in reasons]
        stage.values = {**stage.values, **_base_values(base, list(reasons))}
    return _report(problem, records, data, stage, free, refined, max_step)


def _report(problem: _Problem, records: Sequence[Record], data: Sequence[_Data],
            stage: _Stage, requested: Sequence[str], refined: bool, max_step: float) -> Fit:
    base = problem.base
    dof = stage.solution.dof if stage.solution is not None else 1
    quantile = float(stats.t.ppf(0.5 + CONFIDENCE / 2.0, dof))
    estimates, warnings = {}, list(stage.warnings)
    for name in requested:
        unit = _unit(base.params, name)
        if name in stage.reasons:
            estimates[name] = Estimate(name, None, None, None, unit, stage.reasons[name])
            warnings.append(f'{name}: not identifiable, {stage.reasons[name]}')
            continue
        i = stage.free.index(name)
        value = stage.values[name]
        error = math.sqrt(max(float(stage.covariance[i, i]), 0.0))
        estimates[name] = Estimate(name, value, error,
                                   (value - quantile * error, value + quantile * error), unit)
        if error > WEAK_RELATIVE_ERROR * abs(value):
            warnings.append(f'{name}: weakly excited, standard error {error:.3g} {unit} is '
                            f'{error / abs(value) if value else math.inf:.0%} of the value')
    result = Fit(base, estimates, tuple(n for n in _numeric_names(base.params)
                                        if n not in stage.free),
                 stage.solution.condition_number if stage.solution else math.nan,
                 stage.solution.r_squared if stage.solution else math.nan, (), (),
                 refined, problem.inputs)
    model = result.model()
    scores = tuple(_score(model, r, d.u, d.wheels, simulate_record(model, r, d.u, max_step))
                   for r, d in zip(records, data))
    warnings += [f'record {s.name!r}: simulated-velocity r² = {s.r_squared:.3f}: the model '
                 'does not reproduce it' for s in scores if s.r_squared < POOR_FIT_R_SQUARED]
    return dataclasses.replace(result, scores=scores, warnings=tuple(warnings))
