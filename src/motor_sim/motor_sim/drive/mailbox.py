"""The plant's command mailbox: every source's voltage commands kept by step stamp, so the
active source (``command_source``) can be chosen at each step and swapped at a step boundary."""

from __future__ import annotations

import math
import time
from collections.abc import Callable


class CommandMailbox:
    """Commands by source and step stamp (ns), plus what the realtime loop holds.

    ``command_source`` empty accepts any source. :attr:`latest` is the newest command of an
    accepted source (held by the realtime loop); :meth:`silent_for` is the wall time since
    the newest *finite* one (what the watchdog judges).
    """

    def __init__(self, command_source: str = "", clock: Callable[[], float] = time.monotonic):
        self.command_source = command_source
        self._clock = clock
        self._by_source: dict[str, dict[int, float]] = {}
        self.latest = 0.0
        self._last_valid = clock()

    def accepts(self, source: str) -> bool:
        """Whether commands of ``source`` may drive the plant."""
        return not self.command_source or source == self.command_source

    def put(self, source: str, stamp_ns: int, value: float, current_stamp_ns: int) -> None:
        """A command of ``source`` for the step stamped ``stamp_ns``; commands for steps already
        taken (before ``current_stamp_ns``) are dropped."""
        if self.accepts(source):
            self.latest = value
            if math.isfinite(value):
                self._last_valid = self._clock()
        if stamp_ns >= current_stamp_ns:
            self._by_source.setdefault(source, {})[stamp_ns] = value

    def command_for(self, stamp_ns: int) -> tuple[str, float] | None:
        """``(source, value)`` of an accepted source for this step, or None while none arrived."""
        for source, by_stamp in self._by_source.items():
            if self.accepts(source) and stamp_ns in by_stamp:
                return source, by_stamp[stamp_ns]
        return None

    def drop_through(self, stamp_ns: int) -> None:
        """Forget every source's commands for steps up to and including ``stamp_ns``."""
        for by_stamp in self._by_source.values():
            for old in [s for s in by_stamp if s <= stamp_ns]:
                del by_stamp[old]

    def pending(self) -> int:
        """Commands kept for steps not taken yet (all sources)."""
        return sum(len(by_stamp) for by_stamp in self._by_source.values())

    def silent_for(self) -> float:
        """Wall time in s since the newest finite command of an accepted source."""
        return self._clock() - self._last_valid

    def restart_watch(self) -> None:
        """Count silence from now (the realtime watchdog starts with the steps)."""
        self._last_valid = self._clock()
