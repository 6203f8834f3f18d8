# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
teleop: drive ``cmd_vel`` from a terminal's keyboard, as teleop_twist_keyboard does.

The terminal is read in raw mode (keys arrive one by one, unechoed, Ctrl-C as a key) and
restored on every way out: Ctrl-C, SIGINT, SIGTERM, SIGHUP (the terminal closed), an error.
On the way out a zero twist is published and its delivery awaited before the node shuts down.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import sys
import termios
import time
from typing import Any, Iterator, NoReturn

from geometry_msgs.msg import Twist, TwistStamped
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .. import config
from ..ros.params import node_parameters, params_files
from ..teleop import Effect, HELP, Keyboard, TeleopParams

NAME = 'teleop'
#: [s] the zero twist on exit may take to be acknowledged by the subscribers (more than Fast
#: DDS's 3 s heartbeat period, which paces acknowledgements when nothing else asks for them).
ACK_TIMEOUT = 5.0
DEPTH = 10  # cmd_vel publisher's history depth (reliable, keep last)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
READ_SIZE = 64  # [bytes] keys taken per read (typed ahead or pasted: each counts in order)


class Teleop(Node):
    """Publishes the keyboard's twist on ``cmd_vel``: on keys, and at ``repeat_rate``."""

    def __init__(self, args: list[str] | None) -> None:
        """Declare the parameters (refusing bad ones) and the publisher."""
        super().__init__(NAME, automatically_declare_parameters_from_overrides=True)
        self.p = node_parameters(self, TeleopParams, args, other_prefixes=())
        self.p.check_frame_id()
        self.keyboard = Keyboard(self.p.speed, self.p.turn)
        self._pub = self.create_publisher(TwistStamped if self.p.stamped else Twist,
                                          'cmd_vel', DEPTH)
        self._key_at = self._published_at = time.monotonic()
        self._warned_unheard = False

    def banner(self) -> str:
        """Say what is published where, and when."""
        kind = 'TwistStamped' if self.p.stamped else 'Twist'
        when = 'at each key'
        if self.p.repeat_rate:
            when += f' and every {1.0 / self.p.repeat_rate:g} s'
        else:
            when += (" (a receiver with a command timeout, like the bridge's cmd_vel_timeout, "
                     'stops the robot between keys: hold the key, or give -p repeat_rate:=10.0)')
        if self.p.key_timeout:
            when += f'; stops after {self.p.key_timeout:g} s without a key'
        return f'publishing geometry_msgs/msg/{kind} on {self._pub.topic_name} {when}'

    def wait(self) -> float | None:
        """Seconds until the next repeat or key timeout is due; None: none is."""
        due = []
        if self.p.repeat_rate:
            due.append(self._published_at + 1.0 / self.p.repeat_rate)
        if self.p.key_timeout and self.keyboard.moving:
            due.append(self._key_at + self.p.key_timeout)
        return max(0.0, min(due) - time.monotonic()) if due else None

    def take(self, keys: str) -> bool:
        """Act on the keys typed; whether one of them asks to quit."""
        self._key_at = time.monotonic()
        for key in keys:
            effect = self.keyboard.press(key)
            self._apply(effect)
            if effect.exits:
                return True
        return False

    def on_idle(self) -> None:
        """No key arrived before :meth:`wait` ran out: time out or repeat."""
        now = time.monotonic()
        if self.p.key_timeout and self.keyboard.moving and \
                now - self._key_at >= self.p.key_timeout:
            self._apply(self.keyboard.time_out())
        elif self.p.repeat_rate and now - self._published_at >= 1.0 / self.p.repeat_rate:
            self.publish(self.keyboard.twist())

    def _apply(self, effect: Effect) -> None:
        for line in effect.lines:
            say(line)
        if effect.publish:
            self.publish(self.keyboard.twist())
            self._warn_if_unheard()

    def publish(self, values: tuple[float, float, float, float]) -> None:
        """Publish (linear.x, linear.y, linear.z [m/s], angular.z [rad/s])."""
        twist = Twist()
        twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.z = values
        if self.p.stamped:
            msg: Any = TwistStamped(twist=twist)
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = self.p.frame_id
        else:
            msg = twist
        self._pub.publish(msg)
        self._published_at = time.monotonic()

    def _warn_if_unheard(self) -> None:
        """Say once (until someone listens again) that nobody subscribes to cmd_vel."""
        heard = self._pub.get_subscription_count() > 0
        if not heard and not self._warned_unheard:
            say(f'nobody subscribes to {self._pub.topic_name} yet: is the simulator (with '
                '-p cmd_vel_bridge:=true, as scripts/run.sh starts it) or a cmd_vel_bridge '
                'running on this ROS_DOMAIN_ID and namespace?')
        self._warned_unheard = not heard

    def stop_robot(self) -> None:
        """
        Publish a zero twist and wait for every subscriber to acknowledge it.

        It is published once per history slot: a full history makes Fast DDS ask for the
        acknowledgements at once (milliseconds) instead of at its next periodic heartbeat.
        """
        for _ in range(DEPTH):
            self.publish((0.0, 0.0, 0.0, 0.0))
        if not self._pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT)):
            say(f'the zero twist was not acknowledged by every subscriber within '
                f'{ACK_TIMEOUT:g} s')


def say(line: str) -> None:
    """Print a line (the terminal may be gone: then say nothing)."""
    with contextlib.suppress(OSError):
        print(line, flush=True)


def raw_mode(attributes: list[Any]) -> list[Any]:
    """
    Terminal attributes for reading single keys: raw input, output as before.

    Keys come unbuffered and unechoed, Ctrl-C (and the other control keys) as plain keys;
    output processing stays on, so printed lines still start at the left margin.
    """
    iflag, oflag, cflag, lflag, ispeed, ospeed, chars = attributes
    iflag &= ~(termios.BRKINT | termios.ICRNL | termios.INPCK | termios.ISTRIP | termios.IXON)
    lflag &= ~(termios.ECHO | termios.ICANON | termios.IEXTEN | termios.ISIG)
    chars = list(chars)
    chars[termios.VMIN], chars[termios.VTIME] = 1, 0
    return [iflag, oflag, cflag, lflag, ispeed, ospeed, chars]


@contextlib.contextmanager
def raw_terminal(fd: int) -> Iterator[None]:
    """Keep terminal ``fd`` in :func:`raw_mode` inside the block; restore it however it ends."""
    saved = termios.tcgetattr(fd)
    termios.tcsetattr(fd, termios.TCSADRAIN, raw_mode(saved))
    try:
        yield
    finally:
        with contextlib.suppress(termios.error):  # the terminal hung up: nothing to restore
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)


class StopSignals:
    """SIGINT, SIGTERM and SIGHUP make :attr:`fd` readable (no exception thrown anywhere)."""

    def __init__(self) -> None:
        """Install the handlers and the wake-up pipe."""
        self.fd, write_fd = os.pipe()
        os.set_blocking(write_fd, False)
        signal.set_wakeup_fd(write_fd)
        for signum in STOP_SIGNALS:
            signal.signal(signum, lambda signum, frame: None)


def drive(node: Teleop, fd: int, stop: StopSignals) -> None:
    """Read keys from terminal ``fd`` and act on them until Ctrl-C, a stop signal or EOF."""
    while True:
        readable, _, _ = select.select([fd, stop.fd], [], [], node.wait())
        if stop.fd in readable:
            return
        if fd not in readable:
            node.on_idle()
            continue
        try:
            data = os.read(fd, READ_SIZE)
        except OSError:  # the terminal hung up
            return
        if not data or node.take(data.decode('utf-8', errors='replace')):
            return


def main(args: list[str] | None = None) -> None:
    """Entry point of ``teleop``: needs a terminal on stdin; exits 2 on a bad start."""
    argv = list(sys.argv if args is None else args)
    if not sys.stdin or not sys.stdin.isatty():
        fail('stdin is not a terminal: teleop reads keys from a terminal, so run it in one '
             '(not with stdin redirected, nor from a launch file without a terminal)')
    try:
        for path in params_files(argv):
            config.ros_parameters(path)
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except (ValueError, RCLError) as err:
        fail(str(err))
    stop = StopSignals()
    try:
        node = Teleop(argv)
    except ValueError as err:
        rclpy.try_shutdown()
        fail(str(err))
    fd = sys.stdin.fileno()
    try:
        with raw_terminal(fd):
            for line in (HELP, '', node.banner(), node.keyboard.speeds_line()):
                say(line)
            try:
                drive(node, fd, stop)
            finally:
                node.stop_robot()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def fail(message: str) -> NoReturn:
    """Print ``[teleop] error: message`` and exit with code 2."""
    print(f'[{NAME}] error: {message}', file=sys.stderr)
    sys.exit(2)
