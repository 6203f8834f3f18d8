# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Publish serialised messages from a thread of their own, without the interpreter lock.

rclpy's ``Publisher.publish`` keeps the interpreter lock for the whole of the middleware's
send. A Fast DDS send to another process takes that process's shared-memory port lock; when
the reader's thread holding it is preempted on a busy core, the send waits milliseconds, and
with the interpreter lock held every thread of the simulator waits with it: a real-time loop
misses its deadlines for a consumer's scheduling. Here the sends happen on one publishing
thread through ``rcl_publish_serialized_message`` called by ctypes, which lets go of the
interpreter lock for the call: the loop hands over a step's messages and goes on stepping.
"""

from __future__ import annotations

import collections
import ctypes
import threading
from typing import Any, Callable, Sequence

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

MAX_QUEUED_BATCHES = 1000
"""Batches (a step's messages each) held at most; beyond, the oldest is dropped [steps]."""


class _SerializedMessage(ctypes.Structure):
    """``rcl_serialized_message_t`` (``rcutils_uint8_array_t``): bytes, length, capacity."""

    _fields_ = [('buffer', ctypes.c_char_p), ('buffer_length', ctypes.c_size_t),
                ('buffer_capacity', ctypes.c_size_t),
                ('allocator', ctypes.c_void_p * 5)]  # rcutils_allocator_t, unused by publish


def _loaded_librcl() -> ctypes.CDLL:
    """Return the librcl this process already runs (rclpy's), found in /proc/self/maps."""
    with open('/proc/self/maps', encoding='utf-8') as maps:
        for line in maps:
            path = line.split()[-1]
            if path.rsplit('/', 1)[-1].startswith('librcl.so'):
                return ctypes.CDLL(path)
    raise RuntimeError('librcl is not loaded in this process (is rclpy imported?)')


def _rcl_publish_serialized() -> Callable[..., int]:
    function = _loaded_librcl().rcl_publish_serialized_message
    function.argtypes = [ctypes.c_void_p, ctypes.POINTER(_SerializedMessage), ctypes.c_void_p]
    function.restype = ctypes.c_int
    return function


class OffloopPublisher:
    """
    Publish ``(publisher, CDR bytes)`` batches in order, on a thread of its own.

    ``submit`` never waits on the middleware. Batches go out in the order submitted (one
    thread), each message through the publisher's own handle, which stays alive for the call
    (a publisher destroyed meanwhile is skipped). ``drain`` waits until everything submitted
    is out; ``dropped`` counts the batches dropped when more than ``MAX_QUEUED_BATCHES``
    waited (a consumer blocking the sends for over a second of steps).
    """

    def __init__(self, on_error: Callable[[str], None],
                 max_batches: int = MAX_QUEUED_BATCHES) -> None:
        self._publish = _rcl_publish_serialized()
        self._on_error = on_error
        self._max = max_batches
        self._queue: collections.deque[Sequence[tuple[Any, bytes]]] = collections.deque()
        self._ready = threading.Condition()
        self._sending = False
        self._closed = False
        self.dropped = 0
        self._thread = threading.Thread(target=self._serve, name='mr_publish', daemon=True)
        self._thread.start()

    def submit(self, batch: Sequence[tuple[Any, bytes]]) -> None:
        """Queue one batch of ``(rclpy publisher, CDR bytes)`` for publishing, in order."""
        if not batch:
            return
        with self._ready:
            if len(self._queue) >= self._max:
                self._queue.popleft()
                self.dropped += 1
            self._queue.append(batch)
            self._ready.notify_all()

    def drain(self, timeout: float = 5.0) -> bool:
        """Wait until every batch submitted so far is published; False on ``timeout`` [s]."""
        with self._ready:
            return self._ready.wait_for(lambda: not (self._queue or self._sending), timeout)

    def close(self) -> None:
        """Publish what is queued, then end the thread."""
        with self._ready:
            self._closed = True
            self._ready.notify_all()
        self._thread.join(timeout=5.0)

    def _serve(self) -> None:
        while True:
            with self._ready:
                self._sending = False
                self._ready.notify_all()
                self._ready.wait_for(lambda: self._queue or self._closed)
                if not self._queue:
                    return
                batch = self._queue.popleft()
                self._sending = True
            for publisher, data in batch:
                self._send(publisher, data)

    def _send(self, publisher: Any, data: bytes) -> None:
        message = _SerializedMessage(data, len(data), len(data))
        handle = publisher.handle
        try:
            with handle:
                code = self._publish(handle.pointer, ctypes.byref(message), None)
        except _rclpy.InvalidHandle:  # destroyed after the batch was queued (robot deleted)
            return
        if code:
            self._on_error(f'publishing on {publisher.topic_name} failed (rcl error {code})')
