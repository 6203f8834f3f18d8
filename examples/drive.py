# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Drive the simulated robot along an arc for three seconds of sim time, then stop."""
import time

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry

rclpy.init()
node = rclpy.create_node('drive_example')
cmd_vel = node.create_publisher(Twist, 'cmd_vel', 10)
odom = []
node.create_subscription(Odometry, 'odom', odom.append, 10)
deadline = time.monotonic() + 30.0  # [s] of wall time to find the simulator and the bridge
while not (cmd_vel.get_subscription_count() and odom):  # discovery takes a moment
    if time.monotonic() > deadline:
        raise SystemExit('no odom or no cmd_vel subscriber after 30 s: is scripts/run.sh '
                         'running, with the same ROS_DOMAIN_ID?')
    rclpy.spin_once(node, timeout_sec=0.1)


def sim_time():
    """Sim time [s] of the latest odometry."""
    return odom[-1].header.stamp.sec + odom[-1].header.stamp.nanosec * 1e-9


twist = Twist()
twist.linear.x, twist.angular.z = 0.3, 0.5  # [m/s], [rad/s]
started = None  # sim time when the robot started moving
deadline = time.monotonic() + 30.0
while started is None or sim_time() < started + 3.0:
    if started is None and time.monotonic() > deadline:
        raise SystemExit('the robot did not move in 30 s: does the bridge receive /clock?')
    cmd_vel.publish(twist)  # about 20 Hz, like a teleop
    for _ in range(5):
        rclpy.spin_once(node, timeout_sec=0.01)
    if started is None and odom[-1].twist.twist.linear.x > 0.01:
        started = sim_time()
cmd_vel.publish(Twist())
p = odom[-1].pose.pose.position
print(f'odometry: x = {p.x:.2f} m, y = {p.y:.2f} m')
rclpy.shutdown()
