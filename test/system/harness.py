# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Real-process test harness: start nodes as subprocesses and talk to them over DDS."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from typing import Any, Callable, Sequence

from ament_index_python.packages import get_package_prefix
import rclpy
from rclpy.node import Node

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROBOTS = os.path.join(ROOT, 'config', 'robots')


def executable(name: str) -> str:
    """Path of an installed mr_dynamics executable (what ``ros2 run`` would start)."""
    return os.path.join(get_package_prefix('mr_dynamics'), 'lib', 'mr_dynamics', name)


class Process:
    """A node process with its output captured to a file."""

    def __init__(self, name: str, ros_args: list[str], env: dict[str, str], log_dir: str,
                 tag: str, args: Sequence[str] = ()) -> None:
        """``args`` are the executable's own arguments, given before ``--ros-args``."""
        self.log_path = os.path.join(log_dir, f'{tag}.log')
        self._log = open(self.log_path, 'w')
        self.proc = subprocess.Popen([executable(name), *args, '--ros-args', *ros_args],
                                     env=env, stdout=self._log, stderr=subprocess.STDOUT)

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        with open(self.log_path) as stream:
            return stream.read()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def interrupt(self, timeout: float = 10.0) -> int:
        """SIGINT, then wait; returns the exit code."""
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout)
        finally:
            self.stop()

    def stop(self) -> None:
        if self.alive():
            self.proc.kill()
            self.proc.wait(5)
        self._log.close()


def spin_until(node: Node, predicate: Callable[[], Any], timeout: float = 10.0) -> Any:
    """Spin ``node`` until ``predicate()`` is truthy; its value, or AssertionError on timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.02)
        value = predicate()
        if value:
            return value
    raise AssertionError(f'timed out after {timeout} s waiting for {predicate}')


def spin_for(node: Node, seconds: float) -> None:
    """Spin ``node`` for ``seconds`` of wall time."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)


_warm: set[int] = set()


def call(node: Node, client: Any, request: Any, timeout: float = 10.0,
         idempotent: bool = False) -> Any:
    """Call a service once it is available; the response.

    After a client first sees its server, it spins a moment more before the first request:
    a request sent before the server's reply writer has matched the client is answered into
    the void (a known DDS discovery race), and steps must not be retried blindly. An
    ``idempotent`` request (one that may be taken twice, like a step of 0) is sent again each
    second until a reply comes, so a lost first reply costs a second, not the test.
    """
    if id(client) not in _warm:
        spin_until(node, lambda: client.service_is_ready(), timeout)
        end = time.monotonic() + 1.0  # a simulator now has ~60 endpoints to match
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
        _warm.add(id(client))
    deadline = time.monotonic() + timeout
    while True:
        future = client.call_async(request)
        wait = min(1.0, timeout) if idempotent else timeout
        try:
            spin_until(node, future.done, max(0.0, min(wait, deadline - time.monotonic())))
            return future.result()
        except AssertionError:
            client.remove_pending_request(future)
            if not idempotent or time.monotonic() >= deadline:
                raise


class Latest:
    """Subscription callback that keeps every message received."""

    def __init__(self) -> None:
        self.messages: list[Any] = []

    def __call__(self, msg: Any) -> None:
        self.messages.append(msg)

    @property
    def last(self) -> Any:
        return self.messages[-1] if self.messages else None
