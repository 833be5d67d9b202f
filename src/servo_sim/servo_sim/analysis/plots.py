"""Figures of recorded runs (matplotlib, Agg canvas; no pyplot global state, no ROS).

Every plot function takes ``runs``, a list of ``(label, table, run_info)``: the legend label, the
exported table (``servo_sim.analysis.export.build_table``: column -> array, SI units) and the
``run.json`` dict (may be empty). It writes one PNG and returns a :class:`PlotResult` whose
``axes_data`` holds the arrays of each line, per axis, so tests can check what was drawn and not
only that a file exists (a long line is handed to matplotlib as its :func:`envelope`). Runs
lacking a column are left out of that line; a function whose columns no run has raises
:class:`PlotError`, and :func:`plot_all` skips it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from motor_sim import nodes
from servo_sim.analysis import metrics
from servo_sim.errors import ServoSimError
from servo_sim.results.outputs import check_output_dir

Run = tuple[str, Mapping[str, np.ndarray], Mapping[str, Any]]

DPI = 120
PANEL_SIZE = (8.0, 4.5)  # inches per panel
EVENT_STYLE = {"color": "0.35", "linestyle": ":", "linewidth": 1.0}
LIMIT_STYLE = {"color": "tab:red", "linestyle": "--", "linewidth": 1.0}
#: A time line longer than twice this is drawn as its min-max envelope over this many buckets,
#: each narrower than a pixel of the 960-pixel panel: the same picture from ~8k points instead of
#: 100k (the 10 kHz runs), which matplotlib's legend placement otherwise scans point by point.
ENVELOPE_BUCKETS = 4000


class PlotError(ServoSimError, ValueError):
    """The runs hold none of the columns a plot needs."""


@dataclass(frozen=True)
class Line:
    """One drawn line: its data exactly as plotted and its legend text."""

    x: np.ndarray
    y: np.ndarray
    label: str


@dataclass
class PlotResult:
    """What a plot function drew.

    Attributes
    ----------
    path
        The PNG written.
    axes_data
        Axis key (e.g. ``"theta"``) -> line key -> :class:`Line`. Line keys are
        ``"<run label>/<column>"`` (``"k_i = 2/theta_ref"``); fixed lines have their own keys
        (``"origin"``).
    hlines
        Axis key -> [(y, label)] horizontal lines (saturation limits, true J, bounds, zero).
    vlines
        Axis key -> [(t, label)] vertical event markers.
    """

    path: Path
    axes_data: dict[str, dict[str, Line]] = field(default_factory=dict)
    hlines: dict[str, list[tuple[float, str]]] = field(default_factory=dict)
    vlines: dict[str, list[tuple[float, str]]] = field(default_factory=dict)


# Readable symbols for parameter names in legends.
SYMBOLS: Mapping[str, str] = {
    "kp": "k_p",
    "ki": "k_i",
    "kd": "k_d",
    "k_s": "k_s",
    "k": "k",
    "c": "c",
    "gamma": "γ",
    "inertia": "J",
    "inertia_min": "J_min",
    "inertia_max": "J_max",
    "inertia_estimate_initial": "Ĵ(0)",
    "true_inertia": "J",
    "boundary_layer": "sw",
    "boundary_width": "φ",
    "derivative_time_constant": "T_f",
    "derivative_on": "D on",
    "tracking_time_constant": "T_t",
    "antiwindup": "anti-windup",
    "feedback": "feedback",
    "u_min": "u_min",
    "u_max": "u_max",
    "voltage_max": "V_max",
    "saturation_enabled": "saturation",
    "armature_resistance": "R",
    "armature_inductance": "L",
    "torque_constant": "k_t",
    "rotor_inertia": "J_m",
    "rotor_viscous_friction": "B_m",
    "gear_ratio": "n",
    "gear_efficiency": "η",
    "load_inertia": "J_L",
    "load_viscous_friction": "B_L",
    "load_coulomb_friction": "F_L",
    "viscous_friction": "b",
    "coulomb_friction": "F_c",
    "tach_constant": "k_tach",
    "initial_position": "θ(0)",
    "initial_velocity": "ω(0)",
    "initial_current": "i(0)",
    "period": "Δt",
    "model_file": "model",
    "plant_equations": "equations",
}

# Parameters that differ between runs without being what the runs compare.
_IGNORED_KEYS = frozenset(
    {
        "output",
        "topics",
        "wait_for",
        "wait_for_subscribers",
        "wait_for_state_subscribers",
        "use_sim_time",
        "command_source",
        "command_sources",
    }
)
_IGNORED_NODES = frozenset({nodes.RECORDER})


# ----------------------------------------------------------------------------- legend labels


def _flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    """Nested mappings -> {"a.b.c": leaf}."""
    if not isinstance(value, Mapping):
        return {prefix: value} if prefix else {}
    flat: dict[str, Any] = {}
    for key, item in value.items():
        flat.update(_flatten(item, f"{prefix}.{key}" if prefix else str(key)))
    return flat


def _format_value(name: str, value: Any) -> str:
    if value is None:
        return "-"
    if name == "model_file":
        return Path(str(value)).stem
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, float):
        return f"{value:g}"
    text = str(value)
    return text if len(text) <= 30 else text[:29] + "…"


def _comparable(info: Mapping[str, Any]) -> dict[str, Any]:
    """The flattened settings a legend may contrast: controller gains, then node parameters."""
    flat: dict[str, Any] = {}
    controller = info.get("controller")
    if isinstance(controller, Mapping):
        flat.update(_flatten(controller.get("gains", {}), "gains"))
        if "true_inertia" in controller:
            flat["controller.true_inertia"] = controller["true_inertia"]
    parameters = info.get("parameters")
    if isinstance(parameters, Mapping):
        for node, values in parameters.items():
            if node in _IGNORED_NODES:
                continue
            for key, value in _flatten(values, f"parameters.{node}").items():
                if key.rsplit(".", 1)[-1] not in _IGNORED_KEYS:
                    flat[key] = value
    return flat


def legend_labels(runs_info: Sequence[Mapping[str, Any]]) -> list[str]:
    """Legend labels built from what differs between the runs.

    Controller types when they differ (``"pid"``, ``"arsmc"``); otherwise every gain or node
    parameter whose value differs, as ``symbol = value`` with readable symbols (``ki`` ->
    ``k_i``, ``gamma`` -> ``γ``, ``inertia`` -> ``J``; see ``SYMBOLS``), joined by ``", "``; when
    nothing differs (or a single run), the experiment names, and ``run 1``, ``run 2``... last.
    """
    infos = [info or {} for info in runs_info]
    if not infos:
        return []
    names = [str(metrics.lookup(i, "experiment", "name") or "") for i in infos]
    fallback = [name or f"run {n + 1}" for n, name in enumerate(names)]
    if len(set(fallback)) != len(fallback):
        fallback = [f"{name} ({n + 1})" for n, name in enumerate(fallback)]
    if len(infos) == 1:
        return fallback
    kinds = [metrics.lookup(i, "controller", "type") for i in infos]
    if len(set(map(str, kinds))) > 1:
        labels = [str(kind) if kind is not None else fallback[n] for n, kind in enumerate(kinds)]
        if len(set(labels)) == len(labels):
            return labels
    flats = [_comparable(info) for info in infos]
    keys = list(dict.fromkeys(key for flat in flats for key in flat))
    differing = [k for k in keys if len({repr(flat.get(k)) for flat in flats}) > 1]
    labels = []
    for flat in flats:
        parts: list[str] = []
        for key in differing:
            name = key.rsplit(".", 1)[-1]
            part = f"{SYMBOLS.get(name, name)} = {_format_value(name, flat.get(key))}"
            if part not in parts:  # the same gain as controller gain and node parameter
                parts.append(part)
        labels.append(", ".join(parts))
    if not differing or len(set(labels)) != len(labels):
        return fallback
    return labels


# ----------------------------------------------------------------------------- helpers


def _column(table: Mapping[str, np.ndarray], name: str) -> np.ndarray | None:
    return metrics.finite_column(table, name)


def _any_has(runs: Sequence[Run], *names: str) -> bool:
    return any(metrics.has_column(table, name) for _, table, _ in runs for name in names)


def _new_figure(panels: int, sharex: bool = True) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(PANEL_SIZE[0], PANEL_SIZE[1] * panels), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(panels, 1, sharex=sharex, squeeze=False)[:, 0]
    return fig, list(axes)


def _color(index: int) -> str:
    return f"C{index % 10}"


def envelope(
    x: np.ndarray, y: np.ndarray, buckets: int = ENVELOPE_BUCKETS
) -> tuple[np.ndarray, np.ndarray]:
    """``(x, y)`` cut to the first and last points and each bucket's minimum and maximum, in
    order, when longer than ``2 * buckets`` with ``x`` increasing and ``y`` finite (a NaN gap
    or a phase portrait is drawn whole)."""
    n = len(y)
    if n <= 2 * buckets or not np.isfinite(y).all() or not (np.diff(x) > 0).all():
        return x, y
    size = n // buckets
    whole = y[: size * buckets].reshape(buckets, size)
    start = np.arange(buckets) * size
    keep = np.concatenate(
        (
            [0],
            start + whole.argmin(axis=1),
            start + whole.argmax(axis=1),
            np.arange(size * buckets, n),
            [n - 1],
        )
    )
    keep = np.unique(keep)
    return x[keep], y[keep]


def _plot(
    result: PlotResult,
    ax: Axes,
    axis: str,
    key: str,
    x: np.ndarray,
    y: np.ndarray,
    label: str,
    **style: Any,
) -> None:
    ax.plot(*envelope(x, y), label=label, **style)
    result.axes_data.setdefault(axis, {})[key] = Line(x, y, label)


def _hline(result: PlotResult, ax: Axes, axis: str, y: float, label: str, **style: Any) -> None:
    """Draw a horizontal line once per (y, label) on the axis, with one legend entry per label."""
    drawn = result.hlines.setdefault(axis, [])
    if (float(y), label) in drawn:
        return
    shown = label not in {text for _, text in drawn}
    ax.axhline(y, label=label if shown else "_nolegend_", **style)
    drawn.append((float(y), label))


def _events(runs: Sequence[Run]) -> list[tuple[float, str]]:
    """Distinct (t, label) of the events of all runs, in time order."""
    found: dict[tuple[float, str], None] = {}
    for _, _, info in runs:
        for event in (info or {}).get("events") or []:
            t = metrics.finite_float(event.get("t"))
            if t is None:
                continue
            label = str(event.get("label") or event.get("kind") or "")
            found[(t, label)] = None
    return sorted(found)


def _mark_events(
    result: PlotResult, runs: Sequence[Run], axes: Mapping[str, Axes], text_on: str
) -> None:
    """Dotted vertical lines at every event on each time axis; the label on axis ``text_on``."""
    events = _events(runs)
    for axis, ax in axes.items():
        for t, label in events:
            ax.axvline(t, **EVENT_STYLE)
            result.vlines.setdefault(axis, []).append((t, label))
            if axis == text_on and label:
                ax.text(
                    t,
                    0.98,
                    f" {label}",
                    transform=ax.get_xaxis_transform(),
                    rotation=90,
                    va="top",
                    ha="right",
                    fontsize=8,
                    color="0.25",
                )


def _finish(ax: Axes, title: str, ylabel: str, xlabel: str | None = "t [s]") -> None:
    ax.set_title(title)
    ax.set_ylabel(ylabel)
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.grid(True, alpha=0.4)
    handles, _ = ax.get_legend_handles_labels()
    if handles:
        ax.legend(loc="best", fontsize=8, framealpha=0.85)


def _save(fig: Figure, result: PlotResult) -> PlotResult:
    result.path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(result.path, dpi=DPI)
    return result


def _saturation_limits(runs: Sequence[Run]) -> list[float]:
    return sorted({v for _, _, info in runs if (v := metrics.voltage_limit(info)) is not None})


def _t(table: Mapping[str, np.ndarray]) -> np.ndarray:
    return np.asarray(table["t"], dtype=np.float64)


def _suffix(label: str, many: bool, text: str) -> str:
    """Legend text: ``text`` alone for one run, ``"label: text"`` for several."""
    return f"{label}: {text}" if many else text


# ----------------------------------------------------------------------------- plots


def plot_time_response(runs: Sequence[Run], path: str | Path) -> PlotResult:
    """θ and ω against t, each with its reference (dashed, same colour), one panel each."""
    quantities = [
        (name, sym, unit)
        for name, sym, unit in (("theta", "θ", "rad"), ("omega", "ω", "rad/s"))
        if _any_has(runs, name)
    ]
    if not quantities:
        raise PlotError("time response: no run has theta or omega")
    result = PlotResult(Path(path))
    fig, axes = _new_figure(len(quantities))
    many = len(runs) > 1
    for ax, (name, sym, unit) in zip(axes, quantities, strict=True):
        for index, (label, table, _) in enumerate(runs):
            t = _t(table)
            y = _column(table, name)
            if y is not None:
                _plot(
                    result,
                    ax,
                    name,
                    f"{label}/{name}",
                    t,
                    y,
                    _suffix(label, many, sym),
                    color=_color(index),
                    linewidth=1.4,
                )
            ref = _column(table, f"{name}_ref")
            if ref is not None:
                _plot(
                    result,
                    ax,
                    name,
                    f"{label}/{name}_ref",
                    t,
                    ref,
                    _suffix(label, many, f"{sym}_d"),
                    color=_color(index),
                    linestyle="--",
                    linewidth=1.1,
                )
        last = ax is axes[-1]
        _finish(
            ax,
            f"{'Position' if name == 'theta' else 'Speed'} {sym}",
            f"{sym} [{unit}]",
            "t [s]" if last else None,
        )
    _mark_events(
        result, runs, {q[0]: ax for q, ax in zip(quantities, axes, strict=True)}, quantities[0][0]
    )
    return _save(fig, result)


def plot_control(runs: Sequence[Run], path: str | Path) -> PlotResult:
    """Applied voltage u, the command where it differs (saturation), ±V_max when saturation is
    on; a second panel with the ARSMC parts u_a, u_s1, u_s2 when recorded."""
    if not _any_has(runs, "voltage", "voltage_command"):
        raise PlotError("control: no run has voltage or voltage_command")
    parts = [p for p in ("u_a", "u_s1", "u_s2") if _any_has(runs, p)]
    result = PlotResult(Path(path))
    fig, axes = _new_figure(2 if parts else 1)
    many = len(runs) > 1
    ax = axes[0]
    for index, (label, table, _) in enumerate(runs):
        t = _t(table)
        u = _column(table, "voltage")
        command = _column(table, "voltage_command")
        if u is not None:
            _plot(
                result,
                ax,
                "u",
                f"{label}/voltage",
                t,
                u,
                _suffix(label, many, "u (applied)"),
                color=_color(index),
                linewidth=1.2,
            )
        if command is not None and (u is None or not np.array_equal(u, command, equal_nan=True)):
            _plot(
                result,
                ax,
                "u",
                f"{label}/voltage_command",
                t,
                command,
                _suffix(label, many, "u command"),
                color=_color(index),
                linestyle="--",
                linewidth=1.0,
                alpha=0.8,
            )
    for limit in _saturation_limits(runs):
        _hline(result, ax, "u", limit, "±V_max", **LIMIT_STYLE)
        _hline(result, ax, "u", -limit, "±V_max", **LIMIT_STYLE)
    _finish(ax, "Control signal u", "u [V]", None if parts else "t [s]")
    axes_by_key = {"u": ax}
    if parts:
        ax = axes[1]
        styles = {"u_a": "-", "u_s1": "--", "u_s2": ":"}
        names = {"u_a": "u_a = Ĵ w", "u_s1": "u_s1 = -k_s s", "u_s2": "u_s2 = -k sw(s)"}
        for index, (label, table, _) in enumerate(runs):
            t = _t(table)
            for part in parts:
                y = _column(table, part)
                if y is not None:
                    _plot(
                        result,
                        ax,
                        "parts",
                        f"{label}/{part}",
                        t,
                        y,
                        _suffix(label, many, names[part]),
                        # one run: a colour per part (none the limits' red); several: a colour
                        # per run, a style per part
                        color=_color(index if many else (1, 2, 4)[list(parts).index(part)]),
                        linestyle=styles[part],
                        linewidth=1.0,
                    )
        _finish(ax, "Parts of u (ARSMC)", "u [V]")
        axes_by_key["parts"] = ax
    _mark_events(result, runs, axes_by_key, "u")
    return _save(fig, result)


def _error_label(runs: Sequence[Run]) -> tuple[str, str]:
    """(error unit, rate unit) shared by the runs, or ("", "") when they differ or are unknown."""
    units = set()
    for _, table, info in runs:
        found = metrics.tracking_error(table)
        if found is not None:
            units.add(metrics.error_unit(info, found[1], metrics.select_quantity(table)))
    if len(units) == 1 and (unit := units.pop()):
        return unit, f"{unit}/s"
    return "", ""


def plot_error(runs: Sequence[Run], path: str | Path) -> PlotResult:
    """Tracking error against t: the recorded ``error`` column, else reference - output."""
    result = PlotResult(Path(path))
    fig, (ax,) = _new_figure(1)
    many = len(runs) > 1
    for index, (label, table, _) in enumerate(runs):
        found = metrics.tracking_error(table)
        if found is not None:
            name = "error" if found[1] == "error" else "reference - output"
            _plot(
                result,
                ax,
                "error",
                f"{label}/error",
                _t(table),
                found[0],
                label if many else f"e ({name})",
                color=_color(index),
                linewidth=1.2,
            )
    if not result.axes_data:
        raise PlotError("error: no run has an error column or a reference")
    _hline(result, ax, "error", 0.0, "_zero", color="black", linewidth=0.6)
    unit, _ = _error_label(runs)
    _finish(ax, "Tracking error", f"e [{unit}]" if unit else "e")
    _mark_events(result, runs, {"error": ax}, "error")
    return _save(fig, result)


def plot_phase_portrait(runs: Sequence[Run], path: str | Path) -> PlotResult:
    """e against ė (``error``, ``error_rate``), start of each trajectory and origin marked
    (paper Fig 11: converging trajectories end at the origin)."""
    result = PlotResult(Path(path))
    fig = Figure(figsize=(7.0, 6.0), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    many = len(runs) > 1
    for index, (label, table, _) in enumerate(runs):
        e = _column(table, "error")
        rate = _column(table, "error_rate")
        if e is None or rate is None:
            continue
        _plot(
            result,
            ax,
            "phase",
            f"{label}/phase",
            e,
            rate,
            label if many else "trajectory",
            color=_color(index),
            linewidth=1.0,
        )
        first = np.flatnonzero(np.isfinite(e) & np.isfinite(rate))
        if first.size:
            start_x, start_y = e[first[:1]], rate[first[:1]]
            ax.plot(start_x, start_y, "o", color=_color(index), markersize=5)
            result.axes_data["phase"][f"{label}/start"] = Line(start_x, start_y, "start")
    if not result.axes_data:
        raise PlotError("phase portrait: no run has both error and error_rate")
    origin = np.zeros(1)
    _plot(
        result,
        ax,
        "phase",
        "origin",
        origin,
        origin,
        "origin",
        color="black",
        marker="+",
        markersize=14,
        markeredgewidth=2,
        linestyle="none",
    )
    ax.axhline(0.0, color="black", linewidth=0.5)
    ax.axvline(0.0, color="black", linewidth=0.5)
    unit, rate_unit = _error_label(runs)
    _finish(
        ax,
        "Phase portrait e – ė (● start)",
        f"ė [{rate_unit}]" if rate_unit else "ė",
        f"e [{unit}]" if unit else "e",
    )
    return _save(fig, result)


def plot_sliding_surface(runs: Sequence[Run], path: str | Path) -> PlotResult:
    """Sliding variable s = c e + ė against t (sliding mode: s stays at 0)."""
    result = PlotResult(Path(path))
    fig, (ax,) = _new_figure(1)
    many = len(runs) > 1
    for index, (label, table, _) in enumerate(runs):
        s = _column(table, "sliding_surface")
        if s is not None:
            _plot(
                result,
                ax,
                "s",
                f"{label}/sliding_surface",
                _t(table),
                s,
                label if many else "s",
                color=_color(index),
                linewidth=1.0,
            )
    if not result.axes_data:
        raise PlotError("sliding surface: no run has sliding_surface")
    _hline(result, ax, "s", 0.0, "s = 0", color="black", linewidth=0.6)
    _finish(ax, "Sliding surface s = c e + ė", "s [rad/s]")
    _mark_events(result, runs, {"s": ax}, "s")
    return _save(fig, result)


def _inertia_unit(info: Mapping[str, Any]) -> str:
    """kg m² when the plant is the inertia model (u a torque), else V s²/rad (voltage-referred)."""
    return "kg m²" if metrics.lookup(info, "model_values", "inertia") is not None else "V s²/rad"


def plot_inertia_estimate(runs: Sequence[Run], path: str | Path) -> PlotResult:
    """Ĵ against t with the true J (solid grey) and the bounds J_min, J_max (dashed red)."""
    result = PlotResult(Path(path))
    fig, (ax,) = _new_figure(1)
    many = len(runs) > 1
    units = set()
    for index, (label, table, info) in enumerate(runs):
        estimate = _column(table, "inertia_estimate")
        if estimate is None:
            continue
        units.add(_inertia_unit(info))
        _plot(
            result,
            ax,
            "J",
            f"{label}/inertia_estimate",
            _t(table),
            estimate,
            _suffix(label, many, "Ĵ"),
            color=_color(index),
            linewidth=1.4,
        )
        true = metrics.true_inertia(info)
        if true is not None:
            _hline(result, ax, "J", true, "true J", color="0.3", linewidth=1.2)
        for bound in ("inertia_min", "inertia_max"):
            value = metrics.finite_float(metrics.lookup(info, "controller", "gains", bound))
            if value is not None:
                _hline(result, ax, "J", value, "J_min, J_max", **LIMIT_STYLE)
    if not result.axes_data:
        raise PlotError("inertia estimate: no run has inertia_estimate")
    unit = units.pop() if len(units) == 1 else ""
    _finish(ax, "Inertia estimate Ĵ", f"Ĵ [{unit}]" if unit else "Ĵ")
    _mark_events(result, runs, {"J": ax}, "J")
    return _save(fig, result)


def plot_electrical(runs: Sequence[Run], path: str | Path) -> PlotResult:
    """Armature current and terminal voltage (with ±V_max when saturation is on)."""
    panels = [name for name in ("current", "voltage") if _any_has(runs, name)]
    if "current" not in panels:
        raise PlotError("electrical: no run has current")
    result = PlotResult(Path(path))
    fig, axes = _new_figure(len(panels))
    many = len(runs) > 1
    info_by_panel = {
        "current": ("i", "A", "Armature current i"),
        "voltage": ("u", "V", "Terminal voltage u"),
    }
    for ax, name in zip(axes, panels, strict=True):
        sym, unit, title = info_by_panel[name]
        for index, (label, table, _) in enumerate(runs):
            y = _column(table, name)
            if y is not None:
                _plot(
                    result,
                    ax,
                    name,
                    f"{label}/{name}",
                    _t(table),
                    y,
                    _suffix(label, many, sym),
                    color=_color(index),
                    linewidth=1.2,
                )
        if name == "voltage":
            for limit in _saturation_limits(runs):
                _hline(result, ax, name, limit, "±V_max", **LIMIT_STYLE)
                _hline(result, ax, name, -limit, "±V_max", **LIMIT_STYLE)
        _finish(ax, title, f"{sym} [{unit}]", "t [s]" if ax is axes[-1] else None)
    _mark_events(result, runs, dict(zip(panels, axes, strict=True)), panels[0])
    return _save(fig, result)


def plot_comparison(
    t: np.ndarray,
    y_a: np.ndarray,
    y_b: np.ndarray,
    labels: Sequence[str],
    path: str | Path,
    *,
    ylabel: str = "y",
    title: str = "Comparison",
) -> PlotResult:
    """Two simulations of one quantity on one axis and their difference ``y_a - y_b`` below
    (the bond-graph versus ODE figure)."""
    t, y_a, y_b = (np.asarray(v, dtype=np.float64) for v in (t, y_a, y_b))
    if not (t.shape == y_a.shape == y_b.shape) or t.ndim != 1:
        raise ValueError(
            f"t, y_a, y_b: need equal 1-D shapes, got {t.shape}, {y_a.shape}, {y_b.shape}"
        )
    if len(labels) != 2:
        raise ValueError(f"labels: need two, got {len(labels)}")
    result = PlotResult(Path(path))
    fig, (top, bottom) = _new_figure(2)
    _plot(result, top, "comparison", labels[0], t, y_a, labels[0], color="C0", linewidth=2.2)
    _plot(
        result,
        top,
        "comparison",
        labels[1],
        t,
        y_b,
        labels[1],
        color="C1",
        linestyle="--",
        linewidth=1.4,
    )
    _finish(top, title, ylabel, None)
    difference = y_a - y_b
    _plot(
        result,
        bottom,
        "difference",
        "difference",
        t,
        difference,
        f"{labels[0]} − {labels[1]}",
        color="C3",
        linewidth=1.0,
    )
    bottom.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    _finish(bottom, "Difference", f"Δ{ylabel}")
    return _save(fig, result)


# ----------------------------------------------------------------------------- all plots

PLOTS: tuple[
    tuple[str, Callable[[Sequence[Run], Path], PlotResult], tuple[tuple[str, ...], ...]], ...
] = (
    ("time_response.png", plot_time_response, (("theta",), ("omega",))),
    ("control.png", plot_control, (("voltage",), ("voltage_command",))),
    ("error.png", plot_error, (("error",), ("theta_ref",), ("omega_ref",))),
    ("phase_portrait.png", plot_phase_portrait, (("error", "error_rate"),)),
    ("sliding_surface.png", plot_sliding_surface, (("sliding_surface",),)),
    ("inertia_estimate.png", plot_inertia_estimate, (("inertia_estimate",),)),
    ("electrical.png", plot_electrical, (("current",),)),
)
"""File name, function and the column sets of which one run must hold one set for it to apply."""


def applies(runs: Sequence[Run], needs: Sequence[Sequence[str]]) -> bool:
    """Whether some run holds (with finite values) every column of one of the sets ``needs``."""
    return any(
        all(metrics.has_column(table, name) for name in names)
        for _, table, _ in runs
        for names in needs
    )


def plot_all(runs: Sequence[Run], out_dir: str | Path, overwrite: bool = True) -> list[PlotResult]:
    """Every plot of ``PLOTS`` that applies to the runs, written into ``out_dir``.

    ``out_dir`` and the files are checked first (``servo_sim.results.outputs``): never inside
    a run's own files or a bag; an existing PNG is replaced only with ``overwrite`` (the
    library's default; ``servo-sim plot`` passes its ``--overwrite``).
    """
    planned = [(name, function) for name, function, needs in PLOTS if applies(runs, needs)]
    out_dir = check_output_dir(out_dir, [name for name, _ in planned], overwrite, "--out")
    out_dir.mkdir(parents=True, exist_ok=True)
    return [function(runs, out_dir / name) for name, function in planned]
