"""The gear's continuous output-torque rating: how far and how long the drive torque passed it.

Table 2 rates gearhead 110396 for 1.8 N m continuous at its output. The drive watches the model's
``torque`` output, the drive torque at the output shaft (``eta n k i`` for the DC motor: what a
drive knows from its current, the way a drive protects a gearhead by its current limit). It
includes the torque that accelerates and damps the rotor, so it reads high while the rotor
accelerates; in steady state without rotor friction it is the torque the load takes. A
continuous rating bounds sustained torque: a transient peak past it is reported with its
duration, which tells it from an overload.

Pure logic shared by the plant node (``/diagnostics`` and ``run.json``) and the in-process loop
(``run.json``, from the recorded torque); both give the same numbers: each sample k = 0..N
counts for its step, the zero-order-hold reading of ``servo_sim.analysis.metrics`` (the last
sample, which starts no step, counts for the maximum only).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

OK, WARN = 0, 1
STATUS_LABEL = "gear output torque"


class TorqueRating:
    """The drive torque of each step against ``limit`` (N m), for ``period`` s steps."""

    def __init__(self, limit: float, period: float) -> None:
        if not (math.isfinite(limit) and limit > 0.0):
            raise ValueError(f"output_torque_rating: must be finite and > 0 N m, got {limit!r}")
        self.limit = float(limit)
        self.period = float(period)
        self.max_abs = 0.0
        self.samples_over = 0
        self._last_over = False
        self._reported_over = 0
        self._level = OK

    def add(self, torque: float) -> None:
        """One sample's drive torque in N m (NaN is ignored)."""
        magnitude = abs(torque)
        if magnitude > self.max_abs:
            self.max_abs = magnitude
        self._last_over = magnitude > self.limit
        if self._last_over:
            self.samples_over += 1

    @property
    def time_over(self) -> float:
        """s beyond the rating: one period per sample over it that starts a step."""
        return (self.samples_over - self._last_over) * self.period

    def level(self) -> int:
        """WARN when a sample went past the rating since the last report, else OK."""
        return WARN if self.samples_over != self._reported_over else OK

    def changed(self) -> bool:
        """Whether the level differs from the last report (report at once then)."""
        return self.level() != self._level

    def report(self) -> tuple[int, str, dict[str, str]]:
        """Level, message and values of a ``/diagnostics`` status; marks the samples reported."""
        level = self.level()
        self._reported_over, self._level = self.samples_over, level
        if level == WARN:
            message = (
                f"beyond its {self.limit:g} N m continuous rating: max {self.max_abs:.3g} N m, "
                f"{self.time_over:.4g} s over so far"
            )
        else:
            message = f"within its {self.limit:g} N m continuous rating since the last report"
        values = {
            "limit_Nm": repr(self.limit),
            "max_abs_Nm": repr(self.max_abs),
            "time_over_s": repr(self.time_over),
        }
        return level, message, values

    def summary(self) -> dict[str, Any]:
        """``run.json``'s ``torque_rating``: the limit, the largest |torque| and the time over."""
        return {"limit_Nm": self.limit, "max_abs_Nm": self.max_abs, "time_over_s": self.time_over}


def summarize(torque: np.ndarray, limit: float, period: float) -> dict[str, Any]:
    """:meth:`TorqueRating.summary` of a whole run's samples at once (the in-process run)."""
    values = np.abs(np.asarray(torque, dtype=float))
    finite = values[np.isfinite(values)]
    steps_over = int(np.count_nonzero(values[:-1] > limit))
    return {
        "limit_Nm": float(limit),
        "max_abs_Nm": float(finite.max()) if finite.size else 0.0,
        "time_over_s": steps_over * float(period),
    }


def run_summary(torque: np.ndarray, limit: float, period: float) -> dict[str, Any] | None:
    """``run.json``'s ``torque_rating`` of a whole run: :func:`summarize`, or None when the
    rating is off or the model has no torque (as the node's :func:`rating_for`)."""
    torque = np.asarray(torque, dtype=float)
    if limit <= 0.0 or not np.isfinite(torque).any():
        return None
    return summarize(torque, limit, period)


def rating_for(limit: float, period: float, has_torque: bool) -> TorqueRating | None:
    """The rating to watch: None when it is off (``limit`` 0) or the model has no torque."""
    return TorqueRating(limit, period) if limit > 0.0 and has_torque else None
