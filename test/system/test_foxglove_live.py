# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The simulator's Foxglove live view: a real simulator process and Foxglove WebSocket clients.

The clients (test/foxglove_client.py, the protocol the Foxglove app speaks) check the
advertised channels, subscribe, decode the CDR payloads with rclpy, and drive the robot as
Foxglove's Teleop panel does (a client channel on cmd_vel). Which ports a process listens on
is read from /proc.
"""

from __future__ import annotations

import contextlib
import os
import socket
import time
from typing import Any
import xml.etree.ElementTree as ElementTree

from foxglove_client import Client
from geometry_msgs.msg import Twist
from harness import call, Latest, ROBOTS, spin_until
from mr_dynamics_msgs.srv import Reset
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

DIFF_DRIVE = os.path.join(ROBOTS, 'diff_drive.yaml')
START_TIMEOUT = 30.0  # [s] for a simulator process to start serving
#: What the view must serve, with the type of each (cmd_vel: what the hosted bridge takes).
EXPECTED = {
    '/odom': 'nav_msgs/msg/Odometry', '/ground_truth': 'nav_msgs/msg/Odometry',
    '/tf': 'tf2_msgs/msg/TFMessage', '/tf_static': 'tf2_msgs/msg/TFMessage',
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/robot_state': 'mr_dynamics_msgs/msg/RobotState',
    '/robot_description': 'std_msgs/msg/String', '/cmd_vel': 'geometry_msgs/msg/Twist',
    '/path': 'nav_msgs/msg/Path'}
LISTEN = '0A'  # TCP state LISTEN in /proc/net/tcp


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def listening_ports(pid: int) -> set[tuple[str, int]]:
    """Return the (hex address, port) pairs that process ``pid`` listens on (TCP)."""
    inodes = set()
    for fd in os.listdir(f'/proc/{pid}/fd'):
        with contextlib.suppress(OSError):
            target = os.readlink(f'/proc/{pid}/fd/{fd}')
            if target.startswith('socket:['):
                inodes.add(target[len('socket:['):-1])
    found = set()
    for table in ('/proc/net/tcp', '/proc/net/tcp6'):
        with open(table) as file:
            for line in list(file)[1:]:
                fields = line.split()
                address, port = fields[1].split(':')
                if fields[3] == LISTEN and fields[9] in inodes:
                    found.add((address, int(port, 16)))
    return found


def connect(port: int, proc: Any) -> Client:
    """Connect a client once the simulator serves ``port`` (it fails if the process ends)."""
    deadline = time.monotonic() + START_TIMEOUT
    while True:
        assert proc.alive(), f'the simulator exited:\n{proc.output()}'
        try:
            return Client(port)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def twist(linear: float, angular: float) -> bytes:
    msg = Twist()
    msg.linear.x, msg.angular.z = linear, angular
    return serialize_message(msg)


def stamp_ns(msg: Any) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@contextlib.contextmanager
def clients(*ports_and_procs: tuple[int, Any]) -> Any:
    made = []
    try:
        for port, proc in ports_and_procs:
            made.append(connect(port, proc))
        yield made
    finally:
        for client in made:
            client.close()


def test_the_view_serves_the_robot_and_teleop_drives_it(launch, test_node):
    port = free_port()
    proc = launch('simulator', '-r', '__ns:=/fx_live', '--params-file', DIFF_DRIVE,
                  '-p', f'foxglove_port:={port}', '-p', 'cmd_vel_bridge:=true')
    with clients((port, proc), (port, proc)) as (first, second):
        assert listening_ports(proc.proc.pid) == {('0100007F', port)}  # 127.0.0.1 only
        first.pump_until(lambda: set(EXPECTED) <= {t.replace('/fx_live', '', 1)
                                                   for t in first.channels})
        for root, type_name in EXPECTED.items():
            channel = first.channels['/fx_live' + root if root not in ('/tf', '/tf_static')
                                     else root]
            assert (channel['encoding'], channel['schemaName'], channel['schemaEncoding']) == \
                ('cdr', type_name, 'ros2msg'), channel
        assert {'time', 'clientPublish'} <= set(first.server_info['capabilities'])

        odom = first.subscribe('/fx_live/odom')
        description = first.subscribe('/fx_live/robot_description')
        joints = first.subscribe('/fx_live/joint_states')
        urdf = deserialize_message(first.received(description, 1)[0][1], String).data
        names = {joint.get('name') for joint in ElementTree.fromstring(urdf).iter('joint')}
        log_time, payload = first.received(joints, 1)[0]
        joint_state = deserialize_message(payload, JointState)
        assert joint_state.name and set(joint_state.name) <= names, (joint_state.name, names)
        assert log_time == stamp_ns(joint_state)  # sim time as log time

        # A second client subscribing does not disturb the first: its odometry goes on.
        before = len(first.received(odom, 5))
        other = second.subscribe('/fx_live/odom')
        second.received(other, 5)
        stream = first.received(odom, before + 20)
        stamps = [stamp_ns(deserialize_message(data, Odometry)) for _, data in stream]
        assert [t for t, _ in stream] == stamps and stamps == sorted(set(stamps))
        first.pump_until(lambda: len(first.times) >= 2)
        assert first.times == sorted(first.times)

        # Teleop: a client channel on cmd_vel; its Twists reach the hosted bridge.
        start_x = deserialize_message(first.messages[odom][-1][1], Odometry).pose.pose.position.x
        channel = first.advertise('/fx_live/cmd_vel', 'geometry_msgs/msg/Twist')
        deadline = time.monotonic() + 20.0
        moved = 0.0
        while moved < 0.2 and time.monotonic() < deadline:
            first.publish(channel, twist(0.5, 0.0))
            first.pump_for(0.1)
            latest = deserialize_message(first.messages[odom][-1][1], Odometry)
            moved = latest.pose.pose.position.x - start_x
        assert moved >= 0.2, f'the robot moved {moved:.3f} m on Teleop cmd_vel'
        # The view's cmd_vel shows what cmd_vel carries (the node subscribes while watched).
        shown = first.subscribe('/fx_live/cmd_vel')
        deadline = time.monotonic() + 10.0
        while not first.messages.get(shown) and time.monotonic() < deadline:
            first.publish(channel, twist(0.5, 0.0))
            first.pump_for(0.1)
        assert deserialize_message(first.received(shown, 1)[0][1], Twist).linear.x == 0.5
        assert not first.statuses, first.statuses

        # A reset (time back to 0) starts a new session; the URDF is sent again.
        sessions, descriptions = first.server_infos, len(first.messages[description])
        reset = Reset.Request()
        reset.reset_time = True
        assert call(test_node, test_node.create_client(Reset, '/fx_live/reset'), reset).success
        first.pump_until(lambda: first.server_infos > sessions and
                         len(first.messages[description]) > descriptions)
    assert proc.alive()


def test_port_zero_serves_nothing_and_a_taken_port_only_warns(launch, test_node):
    off = launch('simulator', '-r', '__ns:=/fx_off', '-p', 'foxglove_port:=0')
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        busy = launch('simulator', '-r', '__ns:=/fx_busy', '-p', f'foxglove_port:={port}')
        odom = {ns: Latest() for ns in ('fx_off', 'fx_busy')}
        for ns, latest in odom.items():
            test_node.create_subscription(Odometry, f'/{ns}/odom', latest, 10)
        spin_until(test_node, lambda: all(latest.messages for latest in odom.values()),
                   timeout=START_TIMEOUT)
        assert f'127.0.0.1:{port}' in busy.output() and \
            'running without the Foxglove view' in busy.output(), busy.output()
    assert listening_ports(off.proc.pid) == set()
    assert 'Foxglove' not in off.output()
    assert off.alive() and busy.alive()
