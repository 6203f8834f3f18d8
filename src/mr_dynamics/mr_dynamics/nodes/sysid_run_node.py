# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
sysid_run: drive a robot through the SysId tests and record each to a bag.

``sysid_run --robot ROBOT.yaml -o DIR [--tests NAME,...] [--ramp R] [--step S] [--duration T]
[--max-distance M] [--max-speed V] [--settle S] [--no-reset] [--use-sim-time]`` plus ROS
arguments (``-r __ns:=/robot1`` addresses that robot). For each test it starts the recorder on
the robot's topics (bag ``DIR/<test>``), resets the simulator (unless ``--no-reset``: a real
robot), sends the test's wheel commands at 100 Hz until its duration or a safety limit (distance
from the start, speed: from ``odom``), holds zero for ``--settle`` s and closes the bag.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from typing import Any

from ament_index_python.packages import get_package_prefix, PackageNotFoundError
from mr_dynamics_msgs.msg import WheelCommand
from mr_dynamics_msgs.srv import Reset
from nav_msgs.msg import Odometry
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args

from .. import config, sysid
from ..ros import conversions as conv

COMMAND_PERIOD = 0.01  # [s] of wall time between wheel commands (100 Hz)
RECORDED = ('wheel_commands', 'applied_commands', 'joint_states', 'odom', 'ground_truth',
            'robot_state')
DISCOVERY_TIMEOUT = 20.0  # [s] of wall time for the recorder and the robot to appear


def parse_options(argv: list[str]) -> argparse.Namespace:
    """Parse the command line without its ROS arguments; exit 2 with one line if wrong."""
    parser = argparse.ArgumentParser(prog='sysid_run', description=__doc__.splitlines()[1])
    parser.add_argument('--robot', required=True, help='robot file (kind, actuator, joints)')
    parser.add_argument('-o', '--output', required=True, help='directory for the test bags')
    parser.add_argument('--tests', help='comma-separated test names (default: all)')
    parser.add_argument('--ramp', type=float, help='quasistatic ramp [V/s or N·m/s]')
    parser.add_argument('--step', type=float, help='dynamic step [V or N·m]')
    parser.add_argument('--duration', type=float, default=10.0, help='longest test [s]')
    parser.add_argument('--max-distance', type=float, default=3.0, help='safety stop [m]')
    parser.add_argument('--max-speed', type=float, default=math.inf, help='safety stop [m/s]')
    parser.add_argument('--settle', type=float, default=1.0, help='zero input after a test [s]')
    parser.add_argument('--no-reset', action='store_true', help='do not reset the simulator '
                        'before each test (a real robot)')
    parser.add_argument('--use-sim-time', action='store_true', help='time tests and stamp '
                        'bags with /clock (a simulator)')
    options = parser.parse_args(argv)
    for name in ('max_distance', 'max_speed', 'settle'):
        value = getattr(options, name)
        if math.isnan(value) or value <= 0.0 or (name == 'settle' and math.isinf(value)):
            parser.error(f'--{name.replace("_", "-")} {value!r}: must be a number > 0'
                         + ('' if name == 'settle' else ' (inf: no limit)'))
    if os.path.exists(options.output):
        parser.error(f'-o {options.output}: exists already (bags are never overwritten)')
    return options


def recorder_executable() -> str:
    """Return the recorder of this installation."""
    try:
        return os.path.join(get_package_prefix('mr_dynamics'), 'lib', 'mr_dynamics', 'recorder')
    except PackageNotFoundError:
        return shutil.which('recorder') or 'recorder'


class SysidRun(Node):
    """Runs the tests one after the other; see the module docstring."""

    def __init__(self, options: argparse.Namespace, model: Any, joints: tuple[str, ...],
                 tests: list[sysid.Experiment]) -> None:
        overrides = [Parameter('use_sim_time', value=True)] if options.use_sim_time else []
        super().__init__('sysid_run', parameter_overrides=overrides)
        self.options, self.joints, self.tests = options, joints, tests
        self.mode = WheelCommand.VOLTAGE if model.actuator_kind == 'dc_motor' \
            else WheelCommand.EFFORT
        self.limits = sysid.SafetyLimits(options.max_distance, options.max_speed)
        self.commands = self.create_publisher(WheelCommand, 'wheel_commands', 10)
        self._matched = 0  # readers matched to wheel_commands before the recorder started
        self.odom: Odometry | None = None
        self.create_subscription(Odometry, 'odom', self._on_odom, 10)
        self.reset_client = self.create_client(Reset, 'reset')

    def _on_odom(self, msg: Odometry) -> None:
        self.odom = msg

    def now(self) -> float:
        """Return this node's time [s] (sim time with --use-sim-time)."""
        return self.get_clock().now().nanoseconds * 1e-9

    def spin_until(self, predicate: Any, timeout: float, what: str) -> None:
        """Spin until ``predicate()``; RuntimeError naming ``what`` after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise RuntimeError(f'gave up after {timeout:g} s waiting for {what}')
            rclpy.spin_once(self, timeout_sec=0.05)

    def send(self, values: Any) -> None:
        """Publish one wheel command, stamped now."""
        msg = WheelCommand(mode=self.mode, joint_names=list(self.joints),
                           values=[float(v) for v in values])
        msg.header.stamp = conv.stamp(self.get_clock().now().nanoseconds)
        self.commands.publish(msg)

    def run_all(self) -> None:
        """Run every test; each ends in a closed bag."""
        self.spin_until(lambda: self.odom is not None and self.commands.get_subscription_count(),
                        DISCOVERY_TIMEOUT, 'the robot (odom, and a wheel_commands subscriber)')
        os.makedirs(self.options.output)
        for test in self.tests:
            reason = self.run_one(test)
            self.get_logger().info(f'{test.name}: {reason}; bag {self.bag_path(test)}')

    def bag_path(self, test: sysid.Experiment) -> str:
        return os.path.join(self.options.output, test.name)

    def run_one(self, test: sysid.Experiment) -> str:
        """Record one test; return why it ended."""
        if not self.options.no_reset:
            self.reset()  # before the recording starts: the bag holds no jump of the state
        recorder = self.start_recorder(test)
        try:
            assert self.odom is not None
            start = self.odom.pose.pose.position
            x0, y0, t0 = start.x, start.y, self.now()
            reason = f'{test.duration:g} s done'
            while self.now() - t0 < test.duration:
                self.send(test.command(self.now() - t0))
                rclpy.spin_once(self, timeout_sec=COMMAND_PERIOD)
                pose, twist = self.odom.pose.pose.position, self.odom.twist.twist
                stop = self.limits.reason(math.hypot(pose.x - x0, pose.y - y0),
                                          twist.linear.x, twist.angular.z)
                if stop:
                    reason = f'stopped at {self.now() - t0:.2f} s: {stop}'
                    break
            settle = self.now()
            while self.now() - settle < self.options.settle:
                self.send([0.0] * len(self.joints))
                rclpy.spin_once(self, timeout_sec=COMMAND_PERIOD)
        finally:
            recorder.send_signal(signal.SIGINT)
            recorder.wait(30)
            self.spin_until(lambda: self.commands.get_subscription_count() <= self._matched,
                            DISCOVERY_TIMEOUT, 'the recorder to leave wheel_commands')
        return reason

    def start_recorder(self, test: sysid.Experiment) -> subprocess.Popen[bytes]:
        """
        Start the recorder on the robot's topics and wait until it subscribed.

        Subscribed in the graph is not yet matched: a fast-mode test lasts a fraction of a
        second, so this also waits until its wheel_commands reader has matched this node's
        writer (the other topics' writers match it in the same discovery exchange).
        """
        topics = [self.resolve_topic_name(t) for t in RECORDED]
        present = [t for t in topics if self.count_publishers(t)]
        before = {t: self.count_subscribers(t) for t in present}
        self._matched = self.commands.get_subscription_count()
        args = [recorder_executable(), '-o', self.bag_path(test), *topics]
        args += ['--use-sim-time'] if self.options.use_sim_time else []
        recorder = subprocess.Popen(args, stdout=subprocess.DEVNULL)
        self.spin_until(lambda: all(self.count_subscribers(t) > n for t, n in before.items())
                        and self.commands.get_subscription_count() > self._matched,
                        DISCOVERY_TIMEOUT, f'the recorder to subscribe to {", ".join(present)}')
        return recorder

    def reset(self) -> None:
        """Reset the simulator and wait for odometry from after the reset."""
        self.spin_until(self.reset_client.service_is_ready, DISCOVERY_TIMEOUT,
                        'the reset service (use --no-reset for a real robot)')
        future = self.reset_client.call_async(Reset.Request())
        self.spin_until(future.done, DISCOVERY_TIMEOUT, 'the reset reply')
        before = self.now()
        self.odom = None
        self.spin_until(lambda: self.odom is not None and conv.time_to_ns(
            self.odom.header.stamp) * 1e-9 >= before, DISCOVERY_TIMEOUT, 'odometry after reset')


def main(args: list[str] | None = None) -> None:
    """Entry point; bad options or robot files: one line, exit code 2."""
    argv = list(sys.argv if args is None else args)
    options = parse_options(remove_ros_args(argv)[1:])
    try:
        model, joints = config.load_robot(options.robot)
        tests = sysid.standard_tests(model, options.ramp, options.step, options.duration)
        if options.tests:
            wanted = options.tests.split(',')
            unknown = sorted(set(wanted) - {t.name for t in tests})
            if unknown:
                raise ValueError(f'--tests: unknown {", ".join(unknown)}; the tests are '
                                 f'{", ".join(t.name for t in tests)}')
            tests = [t for t in tests if t.name in wanted]
    except ValueError as err:
        print(f'[sysid_run] error: {err}', file=sys.stderr)
        sys.exit(2)
    rclpy.init(args=argv)
    node = SysidRun(options, model, joints, tests)
    try:
        node.run_all()
    except RuntimeError as err:
        node.get_logger().error(str(err))
        sys.exit(1)
    except KeyboardInterrupt:
        pass
    finally:
        node.send([0.0] * len(joints))
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
