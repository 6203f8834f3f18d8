# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Figures of a recorded run, read from a rosbag2 bag: PNG files drawn with matplotlib's Agg; no ROS.

The topics of one robot are found by their suffix and type in its namespace (any
``.../ground_truth`` of type ``nav_msgs/msg/Odometry``, ``.../robot_state`` of type
``mr_dynamics_msgs/msg/RobotState``, ...; see :data:`TOPICS`). Time is sim time in seconds from
the run's first sample: header stamps where a message has one; a message without a stamp
(``geometry_msgs/Twist``) sits at its receive time shifted by the median receive-minus-stamp
offset of the stamped topics, which is about zero in a bag recorded on sim time and maps wall
time onto sim time in one that was not.

:func:`load_run` reads a bag, :func:`make_figure` draws one figure of :data:`FIGURES`,
:func:`render` writes them all and says which it skipped for want of data.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

from . import bags

ODOMETRY = 'nav_msgs/msg/Odometry'
TWIST = 'geometry_msgs/msg/Twist'
TWIST_STAMPED = 'geometry_msgs/msg/TwistStamped'
JOINT_STATE = 'sensor_msgs/msg/JointState'
ROBOT_STATE = 'mr_dynamics_msgs/msg/RobotState'

#: Topic suffix -> the message types it is read as.
TOPICS: dict[str, tuple[str, ...]] = {
    'ground_truth': (ODOMETRY,),
    'odom': (ODOMETRY,),
    'robot_state': (ROBOT_STATE,),
    'joint_states': (JOINT_STATE,),
    'cmd_vel': (TWIST, TWIST_STAMPED),
    'cmd_vel_out': (TWIST_STAMPED,),
}
#: Suffixes whose presence makes a namespace a robot's.
ROBOT_TOPICS = ('ground_truth', 'odom', 'robot_state', 'joint_states')
FIGURE_SIZE = (8.0, 5.0)  # [in]
DPI = 100
TIME_LABEL = 'sim time [s]'


class PlotError(ValueError):
    """A bag that holds no plottable robot, or an ambiguous or unknown namespace."""


class MissingData(Exception):
    """A figure whose data the bag lacks; the message says what is missing."""


@dataclasses.dataclass(frozen=True)
class Series:
    """The samples of one topic: times [ns, sim time] and named columns (2-D per wheel)."""

    topic: str
    time_ns: np.ndarray
    columns: dict[str, np.ndarray]
    names: tuple[str, ...] = ()  # wheel or joint names of the 2-D columns


@dataclasses.dataclass(frozen=True)
class Run:
    """One robot's recorded topics, by suffix (only those with messages)."""

    bag: Path
    namespace: str
    series: dict[str, Series]
    start_ns: int

    def time(self, series: Series) -> np.ndarray:
        """Sim time of ``series`` [s] from the run's first sample."""
        return (series.time_ns - self.start_ns) * 1e-9

    def title(self, text: str) -> str:
        """``text`` with the namespace, unless it is the root one."""
        return text if self.namespace == '/' else f'{text} ({self.namespace})'

    def first(self, *suffixes: str) -> Series | None:
        """Return the first of ``suffixes`` recorded, or None."""
        return next((self.series[s] for s in suffixes if s in self.series), None)


# --- reading ----------------------------------------------------------------------------------
#: What a message gives: header stamp [ns] (None without one), values, wheel or joint names.
Sample = tuple[int | None, dict[str, Any], tuple[str, ...]]
#: A sample with its receive time [ns]: (stamp, receive, values, names).
Received = tuple[int | None, int, dict[str, Any], tuple[str, ...]]


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _twist_values(twist: Any) -> dict[str, Any]:
    return {'vx': twist.linear.x, 'vy': twist.linear.y, 'wz': twist.angular.z}


def _odometry(msg: Any) -> Sample:
    position = msg.pose.pose.position
    values = {'x': position.x, 'y': position.y, **_twist_values(msg.twist.twist)}
    return _stamp_ns(msg.header), values, ()


def _twist(msg: Any) -> Sample:
    return None, _twist_values(msg), ()


def _twist_stamped(msg: Any) -> Sample:
    return _stamp_ns(msg.header) or None, _twist_values(msg.twist), ()  # zero stamp: 'now'


def _joint_state(msg: Any) -> Sample:
    values = {'wheel_velocity': msg.velocity, 'wheel_effort': msg.effort}
    return _stamp_ns(msg.header), values, tuple(msg.name)


def _robot_state(msg: Any) -> Sample:
    fields = ('wheel_velocity', 'wheel_effort', 'motor_voltage', 'motor_current', 'slip_ratio',
              'slip_angle', 'kinetic_energy', 'dissipated_power')
    values = {**_twist_values(msg.twist), **{f: getattr(msg, f) for f in fields}}
    return _stamp_ns(msg.header), values, tuple(msg.joint_names)


EXTRACTORS: dict[str, Callable[[Any], Sample]] = {
    ODOMETRY: _odometry, TWIST: _twist, TWIST_STAMPED: _twist_stamped,
    JOINT_STATE: _joint_state, ROBOT_STATE: _robot_state,
}


def normalise_namespace(namespace: str) -> str:
    """``robot1``, ``/robot1/`` -> ``/robot1``; empty -> ``/``."""
    return '/' + namespace.strip().strip('/')


def topic_in(namespace: str, suffix: str) -> str:
    """Return the topic ``suffix`` in ``namespace``."""
    return f'{namespace.rstrip("/")}/{suffix}'


def robot_namespaces(topics: Mapping[str, str]) -> list[str]:
    """Namespaces holding a robot topic of :data:`ROBOT_TOPICS` with its type, sorted."""
    found = set()
    for topic, msgtype in topics.items():
        namespace, _, suffix = topic.rpartition('/')
        if suffix in ROBOT_TOPICS and msgtype in TOPICS[suffix]:
            found.add(namespace or '/')
    return sorted(found)


def choose_namespace(topics: Mapping[str, str], namespace: str | None, bag: str) -> str:
    """Choose the robot namespace to plot: the one given, or the only one (else PlotError)."""
    found = robot_namespaces(topics)
    wanted = ', '.join(f'.../{s}' for s in ROBOT_TOPICS)
    if not found:
        raise PlotError(f'{bag}: no robot topics ({wanted} of their types) in the bag')
    if namespace is None:
        if len(found) > 1:
            raise PlotError(f'{bag}: robots in namespaces {", ".join(found)}; choose one with '
                            '--namespace')
        return found[0]
    chosen = normalise_namespace(namespace)
    if chosen not in found:
        raise PlotError(f'namespace = {namespace!r}: no robot topics there; namespaces in '
                        f'{bag}: {", ".join(found)}')
    return chosen


def _stack(topic: str, key: str, rows: list[Any]) -> np.ndarray:
    try:
        return np.array(rows, dtype=float)
    except ValueError:
        raise PlotError(f'{topic}: field {key} changes length between messages') from None


def _series(topic: str, samples: list[Received], offset_ns: int) -> Series:
    """Series from (stamp or None, receive ns, values, names) samples, in time order."""
    times = np.array([receive - offset_ns if stamp is None else stamp
                      for stamp, receive, _, _ in samples], dtype=np.int64)
    order = np.argsort(times, kind='stable')
    rows = [samples[i][2] for i in order]
    columns = {key: _stack(topic, key, [r[key] for r in rows]) for key in rows[0]}
    return Series(topic, times[order], columns, samples[order[-1]][3])


def _receive_offset_ns(samples: Iterable[list[Received]]) -> int:
    """Median receive time minus stamp [ns] over the stamped samples (0 without any)."""
    offsets = [receive - stamp for topic in samples for stamp, receive, _, _ in topic
               if stamp is not None]
    return int(np.median(offsets)) if offsets else 0


def load_run(path: str | os.PathLike[str], namespace: str | None = None) -> Run:
    """Read one robot's topics from the bag at ``path`` (BagError or PlotError, one line)."""
    topics = bags.topic_types(path)
    chosen = choose_namespace(topics, namespace, str(path))
    wanted = {topic_in(chosen, suffix): suffix for suffix, types in TOPICS.items()
              if topics.get(topic_in(chosen, suffix)) in types}
    samples: dict[str, list[Received]] = {t: [] for t in wanted}
    for topic, receive_ns, msg in bags.read_messages(path, wanted):
        stamp, values, names = EXTRACTORS[topics[topic]](msg)
        samples[topic].append((stamp, receive_ns, values, names))
    offset = _receive_offset_ns(samples.values())
    series = {wanted[t]: _series(t, s, offset) for t, s in samples.items() if s}
    if not series:
        raise PlotError(f'{path}: the robot topics in {chosen} hold no messages')
    start = min(int(s.time_ns[0]) for s in series.values())
    return Run(Path(path), chosen, series, start)


# --- figures ----------------------------------------------------------------------------------
def _figure(title: str, rows: int) -> tuple[Figure, list[Axes]]:
    figure = Figure(figsize=FIGURE_SIZE, dpi=DPI, layout='constrained')
    FigureCanvasAgg(figure)
    axes = list(figure.subplots(rows, 1, sharex=True, squeeze=False)[:, 0])
    figure.suptitle(title)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel(TIME_LABEL)
    return figure, axes


def _per_wheel(ax: Axes, run: Run, series: Series, key: str, label: str) -> None:
    """Plot column ``key`` of ``series``, one line per wheel, labelled by joint name."""
    values = series.columns[key]
    names = series.names if len(series.names) == values.shape[1] else \
        tuple(f'#{i}' for i in range(values.shape[1]))
    for i, name in enumerate(names):
        ax.plot(run.time(series), values[:, i], label=name)
    ax.set_ylabel(label)
    ax.legend(loc='best', fontsize='small')


def _has(series: Series | None, key: str) -> bool:
    return series is not None and series.columns[key].size > 0


def path_figure(run: Run) -> Figure:
    """x–y path of ground truth and encoder odometry, equal axes; the title gives the drift."""
    sources = [(s, label) for s, label in (('ground_truth', 'ground truth'),
                                           ('odom', 'encoder odometry'))
               if s in run.series]
    if not sources:
        raise MissingData(f'no ground_truth or odom (nav_msgs/msg/Odometry) in {run.namespace}')
    figure, (ax,) = _figure(run.title('x–y path'), 1)
    for suffix, label in sources:
        series = run.series[suffix]
        x, y = series.columns['x'], series.columns['y']
        line, = ax.plot(x, y, label=f'{label} ({series.topic})')
        ax.plot(x[-1:], y[-1:], 'o', color=line.get_color())
    first = run.series[sources[0][0]].columns
    ax.plot(first['x'][:1], first['y'][:1], 'k^', label='start')
    if len(sources) == 2:
        gt, odom = run.series['ground_truth'].columns, run.series['odom'].columns
        drift = np.hypot(gt['x'][-1] - odom['x'][-1], gt['y'][-1] - odom['y'][-1])
        ax.set_title(f'odometry drift at the end: {drift:.3f} m', fontsize='medium')
    finish_path_axes(ax)
    return figure


def finish_path_axes(ax: Axes) -> None:
    """Equal scales, x and y labels in metres and the legend of an x–y path plot."""
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.legend(loc='best', fontsize='small')


def velocity_figure(run: Run) -> Figure:
    """Commanded (cmd_vel, cmd_vel_out) vs achieved (true) body velocity per axis."""
    lines = [(run.series[s], kind) for s, kind in (('cmd_vel', 'commanded'),
                                                   ('cmd_vel_out', 'limited'))
             if s in run.series]
    achieved = run.first('robot_state', 'ground_truth')
    if not lines:
        raise MissingData(f'no cmd_vel or cmd_vel_out in {run.namespace}')
    if achieved is None:
        raise MissingData(f'no robot_state or ground_truth in {run.namespace}')
    lines.append((achieved, 'achieved'))
    lateral = any(np.any(s.columns['vy'] != 0.0) for s, _ in lines)
    axes_keys = [('vx', 'linear x [m/s]')] + ([('vy', 'linear y [m/s]')] if lateral else []) \
        + [('wz', 'angular z [rad/s]')]
    figure, axes = _figure(run.title('commanded vs achieved velocity'),
                           len(axes_keys))
    for ax, (key, label) in zip(axes, axes_keys):
        for series, kind in lines:
            ax.plot(run.time(series), series.columns[key], label=f'{kind} ({series.topic})',
                    drawstyle='steps-post' if kind == 'commanded' else 'default')
        ax.set_ylabel(label)
        ax.legend(loc='best', fontsize='small')
    return figure


def wheels_figure(run: Run) -> Figure:
    """Wheel speeds and efforts per joint (robot_state, else joint_states)."""
    series = run.first('robot_state', 'joint_states')
    if not (_has(series, 'wheel_velocity') or _has(series, 'wheel_effort')):
        raise MissingData(f'no wheel velocities or efforts (robot_state, joint_states) in '
                          f'{run.namespace}')
    assert series is not None
    panels = [(k, label) for k, label in (('wheel_velocity', 'wheel speed [rad/s]'),
                                          ('wheel_effort', 'wheel torque [N·m]'))
              if _has(series, k)]
    figure, axes = _figure(f'wheel speeds and efforts ({series.topic})', len(panels))
    for ax, (key, label) in zip(axes, panels):
        _per_wheel(ax, run, series, key, label)
    return figure


def _robot_state_figure(run: Run, keys: tuple[tuple[str, str], tuple[str, str]], title: str,
                        absent: str) -> Figure:
    series = run.series.get('robot_state')
    if not any(_has(series, key) for key, _ in keys):
        raise MissingData(absent if series else f'no robot_state in {run.namespace}')
    assert series is not None
    panels = [(key, label) for key, label in keys if _has(series, key)]
    figure, axes = _figure(f'{title} ({series.topic})', len(panels))
    for ax, (key, label) in zip(axes, panels):
        _per_wheel(ax, run, series, key, label)
    return figure


def motors_figure(run: Run) -> Figure:
    """DC motor terminal voltages and armature currents (robot_state, where recorded)."""
    return _robot_state_figure(
        run, (('motor_voltage', 'motor voltage [V]'), ('motor_current', 'motor current [A]')),
        'motor voltages and currents',
        'robot_state motor_voltage and motor_current are empty (no DC motors)')


def slip_figure(run: Run) -> Figure:
    """Longitudinal slip ratios and lateral slip angles (robot_state, where recorded)."""
    return _robot_state_figure(
        run, (('slip_ratio', 'slip ratio [1]'), ('slip_angle', 'slip angle [rad]')),
        'wheel slip', 'robot_state slip_ratio and slip_angle are empty (no slip model)')


def energy_figure(run: Run) -> Figure:
    """Kinetic energy and the power dissipated by friction and slip (robot_state)."""
    series = run.series.get('robot_state')
    if series is None:
        raise MissingData(f'no robot_state in {run.namespace}')
    figure, (energy, power) = _figure(f'energy ({series.topic})', 2)
    t = run.time(series)
    energy.plot(t, series.columns['kinetic_energy'], label='kinetic energy')
    energy.set_ylabel('energy [J]')
    power.plot(t, series.columns['dissipated_power'], color='tab:red', label='dissipated power')
    power.set_ylabel('power [W]')
    for ax in (energy, power):
        ax.legend(loc='best', fontsize='small')
    return figure


#: Figure name (the PNG's stem) -> the function that draws it.
FIGURES: dict[str, Callable[[Run], Figure]] = {
    'path': path_figure, 'velocity': velocity_figure, 'wheels': wheels_figure,
    'motors': motors_figure, 'slip': slip_figure, 'energy': energy_figure,
}


def make_figure(name: str, run: Run) -> Figure:
    """Draw figure ``name`` of :data:`FIGURES`; MissingData says why the bag cannot give it."""
    if name not in FIGURES:
        raise ValueError(f'figure = {name!r}: must be one of {", ".join(FIGURES)}')
    return FIGURES[name](run)


def render(run: Run, out_dir: str | os.PathLike[str]) -> tuple[list[Path], list[str]]:
    """
    Write every figure of :data:`FIGURES` as ``out_dir/<name>.png`` (800 x 500 px).

    Returns the paths written and one line per figure skipped, saying why.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise PlotError(f'{out}: cannot create the output directory: {err.strerror}') from None
    written, skipped = [], []
    for name in FIGURES:
        try:
            figure = make_figure(name, run)
        except MissingData as missing:
            skipped.append(f'{name}.png skipped: {missing}')
            continue
        path = out / f'{name}.png'
        figure.savefig(path, dpi=DPI)
        written.append(path)
    return written, skipped
