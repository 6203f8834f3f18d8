# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The teleop executable on a pseudo-terminal: keys typed, twists received over DDS."""

from __future__ import annotations

import itertools
import os
import select
import signal
import subprocess
import termios
import time

from geometry_msgs.msg import Twist, TwistStamped
from harness import executable, Latest, spin_for, spin_until
import pytest
import rclpy

ZERO = (0.0, 0.0, 0.0, 0.0)
_count = itertools.count()


def values(msg):
    """(linear.x, linear.y, linear.z, angular.z) of a Twist or TwistStamped."""
    twist = msg.twist if isinstance(msg, TwistStamped) else msg
    return (twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.z)


class Teleop:
    """``teleop`` with a pty as its terminal; a subscription to its cmd_vel in ``node``."""

    def __init__(self, node, env, ns, *ros_args, stamped=False):
        self.node, self.master, self.slave = node, *os.openpty()
        self.cooked = termios.tcgetattr(self.slave)
        self.proc = subprocess.Popen(
            [executable('teleop'), '--ros-args', '-r', f'__ns:=/{ns}', *ros_args],
            stdin=self.slave, stdout=self.slave, stderr=self.slave, env=env,
            start_new_session=True)
        self.printed = ''
        self.received = Latest()
        node.create_subscription(TwistStamped if stamped else Twist, f'/{ns}/cmd_vel',
                                 self.received, 100)

    def read(self, seconds=0.0):
        """Take what the teleop printed (for ``seconds`` more); all it printed so far."""
        end = time.monotonic() + seconds
        while self.master is not None:
            ready, _, _ = select.select([self.master], [], [], max(0.0, end - time.monotonic()))
            if not ready:
                return self.printed
            try:
                self.printed += os.read(self.master, 4096).decode(errors='replace')
            except OSError:  # the pty is closed
                break
        return self.printed

    def wait_for(self, text, timeout=20.0):
        """Read until ``text`` was printed."""
        deadline = time.monotonic() + timeout
        while text not in self.read(0.05):
            assert time.monotonic() < deadline, f'no {text!r} in:\n{self.printed}'
        return self.printed

    def send(self, keys):
        os.write(self.master, keys.encode())

    def press(self, key):
        """Type ``key``; the message it made the teleop publish."""
        count = len(self.received.messages)
        self.send(key)
        spin_until(self.node, lambda: len(self.received.messages) > count, 10.0)
        self.read()
        return self.received.last

    def connect(self):
        """Wait for the help, then stop keys until one reaches the subscription."""
        self.wait_for('currently:')
        deadline = time.monotonic() + 20.0
        while self.received.last is None:
            assert time.monotonic() < deadline, 'no twist from the teleop in 20 s'
            self.send('k')
            spin_for(self.node, 0.3)
        spin_for(self.node, 0.5)  # the stop keys typed meanwhile
        self.received.messages.clear()

    def terminal(self):
        """The pty's terminal attributes now."""
        return termios.tcgetattr(self.slave)

    def hang_up(self):
        """Close the terminal's master side, as closing a terminal window does."""
        os.close(self.master)
        self.master = None

    def exit_code(self, timeout=15.0):
        code = self.proc.wait(timeout)
        spin_for(self.node, 0.3)  # the last messages
        self.read()
        return code

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5)
        for fd in (self.master, self.slave):
            if fd is not None:
                os.close(fd)


@pytest.fixture
def teleop(test_node, ros_env):
    """teleop(*ros_args, stamped=False) starts one on a pty in this test's namespace."""
    started = []

    def start(*ros_args, stamped=False):
        ns = f'teleop_{next(_count)}'
        started.append(Teleop(test_node, ros_env, ns, *ros_args, stamped=stamped))
        return started[-1]

    yield start
    for each in started:
        each.close()


def is_raw(attributes):
    lflag = attributes[3]
    return not lflag & (termios.ICANON | termios.ECHO | termios.ISIG)


def test_keys_drive_as_teleop_twist_keyboard_and_ctrl_c_stops_the_robot(teleop):
    tele = teleop()
    tele.connect()
    assert 'publishing geometry_msgs/msg/Twist on /teleop_' in tele.printed
    assert 'currently:\tspeed 0.5 m/s\tturn 1 rad/s' in tele.printed
    assert is_raw(tele.terminal()) and not is_raw(tele.cooked)
    assert values(tele.press('i')) == (0.5, 0.0, 0.0, 0.0)
    assert values(tele.press('u')) == (0.5, 0.0, 0.0, 1.0)
    assert values(tele.press('.')) == (-0.5, 0.0, 0.0, 1.0)
    assert values(tele.press('J')) == (0.0, 0.5, 0.0, 0.0)
    assert values(tele.press('t')) == (0.0, 0.0, 0.5, 0.0)
    assert values(tele.press('q')) == pytest.approx((0.0, 0.0, 0.55, 0.0))  # same key, faster
    assert 'currently:\tspeed 0.55 m/s\tturn 1.1 rad/s\r\n' in tele.printed  # output as before
    assert values(tele.press('e')) == pytest.approx((0.0, 0.0, 0.55, 0.0))
    assert values(tele.press('l')) == pytest.approx((0.0, 0.0, 0.0, -1.21))
    assert values(tele.press('x')) == pytest.approx((0.0, 0.0, 0.0, -1.21))  # linear only
    assert values(tele.press('<')) == pytest.approx((-0.495, 0.0, 0.0, 0.0))
    assert values(tele.press('c')) == pytest.approx((-0.495, 0.0, 0.0, 0.0))
    assert values(tele.press('m')) == pytest.approx((-0.495, 0.0, 0.0, -1.089))
    assert values(tele.press('k')) == ZERO  # any other key stops
    tele.press('i')
    count = len(tele.received.messages)
    tele.send('\x03')
    assert tele.exit_code() == 0
    after = tele.received.messages[count:]  # the zero twist, once per history slot
    assert after and all(values(msg) == ZERO for msg in after)
    assert 'not acknowledged' not in tele.printed  # delivered before the teleop exited
    assert tele.terminal() == tele.cooked


def test_stamped_twists_carry_the_frame_and_sigterm_stops_the_robot(teleop):
    tele = teleop('-p', 'stamped:=true', '-p', 'frame_id:=base_link', '-p', 'speed:=0.2',
                  '-p', 'turn:=0.4', stamped=True)
    tele.connect()
    assert 'geometry_msgs/msg/TwistStamped' in tele.printed
    msg = tele.press('o')
    assert values(msg) == pytest.approx((0.2, 0.0, 0.0, -0.4))
    assert msg.header.frame_id == 'base_link'
    assert abs(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec - time.time()) < 5.0
    tele.proc.send_signal(signal.SIGTERM)
    assert tele.exit_code() == 0
    assert values(tele.received.last) == ZERO and tele.received.last.header.frame_id == 'base_link'
    assert tele.terminal() == tele.cooked


def test_repeats_at_the_rate_until_the_key_timeout_stops_it(teleop, test_node):
    tele = teleop('-p', 'repeat_rate:=20.0', '-p', 'key_timeout:=0.5')
    tele.connect()
    tele.received.messages.clear()
    tele.send('i')
    arrived = []  # (wall time [s], twist values)
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        count = len(tele.received.messages)
        rclpy.spin_once(test_node, timeout_sec=0.01)
        arrived += [(time.monotonic(), values(m)) for m in tele.received.messages[count:]]
    while arrived and arrived[0][1] == ZERO:  # repeated zeros from before the key
        arrived.pop(0)
    moving = [t for t, twist in arrived if twist != ZERO]
    stopped = [t for t, twist in arrived if twist == ZERO]
    assert all(twist == (0.5, 0.0, 0.0, 0.0) for _, twist in arrived[:len(moving)])
    # 20 Hz for 0.5 s: about 10 moving twists (a loaded machine may lose a few to lateness),
    # then zero twists at 20 Hz: the repeats go on, the key timeout stopped the robot.
    assert len(moving) >= 5 and stopped and min(stopped) > max(moving)
    assert 0.35 < min(stopped) - moving[0] < 0.9
    assert len(stopped) >= 5


def test_closing_the_terminal_stops_the_robot(teleop):
    tele = teleop()
    tele.connect()
    tele.press('i')
    tele.hang_up()
    assert tele.exit_code() == 0
    assert values(tele.received.last) == ZERO


@pytest.mark.parametrize('ros_args, message', [
    (('-p', 'speed:=-1.0'), 'teleop.speed = -1.0: out of range, must be > 0 [m/s]'),
    (('-p', 'frame_id:=base_link'), "teleop.frame_id = 'base_link': needs stamped = true"),
    (('-p', 'stamped:=2'), 'teleop.stamped = 2: must be true or false'),
    (('-p', 'sped:=1.0'), 'unknown parameter(s) sped'),
])
def test_a_bad_parameter_is_refused_and_the_terminal_left_alone(teleop, ros_args, message):
    tele = teleop(*ros_args)
    assert tele.exit_code() == 2
    assert message in tele.read(0.2)
    assert tele.terminal() == tele.cooked


def test_without_a_terminal_it_refuses_with_exit_code_2(ros_env):
    done = subprocess.run([executable('teleop')], stdin=subprocess.DEVNULL, env=ros_env,
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    assert '[teleop] error: stdin is not a terminal' in done.stderr
