# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
When to take the next step: real-time deadlines, following another /clock (no ROS).

And when to let other threads in: the loop's lock says whether a thread waits for it.
"""

from __future__ import annotations

import dataclasses
import threading
from typing import Any

MAX_STEPS_PER_CALL = 1_000_000
"""Largest step count one ``step`` service call may ask for (1000 s of sim time at 1 ms)."""

STEP_CHUNK = 1000
"""Steps taken between checks for pause, shutdown and other callbacks in a long step call."""


class WaitedLock:
    """
    A re-entrant lock (``with lock:``) that tells whether another thread waits for it.

    A loop that holds it a slice at a time yields between slices (``time.sleep(0)``, 70 µs of
    wall time here, more on a busy core) only when :attr:`waited`: a waiting thread is seen
    once its non-blocking try failed, so at worst one slice later than at once.
    """

    def __init__(self) -> None:
        self._lock = threading.RLock()
        self._waiting: list[None] = []  # an entry per waiting thread (append, pop: atomic)

    @property
    def waited(self) -> bool:
        """Whether a thread waits for the lock now."""
        return bool(self._waiting)

    def __enter__(self) -> WaitedLock:
        if not self._lock.acquire(blocking=False):
            self._waiting.append(None)
            try:
                self._lock.acquire()
            finally:
                self._waiting.pop()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._lock.release()


class RealtimePacer:
    """
    Absolute wall deadlines ``t0 + k·period`` (no drift), with overrun counting.

    A step finished more than one period after its deadline is an overrun; far behind (more
    than ``reanchor_after`` periods, e.g. after a suspend) the schedule restarts from now
    instead of racing to catch up.
    """

    def __init__(self, period: float, start: float, reanchor_after: int = 100) -> None:
        self.period = period
        self.reanchor_after = reanchor_after
        self.overruns = 0
        self.restart(start)

    def restart(self, now: float) -> None:
        """Schedule the next step one period from ``now`` [s]."""
        self.start, self.k = now, 0

    def next_deadline(self) -> float:
        """Deadline of the step about to be taken [s]."""
        self.k += 1
        return self.start + self.k * self.period

    def sleep_after(self, deadline: float, now: float) -> float:
        """Seconds to sleep after a step with ``deadline`` finished at ``now`` (0: none)."""
        if now > deadline + self.period:
            self.overruns += 1
            if now > deadline + self.reanchor_after * self.period:
                self.restart(now)
            return 0.0
        return max(0.0, deadline - now)


@dataclasses.dataclass(frozen=True)
class Follow:
    """What a simulator following a /clock does next: re-anchor its timeline, then step."""

    anchor_ns: int | None  # restart the timeline at this time first (None: keep it)
    steps: int             # then advance this many steps
    reason: str = ''       # why it re-anchored ('' when it did not)


def follow(clock_ns: int, sim_ns: int | None, dt_ns: int, max_lag_ns: int) -> Follow:
    """
    Plan the steps that bring a simulation at ``sim_ns`` (None: not started) to ``clock_ns``.

    The simulation never runs ahead of the clock: it takes the whole steps that fit. It jumps
    (re-anchors at the clock) when it has no timeline yet, when the clock went back (another
    simulator restarted), or when it lags by more than ``max_lag_ns``.
    """
    if sim_ns is None:
        return Follow(clock_ns, 0, 'first /clock')
    if clock_ns < sim_ns:
        return Follow(clock_ns, 0, f'/clock went back from {sim_ns / 1e9:.3f} s to '
                                   f'{clock_ns / 1e9:.3f} s')
    if clock_ns - sim_ns > max_lag_ns:
        return Follow(clock_ns, 0, f'behind /clock by {(clock_ns - sim_ns) / 1e9:.3f} s')
    return Follow(None, (clock_ns - sim_ns) // dt_ns)


def step_request_error(steps: int, paused: bool, busy: bool, service: str = 'step',
                       pause_how: str = 'pause service, or mode lockstep') -> str:
    """
    Why a request of ``service`` for ``steps`` is refused ('' if it is accepted).

    ``pause_how`` tells how to pause, in the words of the API the request came through.
    """
    if not paused:
        return f'{service}: pause the simulator first ({pause_how})'
    if busy:
        return f'{service}: another step request is still running'
    if steps > MAX_STEPS_PER_CALL:
        return (f'{service}: steps = {steps} is more than the maximum {MAX_STEPS_PER_CALL} per '
                'call (a negative count arrives as 2^32 - 1); call again for more')
    return ''
