# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Robots added to and removed from a running fleet: files, refusals, the same doubles."""

from __future__ import annotations

import os

import numpy as np
import pytest

from mr_dynamics import fleet, stability
from mr_dynamics.simulation import Simulation

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROBOTS = os.path.join(ROOT, 'config', 'robots')
SETTINGS = fleet.FleetSettings(odometry_every=5, command_timeout=0.05)


def robot_file(kind: str) -> str:
    return os.path.join(ROBOTS, f'{kind}.yaml')


def lone(robot: fleet.Robot, pose: tuple[float, float, float]) -> Simulation:
    """Return the robot alone, from sim time 0, with the fleet's settings."""
    s = SETTINGS
    return Simulation(robot.model, robot.joints, s.dt, s.method, s.command_timeout, pose,
                      velocity_servo_gain=0.0, odometry_every=s.odometry_every,
                      timeout_behavior=s.timeout_behavior,
                      speed_limit=stability.speed_bound(robot.model), sensors=s.sensors)


# --- reading a robot to spawn ---------------------------------------------------------------
def test_a_robot_is_read_from_a_path_a_file_uri_or_its_text():
    path = robot_file('omni3')
    with open(path, encoding='utf-8') as stream:
        text = stream.read()
    robots = [fleet.read_robot(uri=path), fleet.read_robot(uri='file://' + path),
              fleet.read_robot(text=text), fleet.read_robot(uri=path, text='ignored: [')]
    assert {r.model.kind for r in robots} == {'omni3'}
    assert [r.source for r in robots] == [path, path, 'resource_string', path]
    assert robots[0].model.params == robots[2].model.params
    assert robots[0].joints == robots[2].joints and len(robots[0].joints) == 3


@pytest.mark.parametrize('uri, text, reason, named', [
    ('', '', 'no_resource', 'both empty'),
    ('http://example.com/r.yaml', '', 'format', 'http://'),
    ('package://mr_dynamics/config/robots/omni3.yaml', '', 'format', 'package://'),
    (os.path.join(ROBOTS, 'omni3.urdf'), '', 'format', 'omni3.urdf'),
    (os.path.join(ROBOTS, 'missing.yaml'), '', 'parse', 'missing.yaml'),
    ('', '<robot name="r"><link name="base_link"/></robot>', 'format', 'resource_string'),
    ('', '/**: {ros__parameters: {model: [kind', 'parse', 'not valid YAML'),
    ('', '/**: {ros__parameters: {model: {kind: omni3, mass: -1.0}}}', 'parse', 'mass'),
    ('', '/**: {ros__parameters: {model: {kind: tank}}}', 'parse', 'tank'),
    ('', '/**: {ros__parameters: {model: {kind: omni3}, joints: [a]}}', 'parse', 'joints'),
    # Malformed values of every type: named, never a TypeError out of the service.
    ('', '/**: {ros__parameters: {model: {kind: diff_drive}, joints: 3}}', 'parse', 'joints = 3'),
    ('', '/**: {ros__parameters: {model: {kind: diff_drive}, joints: [[a], [b]]}}', 'parse',
     'joints'),
    ('', '/**: {ros__parameters: {model: {kind: diff_drive}, joints: ab}}', 'parse', "'ab'"),
    ('', '/**: {ros__parameters: {model: {kind: diff_drive}, joints: {a: 1, b: 2}}}', 'parse',
     'joints'),
    ('', '/**: {ros__parameters: {model: {kind: [x]}}}', 'parse', "model.kind = ['x']"),
    ('', '/**: {ros__parameters: {model: {kind: {a: 1}}}}', 'parse', 'model.kind'),
    ('', '/**: {ros__parameters: {model: {kind: diff_drive, 1: 2}}}', 'parse', 'key 1'),
    ('', '/**: {ros__parameters: {model: {kind: diff_drive, motor: {1: 2}}}}', 'parse',
     'model.motor: key 1'),
    ('', '/**: {ros__parameters: {model: {kind: diff_drive, terrain: [ice]}}}', 'parse',
     'terrain'),
])
def test_a_bad_robot_is_refused_with_the_reason_the_source_and_the_field(uri, text, reason,
                                                                         named):
    with pytest.raises(fleet.SpawnError) as refused:
        fleet.read_robot(uri=uri, text=text)
    assert refused.value.reason == reason
    assert named in str(refused.value)


def test_spawning_refuses_bad_and_taken_names_and_kinds_a_fleet_cannot_step():
    crowd = fleet.Fleet([fleet.RobotSpec('a', robot_file('diff_drive'))], SETTINGS)
    robot = fleet.read_robot(uri=robot_file('diff_drive'))
    for name, reason in (('a', 'name_taken'), ('', 'name_invalid'), ('9x', 'name_invalid'),
                         ('a/b', 'name_invalid')):
        with pytest.raises(fleet.SpawnError) as refused:
            crowd.add(name, robot, (0.0, 0.0, 0.0))
        assert refused.value.reason == reason and repr(name) in str(refused.value)
    with pytest.raises(fleet.SpawnError) as refused:
        crowd.add('car', fleet.read_robot(uri=robot_file('car_like')), (0.0, 0.0, 0.0))
    assert refused.value.reason == 'kind' and 'car_like' in str(refused.value)
    assert crowd.names == ('a',) and crowd.spawned == []
    assert crowd.unique_name() == 'robot1'
    crowd.add('robot1', robot, (1.0, 0.0, 0.0))
    assert crowd.unique_name() == 'robot2' and crowd.unique_name('a') == 'a1'


# --- the same doubles as alone ----------------------------------------------------------------
def drive(crowd: fleet.Fleet, lone_sims: dict[str, Simulation], steps: int,
          rng: np.random.Generator, hold_first: bool = True) -> None:
    """
    Step the fleet and the lone robots together, new commands every 40 steps.

    Each stays fresh (timeout 50 steps): the watchdog's brake is equal only within rounding.
    Without ``hold_first`` the commands held before go on until step 40.
    """
    for step in range(steps):
        if step % 40 == 0 and (step or hold_first):
            for name, sim in lone_sims.items():
                u = rng.uniform(np.maximum(sim.low, -1.0), np.minimum(sim.high, 1.0))
                sim.hold(u)
                with crowd.robot(crowd.index(name)) as member:
                    member.hold(u)
        assert crowd.step() == []
        for sim in lone_sims.values():
            assert sim.step()


def held(crowd: fleet.Fleet) -> dict[str, tuple[list[float], int | None]]:
    """Each robot's held command and its time [ns]."""
    return {name: (crowd.state(i).command.tolist(), crowd.state(i).command_time_ns)
            for i, name in enumerate(crowd.names)}


def assert_same_doubles(crowd: fleet.Fleet, lone_sims: dict[str, Simulation]) -> None:
    assert set(crowd.names) == set(lone_sims)
    for name, sim in lone_sims.items():
        member = crowd.state(crowd.index(name))
        assert member.x.tolist() == sim.x.tolist(), name
        assert member.command.tolist() == sim.command.tolist(), name


def test_spawned_and_remaining_robots_follow_the_same_doubles_as_alone():
    specs = [fleet.RobotSpec('a', robot_file('diff_drive'), (0.0, 0.0, 0.0)),
             fleet.RobotSpec('b', robot_file('unicycle'), (1.0, 2.0, 0.5)),
             fleet.RobotSpec('c', robot_file('diff_drive'), (-1.0, 0.5, -1.0))]
    crowd = fleet.Fleet(specs, SETTINGS)
    lone_sims = {s.name: lone(fleet.read_robot(uri=s.robot), s.initial_pose) for s in specs}
    rng = np.random.default_rng(5)
    drive(crowd, lone_sims, 123, rng)

    # One of a kind already there (it joins that group), one of a new kind (a new group).
    groups = len(crowd.groups)
    before = held(crowd)
    for name, kind, pose in (('d', 'diff_drive', (3.0, 0.0, 0.2)),
                             ('e', 'omni3', (0.0, -3.0, 1.0))):
        robot = fleet.read_robot(uri=robot_file(kind))
        index = crowd.add(name, robot, pose)
        assert crowd.names[index] == name and crowd.state(index).time_ns == crowd.time_ns
        assert crowd.state(index).x.tolist() == lone(robot, pose).x.tolist()  # at rest there
        lone_sims[name] = lone(robot, pose)
    assert len(crowd.groups) == groups + 1 and crowd.spawned == ['d', 'e']
    assert {n: c for n, c in held(crowd).items() if n in before} == before  # kept
    drive(crowd, lone_sims, 30, rng, hold_first=False)  # on the commands held before
    assert_same_doubles(crowd, lone_sims)
    assert sorted(len(g.members) for g in crowd.groups) == [1, 1, 3]
    assert sorted(i for p in range(SETTINGS.odometry_every)
                  for i in crowd.robots_of_phase(p)) == list(range(5))
    drive(crowd, lone_sims, 257, rng)
    assert_same_doubles(crowd, lone_sims)
    assert crowd.state(crowd.index('e')).x[3] != 0.0  # it moved

    before = held(crowd)
    crowd.remove('a')  # a file's robot: the others keep their state and commands
    crowd.remove('e')  # the last of its kind: its group goes
    del lone_sims['a'], lone_sims['e'], before['a'], before['e']
    assert held(crowd) == before
    drive(crowd, lone_sims, 30, rng, hold_first=False)
    assert_same_doubles(crowd, lone_sims)
    assert crowd.names == ('b', 'c', 'd') and crowd.spawned == ['d'] and len(crowd.groups) == 2
    with pytest.raises(KeyError, match='a'):
        crowd.index('a')
    drive(crowd, lone_sims, 211, rng)
    assert_same_doubles(crowd, lone_sims)


def test_a_spawned_robot_resets_to_its_spawn_pose_and_a_time_restart_keeps_states():
    crowd = fleet.Fleet([fleet.RobotSpec('a', robot_file('diff_drive'))], SETTINGS)
    for _ in range(30):
        crowd.step()
    pose = (2.0, -1.0, 0.4)
    i = crowd.add('s', fleet.read_robot(uri=robot_file('diff_drive')), pose)
    with crowd.robot(i) as sim:
        sim.hold(sim.high * 0.5)
    for _ in range(20):
        crowd.step()
    moved = crowd.state(i).x.copy()
    assert moved[3] > 0.0
    crowd.restart_time()
    assert crowd.time_ns == 0 and crowd.state(i).time_ns == 0
    assert crowd.state(i).x.tolist() == moved.tolist()
    crowd.reset()
    assert crowd.state(i).model.pose(crowd.state(i).x) == pose
    assert crowd.state(i).x[3] == 0.0


def test_a_robot_keeps_its_phase_for_life_and_a_spawned_one_takes_the_quietest():
    specs = [fleet.RobotSpec(f'r{k}', robot_file('diff_drive')) for k in range(7)]
    crowd = fleet.Fleet(specs, SETTINGS)  # 5 phases: r0..r4 at 0..4, r5 at 0, r6 at 1
    assert [crowd.phase(i) for i in range(7)] == [0, 1, 2, 3, 4, 0, 1]
    crowd.remove('r0')  # phase 0 now has r5 only, phases 2, 3, 4 one each
    assert {crowd.names[i]: crowd.phase(i) for i in range(6)} == {
        'r1': 1, 'r2': 2, 'r3': 3, 'r4': 4, 'r5': 0, 'r6': 1}
    crowd.remove('r3')  # phase 3 empty: the next robot goes there
    index = crowd.add('new', fleet.read_robot(uri=robot_file('diff_drive')), (0.0, 0.0, 0.0))
    assert crowd.phase(index) == 3
    assert sorted(len(crowd.robots_of_phase(p)) for p in range(5)) == [1, 1, 1, 1, 2]
    for phase in range(5):  # the group's columns agree with the fleet's phases
        assert all(crowd.phase(i) == phase for i in crowd.robots_of_phase(phase))
