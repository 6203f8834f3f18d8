# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
A fleet simulator's Foxglove live view: a real fleet process and a Foxglove WebSocket client.

The client (test/foxglove_client.py, the protocol the Foxglove app speaks) checks each robot's
channels and schemas, decodes what it receives per robot, watches a spawned robot's channels
come and a deleted one's go (unadvertise), and drives one robot as Foxglove's Teleop panel does.
"""

from __future__ import annotations

import json
import time
from typing import Any
import xml.etree.ElementTree as ElementTree

from foxglove_client import Client
from geometry_msgs.msg import Twist
from harness import call
from mr_dynamics_msgs.msg import RobotState
from mr_dynamics_msgs.srv import Reset
from nav_msgs.msg import Odometry, Path
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from test_fleet_api import fleet_file, FleetApi, robot_file
from test_foxglove_live import free_port, stamp_ns, START_TIMEOUT, twist
from tf2_msgs.msg import TFMessage

NS = '/fv'
#: name, kind, initial pose; robot k of the file publishes at the steps k mod PERIOD.
ROBOTS = [('robot1', 'diff_drive', (0.0, 0.0, 0.0)), ('robot2', 'diff_drive', (0.0, 2.0, 0.0)),
          ('robot3', 'omni3', (2.0, 0.0, 0.0))]
PERIOD = 10  # publishing period [steps]: publish_rate 100 Hz at dt = 1 ms
STEP_NS = 1_000_000
#: Each robot's channels (under NAME/) with their types (cmd_vel: what the fleet bridge takes).
ROBOT_TYPES = {
    'odom': 'nav_msgs/msg/Odometry', 'ground_truth': 'nav_msgs/msg/Odometry',
    'joint_states': 'sensor_msgs/msg/JointState',
    'robot_state': 'mr_dynamics_msgs/msg/RobotState',
    'robot_description': 'std_msgs/msg/String', 'path': 'nav_msgs/msg/Path',
    'cmd_vel': 'geometry_msgs/msg/Twist'}
SHARED_TYPES = {'/tf': 'tf2_msgs/msg/TFMessage', '/tf_static': 'tf2_msgs/msg/TFMessage'}


class FleetClient(Client):
    """A client that forgets the channels the server unadvertises and subscribes once each."""

    def __init__(self, port: int) -> None:
        self.subscriptions: dict[str, int] = {}  # topic -> subscription id
        super().__init__(port)

    def subscribe(self, topic: str) -> int:
        """Subscribe to ``topic`` (a server takes one subscription per client and channel)."""
        if topic not in self.subscriptions:
            self.subscriptions[topic] = super().subscribe(topic)
        return self.subscriptions[topic]

    def _handle(self, frame: str | bytes) -> None:
        if isinstance(frame, str) and json.loads(frame)['op'] == 'unadvertise':
            gone = set(json.loads(frame)['channelIds'])
            self.channels = {topic: channel for topic, channel in self.channels.items()
                             if channel['id'] not in gone}
            return
        super()._handle(frame)


def connect(port: int, proc: Any) -> FleetClient:
    """Connect once the fleet serves ``port`` (it fails if the process ends)."""
    deadline = time.monotonic() + START_TIMEOUT
    while True:
        assert proc.alive(), f'the fleet simulator exited:\n{proc.output()}'
        try:
            return FleetClient(port)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def robot_channels(name: str) -> dict[str, str]:
    return {f'{NS}/{name}/{topic}': type_name for topic, type_name in ROBOT_TYPES.items()}


def check_schemas(client: FleetClient, expected: dict[str, str]) -> None:
    client.pump_until(lambda: set(expected) <= set(client.channels))
    for topic, type_name in expected.items():
        channel = client.channels[topic]
        assert (channel['encoding'], channel['schemaName'], channel['schemaEncoding']) == \
            ('cdr', type_name, 'ros2msg'), channel


def first(client: FleetClient, topic: str, kind: Any) -> tuple[int, Any]:
    """Subscribe to ``topic``; its first message's log time and the message decoded."""
    log_time, payload = client.received(client.subscribe(topic), 1)[0]
    return log_time, deserialize_message(payload, kind)


def check_robot(client: FleetClient, name: str, kind: str, phase: int) -> None:
    """Decode each of robot ``name``'s channels: its frames, its kind, its phase, its URDF."""
    _, description = first(client, f'{NS}/{name}/robot_description', String)
    urdf = ElementTree.fromstring(description.data)
    links = {link.get('name') for link in urdf.iter('link')}
    assert links and all(link.startswith(f'{name}/') for link in links), links
    log_time, odom = first(client, f'{NS}/{name}/odom', Odometry)
    assert (odom.header.frame_id, odom.child_frame_id) == (f'{name}/odom', f'{name}/base_link')
    assert log_time == stamp_ns(odom)  # logged at the sim time it was published
    assert (log_time // STEP_NS) % PERIOD == phase, (name, log_time)  # at the robot's phase
    _, truth = first(client, f'{NS}/{name}/ground_truth', Odometry)
    assert truth.child_frame_id == f'{name}/base_link'
    _, joints = first(client, f'{NS}/{name}/joint_states', JointState)
    assert joints.name and set(joints.name) <= {j.get('name') for j in urdf.iter('joint')}
    _, state = first(client, f'{NS}/{name}/robot_state', RobotState)
    assert (state.model_kind, state.child_frame_id) == (kind, f'{name}/base_link')
    _, path = first(client, f'{NS}/{name}/path', Path)
    assert path.header.frame_id == f'{name}/odom' and path.poses
    assert {pose.header.frame_id for pose in path.poses} == {f'{name}/odom'}


def robots_in(message: TFMessage) -> set[str]:
    return {t.header.frame_id.split('/')[0] for t in message.transforms}


def position(client: FleetClient, subscription: int) -> tuple[float, float]:
    odom = deserialize_message(client.messages[subscription][-1][1], Odometry)
    return odom.pose.pose.position.x, odom.pose.pose.position.y


def test_the_fleet_view_serves_every_robot_follows_spawns_and_teleop_drives_one(
        launch, test_node, tmp_path):
    port = free_port()
    proc = launch('simulator', '-r', f'__ns:={NS}', '-p',
                  'fleet_file:=' + fleet_file(tmp_path, ROBOTS), '-p', f'foxglove_port:={port}',
                  '-p', 'cmd_vel_bridge:=true', '-p', 'publish_rate:=100.0')
    client = connect(port, proc)
    try:
        expected = dict(SHARED_TYPES)
        for name, _, _ in ROBOTS:
            expected.update(robot_channels(name))
        check_schemas(client, expected)
        assert {'time', 'clientPublish'} <= set(client.server_info['capabilities'])
        for phase, (name, kind, _) in enumerate(ROBOTS):
            check_robot(client, name, kind, phase)

        # /tf: one message per publishing step, with that step's robot; /tf_static latched.
        tf = client.subscribe('/tf')
        stream = client.received(tf, 3 * len(ROBOTS))
        messages = [deserialize_message(data, TFMessage) for _, data in stream]
        assert all(len(robots_in(message)) == 1 for message in messages)
        assert set().union(*map(robots_in, messages)) == {name for name, _, _ in ROBOTS}
        static = client.subscribe('/tf_static')
        fixed = deserialize_message(client.received(static, 1)[0][1], TFMessage)
        assert robots_in(fixed) == {name for name, _, _ in ROBOTS}
        client.pump_until(lambda: len(client.times) >= 2)

        # A spawned robot gets its channels (and joins /tf_static); a deleted one loses them.
        api = FleetApi(test_node, NS.strip('/'))
        made = api.spawn('robot4', uri=robot_file('diff_drive'))
        assert made.entity_name == 'robot4', made.result.error_message
        check_schemas(client, robot_channels('robot4'))
        check_robot(client, 'robot4', 'diff_drive', phase=3)
        client.pump_until(lambda: 'robot4' in robots_in(
            deserialize_message(client.messages[static][-1][1], TFMessage)))
        assert not api('delete_entity', entity='robot4').result.error_message
        client.pump_until(lambda: not [t for t in client.channels if '/robot4/' in t])
        assert set(expected) <= set(client.channels)

        # Teleop on robot1's cmd_vel moves robot1 only.
        odom = {name: client.subscribe(f'{NS}/{name}/odom') for name, _, _ in ROBOTS}
        client.pump_until(lambda: all(client.messages.get(s) for s in odom.values()))
        start = {name: position(client, s) for name, s in odom.items()}
        channel = client.advertise(f'{NS}/robot1/cmd_vel', 'geometry_msgs/msg/Twist')
        deadline = time.monotonic() + 20.0
        while position(client, odom['robot1'])[0] - start['robot1'][0] < 0.2:
            assert time.monotonic() < deadline, 'robot1 did not move on Teleop cmd_vel'
            client.publish(channel, twist(0.5, 0.0))
            client.pump_for(0.1)
        for name in ('robot2', 'robot3'):
            assert position(client, odom[name]) == start[name], name
        assert not client.statuses, client.statuses

        # The deleted robot's cmd_vel is no longer taken from clients.
        client.advertise(f'{NS}/robot4/cmd_vel', 'geometry_msgs/msg/Twist')
        client.pump_until(lambda: client.statuses)
        assert f'refused to publish on {NS}/robot4/cmd_vel' in client.statuses[0]['message']

        # robot1's cmd_vel channel shows what its cmd_vel carries (subscribed while watched).
        shown = client.subscribe(f'{NS}/robot1/cmd_vel')
        deadline = time.monotonic() + 10.0
        while not client.messages.get(shown) and time.monotonic() < deadline:
            client.publish(channel, twist(0.25, 0.0))
            client.pump_for(0.1)
        assert deserialize_message(client.received(shown, 1)[0][1], Twist).linear.x == 0.25

        # The fleet's reset (time back to 0) starts a new session; the latched are sent again.
        sessions = client.server_infos
        descriptions = len(client.messages[client.subscriptions[f'{NS}/robot2/robot_description']])
        request = Reset.Request(reset_time=True)
        assert call(test_node, test_node.create_client(Reset, f'{NS}/reset'), request).success
        client.pump_until(lambda: client.server_infos > sessions and len(client.messages[
            client.subscriptions[f'{NS}/robot2/robot_description']]) > descriptions)
    finally:
        client.close()
    assert proc.alive()
