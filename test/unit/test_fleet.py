# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""A fleet in one simulation: files, grids, the same doubles as alone, faults kept apart."""

from __future__ import annotations

import math
import os
import re

import numpy as np
import pytest
import yaml

from mr_dynamics import batch, config, fleet, models, stability
from mr_dynamics.bridge import axis_settings
from mr_dynamics.control import InverseDynamicsController, reachable_velocity, TwistReference
from mr_dynamics.fleet_control import GroupController
from mr_dynamics.simulation import Simulation

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROBOTS = os.path.join(ROOT, 'config', 'robots')


def robot_file(kind: str) -> str:
    return os.path.join(ROBOTS, f'{kind}.yaml')


def write(tmp_path, document) -> str:
    path = tmp_path / 'fleet.yaml'
    path.write_text(yaml.safe_dump(document))
    return str(path)


# --- files and grids --------------------------------------------------------------------------
def test_a_fleet_file_gives_names_files_and_poses(tmp_path):
    path = write(tmp_path, {'robots': [
        {'name': 'a', 'robot': robot_file('diff_drive'), 'initial_pose': [1, 2, 0.5]},
        {'name': 'b2', 'robot': os.path.relpath(robot_file('unicycle'), tmp_path)}]})
    a, b = fleet.read_fleet_file(path)
    assert (a.name, a.initial_pose) == ('a', (1.0, 2.0, 0.5))
    assert b.robot == os.path.join(str(tmp_path), os.path.relpath(robot_file('unicycle'),
                                                                  tmp_path))
    assert b.initial_pose == (0.0, 0.0, 0.0)


@pytest.mark.parametrize('entries, field', [
    ([], 'robots'),
    ([{'name': 'a', 'robot': 'nowhere.yaml'}], 'robots[0].robot'),
    ([{'name': '1a', 'robot': 'R'}], 'robots[0].name'),
    ([{'name': 'a/b', 'robot': 'R'}], 'robots[0].name'),
    ([{'name': 'a', 'robot': 'R'}, {'name': 'a', 'robot': 'R'}], 'robots[1].name'),
    ([{'name': 'a', 'robot': 'R', 'initial_pose': [0, 0]}], 'robots[0].initial_pose'),
    ([{'name': 'a', 'robot': 'R', 'initial_pose': [0, math.nan, 0]}], 'robots[0].initial_pose'),
    ([{'name': 'a', 'robot': 'R', 'initial_pose': [0, True, 0]}], 'robots[0].initial_pose'),
    ([{'name': 'a', 'robot': 'R', 'pose': [0, 0, 0]}], 'robots[0]: unknown key(s) pose'),
    (['a'], 'robots[0]'),
])
def test_a_bad_fleet_file_names_the_entry_and_field(tmp_path, entries, field):
    entries = [dict(e, robot=robot_file('diff_drive')) if isinstance(e, dict) and
               e.get('robot') == 'R' else e for e in entries]
    with pytest.raises(config.ConfigError, match=field.replace('[', r'\[').replace(']', r'\]')
                       .replace('(', r'\(').replace(')', r'\)')):
        fleet.read_fleet_file(write(tmp_path, {'robots': entries}))


def test_a_grid_places_every_robot_once(tmp_path):
    document = fleet.grid(10, robot_file('diff_drive'), spacing=2.0)
    specs = fleet.read_fleet_file(write(tmp_path, document))
    assert [s.name for s in specs] == [f'robot{k}' for k in range(1, 11)]
    poses = {s.initial_pose for s in specs}
    assert len(poses) == 10 and max(p[0] for p in poses) == 6.0 and max(p[1] for p in poses) == 4.0
    for bad in ({'count': 0}, {'count': 3, 'spacing': 0.0}, {'count': 3, 'prefix': '9x'}):
        with pytest.raises(ValueError, match=next(iter(bad if len(bad) == 1 else
                                                       list(bad)[1:]))):
            fleet.grid(robot=robot_file('diff_drive'), **{'count': 3, **bad})


# --- the same doubles as alone ------------------------------------------------------------------
def alone(spec: fleet.RobotSpec, settings: fleet.FleetSettings, phase: int = 0) -> Simulation:
    """
    The robot of ``spec`` alone at sim time 0, its odometry at the steps k with k % every ==
    ``phase`` (a fleet robot's, Fleet.phase): its step count leads the fleet's by a lag.
    """
    model, joints = config.load_robot(spec.robot)
    sim = Simulation(model, joints, settings.dt, settings.method, settings.command_timeout,
                     spec.initial_pose, velocity_servo_gain=0.0,
                     odometry_every=settings.odometry_every,
                     timeout_behavior=settings.timeout_behavior,
                     speed_limit=stability.speed_bound(model), sensors=settings.sensors)
    lag = -phase % settings.odometry_every
    sim.anchor(-lag * sim.dt_ns)
    sim.take_state(sim.x.tolist(), lag)
    return sim


def specs_of(kinds) -> list[fleet.RobotSpec]:
    return [fleet.RobotSpec(f'r{k}', robot_file(kind), (0.5 * k, -0.2 * k, 0.3 * k))
            for k, kind in enumerate(kinds)]


VECTORISED = [k for k in models.KINDS if models.model_class(k).vectorised_dynamics]


@pytest.mark.parametrize('kind', models.KINDS)
def test_a_robot_in_a_fleet_follows_the_same_doubles_as_alone(kind):
    if kind not in VECTORISED:
        with pytest.raises(ValueError, match=kind):
            fleet.Fleet(specs_of([kind]))
        return
    settings = fleet.FleetSettings(odometry_every=7, command_timeout=0.05)
    specs = specs_of([kind, 'diff_drive', kind, 'unicycle', kind])
    crowd = fleet.Fleet(specs, settings)
    lone = [alone(s, settings, crowd.phase(i)) for i, s in enumerate(specs)]
    assert [crowd.phase(i) for i in range(len(specs))] == [0, 1, 2, 3, 4]  # spread, declared
    rng = np.random.default_rng(3)
    for step in range(600):
        if step % 40 == 0:  # new commands now and then, each fresh until the next
            for i, sim in enumerate(lone):
                low, high = sim.low, sim.high
                u = rng.uniform(np.maximum(low, -1.0), np.minimum(high, 1.0))
                sim.hold(u)
                with crowd.robot(i) as member:
                    member.hold(u)
        assert crowd.step() == []
        for sim in lone:
            assert sim.step()
    for i, sim in enumerate(lone):
        member = crowd.state(i)
        assert member.x.tolist() == sim.x.tolist(), specs[i].name
        assert member.odometry.pose() == sim.odometry.pose()
        assert member.joint_positions.tolist() == sim.joint_positions.tolist()


def test_a_robots_view_follows_what_the_fleet_holds_after_its_odometry_step():
    settings = fleet.FleetSettings(odometry_every=2, command_timeout=10.0)
    crowd = fleet.Fleet(specs_of(['diff_drive'] * 2), settings)
    assert crowd.robots_of_phase(0) == [0] and crowd.robots_of_phase(1) == [1]
    group = crowd.groups[0]
    crowd.step()
    crowd.step()  # robot 0's odometry step: its Simulation was brought up to date
    assert crowd.state(0).command.tolist() == [0.0, 0.0]
    group.hold(np.array([True, True]), np.array([[0.1, 0.2], [0.3, 0.4]]), crowd.time_ns)
    assert crowd.state(0).command.tolist() == [0.1, 0.3]  # the new hold, not the synced one
    assert crowd.state(0).x.tolist() == group.x[:, 0].tolist()
    crowd.step()
    assert crowd.state(0).x.tolist() == group.x[:, 0].tolist()  # and the new state


def test_one_robots_fault_leaves_the_others_untouched():
    settings = fleet.FleetSettings(odometry_every=10)
    specs = specs_of(['diff_drive'] * 3)
    crowd = fleet.Fleet(specs, settings)
    lone = [alone(s, settings) for s in specs]
    for i, sim in enumerate(lone):
        u = np.array([0.2, 0.3 + 0.1 * i])
        sim.hold(u)
        with crowd.robot(i) as member:
            member.hold(u)
    for _ in range(50):
        crowd.step()
        for sim in lone:
            sim.step()
    with crowd.robot(1) as broken:
        x = broken.x.copy()
        x[3] = math.inf  # a diverged speed
        broken.x = x
    assert crowd.step() == [1]
    assert 'non-finite' in crowd.state(1).fault
    for _ in range(100):
        assert crowd.step() == []
        for k in (0, 2):
            lone[k].step()
    lone[0].step()
    lone[2].step()
    for k in (0, 2):
        assert crowd.state(k).x.tolist() == lone[k].x.tolist()
    with crowd.robot(1) as broken:
        broken.reset()
    crowd.step()
    assert crowd.state(1).fault == '' and math.isfinite(crowd.state(1).x[3])


def test_the_brake_is_the_single_simulators_brake():
    settings = fleet.FleetSettings(command_timeout=0.05, timeout_behavior='brake')
    specs = specs_of(['diff_drive', 'diff_drive_dc_motor'])
    crowd = fleet.Fleet(specs, settings)
    lone = [alone(s, settings) for s in specs]
    for i, sim in enumerate(lone):
        sim.hold(sim.high * 0.5)
        with crowd.robot(i) as member:
            member.hold(member.high * 0.5)
    for _ in range(50):  # driving; then the command goes stale and the watchdog brakes
        crowd.step()
        for sim in lone:
            sim.step()
    driving = [abs(sim.x[3]) for sim in lone]
    for _ in range(250):
        crowd.step()
        for sim in lone:
            sim.step()
    for i, sim in enumerate(lone):
        assert np.allclose(crowd.state(i).x, sim.x, rtol=1e-9, atol=1e-12)
        assert abs(crowd.state(i).x[3]) < 0.2 * driving[i]  # it did brake


# --- the cmd_vel control law over a group ----------------------------------------------------
def test_the_group_controller_is_the_scalar_controller():
    masses = (3.0, 4.0, 6.5, 9.0)
    robots = [models.create('diff_drive', mass=m, cog_offset=0.01 * k, coulomb_friction=0.02)
              for k, m in enumerate(masses)]
    axes = [[axis_settings(m, a, {}, reachable_velocity(m, a)) for a in range(3)]
            for m in robots]
    group = GroupController(robots, axes)
    scalar = [InverseDynamicsController(m, [a.gain for a in ax], [a.integral_gain for a in ax])
              for m, ax in zip(robots, axes)]
    refs = [TwistReference([a.limits for a in ax]) for ax in axes]
    rng = np.random.default_rng(7)
    x = np.array([m.moving_state((rng.uniform(-1, 1), 0.0, rng.uniform(-2, 2)))
                  for m in robots]).T
    group.reference = np.array([c.controllable for c in scalar]).T * \
        group.twist(x)
    for r, c, col in zip(refs, scalar, group.reference.T):
        r.reset(col)
    for tick in range(200):
        target = np.array([[rng.uniform(-0.8, 0.8), 0.0, rng.uniform(-1.5, 1.5)]
                           for _ in robots]).T if tick % 50 == 0 else target
        group.update_reference(target, 1e-3)
        twist = group.twist(x)
        u = group.compute(x, twist, 1e-3)
        for j, (r, c) in enumerate(zip(refs, scalar)):
            r.update(target[:, j] * c.controllable, 1e-3)
            expected = c.compute(x[:, j], r.value, r.rate, 1e-3)
            assert np.allclose(group.reference[:, j], r.value, rtol=1e-12, atol=1e-15)
            assert np.allclose(u[:, j], expected, rtol=1e-9, atol=1e-12), tick
        x = batch.Batch(robots).advance(x, u, 1e-3, 'rk4')


def test_a_group_controller_refuses_what_it_is_not_exact_for():
    robot = models.create('omni3')
    axes = [axis_settings(robot, a, {}, reachable_velocity(robot, a)) for a in range(3)]
    with pytest.raises(ValueError, match='omni3'):
        GroupController([robot], [axes])


def test_the_grid_tool_writes_a_fleet_file_the_fleet_reads(tmp_path, capsys):
    from mr_dynamics.tools import fleet_grid
    out = tmp_path / 'grid.yaml'
    assert fleet_grid.main(['4', '--robot', robot_file('diff_drive'), '--spacing', '3',
                            '-o', str(out)]) == 0
    specs = fleet.read_fleet_file(str(out))
    assert [s.initial_pose for s in specs] == [(0.0, 0.0, 0.0), (3.0, 0.0, 0.0),
                                               (0.0, 3.0, 0.0), (3.0, 3.0, 0.0)]
    assert fleet_grid.main(['0', '--robot', robot_file('diff_drive')]) == 2
    assert 'count = 0' in capsys.readouterr().err


def test_a_groups_bridge_ticks_are_each_robots_own():
    """cmd_vel fresh, then stale for some robots: the group drives each as it would alone."""
    robots = [models.create('diff_drive', mass=m) for m in (3.0, 4.5, 6.0)]
    axes = [[axis_settings(m, a, {}, reachable_velocity(m, a)) for a in range(3)]
            for m in robots]
    group = GroupController(robots, axes)
    alone = [GroupController([m], [ax]) for m, ax in zip(robots, axes)]
    targets = np.array([[0.4, -0.3, 0.2], [0.0, 0.0, 0.0], [0.5, 1.0, -0.8]])
    group.target[:] = targets * group.controllable
    for j, c in enumerate(alone):
        c.target[:] = targets[:, j:j + 1] * c.controllable
    x = np.array([m.default_state() for m in robots]).T
    stale_from = (400, 250, 10_000)  # robot 2 stays fresh: the others brake to a stop
    commanded = []
    for tick in range(900):
        fresh = np.array([tick < end for end in stale_from])
        control = group.control(x, fresh, 1e-3)
        assert control is not None
        driven, u = control
        for j, c in enumerate(alone):
            own = c.control(x[:, j:j + 1], fresh[j:j + 1], 1e-3)
            assert (own is not None) == bool(driven[j]), (tick, j)
            if own is not None:
                assert own[1][:, 0].tolist() == u[:, j].tolist(), (tick, j)
        commanded.append(driven.copy())
        x = batch.Batch(robots).advance(x, np.where(driven, u, 0.0), 1e-3, 'rk4')
    last = np.array(commanded).sum(axis=0)
    assert last[2] == 900 and last[0] < 900 and last[1] < last[0]  # the stale ones stopped
    assert np.abs(x[3:5, :2]).max() < 1e-3 and abs(x[3, 2] - targets[0, 2]) < 0.01


@pytest.mark.parametrize('field, value, named', [
    ('odometry_every', 0, 'odometry_every = 0'), ('odometry_every', -1, 'odometry_every = -1'),
    ('command_timeout', math.inf, 'command_timeout = inf'), ('dt', 1e-10, 'below 1 ns'),
    ('dt', 0.0, 'dt = 0.0'), ('method', 'rk5', "method = 'rk5'"),
    ('timeout_behavior', 'stop', "timeout_behavior = 'stop'"),
])
def test_bad_fleet_settings_are_refused_naming_the_field(field, value, named):
    with pytest.raises(ValueError, match=re.escape(named)):
        fleet.FleetSettings(**{field: value})
