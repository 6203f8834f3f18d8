# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The ``identify`` command on bags it did not make: real rosbag2 bags of pure Simulation runs.

A ``diff_drive`` with parameters unlike the defaults runs SysId's standard tests (each followed
by a second at zero input, as ``sysid_run`` settles) and a held-out figure-eight; each run is
written as ``sysid_run`` records it: joint_states (with the wheel efforts), applied_commands,
odom and ground_truth at 100 Hz, one bag per test in one directory.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import matplotlib.image
from mr_dynamics import bags, config, identification, models, sysid
from mr_dynamics.models import first_order
from mr_dynamics.models.base import yaw_quaternion
from mr_dynamics.sensors import SensorSpec
from mr_dynamics.simulation import Simulation
from mr_dynamics.tools import identify
import numpy as np
import pytest

from bag_messages import blank

PHYSICS_DT = 0.0025   # [s]
STEPS_PER_SAMPLE = 4  # 100 Hz samples and commands
SETTLE = 1.0          # [s] at zero input after each test
SENSORS = {'encoder_resolution': 4096, 'joint_velocity_noise': 0.02,
           'odometry_twist_noise': (0.005, 0.02)}  # [ticks/rev], [rad/s], ([m/s], [rad/s])
TRUTH = {'mass': 7.3, 'inertia': 0.21, 'viscous_friction': 0.011, 'coulomb_friction': 0.04}
GEOMETRY = {'wheel_radius': 0.055, 'wheel_separation': 0.3, 'cog_offset': 0.02,
            'wheel_inertia': 4e-4, 'friction_smoothing': 0.05}
START = {'mass': 4.0, 'inertia': 0.06, 'viscous_friction': 0.005, 'coulomb_friction': 0.0}
JOINT_STATE, COMMAND = 'sensor_msgs/msg/JointState', 'mr_dynamics_msgs/msg/WheelCommand'
ODOMETRY = 'nav_msgs/msg/Odometry'
TOPICS = {'/joint_states': JOINT_STATE, '/applied_commands': COMMAND, '/odom': ODOMETRY,
          '/ground_truth': ODOMETRY}
STRAIGHT = ('quasistatic-forward', 'quasistatic-backward', 'dynamic-forward',
            'dynamic-backward')


def odometry(store, time_ns, pose, twist):
    """Odometry message at ``time_ns`` with the pose (x, y, yaw) and twist (vx, vy, wz)."""
    msg = blank(store, ODOMETRY)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time_ns, 10**9)
    msg.pose.pose.position.x, msg.pose.pose.position.y = pose[0], pose[1]
    q = msg.pose.pose.orientation
    q.x, q.y, q.z, q.w = yaw_quaternion(pose[2])
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = twist[0], twist[2]
    return msg


def write_bag(path: Path, model: models.Model, command: Callable[[float], np.ndarray],
              seconds: float, seed: int, sensors: bool = True) -> None:
    """
    Simulate ``model`` under ``command(t)`` and write the bag sysid_run would record.

    Joint states and odometry come from the simulator's sensors: quantised encoder angles,
    the velocities derived from them and seeded noise (:data:`SENSORS`), or ideal ones.
    """
    store = bags.typestore()
    sim = Simulation(model, model.wheel_joint_names, PHYSICS_DT, command_timeout=1.0,
                     odometry_every=STEPS_PER_SAMPLE,
                     sensors=SensorSpec(**SENSORS, seed=seed) if sensors else SensorSpec())
    writer = bags.BagWriter(path, store=store)
    for topic, msgtype in TOPICS.items():
        writer.add_topic(topic, msgtype, [])

    def write(topic, msg):
        writer.write(topic, sim.time_ns, bytes(store.serialize_cdr(msg, TOPICS[topic])))
    for k in range(int(round(seconds / PHYSICS_DT)) + 1):
        if k % STEPS_PER_SAMPLE == 0:
            # As the simulator publishes: the readings before the command it then receives.
            efforts = model.wheel_torques(sim.x, sim.applied_input())
            sim.hold(command(k * PHYSICS_DT))
            stamp = divmod(sim.time_ns, 10**9)
            header = store.types['std_msgs/msg/Header'](
                store.types['builtin_interfaces/msg/Time'](*stamp), '')
            write('/applied_commands', store.types[COMMAND](header, 0, list(sim.joint_names),
                                                            sim.command.copy()))
            write('/joint_states', store.types[JOINT_STATE](
                header, list(sim.joint_names), sim.joint_positions, sim.joint_velocities,
                efforts))
            write('/odom', odometry(store, sim.time_ns, sim.odometry.pose(),
                                    sim.odometry_twist))
            write('/ground_truth', odometry(store, sim.time_ns, model.pose(sim.x),
                                            model.body_twist(sim.x)))
        sim.step()
    writer.close()


def robot(**values: float) -> models.Model:
    """Build the torque-driven diff_drive: the true parameters unless given."""
    return models.create('diff_drive', **{**GEOMETRY, **TRUTH, **values})


def write_robot_file(path: Path, model: models.Model) -> Path:
    config_text = config.robot_file_text(model, model.wheel_joint_names, ['test base'])
    path.write_text(config_text, encoding='utf-8')
    return path


def assert_picture(path: Path) -> None:
    """Check a PNG: 800 x 500 px, with coloured data on it, not only axes and text."""
    image = matplotlib.image.imread(path)
    assert image.shape[:2] == (500, 800)
    rgb = image[..., :3]
    chroma = rgb.max(axis=2) - rgb.min(axis=2)
    assert np.count_nonzero(chroma > 0.3) > 300, path


@pytest.fixture(scope='module')
def recorded(tmp_path_factory) -> Path:
    """Directory with ``tests/<test>`` bags (SysId's eight), ``figure-eight`` and the base."""
    root = tmp_path_factory.mktemp('identify')
    model = robot()
    for seed, test in enumerate(sysid.standard_tests(model, ramp=0.1, step=0.2, duration=2.0)):
        def command(t, test=test):
            return test.command(t) if t < test.duration else np.zeros(2)
        write_bag(root / 'tests' / test.name, model, command, test.duration + SETTLE, seed)

    def eight(t):
        ramp_in = min(t, 1.0)
        turn = 0.06 * math.sin(2 * math.pi * t / 6.0) * ramp_in
        return np.array([0.12 * ramp_in - turn, 0.12 * ramp_in + turn])
    write_bag(root / 'figure-eight', model, eight, 12.0, seed=99)
    write_robot_file(root / 'base.yaml', robot(**START))
    return root


@pytest.fixture(scope='module')
def identified(recorded, tmp_path_factory):
    """Run identify on every test with the held-out figure-eight and plots: (rc, out, dir)."""
    out_dir = tmp_path_factory.mktemp('identified')
    lines: list[str] = []
    argv = [str(recorded / 'tests'), '--robot', str(recorded / 'base.yaml'),
            '-o', str(out_dir / 'robot.yaml'), '--validate', str(recorded / 'figure-eight'),
            '--plots', str(out_dir / 'plots')]
    identify.identify(identify.parser().parse_args(argv), lines.append)
    return lines, out_dir


def test_written_robot_file_loads_with_the_fitted_values(identified):
    _, out_dir = identified
    model, joints = config.load_robot(out_dir / 'robot.yaml')
    assert joints == model.wheel_joint_names
    for name, truth in TRUTH.items():
        assert getattr(model.params, name) == pytest.approx(truth, rel=0.03), name
    base = robot(**START).params
    assert model.params.wheel_radius == base.wheel_radius
    assert model.params.torque == base.torque  # every parameter not fitted is the base's
    text = (out_dir / 'robot.yaml').read_text()
    assert text.startswith('# Identified by identify on ')
    assert 'quasistatic-rotation-forward' in text and 'mass = 7.' in text
    assert 'Held out' in text and 'figure-eight' in text


def test_report_names_every_parameter_and_statistic(identified):
    lines, out_dir = identified
    report = '\n'.join(lines)
    for name in TRUTH:
        (row,) = [line for line in lines if line.startswith(name + ' ')]
        value, error, low, high = (float(v) for v in row.replace('[', ' ').replace(
            ']', ' ').replace(',', ' ').split()[1:5])
        assert low < value < high and 0.0 < error < 0.03 * value, row
        assert abs(value / TRUTH[name] - 1.0) < 0.03, row
    assert 'condition number:' in report and 'integral-domain r²:' in report
    (held_out,) = [line for line in lines if line.strip().startswith('figure-eight')]
    assert float(held_out.split()[1]) > 0.95
    fit_rows = [line for line in lines if line.strip().startswith(STRAIGHT)]
    assert len(fit_rows) == 4 and all(float(r.split()[1]) > 0.99 for r in fit_rows)
    assert lines[-1] == f'wrote {out_dir / "plots" / "validate-figure-eight-path.png"}'


def test_plots_are_written_as_pictures(identified):
    _, out_dir = identified
    plots = out_dir / 'plots'
    expected = {'fit-acceleration.png', 'validate-figure-eight-speeds.png',
                'validate-figure-eight-path.png'} | {
        f'fit-{t.name}.png' for t in sysid.standard_tests(robot())}
    assert {p.name for p in plots.iterdir()} == expected
    for name in expected:
        assert_picture(plots / name)


@pytest.mark.parametrize('speeds_from', ['positions', 'velocities'])
def test_straight_line_tests_leave_the_inertia_unidentified(recorded, tmp_path, capsys,
                                                            speeds_from):
    """Speeds from encoder counts equal on both wheels, or reported with noise."""
    out = tmp_path / 'straight.yaml'
    argv = [*(str(recorded / 'tests' / t) for t in STRAIGHT), '--robot',
            str(recorded / 'base.yaml'), '-o', str(out), '--no-refine',
            '--speeds-from', speeds_from]
    assert identify.main(argv) == 0
    report = capsys.readouterr().out
    (row,) = [line for line in report.splitlines() if line.startswith('inertia ')]
    assert 'not identifiable: not excited' in row
    assert not any(c.isdigit() for c in row.split(':')[0])  # no number for it
    model, _ = config.load_robot(out)
    assert model.params.inertia == START['inertia']
    assert model.params.mass == pytest.approx(TRUTH['mass'], rel=0.03)
    assert 'inertia: not identifiable, base value kept' in out.read_text()


def test_only_the_named_parameters_are_fitted(recorded, tmp_path, capsys):
    base = write_robot_file(tmp_path / 'base.yaml', robot(mass=4.0))
    out = tmp_path / 'mass.yaml'
    assert identify.main([str(recorded / 'tests'), '--robot', str(base), '-o', str(out),
                          '--fit', 'mass', '--no-refine']) == 0
    rows = capsys.readouterr().out.splitlines()[3:5]
    assert rows[0].startswith('mass ') and rows[1].startswith('condition number')
    model, _ = config.load_robot(out)
    assert model.params.mass == pytest.approx(TRUTH['mass'], rel=0.03)
    assert model.params == robot(mass=model.params.mass).params


def test_ground_truth_twist_is_fitted_when_asked(recorded, tmp_path, capsys):
    out = tmp_path / 'gt.yaml'
    argv = [str(recorded / 'tests'), '--robot', str(recorded / 'base.yaml'), '-o', str(out),
            '--ground-truth', '--no-refine']
    assert identify.main(argv) == 0
    assert 'measured twist' in capsys.readouterr().out
    model, _ = config.load_robot(out)
    for name, truth in TRUTH.items():
        assert getattr(model.params, name) == pytest.approx(truth, rel=0.03), name


def test_first_order_fit_of_a_dc_motor_robot_matches_from_dc_drive(tmp_path, capsys):
    """
    Centred DC-motor diff drive without Coulomb friction: the first-order model is exact.

    Ideal sensors and their velocities: central differences of 100 Hz positions would blur
    these 70 ms time constants.
    """
    motor = {'torque_constant': 0.026, 'back_emf_constant': 0.026, 'armature_resistance': 3.5,
             'armature_inductance': 0.0, 'gear_efficiency': 0.8, 'voltage_limit': 12.0}
    dc = models.create('diff_drive', actuator='dc_motor', motor=motor,
                       **{**GEOMETRY, 'cog_offset': 0.0}, mass=7.3, inertia=0.21,
                       viscous_friction=0.03)
    for seed, (name, volts) in enumerate((('forward', (6.0, 6.0)), ('backward', (-6.0, -6.0)),
                                          ('turn', (-6.0, 6.0)), ('turn-back', (6.0, -6.0)))):
        write_bag(tmp_path / 'steps' / name, dc, lambda t, v=volts: np.array(v), 0.8, seed,
                  sensors=False)
    base = models.create('first_order', wheel_radius=GEOMETRY['wheel_radius'],
                         wheel_separation=GEOMETRY['wheel_separation'])
    narrow = write_robot_file(tmp_path / 'narrow.yaml', base)  # limits 1 and 4: clipped
    steps = [str(tmp_path / 'steps'), '--speeds-from', 'velocities']
    assert identify.main([*steps, '--robot', str(narrow), '-o',
                          str(tmp_path / 'narrow-out.yaml'), '--no-refine']) == 0
    assert "above the base's limit 1: clipped" in capsys.readouterr().out
    wide = write_robot_file(tmp_path / 'base.yaml', models.create(
        'first_order', **{**base.params.to_dict(), 'linear_command_limit': 12.0,
                          'angular_command_limit': 12.0}))
    out = tmp_path / 'first_order.yaml'
    assert identify.main([*steps, '--robot', str(wide), '-o', str(out)]) == 0
    assert 'clipped' not in capsys.readouterr().out
    model, _ = config.load_robot(out)
    expected = first_order.from_dc_drive(dc)
    for name in ('linear_time_constant', 'linear_gain', 'angular_time_constant',
                 'angular_gain'):
        assert getattr(model.params, name) == pytest.approx(getattr(expected, name),
                                                            rel=0.01), name
    assert 'Commands are the wheel inputs' in out.read_text()


def test_dc_motor_robot_is_fitted_from_its_wheel_efforts_unless_told(tmp_path, capsys):
    """η 0.8, β small: the efforts identify K, R and β; --no-effort falls back to the volts."""
    motor = {'torque_constant': 0.026, 'back_emf_constant': 0.026, 'armature_resistance': 2.7}
    truth = {'viscous_friction': 0.011, 'coulomb_friction': 0.03}
    dc = models.create('diff_drive', actuator='dc_motor', motor=motor, **GEOMETRY,
                       **{**TRUTH, **truth})
    for seed, test in enumerate(sysid.standard_tests(dc, ramp=2.0, duration=1.5)):
        write_bag(tmp_path / 'tests' / test.name, dc,
                  lambda t, test=test: test.command(t) if t < test.duration else np.zeros(2),
                  test.duration + SETTLE, seed)
    base = write_robot_file(tmp_path / 'base.yaml', models.create(
        'diff_drive', actuator='dc_motor', **GEOMETRY, **{**TRUTH, **truth},
        motor={'torque_constant': 0.02, 'back_emf_constant': 0.02}))
    names = 'viscous_friction,coulomb_friction,motor.torque_constant,motor.armature_resistance'
    common = [str(tmp_path / 'tests'), '--robot', str(base), '--fit', names]
    assert identify.main([*common, '-o', str(tmp_path / 'robot.yaml')]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any(line.startswith('route: motor from') and 'effort readings' in line
               for line in lines)
    model, _ = config.load_robot(tmp_path / 'robot.yaml')
    fitted = {'viscous_friction': model.params.viscous_friction,
              'coulomb_friction': model.params.coulomb_friction,
              'torque_constant': model.params.motor.torque_constant,
              'armature_resistance': model.params.motor.armature_resistance}
    for name, value in {**truth, **motor}.items():
        if name in fitted:
            assert fitted[name] == pytest.approx(value, rel=0.03), name
    assert 'Route: motor from' in (tmp_path / 'robot.yaml').read_text()
    assert identify.main([*common, '-o', str(tmp_path / 'voltages.yaml'), '--no-effort',
                          '--no-refine']) == 0
    assert f'route: {identification.ROUTES["inputs"]}' in capsys.readouterr().out


@pytest.mark.parametrize('case, expected', [
    ('existing output', 'exists already (robot files are never overwritten)'),
    ('missing bag', 'bag {root}/nowhere: no such file or directory'),
    ('not a bag', 'neither a rosbag2 bag'),
    ('unknown parameter', '--fit mass,wheel_radius: wheel_radius cannot be fitted for '
                          'diff_drive (torque); valid: mass, inertia'),
    ('unsupported kind', 'kind omni3 cannot be identified; identify fits diff_drive, '
                         'first_order'),
    ('inputs for diff_drive', '--inputs commands: only for first_order, not diff_drive'),
    ('bad window', '--window -1.0: must be a finite number > 0'),
])
def test_bad_input_is_one_line_and_exit_2(recorded, tmp_path, capsys, case, expected):
    bag, base, out = str(recorded / 'tests'), str(recorded / 'base.yaml'), tmp_path / 'o.yaml'
    extra: list[str] = []
    if case == 'existing output':
        out.write_text('keep me')
    elif case == 'missing bag':
        bag = str(recorded / 'nowhere')
    elif case == 'not a bag':
        bag = str(tmp_path)
    elif case == 'unknown parameter':
        extra = ['--fit', 'mass,wheel_radius']
    elif case == 'unsupported kind':
        base = str(write_robot_file(tmp_path / 'omni.yaml', models.create('omni3')))
    elif case == 'inputs for diff_drive':
        extra = ['--inputs', 'commands']
    else:
        extra = ['--window', '-1']
    assert identify.main([bag, '--robot', base, '-o', str(out), *extra]) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    (line,) = captured.err.splitlines()
    assert line.startswith('identify: ') and expected.format(root=recorded) in line, line
    assert out.read_text() == 'keep me' if case == 'existing output' else not out.exists()
