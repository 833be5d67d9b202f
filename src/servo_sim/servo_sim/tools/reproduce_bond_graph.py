"""The paper's two contributions in ``servo-sim reproduce``: controllers as bond graphs.

Draws Figs 4 (the block diagram derived from the motor's causal bond graph), 8 (op-amp PID),
9 (the whole speed loop) and 16 (ARSMC), runs the Fig 10 sweep with the op-amp PID node and
Figs 17/18 with the bond-graph ARSMC node, and appends to REPORT.md the measured equality of
bond graph and block form: symbolic, continuous closed loop and sampled, plus the difference of
the sampled op-amp PID to the block pid_controller (a sampling rule, tabulated, not hidden).
"""

from __future__ import annotations

from concurrent.futures import Executor, Future
from pathlib import Path
from typing import Any

import numpy as np

from servo_sim import paths
from servo_sim.analysis.loaded_run import run_metrics
from servo_sim.experiment import Experiment, load_experiments

#: Scenario -> experiment file; the block-form runs they are compared with come from reproduce.
SCENARIOS = {
    "pid_speed_bond_graph": "pid_speed_bond_graph_paper.yaml",
    "arsmc_motor_bond_graph": "arsmc_motor_bond_graph.yaml",
}
QUICK_DURATION = {"arsmc_motor_bond_graph": 3.0}
#: The 10 kHz ARSMC and the 50 kHz op-amp PID run in-process, as reproduce runs their block
#: twins (100 000 and 60 000 lockstep steps).
IN_PROCESS = frozenset({"arsmc_motor_bond_graph", "pid_speed_bond_graph"})
#: "The results of the two methods are the same" on the shipped Fig 10: max |omega_node -
#: omega_block| over the step, rad/s (1 % of the 1 rad/s step; 1 kHz gives 0.44).
SAME_RESULT_TOLERANCE = 0.01
DRAWINGS = {
    "fig04_block_diagram.png": ("dc_motor", True),
    "fig08_pid_opamp.png": ("pid_opamp", False),
    "fig09_pid_speed_loop.png": ("pid_speed_loop", False),
    "fig16_arsmc_loop.png": ("arsmc_loop", False),
}
FIGURES = (*DRAWINGS, "fig10_pid_bond_graph.png", "fig17_arsmc_bond_graph.png")
KP, KD, T = 1.0, 0.01, 1e-3  # the gains of Fig 10 (k_i swept)


def _draw_model(out: Path, file: str) -> None:
    from motor_sim.bondgraph import load_model, render_png
    from motor_sim.bondgraph.block_diagram import render_block_diagram

    name, block = DRAWINGS[file]
    model = load_model(paths.config_dir() / "models" / f"{name}.yaml")
    (render_block_diagram if block else render_png)(model, out / file)


def submit_drawings(pool: Executor, out: Path) -> list[Future]:
    """Draw Figs 4, 8, 9 and 16 from their model files, one task of ``pool`` each."""
    return [pool.submit(_draw_model, out, file) for file in DRAWINGS]


def experiments(quick: bool) -> dict[str, list[Experiment]]:
    """The bond-graph controller scenarios (shortened with ``quick``)."""
    config = paths.config_dir() / "experiments"
    return {
        name: load_experiments(
            config / file,
            {"duration": QUICK_DURATION[name]} if quick and name in QUICK_DURATION else {},
        )
        for name, file in SCENARIOS.items()
    }


def _symbolic_pid_difference() -> Any:
    import sympy as sp

    from motor_sim.bondgraph import derive_symbolic, load_model
    from motor_sim.bondgraph.transfer import S, symbolic_transfer_function

    model = load_model(paths.config_dir() / "models" / "pid_opamp.yaml")
    p = derive_symbolic(model).parameters
    block = p["k_p"] + p["k_i"] / S + p["k_d"] * S / (p["derivative_time_constant"] * S + 1)
    return sp.simplify(symbolic_transfer_function(model, "error", "u") - block)


def _block_loop(ki: float, values: dict[str, float]) -> tuple[np.ndarray, ...]:
    """Continuous block-form loop (hand-written motor ODE, PID with filter, tach): A, B, C."""
    from motor_sim.ode import dc_motor_ode

    m = dc_motor_ode(values)
    kt = values["tach_constant"]
    am, bm, cw = m.A, m.B[:, [0]], m.C[[m.output_index("omega")], :]
    n = am.shape[0]
    de = -kt * cw
    a = np.zeros((n + 2, n + 2))
    a[:n, :n] = am + bm @ ((KP + KD / T) * de)
    a[:n, n] = bm[:, 0] * ki
    a[:n, n + 1] = -bm[:, 0] * KD / T
    a[n, :n], a[n + 1, :n], a[n + 1, n + 1] = de[0], de[0] / T, -1.0 / T
    b = np.zeros((n + 2, 1))
    b[:n, 0], b[n, 0], b[n + 1, 0] = bm[:, 0] * (KP + KD / T), 1.0, 1.0 / T
    c = np.zeros((1, n + 2))
    c[0, :n] = cw
    return a, b, c


def _continuous_loop_difference(ki: float) -> tuple[float, float]:
    """Max |omega_BG - omega_block| of the unit step over 0.3 s (1 ms grid), and the overshoot."""
    from motor_sim import models
    from motor_sim.bondgraph import load_model
    from motor_sim.integrator import ExactStepper
    from motor_sim.statespace import StateEquations

    path = paths.config_dir() / "models" / "pid_speed_loop.yaml"
    model = load_model(path)
    eqs = models.equations(path, {"k_i": ki})  # derived once, then from the model cache
    a, b, c = _block_loop(ki, model.resolve_values({"k_i": ki}))
    block = StateEquations(("x",) * len(a), ("v",), ("w",), a, b, c, np.zeros((1, 1)))
    u = np.zeros(len(eqs.input_names))
    u[eqs.input_index("v_ref")] = 1.0
    bg, bl = ExactStepper(eqs, 1e-3), ExactStepper(block, 1e-3)
    x, z = np.zeros(eqs.n_states), np.zeros(len(a))
    worst, peak = 0.0, 0.0
    for _ in range(300):
        x, z = bg.step(x, u), bl.step(z, np.ones(1))
        w = eqs.outputs(x, u)[eqs.output_index("omega")]
        worst, peak = max(worst, abs(w - (c @ z)[0])), max(peak, w)
    return worst, 100.0 * (peak - 1.0)


def _zoh_block_pid(ki: float, errors: np.ndarray, period: float) -> np.ndarray:
    from scipy.signal import cont2discrete

    mats = (
        np.array([[0.0, 0.0], [0.0, -1.0 / T]]),
        np.array([[1.0], [1.0 / T]]),
        np.array([[ki, -KD / T]]),
        np.array([[KP + KD / T]]),
    )
    phi, gamma, c, d, _ = cont2discrete(mats, period, method="zoh")
    z, out = np.zeros(2), np.empty(len(errors))
    for k, e in enumerate(errors):
        if k:
            z = phi @ z + gamma[:, 0] * errors[k - 1]
        out[k] = (c @ z)[0] + d[0, 0] * e
    return out


def _arsmc_replay(run) -> float:
    """Max |u_BG - u_arsmc.py| with the run's measurements fed to the block law (same rule)."""
    from controllers.base import Measurement, Reference
    from controllers.registry import make_law

    block_gains = load_experiments(paths.config_dir() / "experiments" / "arsmc_motor.yaml")[0]
    law = make_law("arsmc", block_gains.controllers[0].gains)
    tab = run.table
    worst = 0.0
    for k, t in enumerate(tab["t"]):
        m = Measurement(tab["theta"][k], tab["omega"][k])
        r = Reference(tab["theta_ref"][k], tab["omega_ref"][k], tab["accel_ref"][k])
        worst = max(worst, abs(law.update(t, m, r) - tab["voltage_command"][k]))
    return worst


def _plots(out: Path, runs: dict[str, list], block: dict[str, list]) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from servo_sim.analysis.plots import envelope

    fig = Figure(figsize=(8, 5), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for k, (bg, bl) in enumerate(
        zip(runs["pid_speed_bond_graph"], block["pid_speed_ki_sweep"], strict=True)
    ):
        ki = bl.info["controller"]["gains"]["ki"]
        colour = f"C{k}"
        ax.plot(
            bg.table["t"], bg.table["omega"], color=colour, label=f"op-amp PID node, k_i={ki:g}"
        )
        ax.plot(
            bl.table["t"],
            bl.table["omega"],
            color=colour,
            ls="--",
            lw=1,
            label=f"block pid_controller, k_i={ki:g}",
        )
    ax.set_xlabel("t (s)")
    ax.set_ylabel("omega (rad/s)")
    ax.set_title("Fig 10 with the op-amp PID bond graph (solid) and the block PID (dashed)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "fig10_pid_bond_graph.png")

    fig = Figure(figsize=(8, 5), dpi=120)
    FigureCanvasAgg(fig)
    top, bottom = fig.subplots(2, 1, sharex=True)
    bg, bl = runs["arsmc_motor_bond_graph"][0], block["arsmc_motor"][0]
    bg_t, bl_t = bg.table["t"], bl.table["t"]
    top.plot(*envelope(bg_t, bg.table["theta_ref"]), color="k", lw=1, label="theta_d")
    top.plot(*envelope(bg_t, bg.table["theta"]), color="C0", label="bond-graph ARSMC")
    top.plot(*envelope(bl_t, bl.table["theta"]), color="C1", ls="--", label="arsmc_controller")
    top.set_ylabel("theta (rad)")
    top.legend(fontsize=7)
    bottom.plot(*envelope(bg_t, bg.table["voltage"]), color="C0", label="bond-graph ARSMC")
    bottom.plot(*envelope(bl_t, bl.table["voltage"]), color="C1", ls="--", lw=0.8, label="block")
    bottom.set_ylabel("voltage (V)")
    bottom.set_xlabel("t (s)")
    bottom.legend(fontsize=7)
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    top.set_title("Figs 17/18 with the ARSMC bond graph of Fig 16")
    fig.tight_layout()
    fig.savefig(out / "fig17_arsmc_bond_graph.png")


#: The runs the section's figures draw: the bond-graph nodes' and the block laws' they match.
PLOTTED = ("pid_speed_bond_graph", "arsmc_motor_bond_graph", "pid_speed_ki_sweep", "arsmc_motor")


class Section:
    """The section's work in ``pool``, each task submitted as soon as what it needs is there:
    the symbolic and continuous checks at once (they need no run), the replay of the ARSMC run
    and the two figures when their runs are done (:meth:`add`), so it overlaps the other runs."""

    def __init__(self, pool: Executor, out: Path, kis: list[float]) -> None:
        self._pool, self._out = pool, out
        self.kis = kis
        self.symbolic = pool.submit(_symbolic_pid_difference)
        self.continuous = [pool.submit(_continuous_loop_difference, ki) for ki in kis]
        self.replay: Future | None = None
        self.plotted: Future | None = None
        self._runs: dict[str, list] = {}

    def add(self, name: str, runs: list) -> None:
        """The runs of scenario ``name`` are done (again: nothing more)."""
        if name in self._runs:
            return
        self._runs[name] = runs
        if name == "arsmc_motor_bond_graph":
            self.replay = self._pool.submit(_arsmc_replay, runs[0])
        if self.plotted is None and all(n in self._runs for n in PLOTTED):
            bond = {n: self._runs[n] for n in SCENARIOS}
            block = {n: self._runs[n] for n in PLOTTED if n not in SCENARIOS}
            self.plotted = self._pool.submit(_plots, self._out, bond, block)


def extend(rep, runs: dict[str, list], section: Section) -> None:
    """Append the section of the bond-graph controller runs ``runs`` (of :func:`experiments`)
    to ``rep``: their figures, the equality claims and tables (``section``'s results)."""
    from servo_sim.tools.reproduce import Claim

    rep.runs.update(runs)
    for name in PLOTTED:  # for a caller that did not hand them over as they finished
        section.add(name, rep.runs[name])
    pairs = list(zip(runs["pid_speed_bond_graph"], rep.runs["pid_speed_ki_sweep"], strict=True))
    kis = [float(bl.info["controller"]["gains"]["ki"]) for _, bl in pairs]
    if kis != section.kis:
        raise ValueError(f"the continuous checks ran for k_i {section.kis}, the runs have {kis}")
    continuous = section.continuous
    arsmc = section.replay.result()
    lines = ["", "## Controllers as bond graphs (Figs 4, 8, 9, 16)", ""]
    lines += [f"![{f}]({f})" for f in FIGURES]
    difference = section.symbolic.result()
    claims = [
        Claim(
            "Fig 8",
            "the op-amp circuit is the PID controller (with the 1 ms D filter)",
            difference == 0,
            f"sympy: H_BG(s) - (k_p + k_i/s + k_d s/(T s + 1)) = {difference}",
            "the symbolic difference simplifies to 0",
            false_on="a changed op-amp resistor (tests/test_bondgraph_signals.py)",
        ),
    ]
    rows = [
        "| k_i | continuous loop: max abs(omega_BG - omega_block) | continuous overshoot | "
        "sampled op-amp PID vs c2d-zoh block PID: max abs(du) | op-amp node overshoot | "
        "block pid_controller overshoot | max abs(omega_node - omega_block PID) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    worst_cont = worst_sampled = worst_shipped = 0.0
    for (bg, bl), ki, loop in zip(pairs, kis, continuous, strict=True):
        cont, over = loop.result()
        errors = bg.table["omega_ref"] - bg.table["tach_voltage"]
        period = float(bg.info["parameters"]["motor_sim"]["period"])
        zoh = _zoh_block_pid(ki, errors, period)
        sampled = float(np.max(np.abs(bg.table["voltage_command"] - zoh)))
        worst_cont, worst_sampled = max(worst_cont, cont), max(worst_sampled, sampled)
        m_bg, m_bl = run_metrics(bg), run_metrics(bl)
        dw = float(np.max(np.abs(bg.table["omega"] - bl.table["omega"])))
        worst_shipped = max(worst_shipped, dw)
        rows.append(
            f"| {ki:g} | {cont:.1e} rad/s | {over:.1f} % | {sampled:.1e} V | "
            f"{m_bg['overshoot']:.1f} % | {m_bl['overshoot']:.1f} % | {dw:.3f} rad/s |"
        )
    claims.append(
        Claim(
            "Fig 9/10",
            "the bond-graph speed loop gives the same results as the block form",
            worst_cont <= 1e-9 and worst_sampled <= 1e-11,
            f"continuous max abs(d omega) {worst_cont:.1e} rad/s; sampled (same zoh rule) "
            f"max abs(du) {worst_sampled:.1e} V",
            "continuous loops within 1e-9 rad/s and the sampled controllers within 1e-11 V, "
            "for every k_i of Fig 10",
            false_on="a wrong plant model (tests/test_bondgraph_signals.py)",
        )
    )
    claims.append(
        Claim(
            "Fig 10",
            "the results of the two methods are the same: the op-amp bond-graph PID node and "
            "the block pid_controller give the shipped Fig 10",
            worst_shipped <= SAME_RESULT_TOLERANCE,
            f"max abs(omega_node - omega_block) = {worst_shipped:.2g} rad/s over the four k_i "
            "(50 kHz from rest)",
            f"max abs(omega_node - omega_block) <= {SAME_RESULT_TOLERANCE:g} rad/s for every k_i",
            false_on="the 1 kHz drives (0.44 rad/s, tests/test_pid_sampling.py)",
        )
    )
    claims.append(
        Claim(
            "Fig 16-18",
            "the ARSMC drawn as a bond graph (MTF gain, R and I) is the ARSMC",
            arsmc <= 1e-11,
            f"replayed into controllers/arsmc.py (same gains, same update order): "
            f"max abs(du) {arsmc:.1e} V",
            "the block law fed the bond-graph run's measurements gives its commands within 1e-11 V",
            false_on="another gain (tests/test_arsmc_bond_graph.py)",
        )
    )
    rep.claims.extend(claims)
    lines += [
        "",
        "| figure | claim | criterion | holds | measured | false on |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    lines += [
        f"| {c.figure} | {c.claim} | {c.criterion} | {'true' if c.holds else 'false'} | "
        f"{c.measured} | {c.false_on or '-'} |"
        for c in claims
    ]
    lines += [
        "",
        "Fig 10 with the op-amp PID node next to the block PID, both at the paper's setting "
        "(50 kHz, from rest). The node samples the op-amp circuit by the zero-order-hold rule "
        "(the exact c2d of the circuit); pid_controller integrates by backward rectangles and "
        "filters its derivative exactly for a first-order hold. Both are sampled versions of "
        "the same continuous controller; at T = T_f/50 the rules differ by the last column, at "
        "1 kHz by 0.44 rad/s (the breakdown under Fig 10 above).",
        "",
        *rows,
    ]
    table = {r.name: run_metrics(r) for r in runs["arsmc_motor_bond_graph"]}
    from servo_sim.analysis.metrics import format_table

    lines += [
        "",
        "Figs 17/18 with the bond-graph ARSMC node (10 kHz, boundary layer sat(s/0.5), run "
        "in-process like arsmc_motor):",
        "",
        "```",
        format_table(table),
        "```",
    ]
    section.plotted.result()
    with (rep.out / "REPORT.md").open("a") as report:
        report.write("\n".join(lines) + "\n")
