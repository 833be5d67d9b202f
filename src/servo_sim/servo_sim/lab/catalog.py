"""What the lab page offers: scenarios, model files, each law's gains and the plant's
parameters, with the ranges and descriptions the nodes declare, and the nodes' own validation
of a change.

Scenarios and model files are offered by name (``arsmc_motor.yaml``, ``dc_motor.yaml``): a
request names one and the lab looks its path up here, so no path from a request is opened.

A gain is checked by the controllers' own rule (``controllers.change_policy.gain_reason``:
the declared range in rclpy's words, then the law's validation of the whole gain set), so
the page refuses exactly what ``servo-sim param set`` would, with the same words.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from controllers.change_policy import gain_reason
from controllers.registry import GAIN_RANGES, LAWS, default_gains, gain_descriptions
from motor_sim import nodes
from motor_sim.change_policy import no_parameter
from servo_sim.experiment import Experiment, load_experiments
from servo_sim.lab.inputs import LabError, expression, known
from servo_sim.paths import config_dir

#: Scenario file -> the figures it reproduces (the paper's views).
SCENARIOS = {
    "open_loop_step.yaml": "open-loop 6 V step",
    "pid_speed_ki_sweep.yaml": "Figs 10/11: PID speed step",
    "smc_general.yaml": "Fig 13: SMC, general model",
    "arsmc_general.yaml": "Figs 14/15: ARSMC, general model",
    "arsmc_motor.yaml": "Figs 17/18: ARSMC on the DC motor",
    "pid_speed_bond_graph.yaml": "Figs 8/10: op-amp PID bond graph, speed step",
    "arsmc_motor_bond_graph.yaml": "Figs 16-18: bond-graph ARSMC on the DC motor",
}
#: The scenario whose controller settings a bond-graph controller starts from when picked on
#: another scenario (the op-amp PID of Fig 8: its defaults name no model file).
BOND_GRAPH_PRESET = "pid_speed_bond_graph.yaml"
#: The gain that names a model file (the bond-graph controller's): a catalog name on the page.
MODEL_GAIN = "model_file"


def scenario_files() -> dict[str, Path]:
    """Name -> experiment file of the shipped paper scenarios."""
    base = config_dir() / "experiments"
    return {name: base / name for name in SCENARIOS if (base / name).is_file()}


def model_files(config: Path | None = None) -> dict[str, Path]:
    """File name -> path of the shipped model files (``config/models/*.yaml``): what the lab
    draws and what a bond-graph controller may run. Regular files only: a symbolic link in
    the directory is not offered, so nothing outside it can be reached through a name."""
    base = (config or config_dir()) / "models"
    return {
        p.name: p.resolve()
        for p in sorted(base.glob("*.yaml"))
        if p.is_file() and not p.is_symlink()
    }


def model_path(name: str, models: dict[str, Path]) -> Path:
    """The model file named ``name`` (``dc_motor`` or ``dc_motor.yaml``) in ``models``."""
    key = name if name.endswith(".yaml") else f"{name}.yaml"
    if key not in models:
        known(name, {n.removesuffix(".yaml"): p for n, p in models.items()}, "model file")
    return models[key]


def page_value(name: str, value: Any) -> Any:
    """A gain as the page shows it: a model file by its name, other values as JSON carries them."""
    if name == MODEL_GAIN and isinstance(value, str) and value:
        return Path(value).name
    return _json(value)


def run_value(name: str, value: Any, models: dict[str, Path]) -> Any:
    """A gain from the page as the law takes it: a model file's name becomes its path, other
    text is held to the lab's expression grammar (:func:`servo_sim.lab.inputs.expression`)."""
    if name != MODEL_GAIN:
        return expression(value, name) if isinstance(value, str) else value
    if not isinstance(value, str):
        raise LabError(f"{MODEL_GAIN} must name a model file, got {value!r}")
    return str(model_path(value, models))


def load_scenario(path: str | Path, overrides: dict[str, Any] | None = None) -> Experiment:
    """The single run of a scenario; a sweep gives its first value (the lab sweeps by hand)."""
    values = {**(overrides or {})}
    runs = load_experiments(path, values)
    return runs[0]


def start_gains(kind: str) -> dict[str, Any]:
    """The gains a newly picked ``kind`` starts from: its defaults, and for the bond-graph
    controller the settings of :data:`BOND_GRAPH_PRESET` (a model file to run)."""
    gains = default_gains(kind)
    preset = config_dir() / "experiments" / BOND_GRAPH_PRESET
    if kind == "bond_graph" and preset.is_file():
        gains |= load_scenario(preset).controllers[0].gains
    return gains


def gain_fields(kind: str) -> list[dict[str, Any]]:
    """The gains of ``kind`` as page fields: name, default, declared range, description."""
    texts = gain_descriptions(kind)
    fields = []
    for name, default in start_gains(kind).items():
        low, high = GAIN_RANGES.get(name, (None, None))
        field: dict[str, Any] = {
            "name": name,
            "default": page_value(name, default),
            "description": texts.get(name, ""),
            "type": type(default).__name__,
        }
        if isinstance(default, float) and low is not None:
            field["min"], field["max"] = low, high
        fields.append(field)
    return fields


def plant_fields(exp: Experiment) -> list[dict[str, Any]]:
    """The plant model's parameters (``model.<name>``) with unit, range and value in ``exp``."""
    from motor_sim import models

    model = models.load(exp.plant_settings.model_file)
    fields = []
    for name, spec in model.parameters.items():
        value = exp.plant_params.get(f"model.{name}", spec.default)
        fields.append(
            {
                "name": f"model.{name}",
                "value": float(value),
                "unit": spec.unit,
                "description": spec.description,
                "min": spec.minimum,
                "max": spec.maximum,
            }
        )
    return fields


def describe_scenario(name: str, path: Path) -> dict[str, Any]:
    """What the page shows of a scenario: its controllers and gains, duration, plant."""
    exp = load_scenario(path)
    return {
        "name": name,
        "title": SCENARIOS.get(name, name),
        "description": exp.description,
        "duration": exp.duration,
        "closed_loop": exp.closed_loop,
        "model_file": Path(exp.plant_settings.model_file).name,
        "controllers": [
            {
                "kind": c.kind,
                "node": c.node,
                "gains": {k: page_value(k, v) for k, v in c.gains.items()},
            }
            for c in exp.controllers
        ],
        "plant": plant_fields(exp),
    }


def controllers() -> dict[str, list[dict[str, Any]]]:
    """Every law's gain fields, by kind."""
    return {kind: gain_fields(kind) for kind in LAWS}


def check_gain(kind: str, gains: dict[str, Any], name: str, value: Any) -> str | None:
    """None if ``name = value`` is accepted with the other ``gains``, else the node's reason:
    the controllers' own check (:func:`controllers.change_policy.gain_reason`, which the
    in-process loop's and the node's changes go through), not a copy of it."""
    if name not in default_gains(kind):
        return no_parameter(nodes.controller(kind), name)
    return gain_reason(kind, gains, {name: value}) or None


def _json(value: Any) -> Any:
    """Values as JSON can carry them (inf as a string, tuples as lists)."""
    if isinstance(value, dict):
        return {k: _json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
