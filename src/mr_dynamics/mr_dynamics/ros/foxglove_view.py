# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
A Foxglove live view the simulator can host: a Foxglove WebSocket server (``foxglove-sdk``).

:class:`FoxgloveView` serves raw CDR channels, each with its ``ros2msg`` schema (the ``.msg``
text of the type and of its dependencies, found on the ament index as rosbag2 and
foxglove_bridge find them), broadcasts the sim time, accepts client publishing on declared
topics (Foxglove's Teleop panel on ``/cmd_vel``) and tells the host whether anybody listens to
a topic, so that nothing is encoded for nobody. Channels and client topics come and go with the
host's robots (a fleet's spawned and deleted robots). It binds ``127.0.0.1`` by default.

Clients must speak the ``foxglove.sdk.v1`` subprotocol (the Foxglove app; the server refuses the
older ``foxglove.websocket.v1`` of Foxglove Studio 1.x and of Lichtblick releases without it).
:meth:`FoxgloveView.log` hands the bytes to the SDK's Rust side, which queues them per client
(a slow client loses its oldest messages) and sends them from its own threads: it never waits
for a client. It costs 0.4 µs without subscribers, about 2 µs per message back to back, but
25-130 µs when it wakes the sending threads (measured on 2 busy cores, 1-2 clients): a host
logs each topic at a few tens of Hz, a step's messages back to back, not every 1 kHz step.

:class:`PathTrail` keeps the robot's recent poses, spaced apart, as a ``nav_msgs/Path``.
"""

from __future__ import annotations

import collections
import functools
import itertools
import logging
import math
import os
import struct
import threading
import time
from typing import Callable, Iterable, Mapping, Sequence

from ament_index_python import get_resource
import foxglove
from foxglove import Channel, Context, Schema, StatusLevel
from foxglove.websocket import Capability, ChannelView, Client, ClientChannel, ServerListener

DEFAULT_HOST = '127.0.0.1'
DEFAULT_PORT = 8765
TIME_RATE = 50.0  # [Hz] of wall time: most broadcast_time sends per second
CMD_VEL_TYPES = ('geometry_msgs/msg/Twist', 'geometry_msgs/msg/TwistStamped')
#: Topics a client may publish, and the types each accepts (Foxglove's Teleop panel: cmd_vel).
CLIENT_TOPICS: Mapping[str, tuple[str, ...]] = {'/cmd_vel': CMD_VEL_TYPES}
#: The channels every robot of a simulator shares (absolute names) with their types.
#: ``latched``: sent again to each new subscriber, like a transient-local topic.
SHARED_CHANNELS: tuple[tuple[str, str, bool], ...] = (
    ('/tf', 'tf2_msgs/msg/TFMessage', False),
    ('/tf_static', 'tf2_msgs/msg/TFMessage', True),
)
#: The channels of each robot, named as in the root namespace (a fleet's robot ``NAME`` has
#: them under ``NAME/``), with their types.
ROBOT_CHANNELS: tuple[tuple[str, str, bool], ...] = (
    ('/robot_description', 'std_msgs/msg/String', True),
    ('/odom', 'nav_msgs/msg/Odometry', False),
    ('/ground_truth', 'nav_msgs/msg/Odometry', False),
    ('/joint_states', 'sensor_msgs/msg/JointState', False),
    ('/robot_state', 'mr_dynamics_msgs/msg/RobotState', False),
    ('/cmd_vel', 'geometry_msgs/msg/Twist', False),
    ('/path', 'nav_msgs/msg/Path', False),
)
#: The channels a simulator of one robot serves (root namespace names) with their types: what
#: the shipped layout (config/foxglove/mr_dynamics_layout.json) shows.
SIMULATOR_CHANNELS: tuple[tuple[str, str, bool], ...] = SHARED_CHANNELS + ROBOT_CHANNELS
SCHEMA_DELIMITER = '=' * 80
#: Built-in types of the .msg format (a field of any other type is a message dependency).
MSG_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring'))
NS_PER_S = 1_000_000_000
ENCAPSULATION = b'\x00\x01\x00\x00'  # XCDR1 little-endian, as rmw_fastrtps writes it
_STAMP = struct.Struct('<iI')
_UINT32 = struct.Struct('<I')
_POSE = struct.Struct('<7d')

Warn = Callable[[str], None]
ClientMessage = Callable[[str, str, bytes], None]


class FoxgloveServerError(RuntimeError):
    """The Foxglove WebSocket server could not start (e.g. its port is taken)."""


# --- ros2msg schemas ----------------------------------------------------------------------
def split_type(type_name: str) -> tuple[str, str]:
    """``'nav_msgs/msg/Odometry'`` or ``'nav_msgs/Odometry'`` -> ``('nav_msgs', 'Odometry')``."""
    parts = type_name.split('/')
    well_formed = len(parts) == 2 or (len(parts) == 3 and parts[1] == 'msg')
    if well_formed and all(part.isidentifier() for part in parts):
        return parts[0], parts[-1]
    raise ValueError(f'message type {type_name!r} is not of the form package/msg/Name')


def full_type(type_name: str) -> str:
    """Return the ``package/msg/Name`` form of a message type name."""
    package, name = split_type(type_name)
    return f'{package}/msg/{name}'


@functools.lru_cache(maxsize=None)
def msg_text(package: str, name: str) -> str:
    """Read ``share/<package>/msg/<name>.msg``, located by the rosidl_interfaces index."""
    try:
        index, prefix = get_resource('rosidl_interfaces', package)
    except LookupError:
        raise LookupError(
            f'no message definition for {package}/msg/{name}: package {package!r} is not on '
            f'the ament index (AMENT_PREFIX_PATH={os.environ.get("AMENT_PREFIX_PATH", "")!r}); '
            'source the workspace') from None
    wanted = f'msg/{name}.msg'
    if wanted not in index.splitlines():
        raise LookupError(f'no message definition for {package}/msg/{name}: {package} has no '
                          f'{wanted} in its rosidl_interfaces index')
    with open(os.path.join(prefix, 'share', package, wanted), encoding='utf-8') as file:
        return file.read()


def msg_dependencies(text: str, package: str) -> list[str]:
    """List the message types (``pkg/Name``, sorted) the fields of a ``.msg`` text use."""
    found = set()
    for line in text.splitlines():
        tokens = line.split('#', 1)[0].split()
        if not tokens:
            continue
        base = tokens[0].split('[', 1)[0].split('<=', 1)[0]
        if base in MSG_PRIMITIVES:
            continue
        dep_package, dep_name = split_type(base) if '/' in base else (package, base)
        found.add(f'{dep_package}/{dep_name}')
    return sorted(found)


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """
    Concatenate the ``ros2msg`` definition of a type, as rosbag2's MCAP writer does.

    The type's ``.msg`` text, then for each dependency (depth first, each once) a newline, a
    line of 80 ``=``, a line ``MSG: pkg/Name`` and its text.
    """
    seen: set[str] = set()

    def expand(package: str, name: str) -> str:
        text = msg_text(package, name)
        parts = [text]
        for dependency in msg_dependencies(text, package):
            if dependency not in seen:
                seen.add(dependency)
                parts.append(f'\n{SCHEMA_DELIMITER}\nMSG: {dependency}\n')
                parts.append(expand(*split_type(dependency)))
        return ''.join(parts)
    return expand(*split_type(type_name))


def ros2msg_schema(type_name: str) -> Schema:
    """Make the Foxglove schema of a ROS 2 message type (name ``pkg/msg/Name``, ros2msg)."""
    return Schema(name=full_type(type_name), encoding='ros2msg',
                  data=message_definition(type_name).encode('utf-8'))


# --- the server ---------------------------------------------------------------------------
class _Listener(ServerListener):
    """The server's callbacks (on its own threads) handed to the view; the rest do nothing."""

    def __init__(self, view: FoxgloveView) -> None:
        self._view = view

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self._view._subscribed(client.id, channel.id, True)
        self._view._resend_latched(channel.topic)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self._view._subscribed(client.id, channel.id, False)

    def on_client_advertise(self, client: Client, channel: ClientChannel) -> None:
        self._view._client_advertised(client.id, channel)

    def on_client_unadvertise(self, client: Client, client_channel_id: int) -> None:
        self._view._client_unadvertised(client.id, client_channel_id)

    def on_message_data(self, client: Client, client_channel_id: int, data: bytes) -> None:
        self._view._client_message(client.id, client_channel_id, data)


class FoxgloveView:
    """
    A Foxglove WebSocket server of raw CDR channels, owned by a simulator.

    ``port`` 0 binds a free port (see :attr:`port`). ``on_client_message(topic, type_name,
    cdr_bytes)`` receives what clients publish on ``client_topics`` (topic -> accepted types);
    without it the server does not offer client publishing. It runs on the server's thread:
    keep it short (publish the bytes to DDS). ``warn`` reports refused client channels.
    Raises :class:`FoxgloveServerError` naming ``host:port`` when the server cannot listen.
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *,
                 on_client_message: ClientMessage | None = None,
                 client_topics: Mapping[str, Iterable[str]] = CLIENT_TOPICS,
                 warn: Warn | None = None, time_rate: float = TIME_RATE,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ValueError(f'port must be an integer in [0, 65535], got {port!r}')
        if not time_rate > 0:
            raise ValueError(f'time_rate must be > 0 Hz, got {time_rate!r}')
        self.host = host
        self._context = Context()
        self._channels: dict[str, Channel] = {}
        self._latched: dict[str, tuple[bytes, int]] = {}
        self._latched_topics: set[str] = set()
        self._subscriptions: set[tuple[int, int]] = set()  # (client id, channel id)
        self._subscriptions_lock = threading.Lock()  # the server has several threads
        #: Whether any client subscribes to any channel now: a host reads it (an attribute,
        #: 20 ns) before asking :meth:`subscribed` topic by topic.
        self.watched = False
        self._on_client_message = on_client_message
        self._client_topics = {topic: tuple(full_type(kind) for kind in kinds)
                               for topic, kinds in client_topics.items()}
        #: (client id, client channel id) -> (topic, type) of an accepted client channel.
        self._client_routes: dict[tuple[int, int], tuple[str, str]] = {}
        self._warn = warn or logging.getLogger('mr_dynamics.foxglove').warning
        self._time_period = 1.0 / time_rate  # [s] of wall time
        self._clock = clock
        self._next_time = -math.inf
        capabilities = [Capability.Time]
        if on_client_message is not None:
            capabilities.append(Capability.ClientPublish)
        try:
            self._server = foxglove.start_server(
                name='mr_dynamics', host=host, port=port, capabilities=capabilities,
                server_listener=_Listener(self), supported_encodings=['cdr'],
                context=self._context)
        except RuntimeError as error:
            raise FoxgloveServerError(
                f'Foxglove WebSocket server cannot listen on {host}:{port}: {error}') from error
        self.port: int = self._server.port
        self._closed = False

    @property
    def url(self) -> str:
        """Return the address Foxglove opens, ``ws://host:port``."""
        return f'ws://{self.host}:{self.port}'

    def add_channel(self, topic: str, type_name: str, latched: bool = False) -> None:
        """
        Serve ``topic`` as raw CDR of ``type_name`` (``pkg/msg/Name``).

        A ``latched`` channel sends its last message again to each new subscriber (like a
        transient-local topic: ``robot_description``, ``/tf_static``).
        """
        if topic in self._channels:
            raise ValueError(f'topic {topic!r} already has a Foxglove channel')
        self._channels[topic] = Channel(topic, schema=ros2msg_schema(type_name),
                                        message_encoding='cdr', context=self._context)
        if latched:
            self._latched_topics.add(topic)

    def remove_channel(self, topic: str) -> None:
        """Stop serving ``topic``: its clients are told (unadvertise); KeyError if not served."""
        channel = self._channel(topic)
        del self._channels[topic]
        self._latched_topics.discard(topic)
        self._latched.pop(topic, None)
        channel.close()

    def add_client_topic(self, topic: str, type_names: Iterable[str]) -> None:
        """Accept client messages on ``topic`` of ``type_names`` (``pkg/msg/Name``) from now."""
        if self._on_client_message is None:
            raise ValueError(f'client topic {topic!r}: this view takes no client messages '
                             '(no on_client_message)')
        self._client_topics[topic] = tuple(full_type(kind) for kind in type_names)

    def remove_client_topic(self, topic: str) -> None:
        """
        Drop client messages on ``topic`` from now.

        A client channel already on it stays open: its messages reach the host again if the
        topic is added back (a robot deleted and spawned again under its name).
        """
        self._client_topics.pop(topic, None)

    def subscribed(self, topic: str) -> bool:
        """Whether a client subscribes to ``topic`` now (0.2 µs: ask before encoding)."""
        return self._channel(topic).has_sinks()

    def log(self, topic: str, cdr_bytes: bytes, time_ns: int) -> None:
        """Send one CDR message stamped ``time_ns`` (sim time [ns]) to ``topic``'s subscribers."""
        if topic in self._latched_topics:
            self._latched[topic] = (cdr_bytes, time_ns)
        self._channel(topic).log(cdr_bytes, log_time=time_ns)

    def broadcast_time(self, time_ns: int) -> None:
        """Tell the clients the sim time [ns]; at most ``time_rate`` times per second of wall."""
        now = self._clock()
        if now < self._next_time:
            return
        self._next_time = now + self._time_period
        self._server.broadcast_time(time_ns)

    def restart_session(self) -> None:
        """Make the clients drop what they have (the sim time went back: a reset)."""
        self._next_time = -math.inf
        self._server.clear_session()

    def close(self) -> None:
        """Stop the server and close the channels (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._server.stop()
        for channel in self._channels.values():
            channel.close()

    def _channel(self, topic: str) -> Channel:
        try:
            return self._channels[topic]
        except KeyError:
            raise KeyError(f'no Foxglove channel for topic {topic!r}: add_channel it first '
                           f'(channels: {sorted(self._channels)})') from None

    # --- on the server's threads ----------------------------------------------------------
    def _subscribed(self, client_id: int, channel_id: int, subscribes: bool) -> None:
        """Note a subscription made or ended (a client's unsubscribe, disconnect, a removal)."""
        with self._subscriptions_lock:
            if subscribes:
                self._subscriptions.add((client_id, channel_id))
            else:
                self._subscriptions.discard((client_id, channel_id))
            self.watched = bool(self._subscriptions)

    def _resend_latched(self, topic: str) -> None:
        last = self._latched.get(topic)
        channel = self._channels.get(topic)  # None: removed meanwhile
        if last is not None and channel is not None:
            channel.log(last[0], log_time=last[1])

    def _client_advertised(self, client_id: int, channel: ClientChannel) -> None:
        reason = self._refusal(channel)
        if reason is None:
            route = (channel.topic, full_type(channel.schema_name))
            self._client_routes[(client_id, channel.id)] = route
            return
        message = f'Foxglove client {client_id}: refused to publish on {channel.topic}: {reason}'
        self._warn(message)
        self._server.publish_status(message, StatusLevel.Warning)

    def _refusal(self, channel: ClientChannel) -> str | None:
        """Why a client channel is refused, or None when it is accepted."""
        accepted = self._client_topics.get(channel.topic)
        if accepted is None:
            return f'this server accepts client messages on {sorted(self._client_topics)} only'
        if channel.encoding != 'cdr':
            return f'encoding {channel.encoding!r} is not cdr'
        try:
            kind = full_type(channel.schema_name)
        except ValueError as error:
            return str(error)
        if kind not in accepted:
            return f'type {channel.schema_name} is not one of {", ".join(accepted)}'
        return None

    def _client_unadvertised(self, client_id: int, channel_id: int) -> None:
        self._client_routes.pop((client_id, channel_id), None)

    def _client_message(self, client_id: int, channel_id: int, data: bytes) -> None:
        route = self._client_routes.get((client_id, channel_id))
        if route is None or self._on_client_message is None:
            return  # a refused channel: said so when it was advertised
        if route[1] not in self._client_topics.get(route[0], ()):
            return  # its topic was removed since (a deleted robot's cmd_vel)
        try:
            self._on_client_message(route[0], route[1], data)
        except Exception as error:  # the server thread must go on
            self._warn(f'Foxglove client message on {route[0]}: the host failed: {error!r}')


# --- the path trail -----------------------------------------------------------------------
class PathTrail:
    """
    The robot's recent poses, as a ``nav_msgs/Path`` in ``frame_id``.

    At most ``max_points`` poses, each at least ``min_spacing`` [m] from the one before (the
    oldest go first).

    Each pose is encoded to CDR once, when added, so :meth:`cdr` only joins bytes.
    """

    def __init__(self, max_points: int, min_spacing: float, frame_id: str = 'odom') -> None:
        if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 2:
            raise ValueError(f'max_points must be an integer >= 2, got {max_points!r}')
        if not (math.isfinite(min_spacing) and min_spacing >= 0.0):
            raise ValueError(f'min_spacing must be a finite length >= 0 m, got {min_spacing!r}')
        self.max_points = max_points
        self.min_spacing = min_spacing
        self.frame_id = frame_id
        frame = frame_id.encode('utf-8') + b'\0'
        self._frame = _UINT32.pack(len(frame)) + frame
        # The path header (stamp, frame), padded for the pose count; the first pose follows it.
        self._count_padding = bytes(-(_STAMP.size + len(self._frame)) % 4)
        self._first_start = _STAMP.size + len(self._frame) + len(self._count_padding) + 4
        self._poses: collections.deque[tuple[int, tuple[float, ...]]] = collections.deque(
            maxlen=max_points)
        self._encoded: collections.deque[bytes] = collections.deque(maxlen=max_points)

    def __len__(self) -> int:
        return len(self._poses)

    @property
    def poses(self) -> tuple[tuple[int, tuple[float, ...]], ...]:
        """Return the kept poses, oldest first: ``(time [ns], (x, y, z, qx, qy, qz, qw))``."""
        return tuple(self._poses)

    def add(self, time_ns: int, position: Sequence[float], orientation: Sequence[float]) -> bool:
        """Keep the pose (position [m], quaternion x, y, z, w) if far enough from the last."""
        if self._poses:
            last = self._poses[-1][1]
            if math.dist(last[:3], position) < self.min_spacing:
                return False
        pose = (*position, *orientation)
        self._poses.append((time_ns, pose))
        self._encoded.append(self._pose_cdr(time_ns, pose, 0))
        return True

    def clear(self) -> None:
        """Forget every pose (after a reset)."""
        self._poses.clear()
        self._encoded.clear()

    def cdr(self, time_ns: int) -> bytes:
        """Encode the kept poses as a ``nav_msgs/msg/Path`` CDR stamped ``time_ns``."""
        head = (ENCAPSULATION + _stamp(time_ns) + self._frame + self._count_padding
                + _UINT32.pack(len(self._poses)))
        if not self._poses:
            return head
        start = self._first_start % 8
        first = self._encoded[0] if start == 0 else self._pose_cdr(*self._poses[0], start)
        return b''.join((head, first, *itertools.islice(self._encoded, 1, None)))

    def _pose_cdr(self, time_ns: int, pose: tuple[float, ...], start: int) -> bytes:
        """One PoseStamped starting ``start`` (mod 8) bytes into the CDR body."""
        header = _stamp(time_ns) + self._frame
        padding = bytes(-(start + len(header)) % 8)
        return header + padding + _POSE.pack(*pose)


def _stamp(time_ns: int) -> bytes:
    """builtin_interfaces/Time of ``time_ns`` [ns] (seconds floored, nanoseconds in [0, 1e9))."""
    seconds, nanoseconds = divmod(time_ns, NS_PER_S)
    return _STAMP.pack(seconds, nanoseconds)
