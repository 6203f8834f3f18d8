# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Rate limiting of repeated log lines: at most one per key and period (no ROS)."""

from __future__ import annotations

import time
from typing import Callable


class Throttle:
    """
    Lets a message through at most once per ``period`` [s] for each key.

    The key of a message is its text before the first ``' = '`` (the field it names), so a
    flood of bad values for one field logs one line per period, and another field still logs.
    """

    def __init__(self, period: float = 1.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.period = period
        self.clock = clock
        self._last: dict[str, float] = {}

    def allow(self, message: str) -> bool:
        """Whether ``message`` may be logged now (and, if so, its key's period restarts)."""
        key, now = message.split(' = ')[0], self.clock()
        if now - self._last.get(key, -float('inf')) < self.period:
            return False
        self._last[key] = now
        return True
