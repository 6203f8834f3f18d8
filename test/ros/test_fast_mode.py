# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Fast mode in process: its outputs, sent in bursts, arrive in order, all before a pause ends."""

from __future__ import annotations

import copy

from mr_dynamics_msgs.srv import Step
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool

from mr_dynamics import models
from mr_dynamics.nodes.simulator_node import SimulatorNode
from mr_dynamics.ros import conversions as conv

PERIOD_NS = 10_000_000  # odometry at the default publish_rate, 100 Hz
DEEP = QoSProfile(depth=100_000)  # the test's reader never drops a message


def last_publish_step(time_ns: int) -> int:
    return time_ns - time_ns % PERIOD_NS


def test_fast_mode_outputs_arrive_in_order_and_all_before_pause_returns(in_process):
    ros = in_process('-r', '__ns:=/fast', '-p', 'mode:=fast', '-p', 'model.kind:=diff_drive')
    odom: list[int] = []
    clock: list[int] = []
    ros.client.create_subscription(
        Odometry, '/fast/odom', lambda m: odom.append(conv.time_to_ns(m.header.stamp)), DEEP)
    ros.client.create_subscription(
        Clock, '/clock', lambda m: clock.append(conv.time_to_ns(m.clock)), DEEP)
    node = ros.add(SimulatorNode(context=ros.context))
    ros.spin_until(lambda: len(odom) > 200)
    pause = ros.client.create_client(SetBool, '/fast/pause')
    assert ros.call(pause, SetBool.Request(data=True)).message == 'paused'
    paused_ns = node.sim.time_ns
    assert paused_ns > odom[0]
    # Everything made before the pause was published: the last publish step's odometry and
    # the clock of the time it stopped at come without another step.
    ros.spin_until(lambda: odom[-1] == last_publish_step(paused_ns) and clock[-1] == paused_ns)
    assert set(np.diff(odom)) == {PERIOD_NS}  # every publish step's, in order
    assert np.all(np.diff(clock) >= 0)  # never back (the pause repeats the time it stops at)
    # A step request while paused publishes its outputs as it goes, before it returns.
    step = ros.client.create_client(Step, '/fast/step')
    stepped = ros.call(step, Step.Request(steps=25))
    assert stepped.success and conv.time_to_ns(stepped.sim_time) == paused_ns + 25_000_000
    ros.spin_until(lambda: odom[-1] == last_publish_step(paused_ns + 25_000_000))
    assert set(np.diff(odom)) == {PERIOD_NS}


def truth_values(msg: Odometry) -> tuple[float, ...]:
    p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w, t.linear.x, t.linear.y, t.linear.z,
            t.angular.x, t.angular.y, t.angular.z)


@pytest.mark.parametrize('kind', models.KINDS)
def test_fast_mode_steps_as_the_simulation_alone(in_process, kind):
    """
    Fast mode's tight stepping loop gives the doubles of the same Simulation stepped alone.

    A held input, then (past command_timeout) the watchdog's: the ground truth of every
    publish step, in order, equals the reference's at that step, up to a fault if one comes.
    """
    ros = in_process('-r', f'__ns:=/f_{kind}', '-p', 'mode:=fast', '-p', f'model.kind:={kind}',
                     '-p', 'command_timeout:=0.3', '-p', 'foxglove_port:=0')
    truth: list[tuple[int, tuple[float, ...]]] = []
    ros.client.create_subscription(
        Odometry, f'/f_{kind}/ground_truth',
        lambda m: truth.append((conv.time_to_ns(m.header.stamp), truth_values(m))), DEEP)
    node = SimulatorNode(context=ros.context)
    reference = copy.deepcopy(node.sim)
    _, high = reference.model.input_limits()
    u = np.minimum(0.3 * high, 1.0)
    node.apply_input(u)
    reference.hold(u)
    ros.add(node)
    ros.spin_until(lambda: (truth and truth[-1][0] >= 800_000_000) or node.sim.fault)
    node.set_paused(True)
    assert len(truth) >= 10
    stamps = [t for t, _ in truth]
    assert stamps == sorted(set(stamps)) and all(t % PERIOD_NS == 0 for t in stamps)
    for t, values in truth:
        while reference.time_ns < t and reference.step():
            pass
        assert reference.time_ns == t, f'the reference stopped at {reference.time_ns} ns'
        model, x = reference.model, reference.x
        (position, orientation), (linear, angular) = model.pose3d(x), model.body_twist3d(
            x, reference.applied_input())
        assert values == (*position, *orientation, *linear, *angular), t
