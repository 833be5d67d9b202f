"""A progress bar over simulated time (tqdm on stderr; silent when disabled or not a TTY)."""

from __future__ import annotations

import contextlib
import sys


class Progress:
    """Shows how much of ``duration`` seconds of simulated time has run."""

    def __init__(self, duration: float, enabled: bool = True, label: str = "") -> None:
        self._bar = None
        if enabled:
            from tqdm import tqdm  # lazy: 0.1 s of imports a --no-progress run skips

            self._bar = tqdm(
                total=duration,
                desc=label,
                unit="s sim",
                file=sys.stderr,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3f}/{total:.3f} s "
                "[{elapsed}<{remaining}]",
                disable=None,
            )
        self._last = 0.0

    @property
    def enabled(self) -> bool:
        """Whether a bar is shown (a caller can skip its updates otherwise)."""
        return self._bar is not None

    def update(self, t: float) -> None:
        """Advance the bar to simulated time ``t`` (s)."""
        if self._bar is not None and t > self._last:
            try:
                self._bar.update(t - self._last)
            except OSError:  # the terminal went away (SIGHUP): the bar stops, the run goes on
                self._bar = None
            self._last = t

    def close(self) -> None:
        """Finish the bar."""
        if self._bar is not None:
            bar, self._bar = self._bar, None
            with contextlib.suppress(OSError):  # the terminal went away
                bar.close()
