# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The simulator node as a real process over DDS (issue: simulator node)."""

from __future__ import annotations

import math
import os

from diagnostic_msgs.msg import DiagnosticArray
from harness import call, Latest, ROBOTS, spin_until
from mr_dynamics_msgs.msg import RobotState, WheelCommand
from mr_dynamics_msgs.srv import Reset, SetPose, Step
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool
from tf2_msgs.msg import TFMessage

from mr_dynamics import config, integrators

DIFF_DRIVE = os.path.join(ROBOTS, 'diff_drive.yaml')


class Sim:
    """Client side of one simulator process in namespace ``ns``."""

    def __init__(self, node, ns):
        self.node, self.ns = node, ns
        self.commands = node.create_publisher(WheelCommand, f'/{ns}/wheel_commands', 10)
        self.step_client = node.create_client(Step, f'/{ns}/step')
        self.reset_client = node.create_client(Reset, f'/{ns}/reset')
        self.pose_client = node.create_client(SetPose, f'/{ns}/set_pose')
        self.pause_client = node.create_client(SetBool, f'/{ns}/pause')
        self.odom, self.truth, self.joints = Latest(), Latest(), Latest()
        node.create_subscription(Odometry, f'/{ns}/odom', self.odom, 10)
        node.create_subscription(Odometry, f'/{ns}/ground_truth', self.truth, 10)
        node.create_subscription(JointState, f'/{ns}/joint_states', self.joints, 10)

    def step(self, steps):
        response = call(self.node, self.step_client, Step.Request(steps=steps),
                        idempotent=steps == 0)
        assert response.success, response.message
        return response

    def command(self, values, mode=WheelCommand.EFFORT, names=()):
        msg = WheelCommand(mode=mode, values=[float(v) for v in values], joint_names=list(names))
        self.commands.publish(msg)

    def hold(self, values, **kwargs):
        """Publish until the simulator reports it holds ``values`` (checked with step 0)."""
        def held():
            self.command(values, **kwargs)
            state = self.step(0).state
            return np.allclose(state.wheel_effort, values, atol=1e-12) and state
        return spin_until(self.node, held, 10.0)


def start_lockstep(launch, ns, *extra):
    return launch('simulator', '-r', f'__ns:=/{ns}', '--params-file', DIFF_DRIVE,
                  '-p', 'mode:=lockstep', *extra)


def test_lockstep_matches_offline_simulation_bit_for_bit_and_repeats(launch, test_node):
    proc = start_lockstep(launch, 'lock', '-p', 'command_timeout:=100.0')
    sim = Sim(test_node, 'lock')
    model, _ = config.load_robot(DIFF_DRIVE)
    u = [0.1, 0.15]
    _, X = integrators.simulate(model, model.default_state(), u, 1e-3, 0.8)
    runs = []
    for _ in range(2):
        call(test_node, sim.reset_client, Reset.Request(reset_time=True))
        sim.hold(u)
        response = sim.step(800)
        assert response.step == 800
        assert (response.sim_time.sec, response.sim_time.nanosec) == (0, 800_000_000)
        runs.append(np.array(response.state.state))
    np.testing.assert_allclose(runs[0], X[-1], rtol=0, atol=1e-9)
    assert np.array_equal(runs[0], runs[1])  # deterministic: bit-identical
    assert proc.interrupt() == 0


@pytest.mark.parametrize('behavior', ['coast', 'brake'])
def test_command_timeout_triggers_the_watchdog(launch, test_node, behavior):
    start_lockstep(launch, behavior, '-p', 'command_timeout:=0.2',
                   '-p', f'timeout_behavior:={behavior}')
    sim = Sim(test_node, behavior)
    sim.hold([0.5, 0.5])
    assert sim.step(150).state.wheel_effort.tolist() == [0.5, 0.5]
    state = sim.step(100).state  # 0.25 s after the command
    v = state.twist.linear.x
    later = sim.step(500).state
    if behavior == 'coast':
        assert state.wheel_effort.tolist() == [0.0, 0.0]
        assert 0.5 * v < later.twist.linear.x < v  # coasting down under friction, no drive
    else:
        assert all(e < 0.0 for e in state.wheel_effort)  # opposing the motion
        assert abs(later.twist.linear.x) < 1e-3 < v  # stopped


def test_bad_input_is_rejected_and_the_node_keeps_running(launch, test_node):
    proc = start_lockstep(launch, 'bad', '-p', 'command_timeout:=100.0')
    sim = Sim(test_node, 'bad')
    diagnostics = Latest()
    test_node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics, 10)
    sim.hold([0.2, 0.1])
    joints = test_node.create_publisher(JointState, '/robot_joint_commands', 10)
    for _ in range(3):  # repeated: DDS discovery may drop the first of each
        sim.command([math.nan, 0.1])
        sim.command([0.1, 0.1, 0.1])
        sim.command([1.0, 1.0], mode=WheelCommand.VOLTAGE)
        sim.command([0.3, 0.3], names=['left_wheel_joint', 'front_wheel_joint'])
        joints.publish(JointState(name=['left_wheel_joint'], effort=[math.inf]))
        sim.step(0)
    state = sim.step(10).state
    assert state.wheel_effort.tolist() == [0.2, 0.1]  # the last valid command is in force
    assert proc.alive()

    def rejected():
        for array in diagnostics.messages:
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if '/bad/simulator' in status.name and int(values['rejected_commands']) >= 5:
                    return True
        return False
    spin_until(test_node, rejected, 5.0)
    log = proc.output()
    for text in ("wheel_commands.values[left_wheel_joint] = nan", "3 values, expected 2",
                 "mode = 1 (VOLTAGE) but this robot takes EFFORT", "unknown joint "
                 "'front_wheel_joint'", "joint_command.effort[left_wheel_joint] = inf"):
        assert text in log
    assert proc.interrupt() == 0


def test_ros2_control_routes(launch, test_node):
    start_lockstep(launch, 'rc', '-p', 'command_timeout:=100.0')
    sim = Sim(test_node, 'rc')
    joints = test_node.create_publisher(JointState, '/robot_joint_commands', 10)
    group = test_node.create_publisher(Float64MultiArray, '/rc/commands', 10)

    def held(publish, values):
        def check():
            publish()
            return sim.step(0).state.wheel_effort.tolist() == values
        spin_until(test_node, check)

    held(lambda: joints.publish(JointState(name=['right_wheel_joint', 'left_wheel_joint'],
                                           effort=[0.3, 0.1])), [0.1, 0.3])
    held(lambda: group.publish(Float64MultiArray(data=[-0.2, 0.4])), [-0.2, 0.4])


def test_clock_odometry_tf_and_joint_states_agree(launch, test_node):
    start_lockstep(launch, 'agree', '-p', 'command_timeout:=100.0',
                   '-p', 'clock_publish_rate:=100.0')
    sim = Sim(test_node, 'agree')
    clocks, tfs = Latest(), Latest()
    test_node.create_subscription(Clock, '/clock', clocks, QoSProfile(depth=100))
    test_node.create_subscription(TFMessage, '/tf', tfs, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE))
    sim.hold([0.08, 0.12])
    for _ in range(10):
        response = sim.step(100)
    spin_until(test_node, lambda: clocks.last and clocks.last.clock == response.sim_time)
    ns = [c.clock.sec * 10**9 + c.clock.nanosec for c in clocks.messages]
    assert ns == sorted(ns) and all(t % 10_000_000 == 0 for t in ns)  # multiples of 10 ms
    stamp = response.sim_time
    odom = spin_until(test_node, lambda: next((m for m in sim.odom.messages
                                               if m.header.stamp == stamp), None))
    truth = spin_until(test_node, lambda: next((m for m in sim.truth.messages
                                                if m.header.stamp == stamp), None))
    joints = spin_until(test_node, lambda: next((m for m in sim.joints.messages
                                                 if m.header.stamp == stamp), None))
    tf = spin_until(test_node, lambda: next((t for m in tfs.messages for t in m.transforms
                                             if t.header.stamp == stamp), None))
    assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
    assert (tf.header.frame_id, tf.child_frame_id) == ('odom', 'base_link')
    assert tf.transform.translation.x == odom.pose.pose.position.x
    assert tf.transform.rotation == odom.pose.pose.orientation
    # No slip: encoder dead reckoning tracks the truth closely.
    assert odom.pose.pose.position.x == pytest.approx(truth.pose.pose.position.x, abs=1e-6)
    assert odom.pose.pose.position.y == pytest.approx(truth.pose.pose.position.y, abs=1e-6)
    # Odometry's twist is its motion over the last 10 ms tick, as a robot computes it.
    assert odom.twist.twist.angular.z == pytest.approx(truth.twist.twist.angular.z, abs=2e-3)
    assert odom.twist.twist.linear.x == pytest.approx(truth.twist.twist.linear.x, abs=2e-3)
    state = response.state
    assert list(joints.name) == ['left_wheel_joint', 'right_wheel_joint']
    np.testing.assert_allclose(joints.position, state.wheel_position, atol=1e-12)
    np.testing.assert_allclose(joints.velocity, state.wheel_velocity, atol=1e-12)
    assert odom.pose.covariance[0] == 1e-3 and odom.pose.covariance[35] == 1e-3


def test_set_pose_and_reset(launch, test_node):
    start_lockstep(launch, 'pose', '-p', 'command_timeout:=100.0')
    sim = Sim(test_node, 'pose')
    request = SetPose.Request(zero_velocity=True)
    request.pose.position.x, request.pose.position.y = 2.0, -1.0
    request.pose.orientation.z, request.pose.orientation.w = math.sin(0.5), math.cos(0.5)
    response = call(test_node, sim.pose_client, request)
    assert response.success
    assert (response.state.pose.position.x, response.state.pose.position.y) == (2.0, -1.0)
    bad = SetPose.Request()
    bad.pose.orientation.w = 0.0
    assert not call(test_node, sim.pose_client, bad).success
    sim.hold([0.2, 0.2])
    moved = sim.step(200).state
    dx, dy = moved.pose.position.x - 2.0, moved.pose.position.y + 1.0
    assert dx > 0 and dy / dx == pytest.approx(math.tan(1.0), rel=1e-6)  # heading 1 rad
    assert call(test_node, sim.pause_client, SetBool.Request(data=True)).success
    reset = call(test_node, sim.reset_client, Reset.Request(reset_time=False))
    assert reset.state.pose.position.x == 0.0 and reset.state.step == moved.step


def test_unstable_model_faults_and_reset_recovers(launch, test_node, tmp_path):
    robot = tmp_path / 'unstable.yaml'
    robot.write_text('/**:\n  ros__parameters:\n    model:\n      kind: first_order\n'
                     '      linear_time_constant: 1.0e-5\n')
    refused = launch('simulator', '-r', '__ns:=/refused', '--params-file', str(robot))
    assert refused.proc.wait(20) == 2
    line, = [line for line in refused.output().splitlines() if 'error' in line]
    assert 'dt = 0.001: beyond the rk4 stability limit 2.79e-05 s' in line
    proc = launch('simulator', '-r', '__ns:=/unstable', '--params-file', str(robot),
                  '-p', 'mode:=lockstep', '-p', 'command_timeout:=100.0',
                  '-p', 'unstable_dt:=warn')
    sim = Sim(test_node, 'unstable')
    spin_until(test_node, lambda: (sim.command([1.0, 0.0]), sim.step(1).state.state[3] != 0)[1])
    response = call(test_node, sim.step_client, Step.Request(steps=2000))
    # The divergence is caught at the physical speed bound (or, failing that, at inf/nan).
    assert not response.success and ('beyond the physical bound' in response.message
                                      or 'non-finite' in response.message)
    assert all(math.isfinite(v) for v in response.state.state)  # the last finite state is kept
    assert proc.alive()
    call(test_node, sim.reset_client, Reset.Request(reset_time=True))
    assert sim.step(100).step == 100
    assert 'integration stopped' in proc.output()


def test_two_namespaced_robots_do_not_interfere(launch, test_node):
    start_lockstep(launch, 'r1', '-p', 'tf_frame_prefix:=r1/', '-p', 'command_timeout:=100.0')
    start_lockstep(launch, 'r2', '-p', 'tf_frame_prefix:=r2/', '-p', 'publish_clock:=false',
                   '-p', 'command_timeout:=100.0')
    r1, r2 = Sim(test_node, 'r1'), Sim(test_node, 'r2')
    r1.hold([0.2, 0.2])
    a, b = r1.step(300).state, r2.step(300).state
    assert a.pose.position.x > 0.01 and b.pose.position.x == 0.0
    odom = spin_until(test_node, lambda: r1.odom.last)
    assert (odom.header.frame_id, odom.child_frame_id) == ('r1/odom', 'r1/base_link')
    assert spin_until(test_node, lambda: r2.odom.last).header.frame_id == 'r2/odom'


def test_realtime_mode_runs_and_shuts_down_on_sigint(launch, test_node):
    proc = launch('simulator', '-r', '__ns:=/rt', '--params-file', DIFF_DRIVE)
    states = Latest()
    test_node.create_subscription(RobotState, '/rt/robot_state', states, 10)
    spin_until(test_node, lambda: states.last and states.last.step >= 1000, 15.0)
    assert proc.interrupt() == 0


@pytest.mark.parametrize('content, expected', [
    ('model: {kind: diff_drive\n', 'cannot read parameters'),
    ('model:\n      kind: diff_drive\n      wheel_radius: -0.05\n',
     'diff_drive.wheel_radius = -0.05: out of range, must be > 0 [m]'),
    ('model:\n      kind: hovercraft\n', "unknown model kind 'hovercraft'"),
    ('model:\n      kind: diff_drive\n    joints: [a, b, c]\n', "joints = ['a', 'b', 'c']"),
])
def test_bad_parameter_file_exits_with_one_clear_line(launch, tmp_path, content, expected):
    path = tmp_path / 'robot.yaml'
    path.write_text('/**:\n  ros__parameters:\n    ' + content)
    proc = launch('simulator', '--params-file', str(path))
    assert proc.proc.wait(20) == 2
    lines = [line for line in proc.output().splitlines() if 'error' in line]
    assert len(lines) == 1 and str(path) in lines[0] and expected in lines[0]


def test_velocity_joint_commands_drive_the_wheel_speed_servo(launch, test_node):
    start_lockstep(launch, 'vel', '-p', 'command_timeout:=100.0', '-p',
                   'velocity_servo_gain:=1.0')
    sim = Sim(test_node, 'vel')
    joints = test_node.create_publisher(JointState, '/robot_joint_commands', 10)

    def servoing():
        joints.publish(JointState(name=list(sim_joints), velocity=[4.0, 6.0]))
        return sim.step(0).state.wheel_effort[1] > 0

    sim_joints = ('left_wheel_joint', 'right_wheel_joint')
    spin_until(test_node, servoing)
    state = sim.step(3000).state
    np.testing.assert_allclose(state.wheel_velocity, [4.0, 6.0], rtol=0.02)


def test_slip_robot_reports_slip_and_its_odometry_drifts_on_ice(launch, test_node, tmp_path):
    robot = tmp_path / 'ice.yaml'
    text = open(os.path.join(ROBOTS, 'diff_drive_slip.yaml')).read()
    robot.write_text(text.replace('friction_coefficient: 0.75', 'friction_coefficient: 0.1'))
    launch('simulator', '-r', '__ns:=/ice', '--params-file', str(robot), '-p', 'mode:=lockstep',
           '-p', 'command_timeout:=100.0')
    sim = Sim(test_node, 'ice')
    sim.hold([1.5, 1.5])  # far beyond the grip on ice
    state = sim.step(1000).state
    assert len(state.slip_ratio) == 2 and state.slip_ratio[0] > 0.3
    assert state.contact_force[0].x == pytest.approx(0.1 * state.contact_force[0].z, rel=0.05)
    stamp = state.header.stamp
    odom = spin_until(test_node, lambda: next((m for m in sim.odom.messages
                                               if m.header.stamp == stamp), None))
    # Encoders count the spinning wheels: odometry runs far ahead of the true pose.
    assert odom.pose.pose.position.x > 3 * state.pose.position.x > 0


def test_missing_parameter_file_exits_with_one_clear_line(launch, tmp_path):
    path = tmp_path / 'absent.yaml'
    proc = launch('simulator', '--params-file', str(path))
    assert proc.proc.wait(20) == 2
    lines = [line for line in proc.output().splitlines() if 'error' in line]
    assert len(lines) == 1 and str(path) in lines[0] and 'No such file' in lines[0]
