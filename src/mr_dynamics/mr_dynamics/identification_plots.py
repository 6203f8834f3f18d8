# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Figures of an identification, as WPILib SysId shows them: PNGs drawn with matplotlib's Agg.

:func:`acceleration_figure`: measured vs predicted body accelerations, each the mean over one
window of a record (the integral domain of the fit, divided by the window's length: the
measured one is the velocity change over the window, the predicted one the identified model's
acceleration at the measured states and inputs, averaged by the trapezoid rule), with the
y = x line. :func:`speeds_figure`: measured and simulated wheel speeds of one record against
time (the velocity domain). :func:`path_figure`: the x–y path of a held-out record, measured
(odometry or ground truth) and predicted (the simulated body velocities integrated from the
measured start pose). :func:`fit_figures` and :func:`validation_figures` write them.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
import re
from typing import Any, Sequence

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

from . import identification
from .identification import Fit, Record, RecordScore
from .models.base import FloatArray, Model
from .plots import DPI, FIGURE_SIZE, finish_path_axes, TIME_LABEL

AXES = (('linear', 'm/s²'), ('angular', 'rad/s²'))


@dataclasses.dataclass(frozen=True)
class Path2D:
    """A planar path: sample times [s], positions x, y [m] and headings [rad]."""

    t: FloatArray
    x: FloatArray
    y: FloatArray
    yaw: FloatArray


def model_inputs(model: Model[Any], inputs: str, u: FloatArray) -> FloatArray:
    """Return a record's inputs ``u`` as ``model`` takes them (before its input limits)."""
    return identification.commands_of(model, u, inputs)


def body_velocities(model: Model[Any], wheel_speeds: FloatArray) -> FloatArray:
    """Body (v [m/s], ω [rad/s]) per sample from wheel speeds, by the model's kinematics."""
    twists = [model.forward_kinematics(w) for w in wheel_speeds]
    return np.array([[t[0], t[2]] for t in twists])


def measured_wheel_speeds(model: Model[Any], record: Record, measurement: str) -> FloatArray:
    """Return the record's wheel speeds, or its twist's (``measurement='twist'``) [rad/s]."""
    if measurement != 'twist':
        return record.wheel_speeds
    if record.twist is None:
        raise ValueError(f"measurement = 'twist': record {record.name!r} has no twist")
    if not hasattr(model, 'inverse_kinematics'):
        raise ValueError(f'{model.kind}: wheel speeds from a twist need two-wheel kinematics')
    return np.array([model.inverse_kinematics((v, 0.0, w)) for v, w in record.twist])


def window_accelerations(result: Fit, record: Record, window: float, measurement: str
                         ) -> tuple[FloatArray, FloatArray]:
    """
    (measured, predicted) mean body accelerations (N windows × 2: v̇, ω̇) over ``window`` [s].

    Windows are consecutive pieces of the record of about ``window`` seconds (a shorter tail
    is left out).
    """
    model = result.model()
    twist = body_velocities(model, measured_wheel_speeds(model, record, measurement))
    u = np.clip(model_inputs(model, result.inputs, record.u), *model.input_limits())

    def rate(k: int, held: int) -> tuple[float, float]:
        x = model.moving_state((twist[k, 0], 0.0, twist[k, 1]), u[held])
        a = model.twist_rate(x, u[held])
        return a[0], a[2]
    steps = np.diff(record.t)
    per_interval = np.array([0.5 * dt * (np.array(rate(k, k)) + np.array(rate(k + 1, k)))
                             for k, dt in enumerate(steps)])
    cumulative = np.vstack([np.zeros(2), np.cumsum(per_interval, axis=0)])
    count = int(np.floor((record.t[-1] - record.t[0]) / window))
    bounds = np.unique(np.searchsorted(record.t, record.t[0] + window * np.arange(count + 1)
                                       - 1e-9 * window))
    starts, stops = bounds[:-1], bounds[1:]
    spans = (record.t[stops] - record.t[starts])[:, None]
    measured = (twist[stops] - twist[starts]) / spans
    predicted = (cumulative[stops] - cumulative[starts]) / spans
    return measured, predicted


def r_squared(measured: FloatArray, predicted: FloatArray) -> float:
    """Coefficient of determination of ``predicted`` for ``measured`` (NaN without spread)."""
    spread = float(np.sum((measured - measured.mean()) ** 2))
    error = float(np.sum((predicted - measured) ** 2))
    return 1.0 - error / spread if spread > 0.0 else float('nan')


def _figure(title: str, rows: int = 1, columns: int = 1) -> tuple[Figure, list[Axes]]:
    figure = Figure(figsize=FIGURE_SIZE, dpi=DPI, layout='constrained')
    FigureCanvasAgg(figure)
    axes = list(np.ravel(figure.subplots(rows, columns, squeeze=False)))
    figure.suptitle(title)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return figure, axes


def acceleration_figure(result: Fit, records: Sequence[Record], window: float,
                        measurement: str = 'wheel_speeds') -> Figure:
    """Measured vs predicted window-mean accelerations, linear and angular, per record."""
    pairs = [window_accelerations(result, r, window, measurement) for r in records]
    if not any(m.size for m, _ in pairs):
        raise ValueError(f'window = {window!r}: longer than every record [s]')
    figure, axes = _figure(f'measured vs predicted acceleration ({window:g} s windows; '
                           f'integral-domain r² = {result.integral_r_squared:.4f})', 1, 2)
    for axis, (ax, (name, unit)) in enumerate(zip(axes, AXES)):
        measured = np.concatenate([m[:, axis] for m, _ in pairs])
        predicted = np.concatenate([p[:, axis] for _, p in pairs])
        for record, (m, p) in zip(records, pairs):
            ax.plot(m[:, axis], p[:, axis], '.', markersize=4, label=record.name)
        limits = [float(min(measured.min(), predicted.min())),
                  float(max(measured.max(), predicted.max()))]
        ax.plot(limits, limits, 'k-', linewidth=0.8, label='y = x')
        ax.set_title(f'{name}: r² = {r_squared(measured, predicted):.4f}', fontsize='medium')
        ax.set_xlabel(f'measured {name} acceleration [{unit}]')
        ax.set_ylabel(f'predicted {name} acceleration [{unit}]')
    axes[0].legend(loc='best', fontsize='x-small')
    return figure


def speeds_figure(title: str, record: Record, measured: FloatArray, simulated: FloatArray,
                  joints: Sequence[str], score: RecordScore) -> Figure:
    """Measured and simulated wheel speeds of ``record`` against time; r² and RMSE in the title."""
    figure, (ax,) = _figure(f'{title}: simulated-velocity r² = {score.r_squared:.4f}, '
                            f'RMSE = {score.rmse:.3g} rad/s')
    t = record.t - record.t[0]
    for i, joint in enumerate(joints):
        line, = ax.plot(t, measured[:, i], label=f'{joint} measured')
        ax.plot(t, simulated[:, i], '--', color=line.get_color(), label=f'{joint} simulated')
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel('wheel speed [rad/s]')
    ax.legend(loc='best', fontsize='small')
    return figure


def integrate_path(model: Model[Any], t: FloatArray, wheel_speeds: FloatArray,
                   start: tuple[float, float, float]) -> Path2D:
    """Path of the body velocities of ``wheel_speeds`` from the pose ``start`` (trapezoid)."""
    twist = body_velocities(model, wheel_speeds)
    dt = np.diff(t)
    yaw = start[2] + np.concatenate(([0.0], np.cumsum(0.5 * dt * (twist[1:, 1]
                                                                  + twist[:-1, 1]))))
    vx, vy = twist[:, 0] * np.cos(yaw), twist[:, 0] * np.sin(yaw)
    x = start[0] + np.concatenate(([0.0], np.cumsum(0.5 * dt * (vx[1:] + vx[:-1]))))
    y = start[1] + np.concatenate(([0.0], np.cumsum(0.5 * dt * (vy[1:] + vy[:-1]))))
    return Path2D(t, x, y, yaw)


def path_figure(title: str, measured: Path2D, predicted: Path2D, source: str,
                score: RecordScore) -> Figure:
    """x–y paths, measured (``source``) and predicted, equal axes; errors in the title."""
    end_error = float(np.hypot(measured.x[-1] - predicted.x[-1],
                               measured.y[-1] - predicted.y[-1]))
    figure, (ax,) = _figure(f'{title}: x–y path, end-point error {end_error:.3f} m')
    ax.set_title(f'wheel speeds: simulated-velocity r² = {score.r_squared:.4f}, '
                 f'RMSE = {score.rmse:.3g} rad/s', fontsize='medium')
    ax.plot(measured.x, measured.y, label=f'measured ({source})')
    ax.plot(predicted.x, predicted.y, '--', label='predicted (identified model)')
    ax.plot(measured.x[:1], measured.y[:1], 'k^', label='start')
    finish_path_axes(ax)
    return figure


def file_stem(name: str) -> str:
    """Return a record name made safe for a file name."""
    return re.sub(r'[^A-Za-z0-9._-]+', '_', name).strip('_') or 'record'


def _save(figure: Figure, path: Path) -> Path:
    figure.savefig(path, dpi=DPI)
    return path


def fit_figures(result: Fit, records: Sequence[Record], joints: Sequence[str],
                out_dir: Path, window: float, measurement: str = 'wheel_speeds') -> list[Path]:
    """
    Write ``fit-acceleration.png`` and ``fit-<record>.png`` per record (800 x 500 px).

    ``records`` in the order of ``result.scores``.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [_save(acceleration_figure(result, records, window, measurement),
                     out_dir / 'fit-acceleration.png')]
    for record, score in zip(records, result.scores):
        measured = measured_wheel_speeds(result.base, record, measurement)
        figure = speeds_figure(f'fit, {record.name}', record, measured, result.predict(record),
                               joints, score)
        written.append(_save(figure, out_dir / f'fit-{file_stem(record.name)}.png'))
    return written


def validation_figures(result: Fit, record: Record, score: RecordScore, joints: Sequence[str],
                       out_dir: Path, measured_path: Path2D | None = None, source: str = '',
                       measurement: str = 'wheel_speeds') -> list[Path]:
    """
    Write ``validate-<record>-speeds.png`` and, with a measured path, ``...-path.png``.

    The predicted path starts at the measured path's first pose.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = file_stem(record.name)
    simulated = result.predict(record)
    measured = measured_wheel_speeds(result.base, record, measurement)
    written = [_save(speeds_figure(f'held out, {record.name}', record, measured, simulated,
                                   joints, score), out_dir / f'validate-{stem}-speeds.png')]
    if measured_path is not None:
        start = (float(measured_path.x[0]), float(measured_path.y[0]),
                 float(measured_path.yaw[0]))
        predicted = integrate_path(result.model(), record.t, simulated, start)
        figure = path_figure(f'held out, {record.name}', measured_path, predicted, source,
                             score)
        written.append(_save(figure, out_dir / f'validate-{stem}-path.png'))
    return written
