# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The shared ``main`` of the nodes: start-up errors, signals, clean shutdown."""

from __future__ import annotations

import signal
import sys
from typing import Any, Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def run(name: str, make_node: Callable[[list[str] | None], Node],
        args: Sequence[str] | None = None) -> None:
    """Init rclpy, build the node, spin until SIGINT/SIGTERM, shut down; exit code 0.

    A ValueError while building the node (a bad parameter or robot file) prints one line
    ``[name] error: ...`` and exits with code 2. Nodes may define ``start()`` (called before
    spinning) and ``stop()`` (called before destruction, while the context is still valid).
    """
    args = list(args) if args is not None else None
    # Own SIGINT/SIGTERM handling, so that stop() runs before the context shuts down.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _interrupt)
    node = None
    try:
        try:
            node = make_node(args)
        except ValueError as err:
            print(f'[{name}] error: {err}', file=sys.stderr)
            sys.exit(2)
        if hasattr(node, 'start'):
            node.start()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if hasattr(node, 'stop'):
                node.stop()
            node.destroy_node()
        rclpy.try_shutdown()
