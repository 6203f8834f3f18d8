# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""In-process node tests: the node under test and a test client on one executor, no subprocess.

Each test gets its own rclpy context (its own ROS arguments and parameters), so nodes of one
test never see another test's.
"""

from __future__ import annotations

import time
from typing import Any, Callable

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor


class InProcess:
    """A context, an executor and a client node; ``spin_until`` drives them all."""

    def __init__(self, args: list[str]) -> None:
        self.context = rclpy.Context()
        rclpy.init(args=['in_process', '--ros-args', *args], context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.client = rclpy.create_node('test_client', context=self.context)
        self.executor.add_node(self.client)
        self.nodes: list[Any] = []

    def add(self, node: Any) -> Any:
        self.nodes.append(node)
        self.executor.add_node(node)
        if hasattr(node, 'start'):
            node.start()
        return node

    def spin_until(self, predicate: Callable[[], Any], timeout: float = 10.0) -> Any:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
            value = predicate()
            if value:
                return value
        raise AssertionError(f'timed out after {timeout} s waiting for {predicate}')

    def call(self, client: Any, request: Any) -> Any:
        self.spin_until(client.service_is_ready)
        future = client.call_async(request)
        return self.spin_until(lambda: future.done() and future.result())

    def close(self) -> None:
        for node in self.nodes:
            if hasattr(node, 'stop'):
                node.stop()
            node.destroy_node()
        self.client.destroy_node()
        self.executor.shutdown()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def in_process():
    """in_process(*ros_args) -> InProcess; closed after the test."""
    made: list[InProcess] = []

    def make(*args: str) -> InProcess:
        made.append(InProcess(list(args)))
        return made[-1]
    yield make
    for item in made:
        item.close()
