# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""From a simulated robot to identified parameters: sysid_run, the recorder, the fit."""

from __future__ import annotations

import dataclasses
import glob
import math
import os

from harness import ROBOTS, spin_until
from mr_dynamics import config, identification, sysid
from mr_dynamics_msgs.msg import WheelCommand
from nav_msgs.msg import Odometry
import pytest
import rclpy

ROBOT = os.path.join(ROBOTS, 'diff_drive.yaml')
DC_ROBOT = os.path.join(ROBOTS, 'diff_drive_dc_motor.yaml')
#: A DC-motor robot unlike the shipped one, gear efficiency 0.8 and β a twentieth of the
#: motor's damping: ill-conditioned from voltages and speeds, not from the driver's readings.
DC_TRUTH = {'mass': 6.1, 'inertia': 0.21, 'viscous_friction': 0.011, 'coulomb_friction': 0.03,
            'motor.torque_constant': 0.026, 'motor.armature_resistance': 2.7}
#: A robot unlike the shipped defaults, with realistic sensors.
TRUTH = {'mass': 7.3, 'inertia': 0.21, 'viscous_friction': 0.011, 'coulomb_friction': 0.04}
SENSORS = ['-p', 'encoder_resolution:=4096', '-p', 'joint_velocity_noise:=0.02',
           '-p', 'odometry_twist_noise:=[0.01, 0.02]', '-p', 'sensor_seed:=5']
TESTS = 'quasistatic-forward,dynamic-forward,dynamic-backward,quasistatic-rotation-forward,' \
        'dynamic-rotation-backward'


@pytest.fixture(scope='module')
def recorded(tmp_path_factory, ros_env):
    """The SysId tests and a held-out figure-eight, recorded from one simulated robot."""
    from harness import Process
    root = tmp_path_factory.mktemp('sysid')
    overrides = [a for name, value in TRUTH.items() for a in ('-p', f'model.{name}:={value}')]
    # Fast mode, and a watchdog that a pause of this loaded machine's processes cannot trip.
    sim = Process('simulator', ['-r', '__ns:=/id', '--params-file', ROBOT, '-p', 'mode:=fast',
                                '-p', 'command_timeout:=3.0',
                                *overrides, *SENSORS], ros_env, str(root), 'simulator')
    try:
        run = Process('sysid_run', ['-r', '__ns:=/id'], ros_env, str(root), 'sysid_run',
                      args=['--robot', ROBOT, '-o', str(root / 'tests'), '--use-sim-time',
                            '--duration', '2', '--tests', TESTS])
        assert run.proc.wait(180) == 0, run.output()
        held_out = str(root / 'figure_eight')
        recorder = Process('recorder', [], ros_env, str(root), 'recorder',
                           args=['-o', held_out, '--use-sim-time', '/id/joint_states',
                                 '/id/applied_commands', '/id/odom', '/id/ground_truth'])
        drive_figure_eight(recorder)
        assert recorder.interrupt() == 0
    finally:
        sim.stop()  # before the tests: the DC robot's simulator must be the only /clock
    return sorted(glob.glob(str(root / 'tests' / '*'))), held_out, run.output()


@pytest.fixture(scope='module')
def dc_recorded(tmp_path_factory, ros_env):
    """The SysId tests of a DC-motor robot (sysid_run records robot_state: the currents)."""
    from harness import Process
    root = tmp_path_factory.mktemp('sysid_dc')
    values = {**DC_TRUTH, 'motor.back_emf_constant': DC_TRUTH['motor.torque_constant']}
    overrides = [a for name, value in values.items() for a in ('-p', f'model.{name}:={value}')]
    sim = Process('simulator', ['-r', '__ns:=/dc', '--params-file', DC_ROBOT, '-p', 'mode:=fast',
                                '-p', 'command_timeout:=3.0', *overrides, *SENSORS], ros_env,
                  str(root), 'simulator')
    try:
        run = Process('sysid_run', ['-r', '__ns:=/dc'], ros_env, str(root), 'sysid_run',
                      args=['--robot', DC_ROBOT, '-o', str(root / 'tests'), '--use-sim-time',
                            '--duration', '2', '--tests', TESTS])
        assert run.proc.wait(180) == 0, run.output()
    finally:
        sim.stop()
    return sorted(glob.glob(str(root / 'tests' / '*')))


def drive_figure_eight(recorder, seconds=6.0):
    """Wheel torques that weave the robot left and right, for ``seconds`` of sim time."""
    node = rclpy.create_node('figure_eight_driver', namespace='/id')
    try:
        commands = node.create_publisher(WheelCommand, 'wheel_commands', 10)
        odom = []
        node.create_subscription(Odometry, 'odom', odom.append, 10)
        recording = ('/id/applied_commands', '/id/joint_states', '/id/odom')
        spin_until(node, lambda: odom and commands.get_subscription_count() and all(
            node.count_subscribers(topic) >= (2 if topic == '/id/odom' else 1)
            for topic in recording), 20.0)  # the simulator, the recorder and this node
        t0 = stamp(odom[-1])
        while stamp(odom[-1]) - t0 < seconds:
            t = stamp(odom[-1]) - t0
            turn = 0.08 * math.sin(2 * math.pi * t / 3.0)
            commands.publish(WheelCommand(mode=WheelCommand.EFFORT,
                                          values=[0.12 - turn, 0.12 + turn]))
            rclpy.spin_once(node, timeout_sec=0.01)
    finally:
        node.destroy_node()


def stamp(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def test_sysid_run_records_each_test_and_stops_at_the_safety_limit(recorded):
    bags, _, log = recorded
    assert [os.path.basename(b) for b in bags] == sorted(TESTS.split(','))
    assert 'distance' in log or 'done' in log
    for bag in bags:
        assert os.path.exists(os.path.join(bag, 'metadata.yaml'))


def test_fit_recovers_the_robot_and_predicts_a_held_out_figure_eight(recorded):
    bags, held_out, _ = recorded
    base, joints = config.load_robot(ROBOT)  # the shipped defaults: nothing of the truth
    records = [sysid.record_from_bag(bag, base, joints, '/id') for bag in bags]
    fit = identification.fit(base, records, fit=tuple(TRUTH))
    for name, truth in TRUTH.items():
        estimate = fit.estimates[name]
        assert estimate.value == pytest.approx(truth, rel=0.03), (name, estimate)
        low, high = estimate.interval
        assert low < estimate.value < high
    assert all(score.r_squared > 0.99 for score in fit.scores)
    validation, = fit.validate([sysid.record_from_bag(held_out, base, joints, '/id')])
    assert validation.r_squared > 0.95
    # The same held-out run predicted by the shipped defaults: visibly worse.
    untouched = identification.fit(base, records[:1], fit=('coulomb_friction',))
    assert untouched.validate([sysid.record_from_bag(held_out, base, joints, '/id')])[0] \
        .r_squared < validation.r_squared


def test_straight_line_data_leave_the_yaw_inertia_unidentified(recorded):
    bags, _, _ = recorded
    base, joints = config.load_robot(ROBOT)
    straight = [sysid.record_from_bag(b, base, joints, '/id') for b in bags
                if 'rotation' not in b]
    fit = identification.fit(base, straight, fit=tuple(TRUTH))
    assert 'inertia' in fit.not_identifiable
    assert fit.estimates['inertia'].value is None and fit.estimates['inertia'].reason
    assert fit.estimates['mass'].value == pytest.approx(TRUTH['mass'], rel=0.03)


def test_dc_robot_is_identified_from_its_currents_and_efforts(dc_recorded):
    """
    Every parameter within 3 % from the currents; the same from the efforts alone.

    (A 2 s quasistatic ramp barely moves the robot: its simulated-velocity r² is the noise's.)
    """
    base, joints = config.load_robot(DC_ROBOT)
    records = [sysid.record_from_bag(bag, base, joints, '/dc') for bag in dc_recorded]
    assert all(r.current is not None and r.effort is not None for r in records)
    for route, used in (('current', records),
                        ('effort', [dataclasses.replace(r, current=None) for r in records])):
        fit = identification.fit(base, used, fit=tuple(DC_TRUTH))
        assert fit.route == route
        for name, truth in DC_TRUTH.items():
            assert fit.estimates[name].value == pytest.approx(truth, rel=0.03), (route, name)
        assert all(score.r_squared > 0.98 for score in fit.scores), (route, fit.scores)
