"""Disturbance rejection: how a loop recovers from a step at a known time (pure numpy, no ROS).

Given a sampled error e(t) (the output minus its reference, in the quantity's unit) and the
step's time, :func:`recovery` measures the deviation the step causes and how the loop gets rid
of it: the peak |e| after the step, when it comes, the time until |e| stays inside a band, and
what is left at the end. Definitions (all on the samples, no interpolation): docs/analysis.md,
"Load-step recovery".
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Recovery:
    """What a step did to an error signal and how it recovered (units: the error's, s)."""

    step_time: float
    #: max |e| over the ``window`` before the step: the level the loop had reached
    before_max_abs: float
    #: max |e| from the step on, and its time after the step
    peak: float
    peak_time: float
    #: |e| <= band from this long after the step to the end; None: never (still outside)
    recovery_time: float | None
    band: float
    #: mean e and max |e| over the last ``window`` of the run: the steady-state error after
    final_mean: float
    final_max_abs: float

    def as_dict(self) -> dict[str, Any]:
        """Plain values (JSON, tables)."""
        return asdict(self)


def _check(t: np.ndarray, e: np.ndarray, step_time: float, band: float, window: float) -> None:
    if t.ndim != 1 or t.shape != e.shape or t.size < 2:
        raise ValueError("t and e must be 1-D arrays of the same length >= 2")
    if not np.all(np.diff(t) > 0.0):
        raise ValueError("t must increase")
    if not (t[0] < step_time <= t[-1]):
        raise ValueError(f"step_time {step_time!r} s is not inside the run ({t[0]}, {t[-1]}]")
    if not band > 0.0:
        raise ValueError(f"band must be > 0, got {band!r}")
    if not window > 0.0:
        raise ValueError(f"window must be > 0 s, got {window!r}")


def recovery(
    t: np.ndarray, e: np.ndarray, step_time: float, band: float, window: float
) -> Recovery:
    """The recovery of ``e`` (sampled at increasing ``t``, s) from a step at ``step_time``.

    Parameters
    ----------
    t, e
        Sample times in s and the error at each (NaN samples are skipped).
    step_time
        When the disturbance steps, in s; the first sample at or after it is the first "after".
    band
        Recovered means |e| <= band (> 0, the error's unit).
    window
        Length in s of the stretch before the step (``before_max_abs``) and at the end of the
        run (``final_mean``, ``final_max_abs``).

    Returns
    -------
    Recovery
        ``recovery_time`` is the time after the step of the first sample from which every later
        sample is within the band (0 when the step never takes e out of it), None when the
        last sample is outside.
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    _check(t, e, step_time, band, window)
    finite = np.isfinite(e)
    t, e = t[finite], e[finite]
    after = t >= step_time
    before = (t < step_time) & (t >= step_time - window)
    final = t >= t[-1] - window
    magnitude = np.abs(e)
    k0 = int(np.argmax(after))
    k_peak = k0 + int(np.argmax(magnitude[k0:]))
    outside = np.flatnonzero(after & (magnitude > band))
    if outside.size == 0:
        recovered: float | None = 0.0
    elif outside[-1] == t.size - 1:
        recovered = None
    else:
        recovered = float(t[outside[-1] + 1] - step_time)
    return Recovery(
        step_time=float(step_time),
        before_max_abs=float(magnitude[before].max()) if before.any() else float("nan"),
        peak=float(magnitude[k_peak]),
        peak_time=float(t[k_peak] - step_time),
        recovery_time=recovered,
        band=float(band),
        final_mean=float(e[final].mean()),
        final_max_abs=float(magnitude[final].max()),
    )


def angle_deviation(t: np.ndarray, speed_error: np.ndarray, step_time: float) -> np.ndarray:
    """The angle (rad) a speed loop has given up since ``step_time``: the running trapezoid
    integral of its speed error (rad/s, reference minus output), 0 before the step. Its last
    value is the angle the step cost for good (a PI loop does not win it back)."""
    t = np.asarray(t, dtype=float)
    e = np.nan_to_num(np.asarray(speed_error, dtype=float))
    out = np.zeros_like(t)
    k0 = int(np.searchsorted(t, step_time))
    if k0 < t.size:
        pieces = 0.5 * (e[k0 + 1 :] + e[k0:-1]) * np.diff(t[k0:])
        out[k0 + 1 :] = np.cumsum(pieces)
    return out
