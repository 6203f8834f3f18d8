# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The player as a process: playback with the recorded QoS, and lockstep replay (issue 11)."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import time

from geometry_msgs.msg import Twist
from harness import Latest, Process, ROBOTS, spin_for, spin_until
from mr_dynamics import bags
from mr_dynamics.ros import bag_qos
from mr_dynamics_msgs.msg import WheelCommand
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header, String

DIFF_DRIVE = os.path.join(ROBOTS, 'diff_drive.yaml')
T0 = 1_700_000_000_000_000_000  # [ns] first receive time of the hand-made bag (wall-like)
FAST_PERIOD = 10_000_000  # [ns] the 100 Hz topic
FAST_COUNT = 400  # 4 s of it
SLOW_EVERY = 10  # the 10 Hz topic: one message per ten fast ones
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
APPLIED = '/rec/applied_commands'
TRUTH = '/rec/ground_truth'
DRIVE_COMMANDS = 150  # the recorded drive: 1.5 s of the bridge's commands at 100 Hz


class Received:
    """Subscription callback keeping ``(wall time [s], message)`` of every message."""

    def __init__(self) -> None:
        self.items: list[tuple[float, object]] = []

    def __call__(self, msg: object) -> None:
        self.items.append((time.monotonic(), msg))

    @property
    def messages(self) -> list:
        return [msg for _, msg in self.items]


def write_plain_bag(path) -> str:
    """Write a latched String at T0, a 100 Hz Header (frame_id = index) and a 10 Hz String."""
    writer = bags.BagWriter(path)
    writer.add_topic('/latched', 'std_msgs/msg/String', [bag_qos.to_bag(LATCHED)])
    writer.add_topic('/fast', 'std_msgs/msg/Header', [bag_qos.to_bag(QoSProfile(depth=10))])
    writer.add_topic('/slow', 'std_msgs/msg/String', [bag_qos.to_bag(QoSProfile(depth=10))])
    writer.write('/latched', T0, serialize_message(String(data='the map')))
    for i in range(FAST_COUNT):
        time_ns = T0 + i * FAST_PERIOD
        writer.write('/fast', time_ns, serialize_message(Header(frame_id=str(i))))
        if i % SLOW_EVERY == 0:
            writer.write('/slow', time_ns, serialize_message(String(data=str(i))))
    writer.close()
    return str(path)


def passes(items: list, key) -> list[list]:
    """Split what a looping player sent into its runs through the bag (``key`` goes back)."""
    split: list[list] = [[]]
    for item in items:
        if split[-1] and key(item) <= key(split[-1][-1]):
            split.append([])
        split[-1].append(item)
    return split


def whole_pass(node, received: Received, key) -> list:
    """
    Spin until a looping player has sent one pass whole; its ``(wall time, message)`` items.

    Messages sent before discovery completes are lost, so the first pass may be partial: the
    second is whole once a third has begun.
    """
    def second_of_three():
        split = passes(received.items, lambda item: key(item[1]))
        return len(split) >= 3 and split[1]
    return spin_until(node, second_of_three, 30.0)


def test_loops_with_the_recorded_qos_at_the_rate_and_on_a_clock(launch, test_node, tmp_path):
    bag = write_plain_bag(tmp_path / 'plain')
    fast, clocks, slow, late = Received(), Received(), Received(), Latest()
    test_node.create_subscription(Header, '/fast', fast, QoSProfile(depth=FAST_COUNT))
    test_node.create_subscription(Clock, '/clock', clocks, QoSProfile(depth=FAST_COUNT))
    test_node.create_subscription(String, '/slow', slow, QoSProfile(depth=100))
    player = launch('player', args=[bag, '--rate', '2', '--clock', '100', '--loop'])
    fast_pass = whole_pass(test_node, fast, lambda m: int(m.frame_id))
    # Subscribed long after the latched message was sent: transient local delivers it.
    test_node.create_subscription(String, '/latched', late, LATCHED)
    spin_until(test_node, lambda: late.messages, 5.0)
    assert {m.data for m in late.messages} == {'the map'}
    assert [int(m.frame_id) for _, m in fast_pass] == list(range(FAST_COUNT))  # reliable
    slow_pass = whole_pass(test_node, slow, lambda m: int(m.data))
    assert [m.data for _, m in slow_pass] == [str(i) for i in range(0, FAST_COUNT, SLOW_EVERY)]
    # At rate 2 the 3.99 s of the bag take about 2 s (loose: a loaded 2-core machine).
    span = fast_pass[-1][0] - fast_pass[0][0]
    recorded_span = (FAST_COUNT - 1) * FAST_PERIOD / 1e9
    assert 0.8 * recorded_span / 2 < span < 1.25 * recorded_span / 2
    # /clock: the bag's timeline from its first message, a tick every 2/100 s of bag time,
    # advancing twice as fast as the wall clock; back to the start on each loop.
    clock_pass = whole_pass(test_node, clocks, lambda m: m.clock.sec * 10**9 + m.clock.nanosec)
    ticks = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in clock_pass]
    assert ticks[0] == T0 and ticks[-1] <= T0 + (FAST_COUNT - 1) * FAST_PERIOD
    assert {b - a for a, b in zip(ticks, ticks[1:])} == {20_000_000}
    wall = clock_pass[-1][0] - clock_pass[0][0]
    assert 1.6 < (ticks[-1] - ticks[0]) / 1e9 / wall < 2.5
    assert player.interrupt() == 0


def test_start_offset_topics_and_remap_select_what_is_played(launch, test_node, tmp_path):
    bag = write_plain_bag(tmp_path / 'plain')
    fast, renamed, slow, latched = Received(), Received(), Latest(), Latest()
    test_node.create_subscription(Header, '/fast', fast, QoSProfile(depth=FAST_COUNT))
    test_node.create_subscription(String, '/renamed', renamed, QoSProfile(depth=100))
    test_node.create_subscription(String, '/slow', slow, QoSProfile(depth=100))
    test_node.create_subscription(String, '/latched', latched, LATCHED)
    player = launch('player', args=[bag, '--start-offset', '2.5', '--topics', '/fast', '/slow',
                                    '--remap', '/slow:=/renamed', '--rate', '4', '--loop',
                                    '--delay', '0.2'])
    fast_pass = whole_pass(test_node, fast, lambda m: int(m.frame_id))
    assert [int(m.frame_id) for _, m in fast_pass] == list(range(250, FAST_COUNT))
    renamed_pass = whole_pass(test_node, renamed, lambda m: int(m.data))
    assert [m.data for _, m in renamed_pass] == [str(i) for i in range(250, FAST_COUNT,
                                                                       SLOW_EVERY)]
    assert player.interrupt() == 0
    spin_for(test_node, 0.3)
    assert not slow.messages and not latched.messages


def test_bad_arguments_give_one_line_and_exit_code_2(launch, tmp_path):
    bag = write_plain_bag(tmp_path / 'plain')
    cases = {'no such bag directory': [str(tmp_path / 'missing')],
             '--rate = 0: must be a finite number > 0': [bag, '--rate', '0'],
             '--topics /nowhere: not in': [bag, '--topics', '/nowhere'],
             '--lockstep takes one mr_dynamics_msgs/msg/WheelCommand topic (found none)':
                 [bag, '--lockstep']}
    procs = {text: launch('player', args=args) for text, args in cases.items()}
    for text, proc in procs.items():
        assert proc.proc.wait(20) == 2
        line, = proc.output().strip().splitlines()
        assert line.startswith('[player] error: ') and text in line


# --- lockstep replay -----------------------------------------------------------------------
@contextlib.contextmanager
def processes(env, directory):
    """Yield ``start(name, *ros_args, args=())`` for node processes, all stopped at the end."""
    started = []

    def start(name, *ros_args, args=()):
        started.append(Process(name, list(ros_args), env, str(directory),
                               f'{name}_{len(started)}', args))
        return started[-1]

    node = rclpy.create_node(f'replay_test_{os.path.basename(directory)}')
    try:
        yield node, start
    finally:
        for proc in started:
            proc.stop()
        node.destroy_node()


def subscribed(node, topic: str, name: str) -> bool:
    """Whether a node called ``name`` subscribes to ``topic``."""
    return any(info.node_name == name for info in node.get_subscriptions_info_by_topic(topic))


@pytest.fixture(scope='module')
def recorded_run(ros_env, tmp_path_factory):
    """
    Record a run: a real-time diff_drive driven by cmd_vel through the bridge (100 Hz).

    The real recorder (on sim time) keeps the simulator's applied_commands and ground_truth.
    """
    directory = tmp_path_factory.mktemp('recorded')
    bag = str(directory / 'run')
    with processes(ros_env, directory) as (node, start):
        start('simulator', '-r', '__ns:=/rec', '--params-file', DIFF_DRIVE)
        start('cmd_vel_bridge', '-r', '__ns:=/rec', '--params-file', DIFF_DRIVE,
              '-p', 'rate:=100.0')
        recorder = start('recorder', args=['-o', bag, '--use-sim-time', APPLIED, TRUTH])
        cmd_vel = node.create_publisher(Twist, '/rec/cmd_vel', 10)
        spin_until(node, lambda: cmd_vel.get_subscription_count() and all(
            subscribed(node, t, 'recorder') for t in (APPLIED, TRUTH)), 20.0)
        spin_for(node, 0.5)  # the simulator sees the recorder too
        applied = Latest()
        node.create_subscription(WheelCommand, APPLIED, applied, QoSProfile(depth=100))
        twist = Twist()
        twist.linear.x, twist.angular.z = 0.3, 1.2  # [m/s], [rad/s]

        def driven() -> bool:  # counted in commands, however late the bridge starts
            cmd_vel.publish(twist)
            spin_for(node, 0.05)
            return len(applied.messages) >= DRIVE_COMMANDS
        spin_until(node, driven, 30.0)
        cmd_vel.publish(Twist())
        spin_for(node, 0.8)  # the bridge brakes to a stop, then the watchdog holds it
        assert recorder.interrupt() == 0, recorder.output()
    return bag


def truth_values(msg) -> tuple[float, ...]:
    """Return the pose and twist of a ground_truth message (rclpy or rosbags): 13 doubles."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z)


def stamp_ns(msg) -> int:
    """Return the header stamp of ``msg`` [ns]."""
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def recorded(bag: str, topic: str) -> list:
    """Decode the messages of ``topic`` in ``bag``."""
    return [msg for _, _, msg in bags.read_messages(bag, [topic])]


def copy_without(bag: str, path, topic: str, index: int) -> None:
    """Copy ``bag`` to ``path`` leaving out message ``index`` of ``topic``."""
    copy = bags.BagWriter(path)
    seen = 0
    with Reader(bag) as reader:
        for c in reader.connections:
            copy.add_topic(c.topic, c.msgtype, c.ext.offered_qos_profiles)
        for c, time_ns, data in reader.messages():
            seen += c.topic == topic
            if not (c.topic == topic and seen == index + 1):
                copy.write(c.topic, time_ns, data)
    copy.close()


@dataclasses.dataclass
class Replays:
    """Ground truth [stamp ns -> 13 doubles] recorded, and replayed from the bag and a copy."""

    commands: list  # the recorded applied_commands
    recording: dict
    replayed: dict
    dropped_ns: int  # stamp of the command the copy leaves out
    replayed_without: dict


@pytest.fixture(scope='module')
def replays(recorded_run, ros_env, tmp_path_factory):
    """
    Replay the recorded run, and a copy missing one command of the drive, in lockstep.

    Two lockstep simulators, a player each, at once; the test subscribes to their truth.
    """
    directory = tmp_path_factory.mktemp('replays')
    commands = recorded(recorded_run, APPLIED)
    dropped = next(i for i in range(len(commands) // 3, len(commands))
                   if list(commands[i].values) != list(commands[i - 1].values))
    copy_without(recorded_run, directory / 'dropped', APPLIED, dropped)
    runs = {'rep': recorded_run, 'drop': str(directory / 'dropped')}
    truths = {ns: Latest() for ns in runs}
    with processes(ros_env, directory) as (node, start):
        for ns in runs:
            start('simulator', '-r', f'__ns:=/{ns}', '--params-file', DIFF_DRIVE,
                  '-p', 'mode:=lockstep')
        subscriptions = [node.create_subscription(Odometry, f'/{ns}/ground_truth', truths[ns],
                                                  QoSProfile(depth=1000)) for ns in runs]
        spin_until(node, lambda: all(s.get_publisher_count() for s in subscriptions), 15.0)
        spin_for(node, 0.5)  # the simulators, too, have seen the subscriptions
        players = {ns: start('player', '-r', f'__ns:=/{ns}', args=[bag, '--lockstep'])
                   for ns, bag in runs.items()}
        spin_until(node, lambda: not any(p.alive() for p in players.values()), 60.0)
        spin_for(node, 0.3)  # the last messages in flight
        for ns, player in players.items():
            assert player.proc.wait() == 0, player.output()
            assert re.search(rf'replayed {len(commands) - (ns == "drop")} commands of {APPLIED} '
                             rf'from .* into /{ns} in lockstep: \d+ steps, sim time',
                             player.output()), player.output()

    def truth(messages):
        return {stamp_ns(m): truth_values(m) for m in messages}
    return Replays(commands, truth(recorded(recorded_run, TRUTH)), truth(truths['rep'].messages),
                   stamp_ns(commands[dropped]), truth(truths['drop'].messages))


def differences(run: Replays, replayed: dict) -> list[int]:
    """
    Return the stamps where pose or twist differ from the recording.

    The common stamps must cover the time the commands span: between commands the replay
    steps a few at a time, so the subscriber keeps up and misses few (none, mostly).
    """
    common = sorted(set(run.recording) & set(replayed))
    start, end = stamp_ns(run.commands[0]), stamp_ns(run.commands[-1])
    driven = [s for s in run.recording if start <= s <= end]
    assert len([s for s in common if start <= s <= end]) >= 0.9 * len(driven)
    return [s for s in common if run.recording[s] != replayed[s]]


def test_lockstep_replay_reproduces_the_recorded_run_bit_for_bit(replays):
    assert len(replays.commands) > DRIVE_COMMANDS
    before = max(s for s in replays.recording if s <= stamp_ns(replays.commands[0]))
    assert replays.recording[before][7:] == (0.0,) * 6  # at rest until the first command
    assert max(2.0 * abs(v[5]) for v in replays.recording.values()) > 1.0  # turned > 60°
    assert differences(replays, replays.replayed) == []  # every double equal


def test_a_replay_missing_one_command_departs_from_the_recording(replays):
    """The comparison can fail: without one command of the drive the trajectory changes."""
    differing = differences(replays, replays.replayed_without)
    assert differing and min(differing) > replays.dropped_ns
