# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The ROS-free simulation core: held commands, timeout, servo, faults, encoder odometry."""

from __future__ import annotations

import copy
import math
import re

import numpy as np
import pytest

from mr_dynamics import models, simulation
from mr_dynamics.odometry import EncoderOdometry
from mr_dynamics.simulation import CommandError, Simulation
from mr_dynamics.wheel_servo import WheelServo

JOINTS = ('left_wheel_joint', 'right_wheel_joint')


def make(kind='diff_drive', **kwargs):
    params = kwargs.pop('params', {})
    return Simulation(models.create(kind, **params), JOINTS, 1e-3, **kwargs)


def test_sim_time_is_steps_times_dt():
    sim = make()
    for _ in range(1234):
        sim.step()
    assert sim.time_ns == 1_234_000_000


def test_command_timeout_coasts_with_zero_input():
    sim = make(command_timeout=0.1, timeout_behavior='coast')
    sim.hold(np.array([0.2, 0.2]))
    for _ in range(100):
        sim.step()
    assert sim.applied_input().tolist() == [0.2, 0.2]
    sim.step()
    assert sim.applied_input().tolist() == [0.0, 0.0]


def test_parse_command_by_name_order_and_errors():
    sim = make()
    sim.hold(np.array([0.1, 0.2]))
    assert sim.parse_command([0.5], ['right_wheel_joint']).tolist() == [0.1, 0.5]
    with pytest.raises(CommandError, match=r"unknown joint 'middle'"):
        sim.parse_command([0.5], ['middle'])
    with pytest.raises(CommandError, match=r'\[left_wheel_joint\] = nan'):
        sim.parse_command([math.nan, 0.0])
    with pytest.raises(CommandError, match='1 values, expected 2'):
        sim.parse_command([0.0])
    with pytest.raises(CommandError, match='given twice'):
        sim.parse_command([0.0, 1.0], JOINTS[:1] * 2)


def test_saturation_is_counted():
    sim = make(params={'torque': {'effort_limit': 1.0}})
    assert sim.hold(np.array([3.0, 0.5])) == 1
    assert sim.command.tolist() == [1.0, 0.5] and sim.saturated_count == 1


def cruising(timeout_behavior, **params):
    """A diff drive at 0.5 m/s whose command has just gone stale."""
    sim = make(params=params, command_timeout=0.1, timeout_behavior=timeout_behavior)
    sim.x = np.array([0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    return sim


def distance_until_stopped(sim, seconds=3.0):
    start = sim.x[0]
    for _ in range(int(seconds / sim.dt)):
        sim.step()
    return sim.x[0] - start, sim.x[3]


def test_watchdog_brakes_to_a_stop_within_the_effort_limit():
    braked = cruising('brake', torque={'effort_limit': 0.5})
    u = braked.applied_input()
    assert u.tolist() == [-0.5, -0.5]  # saturated at the limit, opposing the wheel speed
    distance, speed = distance_until_stopped(braked)
    # Both wheels at the limit decelerate at 2 τ_max / (r m_v), m_v = m + 2 I_0/r², so the
    # stopping distance is v² r m_v / (4 τ_max); viscous friction shortens it a little.
    m_v = 4.0 + 2 * 1.275e-3 / 0.05 ** 2
    at_limit = 0.5 ** 2 * 0.05 * m_v / (4 * 0.5)
    assert 0.85 * at_limit < distance < 1.001 * at_limit
    assert abs(speed) < 1e-3
    coasted, _ = distance_until_stopped(cruising('coast'))
    assert coasted > 5 * distance


def test_brake_leaves_the_steering_alone_and_stops_the_car():
    sim = Simulation(models.create('car_like'), ('rear_wheel_joint', 'front_steering_joint'),
                     1e-3, command_timeout=0.1)
    sim.x = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    u = sim.applied_input()
    assert u[0] < 0.0 and u[1] == 0.0
    for _ in range(3000):
        sim.step()
    assert abs(sim.model.body_twist(sim.x)[0]) < 1e-3


@pytest.mark.parametrize('kind', models.KINDS)
def test_brake_from_the_state_list_equals_the_array_brake(kind):
    """The every-step brake (lists) gives the doubles of the servo's array arithmetic."""
    model = models.create(kind)
    servo = WheelServo(model)
    if not servo.inputs:  # kinematic kinds: no actuator, the watchdog gives zero input
        assert model.actuator_kind == 'none'
        return
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = model.default_state() + rng.normal(0.0, 3.0, model.default_state().size)
        speeds = model.wheel_speeds(x)
        assert model.wheel_speed_list(x.tolist()) == speeds.tolist()
        u = np.zeros(len(model.input_names))
        u[servo.inputs] = np.clip(-servo.gains * speeds[:len(servo.inputs)],
                                  servo.low[servo.inputs], servo.high[servo.inputs])
        assert servo.brake_inputs(x.tolist()) == u.tolist()
        assert any(u)  # a moving robot is braked


@pytest.mark.parametrize('params', [{'coulomb_friction': 0.02},
                                    {'actuator': 'dc_motor', 'coulomb_friction': 0.02}])
def test_pi_velocity_servo_has_no_steady_state_lag(params):
    sim = make(params=params, command_timeout=10.0)
    sim.hold_velocity(np.array([6.0, 8.0]))
    for _ in range(3000):
        sim.step()
    # A proportional-only servo would lag by load / gain; the integral removes it.
    np.testing.assert_allclose(sim.model.wheel_speeds(sim.x), [6.0, 8.0], rtol=1e-4)


def test_derived_servo_gain_gives_the_time_constant():
    sim = make(command_timeout=10.0, velocity_servo_time_constant=0.05)
    model = sim.model
    # Straight line, both wheels: m_v r²/2 + I_0 per wheel sees b = 1 / that.
    inertia_per_wheel = (4.0 + 2 * 1.275e-3 / 0.05 ** 2) * 0.05 ** 2 / 2
    # The left wheel alone also turns the robot, so it sees less than the straight-line
    # inertia: the derived gain lies between I_0/τ and the straight-line value.
    assert np.all(sim.servo.gains < inertia_per_wheel / 0.05)
    assert np.all(sim.servo.gains > 1.275e-3 / 0.05)
    sim.hold_velocity(np.array([5.0, 5.0]))
    for _ in range(10):
        sim.step()
    early = model.wheel_speeds(sim.x)[0]
    assert 0.5 < early < 1.5  # about 5 (1 - exp(-0.01/0.05)) = 0.9 for a first-order start


def test_velocity_commands_can_be_refused():
    with pytest.raises(CommandError, match='velocity_servo_gain'):
        make(velocity_servo_gain=0.0).hold_velocity(np.array([1.0, 1.0]))
    car = Simulation(models.create('car_like'), ('rear_wheel_joint', 'front_steering_joint'),
                     1e-3)
    with pytest.raises(CommandError, match='one actuated input per wheel joint'):
        car.hold_velocity(np.array([1.0, 0.0]))


def test_anchor_restarts_the_timeline_and_drops_the_held_command():
    sim = make(command_timeout=10.0)
    sim.hold(np.array([0.2, 0.2]))
    sim.anchor(7_000_000_000)
    assert sim.time_ns == 7_000_000_000 and sim.command_stale
    sim.step()
    assert sim.time_ns == 7_001_000_000


def test_odometry_goes_on_across_an_anchor():
    # A unicycle at 0.2 m/s for 25 steps, then (anchored at step 25) 0.5 m/s: the first
    # odometry reading after the anchor spans the 15 steps since the reading at step 20.
    sim = make('unicycle', command_timeout=10.0, odometry_every=10)
    sim.hold(np.array([0.2, 0.0]))
    for _ in range(25):
        sim.step()
    sim.anchor(0)
    sim.hold(np.array([0.5, 0.0]))
    for _ in range(10):
        sim.step()
    assert sim.odometry_twist[0] == pytest.approx((5 * 0.2 + 10 * 0.5) / 15, rel=1e-9)


def test_speed_beyond_the_physical_bound_is_a_fault():
    sim = make(command_timeout=10.0, speed_limit=0.3)
    sim.hold(np.array([1.0, 1.0]))
    ok = [sim.step() for _ in range(2000)]
    assert not all(ok) and 'beyond the physical bound 0.3' in sim.fault
    sim.reset()
    assert sim.step() and not sim.fault


@pytest.mark.parametrize('pose', [(math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (0.0, 0.0)])
def test_bad_initial_pose_is_refused(pose):
    with pytest.raises(ValueError, match='initial_pose'):
        make(initial_pose=pose)


def test_non_finite_state_faults_and_reset_recovers():
    sim = make('first_order', params={'linear_time_constant': 1e-5}, command_timeout=10.0)
    sim.hold(np.array([1.0, 0.0]))
    ok = [sim.step() for _ in range(3000)]
    assert not all(ok) and 'non-finite' in sim.fault and 'v' in sim.fault
    assert np.all(np.isfinite(sim.x))
    sim.reset()
    assert sim.step() and not sim.fault


def _diverging_first_order():
    sim = make('first_order', params={'linear_time_constant': 1e-5}, command_timeout=10.0)
    return sim, np.array([1.0, 0.0])


def _too_fast_diff_drive():
    return make(command_timeout=10.0, speed_limit=0.3), np.array([1.0, 1.0])


def _fallen_one_wheel():
    model = models.create('one_wheel')
    sim = Simulation(model, model.wheel_joint_names, 1e-3, command_timeout=10.0)
    x = sim.x.copy()
    x[model.state_names.index('lean')] = math.radians(85.0)
    sim.x = x
    return sim, np.zeros(2)


def _spinning_first_order():
    # ω diverges; a stage's yaw becomes inf, and cos(inf) raises (math domain error).
    sim = make('first_order', params={'angular_time_constant': 1e-5}, command_timeout=10.0)
    return sim, np.array([0.0, 1.0])


@pytest.mark.parametrize('faulting', [_diverging_first_order, _spinning_first_order,
                                      _too_fast_diff_drive, _fallen_one_wheel])
def test_a_fault_stops_every_later_step_even_under_a_fresh_command(faulting):
    sim, command = faulting()
    sim.hold(command)
    while sim.step():
        assert sim.step_count < 3000, 'no fault'
    count, state, fault = sim.step_count, sim.x.copy(), sim.fault
    assert fault and not any(sim.step() for _ in range(10))  # the held command, still fresh
    sim.hold(command * 0.5)  # nor does a new one restart a faulted simulation
    assert not sim.step() and sim.fault == fault
    assert sim.step_count == count and np.array_equal(sim.x, state)
    sim.reset()
    assert sim.step() and not sim.fault


@pytest.mark.parametrize('duplicate', [copy.copy, copy.deepcopy])
def test_a_copy_steps_itself_and_not_the_original(duplicate):
    sim = make(command_timeout=10.0, odometry_every=3)
    sim.hold(np.array([0.3, 0.2]))
    for _ in range(5):
        sim.step()
    clone = duplicate(sim)
    for _ in range(50):
        clone.step()
    assert (sim.step_count, clone.step_count) == (5, 55)
    for _ in range(50):
        sim.step()
    assert sim.x.tolist() == clone.x.tolist()
    if duplicate is copy.deepcopy:  # its own odometry (a shallow copy shares the original's)
        assert clone.odometry is not sim.odometry
        assert sim.odometry.pose() == clone.odometry.pose()


@pytest.mark.parametrize('indices', [(), (2,), (0, 3), (3, 1, 2)])
def test_the_wheel_angles_are_read_at_any_number_of_indices(indices):
    assert simulation._items(indices)([0.5, 1.5, 2.5, 3.5]) == tuple(0.5 + i for i in indices)


def test_a_step_that_cannot_be_computed_is_a_fault_that_names_the_error():
    sim, command = _spinning_first_order()
    sim.hold(command)
    ok = [sim.step() for _ in range(200)]
    assert not all(ok) and 'non-finite' in sim.fault and 'math domain error' in sim.fault
    assert np.all(np.isfinite(sim.x))


@pytest.mark.parametrize('kind', [k for k in models.KINDS
                                  if models.create(k).actuator_kind != 'none'])
def test_dc_motors_with_inductance_are_servoed_to_a_wheel_speed(kind):
    model = models.create(kind, actuator='dc_motor', motor={'armature_inductance': 1e-3})
    sim = Simulation(model, model.wheel_joint_names, 1e-3, command_timeout=10.0)
    quasi_static = models.create(kind, actuator='dc_motor')
    assert len(model.state_names) > len(quasi_static.state_names)  # the currents are states
    assert np.all(sim.servo.gains > 0.0)
    if not sim.velocity_commands:  # a steered kind: not every wheel joint is driven
        return
    target = np.full(len(model.wheel_joint_names), 5.0)
    sim.hold_velocity(target)
    for _ in range(300):  # 15 servo time constants
        assert sim.step(), sim.fault
    assert sim.joint_velocities == pytest.approx(target, rel=0.05)


@pytest.mark.parametrize('field, value, message', [
    ('dt', 1e-10, 'below 1 ns'), ('command_timeout', -1.0, 'command_timeout = -1.0'),
    ('command_timeout', math.inf, 'command_timeout = inf'),
    ('command_timeout', math.nan, 'command_timeout = nan'),
    ('speed_limit', math.nan, 'speed_limit = nan'), ('speed_limit', 0.0, 'speed_limit = 0.0'),
    ('odometry_every', 0, 'odometry_every = 0'), ('odometry_every', 2.5, 'odometry_every = 2.5'),
    ('odometry_every', True, 'odometry_every = True'),
])
def test_bad_settings_are_refused_naming_the_field(field, value, message):
    settings = {'dt': 1e-3, field: value}
    dt = settings.pop('dt')
    with pytest.raises(ValueError, match=re.escape(message)):
        Simulation(models.create('diff_drive'), JOINTS, dt, **settings)


@pytest.mark.parametrize('joints', ['ab', ('left', 'left')])
def test_bad_joint_names_are_refused(joints):
    with pytest.raises(ValueError, match='joint_names'):
        Simulation(models.create('diff_drive'), joints, 1e-3)


@pytest.mark.parametrize('act, message', [
    (lambda sim: sim.hold([math.nan, 0.0]), 'hold[tau_left] = nan'),
    (lambda sim: sim.hold([0.1, math.inf]), 'hold[tau_right] = inf'),
    (lambda sim: sim.hold(None), 'hold: None is not a list of numbers'),
    (lambda sim: sim.hold(np.zeros((2, 1))), 'not a list of numbers'),
    (lambda sim: sim.hold([0.1]), 'hold: 1 values'),
    (lambda sim: sim.hold_velocity([1.0, 1.0, 1.0]), 'velocity command: 3 values'),
    (lambda sim: sim.hold_velocity([math.nan, 1.0]), 'velocity command[left_wheel_joint] = nan'),
    (lambda sim: sim.hold_velocity(None), 'velocity command: None'),
    (lambda sim: sim.teleport(math.nan, 0.0, 0.0, True), 'teleport: pose = [nan'),
    (lambda sim: sim.teleport(0.0, 0.0, math.inf, False), 'teleport: pose = [0.0, 0.0, inf]'),
    (lambda sim: setattr(sim, 'x', np.zeros(3)), 'x = [0.0, 0.0, 0.0]: diff_drive has 7'),
])
def test_a_bad_command_or_pose_is_refused_and_changes_nothing(act, message):
    sim = make(command_timeout=10.0)
    sim.hold([0.2, 0.3])
    for _ in range(20):
        sim.step()
    before = (sim.x.tolist(), sim.command.tolist(), sim.command_time_ns, sim.velocity_target,
              sim.odometry.pose(), sim.saturated_count)
    with pytest.raises(ValueError, match=re.escape(message)):
        act(sim)
    assert (sim.x.tolist(), sim.command.tolist(), sim.command_time_ns, sim.velocity_target,
            sim.odometry.pose(), sim.saturated_count) == before
    assert sim.step() and not sim.fault


@pytest.mark.parametrize('kind', models.KINDS)
def test_a_kind_with_a_fault_condition_declares_it(kind):
    overrides = models.model_class(kind).fault is not models.Model.fault
    assert models.model_class(kind).has_fault_condition == overrides


@pytest.mark.parametrize('every', [1, 20, 1000])
def test_a_fall_stops_the_step_it_happens_at_whatever_the_odometry_rate(every):
    model = models.create('one_wheel')
    sim = Simulation(model, model.wheel_joint_names, 1e-3, command_timeout=10.0,
                     odometry_every=every)
    x, lean = sim.x.copy(), model.state_names.index('lean')
    x[lean] = 0.05  # falls over in about a second
    sim.x = x
    sim.hold(np.zeros(2))
    while sim.step():
        assert sim.step_count < 20_000, 'it did not fall'
    assert 'fallen' in sim.fault
    assert math.radians(80.0) <= abs(sim.x[lean]) < math.radians(81.0)  # the first step past


def test_teleport_resets_odometry_to_the_new_pose():
    sim = make(command_timeout=10.0)
    sim.hold(np.array([0.2, 0.2]))
    for _ in range(200):
        sim.step()
    sim.teleport(1.0, 2.0, 0.5, zero_velocity=True)
    assert sim.odometry.pose() == (1.0, 2.0, 0.5)
    assert sim.model.body_twist(sim.x)[0] == 0.0


@pytest.mark.parametrize('v, omega', [(0.4, 0.0), (0.3, 1.2), (-0.2, -2.0)])
def test_encoder_odometry_is_exact_on_arcs(v, omega):
    robot = models.create('unicycle')
    sim = Simulation(robot, JOINTS, 1e-3, command_timeout=10.0)
    sim.hold(np.array([v, omega]))
    for _ in range(2000):
        sim.step()
    assert sim.odometry.pose() == pytest.approx(robot.pose(sim.x), abs=1e-9)


def test_odometry_from_coarse_readings_matches_the_arc():
    robot = models.create('unicycle')
    odom = EncoderOdometry(robot, [0.0, 0.0])
    r, a, v, w = 0.05, 0.14, 0.5, 1.0
    for k in range(1, 11):  # ten 0.1 s readings of a constant arc
        t = 0.1 * k
        odom.update(np.array([(v - a * w) * t / r, (v + a * w) * t / r]))
    assert odom.pose() == pytest.approx((math.sin(1.0) * v / w, (1 - math.cos(1.0)) * v / w,
                                         1.0), abs=1e-12)


@pytest.mark.parametrize('kind', models.KINDS)
def test_hold_refuses_a_wrong_length_naming_the_inputs_and_keeps_the_command(kind):
    model = models.create(kind)
    sim = Simulation(model, JOINTS, 1e-3)
    good = np.full(len(model.input_names), 0.01)
    sim.hold(good)
    for values in (good[:-1], np.append(good, 0.0)):
        with pytest.raises(CommandError, match=f'{len(values)} values, {kind} takes '
                                               f'{len(good)}'):
            sim.hold(values)
        assert sim.command.tolist() == sim.applied_input().tolist() == good.tolist()
