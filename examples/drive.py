# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Drive the simulated robot forward in a gentle arc for three seconds, then stop."""
import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry

rclpy.init()
node = rclpy.create_node('drive_example')
cmd_vel = node.create_publisher(Twist, 'cmd_vel', 10)
odom = []
node.create_subscription(Odometry, 'odom', odom.append, 10)
while not (cmd_vel.get_subscription_count() and odom):  # discovery takes a moment
    rclpy.spin_once(node, timeout_sec=0.1)
twist = Twist()
twist.linear.x, twist.angular.z = 0.3, 0.5  # [m/s], [rad/s]
end = node.get_clock().now().nanoseconds + 3_000_000_000
while node.get_clock().now().nanoseconds < end:  # wall time: 20 Hz like a teleop
    cmd_vel.publish(twist)
    rclpy.spin_once(node, timeout_sec=0.05)
cmd_vel.publish(Twist())
p = odom[-1].pose.pose.position
print(f'odometry: x = {p.x:.2f} m, y = {p.y:.2f} m')
rclpy.shutdown()
