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

from ..throttle import Throttle

MAX_QUEUED_BATCHES = 100
"""Batches (one step's messages each) held at most; beyond, the oldest is dropped: a real-time
step's messages wait at most 100 steps (0.1 s at 1 kHz), older ones are stale to a consumer."""


class _SerializedMessage(ctypes.Structure):
    """``rcl_serialized_message_t`` (``rcutils_uint8_array_t``): bytes, length, capacity."""

    _fields_ = [('buffer', ctypes.c_char_p), ('buffer_length', ctypes.c_size_t),
                ('buffer_capacity', ctypes.c_size_t),
                ('allocator', ctypes.c_void_p * 5)]  # rcutils_allocator_t, unused by publish


class _ErrorString(ctypes.Structure):
    """``rcutils_error_string_t``: the text of the calling thread's last rcl error."""

    _fields_ = [('text', ctypes.c_char * 1024)]


def _loaded_library(name: str) -> ctypes.CDLL:
    """Return the library ``name`` (e.g. 'librcl') this process already runs (rclpy's)."""
    with open('/proc/self/maps', encoding='utf-8') as maps:
        for line in maps:
            path = line.split()[-1]
            if path.rsplit('/', 1)[-1].startswith(f'{name}.so'):
                return ctypes.CDLL(path)
    raise RuntimeError(f'{name} is not loaded in this process (is rclpy imported?)')


class _Rcl:
    """The three C functions a send needs: publish, and read and clear the error state."""

    def __init__(self) -> None:
        rcl, rcutils = _loaded_library('librcl'), _loaded_library('librcutils')
        self.publish = rcl.rcl_publish_serialized_message
        self.publish.argtypes = [ctypes.c_void_p, ctypes.POINTER(_SerializedMessage),
                                 ctypes.c_void_p]
        self.publish.restype = ctypes.c_int
        self._error = rcutils.rcutils_get_error_string
        self._error.restype = _ErrorString
        self._reset = rcutils.rcutils_reset_error

    def take_error(self) -> str:
        """Return this thread's rcl error text and clear it (rcl keeps one per thread)."""
        text = self._error().text.decode(errors='replace')
        self._reset()
        return text


class OffloopPublisher:
    """
    Publish ``(publisher, CDR bytes)`` batches in order, on a thread of its own.

    ``submit`` never waits on the middleware. Batches go out in the order submitted (one
    thread), each message through the publisher's own handle, which stays alive for the call
    (a publisher destroyed meanwhile is skipped). ``idle``: nothing queued or being sent;
    ``drain`` waits for that; ``sent`` counts the messages published, ``dropped`` the batches
    dropped when more than ``max_batches`` waited (a consumer holding the sends back, or more
    messages than the thread can send). A failed send is reported through ``on_error`` (at
    most once a second per topic) and the thread goes on.
    """

    def __init__(self, on_error: Callable[[str], None],
                 max_batches: int = MAX_QUEUED_BATCHES) -> None:
        self._rcl = _Rcl()
        self._on_error = on_error
        self._throttle = Throttle()
        self._max = max_batches
        self._queue: collections.deque[Sequence[tuple[Any, bytes]]] = collections.deque()
        self._ready = threading.Condition()
        self._sending = False
        self._closed = False
        self.sent = 0
        self.dropped = 0
        self._thread = threading.Thread(target=self._serve, name='mr_publish', daemon=True)
        self._thread.start()

    @property
    def idle(self) -> bool:
        """Whether every batch submitted so far is published (nothing queued or in a send)."""
        with self._ready:
            return not (self._queue or self._sending)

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
                try:
                    self._send(publisher, data)
                except Exception as error:  # one bad message must not end every later send
                    self._report(f'publishing on {_topic(publisher)} = {type(error).__name__}: '
                                 f'{error}')

    def _send(self, publisher: Any, data: bytes) -> None:
        message = _SerializedMessage(data, len(data), len(data))
        handle = publisher.handle
        try:
            with handle:
                code = self._rcl.publish(handle.pointer, ctypes.byref(message), None)
        except _rclpy.InvalidHandle:  # destroyed after the batch was queued (robot deleted)
            return
        if code:
            self._report(f'publishing on {_topic(publisher)} = rcl error {code}: '
                         f'{self._rcl.take_error()}')
            return
        self.sent += 1

    def _report(self, message: str) -> None:
        if self._throttle.allow(message):
            self._on_error(message)


def _topic(publisher: Any) -> str:
    """Return the publisher's topic name, or a placeholder once it is destroyed."""
    try:
        return str(publisher.topic_name)
    except Exception:  # rclpy raises InvalidHandle (or another error) for a destroyed one
        return '(a destroyed publisher)'
