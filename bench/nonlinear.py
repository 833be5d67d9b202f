"""Section: the Coulomb (stick-slip) model's step against the linear model's, at equal accuracy."""

from __future__ import annotations

import numpy as np

from bench.common import EXPERIMENTS, Row, Section, fmt_time, interleaved
from motor_sim.integrator import ExactStepper
from motor_sim.plant_settings import build_plant
from servo_sim.experiment import load_experiment
from servo_sim.sim.batch import variant
from servo_sim.sim.loop import simulate


def _stepping(exp, commands: list[float], reference: bool = False):
    """Step a fresh plant through ``commands`` (what the timing measures)."""
    plant = build_plant(exp.plant_settings)
    if reference:
        plant.stepper = ExactStepper(
            plant.eqs, plant.period, plant.stepper.substeps, skip_quiet=False
        )
    step = plant.step
    for c in commands:
        step(c)
    return plant


def _trajectory(exp, commands: list[float], reference: bool = False) -> tuple[np.ndarray, int]:
    """Angle and speed after each step, and the number of events the stepper handled."""
    plant = build_plant(exp.plant_settings)
    if reference:
        plant.stepper = ExactStepper(
            plant.eqs, plant.period, plant.stepper.substeps, skip_quiet=False
        )
    out = np.empty((len(commands), 2))
    for k, c in enumerate(commands):
        plant.step(c)
        out[k] = plant.x[:2]
    return out, plant.stepper.events


def run(quick: bool) -> Section:
    sec = Section("nonlinear", "7. Nonlinear model: Coulomb stick-slip step vs the linear step")
    exp = load_experiment(EXPERIMENTS / "arsmc_general.yaml")
    if quick:
        exp = variant(exp, plant={"duration": 2.0})
    linear = variant(exp, plant={"model.coulomb_friction": 0.0})
    repeats = 1 if quick else 5
    commands = simulate(exp).plant["voltage"][1:].tolist()
    n = len(commands)
    t = interleaved(
        {
            "coulomb": lambda: _stepping(exp, commands),
            "linear": lambda: _stepping(linear, commands),
        },
        repeats,
    )
    fast, events = _trajectory(exp, commands)
    ref, ref_events = _trajectory(exp, commands, reference=True)
    t_ref = interleaved({"ref": lambda: _stepping(exp, commands, reference=True)}, 1)["ref"]
    d_theta = float(np.max(np.abs(fast[:, 0] - ref[:, 0])))
    d_omega = float(np.max(np.abs(fast[:, 1] - ref[:, 1])))
    per = {k: v["median"] / n for k, v in t.items()}
    ratio = per["coulomb"] / per["linear"]
    acc = (f"vs every substep stepped: max|Δθ| {d_theta:.1e} rad, max|Δω| {d_omega:.1e} rad/s; "
           f"{events} events (reference {ref_events})")  # fmt: skip
    sec.rows.append(Row(
        f"Plant.step, inertia model F_c = 1.5 N m ({n} steps of arsmc_general's commands)",
        f"{fmt_time(per['coulomb'])}/step",
        f"linear model (F_c = 0): {fmt_time(per['linear'])}/step",
        f"{ratio:.2f}x the linear step (target <= 2x: {'met' if ratio <= 2 else 'missed'})",
        acc,
    ))  # fmt: skip
    sec.rows.append(Row(
        "Plant.step, same commands: quiet periods by one map vs every substep stepped",
        f"{fmt_time(per['coulomb'])}/step",
        f"{fmt_time(t_ref['median'] / n)}/step",
        f"{t_ref['median'] / n / per['coulomb']:.1f}x faster",
        acc,
    ))  # fmt: skip
    loop = interleaved({"coulomb": lambda: simulate(exp), "linear": lambda: simulate(linear)},
                       repeats)  # fmt: skip
    loop_ratio = loop["coulomb"]["median"] / loop["linear"]["median"]
    sec.rows.append(Row(
        f"closed loop (simulate: ARSMC law, reference, trace), arsmc_general {exp.duration:g} s",
        f"{fmt_time(loop['coulomb']['median'])} ({fmt_time(loop['coulomb']['median'] / n)}/step)",
        f"linear model: {fmt_time(loop['linear']['median'])}",
        f"{loop_ratio:.2f}x the linear loop",
        "same law, same commands path",
    ))  # fmt: skip
    sec.notes.append(
        "Same run, interleaved repeats (median); the linear model is the same inertia with the "
        "Coulomb level set to 0, which takes the single-map linear path. The Coulomb step: per "
        "stick/slip mode one cached product gives every element's event function at every "
        "substep end and the state after the period; only a period with an event steps its "
        "substeps and locates the event by root finding on the Taylor polynomial of the exact "
        "solution (no expm per trial point). The reference steps every substep as before."
    )
    sec.raw = {"per_step_s": per, "reference_per_step_s": t_ref["median"] / n,
               "ratio": ratio, "loop": {k: v["median"] for k, v in loop.items()},
               "loop_ratio": loop_ratio, "max_abs_dtheta": d_theta, "max_abs_domega": d_omega,
               "events": events}  # fmt: skip
    return sec
