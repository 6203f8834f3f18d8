# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Conversions between model arrays and ROS messages."""

from __future__ import annotations

import math
from typing import Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, Quaternion, TransformStamped, Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState


def sim_time(step: int, dt_ns: int) -> Time:
    """builtin_interfaces/Time of ``step`` steps of ``dt_ns`` nanoseconds."""
    total = step * dt_ns
    return Time(sec=total // 1_000_000_000, nanosec=total % 1_000_000_000)


def time_to_ns(stamp: Time) -> int:
    """Nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def set_pose(msg: Pose, position: Sequence[float], quaternion: Sequence[float]) -> None:
    """Fill a geometry_msgs/Pose in place."""
    msg.position.x, msg.position.y, msg.position.z = (float(v) for v in position)
    o = msg.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in quaternion)


def set_twist(msg: Twist, linear: Sequence[float], angular: Sequence[float]) -> None:
    """Fill a geometry_msgs/Twist in place."""
    msg.linear.x, msg.linear.y, msg.linear.z = (float(v) for v in linear)
    msg.angular.x, msg.angular.y, msg.angular.z = (float(v) for v in angular)


def odometry_message(frame_id: str, child_frame_id: str, pose_covariance: Sequence[float],
                     twist_covariance: Sequence[float]) -> Odometry:
    """An Odometry with frames and covariance set, to be refilled by :func:`fill_odometry`."""
    msg = Odometry()
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.covariance = diagonal_covariance(pose_covariance)
    msg.twist.covariance = diagonal_covariance(twist_covariance)
    return msg


def fill_odometry(msg: Odometry, stamp: Time, position: Sequence[float],
                  quaternion: Sequence[float], linear: Sequence[float],
                  angular: Sequence[float]) -> Odometry:
    """Refill stamp, pose and body twist of an Odometry in place (frames, covariance kept)."""
    msg.header.stamp = stamp
    set_pose(msg.pose.pose, position, quaternion)
    set_twist(msg.twist.twist, linear, angular)
    return msg


def diagonal_covariance(diagonal: Sequence[float]) -> list[float]:
    """Row-major 6x6 covariance with ``diagonal`` (x, y, z, rotX, rotY, rotZ)."""
    cov = [0.0] * 36
    for i, value in enumerate(diagonal):
        cov[7 * i] = float(value)
    return cov


def fill_transform(tf: TransformStamped, odom: Odometry) -> TransformStamped:
    """Refill ``tf`` with the transform header.frame_id -> child_frame_id an Odometry carries."""
    tf.header = odom.header
    tf.child_frame_id = odom.child_frame_id
    p, t = odom.pose.pose.position, tf.transform.translation
    t.x, t.y, t.z = p.x, p.y, p.z
    tf.transform.rotation = odom.pose.pose.orientation
    return tf


def transform_from_odometry(odom: Odometry) -> TransformStamped:
    """The TF transform header.frame_id -> child_frame_id carried by an Odometry."""
    return fill_transform(TransformStamped(), odom)


def joint_state(stamp: Time, names: Sequence[str], position: Sequence[float],
                velocity: Sequence[float], effort: Sequence[float]) -> JointState:
    """sensor_msgs/JointState with equal-length arrays."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(v) for v in effort]
    return msg


def yaw_from_quaternion(q: Quaternion) -> float:
    """Yaw [rad] of a quaternion (ZYX convention)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
