"""Performance metrics of a recorded run, computed from its exported table (pure Python, no ROS).

A run is a ``dict[str, np.ndarray]`` of equal-length columns, one row per plant step, as made
by :func:`servo_sim.analysis.export.build_table` (``t``, ``theta``, ``omega``, ``voltage``, ...
in SI units), plus optionally its ``run.json`` dict. :func:`compute_metrics` returns plain
Python values (``float``, ``str`` or ``None``; NaN becomes ``None``) so the result can be
dumped to JSON as is.

Step metrics come from python-control's :func:`control.step_info` applied to the recorded response,
shifted so that the step starts at ``t = 0`` from ``y = 0``; see ``docs/analysis.md`` for the
definitions and units of every key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from motor_sim import nodes

MetricValue = float | str | None

#: Unit of each quantity that can be analysed.
QUANTITY_UNITS: Mapping[str, str] = {"theta": "rad", "omega": "rad/s"}

#: Error unit of a PID law by its ``feedback`` gain (the PID's e = r - y is in feedback units).
PID_ERROR_UNITS: Mapping[str, str] = {"tach_voltage": "V", "omega": "rad/s", "theta": "rad"}

#: RiseTimeLimits and SettlingTimeThreshold passed to control.step_info (its defaults).
RISE_TIME_LIMITS = (0.1, 0.9)
SETTLING_THRESHOLD = 0.02

#: Keys of :func:`compute_metrics`, with their units ("y" = the analysed quantity's unit, "e" =
#: the error's unit, both reported in ``output_unit`` and ``error_unit``).
METRIC_UNITS: Mapping[str, str] = {
    "quantity": "",
    "output_unit": "",
    "controller": "",
    "step_time": "s",
    "rise_time": "s",
    "settling_time": "s",
    "overshoot": "%",
    "undershoot": "%",
    "peak": "y",
    "peak_time": "s",
    "output_final": "y",
    "reference_final": "y",
    "steady_state_error": "y",
    "step_note": "",
    "error_source": "",
    "error_unit": "",
    "iae": "e s",
    "ise": "e^2 s",
    "itae": "e s^2",
    "max_abs_voltage": "V",
    "voltage_max": "V",
    "saturation_time": "s",
    "time_at_limit": "s",
    "time_at_law_limit": "s",
    "time_at_drive_limit": "s",
    "chattering": "V/s",
    "duration": "s",
    "inertia_estimate_final": "J",
    "inertia_true": "J",
    "inertia_error": "J",
    "inertia_error_relative": "",
}


def finite_column(table: Mapping[str, np.ndarray], name: str) -> np.ndarray | None:
    """``table[name]`` as float64 when present with at least one finite value, else None."""
    if name not in table:
        return None
    try:
        values = np.asarray(table[name], dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return values if np.isfinite(values).any() else None


def has_column(table: Mapping[str, np.ndarray], name: str) -> bool:
    """Whether ``table`` holds column ``name`` with at least one finite value."""
    return finite_column(table, name) is not None


def lookup(mapping: Any, *keys: str) -> Any:
    """``mapping[k1][k2]...`` or None when any level is missing or not a mapping."""
    for key in keys:
        if not isinstance(mapping, Mapping) or key not in mapping:
            return None
        mapping = mapping[key]
    return mapping


def finite_float(value: Any) -> float | None:
    """A finite Python float, or None for NaN, infinity, None and non-numbers."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def select_quantity(table: Mapping[str, np.ndarray], quantity: str | None = None) -> str:
    """The quantity to analyse: ``theta`` when a finite ``theta_ref`` exists (tracking), else
    ``omega`` (a speed loop with ``omega_ref``, or an open-loop run)."""
    if quantity is not None:
        if quantity not in QUANTITY_UNITS:
            raise ValueError(f"quantity: must be one of {sorted(QUANTITY_UNITS)}, got {quantity!r}")
        return quantity
    return "theta" if has_column(table, "theta_ref") else "omega"


def reference_of(table: Mapping[str, np.ndarray], quantity: str) -> np.ndarray | None:
    """The reference of ``quantity`` (``theta_ref`` or ``omega_ref``), None if absent."""
    return finite_column(table, f"{quantity}_ref")


def error_unit(run_info: Mapping[str, Any] | None, source: str, quantity: str) -> str | None:
    """Unit of the tracking error: the quantity's unit for ``reference - output``; for the
    recorded ``error`` column the law's (PID: its feedback channel; SMC, ARSMC: rad)."""
    if source != "error":
        return QUANTITY_UNITS[quantity]
    kind = str(lookup(run_info, "controller", "type") or "").lower()
    if kind == "pid":
        feedback = lookup(run_info, "controller", "gains", "feedback") or "tach_voltage"
        return PID_ERROR_UNITS.get(str(feedback))
    if kind in ("smc", "arsmc"):
        return "rad"
    return None


def tracking_error(
    table: Mapping[str, np.ndarray], quantity: str | None = None
) -> tuple[np.ndarray, str] | None:
    """(error array, source): the recorded ``error`` column, else ``reference - output`` of the
    analysed quantity; None when neither exists. Source is ``"error"`` or ``"reference - output"``.
    """
    error = finite_column(table, "error")
    if error is not None:
        return error, "error"
    quantity = select_quantity(table, quantity)
    reference = reference_of(table, quantity)
    if reference is None:
        return None
    return reference - np.asarray(table[quantity], dtype=np.float64), "reference - output"


def voltage_limit(run_info: Mapping[str, Any] | None) -> float | None:
    """The drive's ``voltage_max`` (V) when saturation is enabled, else None (no limit known)."""
    plant = lookup(run_info, "parameters", nodes.PLANT)
    if not isinstance(plant, Mapping):
        return None
    if not bool(plant.get("saturation_enabled", True)):
        return None
    return finite_float(plant.get("voltage_max"))


def law_limits(run_info: Mapping[str, Any] | None) -> tuple[float, float]:
    """The active law's own output clamp ``(u_min, u_max)`` from run.json (infinite if none)."""
    gains = lookup(run_info, "controller", "gains")
    if not isinstance(gains, Mapping):
        return -math.inf, math.inf
    low = finite_float(gains.get("u_min"))
    high = finite_float(gains.get("u_max"))
    return (-math.inf if low is None else low), (math.inf if high is None else high)


def true_inertia(run_info: Mapping[str, Any] | None) -> float | None:
    """The inertia an estimate should converge to: ``controller.true_inertia``, else the plant's
    ``model_values.inertia`` (the inertia model, where u is a torque); None when unknown."""
    value = finite_float(lookup(run_info, "controller", "true_inertia"))
    if value is None:
        value = finite_float(lookup(run_info, "model_values", "inertia"))
    return value


def _step_index(signal: np.ndarray | None) -> int:
    """Index of the first sample whose value differs from the first finite one (0 if none)."""
    if signal is None:
        return 0
    finite = np.flatnonzero(np.isfinite(signal))
    first = signal[finite[0]]
    changed = finite[signal[finite] != first]
    return int(changed[0]) if changed.size else 0


def _integrals(t: np.ndarray, e: np.ndarray) -> dict[str, float | None]:
    """IAE, ISE, ITAE by the trapezoid rule over the rows where t and e are finite."""
    keep = np.isfinite(t) & np.isfinite(e)
    if keep.sum() < 2:
        return {"iae": None, "ise": None, "itae": None}
    t, e = t[keep], e[keep]
    return {
        "iae": float(np.trapezoid(np.abs(e), t)),
        "ise": float(np.trapezoid(e**2, t)),
        "itae": float(np.trapezoid((t - t[0]) * np.abs(e), t)),
    }


def _step_metrics(
    t: np.ndarray,
    y: np.ndarray,
    k: int,
    target: float | None,
    use_output_final: bool,
) -> dict[str, MetricValue]:
    """control.step_info on ``y[k:] - y[k]`` against ``t[k:] - t[k]``."""
    out: dict[str, MetricValue] = dict.fromkeys(
        ("rise_time", "settling_time", "overshoot", "undershoot", "peak", "peak_time")
    )
    keep = np.isfinite(y[k:]) & np.isfinite(t[k:])
    T = t[k:][keep] - t[k]
    y0 = y[k] if np.isfinite(y[k]) else y[k:][keep][0]
    shifted = y[k:][keep] - y0
    if T.size < 2:
        out["step_note"] = "fewer than two samples after the step"
        return out
    yfinal = float(shifted[-1]) if use_output_final or target is None else target - y0
    scale = max(np.max(np.abs(shifted)), abs(yfinal), 1e-300)
    if abs(yfinal) <= 1e-9 * scale:  # step_info treats yfinal = 0 as "use the last sample"
        out["step_note"] = "no step: the final value equals the initial one"
        return out
    if not np.any(np.sign(yfinal) * (shifted - RISE_TIME_LIMITS[1] * yfinal) >= 0):
        out["step_note"] = (
            f"the output never reaches {RISE_TIME_LIMITS[1]:.0%} of the step; "
            "no rise, settling or overshoot"
        )
        return out
    import control  # here: 1-2 s of imports (scipy.signal, matplotlib) only step metrics need

    info = control.step_info(
        shifted,
        T,
        yfinal=yfinal,
        SettlingTimeThreshold=SETTLING_THRESHOLD,
        RiseTimeLimits=RISE_TIME_LIMITS,
    )
    peak_index = int(np.searchsorted(T, info["PeakTime"]))
    out.update(
        rise_time=finite_float(info["RiseTime"]),
        settling_time=finite_float(info["SettlingTime"]),
        overshoot=finite_float(info["Overshoot"]),
        undershoot=finite_float(info["Undershoot"]),
        peak=finite_float(shifted[peak_index] + y0),
        peak_time=finite_float(info["PeakTime"]),
    )
    if out["settling_time"] is None:
        out["step_note"] = f"not settled within {SETTLING_THRESHOLD:.0%} by the end of the run"
    return out


def _is_step(signal: np.ndarray, k: int) -> bool:
    """Whether ``signal`` is constant (over its finite samples) from index ``k`` on."""
    tail = signal[k:][np.isfinite(signal[k:])]
    return tail.size > 0 and bool(np.all(tail == tail[0]))


def compute_metrics(
    table: Mapping[str, np.ndarray],
    run_info: Mapping[str, Any] | None = None,
    quantity: str | None = None,
    *,
    settle_to: str = "reference",
) -> dict[str, MetricValue]:
    """Step, error, effort and adaptation metrics of one run (units: ``METRIC_UNITS``).

    Parameters
    ----------
    table
        Column name -> array, one row per plant step
        (``servo_sim.analysis.export.build_table``); needs ``t`` and the analysed quantity;
        everything else is optional.
    run_info
        The run's ``run.json`` dict (``parameters.motor_sim.voltage_max`` /
        ``saturation_enabled``, ``controller.type/gains/true_inertia``, ``model_values``).
    quantity
        ``"theta"`` or ``"omega"``; default: ``theta`` if ``theta_ref`` exists, else ``omega``.
    settle_to
        ``"reference"`` (default): step_info's ``yfinal`` is the reference's final value, so
        overshoot and settling are measured against the set-point (a loop with a steady-state
        error above 2 % never settles). ``"output"``: the output's own final value (the
        classical step-response characteristics). Open-loop runs always use the output.

    Returns
    -------
    dict
        Plain floats, strings or None (NaN and missing -> None); see ``docs/analysis.md``.
    """
    if settle_to not in ("reference", "output"):
        raise ValueError(f"settle_to: must be 'reference' or 'output', got {settle_to!r}")
    if "t" not in table:
        raise ValueError("table: needs a 't' column")
    quantity = select_quantity(table, quantity)
    if quantity not in table:
        raise ValueError(f"table: needs a {quantity!r} column")
    t = np.asarray(table["t"], dtype=np.float64)
    y = np.asarray(table[quantity], dtype=np.float64)
    reference = reference_of(table, quantity)

    metrics: dict[str, MetricValue] = {
        "quantity": quantity,
        "output_unit": QUANTITY_UNITS[quantity],
        "controller": _controller_name(table, run_info),
    }

    # Step: the reference's first change, or (open loop) the input voltage's.
    trigger = reference
    if trigger is None:
        trigger = finite_column(table, "voltage_command")
        if trigger is None:
            trigger = finite_column(table, "voltage")
    k = _step_index(trigger)
    metrics["step_time"] = finite_float(t[k])
    finite_y = y[np.isfinite(y)]
    metrics["output_final"] = finite_float(finite_y[-1]) if finite_y.size else None
    ref_final = None
    if reference is not None:
        ref_final = finite_float(reference[np.isfinite(reference)][-1])
    metrics["reference_final"] = ref_final
    metrics["steady_state_error"] = (
        ref_final - metrics["output_final"]
        if ref_final is not None and metrics["output_final"] is not None
        else None
    )
    metrics["step_note"] = None
    if trigger is not None and not _is_step(trigger, k):
        metrics.update(
            dict.fromkeys(
                ("rise_time", "settling_time", "overshoot", "undershoot", "peak", "peak_time")
            )
        )
        what = "reference" if reference is not None else "input voltage"
        metrics["step_note"] = f"the {what} is not a step; no step metrics"
    else:
        metrics.update(
            _step_metrics(t, y, k, ref_final, settle_to == "output" or reference is None)
        )

    # Tracking error integrals.
    found = tracking_error(table, quantity)
    if found is None:
        metrics.update(error_source=None, error_unit=None, iae=None, ise=None, itae=None)
    else:
        error, source = found
        metrics["error_source"] = source
        metrics["error_unit"] = error_unit(run_info, source, quantity)
        metrics.update(_integrals(t, error))

    metrics.update(_effort_metrics(table, t, voltage_limit(run_info)))
    metrics.update(_limit_metrics(table, t, voltage_limit(run_info), law_limits(run_info)))
    metrics.update(_inertia_metrics(table, run_info))
    return metrics


def _controller_name(
    table: Mapping[str, np.ndarray], run_info: Mapping[str, Any] | None
) -> str | None:
    kind = lookup(run_info, "controller", "type")
    if kind is not None:
        return str(kind)
    if "controller" in table and len(table["controller"]):
        names = [str(n) for n in np.asarray(table["controller"]) if str(n) not in ("", "nan")]
        if names:
            return " -> ".join(dict.fromkeys(names))  # order of activation (hot swaps)
    return None


def _effort_metrics(
    table: Mapping[str, np.ndarray], t: np.ndarray, vmax: float | None
) -> dict[str, MetricValue]:
    """max |u|, time in saturation and chattering (total variation of u per second)."""
    out: dict[str, MetricValue] = {
        "max_abs_voltage": None,
        "voltage_max": vmax,
        "saturation_time": None,
        "chattering": None,
        "duration": None,
    }
    finite_t = t[np.isfinite(t)]
    if finite_t.size >= 2:
        out["duration"] = float(finite_t[-1] - finite_t[0])
    u = finite_column(table, "voltage")
    command = finite_column(table, "voltage_command")
    if u is not None:
        keep = np.isfinite(u) & np.isfinite(t)
        out["max_abs_voltage"] = float(np.max(np.abs(u[keep])))
        if keep.sum() >= 2:
            duration = t[keep][-1] - t[keep][0]
            variation = float(np.sum(np.abs(np.diff(u[keep]))))
            out["chattering"] = variation / duration if duration > 0 else None
    if command is not None or u is not None:
        saturated = np.zeros(len(t), dtype=bool)
        if command is not None and vmax is not None:
            saturated |= np.abs(np.nan_to_num(command)) > vmax
        if command is not None and u is not None:
            both = np.isfinite(command) & np.isfinite(u)
            gap = np.abs(u - command) > 1e-12 * np.maximum(1.0, np.abs(command))
            saturated |= both & gap
        # Each sample's command holds until the next step (zero-order hold).
        dt = np.diff(t)
        held = saturated[:-1] & np.isfinite(dt)
        out["saturation_time"] = float(np.sum(dt[held]))
    return out


def _held_time(t: np.ndarray, flags: np.ndarray) -> float:
    """Total time of the flagged samples, each holding until the next one (zero-order hold)."""
    dt = np.diff(t)
    held = flags[:-1] & np.isfinite(dt)
    return float(np.sum(dt[held]))


def _limit_metrics(
    table: Mapping[str, np.ndarray],
    t: np.ndarray,
    vmax: float | None,
    law: tuple[float, float],
) -> dict[str, MetricValue]:
    """Time at a limit, whoever clamps: the law's own u_min/u_max or the drive's voltage_max.

    A law that clamps its command to the drive's limit hides the limit from the drive
    (``saturation_time`` stays 0), so the law clamp is counted from the command itself: the
    recorded ``command_unsaturated`` when published, else a command sitting exactly on
    ``u_min``/``u_max`` (the clamp returns the limit itself).
    """
    out: dict[str, MetricValue] = dict.fromkeys(
        ("time_at_limit", "time_at_law_limit", "time_at_drive_limit")
    )
    command = finite_column(table, "voltage_command")
    u = finite_column(table, "voltage")
    if command is None and u is None:
        return out
    law_clamped = np.zeros(len(t), dtype=bool)
    if command is not None:
        unsat = finite_column(table, "command_unsaturated")
        if unsat is not None:
            gap = np.abs(unsat - command) > 1e-12 * np.maximum(1.0, np.abs(command))
            law_clamped |= np.isfinite(unsat) & np.isfinite(command) & gap
        low, high = law
        law_clamped |= (math.isfinite(low) & (command == low)) | (
            math.isfinite(high) & (command == high)
        )
    drive_clamped = np.zeros(len(t), dtype=bool)
    if vmax is not None:
        if command is not None:
            drive_clamped |= np.abs(np.nan_to_num(command)) > vmax
        if u is not None:
            drive_clamped |= np.abs(np.nan_to_num(u)) >= vmax * (1.0 - 1e-12)
    if command is not None and u is not None:
        both = np.isfinite(command) & np.isfinite(u)
        drive_clamped |= both & (np.abs(u - command) > 1e-12 * np.maximum(1.0, np.abs(command)))
    out["time_at_law_limit"] = _held_time(t, law_clamped)
    out["time_at_drive_limit"] = _held_time(t, drive_clamped)
    out["time_at_limit"] = _held_time(t, law_clamped | drive_clamped)
    return out


def _inertia_metrics(
    table: Mapping[str, np.ndarray], run_info: Mapping[str, Any] | None
) -> dict[str, MetricValue]:
    """Final Ĵ and its error against the true inertia (when both are known)."""
    estimate = finite_column(table, "inertia_estimate")
    final = None if estimate is None else float(estimate[np.isfinite(estimate)][-1])
    return inertia_metrics(final, run_info)


def inertia_metrics(
    final: float | None, run_info: Mapping[str, Any] | None
) -> dict[str, MetricValue]:
    """The inertia metrics of a final estimate ``final`` (None: no estimate, all None)."""
    out: dict[str, MetricValue] = dict.fromkeys(
        ("inertia_estimate_final", "inertia_true", "inertia_error", "inertia_error_relative")
    )
    if final is None:
        return out
    true = true_inertia(run_info)
    out["inertia_estimate_final"] = final
    out["inertia_true"] = true
    if true is not None:
        out["inertia_error"] = final - true
        out["inertia_error_relative"] = (final - true) / true if true != 0 else None
    return out


# Columns of format_table: (metric key, header); units in the headers.
_TABLE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("quantity", "y"),
    ("rise_time", "rise [s]"),
    ("settling_time", "settle 2% [s]"),
    ("overshoot", "overshoot [%]"),
    ("peak", "peak [y]"),
    ("steady_state_error", "ss error [y]"),
    ("iae", "IAE [e s]"),
    ("ise", "ISE [e² s]"),
    ("itae", "ITAE [e s²]"),
    ("max_abs_voltage", "max|u| [V]"),
    ("saturation_time", "sat [s]"),
    ("time_at_limit", "at limit [s]"),
    ("chattering", "TV(u)/T [V/s]"),
    ("inertia_estimate_final", "Ĵ final"),
    ("inertia_error", "Ĵ - J"),
    ("inertia_error_relative", "(Ĵ-J)/J [%]"),
)


def _cell(key: str, value: MetricValue) -> str:
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    if key == "inertia_error_relative":
        value *= 100.0
    return f"{value:.4g}"


def format_table(metrics_by_run: Mapping[str, Mapping[str, MetricValue]]) -> str:
    """An aligned text table, one row per run, columns with units in their headers.

    ``y`` is the analysed quantity (its unit is ``rad`` for theta, ``rad/s`` for omega; the
    ``y`` column names it with its unit), ``e`` the error's unit (``error_unit``). Columns that
    are None for every run are left out.
    """
    columns = [
        (key, header)
        for key, header in _TABLE_COLUMNS
        if any(m.get(key) is not None for m in metrics_by_run.values())
    ]
    rows = [["run", *(header for _, header in columns)]]
    for name, m in metrics_by_run.items():
        cells = [str(name)]
        for key, _ in columns:
            if key == "quantity" and m.get(key) is not None:
                cells.append(f"{m[key]} [{m.get('output_unit') or '?'}]")
            else:
                cells.append(_cell(key, m.get(key)))
        rows.append(cells)
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = []
    for index, row in enumerate(rows):
        first = row[0].ljust(widths[0])
        rest = [cell.rjust(width) for cell, width in zip(row[1:], widths[1:], strict=True)]
        lines.append("  ".join([first, *rest]).rstrip())
        if index == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)
