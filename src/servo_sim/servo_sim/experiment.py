"""Experiment files (``config/experiments/*.yaml``): what to run, parsed and validated up front.

An experiment names a model, the plant parameters (a ROS parameter file and/or overrides), the
duration, and what drives the plant: an open-loop voltage profile (and optional load torque).
Every error names the file, the key and the line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from motor_sim.plant import PlantError
from motor_sim.plant_settings import PlantSettings, resolve_settings
from motor_sim.profiles import ProfileError, parse_profile
from motor_sim.ros_params import ParameterFileError, load_node_parameters

from servo_sim.yaml_source import LocatedYaml

TOP_LEVEL_KEYS = ("name", "description", "model", "parameters", "plant", "duration", "source")
SOURCE_KEYS = ("voltage", "load_torque")
PLANT_NODE = "motor_sim"


@dataclass(frozen=True)
class Experiment:
    """A validated experiment; ``plant_params`` are the flat parameters of the plant node."""

    path: Path
    name: str
    description: str
    duration: float
    plant_params: dict[str, Any]
    plant_settings: PlantSettings
    voltage_profile: Any
    load_torque_profile: Any | None
    raw: dict[str, Any] = field(repr=False)

    @property
    def steps(self) -> int:
        """Number of plant steps (periods) in the run."""
        return round(self.duration / self.plant_settings.period)


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = value


def _require_mapping(doc: LocatedYaml, value: Any, key: tuple) -> dict:
    if not isinstance(value, dict):
        raise doc.error(key, f"expected a mapping, got {type(value).__name__}")
    return value


def _profile(doc: LocatedYaml, spec: Any, key: tuple) -> Any:
    try:
        return parse_profile(spec, ".".join(key))
    except ProfileError as err:
        text = str(err)
        dotted = text.split(":", 1)[0]
        parts = tuple(
            int(p) if p.isdigit() else p
            for p in dotted.replace("[", ".").replace("]", "").split(".")
        )
        raise doc.error(parts, text.split(":", 1)[1].strip()) from err


def load_experiment(path: str | Path) -> Experiment:
    """Parse and validate an experiment file; raises :class:`ConfigError` naming key and line."""
    doc = LocatedYaml(path)
    data = _require_mapping(doc, doc.data, ())
    for key in data:
        if key not in TOP_LEVEL_KEYS:
            raise doc.error((key,), f"unknown key (allowed: {', '.join(TOP_LEVEL_KEYS)})")
    base = doc.path.parent
    name = data.get("name", doc.path.stem)
    if not isinstance(name, str) or not name:
        raise doc.error(("name",), "expected a non-empty string")

    params: dict[str, Any] = {}
    if "parameters" in data:
        ref = data["parameters"]
        if not isinstance(ref, str):
            raise doc.error(("parameters",), "expected the path of a ROS parameter file")
        try:
            params.update(load_node_parameters(base / ref, PLANT_NODE))
        except ParameterFileError as err:
            raise doc.error(("parameters",), str(err)) from err
        if "model_file" in params:
            params["model_file"] = str((base / ref).parent / params["model_file"])
    if "plant" in data:
        overrides: dict[str, Any] = {}
        _flatten("", _require_mapping(doc, data["plant"], ("plant",)), overrides)
        params.update(overrides)
    if "model" in data:
        if not isinstance(data["model"], str):
            raise doc.error(("model",), "expected the path of a model file")
        params["model_file"] = str(base / data["model"])
    if "model_file" not in params:
        raise doc.error(("model",), "no model given (key 'model' or model_file in the parameters)")
    if "model_file" in data.get("plant", {}):
        params["model_file"] = str(base / data["plant"]["model_file"])

    duration = data.get("duration")
    if (
        isinstance(duration, bool)
        or not isinstance(duration, int | float)
        or not (math.isfinite(duration) and duration > 0)
    ):
        raise doc.error(("duration",), f"expected a number of seconds > 0, got {duration!r}")
    params["duration"] = float(duration)

    try:
        settings = resolve_settings(params)
    except PlantError as err:
        key = str(err).split(":", 1)[0]
        located = ("plant", *key.split(".")) if key in params or "." in key else ("model",)
        if key == "model_file":
            located = ("model",)
        raise doc.error(located, str(err).split(":", 1)[1].strip()) from err
    except ValueError as err:
        raise doc.error(("model",), str(err)) from err

    source = _require_mapping(doc, data.get("source"), ("source",))
    for key in source:
        if key not in SOURCE_KEYS:
            raise doc.error(("source", key), f"unknown key (allowed: {', '.join(SOURCE_KEYS)})")
    if "voltage" not in source:
        raise doc.error(("source",), "missing key 'voltage' (the voltage profile)")
    voltage = _profile(doc, source["voltage"], ("source", "voltage"))
    load = (
        _profile(doc, source["load_torque"], ("source", "load_torque"))
        if "load_torque" in source
        else None
    )
    if load is not None:
        params["load_torque_lockstep"] = True
        settings = resolve_settings(params)

    return Experiment(
        path=doc.path,
        name=name,
        description=str(data.get("description", "")),
        duration=float(duration),
        plant_params=params,
        plant_settings=settings,
        voltage_profile=voltage,
        load_torque_profile=load,
        raw=data,
    )
