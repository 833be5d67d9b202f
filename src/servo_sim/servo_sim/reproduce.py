"""``servo-sim reproduce``: the paper's figures from real runs, with its claims checked.

Runs the scenarios of Figs 10, 11, 13, 14, 15, 17 and 18 (through ROS processes by default),
the bond-graph-versus-ODE comparison of section 3 ("the results of the two methods are the
same"), draws the figures, and writes ``REPORT.md``: each figure, its metrics, and each claim of
the paper next to what was measured, judged true or false with the numbers.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from motor_sim import nodes
from servo_sim import paths, plots
from servo_sim.experiment import Experiment, load_experiments
from servo_sim.metrics import compute_metrics, format_table
from servo_sim.progress import Progress
from servo_sim.run_files import prepare_output
from servo_sim.runs import LoadedRun, load_run, write_summary

FIGURES = (
    "fig10_pid_ki_sweep.png",
    "fig11_pid_phase.png",
    "fig13_smc_tracking.png",
    "fig14_arsmc_tracking.png",
    "fig15_arsmc_control.png",
    "fig17_arsmc_motor_tracking.png",
    "fig18_arsmc_motor_control.png",
    "bond_graph_vs_ode.png",
)

#: Scenario -> (experiment file, overrides). The comparison runs the open-loop step twice.
SCENARIOS: dict[str, tuple[str, dict[str, Any]]] = {
    "pid_speed_ki_sweep": ("pid_speed_ki_sweep.yaml", {}),
    "smc_general": ("smc_general.yaml", {}),
    "arsmc_general": ("arsmc_general.yaml", {}),
    "arsmc_motor": ("arsmc_motor.yaml", {}),
    "open_loop_bond_graph": ("open_loop_step.yaml", {"plant.plant_equations": "bond_graph"}),
    "open_loop_ode": ("open_loop_step.yaml", {"plant.plant_equations": "ode"}),
}
QUICK_DURATION = {"smc_general": 3.0, "arsmc_general": 3.0, "arsmc_motor": 3.0}


@dataclass
class Claim:
    """One statement of the paper and what the runs show."""

    figure: str
    claim: str
    holds: bool
    measured: str


@dataclass
class Reproduction:
    """What ``reproduce`` produced."""

    out: Path
    figures: dict[str, plots.PlotResult] = field(default_factory=dict)
    claims: list[Claim] = field(default_factory=list)
    runs: dict[str, list[LoadedRun]] = field(default_factory=dict)
    report: Path | None = None


def _experiments(quick: bool) -> dict[str, list[Experiment]]:
    config = paths.config_dir() / "experiments"
    found = {}
    for name, (file, overrides) in SCENARIOS.items():
        extra = dict(overrides)
        if quick and name in QUICK_DURATION:
            extra["duration"] = QUICK_DURATION[name]
        found[name] = load_experiments(config / file, extra)
    return found


def _run_all(
    exps: dict[str, list[Experiment]], out: Path, in_process: bool, progress: bool
) -> dict[str, list[LoadedRun]]:
    from servo_sim.inprocess import run_in_process
    from servo_sim.run import run_experiment

    total = sum(e.duration for group in exps.values() for e in group)
    bar = Progress(total, enabled=progress, label="reproduce (simulated time)")
    done = 0.0
    runs: dict[str, list[LoadedRun]] = {}
    for name, group in exps.items():
        runs[name] = []
        for exp in group:
            target = out / "runs" / name / (exp.variant or "run")

            def on_progress(t: float, base=done) -> None:
                return bar.update(base + t)

            if in_process:
                result = run_in_process(exp, target, progress=False, on_progress=on_progress)
            else:
                result = run_experiment(exp, target, progress=False, on_progress=on_progress)
            done += exp.duration
            bar.update(done)
            run = load_run(result.out)
            write_summary(run, compute_metrics(run.table, run.info))
            runs[name].append(run)
    bar.close()
    return runs


def _labelled(runs: list[LoadedRun]) -> list[plots.Run]:
    labels = plots.legend_labels([r.info for r in runs]) if len(runs) > 1 else [runs[0].name]
    return [(label, r.table, r.info) for label, r in zip(labels, runs, strict=True)]


def _after(run: LoadedRun, t0: float) -> np.ndarray:
    return run.table["t"] >= t0


def _max_abs(values: np.ndarray, mask: np.ndarray) -> float:
    return float(np.nanmax(np.abs(values[mask])))


def evaluate_claims(runs: dict[str, list[LoadedRun]]) -> list[Claim]:
    """The paper's claims for each figure, judged on the recorded runs."""
    claims: list[Claim] = []
    pid = runs["pid_speed_ki_sweep"]
    ki = [r.info["controller"]["gains"]["ki"] for r in pid]
    overshoot = [compute_metrics(r.table, r.info)["overshoot"] or 0.0 for r in pid]
    claims.append(
        Claim(
            "Fig 10",
            "The overshoot of the step response increases with k_i (k_p = 1, k_d = 0.01).",
            all(b > a for a, b in itertools.pairwise(overshoot)),
            ", ".join(f"k_i = {k:g}: {o:.2f} %" for k, o in zip(ki, overshoot, strict=True)),
        )
    )
    final_e = [abs(float(r.table["error"][-1])) for r in pid]
    final_de = [abs(float(r.table["error_rate"][-1])) for r in pid]
    claims.append(
        Claim(
            "Fig 11",
            "All e / e-dot trajectories converge to the origin.",
            max(final_e) < 1e-3 and max(final_de) < 1e-2,
            f"largest final |e| = {max(final_e):.2e} V, |e'| = {max(final_de):.2e} V/s",
        )
    )
    excursion = [float(-np.nanmin(r.table["error"])) for r in pid]
    claims.append(
        Claim(
            "Fig 11",
            "The error excursion increases with k_i (the paper: 'the position error "
            "increases with k_i'; for this speed loop, the overshoot of e past zero).",
            all(b > a for a, b in itertools.pairwise(excursion)),
            ", ".join(f"k_i = {k:g}: {x:.3f} V" for k, x in zip(ki, excursion, strict=True)),
        )
    )

    smc, arsmc = runs["smc_general"][0], runs["arsmc_general"][0]
    e_smc = _max_abs(smc.table["theta"] - smc.table["theta_ref"], _after(smc, 2.0))
    e_arsmc = _max_abs(arsmc.table["theta"] - arsmc.table["theta_ref"], _after(arsmc, 2.0))
    w_smc = _max_abs(smc.table["omega"] - smc.table["omega_ref"], _after(smc, 2.0))
    w_arsmc = _max_abs(arsmc.table["omega"] - arsmc.table["omega_ref"], _after(arsmc, 2.0))
    claims.append(
        Claim(
            "Fig 13",
            "The simple SMC tracks sin t unsatisfactorily, speed especially, even from "
            "the right initial speed (it is worse than the ARSMC of Fig 14).",
            e_smc > e_arsmc and w_smc > w_arsmc,
            f"max |e| after 2 s: SMC {e_smc:.3g} rad vs ARSMC {e_arsmc:.3g} rad; speed error "
            f"SMC {w_smc:.3g} vs ARSMC {w_arsmc:.3g} rad/s",
        )
    )
    claims.append(
        Claim(
            "Fig 14",
            "The ARSMC tracks position and speed well (|e| < 1e-3 rad after 2 s).",
            e_arsmc < 1e-3,
            f"max |e| after 2 s = {e_arsmc:.3g} rad",
        )
    )
    j_hat = arsmc.table["inertia_estimate"]
    gains = arsmc.info["controller"]["gains"]
    within = bool(np.all((j_hat >= gains["inertia_min"]) & (j_hat <= gains["inertia_max"])))
    u_general = float(np.nanmax(np.abs(arsmc.table["voltage_command"])))
    claims.append(
        Claim(
            "Fig 15",
            "The projection keeps J_hat within [J_min, J_max], which bounds u.",
            within,
            f"J_hat in [{np.nanmin(j_hat):.3f}, {np.nanmax(j_hat):.3f}] within "
            f"[{gains['inertia_min']}, {gains['inertia_max']}]; max |u| = {u_general:.1f}",
        )
    )

    motor = runs["arsmc_motor"][0]
    e_motor = np.abs(motor.table["theta"] - motor.table["theta_ref"])
    reached = motor.table["t"][np.argmax(e_motor < 0.05)] if np.any(e_motor < 0.05) else np.inf
    claims.append(
        Claim(
            "Fig 17",
            "On the real motor the position tracks the ideal one within a short time.",
            bool(reached < 1.0),
            f"|e| < 0.05 rad from t = {reached:.3f} s; max |e| after 2 s = "
            f"{_max_abs(e_motor, _after(motor, 2.0)):.3g} rad",
        )
    )
    u_motor = float(np.nanmax(np.abs(motor.table["voltage"])))
    v_max = motor.info["parameters"][nodes.PLANT].get("voltage_max", 12.0)
    claims.append(
        Claim(
            "Fig 18",
            "With saturation the motor's control signal is smaller than Fig 15's.",
            u_motor <= v_max and u_motor < u_general,
            f"max |u| = {u_motor:.2f} V (limit {v_max:g} V) vs {u_general:.1f} in Fig 15",
        )
    )

    bg, ode = runs["open_loop_bond_graph"][0], runs["open_loop_ode"][0]
    scale = float(np.nanmax(np.abs(ode.table["omega"])))
    diff = float(np.nanmax(np.abs(bg.table["omega"] - ode.table["omega"])))
    claims.append(
        Claim(
            "Section 3",
            "The bond graph and the ODE give the same simulation.",
            diff <= 1e-9 * scale,
            f"max |omega_BG - omega_ODE| = {diff:.2e} rad/s ({diff / scale:.1e} of the peak)",
        )
    )
    return claims


def draw_figures(runs: dict[str, list[LoadedRun]], out: Path) -> dict[str, plots.PlotResult]:
    """The figure files of the reproduction."""
    pid = _labelled(runs["pid_speed_ki_sweep"])
    figs = {
        "fig10_pid_ki_sweep.png": plots.plot_time_response(pid, out / "fig10_pid_ki_sweep.png"),
        "fig11_pid_phase.png": plots.plot_phase_portrait(pid, out / "fig11_pid_phase.png"),
    }
    for name, tracking, control in (
        ("smc_general", "fig13_smc_tracking.png", None),
        ("arsmc_general", "fig14_arsmc_tracking.png", "fig15_arsmc_control.png"),
        ("arsmc_motor", "fig17_arsmc_motor_tracking.png", "fig18_arsmc_motor_control.png"),
    ):
        run = _labelled(runs[name])
        figs[tracking] = plots.plot_time_response(run, out / tracking)
        if control:
            figs[control] = plots.plot_control(run, out / control)
            inertia = control.replace("control", "inertia")
            figs[inertia] = plots.plot_inertia_estimate(run, out / inertia)
    bg, ode = runs["open_loop_bond_graph"][0], runs["open_loop_ode"][0]
    figs["bond_graph_vs_ode.png"] = plots.plot_comparison(
        bg.table["t"],
        bg.table["omega"],
        ode.table["omega"],
        ("bond graph", "ODE"),
        out / "bond_graph_vs_ode.png",
        ylabel="ω [rad/s]",
        title="Open-loop 6 V step: bond-graph-derived vs hand-written ODE plant",
    )
    return figs


def write_report(rep: Reproduction) -> Path:
    """``REPORT.md``: figures, metrics tables and the claims with what was measured."""
    lines = [
        "# The paper reproduced",
        "",
        "Generated by `servo-sim reproduce`. Each claim of the paper is stated next to what "
        "these runs measured.",
        "",
        "## Claims",
        "",
        "| figure | the paper says | holds | measured |",
        "| --- | --- | --- | --- |",
    ]
    for c in rep.claims:
        lines.append(
            f"| {c.figure} | {c.claim} | {'true' if c.holds else 'false'} | {c.measured} |"
        )
    sections = (
        (
            "Fig 10/11: PID speed loop, k_i swept",
            "pid_speed_ki_sweep",
            ("fig10_pid_ki_sweep.png", "fig11_pid_phase.png"),
        ),
        ("Fig 13: simple SMC on the general model", "smc_general", ("fig13_smc_tracking.png",)),
        (
            "Fig 14/15: ARSMC on the general model",
            "arsmc_general",
            ("fig14_arsmc_tracking.png", "fig15_arsmc_control.png", "fig15_arsmc_inertia.png"),
        ),
        (
            "Fig 17/18: ARSMC on the real motor",
            "arsmc_motor",
            (
                "fig17_arsmc_motor_tracking.png",
                "fig18_arsmc_motor_control.png",
                "fig18_arsmc_motor_inertia.png",
            ),
        ),
        ("Bond graph vs ODE", "open_loop_bond_graph", ("bond_graph_vs_ode.png",)),
    )
    for title, scenario, files in sections:
        lines += ["", f"## {title}", ""]
        lines += [f"![{f}]({f})" for f in files if f in rep.figures]
        table = {r.name: compute_metrics(r.table, r.info) for r in rep.runs[scenario]}
        lines += ["", "```", format_table(table), "```"]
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
    """Run every scenario, draw the figures and write REPORT.md into ``out``."""
    exps = _experiments(quick)
    out = prepare_output(out, overwrite, marker="REPORT.md")
    rep = Reproduction(out=out)
    rep.runs = _run_all(exps, out, in_process, progress)
    rep.figures = draw_figures(rep.runs, out)
    rep.claims = evaluate_claims(rep.runs)
    rep.report = write_report(rep)
    return rep
