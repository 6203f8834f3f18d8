# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The cmd_vel bridge under bad time: clock jumps back, robot_state on another timeline, no
simulator. Real processes over DDS; where the test plays the simulator, it publishes /clock and
robot_state itself, so that it sets both timelines."""

from __future__ import annotations

import os
import re
import time
from typing import Any, Callable

from geometry_msgs.msg import Twist
from harness import call, Latest, ROBOTS, spin_until
from mr_dynamics import models
from mr_dynamics_msgs.msg import RobotState, WheelCommand
from mr_dynamics_msgs.srv import Reset
import rclpy
from rosgraph_msgs.msg import Clock

DIFF_DRIVE = os.path.join(ROBOTS, 'diff_drive.yaml')
MS = 1_000_000


def seconds(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class Robot:
    """The test side of one namespace: cmd_vel out, robot_state and wheel_commands in."""

    def __init__(self, node: Any, ns: str) -> None:
        self.node, self.ns = node, ns
        self.cmd = node.create_publisher(Twist, f'/{ns}/cmd_vel', 10)
        self.states, self.wheels = Latest(), Latest()
        node.create_subscription(RobotState, f'/{ns}/robot_state', self.states, 100)
        node.create_subscription(WheelCommand, f'/{ns}/wheel_commands', self.wheels, 1000)
        self._next_cmd = 0.0

    def command(self, vx: float) -> None:
        """Publish cmd_vel vx at 20 Hz of wall time (call often)."""
        if time.monotonic() >= self._next_cmd:
            twist = Twist()
            twist.linear.x = vx
            self.cmd.publish(twist)
            self._next_cmd = time.monotonic() + 0.05

    def drive_until(self, done: Callable[[], Any], timeout: float = 15.0) -> Any:
        """Command 0.3 m/s until ``done()`` is truthy (AssertionError after ``timeout`` s)."""
        def step() -> Any:
            self.command(0.3)
            return done()
        return spin_until(self.node, step, timeout)

    def state_after(self, t: float) -> RobotState | None:
        """The first robot_state stamped after ``t`` s among those received, if any."""
        return next((m for m in self.states.messages if seconds(m.header.stamp) > t), None)

    def moving_by(self, t: float) -> bool:
        """Whether a robot_state stamped at most ``t`` s shows the robot moving at > 0.1 m/s."""
        return any(seconds(m.header.stamp) <= t and m.twist.linear.x > 0.1
                   for m in self.states.messages)


def start_loop(launch: Any, node: Any, ns: str) -> tuple[Any, Any, Robot]:
    sim = launch('simulator', '-r', f'__ns:=/{ns}', '--params-file', DIFF_DRIVE)
    bridge = launch('cmd_vel_bridge', '-r', f'__ns:=/{ns}', '--params-file', DIFF_DRIVE)
    robot = Robot(node, ns)
    spin_until(node, lambda: robot.states.last is not None
               and robot.cmd.get_subscription_count() > 0, 15.0)
    return sim, bridge, robot


JUMP = re.compile(r'/clock = ([0-9.]+) s: jumped back from')


def drive_for_a_while(robot: Robot, duration: float = 3.0) -> None:
    """Drive for ``duration`` s of sim time (the clock the bridge will see jump back)."""
    start = seconds(robot.states.last.header.stamp)
    robot.drive_until(lambda: robot.state_after(start + duration))
    assert robot.moving_by(start + duration)


def new_timeline(robot: Robot) -> int | None:
    """Index of the first robot_state after the last jump back of the stamps, if any."""
    stamps = [seconds(m.header.stamp) for m in robot.states.messages]
    return next((i for i in range(len(stamps) - 1, 0, -1) if stamps[i] < stamps[i - 1]), None)


def drives_again_within(robot: Robot, bridge: Any, within: float) -> None:
    """After the bridge saw the clock jump back: the robot moves within ``within`` s of it."""
    jumped_to = float(robot.drive_until(lambda: JUMP.search(bridge.output())).group(1))
    del robot.states.messages[:robot.drive_until(lambda: new_timeline(robot))]
    robot.drive_until(lambda: robot.state_after(jumped_to + within))
    assert robot.moving_by(jumped_to + within), f'no drive within {within} s of sim time'


def test_the_bridge_drives_a_restarted_simulator_within_a_second(launch, test_node):
    sim, bridge, robot = start_loop(launch, test_node, 'jump_restart')
    drive_for_a_while(robot, 6.0)
    assert sim.interrupt() == 0
    launch('simulator', '-r', '__ns:=/jump_restart', '--params-file', DIFF_DRIVE)
    # 1 s, plus up to 2 s for DDS to match the new simulator's topics with the bridge's on a
    # loaded machine (its /clock may arrive first); the bridge of before stayed silent for the
    # old run's 6 s.
    drives_again_within(robot, bridge, 3.0)


def test_the_bridge_drives_again_after_a_reset_of_sim_time(launch, test_node):
    _, bridge, robot = start_loop(launch, test_node, 'jump_reset')
    drive_for_a_while(robot)
    client = test_node.create_client(Reset, '/jump_reset/reset')
    assert call(test_node, client, Reset.Request(reset_time=True)).success
    drives_again_within(robot, bridge, 1.0)


class FakeSimulator:
    """The test node as a simulator: /clock in 5 ms steps, robot_state of a robot at rest every
    10 ms stamped ``offset`` s away from the clock, and cmd_vel at 20 Hz of that clock."""

    def __init__(self, node: Any, ns: str, publish_state: bool = True) -> None:
        self.node = node
        self.robot = Robot(node, ns)
        self.model = models.create('diff_drive')
        self.clock = node.create_publisher(Clock, '/clock', 10)
        self.state = node.create_publisher(RobotState, f'/{ns}/robot_state', 10) \
            if publish_state else None
        self.now_ns = 10_000 * MS
        self.offset_ns = 0

    def run_until(self, done: Callable[[], Any], sim_seconds: float) -> Any:
        """Advance the clock until ``done()`` is truthy or ``sim_seconds`` have passed."""
        end = self.now_ns + int(sim_seconds * 1e9)
        while self.now_ns < end:
            self.now_ns += 5 * MS
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(self.now_ns, 10**9)
            self.clock.publish(msg)
            if self.state is not None and self.now_ns % (10 * MS) == 0:
                self.state.publish(self._robot_state(self.now_ns + self.offset_ns))
            if self.now_ns % (50 * MS) == 0:
                twist = Twist()
                twist.linear.x = 0.3
                self.robot.cmd.publish(twist)
            rclpy.spin_once(self.node, timeout_sec=0.002)
            value = done()
            if value:
                return value
        return done()

    def _robot_state(self, stamp_ns: int) -> RobotState:
        msg = RobotState(state_names=list(self.model.state_names),
                         state=self.model.default_state().tolist())
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
        return msg


def start_fake(launch: Any, node: Any, ns: str, publish_state: bool = True
               ) -> tuple[Any, FakeSimulator]:
    bridge = launch('cmd_vel_bridge', '-r', f'__ns:=/{ns}', '--params-file', DIFF_DRIVE)
    fake = FakeSimulator(node, ns, publish_state)
    spin_until(node, lambda: fake.robot.cmd.get_subscription_count() > 0
               and fake.clock.get_subscription_count() > 0, 15.0)
    return bridge, fake


def test_robot_state_on_another_timeline_stops_the_bridge_until_it_agrees(launch, test_node):
    bridge, fake = start_fake(launch, test_node, 'timeline')
    wheels = fake.robot.wheels
    fake.offset_ns = -5000 * MS  # robot_state 5 s behind the clock
    assert fake.run_until(lambda: re.search(r'5\.0\d\d s behind the clock', bridge.output()),
                          3.0)
    fake.run_until(lambda: False, 0.3)
    assert not wheels.messages  # never commanded
    fake.offset_ns = 0  # the stamps agree: the bridge commands
    assert fake.run_until(lambda: any(any(m.values) for m in wheels.messages), 2.0)
    assert 'again; commanding' in bridge.output()
    switched_ns = fake.now_ns
    fake.offset_ns = 5000 * MS  # robot_state 5 s ahead of the clock
    assert fake.run_until(lambda: re.search(r'(4\.99\d|5\.00\d) s ahead of the clock',
                                            bridge.output()), 3.0)
    fake.run_until(lambda: False, 0.5)
    late = [m for m in wheels.messages
            if seconds(m.header.stamp) * 1e9 > switched_ns + 50 * MS]
    brakes = [m for m in wheels.messages if seconds(m.header.stamp) == 0.0]
    assert not late  # nothing commanded on the mismatched state ...
    assert len(brakes) == 1 and not any(brakes[0].values)  # ... but one zero command
    log = bridge.output()
    assert 'does not follow /clock' in log and 'two clocks' in log


def test_a_namespace_without_a_simulator_gets_no_commands(launch, test_node):
    bridge, fake = start_fake(launch, test_node, 'lonely', publish_state=False)
    assert fake.run_until(lambda: 'no robot_state on /lonely/robot_state' in bridge.output(),
                          3.0)
    fake.run_until(lambda: False, 0.5)
    assert not fake.robot.wheels.messages
    assert bridge.alive()
