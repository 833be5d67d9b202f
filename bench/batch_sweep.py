"""Section 2: N parameter sets as one vectorised run against a Python loop over single runs.

The loop is timed on a subset of the sets (every run costs the same, see section 6) and
scaled to N; the results of those sets are compared with the batch's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bench.common import EXPERIMENTS, Row, Section, fmt_time, timed
from servo_sim.experiment import Experiment, load_experiment, load_experiments
from servo_sim.sim.batch import simulate_batch, variant
from servo_sim.sim.loop import simulate


def ki_sweep(n: int, duration: float | None = None) -> list[Experiment]:
    """Fig 10's k_i sweep widened to ``n`` values, log-spaced from 10 to 2000."""
    base = load_experiments(EXPERIMENTS / "pid_speed_ki_sweep.yaml")[0]
    plant = {"duration": duration} if duration else None
    return [variant(base, gains={"ki": float(k)}, plant=plant) for k in np.geomspace(10, 2000, n)]


def inertia_monte_carlo(n: int, duration: float | None = None, seed: int = 0) -> list[Experiment]:
    """ARSMC on the real motor with the true load inertia drawn uniformly from 0 to 50% of the
    reflected rotor inertia (the law's J bounds stay those designed for the nominal motor)."""
    base = load_experiment(EXPERIMENTS / "arsmc_motor_1khz.yaml")
    mv = base.plant_settings.model_values
    reflected = mv["gear_ratio"] ** 2 * mv["gear_efficiency"] * mv["rotor_inertia"]
    rng = np.random.default_rng(seed)
    plant = {"duration": duration} if duration else None
    return [
        variant(base, model={"load_inertia": float(j)}, plant=plant)
        for j in rng.uniform(0.0, 0.5 * reflected, n)
    ]


def _max_diff(batch, exps: list[Experiment], idx: list[int]) -> dict[str, float]:
    plant = sig = 0.0
    for i in idx:
        tr = simulate(exps[i])
        for f, a in tr.plant.items():
            if not np.all(np.isnan(a)):
                plant = max(plant, float(np.nanmax(np.abs(a - batch.plant[f][i]))))
        for s, a in tr.signals[batch.node].items():
            sig = max(sig, float(np.nanmax(np.abs(a - batch.signals[s][i]))))
    return {"plant_outputs": plant, "law_signals": sig}


def run(quick: bool) -> Section:
    sec = Section("batch", "2. Batch sweep: N parameter sets vectorised vs a loop of single runs")
    n = 20 if quick else 1000
    cases = [
        ("PID k_i sweep (Fig 10 widened), 0.3 s", ki_sweep(n, 0.05 if quick else None),
         4 if quick else 100),
        ("ARSMC Monte-Carlo over the true inertia, 10 s", inertia_monte_carlo(n, 0.05 if quick
         else None), 4 if quick else 10),
    ]  # fmt: skip
    for label, exps, n_loop in cases:
        if quick:
            label = label.rsplit(",", 1)[0] + f", {exps[0].duration:g} s"
        idx = list(np.linspace(0, n - 1, n_loop).round().astype(int))
        simulate(variant(exps[0], plant={"duration": 0.01}))  # imports, compiled model: warm
        t_batch, batch = timed(lambda e=exps: simulate_batch(e))
        t_loop, _ = timed(lambda e=exps, i=idx: [simulate(e[k]) for k in i])
        per_run = t_loop / len(idx)
        loop_n = per_run * n
        diff = _max_diff(batch, exps, idx)
        raw: dict[str, Any] = {
            "N": n, "steps": exps[0].steps, "batch_time": t_batch, "loop_runs_timed": len(idx),
            "loop_time_timed": t_loop, "loop_per_run": per_run, "loop_time_for_N": loop_n,
            "max_abs_difference": diff,
        }  # fmt: skip
        sec.raw[label] = raw
        sec.rows.append(
            Row(f"{label}, N = {n}", fmt_time(t_batch),
                f"{fmt_time(loop_n)} ({len(idx)} runs timed, x{n / len(idx):.0f})",
                f"{loop_n / t_batch:.1f}x faster",
                f"max\\|Δ\\| outputs {diff['plant_outputs']:.1e}, "
                f"law signals {diff['law_signals']:.1e}")
        )  # fmt: skip
    sec.notes.append(
        "Batch: servo_sim.sim.batch.simulate_batch (Phi/Gamma stacked (N, n, n) from one stacked "
        "expm, vectorised PID/ARSMC with the same operations in the same order). Differences "
        "are round-off: the batch composes the 10 substeps of a period into one map (the input "
        "is held over the period), which sums in another order than stepping them; relative "
        "1e-16 per step, amplified by the closed loop to ~1e-14 in the outputs; the law signals "
        "(u_a = J_hat w with w up to ~1e3) show ~1e-11 absolute. The loop time is the measured "
        "per-run time of the timed subset times N (includes each run's plant build)."
    )
    return sec
