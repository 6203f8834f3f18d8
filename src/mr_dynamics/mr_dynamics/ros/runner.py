# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The shared ``main`` of the nodes: start-up errors, signals, clean shutdown."""

from __future__ import annotations

import signal
import sys
from typing import Any, Callable, Sequence

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .params import params_files
from .. import config


class _StopFlag:
    """Set by SIGINT/SIGTERM; the spin loop checks it (no exception thrown into callbacks)."""

    def __init__(self) -> None:
        self.stopping = False

    def __call__(self, signum: int, frame: Any) -> None:
        self.stopping = True


def make_executor() -> Any:
    """
    Make rclpy's C++ EventsExecutor where available, else a SingleThreadedExecutor.

    The EventsExecutor has several times less overhead per callback than the Python
    executors, which matters at 1 kHz.
    """
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return SingleThreadedExecutor()
    return EventsExecutor()


def run(name: str, make_node: Callable[[list[str] | None], Node],
        args: Sequence[str] | None = None) -> None:
    """
    Init rclpy, build the node, spin until SIGINT/SIGTERM (within 0.1 s), shut down; exit 0.

    A ValueError while building the node (a bad parameter or robot file) prints one line
    ``[name] error: ...`` and exits with code 2. Nodes may define ``start()`` (called before
    spinning), ``stop()`` (called before destruction, while the context is still valid) and
    ``companions()`` (other nodes it made, spun by the same executor and destroyed first).
    """
    args = list(args) if args is not None else None
    try:  # unreadable params files: one line naming the file, not rcl's traceback
        for path in params_files(args):
            config.ros_parameters(path)
        # Own SIGINT/SIGTERM handling, so that stop() runs before the context shuts down.
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except (ValueError, RCLError) as err:
        print(f'[{name}] error: {err}', file=sys.stderr)
        sys.exit(2)
    flag = _StopFlag()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, flag)
    node, companions = None, []
    executor = make_executor()
    try:
        try:
            node = make_node(args)
        except ValueError as err:
            print(f'[{name}] error: {err}', file=sys.stderr)
            sys.exit(2)
        companions = node.companions() if hasattr(node, 'companions') else []
        for each in (node, *companions):
            executor.add_node(each)
        if hasattr(node, 'start'):
            node.start()
        while not flag.stopping and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if hasattr(node, 'stop'):
                node.stop()
            for each in (*companions, node):
                each.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
