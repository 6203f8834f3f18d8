# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
A fleet: many robots in one simulation on one clock, stepped together by kind (no ROS).

A fleet file lists the robots::

    robots:
      - {name: robot1, robot: config/robots/diff_drive.yaml, initial_pose: [0.0, 0.0, 0.0]}
      - {name: robot2, robot: config/robots/omni3.yaml, initial_pose: [2.0, 0.0, 1.57]}

(``robot`` paths relative to the fleet file's directory). Robots can be added
(:meth:`Fleet.add`, from a robot file or its text: :func:`read_robot`) and removed
(:meth:`Fleet.remove`) between steps; the others keep their state, commands and doubles. Each
robot keeps a
:class:`~mr_dynamics.simulation.Simulation` for what is its own (commands, odometry, sensors,
faults, reset, teleport); the integration is done for all robots of one kind at once by a
:class:`~mr_dynamics.batch.Batch`, so a robot follows the same doubles as alone under the same
held commands. Per step everything is vectorised over the robots: the held commands, the
watchdog (coast; or the brake, the single simulator's law through each robot's own wheel-speed
map and servo gains, equal to it within rounding), the step, the finiteness check; per robot
work runs only at the odometry rate, each robot at its own phase (:meth:`Fleet.phase`): the
robots' odometry updates are spread over the steps of an odometry period, so that no step
does all of them. Velocity (wheel-speed servo) commands are not taken. Robots never interact:
there are no collisions.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import re
from typing import Any, Iterator, Mapping, Sequence
import urllib.parse

import numpy as np
import yaml

from . import config, integrators, stability
from .batch import Batch
from .models.base import FloatArray, Model
from .sensors import SensorSpec
from .simulation import check_timing, Simulation

#: A robot name: also its namespace and TF prefix, so a plain ROS name token.
ROBOT_NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')
#: The robot file format a fleet spawns from (SimulatorFeatures.spawn_formats).
SPAWN_FORMAT = 'yaml'
ROBOT_FILE_SUFFIXES = ('.yaml', '.yml')


class SpawnError(ValueError):
    """
    Why a robot cannot be added; ``reason`` says which kind of problem.

    One of ``name_invalid``, ``name_taken``, ``no_resource``, ``format`` (not a robot YAML
    file), ``parse`` (unreadable, or a bad field), ``kind`` (no vectorised dynamics),
    ``step`` (the fleet's step is beyond the robot's stability limit), ``pose`` (not a planar
    pose), ``failed`` (its ROS side could not be made: the fleet is left as it was).
    """

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclasses.dataclass(frozen=True)
class Robot:
    """A robot to add: its model, wheel joint names and where it was read from."""

    model: Model[Any]
    joints: tuple[str, ...]
    source: str


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    """One robot of a fleet file: its name, robot file and initial pose [m, m, rad]."""

    name: str
    robot: str
    initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)


def read_fleet_file(path: str | os.PathLike[str]) -> list[RobotSpec]:
    """Return the robots of a fleet file; config.ConfigError naming the entry and field."""
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
    except (OSError, yaml.YAMLError) as err:
        raise config.ConfigError(f'{path}: cannot read the fleet file: {err}'.replace(
            '\n', ' ')) from None
    entries = document.get('robots') if isinstance(document, Mapping) else None
    if not isinstance(entries, list) or not entries:
        raise config.ConfigError(f'{path}: needs "robots:", a non-empty list of '
                                 '{name, robot, initial_pose}')
    base = os.path.dirname(os.path.abspath(path))
    specs = [_robot_spec(path, i, entry, base) for i, entry in enumerate(entries)]
    names = [s.name for s in specs]
    for i, name in enumerate(names):
        if name in names[:i]:
            raise config.ConfigError(f'{path}: robots[{i}].name = {name!r}: given twice')
    return specs


def _robot_spec(path: Any, index: int, entry: Any, base: str) -> RobotSpec:
    where = f'{path}: robots[{index}]'
    if not isinstance(entry, Mapping):
        raise config.ConfigError(f'{where} = {entry!r}: must be a mapping with name, robot '
                                 'and initial_pose')
    unknown = sorted(set(entry) - {'name', 'robot', 'initial_pose'})
    if unknown:
        raise config.ConfigError(f'{where}: unknown key(s) {", ".join(map(str, unknown))}; '
                                 'valid: name, robot, initial_pose')
    name = entry.get('name')
    if not isinstance(name, str) or not ROBOT_NAME.match(name):
        raise config.ConfigError(f'{where}.name = {name!r}: must be a name of letters, digits '
                                 'and _, starting with a letter (it is the namespace)')
    robot = entry.get('robot')
    if not isinstance(robot, str) or not robot:
        raise config.ConfigError(f'{where}.robot = {robot!r}: must be a robot file path')
    robot = robot if os.path.isabs(robot) else os.path.join(base, robot)
    if not os.path.isfile(robot):
        raise config.ConfigError(f'{where}.robot = {entry["robot"]!r}: no such file '
                                 f'({robot})')
    pose = entry.get('initial_pose', [0.0, 0.0, 0.0])
    if not isinstance(pose, (list, tuple)) or len(pose) != 3 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in pose):
        raise config.ConfigError(f'{where}.initial_pose = {pose!r}: need 3 finite numbers '
                                 '[x m, y m, yaw rad]')
    return RobotSpec(name, robot, (float(pose[0]), float(pose[1]), float(pose[2])))


def read_robot(uri: str = '', text: str = '') -> Robot:
    """
    Read a robot YAML file (``uri``: a path or a ``file://`` URI) or, without one, its ``text``.

    SpawnError naming the file (or ``resource_string``) and the field: ``no_resource`` when
    both are empty, ``format`` for another scheme, suffix or document, ``parse`` for an
    unreadable file, bad YAML or a bad model field.
    """
    if uri:
        path = _robot_path(uri)
        try:
            with open(path, encoding='utf-8') as stream:
                text = stream.read()
        except OSError as err:
            raise SpawnError('parse', f'uri = {uri!r}: cannot read the robot file: '
                                      f'{err}') from None
        source = path
    elif text:
        source = 'resource_string'
    else:
        raise SpawnError('no_resource', 'uri and resource_string are both empty: give a robot '
                                        'YAML file or its text')
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise SpawnError('parse', f'{source}: not valid YAML: {err}'.replace('\n', ' ')) \
            from None
    values = config.document_parameters(document)
    if values is None or not isinstance(values.get('model'), Mapping):
        raise SpawnError('format', f'{source}: not a robot YAML file (needs "/**: '
                                   'ros__parameters: model: {kind: ...}", as in '
                                   'config/robots/*.yaml)')
    try:
        model = config.model_from_parameters(values['model'], source)
        joints = config.joints_for(model, values.get('joints'), source)
    except config.ConfigError as err:
        raise SpawnError('parse', str(err)) from None
    return Robot(model, joints, source)


def _robot_path(uri: str) -> str:
    """Return the path of ``uri`` (a path, or file://); SpawnError: another scheme or suffix."""
    parsed = urllib.parse.urlparse(uri)
    if parsed.scheme == 'file':
        path = urllib.parse.unquote(parsed.path)
    elif parsed.scheme:
        raise SpawnError('format', f'uri = {uri!r}: scheme {parsed.scheme}:// is not supported '
                                   '(a robot YAML file path, or file://)')
    else:
        path = uri
    if not path.endswith(ROBOT_FILE_SUFFIXES):
        raise SpawnError('format', f'uri = {uri!r}: not a robot YAML file (.yaml or .yml; the '
                                   f'spawn format is {SPAWN_FORMAT})')
    return path


def grid(count: int, robot: str, spacing: float = 1.0, prefix: str = 'robot'
         ) -> dict[str, Any]:
    """
    Fleet-file mapping of ``count`` robots ``<prefix>1..N`` on a square grid.

    The grid is ``spacing`` [m] apart, rows along x, all facing +x.
    """
    if count < 1:
        raise ValueError(f'count = {count!r}: must be >= 1')
    if not (spacing > 0.0 and math.isfinite(spacing)):
        raise ValueError(f'spacing = {spacing!r}: must be a finite number > 0 [m]')
    if not ROBOT_NAME.match(prefix):
        raise ValueError(f'prefix = {prefix!r}: must start with a letter; letters, digits, _')
    columns = math.ceil(math.sqrt(count))
    return {'robots': [{'name': f'{prefix}{k + 1}', 'robot': robot,
                        'initial_pose': [spacing * (k % columns), spacing * (k // columns), 0.0]}
                       for k in range(count)]}


@dataclasses.dataclass(frozen=True)
class FleetSettings:
    """What every robot of a fleet shares with the simulator's settings (see SimulatorParams)."""

    dt: float = 0.001
    method: str = 'rk4'
    command_timeout: float = 0.5
    timeout_behavior: str = 'brake'
    odometry_every: int = 10
    sensors: SensorSpec = SensorSpec()

    def __post_init__(self) -> None:
        """Refuse a bad value, naming the field (as a Simulation would)."""
        check_timing(self.dt, self.command_timeout, self.odometry_every, self.timeout_behavior)
        integrators.stepper(self.method)  # validates the name


class _Group:
    """The robots of one kind: their batch, states (columns) and held commands."""

    def __init__(self, members: Sequence[int], sims: Sequence[Simulation],
                 settings: FleetSettings, phases: Sequence[int]) -> None:
        #: The fleet index of each column.
        self.members = list(members)
        self.sims = list(sims)
        #: Per odometry phase, the columns of the robots in it (``phases``: each column's).
        self.by_phase = [[j for j, p in enumerate(phases) if p == phase]
                         for phase in range(settings.odometry_every)]
        self.batch = Batch([s.model for s in sims])
        self.x = np.array([s.x for s in sims], dtype=float).T.copy()          # (n, N)
        self.u = np.array([s.command for s in sims], dtype=float).T.copy()    # (m, N)
        self.command_ns = np.zeros(len(sims), dtype=np.int64)
        self.commanded = np.zeros(len(sims), dtype=bool)
        self.running = np.ones(len(sims), dtype=bool)
        #: Per column, the step count its Simulation was last brought up to (-1: out of date).
        self._synced = [-1] * len(sims)
        self.brakes = settings.timeout_behavior == 'brake'
        self._brake_maps(sims)

    def _brake_maps(self, sims: Sequence[Simulation]) -> None:
        """Each robot's wheel-speed map (wheels × states, linear) and servo, for the brake."""
        first = sims[0]
        self.drive = list(first.servo.inputs)
        n = len(first.model.state_names)
        eye = np.eye(n)
        self.wheel_map = np.array([
            [s.model.wheel_speeds(eye[k])[:len(self.drive)] for k in range(n)]
            for s in sims]).transpose(2, 1, 0) if self.drive else np.zeros((0, n, len(sims)))
        self.brake_gains = np.array([s.servo.gains for s in sims]).T if self.drive else None
        self.low = np.array([s.low for s in sims]).T
        self.high = np.array([s.high for s in sims]).T

    def inputs(self, time_ns: int, timeout_ns: int) -> FloatArray:
        """Return every robot's input for the next step: its held command, or the watchdog's."""
        fresh = self.commanded & (time_ns - self.command_ns <= timeout_ns)
        if fresh.all():
            return self.u
        watchdog = np.zeros_like(self.u)
        if self.brakes and self.drive:
            speeds = np.einsum('wkn,kn->wn', self.wheel_map, self.x)
            gains = self.brake_gains
            assert gains is not None
            watchdog[self.drive] = np.clip(-gains * speeds, self.low[self.drive],
                                           self.high[self.drive])
        return np.where(fresh, self.u, watchdog)

    def step(self, time_ns: int, timeout_ns: int, dt: float, method: str) -> list[int]:
        """Step every running robot; return the robots whose new state is not finite."""
        with np.errstate(invalid='ignore', over='ignore'):  # a diverging robot: its fault
            x = self.batch.advance(self.x, self.inputs(time_ns, timeout_ns), dt, method)
        finite = np.isfinite(x).all(axis=0)
        if finite.all() and self.running.all():  # the common case
            self.x = x
            return []
        keep = self.running & finite
        self.x = np.where(keep, x, self.x)
        return [int(j) for j in np.flatnonzero(self.running & ~finite)]

    def sync_in(self, j: int, step_count: int) -> Simulation:
        """Robot j's Simulation brought up to the fleet's state, command and step count."""
        sim = self.sims[j]
        if self._synced[j] != step_count:
            self._sync(j, self.x[:, j].tolist(), self.u[:, j].copy(), step_count)
        return sim

    def sync_phase(self, phase: int, step_count: int) -> list[tuple[int, Simulation]]:
        """(column, Simulation) of the running robots of ``phase``, brought up to date."""
        columns = [j for j in self.by_phase[phase] if self.running[j]]
        states = self.x[:, columns].T.tolist()
        commands = self.u[:, columns].T.copy()
        for j, state, command in zip(columns, states, commands):
            self._sync(j, state, command, step_count)
        return [(j, self.sims[j]) for j in columns]

    def _sync(self, j: int, state: list[float], command: FloatArray, step_count: int) -> None:
        sim = self.sims[j]
        sim.take_state(state, step_count)
        sim.command = command
        sim.command_time_ns = int(self.command_ns[j]) if self.commanded[j] else None
        self._synced[j] = step_count

    def hold(self, which: FloatArray, u: FloatArray, time_ns: int) -> int:
        """Hold inputs ``u`` (m, N) for the robots ``which`` (a mask), saturated; clipped count."""
        self._synced = [-1] * len(self.sims)
        if which.all():  # the common case: every robot
            self.u = np.clip(u, self.low, self.high)
            self.commanded.fill(True)
            self.command_ns.fill(time_ns)
            return int(np.count_nonzero(self.u != u))
        clipped = np.clip(u[:, which], self.low[:, which], self.high[:, which])
        self.u[:, which] = clipped
        self.commanded[which] = True
        self.command_ns[which] = time_ns
        return int(np.count_nonzero(clipped != u[:, which]))

    def sync_out(self, j: int) -> None:
        """Copy robot j's state, command and command time from its Simulation."""
        sim = self.sims[j]
        self.x[:, j] = sim.x
        self.u[:, j] = sim.command
        self.commanded[j] = sim.command_time_ns is not None
        self.command_ns[j] = sim.command_time_ns or 0
        self.running[j] = not sim.fault
        self._synced[j] = -1


class Fleet:
    """The robots of a fleet on one clock (see the module docstring)."""

    def __init__(self, specs: Sequence[RobotSpec], settings: FleetSettings = FleetSettings()
                 ) -> None:
        self.settings = settings  # valid: FleetSettings refuses bad values
        self.names: tuple[str, ...] = tuple(s.name for s in specs)
        #: The robots added after the start (:meth:`add`), in the order they came.
        self.spawned: list[str] = []
        self._loaded: dict[str, Robot] = {}  # a file is read once; its robots share its model
        self._bounds: dict[Model[Any], float] = {}  # speed bound per model (robots share)
        self.sims: list[Simulation] = []
        for spec in specs:
            if spec.robot not in self._loaded:
                model, joints = config.load_robot(spec.robot)
                self._loaded[spec.robot] = Robot(model, joints, spec.robot)
            self.sims.append(self._simulation(self._loaded[spec.robot], spec.initial_pose))
        #: Each robot's odometry phase (see :meth:`phase`), kept for life.
        self._phases = [i % settings.odometry_every for i in range(len(self.sims))]
        self.dt_ns = int(round(settings.dt * 1e9))  # as each Simulation's
        self.command_timeout_ns = int(round(settings.command_timeout * 1e9))
        self.step_count = 0
        self.start_ns = 0
        self._regroup()

    def _regroup(self) -> None:
        """
        Group the robots by kind from their Simulations (each up to date: see :meth:`state`).

        Each group takes its robots' states, held commands and faults from them.
        """
        self._index = {name: i for i, name in enumerate(self.names)}
        self.groups: list[_Group] = []
        self._where: list[tuple[_Group, int]] = [None] * len(self.sims)  # type: ignore[list-item]
        for members in self._by_kind().values():
            group = _Group(members, [self.sims[i] for i in members], self.settings,
                           [self.phase(i) for i in members])
            self.groups.append(group)
            for j, i in enumerate(members):
                group.sync_out(j)
                self._where[i] = (group, j)

    def add(self, name: str, robot: Robot, pose: tuple[float, float, float]) -> int:
        """
        Add ``robot`` as ``name`` at planar ``pose`` [m, m, rad], at rest, now; its index.

        It is stepped with the robots of its kind (a new kind makes a new group) from the
        next step. SpawnError (``name_invalid``, ``name_taken``, ``kind``); ValueError for a
        pose that is not 3 finite numbers.
        """
        if not ROBOT_NAME.match(name):
            raise SpawnError('name_invalid', f'name = {name!r}: must be letters, digits and _, '
                                             'starting with a letter (it is the namespace)')
        if name in self._index:
            raise SpawnError('name_taken', f'name = {name!r}: a robot of that name exists')
        model = robot.model
        if not model.vectorised_dynamics:
            raise SpawnError('kind', f'{robot.source}: kind {model.kind!r} has no vectorised '
                                     'dynamics: a fleet cannot step it (run it as a simulator '
                                     'of its own)')
        sim = self._simulation(robot, pose)
        sim.take_state(sim.x.tolist(), self.step_count)  # born now, on the fleet's clock
        sim.teleport(*pose, zero_velocity=True)  # its odometry starts here and now
        self._bring_up_to_date()
        self.sims.append(sim)
        self._phases.append(self._quietest_phase())
        self.names += (name,)
        self.spawned.append(name)
        self._regroup()
        return len(self.sims) - 1

    def remove(self, name: str) -> None:
        """Remove robot ``name``; the others keep their state and commands. KeyError if none."""
        i = self.index(name)
        self._bring_up_to_date()
        del self.sims[i]
        del self._phases[i]
        self.names = self.names[:i] + self.names[i + 1:]
        if name in self.spawned:
            self.spawned.remove(name)
        in_use = {sim.model for sim in self.sims}
        self._bounds = {m: bound for m, bound in self._bounds.items() if m in in_use}
        self._regroup()

    def unique_name(self, prefix: str = 'robot') -> str:
        """Return the first ``<prefix>N`` (N = 1, 2, ...) no robot has."""
        n = 1
        while f'{prefix}{n}' in self._index:
            n += 1
        return f'{prefix}{n}'

    def _bring_up_to_date(self) -> None:
        """Bring every robot's Simulation up to the fleet's state (before regrouping)."""
        for i in range(len(self.sims)):
            self.state(i)

    def _simulation(self, robot: Robot, pose: tuple[float, float, float]) -> Simulation:
        s, model = self.settings, robot.model
        if model not in self._bounds:
            self._bounds[model] = stability.speed_bound(model)
        return Simulation(model, robot.joints, s.dt, s.method, s.command_timeout, pose,
                          velocity_servo_gain=0.0, odometry_every=s.odometry_every,
                          timeout_behavior=s.timeout_behavior,
                          speed_limit=self._bounds[model], sensors=s.sensors)

    def _by_kind(self) -> dict[tuple[Any, ...], list[int]]:
        """Robot indices grouped by what a batch needs equal: kind, states and inputs."""
        groups: dict[tuple[Any, ...], list[int]] = {}
        for i, sim in enumerate(self.sims):
            m = sim.model
            groups.setdefault((m.kind, m.state_names, m.input_names), []).append(i)
        return groups

    @property
    def time_ns(self) -> int:
        """Sim time [ns] of every robot."""
        return self.start_ns + self.step_count * self.dt_ns

    @property
    def dt(self) -> float:
        """Step [s]."""
        return self.settings.dt

    @property
    def fault(self) -> str:
        """Return '': a robot's fault stops that robot, never the fleet."""
        return ''

    def reset(self, reset_time: bool = False) -> None:
        """Every robot back to its initial state (and sim time to 0 with ``reset_time``)."""
        if reset_time:
            self.step_count = 0
        for i in range(len(self.sims)):
            with self.robot(i) as sim:
                sim.reset(reset_time=reset_time)

    def restart_time(self) -> None:
        """Sim time back to 0, every robot keeping its state (held commands are dropped)."""
        for i in range(len(self.sims)):
            with self.robot(i) as sim:
                sim.anchor(0)
        self.step_count = 0

    def phase(self, i: int) -> int:
        """
        Return robot ``i``'s odometry phase, a step offset in the odometry period.

        Its odometry runs at the steps k with k % odometry_every == phase: every
        odometry_every steps, as alone, at its own offset. The fleet file's robot k has phase
        k % odometry_every; a spawned robot takes the phase with the fewest robots; a robot
        keeps its phase for life (deleting another does not move it).
        """
        return self._phases[i]

    def _quietest_phase(self) -> int:
        """Return the phase with the fewest robots (the lowest of those tied)."""
        counts = [0] * self.settings.odometry_every
        for phase in self._phases:
            counts[phase] += 1
        return counts.index(min(counts))

    def index(self, name: str) -> int:
        """Index of robot ``name``; KeyError listing the names."""
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f'no robot {name!r}; robots: {", ".join(self.names)}') from None

    def step(self) -> list[int]:
        """Advance every robot one step; return the robots that went into a fault at it."""
        s = self.settings
        faulted = []
        for group in self.groups:
            for j in group.step(self.time_ns, self.command_timeout_ns, s.dt, s.method):
                faulted.append(self._fault_non_finite(group, j))
        self.step_count += 1
        return faulted + self._odometry_step(self.step_count % s.odometry_every)

    def _fault_non_finite(self, group: _Group, j: int) -> int:
        group.running[j] = False
        sim = group.sims[j]
        sim.fault = (f'state became non-finite at step {self.step_count + 1} '
                     f'(t = {self.time_ns / 1e9:.3f} s)')
        return group.members[j]

    def _odometry_step(self, phase: int) -> list[int]:
        """Update the odometry of the robots of ``phase`` (their Simulations; faults)."""
        faulted = []
        for group in self.groups:
            for j, sim in group.sync_phase(phase, self.step_count):
                if not sim.odometry_step():
                    group.running[j] = False
                    faulted.append(group.members[j])
        return faulted

    @contextlib.contextmanager
    def robot(self, i: int) -> Iterator[Simulation]:
        """
        Robot ``i``'s Simulation, brought up to date, for a change (command, reset, pose).

        What it holds afterwards goes back into the fleet's arrays.
        """
        group, j = self._where[i]
        sim = group.sync_in(j, self.step_count)
        try:
            yield sim
        finally:
            group.sync_out(j)

    def state(self, i: int) -> Simulation:
        """Robot ``i``'s Simulation with the current state, to read (see :meth:`robot`)."""
        group, j = self._where[i]
        return group.sync_in(j, self.step_count)

    def robots_of_phase(self, phase: int) -> list[int]:
        """Fleet indices of the robots whose odometry runs at ``phase`` (see :meth:`phase`)."""
        return sorted(g.members[j] for g in self.groups for j in g.by_phase[phase])

    def members(self, group: _Group) -> list[int]:
        """Fleet indices of the robots of ``group``, in its column order."""
        return list(group.members)
