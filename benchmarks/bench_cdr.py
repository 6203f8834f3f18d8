#!/usr/bin/env python3
# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Pre-serialised CDR benchmark: prints its figures, asserts nothing about speed.

For each message the simulator publishes at its hot rate (/clock, odom, /tf, joint_states,
robot_state), µs per message to build and publish it the way the simulator node does today
(rclpy message objects, filled from a driven diff-drive Simulation) against encoding it with
mr_dynamics.ros.cdr and publishing the bytes. One subscriber per topic runs in another process
(this script with --subscriber), so every message really goes over DDS (loopback, shared
memory as Fast DDS chooses). Each figure is the median over --repeats runs of --count messages,
the two ways interleaved; the message values are those of one snapshot, the stamp advances.

    scripts/bench.sh benchmarks/bench_cdr.py --count 3000 --repeats 5
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from typing import Any, Callable

from mr_dynamics_msgs.msg import RobotState
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from mr_dynamics import config, snapshot
from mr_dynamics.ros import cdr
from mr_dynamics.ros import conversions as conv
from mr_dynamics.simulation import Simulation

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROBOT = os.path.join(ROOT, 'config', 'robots', 'diff_drive.yaml')
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)  # the simulator's
TOPICS = {'clock': (Clock, '/bench_cdr/clock', 10), 'odom': (Odometry, '/bench_cdr/odom', 10),
          'tf': (TFMessage, '/bench_cdr/tf', TF_QOS),
          'joint_states': (JointState, '/bench_cdr/joint_states', 10),
          'robot_state': (RobotState, '/bench_cdr/robot_state', 10)}
DT_NS = 1_000_000


def subscriber() -> None:
    """Subscribe to every topic and spin until interrupted (the other process)."""
    rclpy.init()
    node = rclpy.create_node('bench_cdr_subscriber')
    for msg_type, topic, qos in TOPICS.values():
        node.create_subscription(msg_type, topic, lambda msg: None, qos)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass


def driven_simulation() -> Simulation:
    """Return the default diff drive after 0.5 s of driving and turning (odometry 100 Hz)."""
    model, joints = config.load_robot(ROBOT)
    sim = Simulation(model, joints, 1e-3, command_timeout=10.0, odometry_every=10)
    _, high = model.input_limits()
    sim.hold(high / 3.0 * np.array([1.0, 0.5]))
    for _ in range(500):
        sim.step()
    return sim


Build = Callable[[int], Any]  # the stamp [ns] -> a message object, or its CDR bytes


def cases(sim: Simulation) -> dict[str, tuple[Build, Build]]:
    """Per topic: (the rclpy object as the simulator node builds it, the encoder's bytes)."""
    model, u = sim.model, sim.applied_input()
    pose, (vx, vy, wz) = sim.odometry_pose3d(), sim.odometry_twist
    twist = (vx, vy, 0.0), (0.0, 0.0, wz)
    names = sim.joint_names
    position, velocity = sim.joint_positions.tolist(), sim.joint_velocities.tolist()
    effort = snapshot.wheel_efforts(sim, u)
    snap = snapshot.take(sim)  # taken once: both ways publish the same snapshot
    covariance = [1e-3] * 6
    odom_msg = conv.odometry_message('odom', 'base_link', covariance, covariance)
    tf_msg = TFMessage(transforms=[conv.transform_from_odometry(odom_msg)])
    clock = cdr.ClockEncoder()
    odom = cdr.OdometryEncoder('odom', 'base_link', conv.diagonal_covariance(covariance),
                               conv.diagonal_covariance(covariance))
    tf = cdr.TFMessageEncoder([('odom', 'base_link')])
    joints = cdr.JointStateEncoder(names)
    state = cdr.RobotStateEncoder('world', 'base_link', model.kind, names, model.state_names)

    def odom_object(t: int) -> Odometry:
        return conv.fill_odometry(odom_msg, conv.stamp(t), *pose, *twist)

    def tf_object(t: int) -> TFMessage:
        conv.fill_transform(tf_msg.transforms[0], odom_object(t))
        return tf_msg
    return {
        'clock': (lambda t: Clock(clock=conv.stamp(t)), clock.encode),
        'odom': (odom_object, lambda t: odom.encode(t, *pose, *twist)),
        'tf': (tf_object, lambda t: tf.encode(t, [pose])),
        'joint_states': (lambda t: conv.joint_state(conv.stamp(t), names, position, velocity,
                                                    effort),
                         lambda t: joints.encode(t, position, velocity, effort)),
        'robot_state': (lambda t: conv.robot_state(snap, 'world', 'base_link'),
                        lambda t: state.encode(snap)),
    }


def per_message_us(call: Callable[[int], Any], count: int) -> float:
    """Mean µs of ``call(stamp)`` over ``count`` calls, the stamp advancing by 1 ms."""
    start = time.perf_counter()
    for k in range(count):
        call(k * DT_NS)
    return (time.perf_counter() - start) / count * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--count', type=int, default=3000, help='messages per run')
    parser.add_argument('--repeats', type=int, default=5, help='runs per figure (median)')
    parser.add_argument('--subscriber', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.subscriber:
        subscriber()
        return
    other = subprocess.Popen([sys.executable, os.path.abspath(__file__), '--subscriber'])
    rclpy.init()
    node = rclpy.create_node('bench_cdr')
    try:
        publishers = {name: node.create_publisher(msg_type, topic, qos)
                      for name, (msg_type, topic, qos) in TOPICS.items()}
        deadline = time.monotonic() + 30.0
        while any(p.get_subscription_count() == 0 for p in publishers.values()):
            if time.monotonic() > deadline:
                raise SystemExit('no subscriber process matched within 30 s')
            time.sleep(0.05)
        rows = []
        for name, (make_object, encode) in cases(driven_simulation()).items():
            publisher = publishers[name]

            def by_object(t: int) -> None:
                publisher.publish(make_object(t))

            def by_bytes(t: int) -> None:
                publisher.publish(encode(t))
            runs = [(per_message_us(by_object, args.count), per_message_us(by_bytes, args.count))
                    for _ in range(args.repeats)]
            rows.append((name, statistics.median(r[0] for r in runs),
                         statistics.median(r[1] for r in runs),
                         per_message_us(lambda t: serialize_message(make_object(t)), args.count),
                         per_message_us(encode, args.count), len(encode(0))))
    finally:
        node.destroy_node()
        rclpy.shutdown()
        other.send_signal(2)
        other.wait(10)
    print(f'pre-serialised CDR benchmark: one subscriber per topic in another process; '
          f'{args.count} messages per run, median of {args.repeats}; {os.cpu_count()} cores')
    print('| message | object + publish [µs] | bytes + publish [µs] | speed-up | '
          'object + serialize_message alone [µs] | encode alone [µs] | CDR bytes |')
    print('|---|---|---|---|---|---|---|')
    for name, by_object, by_bytes, serialized, encoded, size in rows:
        print(f'| {name} | {by_object:.1f} | {by_bytes:.1f} | {by_object / by_bytes:.2f}x | '
              f'{serialized:.1f} | {encoded:.2f} | {size} |')
    sys.stdout.flush()


if __name__ == '__main__':
    main()
