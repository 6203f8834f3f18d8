# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Closed loop over DDS: simulator + cmd_vel bridge processes, driven at 20 Hz as Nav2 does."""

from __future__ import annotations

import math
import os
import re
import time

from geometry_msgs.msg import Twist, TwistStamped
from harness import Latest, ROBOTS, spin_for, spin_until
from mr_dynamics import config
from mr_dynamics.control import reachable_velocity
from mr_dynamics_msgs.msg import RobotState, WheelCommand
import numpy as np
import pytest
import rclpy

DIFF_DRIVE = os.path.join(ROBOTS, 'diff_drive.yaml')


def seconds(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


class Loop:
    """A simulator and a bridge in namespace ``ns``, and the test side's topics."""

    def __init__(self, launch, node, ns, robot=DIFF_DRIVE, bridge_args=(), stamped=False):
        self.node, self.stamped = node, stamped
        self.sim = launch('simulator', '-r', f'__ns:=/{ns}', '--params-file', robot)
        extra = ['-p', 'enable_stamped_cmd_vel:=true'] if stamped else []
        self.bridge = launch('cmd_vel_bridge', '-r', f'__ns:=/{ns}', '--params-file', robot,
                             *extra, *bridge_args)
        self.cmd = node.create_publisher(TwistStamped if stamped else Twist, f'/{ns}/cmd_vel', 10)
        self.states, self.wheels = Latest(), Latest()
        node.create_subscription(RobotState, f'/{ns}/robot_state', self.states, 100)
        node.create_subscription(WheelCommand, f'/{ns}/wheel_commands', self.wheels, 100)
        spin_until(node, lambda: self.states.last is not None, 15.0)
        spin_until(node, lambda: self.cmd.get_subscription_count() > 0, 15.0)

    def sim_time(self):
        stamp = self.states.last.header.stamp
        return stamp.sec + stamp.nanosec * 1e-9

    def publish(self, vx=0.0, wz=0.0, vy=0.0, stamp=None):
        twist = Twist()
        twist.linear.x, twist.linear.y, twist.angular.z = float(vx), float(vy), float(wz)
        if self.stamped:
            msg = TwistStamped(twist=twist)
            if stamp is not None:
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp * 1e9), 10**9)
            self.cmd.publish(msg)
        else:
            self.cmd.publish(twist)

    def wait_for_the_bridge(self, command):
        """Publish ``command`` at 20 Hz until the bridge answers with a new wheel command."""
        begun = self.sim_time()
        deadline = time.monotonic() + 20.0
        while not (self.wheels.last and seconds(self.wheels.last.header.stamp) >= begun):
            assert time.monotonic() < deadline, 'the bridge never sent a wheel command'
            self.publish(*command)
            spin_for(self.node, 0.05)

    def drive(self, duration, command):
        """
        Publish command(t) at 20 Hz for ``duration`` s of sim time; (t, vx, wz) samples.

        Timed from the bridge's first answer: a bridge that discovers /clock late, on a loaded
        machine, does not shorten the drive.
        """
        self.wait_for_the_bridge(command(0.0))
        start, first = self.sim_time(), len(self.states.messages)
        next_pub = 0.0
        self.start = start
        while self.sim_time() - start < duration:
            now = time.monotonic()
            if now >= next_pub:
                vx, wz = command(self.sim_time() - start)
                self.publish(vx, wz)
                next_pub = now + 0.05
            rclpy.spin_once(self.node, timeout_sec=0.005)
        samples = [((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) - start,
                    m.twist.linear.x, m.twist.angular.z) for m in self.states.messages[first:]]
        return np.array(samples)


def settle_time(t, values, target, tolerance):
    """First time after which |values - target| stays within tolerance."""
    outside = np.abs(values - target) > tolerance
    last = np.nonzero(outside)[0]
    return t[last[-1] + 1] if last.size else t[0]


def test_diff_drive_steps_limits_and_timeout(launch, test_node):
    loop = Loop(launch, test_node, 'cv1', bridge_args=[
        '-p', 'linear.x.max_acceleration:=1.0', '-p', 'angular.z.max_acceleration:=2.0'])
    samples = loop.drive(1.5, lambda t: (0.5, 0.0))
    t, v, w = samples.T
    start = t[np.argmax(v > 0.005)]
    assert settle_time(t, v, 0.5, 0.01) - start < 0.5 + 0.15  # ramp at 1 m/s² plus margin
    assert v.max() < 0.5 * 1.05
    assert np.abs(w).max() < 0.01
    samples = loop.drive(1.5, lambda t: (0.0, 1.0))  # pure rotation after the straight line
    t, v, w = samples.T
    assert settle_time(t, w, 1.0, 0.02) < 0.5 + 0.3 + 0.15  # 0.25 s braking v, 0.5 s ramp ω
    assert w.max() < 1.0 * 1.05
    assert abs(v[-1]) < 0.01
    # Timeout: no more cmd_vel; the bridge brakes the robot to rest, then stops commanding.
    def at_rest():
        last = loop.states.last
        return abs(last.twist.linear.x) < 2e-3 and abs(last.twist.angular.z) < 2e-3
    spin_until(test_node, at_rest, 10.0)
    def silent():  # the last wheel command is 1 s (sim time) old: not a bridge held up a moment
        return loop.sim_time() - seconds(loop.wheels.messages[-1].header.stamp) > 1.0
    spin_until(test_node, silent, 10.0)
    count = len(loop.wheels.messages)
    later = loop.sim_time()
    spin_until(test_node, lambda: loop.sim_time() - later > 0.5, 10.0)  # 0.5 s of sim time
    assert len(loop.wheels.messages) - count <= 1  # at most the final zero, in flight
    assert loop.bridge.interrupt() == 0 and loop.sim.interrupt() == 0


def test_figure_eight_is_tracked(launch, test_node):
    loop = Loop(launch, test_node, 'cv2', bridge_args=['-p', 'publish_limited_velocity:=true'])
    references = Latest()
    test_node.create_subscription(TwistStamped, '/cv2/cmd_vel_out', references, 1000)

    def command(t):
        return 0.3, 0.8 * math.sin(2 * math.pi * t / 8.0)

    samples = loop.drive(8.0, command)
    t, v, w = samples.T

    def reference_time():
        return seconds(references.last.header.stamp) - loop.start if references.last else -1.0
    # The 1 kHz reference stream can arrive behind the 100 Hz states on a loaded machine: wait
    # for it, and compare where both exist.
    spin_until(test_node, lambda: reference_time() >= t[-1], 10.0)
    keep = (t > 0.5) & (t <= reference_time())  # after the start-up transient
    # The command in force at each sample: the bridge's limited reference (cmd_vel_out, in
    # sim time), i.e. the last 20 Hz command as the bridge holds it.
    ref = np.array([(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 - loop.start,
                     m.twist.linear.x,
                     m.twist.angular.z) for m in references.messages])

    def rms_error(lag):
        """RMS (v, ω) error against the reference held ``lag`` s earlier."""
        index = np.searchsorted(ref[:, 0], t[keep] - lag + 1e-9, side='right') - 1
        held = ref[np.maximum(index, 0), 1:]
        return np.sqrt(np.mean((np.stack([v[keep], w[keep]], axis=1) - held) ** 2, axis=0))
    # Compared after the loop's transport delay (/clock to the bridge, wheel command back to the
    # simulator), which no controller removes: 2 ms on an idle machine, more on a loaded one.
    # The delay is measured (the best lag, in 1 ms steps) and must stay below one 20 Hz period.
    lags = np.arange(0.0, 0.1, 0.001)
    errors = np.array([rms_error(lag) for lag in lags])
    best = int(np.argmin(errors[:, 1]))
    rms_v, rms_w = errors[best]
    smooth = np.array([command(tk) for tk in t[keep]])  # for the record: vs the smooth path
    rms_w_smooth = math.sqrt(np.mean((w[keep] - smooth[:, 1]) ** 2))
    print(f'figure-eight RMS error vs the reference held {lags[best] * 1e3:.0f} ms earlier: '
          f'v {rms_v / 0.3:.2%} of 0.3 m/s, ω {rms_w / 0.8:.2%} of 0.8 rad/s '
          f'(vs the smooth path: {rms_w_smooth / 0.8:.2%})')
    assert lags[best] < 0.05
    assert rms_v < 0.02 * 0.3
    assert rms_w < 0.02 * 0.8


def test_twist_stamped_limits_and_bad_input(launch, test_node):
    loop = Loop(launch, test_node, 'cv3', stamped=True,
                bridge_args=['-p', 'linear.x.max_velocity:=0.2'])
    samples = loop.drive(1.5, lambda t: (0.5, 0.0))  # zero stamps: "now"
    assert samples[-1, 1] == pytest.approx(0.2, abs=0.004)  # the velocity limit holds
    # Overshoot: the ramp's feed-forward (2.5 m/s²) ends when the bridge sees the limit and acts
    # one loop delay late: 1-2 ms alone (0.201-0.202 m/s measured), but a bridge held up by the
    # rest of the suite on 2 cores went on accelerating for up to 30 ms (0.228 m/s seen).
    assert samples[:, 1].max() < 0.2 + 2.5 * 0.030
    for _ in range(5):  # stale stamps (2 s old sim time) and NaN: rejected
        loop.publish(-0.3, stamp=max(loop.sim_time() - 2.0, 1e-3))
        loop.publish(math.nan)
        spin_for(test_node, 0.05)
    assert loop.states.last.twist.linear.x > 0.15  # still the last valid command
    log = loop.bridge.output()
    assert 'older than cmd_vel_timeout' in log and 'linear.x = nan' in log
    assert loop.bridge.alive()


@pytest.mark.parametrize('robot', ['mecanum4.yaml', 'omni3.yaml'])
def test_holonomic_strafe_moves_sideways_without_turning(launch, test_node, robot):
    ns = robot.split('.')[0]
    loop = Loop(launch, test_node, ns, robot=os.path.join(ROBOTS, robot))
    start = time.monotonic()
    while time.monotonic() - start < 2.0:  # 20 Hz strafe-left command for 2 s
        loop.publish(0.0, 0.0, vy=0.3)
        spin_for(test_node, 0.05)
    state = loop.states.last
    q = state.pose.orientation
    yaw = 2 * math.atan2(q.z, q.w)
    assert state.twist.linear.y == pytest.approx(0.3, abs=0.006)
    assert abs(state.twist.linear.x) < 0.006
    assert abs(math.degrees(yaw)) < 1.0
    assert state.pose.position.y > 0.4 and abs(state.pose.position.x) < 0.01


@pytest.mark.parametrize('robot', sorted(f for f in os.listdir(ROBOTS) if f.endswith('.yaml')))
def test_every_robot_config_drives_straight_and_turns(launch, test_node, robot):
    loop = Loop(launch, test_node, 'cfg_' + robot.split('.')[0],
                robot=os.path.join(ROBOTS, robot))
    samples = loop.drive(1.5, lambda t: (0.3, 0.0))
    assert samples[-1, 1] == pytest.approx(0.3, abs=0.01) and abs(samples[-1, 2]) < 0.01
    samples = loop.drive(1.5, lambda t: (0.5, 0.8))  # a car steers 0.39 rad for this
    model, _ = config.load_robot(os.path.join(ROBOTS, robot))
    # A balanced robot cannot hold speed and yaw rate at once (its heading momentum): the
    # yaw rate is followed, the speed settles where that momentum allows.
    if model.balancing:
        assert 0.2 < samples[-1, 1] < 1.0
    else:
        assert samples[-1, 1] == pytest.approx(0.5, abs=0.01)
    assert samples[-1, 2] == pytest.approx(0.8, abs=0.02)


def test_velocity_interface_drives_the_servo_through_inverse_kinematics(launch, test_node):
    robot = os.path.join(ROBOTS, 'mecanum4.yaml')
    ns = 'ikvel'
    launch('simulator', '-r', f'__ns:=/{ns}', '--params-file', robot,
           '-p', 'velocity_servo_gain:=0.5', '-p', f'joint_commands_topic:=/{ns}/joint_commands')
    launch('cmd_vel_bridge', '-r', f'__ns:=/{ns}', '--params-file', robot,
           '-p', 'command_interface:=velocity',
           '-p', f'joint_commands_topic:=/{ns}/joint_commands')
    cmd = test_node.create_publisher(Twist, f'/{ns}/cmd_vel', 10)
    states = Latest()
    test_node.create_subscription(RobotState, f'/{ns}/robot_state', states, 10)
    spin_until(test_node, lambda: states.last is not None and cmd.get_subscription_count() > 0,
               15.0)
    twist = Twist()
    twist.linear.x, twist.linear.y = 0.1, 0.2
    start = time.monotonic()
    while time.monotonic() - start < 2.5:
        cmd.publish(twist)
        spin_for(test_node, 0.05)
    state = states.last
    assert state.twist.linear.x == pytest.approx(0.1, abs=0.01)
    assert state.twist.linear.y == pytest.approx(0.2, abs=0.01)
    assert abs(state.twist.angular.z) < 0.01


def test_999_m_per_s_is_clipped_to_what_the_actuators_sustain_and_logged(launch, test_node):
    loop = Loop(launch, test_node, 'clip', bridge_args=['-p', 'publish_limited_velocity:=true'])
    references = Latest()
    test_node.create_subscription(TwistStamped, '/clip/cmd_vel_out', references, 1000)
    pattern = re.compile(r'cmd_vel linear\.x = 999 m/s: clipped to ([0-9.]+) m/s')

    def clipped():
        loop.publish(999.0)
        spin_for(test_node, 0.05)
        return pattern.search(loop.bridge.output())
    limited = float(spin_until(test_node, clipped, 10.0).group(1))
    model = config.model_from_parameters(config.ros_parameters(DIFF_DRIVE)['model'], DIFF_DRIVE)
    assert limited == pytest.approx(reachable_velocity(model, 0), rel=1e-3)  # 28.65 m/s
    spin_until(test_node, lambda: references.messages, 5.0)
    assert max(m.twist.linear.x for m in references.messages) <= limited * (1 + 1e-3)
    assert loop.bridge.output().count('clipped to') <= 2  # throttled: once per second


def test_a_publisher_of_the_other_twist_type_is_warned_about(launch, test_node):
    stamped = launch('cmd_vel_bridge', '-r', '__ns:=/tw_stamped', '--params-file', DIFF_DRIVE,
                     '-p', 'enable_stamped_cmd_vel:=true')
    plain = launch('cmd_vel_bridge', '-r', '__ns:=/tw_plain', '--params-file', DIFF_DRIVE)
    test_node.create_publisher(Twist, '/tw_stamped/cmd_vel', 10)
    test_node.create_publisher(TwistStamped, '/tw_plain/cmd_vel', 10)
    spin_until(test_node, lambda: 'enable_stamped_cmd_vel:=false' in stamped.output()
               and 'enable_stamped_cmd_vel:=true' in plain.output(), 15.0)
    assert f'/{test_node.get_name()} publishes geometry_msgs/msg/Twist' in stamped.output()
    spin_for(test_node, 1.5)  # the graph is checked every second: the warning stays single
    assert stamped.output().count('enable_stamped_cmd_vel:=false') == 1


@pytest.mark.parametrize('override, named', [
    ('rate:=0.0', 'rate = 0.0'), ('rate:=1e9', 'rate = 1000000000.0'),
    ('cmd_vel_timeout:=-1.0', 'cmd_vel_timeout = -1.0'),
    ('angular.z.max_acceleration:=-2.0', 'angular.z.max_acceleration = -2.0')])
def test_a_bad_parameter_exits_with_one_line_naming_it(launch, override, named):
    proc = launch('cmd_vel_bridge', '--params-file', DIFF_DRIVE, '-p', override)
    assert proc.proc.wait(30) == 2
    lines = proc.output().strip().splitlines()
    assert len(lines) == 1 and named in lines[0], lines
