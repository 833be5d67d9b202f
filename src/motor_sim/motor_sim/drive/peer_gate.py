"""The gate before step 0: the plant starts only once every expected peer is matched (the
recorder, the controllers, the command publisher), so no step is published to nobody."""

from __future__ import annotations

import time
from collections.abc import Callable

from motor_sim.plant import PlantError


class PeerGate:
    """Requirements ``label: count() >= wanted``; :meth:`wait` until all hold or time runs out."""

    def __init__(self) -> None:
        self._requirements: list[tuple[str, Callable[[], int], int]] = []

    def need(self, label: str, count: Callable[[], int], wanted: int) -> None:
        """Require ``count() >= wanted`` (nothing when ``wanted`` <= 0)."""
        if wanted > 0:
            self._requirements.append((label, count, wanted))

    def missing(self) -> list[str]:
        """The labels of the requirements not met yet (empty when the run may start)."""
        return [label for label, count, wanted in self._requirements if count() < wanted]

    def wait(
        self,
        spin: Callable[[float], None],
        timeout: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Call ``spin(seconds)`` until nothing is missing; :class:`PlantError` naming what is
        still missing after ``timeout`` s (the ``startup_timeout`` setting)."""
        deadline = clock() + timeout
        while missing := self.missing():
            if clock() > deadline:
                raise PlantError(f"startup_timeout: still waiting for {', '.join(missing)}")
            spin(0.01)
