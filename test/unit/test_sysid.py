# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The SysId experiments: which tests, their inputs, and the safety stop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import bags, models, sysid
from mr_dynamics.simulation import Simulation


def run(model, test, seconds):
    """Body twist after ``seconds`` of ``test`` on ``model`` (pure simulation)."""
    sim = Simulation(model, model.wheel_joint_names, 1e-3)
    for k in range(int(seconds * 1000)):
        sim.hold(test.command(k * 1e-3))
        sim.step()
    return model.body_twist(sim.x, sim.applied_input())


def test_diff_drive_gets_eight_tests_with_sysid_defaults():
    dc = models.create('diff_drive', actuator='dc_motor')
    tests = {t.name: t for t in sysid.standard_tests(dc)}
    assert sorted(tests) == sorted(f'{kind}-{motion}' for kind in sysid.KINDS
                                   for motion in ('forward', 'backward', 'rotation-forward',
                                                  'rotation-backward'))
    assert tests['quasistatic-forward'].command(2.5).tolist() == [2.5, 2.5]  # 1 V/s
    assert tests['dynamic-backward'].command(0.1).tolist() == [-7.0, -7.0]  # 7 V
    assert tests['dynamic-rotation-forward'].command(0.0).tolist() == [-7.0, 7.0]
    assert tests['quasistatic-forward'].command(-1.0).tolist() == [0.0, 0.0]
    torque = models.create('diff_drive')
    ramp = {t.name: t for t in sysid.standard_tests(torque)}['quasistatic-forward']
    step = {t.name: t for t in sysid.standard_tests(torque)}['dynamic-forward']
    assert ramp.rate == 0.5 and step.step == pytest.approx(0.5 * torque.input_limits()[1][0])


@pytest.mark.parametrize('kind, params', [('diff_drive', {'cog_offset': 0.0}),
                                           ('diff_drive_slip', {'cog_offset': 0.0}),
                                           ('omni3', {}), ('mecanum4', {})])
def test_the_directions_move_straight_and_turn_on_the_spot(kind, params):
    """(A centre of mass off the axle would make the spin push the robot: m b ω².)"""
    model = models.create(kind, **params)
    tests = {t.name: t for t in sysid.standard_tests(model, step=0.3)}
    vx, vy, wz = run(model, tests['dynamic-forward'], 0.5)
    assert vx > 0.05 and abs(vy) < 1e-3 * vx and abs(wz) < 1e-3 * vx
    vx, vy, wz = run(model, tests['dynamic-rotation-forward'], 0.5)
    assert wz > 0.1 and abs(vx) < 1e-3 * wz and abs(vy) < 1e-3 * wz


def test_kinds_without_wheel_inputs_are_refused_by_name():
    for kind in ('car_like', 'unicycle', 'first_order', 'one_wheel'):
        model = models.create(kind)
        if model.inputs_drive_wheels and hasattr(model, 'inverse_kinematics'):
            continue
        with pytest.raises(ValueError, match=kind):
            sysid.standard_tests(model)


@pytest.mark.parametrize('field', ['ramp', 'step', 'duration'])
@pytest.mark.parametrize('value', [0.0, -1.0, math.nan, math.inf])
def test_bad_test_sizes_are_refused(field, value):
    with pytest.raises(ValueError, match=f'{field} = '):
        sysid.standard_tests(models.create('diff_drive'), **{field: value})


def test_safety_limits_name_what_stopped_the_test():
    limits = sysid.SafetyLimits(max_distance=2.0, max_speed=1.0, max_turn_rate=3.0)
    assert limits.reason(1.9, 0.9, -2.9) == ''
    assert 'distance 2.10 m > max_distance 2 m' in limits.reason(2.1, 0.0, 0.0)
    assert 'speed 1.20 m/s' in limits.reason(0.0, -1.2, 0.0)
    assert 'turn rate 3.50 rad/s' in limits.reason(0.0, 0.0, 3.5)
    assert np.isinf(sysid.SafetyLimits().max_speed)


def test_interval_means_keep_the_integral_of_the_held_command():
    commands = [(0.0, [1.0, 0.0]), (0.015, [3.0, 2.0]), (0.02, [-1.0, 4.0])]
    t = np.array([-0.01, 0.0, 0.01, 0.02, 0.03])
    means = sysid.interval_means(t, commands, 2)
    assert np.allclose(means, [[0.0, 0.0], [1.0, 0.0], [2.0, 1.0], [-1.0, 4.0], [-1.0, 4.0]])


def test_record_from_a_bag_maps_joints_by_name_and_holds_commands(tmp_path):
    """A bag written from a pure simulation, joints listed in another order than the model's."""
    store = bags.typestore()
    model = models.create('diff_drive')
    sim = Simulation(model, model.wheel_joint_names, 1e-3, odometry_every=10)
    writer = bags.BagWriter(tmp_path / 'run', store=store)
    joint_type, command_type = 'sensor_msgs/msg/JointState', 'mr_dynamics_msgs/msg/WheelCommand'
    writer.add_topic('/joint_states', joint_type, [])
    writer.add_topic('/applied_commands', command_type, [])
    Time, Header = store.types['builtin_interfaces/msg/Time'], store.types['std_msgs/msg/Header']

    def header(ns):
        return Header(Time(ns // 10**9, ns % 10**9), '')
    expected = []
    for k in range(1000):
        if k % 50 == 0:  # a new command every 50 ms, from the step it acts on
            sim.hold(np.array([0.1 + k * 1e-4, 0.3 - k * 1e-4]))
            msg = store.types[command_type](header(sim.time_ns), 0, list(sim.command_names()),
                                            sim.command.copy())
            writer.write('/applied_commands', sim.time_ns, bytes(store.serialize_cdr(
                msg, command_type)))
        sim.step()
        if sim.step_count % 10 == 0:
            speeds = sim.model.wheel_speeds(sim.x)
            angles = sim.model.wheel_positions(sim.x)
            torques = model.wheel_torques(sim.x, sim.applied_input())
            msg = store.types[joint_type](header(sim.time_ns), list(reversed(sim.joint_names)),
                                          angles[::-1].copy(), speeds[::-1].copy(),
                                          torques[::-1].copy())
            writer.write('/joint_states', sim.time_ns, bytes(store.serialize_cdr(
                msg, joint_type)))
            expected.append((sim.time_ns * 1e-9, speeds, torques, sim.applied_input()))
    writer.close()
    record = sysid.record_from_bag(tmp_path / 'run', model, model.wheel_joint_names,
                                   speeds_from='velocities')
    assert record.t.tolist() == pytest.approx([e[0] for e in expected])
    assert np.array_equal(record.wheel_speeds, np.array([e[1] for e in expected]))
    # From the positions (the default): each interval's mean speed, at its midpoint, close to
    # the mean of the true speeds at its ends.
    counted = sysid.record_from_bag(tmp_path / 'run', model, model.wheel_joint_names)
    assert np.allclose(counted.t, 0.5 * (record.t[1:] + record.t[:-1]))
    ends = 0.5 * (record.wheel_speeds[1:] + record.wheel_speeds[:-1])
    assert np.abs(counted.wheel_speeds - ends).max() < 2e-3 * np.abs(ends).max()
    # Commands change at multiples of 50 ms, samples every 10 ms: each interval holds one,
    # the one held from the interval's start.
    held = np.array([[0.1 + 5e-3 * m, 0.3 - 5e-3 * m] for m in
                     (min(int(round(e[0] * 1000)) // 50, 19) for e in expected)])
    assert np.allclose(record.u, held, atol=1e-12)
    assert record.twist is None and record.name == 'run'
    # The efforts, by joint name, at the stamps, under the command held at each.
    for read in (record, counted):
        assert np.array_equal(read.effort, np.array([e[2] for e in expected]))
        assert read.drive_t.tolist() == pytest.approx([e[0] for e in expected])
        assert np.array_equal(read.drive_u, np.array([e[3] for e in expected]))
        assert read.current is None  # no robot_state in the bag
    with pytest.raises(ValueError, match='needs /robot1/joint_states'):
        sysid.record_from_bag(tmp_path / 'run', model, model.wheel_joint_names, '/robot1')


def test_samples_beyond_what_the_commands_support_are_left_out():
    samples = [(t / 100, [0.0]) for t in range(0, 100)]
    commands = [(0.2, [1.0]), (0.3, [1.0]), (0.35, [0.0])]
    kept = [s[0] for s in sysid._supported(samples, commands)]
    assert kept[0] == 0.2 and kept[-1] == 0.45  # the last command plus the longest gap, 0.1 s
