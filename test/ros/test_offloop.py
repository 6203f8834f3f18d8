# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The off-loop publisher on real DDS, alone and behind a SCHED_FIFO real-time simulator."""

from __future__ import annotations

import os
import threading

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from std_msgs.msg import String
from std_srvs.srv import SetBool

from mr_dynamics.nodes.simulator_node import SimulatorNode
from mr_dynamics.ros import conversions as conv
from mr_dynamics.ros.offloop import OffloopPublisher

DEEP = QoSProfile(depth=10_000)  # the test's readers never drop a message
PERIOD_NS = 10_000_000  # odometry at the default publish_rate, 100 Hz


def text(data: str) -> bytes:
    return serialize_message(String(data=data))


def fifo_allowed() -> bool:
    """Whether this process may put a thread under SCHED_FIFO (tried on a throwaway thread)."""
    allowed = []

    def attempt() -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
            allowed.append(True)
        except (OSError, AttributeError):
            pass
    thread = threading.Thread(target=attempt)
    thread.start()
    thread.join()
    return bool(allowed)


def test_batches_go_out_in_order_byte_for_byte_and_a_destroyed_publisher_is_skipped(in_process):
    ros = in_process()
    node = ros.client
    received: dict[str, list[bytes]] = {'/first': [], '/second': []}
    for topic, sink in received.items():
        node.create_subscription(String, topic, sink.append, DEEP, raw=True)
    first = node.create_publisher(String, '/first', DEEP)
    second = node.create_publisher(String, '/second', DEEP)
    gone = node.create_publisher(String, '/gone', DEEP)
    ros.spin_until(lambda: first.get_subscription_count() and second.get_subscription_count())
    errors: list[str] = []
    offloop = OffloopPublisher(errors.append, max_batches=1000)
    try:
        batches = [[(first, text(f'a{k}')), (second, text(f'b{k}'))] for k in range(200)]
        late = [(gone, text('never')), (first, text('after the gone one'))]
        node.destroy_publisher(gone)  # before its message is sent: skipped, the rest go out
        for batch in batches[:100] + [late] + batches[100:]:
            offloop.submit(batch)
        assert offloop.drain()
        expected_first = [text(f'a{k}') for k in range(100)] + [text('after the gone one')] + [
            text(f'a{k}') for k in range(100, 200)]
        ros.spin_until(lambda: len(received['/first']) == 201 and len(received['/second']) == 200)
        assert received['/first'] == expected_first
        assert received['/second'] == [text(f'b{k}') for k in range(200)]
        assert errors == [] and offloop.dropped == 0 and offloop.sent == 401 and offloop.idle
    finally:
        offloop.close()


def test_a_full_queue_drops_the_oldest_and_a_bad_message_is_reported_not_fatal(in_process):
    ros = in_process()
    received: list[bytes] = []
    ros.client.create_subscription(String, '/burst', received.append, DEEP, raw=True)
    burst = ros.client.create_publisher(String, '/burst', DEEP)
    ros.spin_until(burst.get_subscription_count)
    errors: list[str] = []
    offloop = OffloopPublisher(errors.append, max_batches=2)
    try:
        sent = [text(f'm{k}') for k in range(300)]
        for data in sent:
            offloop.submit([(burst, data)])
        assert offloop.drain()
        ros.spin_until(lambda: received and received[-1] == sent[-1])  # the newest is kept
        assert [sent.index(data) for data in received] == sorted(map(sent.index, received))
        assert len(received) + offloop.dropped == len(sent) and offloop.sent == len(received)
        offloop.submit([(burst, 'text, not CDR bytes'), (burst, text('after the bad one'))])
        assert offloop.drain()
        ros.spin_until(lambda: received[-1] == text('after the bad one'))
        assert len(errors) == 1 and '/burst' in errors[0] and 'TypeError' in errors[0]
    finally:
        offloop.close()


@pytest.mark.skipif(not fifo_allowed(), reason='this process may not use SCHED_FIFO')
def test_fifo_realtime_loop_publishes_off_loop_in_order_and_all_before_pause_returns(
        in_process):
    ros = in_process('-r', '__ns:=/rt', '-p', 'mode:=realtime', '-p', 'loop_priority:=1',
                     '-p', 'model.kind:=diff_drive')
    odom: list[int] = []
    ros.client.create_subscription(
        Odometry, '/rt/odom', lambda m: odom.append(conv.time_to_ns(m.header.stamp)), DEEP)
    node = ros.add(SimulatorNode(context=ros.context))
    ros.spin_until(lambda: len(odom) > 50)
    publishing = node.offloop_publisher
    assert publishing is not None and publishing.sent >= len(odom)  # all of them through it
    pause = ros.client.create_client(SetBool, '/rt/pause')
    assert ros.call(pause, SetBool.Request(data=True)).message == 'paused'
    assert publishing.idle  # every message of the steps taken was out before the reply
    paused_ns = node.sim.time_ns
    ros.spin_until(lambda: odom[-1] == paused_ns - paused_ns % PERIOD_NS)
    assert set(np.diff(odom)) == {PERIOD_NS}  # every publish step's, in order, none lost
