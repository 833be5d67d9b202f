"""Pacing of the stepping loops: waiting for a condition with a deadline (lockstep: the
command of the step) and absolute deadlines one period apart (realtime)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def wait_for(
    answer: Callable[[], T | None],
    spin: Callable[[float], None],
    timeout: float,
    stop: Callable[[], bool],
    clock: Callable[[], float] = time.monotonic,
    slice_s: float = 0.1,
) -> T | None:
    """Call ``spin`` in slices of at most ``slice_s`` s until ``answer()`` is not None (returned),
    ``timeout`` s passed or ``stop()`` holds (None). Short slices let Python signal handlers
    (SIGTERM: stop) run between them."""
    deadline = clock() + timeout
    while (value := answer()) is None:
        remaining = deadline - clock()
        if remaining <= 0.0 or stop():
            return None
        spin(min(remaining, slice_s))
    return value


class Deadlines:
    """Steps due at absolute times t0 + k period (a periodic timer drifts by each callback's
    lateness and skips ticks it missed); a step that is more than a period late runs at once,
    so simulated time stays locked to wall time, and is counted in :attr:`late_steps`."""

    def __init__(self, period: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.period = period
        self._clock = clock
        self.due = clock() + period
        self.late_steps = 0

    def remaining(self) -> float:
        """Seconds until the next step is due (<= 0: due now)."""
        return self.due - self._clock()

    def take(self) -> None:
        """The due step is being taken: count it if it is late, schedule the next one."""
        if -self.remaining() > self.period:
            self.late_steps += 1
        self.due += self.period
