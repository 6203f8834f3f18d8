# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Identification round trips (issue 12; reference §7.2, §8.2, §8.6) on data the library makes.

Each robot is driven by :class:`Simulation` through SysId's tests (quasistatic ramps and
dynamic steps, forward and backward, straight and turning on the spot, each followed by a
coast-down), commands held for 10 ms; the wheel angles are quantised to 4096 ticks per
revolution and the speeds at the 100 Hz samples are their central differences over 10 ms,
plus seeded Gaussian noise; a DC robot's records carry its driver's wheel efforts and motor
currents at the samples, with noise. The true parameters are unlike every default.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np
import pytest

from mr_dynamics import identification, models
from mr_dynamics.identification import Record
from mr_dynamics.models import first_order
from mr_dynamics.simulation import Simulation

PHYSICS_DT = 0.0025   # [s]
STEPS_PER_SAMPLE = 4  # samples (and command updates) at 100 Hz
TICKS = 4096          # encoder ticks per revolution
SPEED_NOISE = 0.02    # [rad/s], Gaussian, on top of the quantisation
EFFORT_NOISE = 0.005  # [N·m], Gaussian, on a DC robot's measured wheel efforts
CURRENT_NOISE = 0.01  # [A], Gaussian, on its measured motor currents
TRUE_TORQUE = {'mass': 7.3, 'inertia': 0.21, 'viscous_friction': 0.011,
               'coulomb_friction': 0.04}
TRUE_MOTOR = {'motor.torque_constant': 0.026, 'motor.armature_resistance': 3.5,
              'viscous_friction': 0.03, 'coulomb_friction': 0.04}
MOTOR_NAMES = tuple(TRUE_MOTOR)
GEOMETRY = {'wheel_radius': 0.055, 'wheel_separation': 0.3, 'cog_offset': 0.02,
            'wheel_inertia': 4e-4, 'friction_smoothing': 0.05}
# K²/R and β are told apart only by the gear factor (η driving, 1/η back-driven) in the
# braking transients: with η = 0.8 and β a twentieth of the motor's damping, the 4096-tick
# encoder biases β by over 10 %; this robot's lossier gear and larger β make it measurable.
MOTOR = {'gear_ratio': 30.0, 'gear_efficiency': 0.6, 'viscous_damping': 1e-6,
         'rotor_inertia': 1e-6, 'armature_inductance': 0.0, 'voltage_limit': 12.0}

Command = Callable[[float, np.ndarray], np.ndarray]


def torque_robot(**values: float) -> models.Model:
    """Build the torque-driven diff_drive with the given (default: true) parameters."""
    return models.create('diff_drive', **{**GEOMETRY, **TRUE_TORQUE, **values})


def motor_robot(**values: float) -> models.Model:
    """Build the DC-motor diff_drive: true motor and friction, mechanical ones as given."""
    params = {**TRUE_MOTOR, **values}
    motor = {**MOTOR, 'torque_constant': params.pop('motor.torque_constant'),
             'armature_resistance': params.pop('motor.armature_resistance')}
    motor['back_emf_constant'] = motor['torque_constant']
    return models.create('diff_drive', actuator='dc_motor', motor=motor,
                         **{**GEOMETRY, 'mass': 7.3, 'inertia': 0.21, **params})


def run(model: models.Model, command: Command, duration: float, name: str,
        seed: int) -> tuple[Record, Record]:
    """Drive ``model`` with ``command(t, wheel_speeds)``: (noisy record, exact record)."""
    sim = Simulation(model, model.wheel_joint_names, PHYSICS_DT, command_timeout=1.0,
                     odometry_every=10 ** 6)
    steps = int(round(duration / PHYSICS_DT))
    angles, speeds, inputs, efforts, currents = [], [], [], [], []
    for k in range(steps + 1):
        if k % STEPS_PER_SAMPLE == 0:
            sim.hold(command(k * PHYSICS_DT, model.wheel_speeds(sim.x)))
        angles.append(model.wheel_positions(sim.x))
        speeds.append(model.wheel_speeds(sim.x))
        inputs.append(sim.command.copy())
        efforts.append(model.wheel_torques(sim.x, sim.applied_input()))
        currents.append(model.motor_currents(sim.x, sim.applied_input()))
        sim.step()
    angles, speeds, inputs = np.array(angles), np.array(speeds), np.array(inputs)
    half = STEPS_PER_SAMPLE // 2
    index = np.arange(STEPS_PER_SAMPLE, steps - half, STEPS_PER_SAMPLE)
    ticks = np.round(angles * TICKS / (2 * math.pi)) * 2 * math.pi / TICKS
    measured = (ticks[index + half] - ticks[index - half]) / (2 * half * PHYSICS_DT)
    noise = np.random.default_rng(seed)
    measured += noise.normal(0.0, SPEED_NOISE, measured.shape)
    t = index * PHYSICS_DT
    drive = {}
    if model.actuator_kind == 'dc_motor':
        drive = {'effort': np.array(efforts)[index]
                 + noise.normal(0.0, EFFORT_NOISE, measured.shape),
                 'current': np.array(currents)[index]
                 + noise.normal(0.0, CURRENT_NOISE, measured.shape)}
    return (Record(t, inputs[index], measured, name=name, **drive),
            Record(t, inputs[index], speeds[index], name=name))


def sysid_command(level: float, ramp: bool, sign: float, turn: bool, limit: float,
                  drive_time: float, model: models.Model) -> Command:
    """Command of a SysId test: ramp (level per s) or step, to drive_time or the limit."""
    stop = [drive_time]

    def command(t: float, wheels: np.ndarray) -> np.ndarray:
        _, _, yaw_rate = model.forward_kinematics(wheels)
        speed = abs(yaw_rate if turn else model.forward_kinematics(wheels)[0])
        if speed > limit:
            stop[0] = min(stop[0], t)
        if t >= stop[0]:
            return np.zeros(2)
        value = sign * (level * t if ramp else level)
        return np.array([-value, value] if turn else [value, value])
    return command


def sysid_records(model: models.Model, ramp_rate: float, step: float, ramp_time: float,
                  seed: int, turn: bool = True) -> list[tuple[Record, Record]]:
    """Run SysId's tests (the four straight ones without ``turn``), each (noisy, exact)."""
    tests = []
    for turning in ((False, True) if turn else (False,)):
        for ramp in (True, False):
            for sign in (1.0, -1.0):
                drive_time = ramp_time if ramp else 1.0
                command = sysid_command(ramp_rate if ramp else step, ramp, sign, turning,
                                        3.0 if turning else 0.6, drive_time, model)
                name = (f'{"rotation" if turning else "linear"}-'
                        f'{"ramp" if ramp else "step"}-{"forward" if sign > 0 else "backward"}')
                tests.append(run(model, command, drive_time + 1.5, name, seed + len(tests)))
    return tests


def figure_eight(model: models.Model, mean: float, swing: float, seed: int) -> Record:
    """Held-out test: mean input with a slow differential sinusoid (a figure-eight path)."""
    def command(t: float, _wheels: np.ndarray) -> np.ndarray:
        turn = swing * math.sin(2 * math.pi * t / 8.0) * min(t, 1.0)
        return np.array([mean * min(t, 1.0) - turn, mean * min(t, 1.0) + turn])
    return run(model, command, 16.0, 'figure-eight', seed)[0]


def relative_errors(result: identification.Fit, truth: dict[str, float]) -> dict[str, float]:
    """Relative error of each estimate against the truth."""
    return {n: e.value / truth[n] - 1.0 for n, e in result.estimates.items()}


@pytest.fixture(scope='module')
def torque_tests() -> list[tuple[Record, Record]]:
    return sysid_records(torque_robot(), ramp_rate=0.1, step=0.3, ramp_time=2.5, seed=1)


@pytest.fixture(scope='module')
def torque_fit(torque_tests: list[tuple[Record, Record]]) -> identification.Fit:
    base = torque_robot(mass=4.0, inertia=0.06, viscous_friction=0.005, coulomb_friction=0.0)
    return identification.fit(base, [noisy for noisy, _ in torque_tests])


@pytest.fixture(scope='module')
def motor_fit() -> identification.Fit:
    tests = sysid_records(motor_robot(), ramp_rate=2.0, step=7.0, ramp_time=4.0, seed=11)
    base = motor_robot(**{'motor.torque_constant': 0.02, 'motor.armature_resistance': 2.0,
                          'viscous_friction': 0.005, 'coulomb_friction': 0.01})
    return identification.fit(base, [noisy for noisy, _ in tests], fit=MOTOR_NAMES,
                              use_drive=False)


def test_torque_robot_recovers_mass_inertia_and_friction(torque_fit):
    errors = relative_errors(torque_fit, TRUE_TORQUE)
    assert max(abs(e) for e in errors.values()) < 0.03, errors
    assert torque_fit.refined and not torque_fit.not_identifiable
    for name, estimate in torque_fit.estimates.items():
        low, high = estimate.interval
        assert low < estimate.value < high and estimate.standard_error > 0.0, name
    assert torque_fit.integral_r_squared > 0.99
    assert all(s.r_squared > 0.99 for s in torque_fit.scores), torque_fit.scores
    assert 1.0 <= torque_fit.condition_number < 100.0


def test_motor_robot_recovers_torque_constant_resistance_and_friction(motor_fit):
    errors = relative_errors(motor_fit, TRUE_MOTOR)
    assert max(abs(e) for e in errors.values()) < 0.03, errors
    params = motor_fit.params()
    assert params.motor.back_emf_constant == params.motor.torque_constant  # K_e = K_t
    assert 'mass' in motor_fit.fixed and 'motor.gear_efficiency' in motor_fit.fixed


@pytest.mark.parametrize('robot, fixture, mean, swing', [
    (torque_robot, 'torque_fit', 0.15, 0.06), (motor_robot, 'motor_fit', 5.0, 1.5)])
def test_identified_robot_predicts_a_held_out_figure_eight(robot, fixture, mean, swing,
                                                           request):
    result = request.getfixturevalue(fixture)
    held_out = figure_eight(robot(), mean, swing, seed=99)
    turn_rate = [robot().forward_kinematics(w)[2] for w in held_out.wheel_speeds]
    assert min(turn_rate) < -0.3 and max(turn_rate) > 0.3  # it does turn both ways
    (score,) = result.validate([held_out])
    assert score.r_squared > 0.95, score
    base = robot(**{'viscous_friction': 0.005})  # the comparison can fail: a wrong model
    wrong = dataclasses.replace(result, base=base, estimates={})
    assert wrong.validate([held_out])[0].r_squared < score.r_squared


def test_params_are_the_base_with_the_fitted_values(torque_fit):
    params = torque_fit.params()
    model = models.create('diff_drive', **params.to_dict())
    assert model.params == params
    assert params.mass == torque_fit.estimates['mass'].value
    assert params.wheel_radius == GEOMETRY['wheel_radius']


def test_straight_line_data_leave_the_yaw_inertia_unidentified(torque_tests):
    straight = [noisy for noisy, _ in torque_tests if noisy.name.startswith('linear')]
    base = torque_robot(mass=4.0, inertia=0.06, viscous_friction=0.005)
    result = identification.fit(base, straight, refine=False)
    inertia = result.estimates['inertia']
    assert inertia.value is None and inertia.standard_error is None and inertia.interval is None
    assert 'not excited' in inertia.reason
    assert result.not_identifiable == ('inertia',)
    assert any(w.startswith('inertia: not identifiable') for w in result.warnings)
    assert result.params().inertia == base.params.inertia
    assert abs(result.estimates['mass'].value / TRUE_TORQUE['mass'] - 1.0) < 0.03


def test_exactly_symmetric_straight_runs_leave_the_yaw_inertia_unidentified(torque_tests):
    """No yaw at all (identical wheels, as identical encoders read them): not a number."""
    straight = [clean for _, clean in torque_tests if clean.name.startswith('linear')]
    same = [dataclasses.replace(r, wheel_speeds=np.repeat(r.wheel_speeds.mean(axis=1,
                                                                          keepdims=True),
                                                        2, axis=1)) for r in straight]
    result = identification.fit(torque_robot(), same, refine=False)
    assert result.not_identifiable == ('inertia',)
    assert 'not excited' in result.estimates['inertia'].reason


def test_noise_free_estimates_do_not_depend_on_the_window(torque_tests):
    exact = [clean for _, clean in torque_tests]
    base = torque_robot(mass=4.0, inertia=0.06)
    short, long = (identification.fit(base, exact, window=w, refine=False) for w in (0.1, 0.5))
    for name in TRUE_TORQUE:
        assert short.estimates[name].value == pytest.approx(long.estimates[name].value,
                                                            rel=1e-3)
        assert short.estimates[name].value == pytest.approx(TRUE_TORQUE[name], rel=2e-3)


def test_a_wrong_wheel_radius_shows_in_the_fit(torque_tests):
    exact = [clean for _, clean in torque_tests]
    right = identification.fit(torque_robot(), exact, refine=False)
    wrong = identification.fit(torque_robot(wheel_radius=0.9 * GEOMETRY['wheel_radius']),
                               exact, refine=False)
    misfit_right = max(1.0 - s.r_squared for s in right.scores)
    misfit_wrong = max(1.0 - s.r_squared for s in wrong.scores)
    assert misfit_right < 1e-6 and misfit_wrong > 100 * misfit_right
    assert abs(wrong.estimates['mass'].value / TRUE_TORQUE['mass'] - 1.0) > 0.1


def test_first_order_fit_matches_from_dc_drive():
    motor = {**MOTOR, 'gear_efficiency': 0.8, 'torque_constant': 0.026,
             'back_emf_constant': 0.026, 'armature_resistance': 3.5}
    robot = models.create('diff_drive', actuator='dc_motor', motor=motor,
                          **{**GEOMETRY, 'cog_offset': 0.0}, mass=7.3, inertia=0.21,
                          viscous_friction=0.03)
    records = []
    for turn in (False, True):
        for volts in (6.0, -6.0):
            def command(t, _w, v=volts, turning=turn):
                return np.array([-v, v] if turning else [v, v])
            records.append(run(robot, command, 0.8, f'step {volts} {turn}', len(records))[0])
    base = models.create('first_order', wheel_radius=GEOMETRY['wheel_radius'],
                         wheel_separation=GEOMETRY['wheel_separation'],
                         linear_command_limit=12.0, angular_command_limit=12.0)
    result = identification.fit_first_order(base, records, inputs='wheels')
    expected = first_order.from_dc_drive(robot)
    for name, estimate in result.estimates.items():
        assert estimate.value == pytest.approx(getattr(expected, name), rel=0.01), name
    assert all(s.r_squared > 0.99 for s in result.scores)
    linear_only = identification.fit_first_order(base, records[:2], inputs='wheels')
    assert linear_only.not_identifiable == ('angular_time_constant', 'angular_gain')


def test_first_order_fit_of_a_torque_robot_matches_the_closed_form():
    """Centred, viscous friction only: v and ω are exactly first order in the mean and half
    difference of the wheel torques, τ_v = m_v r²/(2β), K_v = r/β, τ_ω = I_ω r²/(2a²β),
    K_ω = r/(aβ), with m_v = m + 2I_0/r² and I_ω = I_G + 2a²I_0/r² (reference §2, §8.6)."""
    mass, inertia, beta = 7.3, 0.21, 0.011
    robot = models.create('diff_drive', **{**GEOMETRY, 'cog_offset': 0.0}, mass=mass,
                          inertia=inertia, viscous_friction=beta)
    records = []
    for turn in (False, True):
        for torque in (0.2, -0.2):
            def command(t, _w, u=torque, turning=turn):
                return np.array([-u, u] if turning else [u, u])
            records.append(run(robot, command, 3.0, f'step {torque} {turn}', len(records))[0])
    r, a, i0 = GEOMETRY['wheel_radius'], GEOMETRY['wheel_separation'] / 2, \
        robot.total_wheel_inertia
    m_v, i_w = mass + 2 * i0 / r ** 2, inertia + 2 * a * a * i0 / r ** 2
    expected = {'linear_time_constant': m_v * r * r / (2 * beta), 'linear_gain': r / beta,
                'angular_time_constant': i_w * r * r / (2 * a * a * beta),
                'angular_gain': r / (a * beta)}
    base = models.create('first_order', wheel_radius=r, wheel_separation=2 * a,
                         linear_command_limit=3.0, angular_command_limit=3.0)
    result = identification.fit_first_order(base, records, inputs='wheels')
    for name, value in expected.items():
        assert result.estimates[name].value == pytest.approx(value, rel=0.01), name


def test_bad_input_is_named():
    t = np.arange(5) * 0.01
    with pytest.raises(ValueError, match=r'record \'r\'.wheel_speeds\[2\]'):
        Record(t, np.zeros((5, 2)), np.array([[0, 0], [0, 0], [math.nan, 0], [0, 0], [0, 0]]),
               name='r')
    with pytest.raises(ValueError, match='record.t: need at least 3 strictly increasing'):
        Record(t[::-1], np.zeros((5, 2)), np.zeros((5, 2)))
    record = Record(t, np.zeros((5, 2)), np.zeros((5, 2)))
    with pytest.raises(ValueError, match='wheel_radius cannot be fitted.*valid: mass'):
        identification.fit(torque_robot(), [record], fit=('wheel_radius',))
    with pytest.raises(ValueError, match='fitted together'):
        identification.fit(motor_robot(), [record], fit=('motor.torque_constant',))
    with pytest.raises(ValueError, match='window = -1'):
        identification.fit(torque_robot(), [record], window=-1)
    with pytest.raises(ValueError, match='at least one sample per window'):  # not 15 GiB
        identification.fit(torque_robot(), [record], window=1e-9)
    in_ns = Record(t * 1e9, np.zeros((5, 2)), np.zeros((5, 2)))
    with pytest.raises(ValueError, match='are the times in seconds'):
        identification.fit(torque_robot(), [in_ns])


def test_a_record_without_motion_identifies_nothing_and_says_so():
    t = np.linspace(0.0, 2.0, 2001)
    still = Record(t, np.zeros((t.size, 2)), np.zeros((t.size, 2)), name='still')
    result = identification.fit(torque_robot(), [still], refine=False)
    assert result.estimates and set(result.not_identifiable) == set(result.estimates)
    assert all('not excited' in e.reason for e in result.estimates.values())


# --- a DC robot with its driver's readings ---------------------------------------------------
TRUE_DC = {'mass': 6.1, 'inertia': 0.21, 'viscous_friction': 0.011, 'coulomb_friction': 0.03,
           'motor.torque_constant': 0.026, 'motor.armature_resistance': 2.7}
#: The fit's starting point: the shipped defaults' kind of values, far from the truth.
DC_START = {'mass': 4.0, 'inertia': 0.06, 'viscous_friction': 0.005, 'coulomb_friction': 0.0,
            'motor.torque_constant': 0.02, 'motor.armature_resistance': 2.0}


def dc_robot(**values: float) -> models.Model:
    """
    Build the DC-motor diff_drive with the default gear efficiency 0.8.

    β is a twentieth of the motor's damping N² K²/R: from voltages and speeds alone, β and
    K, R are ill-conditioned.
    """
    params = {**TRUE_DC, **values}
    motor = {**MOTOR, 'gear_efficiency': 0.8,
             'torque_constant': params.pop('motor.torque_constant'),
             'armature_resistance': params.pop('motor.armature_resistance')}
    motor['back_emf_constant'] = motor['torque_constant']
    return models.create('diff_drive', actuator='dc_motor', motor=motor, **{**GEOMETRY, **params})


@pytest.fixture(scope='module')
def dc_tests() -> list[Record]:
    return [noisy for noisy, _ in sysid_records(dc_robot(), ramp_rate=2.0, step=7.0,
                                                ramp_time=4.0, seed=21)]


@pytest.mark.parametrize('reading', ['effort', 'current'])
def test_dc_robot_from_its_driver_readings_recovers_every_parameter(dc_tests, reading):
    """Motor from the readings (linear, well conditioned), mechanics driven by them."""
    other = 'current' if reading == 'effort' else 'effort'
    records = [dataclasses.replace(r, **{other: None}) for r in dc_tests]
    result = identification.fit(dc_robot(**DC_START), records, fit=tuple(TRUE_DC))
    assert result.route == reading and reading in result.route_summary
    errors = relative_errors(result, TRUE_DC)
    assert max(abs(e) for e in errors.values()) < 0.03, errors
    assert not result.not_identifiable and result.refined
    assert all(s.r_squared > 0.99 for s in result.scores), result.scores
    for name, estimate in result.estimates.items():
        low, high = estimate.interval
        assert low < estimate.value < high and estimate.standard_error > 0.0, name
    params = result.params()
    assert params.motor.back_emf_constant == params.motor.torque_constant
    assert params.motor.gear_efficiency == 0.8 and params.actuator == 'dc_motor'


def test_the_same_dc_data_without_readings_shows_the_ill_conditioning(dc_tests):
    """From voltages and speeds alone, even with the mass and inertia given, β is weak."""
    names = ('viscous_friction', 'coulomb_friction', 'motor.torque_constant',
             'motor.armature_resistance')
    start = {n: v for n, v in DC_START.items() if n in names}
    without = identification.fit(dc_robot(**start), dc_tests, fit=names, use_drive=False)
    assert without.route == 'inputs'
    assert any(w.startswith('viscous_friction: weakly excited') for w in without.warnings)
    stripped = [dataclasses.replace(r, effort=None, current=None) for r in dc_tests[:2]]
    assert identification.fit(dc_robot(**start), stripped, fit=names,
                              refine=False).route == 'inputs'
    with_readings = identification.fit(dc_robot(**start), dc_tests, fit=names)
    assert with_readings.route == 'current'
    assert not any(w.startswith('viscous_friction') for w in with_readings.warnings)
    errors = relative_errors(with_readings, TRUE_DC)
    assert max(abs(e) for e in errors.values()) < 0.03, errors
    assert abs(relative_errors(without, TRUE_DC)['viscous_friction']) > 0.1


def test_readings_on_some_records_only_are_not_used_and_say_so(dc_tests):
    mixed = [dc_tests[0], dataclasses.replace(dc_tests[1], effort=None, current=None)]
    result = identification.fit(dc_robot(), mixed, fit=('coulomb_friction',), refine=False)
    assert result.route == 'inputs'
    assert any('carry efforts or currents but the others do not' in w
               for w in result.warnings)


def test_an_estimate_out_of_its_range_is_reported_not_raised(torque_tests):
    """Recorded torques that overstate the friction: the linear Coulomb estimate is < 0."""
    eps = GEOMETRY['friction_smoothing']
    biased = [dataclasses.replace(clean, u=clean.u - 0.06 * np.tanh(clean.wheel_speeds / eps))
              for _, clean in torque_tests]
    result = identification.fit(torque_robot(), biased, refine=False)
    coulomb = result.estimates['coulomb_friction']
    assert coulomb.value is None and coulomb.interval is None
    assert 'coulomb_friction = -' in coulomb.reason and 'must be >= 0' in coulomb.reason
    assert any(w.startswith('coulomb_friction: not identifiable') for w in result.warnings)
    assert result.params().coulomb_friction == TRUE_TORQUE['coulomb_friction']  # the base's


def test_bad_driver_readings_are_named():
    t = np.arange(5) * 0.01
    zeros = np.zeros((5, 2))
    with pytest.raises(ValueError, match=r"record 'r'.effort: shape \(4, 2\), need \(5, 2\)"):
        Record(t, zeros, zeros, name='r', effort=np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r'record.current\[1\]'):
        Record(t, zeros, zeros, current=[[0, 0], [math.inf, 0], [0, 0], [0, 0], [0, 0]])
    with pytest.raises(ValueError, match='drive_t and drive_u: give both'):
        Record(t, zeros, zeros, effort=zeros, drive_t=t)
    with pytest.raises(ValueError, match='drive_u: given without effort or current'):
        Record(t, zeros, zeros, drive_u=zeros)
    with pytest.raises(ValueError, match=r'drive_u: shape \(5, 3\), need \(5, 2\)'):
        Record(t, zeros, zeros, effort=zeros, drive_t=t, drive_u=np.zeros((5, 3)))
    with pytest.raises(ValueError, match='drive_t: need at least 2 strictly increasing'):
        Record(t, zeros, zeros, effort=zeros, drive_t=t[::-1], drive_u=zeros)
