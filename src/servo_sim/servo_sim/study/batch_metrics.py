"""``servo-sim metrics`` of every set of a batch at once, as :func:`compute_metrics` of each.

:func:`servo_sim.study.sets.set_metrics` builds a set's table and runs ``compute_metrics`` on
it: ~0.7 ms a set. Here the same quantities come from ``(N, steps)`` arrays with the same
operations per row: each row is made contiguous first, so numpy sums it pairwise exactly as it
sums the set's own column, and sums over a selection of samples are taken per row over the
same selection. The sets this does not cover take ``set_metrics``: a set with a non-finite
sample in a signal the metrics read, and every set when the reference is a step
(``control.step_info`` per set). ``tests/test_study_fast.py`` compares both bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from controllers.registry import default_signals
from servo_sim.analysis import metrics as m
from servo_sim.sim.batch import BatchTrace
from servo_sim.study.sets import EXPORTED_SIGNALS

STEP_KEYS = ("rise_time", "settling_time", "overshoot", "undershoot", "peak", "peak_time")


def _held(dt: np.ndarray, total: float, flags: np.ndarray) -> list[float]:
    """``_held_time`` per row: ``float(np.sum(dt[flags[:-1] & isfinite(dt)]))``."""
    held = flags[:, :-1] & np.isfinite(dt)
    out = []
    for row in held:
        if not row.any():
            out.append(0.0)
        elif row.all():
            out.append(total)
        else:
            out.append(float(np.sum(dt[row])))
    return out


def _rows(a: np.ndarray, index: Sequence[int]) -> np.ndarray:
    """Rows ``index`` of a batch array, C-contiguous (each row summed as a 1-D column is)."""
    return np.ascontiguousarray(a[index])


def batch_metrics(
    batch: BatchTrace,
    kind: str,
    run_infos: Sequence[Mapping[str, Any]],
    per_set: Callable[[int], dict[str, Any]],
) -> list[dict[str, Any]]:
    """The metrics of every set of ``batch`` (``run_infos[i]``: set i's run.json parts;
    ``per_set(i)``: ``set_metrics`` of set i, for the sets not computed here)."""
    n_sets = batch.size
    t = batch.stamp_ns / 1e9
    refs = {f"{q}_ref": batch.reference[q] for q in ("theta", "omega", "accel")}
    quantity = m.select_quantity(refs)
    reference = m.reference_of(refs, quantity)
    if reference is None or len(t) < 3:
        return [per_set(i) for i in range(n_sets)]
    k = m._step_index(reference)
    if m._is_step(reference, k):
        return [per_set(i) for i in range(n_sets)]
    names = {s: n for s, n in default_signals(kind).items() if n in EXPORTED_SIGNALS}
    y_all = batch.plant[quantity]
    command_all = batch.command
    volts_all = batch.plant["voltage"]
    regular = np.isfinite(y_all).all(axis=1) & np.isfinite(command_all).all(axis=1)
    regular &= np.isfinite(volts_all[:, 1:]).all(axis=1)
    for s in names:
        regular &= np.isfinite(batch.signals[s]).all(axis=1)
    fast = [int(i) for i in np.flatnonzero(regular)]
    out: list[dict[str, Any] | None] = [None] * n_sets
    for i in np.flatnonzero(~regular):
        out[int(i)] = per_set(int(i))
    if not fast:
        return out  # type: ignore[return-value]
    by_name = {n: s for s, n in names.items()}
    y = _rows(y_all, fast)
    command = _rows(command_all, fast)
    u_kept = _rows(volts_all[:, 1:], fast)  # the table's voltage column without its last NaN
    u = np.concatenate([u_kept, np.full((len(fast), 1), np.nan)], axis=1)
    if "error" in by_name:
        error, source = _rows(batch.signals[by_name["error"]], fast), "error"
    else:
        error, source = reference - y, "reference - output"
    infos = [run_infos[i] for i in fast]
    ref_final = m.finite_float(reference[np.isfinite(reference)][-1])
    output_final = y[:, -1]
    # The trapezoid rule of _integrals over each row (every sample finite).
    abs_e = np.abs(error)
    iae = np.trapezoid(abs_e, t, axis=1)
    ise = np.trapezoid(error**2, t, axis=1)
    itae = np.trapezoid((t - t[0]) * abs_e, t, axis=1)
    vmax = [m.voltage_limit(info) for info in infos]
    vmax_a = np.array([math.nan if v is None else v for v in vmax])[:, None]
    duration_u = t[-2] - t[0]
    max_abs_u = np.max(np.abs(u_kept), axis=1)
    variation = np.sum(np.abs(np.diff(u_kept, axis=1)), axis=1)
    dt = np.diff(t)
    total = float(np.sum(dt[np.isfinite(dt)]))
    both = np.isfinite(command) & np.isfinite(u)
    gap = np.abs(u - command) > 1e-12 * np.maximum(1.0, np.abs(command))
    over = np.abs(np.nan_to_num(command)) > vmax_a
    saturated = over | (both & gap)
    limits = np.array([m.law_limits(info) for info in infos])
    low, high = limits[:, :1], limits[:, 1:]
    law = (np.isfinite(low) & (command == low)) | (np.isfinite(high) & (command == high))
    drive = over | (np.abs(np.nan_to_num(u)) >= vmax_a * (1.0 - 1e-12)) | (both & gap)
    times = {
        "saturation_time": _held(dt, total, saturated),
        "time_at_law_limit": _held(dt, total, law),
        "time_at_drive_limit": _held(dt, total, drive),
        "time_at_limit": _held(dt, total, law | drive),
    }
    estimate = (
        _rows(batch.signals[by_name["inertia_estimate"]], fast)[:, -1]
        if "inertia_estimate" in by_name
        else None
    )
    common: dict[str, Any] = {
        "quantity": quantity,
        "output_unit": m.QUANTITY_UNITS[quantity],
        "step_time": m.finite_float(t[k]),
        "reference_final": ref_final,
        "step_note": "the reference is not a step; no step metrics",
        "error_source": source,
        "duration": float(t[-1] - t[0]),
        **dict.fromkeys(STEP_KEYS),
    }
    lists = {
        "output_final": output_final.tolist(), "iae": iae.tolist(), "ise": ise.tolist(),
        "itae": itae.tolist(), "max_abs_voltage": max_abs_u.tolist(),
        "variation": variation.tolist(),
    }  # fmt: skip
    node = {"controller": np.array([batch.node], dtype=object)}
    for b, i in enumerate(fast):
        info = infos[b]
        row = dict(common)
        row["controller"] = m._controller_name(node, info)
        final = lists["output_final"][b]
        row["output_final"] = final
        row["steady_state_error"] = ref_final - final if ref_final is not None else None
        row["error_unit"] = m.error_unit(info, source, quantity)
        for key in ("iae", "ise", "itae", "max_abs_voltage"):
            row[key] = lists[key][b]
        row["voltage_max"] = vmax[b]
        row["chattering"] = lists["variation"][b] / duration_u if duration_u > 0 else None
        for key, values in times.items():
            row[key] = values[b]
        row.update(m.inertia_metrics(None if estimate is None else float(estimate[b]), info))
        out[i] = row
    return out  # type: ignore[return-value]


__all__ = ["batch_metrics"]
