# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The Foxglove live view through a WebSocket client of this test speaking the Foxglove protocol.

The client (``foxglove.sdk.v1``, the subprotocol the server accepts) reads serverInfo and the
advertised channels, subscribes, and decodes the binary frames: opcode 1 message data
(subscription id u32 LE, log time u64 LE, payload), opcode 2 time (u64 LE); it publishes with
a client advertise and opcode 1 frames (client channel id u32 LE, payload). Payloads decode
with rclpy into the logged message, and with mcap_ros2's decoder from the advertised schema
text alone (as Foxglove decodes them). Every server binds a free port (port 0).
Also: PathTrail (pure), and the shipped layout against the SDK's layout types and the channels.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
import os
import re
import socket
import threading
import time
from typing import Any, Callable, Iterator

from foxglove import layouts
from foxglove_client import Client, TIMEOUT
from geometry_msgs.msg import Transform, TransformStamped, Twist, TwistStamped, Vector3
from mcap.records import Schema as McapSchema
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry, Path
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from mr_dynamics.ros import foxglove_view as fv

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LAYOUT = os.path.join(ROOT, 'config', 'foxglove', 'mr_dynamics_layout.json')
NUMERIC = {'double', 'float', 'int8', 'uint8', 'int16', 'uint16', 'int32', 'uint32', 'int64',
           'uint64', 'octet', 'boolean'}


def message_class(type_name: str) -> Any:
    """The rclpy class of ``pkg/msg/Name`` or ``pkg/Name``."""
    package, name = fv.split_type(type_name)
    return getattr(importlib.import_module(f'{package}.msg'), name)


@pytest.fixture
def make() -> Iterator[Callable[..., Any]]:
    """make(kind, ...): a FoxgloveView (port 0, every simulator channel) or a Client; closed."""
    made: list[Any] = []

    def build(kind: Any, *args: Any, **kwargs: Any) -> Any:
        if kind is fv.FoxgloveView:
            view = fv.FoxgloveView(port=0, **kwargs)
            made.append(view)
            for topic, type_name, latched in fv.SIMULATOR_CHANNELS:
                view.add_channel(topic, type_name, latched)
            return view
        made.append(kind(*args, **kwargs))
        return made[-1]
    yield build
    for item in reversed(made):
        item.close()


class Forwarded:
    """An on_client_message callback that records what it got and wakes the test."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, str, bytes]] = []
        self._event = threading.Event()

    def __call__(self, topic: str, type_name: str, data: bytes) -> None:
        self.calls.append((topic, type_name, data))
        self._event.set()

    def wait(self, count: int) -> list[tuple[str, str, bytes]]:
        deadline = time.monotonic() + TIMEOUT
        while len(self.calls) < count:
            assert self._event.wait(max(deadline - time.monotonic(), 0)), \
                f'only {len(self.calls)} of {count} client messages reached the callback'
            self._event.clear()
        return self.calls


def odometry(k: int) -> Odometry:
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3 + k, 250_000_000 + k
    msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
    msg.pose.pose.position.x, msg.pose.pose.position.y = 1.5 + k, -2.25
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(0.3), math.cos(0.3)
    msg.pose.covariance = [0.001 * (i + 1) for i in range(36)]
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = 0.4 + k, -0.7
    return msg


def schema_sections(text: str) -> dict[str, str]:
    """Split a concatenated ros2msg definition: {type name: its .msg text}."""
    sections = re.split(f'^{"=" * 80}$', text, flags=re.MULTILINE)
    named = {'': sections[0]}
    for section in sections[1:]:
        header, _, body = section.lstrip('\n').partition('\n')
        assert header.startswith('MSG: '), f'section without MSG: line: {header!r}'
        named[header[len('MSG: '):]] = body
    return named


def msg_field_names(text: str) -> list[str]:
    """The field names of a .msg text, in order (constants skipped)."""
    names = []
    for line in text.splitlines():
        tokens = line.split('#', 1)[0].split(None, 1)
        if len(tokens) == 2 and not re.match(r'^\w+\s*=', tokens[1]):
            names.append(tokens[1].split()[0])
    return names


def element_type(kind: str) -> str:
    """The element type of a rosidl array or sequence type (``sequence<double>`` -> double)."""
    match = re.fullmatch(r'sequence<([^,>]+)(?:, \d+)?>|(.+)\[\d+\]', kind)
    return next(group for group in match.groups() if group) if match else kind


def nested_types(cls: Any) -> set[str]:
    """Every message type (``pkg/Name``) nested in an rclpy class, recursively."""
    found: set[str] = set()
    for kind in map(element_type, cls.get_fields_and_field_types().values()):
        if '/' in kind and kind not in found:
            found |= {kind} | nested_types(message_class(kind))
    return found


def decoded(schema: dict[str, Any], payload: bytes) -> Any:
    """The payload decoded from the advertised schema text alone (mcap_ros2)."""
    record = McapSchema(id=1, name=schema['schemaName'], encoding=schema['schemaEncoding'],
                        data=schema['schema'].encode('utf-8'))
    decoder = DecoderFactory().decoder_for('cdr', record)
    assert decoder is not None
    return decoder(payload)


def test_server_info_declares_time_client_publish_and_cdr(make: Any) -> None:
    view = make(fv.FoxgloveView, on_client_message=Forwarded())
    info = make(Client, view.port).server_info
    assert info['name'] == 'mr_dynamics'
    assert {'time', 'clientPublish'} <= set(info['capabilities'])
    assert info['supportedEncodings'] == ['cdr']
    assert view.url == f'ws://127.0.0.1:{view.port}'
    without_publish = make(fv.FoxgloveView)
    assert 'clientPublish' not in make(Client, without_publish.port).server_info['capabilities']


def test_channels_carry_ros2msg_schemas_of_their_fields(make: Any) -> None:
    view = make(fv.FoxgloveView)
    client = make(Client, view.port)
    client.pump_until(lambda: len(client.channels) == len(fv.SIMULATOR_CHANNELS))
    for topic, type_name, _ in fv.SIMULATOR_CHANNELS:
        channel = client.channels[topic]
        assert (channel['encoding'], channel['schemaEncoding']) == ('cdr', 'ros2msg')
        assert channel['schemaName'] == type_name
        sections = schema_sections(channel['schema'])
        cls = message_class(type_name)
        assert set(sections) - {''} == nested_types(cls), topic
        for name, text in sections.items():
            fields = list(message_class(name or type_name).get_fields_and_field_types())
            assert msg_field_names(text) == fields, f'{topic}: section {name or type_name}'


def test_subscriber_receives_messages_equal_to_the_logged_ones(make: Any) -> None:
    view = make(fv.FoxgloveView)
    client = make(Client, view.port)
    assert not view.subscribed('/odom')
    odom = client.subscribe('/odom')
    joints = client.subscribe('/joint_states')
    client.pump_until(lambda: view.subscribed('/odom') and view.subscribed('/joint_states'))
    assert not view.subscribed('/ground_truth')
    joint_state = JointState(name=['left', 'right'], position=[0.5, -1.5],
                             velocity=[2.0, -3.0], effort=[0.25, 0.125])
    joint_state.header.frame_id = 'base_link'
    sent = [odometry(k) for k in range(3)]
    for k, msg in enumerate(sent):
        view.log('/odom', serialize_message(msg), 1_000_000 * k + 7)
    view.log('/joint_states', serialize_message(joint_state), 42)
    received = client.received(odom, 3)
    assert [log_time for log_time, _ in received] == [7, 1_000_007, 2_000_007]
    for msg, (_, payload) in zip(sent, received):
        assert deserialize_message(payload, Odometry) == msg
    got = decoded(client.channels['/odom'], received[0][1])
    assert got.pose.pose.position.x == sent[0].pose.pose.position.x
    assert list(got.pose.covariance) == list(sent[0].pose.covariance)
    assert got.child_frame_id == 'base_link' and got.header.stamp.nanosec == 250_000_000
    (log_time, payload), = client.received(joints, 1)
    assert log_time == 42 and deserialize_message(payload, JointState) == joint_state
    assert decoded(client.channels['/joint_states'], payload).name == ['left', 'right']
    client.unsubscribe(odom)
    client.pump_until(lambda: not view.subscribed('/odom'))


def test_a_second_client_does_not_disturb_the_first(make: Any) -> None:
    view = make(fv.FoxgloveView)
    view.log('/robot_description', serialize_message(String(data='<robot name="r"/>')), 0)
    first = make(Client, view.port)
    first_odom = first.subscribe('/odom')
    first.pump_until(lambda: view.subscribed('/odom'))
    sent = [odometry(k) for k in range(150)]
    for k in range(50):
        view.log('/odom', serialize_message(sent[k]), k)
    second = make(Client, view.port)
    second_odom = second.subscribe('/odom')
    # Subscriptions are handled in order: the latched description arriving means /odom is on.
    second.received(second.subscribe('/robot_description'), 1)
    for k in range(50, 100):
        view.log('/odom', serialize_message(sent[k]), k)
    assert [t for t, _ in second.received(second_odom, 50)] == list(range(50, 100))
    second.close()
    for k in range(100, 150):
        view.log('/odom', serialize_message(sent[k]), k)
    received = first.received(first_odom, 150)
    assert [t for t, _ in received] == list(range(150))
    assert [deserialize_message(p, Odometry) for _, p in received] == sent


def test_a_latched_channel_reaches_a_late_subscriber_with_its_last_message(make: Any) -> None:
    view = make(fv.FoxgloveView)
    for k, urdf in enumerate(('<robot name="old"/>', '<robot name="new"/>')):
        view.log('/robot_description', serialize_message(String(data=urdf)), 10 + k)
    view.log('/odom', serialize_message(odometry(0)), 1)  # not latched: nobody gets it
    client = make(Client, view.port)
    odom = client.subscribe('/odom')
    (log_time, payload), = client.received(client.subscribe('/robot_description'), 1)
    assert log_time == 11
    assert deserialize_message(payload, String).data == '<robot name="new"/>'
    assert odom not in client.messages


def test_sim_time_is_broadcast_at_most_time_rate_times_per_second(make: Any) -> None:
    wall = [100.0]
    view = make(fv.FoxgloveView, time_rate=50.0, clock=lambda: wall[0])
    client = make(Client, view.port)
    for wall[0], sim_ns in ((100.0, 1_000), (100.015, 2_000), (100.025, 3_000), (100.035, 4_000)):
        view.broadcast_time(sim_ns)
    client.pump_until(lambda: len(client.times) >= 2)
    view.restart_session()  # a reset: the next time goes out at once
    view.broadcast_time(0)
    client.pump_until(lambda: client.server_infos >= 2 and len(client.times) >= 3)
    assert client.times == [1_000, 3_000, 0]


@pytest.mark.parametrize(('message', 'schema_name'), [
    (Twist(linear=Vector3(x=0.5), angular=Vector3(z=-1.0)), 'geometry_msgs/Twist'),
    (TwistStamped(twist=Twist(linear=Vector3(x=-0.25))), 'geometry_msgs/msg/TwistStamped'),
])
def test_a_client_twist_on_cmd_vel_reaches_the_host(make: Any, message: Any,
                                                    schema_name: str) -> None:
    forwarded = Forwarded()
    view = make(fv.FoxgloveView, on_client_message=forwarded)
    client = make(Client, view.port)
    channel = client.advertise('/cmd_vel', schema_name)
    client.publish(channel, serialize_message(message))
    (topic, type_name, data), = forwarded.wait(1)
    assert (topic, type_name) == ('/cmd_vel', fv.full_type(schema_name))
    assert deserialize_message(data, type(message)) == message


@pytest.mark.parametrize(('topic', 'schema_name', 'encoding', 'reason'), [
    ('/cmd_vel', 'std_msgs/msg/String', 'cdr', 'std_msgs/msg/String is not one of'),
    ('/cmd_vel', 'geometry_msgs/msg/Twist', 'json', "encoding 'json' is not cdr"),
    ('/initialpose', 'geometry_msgs/msg/PoseWithCovarianceStamped', 'cdr', "on ['/cmd_vel']"),
])
def test_a_client_channel_the_host_does_not_take_is_refused_with_a_reason(
        make: Any, topic: str, schema_name: str, encoding: str, reason: str) -> None:
    forwarded, warnings = Forwarded(), []
    view = make(fv.FoxgloveView, on_client_message=forwarded, warn=warnings.append)
    client = make(Client, view.port)
    refused = client.advertise(topic, schema_name, encoding)
    client.publish(refused, serialize_message(String(data='not a twist')))
    barrier = client.advertise('/cmd_vel', 'geometry_msgs/msg/Twist')
    client.publish(barrier, serialize_message(Twist()))
    (topic_got, type_got, _), = forwarded.wait(1)  # the refused message came first: dropped
    assert (topic_got, type_got) == ('/cmd_vel', 'geometry_msgs/msg/Twist')
    warning, = warnings
    assert f'refused to publish on {topic}' in warning and reason in warning
    client.pump_until(lambda: client.statuses)
    assert client.statuses[0]['message'] == warning


def test_a_taken_port_gives_a_clear_error(make: Any) -> None:
    view = make(fv.FoxgloveView)
    with pytest.raises(fv.FoxgloveServerError, match=f'127.0.0.1:{view.port}: .*in use'):
        fv.FoxgloveView(port=view.port)
    with socket.socket() as listener:
        listener.bind(('127.0.0.1', 0))
        listener.listen()
        port = listener.getsockname()[1]
        with pytest.raises(fv.FoxgloveServerError, match=f'cannot listen on 127.0.0.1:{port}'):
            fv.FoxgloveView(port=port)
    for port in (-1, 65536, '8765', True):
        with pytest.raises(ValueError, match=f'port must be .*got {port!r}'):
            fv.FoxgloveView(port=port)


def test_logging_never_waits_for_a_client_that_does_not_read(make: Any) -> None:
    view = make(fv.FoxgloveView)
    stalled = make(Client, view.port)
    stalled.subscribe('/path')
    stalled.pump_until(lambda: view.subscribed('/path'))
    payload = bytes(10_000)  # 200 MB in all: far beyond the socket buffers
    start = time.monotonic()
    for k in range(20_000):
        view.log('/path', payload, k)
    assert time.monotonic() - start < 10.0
    assert make(Client, view.port).server_info  # the server still serves


def test_unknown_topics_and_types_are_named_in_the_error(make: Any) -> None:
    view = make(fv.FoxgloveView)
    with pytest.raises(KeyError, match="'/scan'"):
        view.log('/scan', b'', 0)
    with pytest.raises(ValueError, match="'/odom' already"):
        view.add_channel('/odom', 'nav_msgs/msg/Odometry')
    with pytest.raises(ValueError, match="'nav_msgs/srv/Odometry' is not of the form"):
        view.add_channel('/x', 'nav_msgs/srv/Odometry')
    with pytest.raises(LookupError, match="package 'no_such_msgs' is not on the ament index"):
        view.add_channel('/y', 'no_such_msgs/msg/Thing')
    with pytest.raises(LookupError, match='std_msgs has no msg/Thing.msg'):
        view.add_channel('/z', 'std_msgs/msg/Thing')


def test_path_trail_keeps_spaced_recent_poses_as_a_nav_msgs_path() -> None:
    for frame_id in ('odom', 'od', 'odo', 'world_frame'):  # every alignment of the first pose
        trail = fv.PathTrail(max_points=4, min_spacing=0.1, frame_id=frame_id)
        assert deserialize_message(trail.cdr(5), Path).poses == []
        kept = [trail.add(k * 1_000_000, (0.06 * k, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
                for k in range(12)]
        assert kept == [k % 2 == 0 for k in range(12)]
        path = deserialize_message(trail.cdr(2_500_000_000), Path)
        assert (path.header.frame_id, path.header.stamp.sec, path.header.stamp.nanosec) == \
            (frame_id, 2, 500_000_000)
        assert [p.header.stamp.nanosec for p in path.poses] == [4_000_000, 6_000_000,
                                                                8_000_000, 10_000_000]
        assert [p.pose.position.x for p in path.poses] == [0.06 * k for k in (4, 6, 8, 10)]
        assert all(p.header.frame_id == frame_id and p.pose.orientation.w == 1.0
                   for p in path.poses)
        assert [t for t, _ in trail.poses] == [4_000_000, 6_000_000, 8_000_000, 10_000_000]
        trail.clear()
        assert len(trail) == 0
    for kwargs, match in (({'max_points': 1}, 'max_points must be an integer >= 2, got 1'),
                          ({'min_spacing': -0.1}, 'min_spacing must be .* got -0.1'),
                          ({'min_spacing': math.nan}, 'min_spacing must be .* got nan')):
        with pytest.raises(ValueError, match=match):
            fv.PathTrail(**{'max_points': 10, 'min_spacing': 0.1, **kwargs})


def test_tf_round_trip_through_the_view(make: Any) -> None:
    view = make(fv.FoxgloveView)
    client = make(Client, view.port)
    tf = client.subscribe('/tf')
    client.pump_until(lambda: view.subscribed('/tf'))
    message = TFMessage(transforms=[TransformStamped(
        child_frame_id='base_link', transform=Transform(translation=Vector3(x=1.0, y=2.0)))])
    message.transforms[0].header.frame_id = 'odom'
    view.log('/tf', serialize_message(message), 5)
    (_, payload), = client.received(tf, 1)
    assert deserialize_message(payload, TFMessage) == message


# --- the layout ---------------------------------------------------------------------------
def camel(name: str) -> str:
    head, *rest = name.split('_')
    return head + ''.join(part.title() for part in rest)


def keys(cls: type) -> set[str]:
    """The layout keys of one of foxglove.layouts' config types (its fields, camelCase)."""
    return {camel(field.name) for field in dataclasses.fields(cls)}


PANEL_CONFIGS = {'3D': layouts.ThreeDeeConfig, 'Plot': layouts.PlotConfig,
                 'Teleop': layouts.TeleopConfig}
LAYER_CONFIGS = {'foxglove.Grid': layouts.BaseRendererGridLayerSettings,
                 'foxglove.Urdf': layouts.BaseRendererUrdfLayerSettings}
CHANNEL_TYPES = {topic: type_name for topic, type_name, _ in fv.SIMULATOR_CHANNELS}


def load_layout() -> dict[str, Any]:
    with open(LAYOUT, encoding='utf-8') as file:
        return json.load(file)


def mosaic_leaves(node: Any) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert node['direction'] in ('row', 'column')
    return mosaic_leaves(node['first']) + mosaic_leaves(node['second'])


def field_type(path: str) -> str:
    """The rosidl type a Foxglove message path (``/topic.field[i].field``) resolves to."""
    topic = max((t for t in CHANNEL_TYPES if path.startswith(t + '.')), key=len, default=None)
    assert topic is not None, f'{path}: not a served topic'
    kind = CHANNEL_TYPES[topic]
    for part in path[len(topic) + 1:].split('.'):
        name, index = re.fullmatch(r'(\w+)(\[\d+\])?', part).groups()
        fields = message_class(kind).get_fields_and_field_types()
        assert name in fields, f'{path}: {kind} has no field {name}'
        kind = fields[name]
        if index:
            kind = element_type(kind)
    return kind


def test_the_layout_is_a_foxglove_import_file_of_known_panels() -> None:
    layout = load_layout()
    assert set(layout) == {'configById', 'layout', 'globalVariables', 'userNodes',
                           'playbackConfig'}
    assert sorted(mosaic_leaves(layout['layout'])) == sorted(layout['configById'])
    for panel_id, config in layout['configById'].items():
        panel_type = panel_id.split('!')[0]
        unknown = set(config) - keys(PANEL_CONFIGS[panel_type]) - {'foxglovePanelTitle'}
        assert not unknown, f'{panel_id}: keys Foxglove does not know: {unknown}'
    for config in (c for i, c in layout['configById'].items() if i.startswith('Plot!')):
        for series in config['paths']:
            assert not set(series) - keys(layouts.PlotSeries), series
    three_d, = (c for i, c in layout['configById'].items() if i.startswith('3D!'))
    for layer in three_d['layers'].values():
        assert not set(layer) - keys(LAYER_CONFIGS[layer['layerId']]) - {'layerId'}, layer


def test_the_layout_shows_only_what_the_simulator_serves() -> None:
    configs = load_layout()['configById']
    plotted = [series['value'] for panel_id, config in configs.items()
               if panel_id.startswith('Plot!') for series in config['paths']]
    assert {'/cmd_vel.linear.x', '/odom.twist.twist.linear.x', '/cmd_vel.angular.z',
            '/odom.twist.twist.angular.z', '/joint_states.velocity[0]',
            '/joint_states.effort[0]'} <= set(plotted)
    for path in plotted:
        assert field_type(path) in NUMERIC, path
    three_d, = (c for i, c in configs.items() if i.startswith('3D!'))
    assert set(three_d['topics']) <= set(CHANNEL_TYPES)
    urdf, = (layer for layer in three_d['layers'].values() if layer['layerId'] == 'foxglove.Urdf')
    assert (urdf['sourceType'], urdf['topic']) == ('topic', '/robot_description')
    assert urdf['jointStatesTopic'] in CHANNEL_TYPES
    teleop, = (c for i, c in configs.items() if i.startswith('Teleop!'))
    assert teleop['topic'] in fv.CLIENT_TOPICS
