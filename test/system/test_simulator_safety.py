# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The simulator under hostile requests and shared clocks, as real processes over DDS."""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from harness import call, Latest, spin_until
from mr_dynamics_msgs.msg import RobotState
from mr_dynamics_msgs.srv import SetPose, Step
from nav_msgs.msg import Odometry
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool
from test_simulator import DIFF_DRIVE, Sim, start_lockstep

from mr_dynamics import pacing


def test_a_negative_or_huge_step_count_is_refused_at_once(launch, test_node):
    proc = start_lockstep(launch, 'huge')
    sim = Sim(test_node, 'huge')
    for steps in (2 ** 32 - 1, pacing.MAX_STEPS_PER_CALL + 1):
        response = call(test_node, sim.step_client, Step.Request(steps=steps),
                        idempotent=True)  # refused: a repeat has no effect
        assert not response.success and f'steps = {steps}' in response.message
        assert response.step == 0
    assert sim.step(5).step == 5
    assert proc.interrupt() == 0


def test_pause_interrupts_a_long_step_and_the_node_stays_alive(launch, test_node):
    proc = start_lockstep(launch, 'long')
    sim = Sim(test_node, 'long')
    diagnostics = Latest()
    test_node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics, 10)
    sim.step(1)
    future = sim.step_client.call_async(Step.Request(steps=pacing.MAX_STEPS_PER_CALL))
    states = Latest()
    test_node.create_subscription(RobotState, '/long/robot_state', states, 10)
    spin_until(test_node, lambda: states.last and states.last.step > 2000)  # stepping
    count = len(diagnostics.messages)
    spin_until(test_node, lambda: len(diagnostics.messages) > count, 5.0)  # diagnostics alive
    pause = call(test_node, sim.pause_client, SetBool.Request(data=True))
    assert pause.success  # answered while the step call runs
    response = spin_until(test_node, lambda: future.done() and future.result(), 10.0)
    assert not response.success and 'interrupted after' in response.message
    assert 1 < response.step < pacing.MAX_STEPS_PER_CALL
    assert sim.step(10).step == response.step + 10  # and stepping works again
    assert proc.interrupt() == 0


def test_sigint_during_a_long_step_exits_promptly(launch, test_node):
    proc = start_lockstep(launch, 'sigint')
    sim = Sim(test_node, 'sigint')
    sim.step(1)
    sim.step_client.call_async(Step.Request(steps=pacing.MAX_STEPS_PER_CALL))
    states = Latest()
    test_node.create_subscription(RobotState, '/sigint/robot_state', states, 10)
    spin_until(test_node, lambda: states.last and states.last.step > 2000)
    started = time.monotonic()
    assert proc.interrupt(timeout=10.0) == 0
    assert time.monotonic() - started < 5.0


@pytest.mark.parametrize('z, q, fragment', [
    (0.3, (0.0, 0.0, 0.0, 1.0), 'position.z = 0.3'),
    (0.0, (math.sin(0.1), 0.0, 0.0, math.cos(0.1)), 'roll = 0.2'),
    (0.0, (0.0, math.sin(0.1), 0.0, math.cos(0.1)), 'pitch = 0.2'),
])
def test_set_pose_refuses_a_3d_pose_for_a_planar_robot(launch, test_node, z, q, fragment):
    start_lockstep(launch, 'planar')
    sim = Sim(test_node, 'planar')
    request = SetPose.Request()
    request.pose.position.x, request.pose.position.z = 1.0, z
    o = request.pose.orientation
    o.x, o.y, o.z, o.w = q
    response = call(test_node, sim.pose_client, request, idempotent=True)  # refused: no effect
    assert not response.success and fragment in response.message
    assert sim.step(0).state.pose.position.x == 0.0  # nothing moved


def test_nan_initial_pose_is_refused_at_start_up(launch):
    proc = launch('simulator', '--params-file', DIFF_DRIVE, '-p',
                  'initial_pose:=[0.0, .nan, 0.0]')
    assert proc.proc.wait(20) == 2
    lines = [line for line in proc.output().splitlines() if 'error' in line]
    assert len(lines) == 1 and 'initial_pose' in lines[0] and 'nan' in lines[0]


def test_a_second_clock_publisher_is_reported(launch, test_node):
    first = launch('simulator', '-r', '__ns:=/c1', '--params-file', DIFF_DRIVE)
    second = launch('simulator', '-r', '__ns:=/c2', '--params-file', DIFF_DRIVE)
    spin_until(test_node, lambda: 'other /clock publisher' in first.output()
               and 'other /clock publisher' in second.output(), 10.0)
    assert first.alive() and second.alive()


def test_two_simulators_in_one_namespace_are_reported(launch, test_node):
    first = launch('simulator', '-r', '__ns:=/same', '--params-file', DIFF_DRIVE,
                   '-p', 'publish_clock:=false')
    launch('simulator', '-r', '__ns:=/same', '--params-file', DIFF_DRIVE,
           '-p', 'publish_clock:=false')
    spin_until(test_node, lambda: 'another node is called /same/simulator' in first.output(),
               10.0)


def seconds(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


def test_a_simulator_without_clock_follows_the_graph_clock(launch, test_node):
    launch('simulator', '-r', '__ns:=/lead', '--params-file', DIFF_DRIVE)
    clocks = Latest()
    test_node.create_subscription(Clock, '/clock', clocks, QoSProfile(
        depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    spin_until(test_node, lambda: clocks.last and clocks.last.clock.sec >= 2, 15.0)
    follower = launch('simulator', '-r', '__ns:=/follow', '--params-file', DIFF_DRIVE,
                      '-p', 'publish_clock:=false')
    gaps = []  # /clock at arrival minus the odometry stamp [s]
    test_node.create_subscription(Odometry, '/follow/odom', lambda msg: gaps.append(
        seconds(clocks.last.clock) - seconds(msg.header.stamp)), 10)
    spin_until(test_node, lambda: len(gaps) >= 100, 15.0)
    gaps.sort()
    # On the leader's timeline (an own timeline would be 2 s or more behind): the median
    # within one publish period (10 ms) of /clock; the tails are delivery order and CPU
    # starvation on a loaded 2-core machine.
    assert -0.05 < gaps[0] and abs(gaps[len(gaps) // 2]) < 0.010
    assert gaps[9 * len(gaps) // 10] < 0.5
    assert 'timeline set to /clock' in follower.output()
