"""Why digital sliding mode chatters: the Figs 17/18 controller at several rates, sign vs sat.

The runs are in-process (``servo_sim.sim.loop``, the classes the nodes host) and keep no bag:
the figure and the claim need only their tables. Each run carries the two predictions of
``controllers.sampling`` at its period: the spectral radius of the exact sampled loop of the
whole motor (inductance included) and the pole of the first-order s-loop (inductance
neglected); both bounds are marked on the figure.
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
from controllers.sampling import LinearPlant, SamplingReport, sampling_report
from motor_sim.plant_settings import plant_setup
from servo_sim.analysis import plots
from servo_sim.analysis.claims import SETTLE_FROM, RateRun, rms_after, speed_error
from servo_sim.analysis.metrics import compute_metrics
from servo_sim.experiment import Experiment, load_experiments
from servo_sim.sim.loop import Trace, simulate
from servo_sim.tools.parallel import InlineExecutor

#: The ISO 3 R20 preferred numbers from 1 to 10 kHz: 21 rates, 20 a decade, log-spaced to
#: within 1.2 %, and round (they hold the old grid 1/2.5/5/10 kHz and the review's 1.25, 1.6
#: and 1.8 kHz). Each period is rounded to whole ns (:func:`period_of`), as the plant steps.
R20 = (1.0, 1.12, 1.25, 1.4, 1.6, 1.8, 2.0, 2.24, 2.5, 2.8, 3.15, 3.55, 4.0, 4.5, 5.0, 5.6, 6.3)
RATES_HZ = tuple(1e3 * r for r in (*R20, 7.1, 8.0, 9.0, 10.0))
LAYERS = ("sign", "sat")
ZOOM = (2.0, 2.03)  # s: the window of the u(t) panel (after the transient, inside --quick)


def period_of(rate: float) -> float:
    """The control period (s) of ``rate`` Hz, rounded to whole ns as the plant requires; exact
    for a rate whose period is a whole ns (1/10 kHz is the float 0.0001)."""
    return round(1e9 / rate) / 1e9


def steady_limit_time(
    table: Mapping[str, np.ndarray], info: Mapping[str, Any]
) -> tuple[float, float]:
    """Time at a limit (law or drive, as ``time_at_limit``) after the transient, t >= SETTLE_FROM,
    and the length of that window (s)."""
    late = np.asarray(table["t"]) >= SETTLE_FROM
    metrics = compute_metrics({name: np.asarray(v)[late] for name, v in table.items()}, info)
    return float(metrics["time_at_limit"] or 0.0), float(metrics["duration"] or 0.0)


@dataclass
class StudyRun:
    """One rate and switching function: its table, run info, metrics and the sampled-data
    report of its law at its period (set when the study assembles it)."""

    rate_hz: float
    boundary_layer: str
    table: dict[str, np.ndarray]
    info: dict[str, Any]
    metrics: dict[str, Any]
    report: SamplingReport | None = None

    @property
    def label(self) -> str:
        """Legend text, e.g. ``1 kHz sign``."""
        return f"{self.rate_hz / 1e3:g} kHz {self.boundary_layer}"

    @property
    def period(self) -> float:
        """The control period in s (whole ns)."""
        return period_of(self.rate_hz)

    def steady_limit(self) -> tuple[float, float]:
        """Time at a limit after the transient and the length of that window (s)."""
        return steady_limit_time(self.table, self.info)

    def rate_run(self) -> RateRun:
        """What the chattering claim needs."""
        if self.report is None or self.report.loop_radius is None:
            raise ValueError(f"{self.label}: no sampled-loop report")
        steady, window = self.steady_limit()
        return RateRun(
            self.period,
            self.boundary_layer,
            float(self.metrics["time_at_limit"]),
            float(self.metrics["duration"]),
            steady,
            window,
            self.report.loop_radius,
            abs(self.report.pole),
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
        """Switching function -> the first-order bound, inductance neglected (s)."""
        return {layer: r.max_stable_period for layer, r in self.bounds.items()}

    @property
    def loop_max_period(self) -> dict[str, float]:
        """Switching function -> the limit of the exact sampled loop, inductance included (s)."""
        return {layer: float(r.loop_max_stable_period or 0.0) for layer, r in self.bounds.items()}

    def rate_runs(self) -> list[RateRun]:
        """Every run as the chattering claim reads it."""
        return [run.rate_run() for run in self.runs]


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
        "plant.period": period_of(rate),
        "controllers.0.gains.boundary_layer": layer,
    }
    if duration is not None:
        overrides["duration"] = duration
    return load_experiments(experiment, overrides)[0]


def linear_plant(exp: Experiment) -> LinearPlant:
    """The linear part of the plant ``exp`` runs (its derived state equations, inductance
    included): what the exact sampled-loop bound closes the law around."""
    eqs, _, _ = plant_setup(exp.plant_settings)
    return LinearPlant.from_equations(eqs)


def case_report(exp: Experiment) -> SamplingReport:
    """The sampled-data report of ``exp``'s law at its period: the first-order bound from J_v
    and b_v, the exact sampled loop from the plant's state equations."""
    spec = exp.controllers[0]
    model = voltage_referred_model(exp.plant_settings.model_values)
    gains = gains_from_parameters(spec.kind, spec.gains)
    period = round(exp.plant_settings.period * 1e9) / 1e9  # the plant's whole-ns period
    return sampling_report(gains, model.inertia, model.damping, period, linear_plant(exp))


def _case_result(exp: Experiment, run: StudyRun) -> tuple[StudyRun, SamplingReport, float, float]:
    """``run`` with the sampled-data report of its law at its rate, its switching gain k and
    its voltage limit."""
    spec = exp.controllers[0]
    gains = gains_from_parameters(spec.kind, spec.gains)
    run.report = case_report(exp)
    return run, run.report, float(gains.k), float(exp.plant_params.get("voltage_max", np.inf))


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
    """TV(u)/T, the steady share at the limit and the two predictions (spectral radius of the
    exact loop, first-order pole) against the rate, both bounds marked; u(t) zoomed on runs
    around the bounds; the speed error of the slowest and fastest runs."""
    result = plots.PlotResult(Path(path))
    fig, axes = plots._new_figure(5, sharex=False)
    ax_tv, ax_lim, ax_rho, ax_u, ax_w = axes
    for layer in LAYERS:
        runs = [r for r in study.runs if r.boundary_layer == layer]
        rates = np.array([r.rate_hz for r in runs])
        tv = np.array([r.metrics["chattering"] for r in runs])
        steady = [r.steady_limit() for r in runs]
        share = np.array([100.0 * t / w if w > 0.0 else np.nan for t, w in steady])
        style = {"color": _COLORS[layer], "marker": "o", "markersize": 4}
        plots._plot(result, ax_tv, "tv", layer, rates, tv, f"{layer}(s)", **style)
        plots._plot(result, ax_lim, "limit", layer, rates, share, f"{layer}(s)", **style)
        reports = [r.report for r in runs]
        if all(rep is not None and rep.loop_radius is not None for rep in reports):
            exact = np.array([rep.loop_radius for rep in reports])  # type: ignore[union-attr]
            plots._plot(
                result,
                ax_rho,
                "radius",
                f"{layer}/with L",
                rates,
                exact,
                f"{layer}(s): exact loop, with L",
                **style,
            )
        free = np.array([abs(rep.pole) for rep in reports if rep is not None])
        if len(free) == len(rates):
            plots._plot(
                result,
                ax_rho,
                "radius",
                f"{layer}/without L",
                rates,
                free,
                f"{layer}(s): first order, without L",
                color=_COLORS[layer],
                marker="x",
                markersize=4,
                linestyle=":",
            )
    plots._hline(result, ax_rho, "radius", 1.0, "stability limit (radius 1)", **plots.LIMIT_STYLE)
    for layer, report in study.bounds.items():
        marks = [(report.min_stable_rate, "without L", ":")]
        if report.min_loop_stable_rate is not None:
            marks.insert(0, (report.min_loop_stable_rate, "with L", "--"))
        for rate, which, linestyle in marks:
            text = f"bound {which}, {layer}: {rate:.0f} Hz = {1e3 / rate:.3g} ms"
            for key, ax in (("tv", ax_tv), ("limit", ax_lim), ("radius", ax_rho)):
                ax.axvline(
                    rate,
                    color=_COLORS[layer],
                    linestyle=linestyle,
                    linewidth=1.0,
                    label=text if key == "tv" else "_nolegend_",
                )
                result.vlines.setdefault(key, []).append((rate, text))
    for ax in (ax_tv, ax_lim, ax_rho):
        ax.set_xscale("log")
        ax.set_xticks(_RATE_TICKS, [f"{t:g}" for t in _RATE_TICKS], fontsize=8)
        ax.minorticks_off()
        period_axis = ax.secondary_xaxis("top", functions=(_to_ms, _to_ms))
        period_axis.set_xticks(_PERIOD_TICKS, [f"{t:g}" for t in _PERIOD_TICKS], fontsize=8)
        period_axis.minorticks_off()
        period_axis.set_xlabel("period T [ms]")
    ax_tv.set_yscale("log")
    plots._finish(ax_tv, "Chattering of u against the control rate", "TV(u)/T [V/s]", "rate [Hz]")
    plots._finish(
        ax_lim,
        f"Share of t >= {SETTLE_FROM:g} s at the {study.v_max:g} V limit (law or drive)",
        "at the limit [%]",
        "rate [Hz]",
    )
    plots._finish(
        ax_rho,
        "Predictions: spectral radius of the sampled linear loop (Ĵ = J_v; stable below 1)",
        "spectral radius [-]",
        "rate [Hz]",
    )
    present = {(r.rate_hz, r.boundary_layer) for r in study.runs}
    shown = [r for r in study.runs if (r.rate_hz, r.boundary_layer) in _ZOOMED & present]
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
            **_ZOOM_LINES[index % len(_ZOOM_LINES)],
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
    plots._finish(ax_w, "Speed error ω - ω_d", "ω - ω_d [rad/s]")
    return plots._save(fig, result)


_COLORS = {"sign": "C3", "sat": "C0"}
_RATE_TICKS = (1000, 1250, 1600, 2000, 2500, 3150, 4000, 5000, 6300, 8000, 10000)  # Hz
_PERIOD_TICKS = (1.0, 0.7, 0.5, 0.3, 0.2, 0.15, 0.1)  # ms
_ZOOM_COLORS = ("C0", "C1", "C2", "C4")  # not C3: the red of the limit lines
#: The 1.6 kHz run lies on the 10 kHz one: drawn wide and dashed so both show.
_ZOOM_LINES: tuple[dict[str, Any], ...] = (
    {"linewidth": 1.0},
    {"linewidth": 1.0},
    {"linewidth": 2.5, "linestyle": "--"},
    {"linewidth": 1.0},
)
#: 1 kHz sign (bang-bang), 1.4 kHz sat (just past the bound with L: a period-2 cycle clipped at
#: the limit), 1.6 kHz sat (past the bound without L, inside the one with L: smooth), 10 kHz sat.
_ZOOMED = {(1000.0, "sign"), (1400.0, "sat"), (1600.0, "sat"), (10000.0, "sat")}


def _to_ms(x: np.ndarray) -> np.ndarray:
    """Rate in Hz <-> period in ms (the same map both ways)."""
    x = np.asarray(x, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(x > 0.0, 1e3 / np.where(x > 0.0, x, 1.0), np.inf)


def _chatter_rank(run: StudyRun) -> tuple[float, float]:
    """Orders runs from the worst (1 kHz sign) to the best (10 kHz sat)."""
    return (-(run.boundary_layer == "sign"), run.rate_hz)


def table_rows(study: Study) -> list[Mapping[str, Any]]:
    """One row per run for REPORT.md: rate, switching, the two predictions, TV(u)/T, max |u|,
    time at the limit (whole run and after the transient) and the speed error."""
    rows = []
    for run in study.runs:
        report = run.report
        steady, window = run.steady_limit()
        rows.append(
            {
                "run": run.label,
                "T [ms]": 1e3 * run.period,
                "radius with L": np.nan if report is None else report.loop_radius,
                "|ρ| without L": np.nan if report is None else abs(report.pole),
                "TV(u)/T [V/s]": run.metrics["chattering"],
                "max|u| [V]": run.metrics["max_abs_voltage"],
                "at limit [s]": run.metrics["time_at_limit"],
                f"at limit after {SETTLE_FROM:g} s [%]": 100.0 * steady / window
                if window > 0.0
                else np.nan,
                f"rms(ω-ω_d) after {SETTLE_FROM:g} s [rad/s]": rms_after(
                    speed_error(run.table), run.table, SETTLE_FROM
                ),
            }
        )
    return rows
