"""``servo-sim reproduce``: the paper's figures from real runs, with its claims checked.

Runs the scenarios of Figs 10, 11, 13, 14, 15, 17 and 18 (through ROS processes by default),
the bond-graph-versus-ODE comparison of section 3 ("the results of the two methods are the
same"), draws the figures, and writes ``REPORT.md``: each figure, its metrics, and each claim of
the paper next to what was measured, judged true or false with the numbers.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from concurrent.futures import Executor, Future, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from servo_sim import paths
from servo_sim.analysis import claims, plots, student_study
from servo_sim.analysis.claims import Claim
from servo_sim.analysis.loaded_run import LoadedRun, load_run, run_metrics, write_summary
from servo_sim.analysis.metrics import compute_metrics, format_table
from servo_sim.experiment import Experiment, load_experiments
from servo_sim.progress import Progress
from servo_sim.results.rundir import prepare_output
from servo_sim.tools import reproduce_load_step as load_step
from servo_sim.tools.digital_study import Study, plot_study, submit_study, table_rows
from servo_sim.tools.parallel import InlineExecutor, executor

FIGURES = (
    "fig10_pid_ki_sweep.png",
    "fig11_pid_phase.png",
    "fig13_smc_tracking.png",
    "fig14_arsmc_tracking.png",
    "fig15_arsmc_control.png",
    "fig17_arsmc_motor_tracking.png",
    "fig18_arsmc_motor_control.png",
    "fig18_digital_rates.png",
    "bond_graph_vs_ode.png",
    load_step.FIGURE,
    "fig19_student_results.png",
)

#: Scenario -> (experiment file, overrides). The comparison runs the open-loop step twice.
SCENARIOS: dict[str, tuple[str, dict[str, Any]]] = {
    # Figs 10/11 at the paper's setting (50 kHz from rest), and the 1 kHz drive both ways.
    "pid_speed_ki_sweep": ("pid_speed_ki_sweep_paper.yaml", {}),
    "pid_speed_ki_sweep_1khz": ("pid_speed_ki_sweep.yaml", {}),
    "pid_speed_ki_sweep_rest": (
        "pid_speed_ki_sweep.yaml",
        {"controllers.0.gains.derivative_filter_start": "rest"},
    ),
    "smc_general": ("smc_general.yaml", {}),
    "arsmc_general": ("arsmc_general.yaml", {}),
    # Fig 15's claim: the same law with eq 19 as printed (no clip) and with no projection.
    "arsmc_general_eq19": ("arsmc_general.yaml", {"controllers.0.gains.projection": "eq19"}),
    "arsmc_general_none": ("arsmc_general.yaml", {"controllers.0.gains.projection": "none"}),
    "arsmc_motor": ("arsmc_motor.yaml", {}),
    # Figs 17/18's sensitivity: a ten times thinner layer, and eq 15's sign(s) at the same rate.
    "arsmc_motor_phi005": ("arsmc_motor.yaml", {"controllers.0.gains.boundary_width": 0.05}),
    "arsmc_motor_sign": ("arsmc_motor.yaml", {"controllers.0.gains.boundary_layer": "sign"}),
    "arsmc_motor_ros": ("arsmc_motor.yaml", {"duration": 0.5}),
    "open_loop_bond_graph": ("open_loop_step.yaml", {"plant.plant_equations": "bond_graph"}),
    "open_loop_ode": ("open_loop_step.yaml", {"plant.plant_equations": "ode"}),
    **load_step.SCENARIOS,  # disturbance rejection: each with and without its load step
}
#: Scenarios run in-process even when the others go through ROS: the 10 kHz Figs 17/18 run is
#: 100k lockstep steps, about 2.5 min through ROS on two cores (its first 0.5 s, run through
#: ROS as ``arsmc_motor_ros``, is checked sample for sample against it), the 50 kHz Fig 10 sweep
#: is 60k (its 1 kHz twin goes through ROS), and the PID side study of the derivative filter's
#: start only re-runs Fig 10.
IN_PROCESS = (
    frozenset(
        {
            "arsmc_motor",
            "pid_speed_ki_sweep",
            "pid_speed_ki_sweep_rest",
            "arsmc_general_eq19",
            "arsmc_general_none",
            "arsmc_motor_phi005",
            "arsmc_motor_sign",
        }
    )
    | load_step.IN_PROCESS
)
#: The paper's surface slope of Fig 13 (section 4.2: c = 0.5), which its criterion checks against.
FIG13_C = 0.5
#: Scenarios that only make sense through ROS (left out of ``--in-process``).
ROS_ONLY = frozenset({"arsmc_motor_ros"})
QUICK_DURATION = {
    "smc_general": 3.0,
    "arsmc_general": 3.0,
    "arsmc_general_eq19": 3.0,
    "arsmc_general_none": 3.0,
    "arsmc_motor": 3.0,
    "arsmc_motor_phi005": 3.0,
    "arsmc_motor_sign": 3.0,
    "arsmc_motor_ros": 0.1,
    **load_step.QUICK_DURATION,
}
#: Duration of the teaching runs in ``--quick`` (the full run: the experiment's 10 s).
QUICK_STUDY_DURATION = 3.0
#: In-process runs of at most this many steps are run together, as one task of the pool.
SHORT_STEPS = 5_000
#: Columns compared between the ROS and the in-process 10 kHz run.
COMPARED_COLUMNS = ("theta", "omega", "voltage", "voltage_command", "inertia_estimate")


@dataclass
class Reproduction:
    """What ``reproduce`` produced."""

    out: Path
    figures: dict[str, plots.PlotResult] = field(default_factory=dict)
    claims: list[Claim] = field(default_factory=list)
    runs: dict[str, list[LoadedRun]] = field(default_factory=dict)
    study: Study | None = None
    report: Path | None = None


def _experiments(quick: bool, in_process: bool = False) -> dict[str, list[Experiment]]:
    config = paths.config_dir() / "experiments"
    found = {}
    for name, (file, overrides) in SCENARIOS.items():
        if in_process and name in ROS_ONLY:
            continue
        extra = dict(overrides)
        if quick and name in QUICK_DURATION:
            extra["duration"] = QUICK_DURATION[name]
        found[name] = load_experiments(config / file, extra)
    return found


def _run_one(exp: Experiment, target: Path, in_process: bool, on_progress=None) -> LoadedRun:
    """One scenario run into ``target``, loaded, with its summary.json written."""
    if in_process:
        from servo_sim.sim.in_process import run_in_process

        result = run_in_process(exp, target, progress=False, on_progress=on_progress)
    else:
        from servo_sim.orchestration.ros_run import run_experiment

        result = run_experiment(exp, target, progress=False, on_progress=on_progress)
    run = load_run(result.out, data=result.data)
    run = dataclasses.replace(run, metrics=compute_metrics(run.table, run.info))
    write_summary(run, run.metrics)
    return run


def _run_many(exps: list[Experiment], targets: list[Path]) -> list[LoadedRun]:
    """:func:`_run_one` in-process for each experiment and target, in order."""
    return [_run_one(exp, target, True) for exp, target in zip(exps, targets, strict=True)]


def _run_all(
    exps: dict[str, list[Experiment]],
    out: Path,
    in_process: bool,
    progress: bool,
    pool: Executor | None = None,
    forced: frozenset[str] = IN_PROCESS,
    on_scenario: Callable[[str, list[LoadedRun]], None] | None = None,
    then: Callable[[], None] | None = None,
) -> dict[str, list[LoadedRun]]:
    """Every run of ``exps``: those through ROS here one after the other, first (nothing else
    takes the cores from their lockstep), then the in-process ones (``in_process``, or a
    scenario in ``forced``) in ``pool``, longest first. ``then()`` is called once those are
    submitted (to queue other work behind them), ``on_scenario(name, runs)`` as soon as every
    run of a scenario is done (to submit its figures while the rest run)."""
    pool = pool or InlineExecutor()
    total = sum(e.duration for group in exps.values() for e in group)
    bar = Progress(total, enabled=progress, label="reproduce (simulated time)")
    jobs = [(name, i, exp) for name, group in exps.items() for i, exp in enumerate(group)]
    local = [job for job in jobs if in_process or job[0] in forced]
    futures: dict[Future, list[tuple[str, int, Experiment]]] = {}
    done: dict[tuple[str, int], LoadedRun] = {}
    left = {name: len(group) for name, group in exps.items()}
    finished = 0.0

    def record(name: str, i: int, run: LoadedRun) -> None:
        done[name, i] = run
        left[name] -= 1
        if not left[name] and on_scenario is not None:
            on_scenario(name, [done[name, j] for j in range(len(exps[name]))])

    for name, i, exp in (job for job in jobs if job not in local):
        target = out / "runs" / name / (exp.variant or "run")

        def on_progress(t: float, base=finished) -> None:
            return bar.update(base + t)

        record(name, i, _run_one(exp, target, False, on_progress))
        finished += exp.duration
        bar.update(finished)
    ordered = sorted(local, key=lambda job: -job[2].steps)
    # Short runs (the PID sweeps, the open-loop steps) go together as the last task: fewer
    # round trips, and one worker only imports what their step metrics need (python-control).
    short = [job for job in ordered if job[2].steps <= SHORT_STEPS]
    for batch in [[job] for job in ordered if job not in short] + ([short] if short else []):
        targets = [out / "runs" / name / (exp.variant or "run") for name, _, exp in batch]
        future = pool.submit(_run_many, [exp for _, _, exp in batch], targets)
        futures[future] = batch
    if then is not None:
        then()
    for future in as_completed(futures):
        for (name, i, exp), run in zip(futures[future], future.result(), strict=True):
            record(name, i, run)
            finished += exp.duration
        bar.update(finished)
    bar.close()
    return {name: [done[name, i] for i in range(len(group))] for name, group in exps.items()}


def _labelled(runs: list[LoadedRun]) -> list[plots.Run]:
    labels = plots.legend_labels([r.info for r in runs]) if len(runs) > 1 else [runs[0].name]
    return [(label, r.table, r.info) for label, r in zip(labels, runs, strict=True)]


def _ki(run: LoadedRun) -> float:
    return float(run.info["controller"]["gains"]["ki"])


def _overshoot(run: LoadedRun) -> float:
    return run_metrics(run)["overshoot"] or 0.0


def _continuous_overshoot(run: LoadedRun) -> float:
    """The overshoot (%) of the continuous Fig 10 loop with the run's plant and k_i."""
    from servo_sim.analysis.pid_sampling import continuous_overshoot

    return continuous_overshoot(_model_values(run), _ki(run))


def _model_values(run: LoadedRun) -> dict[str, float]:
    """The plant model's parameter values a run used: its model file's defaults, then the
    ``model.*`` parameters its run.json records."""
    from motor_sim import models

    params = run.info["parameters"]["motor_sim"]
    values = models.load(params["model_file"]).defaults()
    values.update({k[6:]: float(v) for k, v in params.items() if k.startswith("model.")})
    return values


def evaluate_claims(runs: dict[str, list[LoadedRun]], study: Study | None = None) -> list[Claim]:
    """The paper's claims for each figure (and ours, marked), judged on the recorded runs."""
    pid = runs["pid_speed_ki_sweep"]
    tables = [r.table for r in pid]
    ki = [_ki(r) for r in pid]
    arsmc, motor = runs["arsmc_general"][0], runs["arsmc_motor"][0]
    found = [
        claims.overshoot_increases(ki, [_overshoot(r) for r in pid]),
        claims.overshoot_matches_continuous(
            ki, [_overshoot(r) for r in pid], [_continuous_overshoot(r) for r in pid]
        ),
        claims.trajectories_converge(tables),
        claims.position_error_increases(ki, tables),
        claims.smc_worse_than_arsmc(runs["smc_general"][0].table, arsmc.table),
        claims.sliding_decay(runs["smc_general"][0].table, FIG13_C),
        claims.arsmc_tracks(arsmc.table),
        claims.projection_bounds(
            arsmc.table,
            arsmc.info["controller"]["gains"],
            runs["arsmc_general_eq19"][0].table,
            runs["arsmc_general_none"][0].table,
        ),
        claims.motor_position_tracks(motor.table),
        claims.motor_speed_smooth(motor.table),
        claims.less_oscillation(motor.table, runs["arsmc_motor_sign"][0].table),
        claims.inside_boundary_layer(motor.table, motor.info["controller"]["gains"]),
        claims.small_control(motor.table, motor.info),
    ]
    if study is not None:
        found.append(
            claims.bound_predicts_chattering(
                study.rate_runs(), study.loop_max_period, study.k, study.v_max, study.max_period
            )
        )
    if "arsmc_motor_ros" in runs:
        found.append(
            claims.same_samples(runs["arsmc_motor_ros"][0].table, motor.table, COMPARED_COLUMNS)
        )
    found.append(
        claims.bond_graph_equals_ode(
            runs["open_loop_bond_graph"][0].table, runs["open_loop_ode"][0].table
        )
    )
    return found


#: A figure: its file, the scenarios it draws (``"study"``: the digital study) and
#: ``make(runs, study) -> (function, *arguments)``, its drawing task.
FigureSpec = tuple[str, tuple[str, ...], Callable[..., tuple]]


def _figure_specs(out: Path) -> list[FigureSpec]:
    """The figures of the reproduction, in the order of :data:`FIGURES`."""
    specs: list[FigureSpec] = []

    def of_runs(file: str, name: str, function: Callable[..., plots.PlotResult]) -> None:
        def make(runs: dict[str, list[LoadedRun]], study: Study | None) -> tuple:
            return function, _labelled(runs[name]), out / file

        specs.append((file, (name,), make))

    of_runs("fig10_pid_ki_sweep.png", "pid_speed_ki_sweep", plots.plot_time_response)
    of_runs("fig11_pid_phase.png", "pid_speed_ki_sweep", plots.plot_phase_portrait)
    for name, tracking, control in (
        ("smc_general", "fig13_smc_tracking.png", None),
        ("arsmc_general", "fig14_arsmc_tracking.png", "fig15_arsmc_control.png"),
        ("arsmc_motor", "fig17_arsmc_motor_tracking.png", "fig18_arsmc_motor_control.png"),
    ):
        of_runs(tracking, name, plots.plot_time_response)
        if control:
            of_runs(control, name, plots.plot_control)
            of_runs(control.replace("control", "inertia"), name, plots.plot_inertia_estimate)

    def study_figure(runs: dict[str, list[LoadedRun]], study: Study | None) -> tuple:
        return plot_study, study, out / "fig18_digital_rates.png"

    def comparison(runs: dict[str, list[LoadedRun]], study: Study | None) -> tuple:
        bg, ode = runs["open_loop_bond_graph"][0], runs["open_loop_ode"][0]
        draw = functools.partial(
            plots.plot_comparison,
            ylabel="ω [rad/s]",
            title="Open-loop 6 V step: bond-graph-derived vs hand-written ODE plant",
        )
        labels = ("bond graph", "ODE")
        path = out / "bond_graph_vs_ode.png"
        return draw, bg.table["t"], bg.table["omega"], ode.table["omega"], labels, path

    specs.append(("fig18_digital_rates.png", ("study",), study_figure))
    specs.append(("bond_graph_vs_ode.png", ("open_loop_bond_graph", "open_loop_ode"), comparison))

    def load_steps(runs: dict[str, list[LoadedRun]], study: Study | None) -> tuple:
        return load_step.plot, {n: runs[n] for n in load_step.SCENARIOS}, out / load_step.FIGURE

    def fig19(runs: dict[str, list[LoadedRun]], study: Study | None) -> tuple:
        return student_study.plot_fig19, out / "fig19_student_results.png"

    specs.append((load_step.FIGURE, tuple(load_step.SCENARIOS), load_steps))
    specs.append(("fig19_student_results.png", (), fig19))  # from the paper's tables
    return specs


class FigureQueue:
    """The figures of the reproduction, each submitted to ``pool`` as soon as the runs it draws
    are done (:meth:`add`), so they are drawn while the other runs go on."""

    def __init__(self, out: Path, pool: Executor) -> None:
        self._specs = _figure_specs(out)
        self._pool = pool
        self._runs: dict[str, list[LoadedRun]] = {}
        self._study: Study | None = None
        self._futures: dict[str, Future] = {}

    def add(self, name: str, runs: list[LoadedRun]) -> None:
        """The runs of scenario ``name`` are done: submit every figure now complete."""
        self._runs[name] = runs
        self._submit_ready()

    def add_study(self, study: Study) -> None:
        """The digital study is assembled: submit its figure."""
        self._study = study
        self._submit_ready()

    def _submit_ready(self) -> None:
        have = set(self._runs) | ({"study"} if self._study is not None else set())
        for file, needs, make in self._specs:
            if file not in self._futures and have.issuperset(needs):
                function, *args = make(self._runs, self._study)
                self._futures[file] = self._pool.submit(function, *args)

    def results(self) -> dict[str, plots.PlotResult]:
        """Every submitted figure, drawn (in the order of the figure list)."""
        drawn = [file for file, _, _ in self._specs if file in self._futures]
        return {file: self._futures[file].result() for file in drawn}


def draw_figures(
    runs: dict[str, list[LoadedRun]],
    out: Path,
    study: Study | None = None,
    pool: Executor | None = None,
) -> dict[str, plots.PlotResult]:
    """The figure files of the reproduction (each drawn as one task of ``pool``)."""
    queue = FigureQueue(out, pool or InlineExecutor())
    for name, group in runs.items():
        queue.add(name, group)
    if study is not None:
        queue.add_study(study)
    return queue.results()


def _cell(text: str) -> str:
    """Markdown table cell text: a literal ``|`` (as in ``|e|``) escaped."""
    return text.replace("|", "\\|")


def _rows_table(rows: list[dict[str, Any]]) -> list[str]:
    """A Markdown table of dict rows (numbers with 4 significant digits)."""
    keys = list(rows[0])
    lines = ["| " + " | ".join(_cell(k) for k in keys) + " |", "|" + " --- |" * len(keys)]
    for row in rows:
        cells = [f"{v:.4g}" if isinstance(v, float) else str(v) for v in row.values()]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _pid_start_section(rep: Reproduction) -> list[str]:
    """Fig 10 at the paper's setting against the continuous loop, and the 1 kHz drive: its
    overshoots both ways and the difference of the two sampled PIDs broken into its causes."""
    from servo_sim.analysis.pid_sampling import breakdown

    paper = rep.runs["pid_speed_ki_sweep"]
    charged = {_ki(r): _overshoot(r) for r in rep.runs.get("pid_speed_ki_sweep_1khz", [])}
    rest = {_ki(r): _overshoot(r) for r in rep.runs.get("pid_speed_ki_sweep_rest", [])}
    rows = [
        {
            "k_i": f"{_ki(r):g}",
            "continuous loop (python-control) [%]": _continuous_overshoot(r),
            "paper's setting, 50 kHz from rest [%]": _overshoot(r),
            "1 kHz, filter charged [%]": charged.get(_ki(r), math.nan),
            "1 kHz, filter at rest [%]": rest.get(_ki(r), math.nan),
        }
        for r in paper
    ]
    causes: list[dict[str, Any]] = []
    for r in paper:
        for row in breakdown(_model_values(r), _ki(r), 1e-3):
            causes.append({"k_i": f"{_ki(r):g}", **row})
    return [
        "",
        "## Fig 10: the paper's setting, the 1 kHz drive and why they differ",
        "",
        "The paper's two methods (20-sim, LabVIEW) are continuous simulations started from rest. "
        "Figs 10/11 above come from `pid_speed_ki_sweep_paper.yaml`: the loop sampled at 50 kHz "
        "(T = T_f/50) with the derivative filter and the integrator at rest. Its overshoots are "
        "compared with the continuous closed loop computed apart (python-control on the motor's "
        "hand-written ODE, `servo_sim.analysis.pid_sampling`). The 1 kHz digital drive "
        "(`pid_speed_ki_sweep.yaml`, T = T_f) is a labelled variant; its filter starts charged to "
        "e(0) (the block PID: no kick) or at rest (`derivative_filter_start: rest`):",
        "",
        *_rows_table(rows),
        "",
        "At 1 kHz the op-amp bond-graph node (the zero-order-hold c2d of the circuit) and the "
        "block pid_controller differ by three sampling choices. Each is measured alone by "
        "switching that one rule of the block PID to the node's, in the same closed loop (a "
        "numpy loop on the exact ZOH motor that reproduces both nodes' runs to 1e-15 rad/s, "
        "`tests/test_pid_sampling.py`): the derivative kick (filter at rest), the integral rule "
        "(forward rectangles, the ZOH of 1/s) and the derivative's hold (ZOH passes the full "
        "k_d de/T_f at T = T_f, FOH 63 % of it):",
        "",
        *_rows_table(causes),
    ]


def _study_section(rep: Reproduction) -> list[str]:
    """The teaching figure and its explanation, with the numbers of the study."""
    study = rep.study
    if study is None:
        return []
    sign, sat = study.bounds["sign"], study.bounds["sat"]
    by = {(r.rate_hz, r.boundary_layer): r for r in study.runs}
    rates = sorted({r.rate_hz for r in study.runs})
    slow, fast = by[(rates[0], "sign")], by[(rates[-1], "sat")]
    loop = study.loop_max_period
    between = [
        r
        for r in study.runs
        if r.boundary_layer == "sat" and sat.max_stable_period < r.period < loop["sat"]
    ]
    limited = [r for r in between if r.steady_limit()[0] > 0.0]
    return [
        "",
        "## Digital Figs 17/18: why sliding mode chatters on a 1 kHz drive",
        "",
        "![fig18_digital_rates.png](fig18_digital_rates.png)",
        "",
        f"The law near s = 0 is linear, u = Ĵ w - g s (g = k_s = {sign.gain:g} V s/rad with "
        f"sign(s), g = k_s + k/phi = {sat.gain:.4g} V s/rad inside the sat(s/phi) layer), and "
        "it is held for one period T. Closed around the exact zero-order hold of the whole "
        "motor (current, speed, angle; Ĵ at its design value J_v), that sampled loop is "
        f"stable only for T < {loop['sign'] * 1e3:.3g} ms ({1 / loop['sign']:.0f} Hz) with "
        f"sign(s) and T < {loop['sat'] * 1e3:.3g} ms ({1 / loop['sat']:.0f} Hz) with "
        "sat(s/phi), where its spectral radius reaches 1. The first-order bound that neglects "
        "the inductance, "
        f"(2 J_v/b_v) artanh(b_v/g) = {sign.max_stable_period * 1e3:.3g} and "
        f"{sat.max_stable_period * 1e3:.3g} ms, is shorter: the current's lag softens each held "
        f"step. The study runs {len(rates)} rates from {rates[0] / 1e3:g} to "
        f"{rates[-1] / 1e3:g} kHz (the R20 preferred numbers, log-spaced) with each switching "
        "function; a run counts as chattering when it is at the limit after the transient. "
        f"With sign(s) the switching gain k = {study.k:g} V alone exceeds the "
        f"{study.v_max:g} V limit at every rate, so u is bang-bang: {slow.label} is at the "
        f"limit {slow.metrics['time_at_limit']:.3g} s of {slow.metrics['duration']:.3g} s with "
        f"TV(u)/T = {slow.metrics['chattering']:.3g} V/s. Of the sat(s/phi) runs between the "
        f"two bounds ({', '.join(r.label for r in between) or 'none'}), which only the "
        f"first-order bound calls unstable, {len(limited)} of {len(between)} reach the limit "
        "after the transient. "
        f"Inside both bounds u is smooth ({fast.label}: max |u| = "
        f"{fast.metrics['max_abs_voltage']:.3g} V, TV(u)/T = {fast.metrics['chattering']:.3g} "
        "V/s): that is the default `arsmc_motor`, and `arsmc_motor_1khz.yaml` the chattering "
        "drive (these runs are in-process).",
        "",
        *_rows_table(table_rows(study)),
    ]


def _motor_regime_section(rep: Reproduction) -> list[str]:
    """Figs 17/18: which regime the law ran in, and how it changes with phi and with sign(s)."""
    cases = {
        "sat(s/phi), phi = 0.5 rad/s (the figures)": "arsmc_motor",
        "sat(s/phi), phi = 0.05 rad/s": "arsmc_motor_phi005",
        "sign(s) (eq 15)": "arsmc_motor_sign",
    }
    rows = []
    for label, name in cases.items():
        run = rep.runs[name][0]
        rows.append({"law": label, **claims.regime(run.table, run.info["controller"]["gains"])})
    return [
        "",
        "Which regime produced the smooth u: after 2 s, time with |s| beyond the boundary layer, "
        "time with J_hat at a bound, and the drive's numbers, for the figures' layer, a layer "
        "ten times thinner and eq 15's sign(s), all at 10 kHz on the same motor (in-process). "
        "Inside the layer the law is linear, u = J_hat w - (k_s + k/phi) s; with sign(s) the "
        "switching gain k = 15.01 V exceeds the 12 V limit and u is bang-bang:",
        "",
        *_rows_table(rows),
    ]


def _readings_section(rep: Reproduction) -> list[str]:
    """The motor's readings side by side (docs/physics.md), with the runs' Figs 17/18 length."""
    from servo_sim.analysis.readings import all_readings, report_rows

    duration = float(rep.runs["arsmc_motor"][0].table["t"][-1])
    return [
        "",
        "## Readings of the motor",
        "",
        "The paper's eqs (1)-(2) read four ways (docs/physics.md); every figure above uses the "
        "default. Open loop and Fig 10 (continuous, from rest) from each plant's bond-graph "
        "transfer function with python-control; Figs 17/18 from an in-process run of "
        f"arsmc_motor.yaml ({duration:g} s) on that plant. The printed equations behave like the "
        "physical motor; counting the back-EMF damping twice halves gain and time constant.",
        "",
        *_rows_table(report_rows(all_readings(duration))),
    ]


def write_report(rep: Reproduction) -> Path:
    """``REPORT.md``: figures, metrics tables and the claims with their criteria and numbers."""
    lines = [
        "# The paper reproduced",
        "",
        "Generated by `servo-sim reproduce`. Each claim of the paper (and ours, marked) is stated "
        "with the quantitative criterion that decides it and what these runs measured; "
        "tests/test_claims.py runs every criterion on a configuration where its claim is false "
        "and checks that it says false; the last column names that configuration.",
        "",
        "## Claims",
        "",
        "| figure | the paper says | criterion | holds | measured | false on |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for c in rep.claims:
        verdict = "true" if c.holds else "false"
        cells = (c.figure, c.claim, c.criterion, verdict, c.measured, c.false_on or "-")
        lines.append("| " + " | ".join(_cell(x) for x in cells) + " |")
    lines += _readings_section(rep)
    motor_note = (
        "Read as the paper describes it (docs/controllers.md): 10 kHz, near continuous for "
        "these gains, sat(s/phi) with phi = 0.5 rad/s for 'with saturation', the 12 V drive "
        "limit kept. This 10 s run is in-process (100k lockstep steps, about 2.5 min through "
        "ROS on two cores); `arsmc_motor_ros` runs its first part through ROS and the claim "
        "'same samples' compares the two."
    )
    sections = (
        (
            "Fig 10/11: PID speed loop, k_i swept",
            "pid_speed_ki_sweep",
            ("fig10_pid_ki_sweep.png", "fig11_pid_phase.png"),
            "",
        ),
        ("Fig 13: simple SMC on the general model", "smc_general", ("fig13_smc_tracking.png",), ""),
        (
            "Fig 14/15: ARSMC on the general model",
            "arsmc_general",
            ("fig14_arsmc_tracking.png", "fig15_arsmc_control.png", "fig15_arsmc_inertia.png"),
            "",
        ),
        (
            "Fig 17/18: ARSMC on the real motor",
            "arsmc_motor",
            (
                "fig17_arsmc_motor_tracking.png",
                "fig18_arsmc_motor_control.png",
                "fig18_arsmc_motor_inertia.png",
            ),
            motor_note,
        ),
        ("Bond graph vs ODE", "open_loop_bond_graph", ("bond_graph_vs_ode.png",), ""),
    )
    for title, scenario, files, note in sections:
        lines += ["", f"## {title}", ""]
        if note:
            lines += [note, ""]
        lines += [f"![{f}]({f})" for f in files if f in rep.figures]
        table = {r.name: run_metrics(r) for r in rep.runs[scenario]}
        lines += ["", "```", format_table(table), "```"]
        if scenario == "pid_speed_ki_sweep":
            lines += _pid_start_section(rep)
        if scenario == "arsmc_motor":
            lines += _motor_regime_section(rep)
            lines += _study_section(rep)
    lines += load_step.report_section(rep.runs) + student_study.report_section()
    path = rep.out / "REPORT.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def reproduce(
    out: Path,
    overwrite: bool = False,
    in_process: bool = False,
    quick: bool = False,
    progress: bool = True,
) -> Reproduction:
    """Run every scenario and the digital study, draw the figures and write REPORT.md.

    The in-process runs, the study's runs and the figures are spread over the cores
    (:mod:`servo_sim.tools.parallel`); the outputs are the same as one after the other.
    """
    from servo_sim.tools import reproduce_bond_graph as bond

    exps = _experiments(quick, in_process)
    bond_exps = bond.experiments(quick)
    out = prepare_output(out, overwrite, marker="REPORT.md")
    rep = Reproduction(out=out)
    every = {**exps, **bond_exps}
    forced = IN_PROCESS | bond.IN_PROCESS
    through_ros = {} if in_process else {n: g for n, g in every.items() if n not in forced}
    local = {n: g for n, g in every.items() if n not in through_ros}
    kis = [float(e.controllers[0].gains["ki"]) for e in exps["pid_speed_ki_sweep"]]
    with executor() as pool:
        pool.submit(int).result()  # the workers fork now, before a ROS run loads rclpy here
        runs = _run_all(through_ros, out, False, progress, pool) if through_ros else {}
        figures = FigureQueue(out, pool)
        # The study's runs first (Figs 17/18 wait for them), then the in-process runs, longest
        # first, then the drawings and the checks that need no run; each figure is submitted
        # as soon as its runs are done.
        study = submit_study(
            pool,
            paths.config_dir() / "experiments" / "arsmc_motor.yaml",
            duration=QUICK_STUDY_DURATION if quick else None,
            shared=exps["arsmc_motor"][0],  # its 10 kHz sat case is the Figs 17/18 run
        )
        later: dict[str, Any] = {}

        def on_scenario(name: str, group: list[LoadedRun]) -> None:
            if name in exps:
                figures.add(name, group)
            if name == "arsmc_motor":
                motor = group[0]
                rep.study = study(shared=(motor.table, motor.info, run_metrics(motor)))
                figures.add_study(rep.study)
            later["section"].add(name, group)

        def then() -> None:
            later["drawings"] = bond.submit_drawings(pool, out)
            later["section"] = bond.Section(pool, out, kis)
            for name, group in runs.items():  # the runs through ROS, done before
                on_scenario(name, group)

        runs.update(_run_all(local, out, True, progress, pool, forced, on_scenario, then))
        rep.runs = {name: runs[name] for name in exps}
        rep.figures = figures.results()
        rep.claims = evaluate_claims(rep.runs, rep.study)
        rep.report = write_report(rep)
        bond.extend(rep, {name: runs[name] for name in bond_exps}, later["section"])
        for future in later["drawings"]:
            future.result()
    return rep
