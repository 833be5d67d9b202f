"""One set of a study: its experiment, and its metrics from a batch trace as a recorded run's.

:func:`set_experiment` is what the batch runs and what ``--replay-set`` runs alone, so a replayed
set is the same experiment. :func:`set_table` is the table ``servo_sim.analysis.export.build_table``
makes from that set's bag, so :func:`set_metrics` equals ``servo-sim metrics`` of the replay.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from controllers.motor_design import MotorParameterError, voltage_referred_model
from controllers.registry import default_signals
from servo_sim.analysis.metrics import compute_metrics
from servo_sim.experiment import Experiment
from servo_sim.sim.batch import BatchTrace, variant
from servo_sim.study.spec import Parameter

#: The names of ``servo_sim.analysis.export.CONTROLLER_SIGNALS`` (export reads bags, whose
#: message types import rclpy; the worker path must not, so the names are repeated here and a
#: test keeps them equal).
EXPORTED_SIGNALS = (
    "error",
    "error_rate",
    "sliding_surface",
    "inertia_estimate",
    "u_a",
    "u_s1",
    "u_s2",
)


def set_experiment(
    base: Experiment, params: Sequence[Parameter], values: Mapping[str, float]
) -> Experiment:
    """``base`` with one set's values; raises GainError/PlantError for invalid ones.

    The controller keeps the gains designed for the nominal plant (a robustness study asks how
    that design copes); only the *true* voltage-referred inertia, which the J_hat error is
    measured against, follows the set's plant.
    """
    by_kind: dict[str, dict[str, float]] = {"model": {}, "plant": {}, "gains": {}}
    for p in params:
        by_kind[p.kind][p.name] = float(values[p.key])
    exp = variant(
        base,
        gains=by_kind["gains"] or None,
        model=by_kind["model"] or None,
        plant=by_kind["plant"] or None,
    )
    if not by_kind["model"]:
        return exp
    raw = base.raw.get("controllers") or []
    controllers = list(exp.controllers)
    for i, spec in enumerate(controllers):
        design = (raw[i] if i < len(raw) else {}).get("design") or {}
        if design.get("voltage_referred"):
            try:
                true = voltage_referred_model(exp.plant_settings.model_values).inertia
            except MotorParameterError:
                true = None
            controllers[i] = dataclasses.replace(spec, true_inertia=true)
    return dataclasses.replace(exp, controllers=tuple(controllers))


def run_info(exp: Experiment) -> dict[str, Any]:
    """The parts of run.json the metrics read."""
    return {
        "parameters": {"motor_sim": dict(exp.plant_params)},
        "controller": exp.controller_info(),
        "model_values": dict(exp.plant_settings.model_values),
    }


def set_table(batch: BatchTrace, i: int, kind: str) -> dict[str, np.ndarray]:
    """Set ``i`` as the per-step table of its recorded run (``build_table`` of its bag)."""
    n = len(batch.stamp_ns)
    table: dict[str, np.ndarray] = {"t": batch.stamp_ns / 1e9}
    for name in ("theta", "omega", "current", "tach_voltage"):
        values = batch.plant[name][i]
        if name in ("theta", "omega") or np.isfinite(values).any():
            table[name] = values
    # /motor/voltage of step k+1 is the voltage held from step k on (build_table's shift).
    table["voltage"] = np.append(batch.plant["voltage"][i][1:], np.nan)
    if batch.load_torque is not None:
        table["load_torque"] = np.append(batch.load_torque, batch.load_torque[-1:])
    table["theta_ref"] = batch.reference["theta"]
    table["omega_ref"] = batch.reference["omega"]
    table["accel_ref"] = batch.reference["accel"]
    table["voltage_command"] = batch.command[i]
    table["controller"] = np.full(n, batch.node, dtype=object)
    for signal, name in default_signals(kind).items():
        if name in EXPORTED_SIGNALS:
            values = batch.signals[signal][i]
            if np.isfinite(values).any():
                table[name] = values
    return table


def set_metrics(batch: BatchTrace, i: int, exp: Experiment) -> dict[str, Any]:
    """The metrics of set ``i`` (``servo_sim.analysis.metrics.compute_metrics`` of its table)."""
    return compute_metrics(set_table(batch, i, exp.controllers[0].kind), run_info(exp))
