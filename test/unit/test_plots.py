# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Figures of a run from a bag: written from a pure Simulation, rendered, checked as images."""

from __future__ import annotations

import matplotlib.image
from mr_dynamics import bags, models, plots, snapshot
from mr_dynamics.simulation import Simulation
from mr_dynamics.tools import plot as plot_tool
import numpy as np
import pytest

from bag_messages import blank

JOINTS = ('left_wheel_joint', 'right_wheel_joint')
STEPS_PER_SAMPLE = 10   # 100 Hz of the 1 kHz simulation, as the simulator publishes
STEPS_PER_COMMAND = 50  # cmd_vel at 20 Hz, like a teleop
WALL_CLOCK_NS = 1_760_000_000 * 10**9  # receive times of a bag recorded on wall time

ROBOTS = {
    'diff_drive': (models.create('diff_drive'), [0.05, 0.08]),  # torques [N·m]
    'slip_dc_motor': (models.create('diff_drive_slip', actuator='dc_motor'), [3.0, 4.5]),  # [V]
}


def _stamped(store, msgtype, time_ns):
    msg = blank(store, msgtype)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time_ns, 10**9)
    return msg


def _set_twist(twist, linear, angular):
    twist.linear.x, twist.linear.y, twist.angular.z = linear[0], linear[1], angular[2]


def _odometry(store, time_ns, position, linear, angular):
    msg = _stamped(store, plots.ODOMETRY, time_ns)
    msg.pose.pose.position.x, msg.pose.pose.position.y = position[0], position[1]
    _set_twist(msg.twist.twist, linear, angular)
    return msg


def _robot_state(store, snap):
    msg = _stamped(store, plots.ROBOT_STATE, snap.time_ns)
    _set_twist(msg.twist, snap.linear_velocity, snap.angular_velocity)
    msg.joint_names = list(snap.joint_names)
    for field in ('wheel_position', 'wheel_velocity', 'wheel_effort', 'motor_voltage',
                  'motor_current', 'slip_ratio', 'slip_angle'):
        setattr(msg, field, np.array(getattr(snap, field), dtype=float))
    msg.kinetic_energy, msg.dissipated_power = snap.kinetic_energy, snap.dissipated_power
    return msg


def _joint_state(store, snap):
    msg = _stamped(store, plots.JOINT_STATE, snap.time_ns)
    msg.name = list(snap.joint_names)
    msg.position = np.array(snap.wheel_position)
    msg.velocity, msg.effort = np.array(snap.wheel_velocity), np.array(snap.wheel_effort)
    return msg


def _twist(store, vx, wz):
    msg = blank(store, plots.TWIST)
    msg.linear.x, msg.angular.z = vx, wz
    return msg


def record(writer, robot, namespace='/', seconds=2.0, receive_offset_ns=0):
    """Simulate ``robot`` and write what the simulator and a teleop would publish."""
    model, u = ROBOTS[robot]
    sim = Simulation(model, JOINTS, 1e-3, odometry_every=STEPS_PER_SAMPLE)
    store = writer.store
    topics = {s: plots.topic_in(namespace, s) for s in
              ('ground_truth', 'odom', 'robot_state', 'joint_states', 'cmd_vel')}
    for suffix, topic in topics.items():
        writer.add_topic(topic, plots.TOPICS[suffix][0], [])

    def write(suffix, time_ns, msg):
        data = store.serialize_cdr(msg, plots.TOPICS[suffix][0])
        writer.write(topics[suffix], time_ns + receive_offset_ns, data)

    for step in range(int(seconds / sim.dt)):
        if step % STEPS_PER_COMMAND == 0:
            sim.hold(np.array(u) * (1.0 + 0.5 * np.sin(step * 1e-3)))
            write('cmd_vel', sim.time_ns, _twist(store, 0.2 + 1e-4 * step, 0.5))
        if step % STEPS_PER_SAMPLE == 0:
            snap = snapshot.take(sim)
            write('ground_truth', snap.time_ns, _odometry(
                store, snap.time_ns, snap.position, snap.linear_velocity,
                snap.angular_velocity))
            odometry = sim.odometry
            write('odom', snap.time_ns, _odometry(store, snap.time_ns, odometry.pose(),
                                                  odometry.twist, odometry.twist))
            write('robot_state', snap.time_ns, _robot_state(store, snap))
            write('joint_states', snap.time_ns, _joint_state(store, snap))
        sim.step()


@pytest.fixture(scope='module', params=sorted(ROBOTS))
def robot_bag(request, tmp_path_factory):
    """(robot name, bag path) of a 2 s run of that robot in the root namespace."""
    path = tmp_path_factory.mktemp('bags') / request.param
    writer = bags.BagWriter(path)
    record(writer, request.param)
    writer.close()
    return request.param, path


def positions(path, topic):
    """Read (x, y) [m] of every Odometry on ``topic`` from the bag, without plots."""
    msgs = [m for _, _, m in bags.read_messages(path, [topic])]
    return (np.array([m.pose.pose.position.x for m in msgs]),
            np.array([m.pose.pose.position.y for m in msgs]))


def lines_by_label(figure, axis=0):
    return {line.get_label(): line for line in figure.axes[axis].get_lines()}


def assert_picture(path):
    """Check a PNG: the fixed size, with coloured data on it, not only axes and text."""
    image = matplotlib.image.imread(path)
    assert image.shape[:2] == (500, 800)
    rgb = image[..., :3]
    assert rgb.std() > 0.05
    chroma = rgb.max(axis=2) - rgb.min(axis=2)
    assert np.count_nonzero(chroma > 0.3) > 300  # pixels of coloured lines


def test_every_figure_is_written_or_skipped_with_its_reason(robot_bag, tmp_path):
    robot, path = robot_bag
    written, skipped = plots.render(plots.load_run(path), tmp_path)
    expected = set(plots.FIGURES) if robot == 'slip_dc_motor' else \
        {'path', 'velocity', 'wheels', 'energy'}
    assert {p.stem for p in written} == expected
    assert sorted(tmp_path.iterdir()) == sorted(written)
    for png in written:
        assert_picture(png)
    if robot == 'diff_drive':
        assert skipped == [
            'motors.png skipped: robot_state motor_voltage and motor_current are empty '
            '(no DC motors)',
            'slip.png skipped: robot_state slip_ratio and slip_angle are empty (no slip model)']
    else:
        assert skipped == []


def test_path_figure_plots_ground_truth_and_odometry_of_the_bag(robot_bag):
    robot, path = robot_bag
    lines = lines_by_label(plots.make_figure('path', plots.load_run(path)))
    for label, topic in (('ground truth (/ground_truth)', '/ground_truth'),
                         ('encoder odometry (/odom)', '/odom')):
        x, y = positions(path, topic)
        assert np.array_equal(lines[label].get_xdata(), x)
        assert np.array_equal(lines[label].get_ydata(), y)
    truth, odom = positions(path, '/ground_truth'), positions(path, '/odom')
    assert np.ptp(truth[0]) > 0.05 and np.ptp(truth[1]) > 0.01  # it went somewhere, turning
    if robot == 'slip_dc_motor':  # slipping wheels: odometry drifts from the truth
        assert np.hypot(truth[0][-1] - odom[0][-1], truth[1][-1] - odom[1][-1]) > 1e-3


def test_velocity_figure_puts_commands_and_states_on_one_sim_time_axis(robot_bag):
    _, path = robot_bag
    run = plots.load_run(path)
    figure = plots.make_figure('velocity', run)
    linear, angular = lines_by_label(figure, 0), lines_by_label(figure, -1)
    received = [(t, m) for _, t, m in bags.read_messages(path, ['/cmd_vel'])]
    states = [m for _, _, m in bags.read_messages(path, ['/robot_state'])]
    commanded = linear['commanded (/cmd_vel)']
    assert np.allclose(commanded.get_xdata(), [t * 1e-9 for t, _ in received])  # starts at 0
    assert np.array_equal(commanded.get_ydata(), [m.linear.x for _, m in received])
    achieved = angular['achieved (/robot_state)']
    assert np.array_equal(achieved.get_ydata(), [m.twist.angular.z for m in states])
    assert figure.axes[-1].get_xlabel() == 'sim time [s]'


def test_a_bag_recorded_on_wall_time_puts_cmd_vel_on_the_sim_timeline(tmp_path):
    writer = bags.BagWriter(tmp_path / 'bag')
    record(writer, 'diff_drive', seconds=0.5, receive_offset_ns=WALL_CLOCK_NS)
    writer.close()
    run = plots.load_run(tmp_path / 'bag')
    assert run.start_ns == 0
    assert np.allclose(run.time(run.series['cmd_vel']), np.arange(10) * 0.05)


def test_several_namespaces_need_a_choice(tmp_path):
    writer = bags.BagWriter(tmp_path / 'bag')
    record(writer, 'diff_drive', '/robot1', seconds=0.3)
    record(writer, 'slip_dc_motor', '/robot2', seconds=0.3)
    writer.close()
    with pytest.raises(plots.PlotError, match='namespaces /robot1, /robot2; choose one'):
        plots.load_run(tmp_path / 'bag')
    run = plots.load_run(tmp_path / 'bag', 'robot2/')
    assert run.namespace == '/robot2'
    assert {s.topic for s in run.series.values()} == {
        '/robot2/ground_truth', '/robot2/odom', '/robot2/robot_state', '/robot2/joint_states',
        '/robot2/cmd_vel'}
    assert run.series['robot_state'].columns['motor_voltage'].shape == (30, 2)
    with pytest.raises(plots.PlotError, match=r"namespace = '/robot3': no robot topics"):
        plots.load_run(tmp_path / 'bag', '/robot3')


def test_a_bag_without_robot_topics_or_messages_is_refused(tmp_path):
    writer = bags.BagWriter(tmp_path / 'bag')
    writer.add_topic('/odom', plots.ROBOT_STATE, [])  # the suffix alone does not make it one
    writer.close()
    with pytest.raises(plots.PlotError, match='no robot topics'):
        plots.load_run(tmp_path / 'bag')
    writer = bags.BagWriter(tmp_path / 'empty')
    writer.add_topic('/r/odom', plots.ODOMETRY, [])
    writer.close()
    with pytest.raises(plots.PlotError, match='the robot topics in /r hold no messages'):
        plots.load_run(tmp_path / 'empty')


def test_joint_states_alone_give_the_wheel_figure_and_say_what_else_is_missing(tmp_path):
    writer = bags.BagWriter(tmp_path / 'bag')
    writer.add_topic('/r/joint_states', plots.JOINT_STATE, [])
    for k in range(50):
        msg = _stamped(writer.store, plots.JOINT_STATE, k * 10_000_000)
        msg.name, msg.velocity = list(JOINTS), np.array([np.sin(0.1 * k), np.cos(0.1 * k)])
        data = writer.store.serialize_cdr(msg, plots.JOINT_STATE)
        writer.write('/r/joint_states', k * 10_000_000, data)
    writer.close()
    written, skipped = plots.render(plots.load_run(tmp_path / 'bag'), tmp_path / 'figures')
    assert [p.name for p in written] == ['wheels.png']
    assert_picture(written[0])
    assert skipped == [
        'path.png skipped: no ground_truth or odom (nav_msgs/msg/Odometry) in /r',
        'velocity.png skipped: no cmd_vel or cmd_vel_out in /r',
        'motors.png skipped: no robot_state in /r',
        'slip.png skipped: no robot_state in /r',
        'energy.png skipped: no robot_state in /r']
    wheels = plots.make_figure('wheels', plots.load_run(tmp_path / 'bag'))
    assert len(wheels.axes) == 1  # no efforts recorded: speeds only
    assert sorted(lines_by_label(wheels)) == sorted(JOINTS)


def test_a_field_that_changes_length_is_named(tmp_path):
    writer = bags.BagWriter(tmp_path / 'bag')
    writer.add_topic('/joint_states', plots.JOINT_STATE, [])
    for n in (2, 3):
        msg = _stamped(writer.store, plots.JOINT_STATE, n)
        msg.velocity = np.zeros(n)
        writer.write('/joint_states', n, writer.store.serialize_cdr(msg, plots.JOINT_STATE))
    writer.close()
    with pytest.raises(plots.PlotError, match='/joint_states: field wheel_velocity changes'):
        plots.load_run(tmp_path / 'bag')


def test_command_line_prints_the_figures_or_one_error_line(robot_bag, tmp_path, capsys):
    _, path = robot_bag
    assert plot_tool.main([str(path), '-o', str(tmp_path / 'figures')]) == 0
    out, err = capsys.readouterr()
    printed = out.splitlines()
    assert printed == [str(p) for p in sorted((tmp_path / 'figures').iterdir(),
                                              key=lambda p: list(plots.FIGURES).index(p.stem))]
    assert all(line.endswith('.png') for line in printed)
    assert all('skipped' in line for line in err.splitlines())
    assert plot_tool.main([str(tmp_path / 'missing'), '-o', str(tmp_path / 'x')]) == 2
    out, err = capsys.readouterr()
    assert out == '' and len(err.splitlines()) == 1 and 'missing' in err
