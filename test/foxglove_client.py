# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
A Foxglove WebSocket test client (``foxglove.sdk.v1``), shared by the view's and the system tests.

It reads serverInfo and the advertised channels, subscribes, and keeps the binary frames:
opcode 1 message data (subscription id u32 LE, log time u64 LE, payload), opcode 2 time (u64
LE); it publishes with a client advertise and opcode 1 frames (client channel id u32 LE,
payload).
"""

from __future__ import annotations

import contextlib
import json
import struct
import time
from typing import Any, Callable

from websockets.sync.client import connect

SUBPROTOCOL = 'foxglove.sdk.v1'
TIMEOUT = 10.0  # [s] for anything the server should do at once


class Client:
    """A Foxglove WebSocket client: what it has received, and what it can send."""

    def __init__(self, port: int) -> None:
        self._stack = contextlib.ExitStack()
        self.ws = self._stack.enter_context(connect(
            f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL], proxy=None,
            open_timeout=TIMEOUT, max_size=None))
        self.server_info: dict[str, Any] = {}
        self.server_infos = 0
        self.channels: dict[str, dict[str, Any]] = {}  # topic -> advertised channel
        self.statuses: list[dict[str, Any]] = []
        self.messages: dict[int, list[tuple[int, bytes]]] = {}  # subscription -> (time, payload)
        self.times: list[int] = []
        self._ids = iter(range(1, 1 << 31))
        self.pump_until(lambda: self.server_info)

    def _handle(self, frame: str | bytes) -> None:
        if isinstance(frame, str):
            op = json.loads(frame)
            if op['op'] == 'serverInfo':
                self.server_info, self.server_infos = op, self.server_infos + 1
            elif op['op'] == 'advertise':
                self.channels.update((channel['topic'], channel) for channel in op['channels'])
            elif op['op'] == 'status':
                self.statuses.append(op)
        elif frame[0] == 1:
            subscription, log_time = struct.unpack_from('<IQ', frame, 1)
            self.messages.setdefault(subscription, []).append((log_time, bytes(frame[13:])))
        elif frame[0] == 2:
            self.times.append(struct.unpack_from('<Q', frame, 1)[0])

    def pump_until(self, predicate: Callable[[], Any], timeout: float = TIMEOUT) -> Any:
        """Handle frames until ``predicate()`` holds; fail after ``timeout``."""
        deadline = time.monotonic() + timeout
        while not predicate():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise AssertionError(f'timed out after {timeout} s waiting for {predicate}')
            with contextlib.suppress(TimeoutError):
                self._handle(self.ws.recv(timeout=min(remaining, 0.1)))
        return predicate()

    def pump_for(self, seconds: float) -> None:
        """Handle the frames that arrive in the next ``seconds``."""
        deadline = time.monotonic() + seconds
        while (remaining := deadline - time.monotonic()) > 0:
            with contextlib.suppress(TimeoutError):
                self._handle(self.ws.recv(timeout=remaining))

    def subscribe(self, topic: str) -> int:
        self.pump_until(lambda: topic in self.channels)
        subscription = next(self._ids)
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': subscription, 'channelId': self.channels[topic]['id']}]}))
        return subscription

    def unsubscribe(self, subscription: int) -> None:
        self.ws.send(json.dumps({'op': 'unsubscribe', 'subscriptionIds': [subscription]}))

    def received(self, subscription: int, count: int) -> list[tuple[int, bytes]]:
        """Return the first ``count`` messages of ``subscription`` (waits for them)."""
        self.pump_until(lambda: len(self.messages.get(subscription, ())) >= count)
        return self.messages[subscription][:count]

    def advertise(self, topic: str, schema_name: str, encoding: str = 'cdr') -> int:
        channel = next(self._ids)
        self.ws.send(json.dumps({'op': 'advertise', 'channels': [
            {'id': channel, 'topic': topic, 'encoding': encoding, 'schemaName': schema_name}]}))
        return channel

    def publish(self, channel: int, payload: bytes) -> None:
        self.ws.send(b'\x01' + struct.pack('<I', channel) + payload)

    def close(self) -> None:
        self._stack.close()
