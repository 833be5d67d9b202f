"""The readings of the paper's motor side by side: what each parameter file's plant gives in open
loop, in the continuous Fig 10 loop and under the ARSMC of Figs 17/18 (REPORT.md).

The paper's eqs (1)-(2) can be read several ways (docs/physics.md); each reading is a ROS
parameter file under ``config/``. The open-loop numbers and the Fig 10 overshoots come from the
plant's bond-graph transfer function with python-control (continuous, from rest); the Figs 17/18
numbers from an in-process run of ``arsmc_motor.yaml`` on that plant.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: Parameter file -> what the reading is; the first is the default plant.
READINGS = {
    "motor_sim.yaml": "default: physical, B_m from the no-load current",
    "motor_sim_paper_literal.yaml": "eqs (1)-(2) as printed (N2/N1 on both couplings)",
    "motor_sim_double_damping.yaml": "physical gear + B = J_m/tau_m (back-EMF damping twice)",
}
#: One more reading without a file of its own: the physical motor with no rotor friction.
FRICTIONLESS = ("motor_sim.yaml", {"model.rotor_viscous_friction": 0.0})
FIG10_KI = (100.0, 200.0, 400.0, 800.0)
KP, KD, TF = 1.0, 0.01, 1e-3


@dataclass(frozen=True)
class Reading:
    """One reading's numbers."""

    name: str
    description: str
    dc_gain: float  # rad/s per V, output speed
    slow_time_constant: float  # s
    fig10_overshoot: tuple[float, ...]  # %, continuous loop for FIG10_KI
    fig17_max_u: float  # V
    fig17_speed_rms: float  # rad/s, rms(omega - omega_d) after 2 s


def _plant_tf(settings: Any) -> Any:
    import control

    from motor_sim.bondgraph import load_model
    from motor_sim.bondgraph.transfer import transfer_coefficients

    model = load_model(settings.model_file)
    num, den = transfer_coefficients(model, "voltage", "omega", settings.model_values)
    return control.tf(num, den)


def continuous_fig10_overshoot(plant: Any, ki: float, tach_constant: float) -> float:
    """Overshoot (%) of the continuous Fig 10 loop from rest on ``plant`` (omega per volt)."""
    import control

    s = control.tf("s")
    pid = KP + ki / s + KD * s / (TF * s + 1)
    loop = control.feedback(pid * tach_constant * plant, 1)
    _, y = control.step_response(loop, np.linspace(0.0, 0.3, 15_001))
    return max(0.0, 100.0 * (float(np.max(y)) - 1.0))


def measure(file: str, overrides: dict[str, Any], name: str, description: str,
            duration: float | None = None) -> Reading:
    """One reading: open loop and Fig 10 from its transfer function, Figs 17/18 from a run."""
    import control

    from servo_sim.analysis.claims import SETTLE_FROM, rms_after, speed_error
    from servo_sim.experiment import load_experiments
    from servo_sim.paths import config_dir
    from servo_sim.sim.loop import simulate

    experiments = config_dir() / "experiments"
    plant_overrides = {f"plant.{k}": v for k, v in overrides.items()}
    base = {"parameters": f"../{file}", **plant_overrides}
    step = load_experiments(experiments / "open_loop_step.yaml", base)[0].plant_settings
    plant = _plant_tf(step)
    poles = np.real(control.poles(plant))
    slow = float(-1.0 / max(p for p in poles if p < 0))
    kt = float(step.model_values["tach_constant"])
    overshoot = tuple(continuous_fig10_overshoot(plant, ki, kt) for ki in FIG10_KI)
    arsmc = load_experiments(
        experiments / "arsmc_motor.yaml", {**base, **({"duration": duration} if duration else {})}
    )[0]
    trace = simulate(arsmc)
    omega = np.asarray(trace.plant["omega"], dtype=float)
    table = {
        "t": np.arange(len(omega)) * arsmc.plant_settings.period,
        "omega": omega,
        "omega_ref": np.asarray(trace.reference["omega"], dtype=float),
    }
    u = np.asarray(trace.plant["voltage"], dtype=float)
    return Reading(
        name,
        description,
        float(control.dcgain(plant)),
        slow,
        overshoot,
        float(np.nanmax(np.abs(u))),
        rms_after(speed_error(table), table, SETTLE_FROM),
    )


def all_readings(duration: float | None = None) -> list[Reading]:
    """Every reading of :data:`READINGS`, then the frictionless physical motor."""
    rows = [measure(f, {}, Path(f).stem, text, duration) for f, text in READINGS.items()]
    file, overrides = FRICTIONLESS
    rows.insert(1, measure(file, overrides, "motor_sim.yaml, B_m = 0",
                           "physical, no rotor friction", duration))
    return rows


def report_rows(readings: list[Reading]) -> list[dict[str, str]]:
    """The readings as REPORT.md table rows."""
    return [
        {
            "reading": f"`{r.name}`: {r.description}",
            "DC gain [rad/s/V]": f"{r.dc_gain:.3f}",
            "slow time constant [ms]": f"{r.slow_time_constant * 1e3:.2f}",
            "Fig 10 overshoot, k_i = 100/200/400/800 [%]": " / ".join(
                f"{o:.1f}" for o in r.fig10_overshoot
            ),
            "Figs 17/18 max abs(u) [V]": f"{r.fig17_max_u:.2f}",
            "Figs 17/18 rms speed error after 2 s [rad/s]": f"{r.fig17_speed_rms:.2e}",
        }
        for r in readings
    ]


__all__ = ["READINGS", "Reading", "all_readings", "measure", "report_rows"]
