"""Why digital sliding mode chatters: the Figs 17/18 controller at several rates, sign vs sat.

The runs are in-process (``servo_sim.sim.loop``, the classes the nodes host) and keep no bag:
the figure and the claim need only their tables. The sampled-data bound of each switching
function (``controllers.sampling``) is marked on the figure.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers.motor_design import voltage_referred_model
from controllers.registry import SIGNAL_NAMES, gains_from_parameters
from controllers.sampling import SamplingReport, sampling_report
from servo_sim.analysis import plots
from servo_sim.analysis.claims import SETTLE_FROM, RateRun, rms_after, speed_error
from servo_sim.analysis.metrics import compute_metrics
from servo_sim.experiment import Experiment, load_experiments
from servo_sim.sim.loop import Trace, simulate
from servo_sim.tools.parallel import InlineExecutor

RATES_HZ = (1000.0, 2500.0, 5000.0, 10000.0)
LAYERS = ("sign", "sat")
ZOOM = (2.0, 2.03)  # s: the window of the u(t) panel (after the transient, inside --quick)


@dataclass
class StudyRun:
    """One rate and switching function: its table, run info and metrics."""

    rate_hz: float
    boundary_layer: str
    table: dict[str, np.ndarray]
    info: dict[str, Any]
    metrics: dict[str, Any]

    @property
    def label(self) -> str:
        """Legend text, e.g. ``1 kHz sign``."""
        return f"{self.rate_hz / 1e3:g} kHz {self.boundary_layer}"

    def rate_run(self) -> RateRun:
        """What the chattering claim needs."""
        return RateRun(
            1.0 / self.rate_hz,
            self.boundary_layer,
            float(self.metrics["time_at_limit"]),
            float(self.metrics["duration"]),
        )


@dataclass
class Study:
    """All the runs and the sampled-data bounds of each switching function."""

    runs: list[StudyRun]
    bounds: dict[str, SamplingReport]  # at the first rate; max periods do not depend on it
    k: float
    v_max: float

    @property
    def max_period(self) -> dict[str, float]:
        """Switching function -> the longest stable period of its linear gain (s)."""
        return {layer: r.max_stable_period for layer, r in self.bounds.items()}


def trace_table(trace: Trace, node: str) -> dict[str, np.ndarray]:
    """The table ``servo_sim.analysis.export.build_table`` makes of the bag of this trace: plant
    columns, the reference, ``node``'s command and its signals under their published names (a
    row's ``voltage`` is the one applied from its sample on, as there)."""
    p, r = trace.plant, trace.reference
    table = {
        "t": trace.stamp_ns * 1e-9,
        "theta": p["theta"],
        "omega": p["omega"],
        "voltage": np.append(p["voltage"][1:], np.nan),
        "voltage_command": trace.commands[node],
    }
    if r:
        table["theta_ref"], table["omega_ref"] = r["theta"], r["omega"]
    for signal, values in trace.signals.get(node, {}).items():
        table.setdefault(SIGNAL_NAMES[signal], values)
    return table


def run_info(exp: Experiment) -> dict[str, Any]:
    """The parts of run.json the metrics read."""
    return {
        "parameters": {"motor_sim": dict(exp.plant_params)},
        "controller": exp.controller_info(),
    }


def case_experiment(
    experiment: Path, layer: str, rate: float, duration: float | None = None
) -> Experiment:
    """The run of the study at ``rate`` Hz with switching ``layer``: ``experiment`` with them."""
    overrides: dict[str, Any] = {
        "plant.period": 1.0 / rate,
        "controllers.0.gains.boundary_layer": layer,
    }
    if duration is not None:
        overrides["duration"] = duration
    return load_experiments(experiment, overrides)[0]


def _case_result(exp: Experiment, run: StudyRun) -> tuple[StudyRun, SamplingReport, float, float]:
    """``run`` with the sampled-data bound of its law at its rate, its switching gain k and
    its voltage limit."""
    spec = exp.controllers[0]
    model = voltage_referred_model(exp.plant_settings.model_values)
    gains = gains_from_parameters(spec.kind, spec.gains)
    bound = sampling_report(gains, model.inertia, model.damping, 1.0 / run.rate_hz)
    return run, bound, float(gains.k), float(exp.plant_params.get("voltage_max", np.inf))


def run_case(
    experiment: Path, layer: str, rate: float, duration: float | None = None
) -> tuple[StudyRun, SamplingReport, float, float]:
    """One run of the study (``experiment`` at ``rate`` Hz with switching ``layer``), the
    sampled-data bound of its law at that rate, its switching gain k and its voltage limit."""
    exp = case_experiment(experiment, layer, rate, duration)
    table = trace_table(simulate(exp), exp.controllers[0].node)
    info = run_info(exp)
    return _case_result(exp, StudyRun(rate, layer, table, info, compute_metrics(table, info)))


def submit_study(
    pool: Executor,
    experiment: Path,
    duration: float | None = None,
    rates: Sequence[float] = RATES_HZ,
    shared: Experiment | None = None,
) -> Callable[..., Study]:
    """Submit every run of the study to ``pool``; returns the function that waits for them and
    assembles the :class:`Study` (the highest rates first: they take longest).

    A case whose experiment equals ``shared`` (a run the caller makes anyway, as ``reproduce``
    makes Figs 17/18) is not run again: the assembling function takes that run's table, info
    and metrics (``assemble(shared=(table, info, metrics))``), which are the same numbers.
    """
    cases = [(layer, rate) for layer in LAYERS for rate in rates]
    exps = {case: case_experiment(experiment, *case, duration) for case in cases}
    reused = {case for case in cases if shared is not None and exps[case] == shared}
    order = sorted(range(len(cases)), key=lambda i: -cases[i][1])
    futures = {
        i: pool.submit(run_case, experiment, *cases[i], duration)
        for i in order
        if cases[i] not in reused
    }

    def assemble(shared: tuple[dict, dict, dict] | None = None) -> Study:
        if reused and shared is None:
            raise ValueError("the study shares a run: pass its (table, info, metrics)")
        results = []
        for i, case in enumerate(cases):
            if case in reused:
                results.append(_case_result(exps[case], StudyRun(case[1], case[0], *shared)))
            else:
                results.append(futures[i].result())
        bounds: dict[str, SamplingReport] = {}
        k = v_max = float("nan")
        for run, bound, k_run, v_run in results:
            if run.boundary_layer not in bounds:  # at the first rate of each switching function
                bounds[run.boundary_layer] = bound
                k, v_max = k_run, v_run
        return Study([r[0] for r in results], bounds, k, v_max)

    return assemble


def run_study(
    experiment: Path, duration: float | None = None, rates: Sequence[float] = RATES_HZ
) -> Study:
    """Run ``experiment`` (an ARSMC on the motor) at each rate with sign and with sat."""
    return submit_study(InlineExecutor(), experiment, duration, rates)()


def plot_study(study: Study, path: str | Path) -> plots.PlotResult:
    """TV(u)/T and time at the limit against the rate (bounds marked), u(t) zoomed, and the
    speed error of the slowest and fastest runs."""
    result = plots.PlotResult(Path(path))
    fig, axes = plots._new_figure(4, sharex=False)
    colors = {"sign": "C3", "sat": "C0"}
    ax_tv, ax_lim, ax_u, ax_w = axes
    for layer in LAYERS:
        runs = [r for r in study.runs if r.boundary_layer == layer]
        rates = np.array([r.rate_hz for r in runs])
        tv = np.array([r.metrics["chattering"] for r in runs])
        lim = np.array([r.metrics["time_at_limit"] for r in runs])
        style = {"color": colors[layer], "marker": "o"}
        plots._plot(result, ax_tv, "tv", layer, rates, tv, f"{layer}(s)", **style)
        plots._plot(result, ax_lim, "limit", layer, rates, lim, f"{layer}(s)", **style)
    for layer, report in study.bounds.items():
        rate = report.min_stable_rate
        text = f"bound, {layer}: {rate:.0f} Hz (g = {report.gain:.0f} V s/rad)"
        for key, ax in (("tv", ax_tv), ("limit", ax_lim)):
            ax.axvline(rate, color=colors[layer], linestyle="--", linewidth=1.0, label=text)
            result.vlines.setdefault(key, []).append((rate, text))
    ax_tv.set_xscale("log")
    ax_tv.set_yscale("log")
    ax_lim.set_xscale("log")
    plots._finish(ax_tv, "Chattering of u against the control rate", "TV(u)/T [V/s]", "rate [Hz]")
    plots._finish(ax_lim, "Time at the 12 V limit (law or drive)", "time [s]", "rate [Hz]")
    shown = [r for r in study.runs if (r.rate_hz, r.boundary_layer) in _ZOOMED]
    for index, run in enumerate(shown):
        t = run.table["t"]
        mask = (t >= ZOOM[0]) & (t <= ZOOM[1])
        plots._plot(
            result,
            ax_u,
            "u",
            run.label,
            t[mask],
            run.table["voltage"][mask],
            run.label,
            color=_ZOOM_COLORS[index % len(_ZOOM_COLORS)],
            drawstyle="steps-post",
            linewidth=1.0,
        )
    plots._hline(result, ax_u, "u", study.v_max, "±V_max", **plots.LIMIT_STYLE)
    plots._hline(result, ax_u, "u", -study.v_max, "±V_max", **plots.LIMIT_STYLE)
    plots._finish(ax_u, f"u(t), zoom on {ZOOM[0]:g}-{ZOOM[1]:g} s", "u [V]")
    ends = [min(study.runs, key=_chatter_rank), max(study.runs, key=_chatter_rank)]
    for index, run in enumerate(ends):
        plots._plot(
            result,
            ax_w,
            "speed_error",
            run.label,
            run.table["t"],
            run.table["omega"] - run.table["omega_ref"],
            run.label,
            color=("C5", "C6")[index],
            linewidth=0.8,
        )
    plots._finish(ax_w, "Speed error ω - ω_d", "[rad/s]")
    return plots._save(fig, result)


_ZOOM_COLORS = ("C0", "C1", "C2", "C4")  # not C3: the red of the limit lines
_ZOOMED = {(1000.0, "sign"), (1000.0, "sat"), (2500.0, "sat"), (10000.0, "sat")}


def _chatter_rank(run: StudyRun) -> tuple[float, float]:
    """Orders runs from the worst (1 kHz sign) to the best (10 kHz sat)."""
    return (-(run.boundary_layer == "sign"), run.rate_hz)


def table_rows(study: Study) -> list[Mapping[str, Any]]:
    """One row per run for REPORT.md: rate, switching, TV(u)/T, max |u|, time at limit, rms."""
    rows = []
    for run in study.runs:
        bound = study.bounds[run.boundary_layer]
        rows.append(
            {
                "run": run.label,
                "T [ms]": 1e3 / run.rate_hz,
                "T/T_max": (1.0 / run.rate_hz) / bound.max_stable_period,
                "TV(u)/T [V/s]": run.metrics["chattering"],
                "max|u| [V]": run.metrics["max_abs_voltage"],
                "u rms [V]": float(np.sqrt(np.nanmean(run.table["voltage"] ** 2))),
                "at limit [s]": run.metrics["time_at_limit"],
                "rms(ω-ω_d) after 2 s [rad/s]": rms_after(
                    speed_error(run.table), run.table, SETTLE_FROM
                ),
            }
        )
    return rows
