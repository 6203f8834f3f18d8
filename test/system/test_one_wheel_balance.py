# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The one-wheel robot through the real simulator and bridge processes."""

from __future__ import annotations

import math
import os

from geometry_msgs.msg import Twist
from harness import call, Latest, ROBOTS, spin_until
from mr_dynamics_msgs.msg import RobotState
from mr_dynamics_msgs.srv import Step
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from tf2_msgs.msg import TFMessage

from mr_dynamics.models.one_wheel import LEAN

ROBOT = os.path.join(ROBOTS, 'one_wheel.yaml')


def roll_of(q):
    """Roll [rad] of a quaternion (ZYX convention)."""
    return math.atan2(2.0 * (q.w * q.x + q.y * q.z), 1.0 - 2.0 * (q.x * q.x + q.y * q.y))


def seconds(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


def test_the_balance_loop_follows_a_turn_for_a_minute(launch, test_node):
    # The balance loop needs its 200 Hz of commands on time: hosted in the simulator's
    # process, the bridge ticks with the steps, so fast mode gives it exactly that.
    launch('simulator', '-r', '__ns:=/ow', '--params-file', ROBOT, '-p', 'cmd_vel_bridge:=true',
           '-p', 'rate:=200.0', '-p', 'mode:=fast', '-p', 'cmd_vel_timeout:=60.0')
    # (At ~40x real time a 2 s cmd_vel timeout is 50 ms of this test's wall time: a pause of
    # this process would stop the robot. The watchdog is tested elsewhere.)
    states = Latest()
    test_node.create_subscription(RobotState, '/ow/robot_state', states, 10)
    cmd_vel = test_node.create_publisher(Twist, '/ow/cmd_vel', 10)
    spin_until(test_node, lambda: states.last and cmd_vel.get_subscription_count(), 20.0)
    command = Twist()
    command.linear.x, command.angular.z = 1.0, 0.3
    start = seconds(states.last.header.stamp)
    sent = [-1.0]

    def turning():
        t = seconds(states.last.header.stamp) - start
        if t - sent[0] >= 0.05:  # 20 Hz of sim time, as a teleop or Nav2 sends
            cmd_vel.publish(command)
            sent[0] = t
        return t > 60.0
    spin_until(test_node, turning, 120.0)
    # Every state received once (by stamp), whatever this process's pace.
    received = {seconds(m.header.stamp) - start: m.state for m in states.messages}
    leans = [abs(x[LEAN]) for x in received.values()]
    yaw_rate = states.last.state_names.index('yaw_rate')
    yaw_rates = [x[yaw_rate] for t, x in received.items() if t > 20.0]
    odoms, tfs, joints = Latest(), Latest(), Latest()
    test_node.create_subscription(Odometry, '/ow/odom', odoms, 10)
    test_node.create_subscription(JointState, '/ow/joint_states', joints, 10)
    test_node.create_subscription(TFMessage, '/tf', tfs, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE))
    spin_until(test_node, lambda: (cmd_vel.publish(command), odoms.last and tfs.last
                                   and joints.last)[1], 10.0)
    # Upright all along (the fall is at 80°), leaning into the turn, and on the commanded turn.
    assert max(leans) < math.radians(15.0)
    mean_rate = sum(yaw_rates) / len(yaw_rates)
    assert abs(mean_rate - 0.3) < 0.05 * 0.3
    state = states.last
    assert state.state[LEAN] < -math.radians(0.25)  # a left turn leans left (lean < 0)
    # Odometry and TF carry the lean as roll; the joints are the disk and the reaction wheel.
    odom = odoms.last
    assert abs(roll_of(odom.pose.pose.orientation) - state.state[LEAN]) < math.radians(1.0)
    tf = next(t for m in reversed(tfs.messages) for t in m.transforms
              if t.child_frame_id == 'base_link')
    assert abs(roll_of(tf.transform.rotation) - state.state[LEAN]) < math.radians(1.0)
    assert list(joints.last.name) == ['wheel_joint', 'reaction_wheel_joint']


def test_a_fall_stops_the_integration_with_a_clear_fault(launch, test_node):
    proc = launch('simulator', '-r', '__ns:=/fall', '--params-file', ROBOT,
                  '-p', 'mode:=lockstep', '-p', 'command_timeout:=100.0')
    commands = test_node.create_publisher(Float64MultiArray, '/fall/commands', 10)
    step = test_node.create_client(Step, '/fall/step')

    def holding():
        commands.publish(Float64MultiArray(data=[0.0, 0.5]))  # a reaction torque topples it
        state = call(test_node, step, Step.Request(steps=0), idempotent=True).state
        return state.wheel_effort[1] == 0.5
    spin_until(test_node, holding)
    response = call(test_node, step, Step.Request(steps=20000))
    assert not response.success and 'fallen' in response.message
    lean = abs(response.state.state[LEAN])
    assert math.radians(80.0) <= lean < math.radians(85.0)  # stopped at the fall, not at 90°
    assert all(math.isfinite(v) for v in response.state.state)
    assert 'fallen' in proc.output() and proc.alive()
