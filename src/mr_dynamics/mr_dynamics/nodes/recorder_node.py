# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Recorder: ``ros2 bag record`` for a pip-only install, writing real rosbag2 bags.

``recorder -o DIR [-s mcap|sqlite3] [-a | TOPIC ...] [--exclude REGEX] [-d SECONDS]
[-b BYTES] [--use-sim-time] [--ros-args ...]``. Topics and their types are discovered from the
graph every 0.1 s (a topic that appears later is picked up), subscribed with the QoS their
publishers offer (reliable unless one is best effort, transient local when all are), and written
as the publishers' serialised bytes, stamped with the receive time (sim time with
``--use-sim-time``: nothing is written before the first ``/clock``; what arrives earlier, such
as latched topics, is held and written at the first clock time; a ``/clock`` message itself is
stamped no earlier than the time it carries). SIGINT/SIGTERM closes the bag.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import math
import re
import sys
from typing import Any, Callable

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args

from .. import bags
from ..ros import bag_qos, cdr
from ..ros.runner import run

DISCOVERY_PERIOD = 0.1  # [s] of wall time between graph polls, as rosbag2's recorder
EARLY_LIMIT = 10_000  # messages held while sim time has not started (latched ones, mostly)


def parse_options(argv: list[str]) -> argparse.Namespace:
    """Parse the command line without its ROS arguments; exit 2 with one line if wrong."""
    parser = argparse.ArgumentParser(
        prog='recorder', description='Record topics to a rosbag2 bag (mcap or sqlite3).')
    parser.add_argument('topics', nargs='*', metavar='TOPIC', help='topics to record')
    parser.add_argument('-a', '--all', action='store_true', help='record every topic')
    parser.add_argument('-o', '--output', help='bag directory to create (must not exist; '
                        'default rosbag2_YYYY_MM_DD-HH_MM_SS)')
    parser.add_argument('-s', '--storage', default='mcap', choices=sorted(bags.STORAGES))
    parser.add_argument('--exclude', metavar='REGEX', help='topics not to record (with -a)')
    parser.add_argument('-d', '--max-bag-duration', type=float, default=0.0, metavar='SECONDS',
                        help='split the bag into files of at most SECONDS (0: no split)')
    parser.add_argument('-b', '--max-bag-size', type=int, default=0, metavar='BYTES',
                        help='split when a file holds BYTES of messages (0: no split)')
    parser.add_argument('--use-sim-time', action='store_true',
                        help='stamp with /clock time; nothing is written before the first')
    options = parser.parse_args(argv)
    if options.all == bool(options.topics):
        parser.error('give either -a or a list of topics')
    if not (math.isfinite(options.max_bag_duration) and options.max_bag_duration >= 0):
        parser.error(f'-d {options.max_bag_duration!r}: must be a finite number of seconds >= 0')
    if options.max_bag_size < 0:
        parser.error(f'-b {options.max_bag_size!r}: must be >= 0')
    try:
        options.exclude = re.compile(options.exclude) if options.exclude else None
    except re.error as err:
        parser.error(f'--exclude {options.exclude!r}: {err}')
    if options.output is None:
        options.output = datetime.datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
    return options


def message_class(msgtype: str) -> Any:
    """Return the Python class of ``pkg/msg/Name``; ImportError when not installed."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


class RecorderNode(Node):
    """Subscribes to the selected topics as they appear and writes each message to the bag."""

    def __init__(self, options: argparse.Namespace, **node_options: Any) -> None:
        """Open the bag at once, so that a bad output path fails before anything else."""
        overrides = [Parameter('use_sim_time', value=True)] if options.use_sim_time else []
        super().__init__('recorder', parameter_overrides=overrides, **node_options)
        self.options = options
        self.writer = bags.BagWriter(options.output, options.storage,
                                     int(options.max_bag_duration * 1e9),
                                     options.max_bag_size)
        self._wanted = {self.resolve_topic_name(t) for t in options.topics}
        self._skipped: set[str] = set()  # topics reported as not recordable
        self._recording: dict[str, Any] = {}
        self._last_ns = 0
        self._early: list[tuple[str, bytes]] = []  # received before the first /clock
        self.received = 0
        self._timer = self.create_timer(DISCOVERY_PERIOD, self._discover,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'recording to {options.output} ({options.storage}): '
            + ('every topic' if options.all else ', '.join(sorted(self._wanted)))
            + (' on sim time' if options.use_sim_time else ''))
        self._discover()

    def _selected(self, topic: str) -> bool:
        if not self.options.all:
            return topic in self._wanted
        hidden = any(part.startswith('_') for part in topic.split('/'))
        return not hidden and not (self.options.exclude and self.options.exclude.search(topic))

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recording or topic in self._skipped or \
                    not self._selected(topic):
                continue
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            if offered:
                self._subscribe(topic, types, offered)

    def _subscribe(self, topic: str, types: list[str], offered: list[Any]) -> None:
        msgtype = types[0]
        try:
            self.writer.add_topic(topic, msgtype, [bag_qos.to_bag(p) for p in offered])
            cls = message_class(msgtype)
        except (bags.BagError, ImportError, AttributeError) as err:
            self._skipped.add(topic)
            self.get_logger().warn(f'{topic}: not recorded: {msgtype} {err}')
            return
        if len(types) > 1:
            self.get_logger().warn(f'{topic}: several types {types}; recording {msgtype}')
        self._recording[topic] = self.create_subscription(
            cls, topic, self._writer_for(topic), bag_qos.subscription_qos(offered), raw=True)
        self.get_logger().info(f'subscribed to {topic} ({msgtype})')

    def _writer_for(self, topic: str) -> Callable[[bytes], None]:
        carries_time = self.options.use_sim_time and topic == '/clock'

        def write(data: bytes) -> None:
            self.received += 1
            now_ns = self.get_clock().now().nanoseconds
            if carries_time:  # a /clock taken before the node's clock took it: its own time
                now_ns = max(now_ns, _clock_ns(data))
            if now_ns == 0:  # sim time before the first /clock: held, written at its time
                self._early.append((topic, data))
                if len(self._early) > EARLY_LIMIT:
                    self._early.pop(0)
                    self.received -= 1
                return
            self._last_ns = max(self._last_ns, now_ns)  # a clock that went back: never reorder
            for early_topic, early_data in self._early:
                self.writer.write(early_topic, self._last_ns, early_data)
            self._early.clear()
            self.writer.write(topic, self._last_ns, data)
        return write

    def stop(self) -> None:
        """Close the bag (flush, index, metadata.yaml) and say what it holds."""
        for subscription in self._recording.values():
            self.destroy_subscription(subscription)
        self.writer.close()
        counts = ', '.join(f'{t.name} {t.count}' for t in self.writer.topics.values())
        self.get_logger().info(f'closed {self.options.output}: {self.received} messages '
                               f'({counts or "none"})')


def _clock_ns(data: bytes) -> int:
    """Return the time [ns] a /clock message carries (0 if it is not a Clock)."""
    try:
        return cdr.clock_time_ns(data)
    except ValueError:
        return 0


def main(args: list[str] | None = None) -> None:
    """Entry point: ``recorder -o DIR [-a | TOPIC ...]`` plus ROS arguments."""
    argv = list(sys.argv if args is None else args)
    options = parse_options(remove_ros_args(argv)[1:])
    run('recorder', lambda ros_args: RecorderNode(options), argv)


if __name__ == '__main__':
    main()
