# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Player: ``ros2 bag play`` for a pip-only install, and deterministic lockstep replay.

``player BAG [--rate R] [--clock [HZ]] [--topics T ...] [--loop] [--start-offset S]
[--delay S] [--remap FROM:=TO ...] [--lockstep] [--ros-args ...]``. Each message keeps its
recorded bytes and is published at its receive time relative to the first, scaled by 1/rate,
with the QoS its publisher offered (a transient-local topic re-latches).

``--lockstep`` replays a bag's ``applied_commands`` into a simulator started with
``-p mode:=lockstep`` in the player's namespace: step to each command's stamp, publish it on
``wheel_commands``, wait for the simulator's echo on ``applied_commands`` with that stamp (no
command is ever stepped past in flight), then on; finally step to the bag's last recorded time.
The simulator then repeats the recorded run bit for bit.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import signal
import sys
import threading
import time
from typing import Any, Iterator, NoReturn

from mr_dynamics_msgs.msg import WheelCommand
from mr_dynamics_msgs.srv import Step
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.client import Client
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader, ReaderError
from rosgraph_msgs.msg import Clock

from .recorder_node import message_class
from .. import pacing
from ..ros import bag_qos
from ..ros import conversions as conv
from ..ros.runner import run

NAME = 'player'
SIMULATOR = 'simulator'  # the simulator's node name, in the player's namespace
COMMAND_TYPE = 'mr_dynamics_msgs/msg/WheelCommand'
APPLIED = 'applied_commands'  # the simulator's echo of every command it holds
DEFAULT_CLOCK_HZ = 40.0  # ``--clock`` without a rate, as ros2 bag play
HANDSHAKE_TIMEOUT = 10.0  # [s] wall time for the simulator to echo a command
FIRST_RETRY = 0.5  # [s] between sends of the first command, while discovery completes
SERVICE_TIMEOUT = 10.0  # [s] for the simulator's services to appear and answer
WARM_UP = 0.5  # [s] after a service appears: a request sent earlier may be answered to nobody
HANDSHAKE_QOS = QoSProfile(depth=100)  # commands out, echoes in: reliable, as applied_commands


class ReplayError(RuntimeError):
    """A lockstep replay that cannot go on; the message says why."""


class _Parser(argparse.ArgumentParser):
    """Argument errors as one line and exit code 2, like the other nodes' start-up errors."""

    def error(self, message: str) -> NoReturn:
        print(f'[{NAME}] error: {message}', file=sys.stderr)
        sys.exit(2)


def _parser() -> _Parser:
    parser = _Parser(prog=NAME, description='Play back a rosbag2 bag (mcap or sqlite3), or '
                     'replay its applied_commands into a lockstep simulator.')
    parser.add_argument('bag', metavar='BAG', help='bag directory')
    parser.add_argument('-r', '--rate', type=float, default=None,
                        help='playback speed factor (default 1)')
    parser.add_argument('--clock', type=float, nargs='?', const=DEFAULT_CLOCK_HZ, default=0.0,
                        metavar='HZ', help='publish /clock on the bag timeline at HZ (wall) '
                        f'(default {DEFAULT_CLOCK_HZ:g} when given without a value)')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='topics to play')
    parser.add_argument('-l', '--loop', action='store_true', help='play again when done')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                        help='skip the first S seconds of the bag')
    parser.add_argument('-d', '--delay', type=float, default=0.0, metavar='S',
                        help='wait S seconds (wall) before playing, each loop')
    parser.add_argument('-m', '--remap', nargs='+', default=[], metavar='FROM:=TO',
                        help='publish topic FROM of the bag as TO')
    parser.add_argument('--lockstep', action='store_true',
                        help='replay applied_commands into a lockstep simulator in this '
                        'namespace, deterministically')
    return parser


def _check_options(options: argparse.Namespace) -> None:
    """Raise ValueError naming the option and the value when it is out of range."""
    if options.lockstep:
        given = [name for name, value in (('--rate', options.rate), ('--clock', options.clock),
                                          ('--loop', options.loop),
                                          ('--start-offset', options.start_offset),
                                          ('--delay', options.delay),
                                          ('--remap', options.remap)) if value]
        if given:
            raise ValueError(f'{", ".join(given)}: not with --lockstep (it replays every '
                             'command, as fast as the simulator steps)')
    options.rate = 1.0 if options.rate is None else options.rate
    for name, value, positive in (('--rate', options.rate, True),
                                  ('--clock', options.clock, False),
                                  ('--start-offset', options.start_offset, False),
                                  ('--delay', options.delay, False)):
        if not math.isfinite(value) or value < 0.0 or (positive and value == 0.0):
            raise ValueError(f'{name} = {value:g}: must be a finite number '
                             + ('> 0' if positive else '>= 0'))
    remap = {}
    for rule in options.remap:
        source, sep, target = rule.partition(':=')
        if not (sep and source and target):
            raise ValueError(f'--remap {rule!r}: must be FROM:=TO')
        remap[source] = target
    options.remap = remap


@dataclasses.dataclass(frozen=True)
class Topic:
    """One topic of the bag to play: its type, message class and recorded QoS."""

    name: str
    msgtype: str
    cls: Any
    qos: QoSProfile


@dataclasses.dataclass(frozen=True)
class Bag:
    """The topics of a bag selected for playing, and its time span [ns]."""

    path: str
    topics: dict[str, Topic]
    first_ns: int  # receive time of the bag's first message
    last_ns: int  # receive time of its last message

    def messages(self, start_ns: int | None = None) -> Iterator[tuple[str, int, bytes]]:
        """Yield ``(topic, receive time [ns], serialised bytes)`` from ``start_ns`` on."""
        with Reader(self.path) as reader:
            wanted = [c for c in reader.connections if c.topic in self.topics]
            for connection, time_ns, data in reader.messages(wanted, start=start_ns):
                yield connection.topic, time_ns, bytes(data)


def _recorded_qos(connection: Any) -> QoSProfile:
    """Return the first QoS profile the topic's publishers offered (depth at least 1)."""
    profiles = getattr(connection.ext, 'offered_qos_profiles', None) or []
    return bag_qos.from_bag(profiles[0]) if profiles else QoSProfile(depth=10)


def _lockstep_topic(connections: dict[str, Any], chosen: list[str] | None, path: str) -> str:
    """Pick the one WheelCommand topic to replay: ``--topics``, else ``*/applied_commands``."""
    names = chosen or [t for t, c in connections.items()
                       if t.rsplit('/', 1)[-1] == APPLIED and c.msgtype == COMMAND_TYPE]
    if len(names) != 1:
        found = ', '.join(names) or 'none'
        raise ValueError(f'{path}: --lockstep takes one {COMMAND_TYPE} topic (found {found}); '
                         'name it with --topics')
    if connections[names[0]].msgtype != COMMAND_TYPE:
        raise ValueError(f'--topics {names[0]}: is {connections[names[0]].msgtype}, '
                         f'--lockstep takes {COMMAND_TYPE}')
    return names[0]


def open_bag(options: argparse.Namespace) -> Bag:
    """Read the bag's topics and span; ValueError (one line) for a missing bag or topic."""
    path = options.bag
    if not os.path.isdir(path):
        raise ValueError(f'{path}: no such bag directory')
    try:
        with Reader(path) as reader:
            connections = {c.topic: c for c in reader.connections}
            count, first, end = reader.message_count, reader.start_time, reader.end_time
    except (OSError, ValueError, ReaderError) as err:
        raise ValueError(f'{path}: cannot read the bag: {err}') from None
    if not count:
        raise ValueError(f'{path}: holds no messages')
    for option, given in (('--topics', options.topics or ()), ('--remap', options.remap)):
        unknown = [t for t in given if t not in connections]
        if unknown:
            raise ValueError(f'{option} {" ".join(unknown)}: not in {path} (its topics: '
                             f'{", ".join(sorted(connections))})')
    names = ([_lockstep_topic(connections, options.topics, path)] if options.lockstep
             else options.topics or sorted(connections))
    topics = {}
    for name in names:
        msgtype = connections[name].msgtype
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError) as err:
            raise ValueError(f'{name}: type {msgtype} is not installed here ({err}); leave the '
                             'topic out with --topics') from None
        topics[name] = Topic(name, msgtype, cls, _recorded_qos(connections[name]))
    if options.start_offset * 1e9 > end - 1 - first:
        raise ValueError(f"--start-offset = {options.start_offset:g}: beyond the bag's "
                         f'{(end - 1 - first) / 1e9:.3f} s')
    return Bag(path, topics, first, end - 1)


class PlayerNode(Node):
    """Plays a bag on a thread of its own; the process ends when it is done."""

    def __init__(self, options: argparse.Namespace, bag: Bag, **node_options: Any) -> None:
        """``node_options`` go to rclpy's Node."""
        super().__init__(NAME, **node_options)
        self.options, self.bag = options, bag
        self.failed = False
        self._stop = threading.Event()
        if options.lockstep:
            self._lockstep = LockstepReplay(self, self._stop)
            target = self._replay
        else:
            self._outputs = {
                t.name: self.create_publisher(t.cls, options.remap.get(t.name, t.name), t.qos)
                for t in bag.topics.values()}
            self._clock_out = self.create_publisher(Clock, '/clock', 10) if options.clock else None
            target = self._play
        self._thread = threading.Thread(target=self._finishing(target), name='play',
                                        daemon=True)

    def start(self) -> None:
        """Start playing."""
        self._thread.start()

    def stop(self) -> None:
        """Stop playing (SIGINT, SIGTERM, or done) and join the thread."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _finishing(self, target: Any) -> Any:
        """Wrap ``target``: run it, then end the process through the runner's signal path."""
        def body() -> None:
            completed = False
            try:
                target()
                completed = True
            except ReplayError as err:
                self.get_logger().error(str(err))
            finally:
                if not self._stop.is_set():  # done, or failed: not interrupted
                    self.failed = not completed
                    os.kill(os.getpid(), signal.SIGTERM)
        return body

    # --- plain playback ---------------------------------------------------------------------
    def _sleep_until(self, deadline: float) -> bool:
        """Wait until ``deadline`` (monotonic [s]); False when stopped first."""
        remaining = deadline - time.monotonic()
        return not (self._stop.wait(remaining) if remaining > 0.0 else self._stop.is_set())

    def _play(self) -> None:
        begin_ns = self.bag.first_ns + int(round(self.options.start_offset * 1e9))
        played, loops, started = 0, 0, time.monotonic()
        while self._sleep_until(time.monotonic() + self.options.delay):
            count = self._play_once(begin_ns)
            if count is None:
                return
            played, loops = played + count, loops + 1
            if not self.options.loop:
                break
        print(f'[{NAME}] played {played} messages of {len(self.bag.topics)} topic(s) from '
              f'{self.bag.path} in {time.monotonic() - started:.2f} s'
              + (f' ({loops} loops)' if loops > 1 else ''), flush=True)

    def _play_once(self, begin_ns: int) -> int | None:
        """Publish every message from ``begin_ns`` on at its time; None when stopped."""
        wall0, rate = time.monotonic(), self.options.rate

        def wall(time_ns: int) -> float:
            return wall0 + (time_ns - begin_ns) / 1e9 / rate

        tick_ns = begin_ns
        period_ns = int(round(rate * 1e9 / self.options.clock)) if self._clock_out else 0
        count = 0
        for topic, time_ns, data in self.bag.messages(begin_ns):
            while self._clock_out is not None and tick_ns <= time_ns:
                if not self._sleep_until(wall(tick_ns)):
                    return None
                self._clock_out.publish(Clock(clock=conv.stamp(tick_ns)))
                tick_ns += period_ns
            if not self._sleep_until(wall(time_ns)):
                return None
            self._outputs[topic].publish(data)
            count += 1
        return count

    # --- lockstep -------------------------------------------------------------------------------
    def _replay(self) -> None:
        topic, = self.bag.topics
        replay, started = self._lockstep, time.monotonic()
        dt_ns = replay.simulator_dt_ns()
        sim_ns = replay.step(0)
        steps = count = 0
        last_stamp = last_receive = None
        for _, receive_ns, data in self.bag.messages():
            msg = deserialize_message(data, WheelCommand)
            stamp_ns = conv.time_to_ns(msg.header.stamp)
            taken, sim_ns = replay.advance_to(stamp_ns, sim_ns, dt_ns)
            replay.hand_over(msg, stamp_ns, first=count == 0)
            steps, count = steps + taken, count + 1
            last_stamp, last_receive = stamp_ns, receive_ns
        if last_stamp is None:
            raise ReplayError(f'{topic}: no commands to replay')
        end_ns = last_stamp + (self.bag.last_ns - last_receive)  # the bag's end, on sim time
        end_ns = sim_ns + (end_ns - sim_ns) // dt_ns * dt_ns
        taken, sim_ns = replay.advance_to(end_ns, sim_ns, dt_ns)
        steps += taken
        print(f'[{NAME}] replayed {count} commands of {topic} from {self.bag.path} into '
              f'{self.get_namespace()} in lockstep: {steps} steps, sim time '
              f'{sim_ns / 1e9:.3f} s, in {time.monotonic() - started:.2f} s', flush=True)


class LockstepReplay:
    """The player's side of the handshake with a lockstep simulator in its namespace."""

    def __init__(self, node: Node, stop: threading.Event) -> None:
        """Create the command publisher, the echo subscription and the service clients."""
        self.node, self._stop = node, stop
        self.commands = node.create_publisher(WheelCommand, 'wheel_commands', HANDSHAKE_QOS)
        self._echoes: list[int] = []  # stamps [ns] of the echoes since the last send
        self._echoed = threading.Condition()
        node.create_subscription(WheelCommand, APPLIED, self._on_echo, HANDSHAKE_QOS)
        self._step_client = node.create_client(Step, 'step')
        self._param_client = node.create_client(GetParameters, f'{SIMULATOR}/get_parameters')
        self._warm: set[int] = set()

    def _on_echo(self, msg: WheelCommand) -> None:
        with self._echoed:
            self._echoes.append(conv.time_to_ns(msg.header.stamp))
            self._echoed.notify_all()

    def _name(self, client: Client) -> str:
        return self.node.resolve_service_name(client.srv_name)

    def _call(self, client: Client, request: Any, idempotent: bool) -> Any:
        """
        Call a service of the simulator and wait for the reply.

        An ``idempotent`` request is sent again each second until answered (a first reply
        may be lost while discovery completes); a step of more than 0 is sent once.
        """
        if id(client) not in self._warm:
            if not client.wait_for_service(timeout_sec=SERVICE_TIMEOUT):
                raise ReplayError(f'{self._name(client)}: no such service after '
                                  f'{SERVICE_TIMEOUT:g} s; start a simulator with '
                                  f'-p mode:=lockstep in {self.node.get_namespace()}')
            self._stop.wait(WARM_UP)
            self._warm.add(id(client))
        deadline = time.monotonic() + SERVICE_TIMEOUT
        while not self._stop.is_set():
            done = threading.Event()
            future = client.call_async(request)
            future.add_done_callback(lambda _: done.set())
            if done.wait(1.0 if idempotent else SERVICE_TIMEOUT):
                return future.result()
            client.remove_pending_request(future)
            if not idempotent or time.monotonic() > deadline:
                break
        raise ReplayError(f'{self._name(client)}: no reply')

    def simulator_dt_ns(self) -> int:
        """Read the simulator's step [ns] from its ``dt`` parameter."""
        response = self._call(self._param_client, GetParameters.Request(names=['dt']), True)
        value = response.values[0] if response.values else None
        if value is None or value.type != ParameterType.PARAMETER_DOUBLE:
            raise ReplayError(f'{self._name(self._param_client)}: no double parameter dt')
        return int(round(value.double_value * 1e9))

    def step(self, steps: int) -> int:
        """Advance the simulator by ``steps``; its sim time after them [ns]."""
        response = self._call(self._step_client, Step.Request(steps=steps), steps == 0)
        if not response.success:
            raise ReplayError(f'{response.message} ({self._name(self._step_client)})')
        return conv.time_to_ns(response.sim_time)

    def advance_to(self, target_ns: int, sim_ns: int, dt_ns: int) -> tuple[int, int]:
        """Step from ``sim_ns`` to ``target_ns`` (on the dt grid); (steps, new sim time)."""
        if target_ns < sim_ns:
            raise ReplayError(f'command stamped {target_ns / 1e9:.9f} s is before the '
                              f'simulator time {sim_ns / 1e9:.9f} s (reset the simulator)')
        steps, rest = divmod(target_ns - sim_ns, dt_ns)
        if rest:
            raise ReplayError(f'command stamped {target_ns / 1e9:.9f} s is not on the '
                              f"simulator's time grid (dt = {dt_ns / 1e9:g} s from "
                              f'{sim_ns / 1e9:.9f} s)')
        remaining = steps
        while remaining:
            chunk = min(remaining, pacing.MAX_STEPS_PER_CALL)
            sim_ns = self.step(chunk)
            remaining -= chunk
        if sim_ns != target_ns:
            raise ReplayError(f'step: the simulator is at {sim_ns / 1e9:.9f} s, expected '
                              f'{target_ns / 1e9:.9f} s (is another client stepping it?)')
        return steps, sim_ns

    def hand_over(self, msg: WheelCommand, stamp_ns: int, first: bool) -> None:
        """
        Publish ``msg`` and wait until the simulator echoes it (same stamp).

        The first command is sent again every FIRST_RETRY seconds until echoed, since the
        simulator only echoes once it has discovered this subscription (sending a command
        twice at one sim time holds the same thing twice).
        """
        deadline = time.monotonic() + HANDSHAKE_TIMEOUT
        sends = 0
        with self._echoed:
            self._echoes.clear()
            while stamp_ns not in self._echoes:
                now = time.monotonic()
                if now > deadline or self._stop.is_set():
                    raise ReplayError(
                        f'{self.commands.topic_name}: the command stamped {stamp_ns / 1e9:.9f} '
                        f's was not echoed on {APPLIED} within {HANDSHAKE_TIMEOUT:g} s '
                        '(is it a lockstep simulator taking this mode and these joints?)')
                if sends == 0 or first:
                    self.commands.publish(msg)
                    sends += 1
                self._echoed.wait(min(FIRST_RETRY, deadline - now))
        if sends > 1:  # late echoes of the repeated first command: not the next one's
            self._stop.wait(FIRST_RETRY)
            with self._echoed:
                self._echoes.clear()


def parse_options(argv: list[str]) -> tuple[argparse.Namespace, Bag]:
    """Parse the command line (without ROS arguments) and open the bag; exit 2 with one line."""
    parser = _parser()
    options = parser.parse_args(argv)
    try:
        _check_options(options)
        return options, open_bag(options)
    except ValueError as err:
        parser.error(str(err))


def split_arguments(argv: list[str]) -> tuple[list[str], list[str]]:
    """
    Split ``argv`` into the player's own arguments and rclpy's (program name included).

    rclpy's arguments are the ``--ros-args ... [--]`` sections. rcl's ``remove_ros_args`` is not
    used: it takes ``--remap``'s ``FROM:=TO`` for deprecated ROS remapping rules.
    """
    own, ros = [], argv[:1]
    inside = False
    for arg in argv[1:]:
        if arg == '--ros-args' or (inside and arg == '--'):
            inside = arg == '--ros-args'
            ros.append(arg)
        elif inside:
            ros.append(arg)
        else:
            own.append(arg)
    return own, ros


def main(args: list[str] | None = None) -> None:
    """Entry point: ``player BAG [options]`` plus ROS arguments; exit 1 if a replay failed."""
    own, ros = split_arguments(list(sys.argv if args is None else args))
    options, bag = parse_options(own)
    nodes: list[PlayerNode] = []

    def make_node(ros_args: list[str] | None) -> PlayerNode:
        nodes.append(PlayerNode(options, bag))
        return nodes[-1]

    run(NAME, make_node, ros)
    if any(node.failed for node in nodes):
        sys.exit(1)


if __name__ == '__main__':
    main()
