"""The bookkeeping of a node that answers every plant step (voltage source, reference,
controllers), free of ROS: inputs slotted per step stamp, complete steps answered in stamp
order (or only the newest, for realtime runs), and the end of the run once the plant's
report says how many steps there were."""

from __future__ import annotations

from typing import Any


class StepCollector:
    """Slots of inputs per stamp; a step is complete when every required key arrived.

    With ``skip_stale`` only the newest complete step is answered and older ones are dropped
    (they count as answered): in a realtime run an answer to an old step only adds delay.
    """

    def __init__(self, skip_stale: bool = False) -> None:
        self.skip_stale = skip_stale
        self.required: list[str] = []
        self.answered = 0
        self.newest_answered = -1
        self.expected: int | None = None
        self._slots: dict[int, dict[str, Any]] = {}
        self._complete: list[int] = []

    def require(self, key: str) -> None:
        """Every step needs a value for ``key``."""
        self.required.append(key)

    def offer(self, key: str, stamp_ns: int, value: Any) -> bool:
        """An input for step ``stamp_ns``; True when that step just became complete."""
        if self.skip_stale and stamp_ns <= self.newest_answered:
            return False  # a newer step was answered already: this one is stale
        slot = self._slots.setdefault(stamp_ns, {})
        slot[key] = value
        if len(slot) == len(self.required):
            self._complete.append(stamp_ns)
            return True
        return False

    @property
    def has_pending(self) -> bool:
        """Whether complete steps wait for an answer."""
        return bool(self._complete)

    def take(self) -> list[tuple[int, dict[str, Any]]]:
        """The complete steps to answer now, in stamp order, each counted as answered."""
        steps = sorted(set(self._complete))  # a repeated input completes its step again
        if self.skip_stale and len(steps) > 1:
            self.answered += len(steps) - 1
            for dropped in steps[:-1]:
                del self._slots[dropped]
            steps = steps[-1:]
        self._complete.clear()
        taken = [(ns, self._slots.pop(ns)) for ns in steps]
        self.answered += len(taken)
        if taken:
            self.newest_answered = taken[-1][0]
        if self.skip_stale:
            for old in [ns for ns in self._slots if ns < self.newest_answered]:
                del self._slots[old]
        return taken

    def plant_finished(self, published: list[int]) -> None:
        """The plant's final report: it published ``published`` messages on each input topic
        it feeds (the fewest is the number of steps to answer)."""
        self.expected = min(published) if published else self.answered

    @property
    def done(self) -> bool:
        """Whether every step the plant published has been answered."""
        return self.expected is not None and self.answered >= self.expected
