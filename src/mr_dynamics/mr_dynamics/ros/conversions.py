# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Conversions between model arrays and ROS messages."""

from __future__ import annotations

import math
from typing import Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, Quaternion, TransformStamped, Twist, Vector3
from mr_dynamics_msgs.msg import RobotState
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from ..snapshot import RobotSnapshot


def stamp(time_ns: int) -> Time:
    """builtin_interfaces/Time of ``time_ns`` nanoseconds (>= 0)."""
    sec, nanosec = divmod(int(time_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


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
    """Make an Odometry with frames and covariance set, to be refilled by :func:`fill_odometry`."""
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
    """Return the TF transform header.frame_id -> child_frame_id carried by an Odometry."""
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


def roll_pitch_from_quaternion(q: Quaternion) -> tuple[float, float]:
    """Roll and pitch [rad] of a quaternion (ZYX convention), for any norm > 0."""
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    x, y, z, w = q.x / norm, q.y / norm, q.z / norm, q.w / norm
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch


def robot_state(snap: RobotSnapshot, world_frame: str, base_frame: str) -> RobotState:
    """
    Build the mr_dynamics_msgs/RobotState of a snapshot.

    Pose in ``world_frame``, twist in ``base_frame``.
    """
    msg = RobotState()
    msg.header.stamp = stamp(snap.time_ns)
    msg.header.frame_id = world_frame
    msg.child_frame_id = base_frame
    msg.model_kind = snap.kind
    msg.step = snap.step
    set_pose(msg.pose, snap.position, snap.orientation)
    set_twist(msg.twist, snap.linear_velocity, snap.angular_velocity)
    set_twist(msg.accel, snap.linear_acceleration, snap.angular_acceleration)
    msg.joint_names = list(snap.joint_names)
    msg.wheel_position = snap.wheel_position
    msg.wheel_velocity = snap.wheel_velocity
    msg.wheel_effort = snap.wheel_effort
    msg.motor_voltage = snap.motor_voltage
    msg.motor_current = snap.motor_current
    msg.slip_ratio = snap.slip_ratio
    msg.slip_angle = snap.slip_angle
    msg.contact_force = [Vector3(x=fx, y=fy, z=fz) for fx, fy, fz in snap.contact_force]
    msg.kinetic_energy = snap.kinetic_energy
    msg.dissipated_power = snap.dissipated_power
    msg.state_names = list(snap.state_names)
    msg.state = snap.state
    return msg
