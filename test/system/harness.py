# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Real-process test harness: start nodes as subprocesses and talk to them over DDS."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from typing import Any, Callable, Sequence
import weakref

from ament_index_python.packages import get_package_prefix
from rcl_interfaces.srv import GetParameterTypes
import rclpy
from rclpy.node import Node, NodeNameNonExistentError

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROBOTS = os.path.join(ROOT, 'config', 'robots')


def executable(name: str) -> str:
    """Path of an installed mr_dynamics executable: what ``ros2 run`` would start."""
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


#: [s] between probe requests while the probe's own first replies may be lost.
PROBE_RESEND = 0.25
_reached: weakref.WeakSet[Any] = weakref.WeakSet()


def server_nodes(node: Node, service: str) -> list[str]:
    """Fully qualified names of the nodes ``node`` sees serving ``service`` (a resolved name)."""
    found = []
    for name, namespace in node.get_node_names_and_namespaces():
        try:
            served = node.get_service_names_and_types_by_node(name, namespace)
        except NodeNameNonExistentError:  # gone since it was listed
            continue
        if any(served_name == service for served_name, _ in served):
            found.append(namespace.rstrip('/') + '/' + name)
    return found


def wait_replies_reach(node: Node, client: Any, timeout: float = 10.0) -> None:
    """
    Wait until ``client``'s server is up and can send it replies; AssertionError on timeout.

    ``service_is_ready`` sees only this side's matches. The server's reply writer may not have
    matched the client's reply reader yet: rmw_fastrtps then waits 100 ms and drops the reply
    ("failed to send response (timeout)"), a DDS discovery race that a participant with many
    readers makes likely. A server learns a participant's readers in the order they were made
    (one reliable discovery stream), so a reply to a probe client made after ``client`` proves
    the server has matched ``client``'s reply reader, and every reader made before it. The probe
    asks each node serving the service for the types of no parameters (idempotent, so resent
    each ``PROBE_RESEND`` until one node answers: the probe's own first reply may be lost).
    """
    deadline = time.monotonic() + timeout
    service = node.resolve_service_name(client.srv_name)
    spin_until(node, client.service_is_ready, timeout)
    names = spin_until(node, lambda: server_nodes(node, service),
                       max(0.0, deadline - time.monotonic()))
    probes = [node.create_client(GetParameterTypes, f'{name}/get_parameter_types')
              for name in names]
    answers: list[Any] = []
    try:
        while not any(answer.done() for answer in answers):
            if time.monotonic() >= deadline:
                raise AssertionError(f'{names}: no reply to a parameter probe in {timeout} s, '
                                     f'so no reply of {service} can reach this process')
            answers += [probe.call_async(GetParameterTypes.Request())
                        for probe in probes if probe.service_is_ready()]
            spin_for_or_until(node, lambda: any(answer.done() for answer in answers),
                              min(PROBE_RESEND, deadline - time.monotonic()))
    finally:
        for probe in probes:
            node.destroy_client(probe)


def wait_publishers_reach(node: Node, client: Any, timeout: float = 10.0) -> None:
    """
    Wait until the process serving ``client``'s service has matched this process's publishers.

    A publisher's ``get_subscription_count()`` sees only its own side's matches: a message
    published before the subscriber's side has matched the writer is dropped there and resent
    after the subscriber's first acknowledgement (Fast DDS: ~80 ms, measured 3-70 % of
    one-shot sends depending on load; longer under heavy load). A process learns another's
    writers in the order they were made, so the reply to a probe made now (its request writer
    made after every publisher before this call) proves them all matched
    (:func:`wait_replies_reach`). Measured: no such delay in 300 sends under load.
    """
    wait_replies_reach(node, client, timeout)


def spin_for_or_until(node: Node, predicate: Callable[[], Any], seconds: float) -> None:
    """Spin ``node`` for ``seconds`` of wall time or until ``predicate()`` is truthy."""
    end = time.monotonic() + seconds
    while time.monotonic() < end and not predicate():
        rclpy.spin_once(node, timeout_sec=0.01)


def call(node: Node, client: Any, request: Any, timeout: float = 10.0,
         idempotent: bool = False) -> Any:
    """
    Call a service once its replies can reach this process; the response.

    Before a client's first request, :func:`wait_replies_reach` waits for the server to have
    matched the client's reply reader (a reply sent before is lost, and steps must not be
    retried blindly). An ``idempotent`` request (one that may be taken twice, like a step of 0)
    is sent again each second until a reply comes, so a reply lost otherwise costs a second,
    not the test.
    """
    if client not in _reached:
        wait_replies_reach(node, client, timeout)
        _reached.add(client)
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
