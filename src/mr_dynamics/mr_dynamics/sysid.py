# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
System-identification experiments, as WPILib SysId runs them (no ROS).

:func:`standard_tests` lists the tests for a robot: a quasistatic ramp and a dynamic step of the
wheel inputs, each forward and backward, plus the same as pure rotations where the robot can
turn on the spot. Each :class:`Experiment` gives the input vector at a time since its start and
says when a safety limit (distance travelled, speed) ends it early.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

from . import bags
from .identification import Record
from .models.base import FloatArray, Model

DEFAULT_RAMP = {'dc_motor': 1.0, 'torque': 0.5}  # [V/s], [N·m/s], as SysId's defaults
DEFAULT_STEP = {'dc_motor': 7.0}  # [V]; a torque robot's step is half its torque limit
KINDS = ('quasistatic', 'dynamic')


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One test: a ramp (``rate`` per second) or a step (``step``) along ``direction``."""

    name: str
    kind: str
    direction: tuple[float, ...]  # per input, largest magnitude 1
    rate: float = 0.0  # [input unit / s] (quasistatic)
    step: float = 0.0  # [input unit] (dynamic)
    duration: float = 10.0  # [s] of sim time at most

    def command(self, t: float) -> FloatArray:
        """Return the inputs at ``t`` [s] after the start (zero before it)."""
        size = self.rate * t if self.kind == 'quasistatic' else self.step
        return np.array(self.direction) * (size if t >= 0.0 else 0.0)


def _unit(vector: FloatArray) -> tuple[float, ...]:
    largest = float(np.max(np.abs(vector)))
    return tuple(float(v) / largest for v in vector)


def directions(model: Model[Any]) -> dict[str, tuple[float, ...]]:
    """
    Input directions that drive ``model`` straight ahead and turn it on the spot.

    Taken from the wheel rates its inverse kinematics gives for a unit twist; a robot whose
    wheels cannot turn it on the spot (or that has no inverse kinematics) gets no rotation.
    """
    if not (model.inputs_drive_wheels and hasattr(model, 'inverse_kinematics')):
        raise ValueError(f'{model.kind}: sysid needs one input per wheel and inverse '
                         'kinematics (diff drives, omni3, mecanum4)')
    found = {'forward': _unit(model.inverse_kinematics((1.0, 0.0, 0.0)))}
    spin = model.inverse_kinematics((0.0, 0.0, 1.0))
    if np.max(np.abs(spin)) > 0.0:
        found['rotation'] = _unit(spin)
    return found


def standard_tests(model: Model[Any], ramp: float | None = None, step: float | None = None,
                   duration: float = 10.0, rotation: bool = True) -> list[Experiment]:
    """
    List the SysId tests for ``model``: quasistatic and dynamic, forward, backward, turning.

    ``ramp`` [input unit/s] and ``step`` [input unit] default to 1 V/s and 7 V for DC motors,
    0.5 N·m/s and half the torque limit for torque-driven wheels.
    """
    actuator = model.actuator_kind
    ramp = DEFAULT_RAMP.get(actuator, 0.5) if ramp is None else ramp
    if step is None:
        step = DEFAULT_STEP.get(actuator, 0.5 * float(np.min(model.input_limits()[1])))
    for name, value in (('ramp', ramp), ('step', step), ('duration', duration)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f'{name} = {value!r}: must be a finite number > 0')
    tests = []
    for motion, direction in directions(model).items():
        if motion == 'rotation' and not rotation:
            continue
        for sign, label in ((1.0, 'forward'), (-1.0, 'backward')):
            signed = tuple(sign * d for d in direction)
            suffix = label if motion == 'forward' else f'rotation-{label}'
            tests.append(Experiment(f'quasistatic-{suffix}', 'quasistatic', signed, rate=ramp,
                                    duration=duration))
            tests.append(Experiment(f'dynamic-{suffix}', 'dynamic', signed, step=step,
                                    duration=duration))
    return tests


@dataclasses.dataclass(frozen=True)
class SafetyLimits:
    """What ends a test early: the distance from its start [m] and the speeds reached."""

    max_distance: float = 3.0  # [m]
    max_speed: float = math.inf  # [m/s]
    max_turn_rate: float = math.inf  # [rad/s]

    def reason(self, distance: float, speed: float, turn_rate: float) -> str:
        """Why the test must stop now, or '' when it may go on."""
        if distance > self.max_distance:
            return f'distance {distance:.2f} m > max_distance {self.max_distance:g} m'
        if abs(speed) > self.max_speed:
            return f'speed {abs(speed):.2f} m/s > max_speed {self.max_speed:g} m/s'
        if abs(turn_rate) > self.max_turn_rate:
            return f'turn rate {abs(turn_rate):.2f} rad/s > max_turn_rate ' \
                   f'{self.max_turn_rate:g} rad/s'
        return ''


#: Where a bag's wheel inputs come from, in order of preference: what the simulator applied,
#: then what was commanded (a real robot's bag).
INPUT_TOPICS = ('applied_commands', 'wheel_commands')


def _seconds(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def _by_suffix(topics: dict[str, str], suffix: str, msgtype: str, namespace: str) -> str | None:
    name = f'{namespace.rstrip("/")}/{suffix}'
    return name if topics.get(name) == msgtype else None


def record_from_bag(path: str | os.PathLike[str], model: Model[Any], joints: Sequence[str],
                    namespace: str = '', twist_topic: str = 'odom',
                    name: str = '', speeds_from: str = 'positions') -> Record:
    """
    Read one identification :class:`~mr_dynamics.identification.Record` from a bag.

    Samples are the ``joint_states`` messages (header stamps, by joint name; of several with
    one stamp, the last). The wheel speeds are the changes of the wheel positions over each
    interval, at its midpoint (``speeds_from='positions'``: encoder counts, with no lag,
    where a driver's velocity is the backward difference, half a sample late) or the
    reported ``velocity`` values at the stamps;
    the inputs are the wheel commands (``applied_commands``, else ``wheel_commands``) averaged
    over each sample interval, so that their integral is kept exactly; the body twist comes
    from ``twist_topic`` (``odom``, or ``ground_truth`` when asked) at the nearest earlier
    stamp. A motor driver's readings: the ``joint_states`` efforts (wheel torques) and the
    ``robot_state`` motor currents of the same stamps, finite, over the longest unbroken run
    of samples that has them (at least half), each under the command in force at its stamp
    (``drive_t``, ``drive_u``: :func:`held_at`). Samples before the first command, or more
    than the longest gap between commands after the last, are left out (a watchdog may act
    then). Raises ValueError naming the bag and what is missing.
    """
    topics = bags.topic_types(path)
    ns = namespace.rstrip('/')
    joint_topic = _by_suffix(topics, 'joint_states', 'sensor_msgs/msg/JointState', ns)
    command_topic = next((t for t in (_by_suffix(topics, s, 'mr_dynamics_msgs/msg/WheelCommand',
                                                 ns) for s in INPUT_TOPICS) if t), None)
    if joint_topic is None or command_topic is None:
        raise ValueError(f'{path}: needs {ns}/joint_states and {ns}/applied_commands or '
                         f'{ns}/wheel_commands; it has {", ".join(sorted(topics)) or "none"}')
    twist = _by_suffix(topics, twist_topic, 'nav_msgs/msg/Odometry', ns)
    state_topic = _by_suffix(topics, 'robot_state', 'mr_dynamics_msgs/msg/RobotState', ns)
    wanted = [joint_topic, command_topic] + [t for t in (twist, state_topic) if t]
    if speeds_from not in ('positions', 'velocities'):
        raise ValueError(f"speeds_from = {speeds_from!r}: must be 'positions' or 'velocities'")
    field = 'position' if speeds_from == 'positions' else 'velocity'
    samples: list[tuple[float, list[float]]] = []
    efforts: dict[float, list[float]] = {}
    currents: dict[float, list[float]] = {}
    commands: list[tuple[float, list[float]]] = []
    twists: list[tuple[float, float, float]] = []
    order = list(joints)
    for topic, _, msg in bags.read_messages(path, wanted):
        if topic == joint_topic:
            index = {n: i for i, n in enumerate(msg.name)}
            values = getattr(msg, field)
            if all(j in index for j in order) and len(values) == len(msg.name):
                stamp = _seconds(msg.header.stamp)
                samples.append((stamp, [float(values[index[j]]) for j in order]))
                _add_by_joint(efforts, stamp, msg.name, msg.effort, order)
        elif topic == command_topic:
            commands.append((_seconds(msg.header.stamp), _command_values(msg, order)))
        elif topic == state_topic:
            _add_by_joint(currents, _seconds(msg.header.stamp), msg.joint_names,
                          msg.motor_current, order)
        else:
            t = msg.twist.twist
            twists.append((_seconds(msg.header.stamp), float(t.linear.x), float(t.angular.z)))
    if len(samples) < 3 or not commands:
        raise ValueError(f'{path}: {len(samples)} joint_states samples with the joints '
                         f'{", ".join(order)} and {field} values, and {len(commands)} wheel '
                         'commands: too few')
    commands.sort(key=lambda c: c[0])
    samples = _supported(sorted(dict(samples).items()), commands)
    if len(samples) < 3:
        raise ValueError(f'{path}: fewer than 3 joint_states samples while commands came')
    stamps = np.array([s[0] for s in samples])
    t, speeds = _wheel_speeds(stamps, np.array([s[1] for s in samples]), field)
    u = interval_means(t, commands, len(model.input_names))
    measured_twist = None
    if twists:
        times = np.array([s[0] for s in twists])
        index = np.clip(np.searchsorted(times, t, side='right') - 1, 0, len(twists) - 1)
        measured_twist = np.array([twists[i][1:] for i in index])
    return Record(t=t, u=u, wheel_speeds=speeds, twist=measured_twist,
                  name=name or os.path.basename(os.fspath(path)),
                  **_drive_readings(stamps, {'effort': efforts, 'current': currents},
                                    commands, len(model.input_names)))


def _add_by_joint(readings: dict[float, list[float]], stamp: float, names: Sequence[str],
                  values: Sequence[float], order: Sequence[str]) -> None:
    """Keep the ``values`` of the joints ``order`` at ``stamp``, if every one is there."""
    index = {n: i for i, n in enumerate(names)}
    if len(values) == len(names) and all(j in index for j in order):
        readings[stamp] = [float(values[index[j]]) for j in order]


def _drive_readings(stamps: FloatArray, readings: dict[str, dict[float, list[float]]],
                    commands: Sequence[tuple[float, Sequence[float]]], inputs: int
                    ) -> dict[str, FloatArray]:
    """
    Return the driver's readings as Record fields (none, if too few).

    They are taken at the longest unbroken run of sample stamps where every kind of reading
    (finite) is there, if that covers half the samples at least.

    A kind of reading found at fewer than half the samples (a topic not recorded, or empty
    fields) is left out; a recorder that subscribed to it a moment late only shortens the run.
    """
    present = {kind: np.array([float(s) in values and all(map(math.isfinite, values[float(s)]))
                               for s in stamps]) for kind, values in readings.items()}
    kinds = [kind for kind, there in present.items() if 2 * np.count_nonzero(there)
             >= stamps.size]
    if not kinds:
        return {}
    every = np.logical_and.reduce([present[kind] for kind in kinds])
    first, last = _longest_run(every)
    if 2 * (last - first) < stamps.size:
        return {}
    times = stamps[first:last]
    fields = {kind: np.array([readings[kind][float(s)] for s in times]) for kind in kinds}
    return {**fields, 'drive_t': times, 'drive_u': held_at(times, commands, inputs)}


def _longest_run(flags: npt.NDArray[np.bool_]) -> tuple[int, int]:
    """Return the start and end (exclusive) of the longest run of True in ``flags``."""
    edges = np.diff(np.concatenate(([0], flags.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    if starts.size == 0:
        return 0, 0
    longest = int(np.argmax(ends - starts))
    return int(starts[longest]), int(ends[longest])


def held_at(t: FloatArray, commands: Sequence[tuple[float, Sequence[float]]],
            inputs: int) -> FloatArray:
    """
    Return the command in force at each time of ``t``: the last one stamped before it (or 0).

    A reading stamped t precedes a command stamped t: the simulator publishes after a step,
    and a command it receives then acts from the next step, which starts at t.
    """
    times = np.array([c[0] for c in commands])
    held = np.array([c[1] for c in commands], dtype=float).reshape(len(commands), inputs)
    k = np.searchsorted(times, t, side='left') - 1
    return np.where((k >= 0)[:, None], held[np.maximum(k, 0)], 0.0)


def _wheel_speeds(t: FloatArray, values: FloatArray, field: str
                  ) -> tuple[FloatArray, FloatArray]:
    """
    Return sample times [s] and wheel speeds [rad/s] from joint positions or velocities.

    From positions: each interval's change over its length, the mean speed over it, placed
    at its midpoint (where it equals the speed to second order, with a quarter of the error
    of a central difference).
    """
    if field != 'position':
        return t, values
    return 0.5 * (t[1:] + t[:-1]), np.diff(values, axis=0) / np.diff(t)[:, None]


def _supported(samples: list[tuple[float, list[float]]],
               commands: Sequence[tuple[float, Sequence[float]]]
               ) -> list[tuple[float, list[float]]]:
    """
    Return the samples from the first command to one command interval after the last.

    The held command is not assumed beyond that: a robot's watchdog may act once commands
    stop (the longest gap between commands measures how long the sender's silence lasts).
    """
    times = [c[0] for c in commands]
    gap = max((b - a for a, b in zip(times, times[1:])), default=0.0)
    return [s for s in samples if times[0] - 1e-9 <= s[0] <= times[-1] + gap + 1e-9]


def _command_values(msg: Any, order: list[str]) -> list[float]:
    """Return a WheelCommand's values in joint order (all of them when it names no joints)."""
    if not msg.joint_names:
        return [float(v) for v in msg.values]
    by_name = dict(zip(msg.joint_names, msg.values))
    return [float(by_name[j]) for j in order]


def interval_means(t: FloatArray, commands: Sequence[tuple[float, Sequence[float]]],
                   inputs: int) -> FloatArray:
    """
    Mean of a held (zero-order hold) command over each sample interval [t_k, t_k+1).

    ``commands`` are (time [s], values) in time order; zero before the first. The last row
    holds the command in force at the last sample.
    """
    times = np.array([c[0] for c in commands])
    held = np.array([c[1] for c in commands], dtype=float).reshape(len(commands), inputs)
    # done[j]: the integral of the held command from times[0] to times[j]
    done = np.vstack([np.zeros(inputs),
                      np.cumsum(np.diff(times)[:, None] * held[:-1], axis=0)])
    k = np.searchsorted(times, t, side='right')  # commands at or before each sample time
    j = np.maximum(k - 1, 0)
    started = (k > 0)[:, None]
    integral = np.where(started, done[j] + (t - times[j])[:, None] * held[j], 0.0)
    means = np.empty((t.size, inputs))
    means[:-1] = np.diff(integral, axis=0) / np.diff(t)[:, None]
    means[-1] = np.where(started[-1], held[j[-1]], 0.0)
    return means
