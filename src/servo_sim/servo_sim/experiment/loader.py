"""Experiment files (``config/experiments/*.yaml``): what to run, parsed and validated up front.

An experiment names a model, the plant parameters (a ROS parameter file and/or overrides), the
duration, an optional load-torque profile, and what drives the plant: either an open-loop
``source`` (a voltage profile) or a ``reference`` plus one or more ``controllers`` (the first,
or ``active``, drives the plant; the others run alongside for hot swaps). A ``sweep`` maps a
dotted key to a list of values and yields one run per value. Every error names file, key, line.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from controllers import custom
from controllers.base import GainError
from controllers.change_policy import gain_reason
from controllers.motor_design import MotorParameterError, voltage_referred_model
from controllers.reference import QUANTITIES, ReferenceGenerator
from controllers.registry import LAWS, default_gains, gains_from_parameters
from motor_sim import fast_yaml, nodes
from motor_sim.events import Event, EventError, load_profile_terms, parse_events, to_parameter
from motor_sim.plant import PlantError
from motor_sim.plant_settings import PlantSettings, resolve_settings
from motor_sim.profiles import ProfileError, parse_profile
from motor_sim.ros_params import ParameterFileError, flatten, load_node_parameters
from servo_sim.experiment.located_yaml import ConfigError, LocatedYaml

TOP_LEVEL_KEYS = (
    "name",
    "description",
    "model",
    "parameters",
    "plant",
    "duration",
    "load_torque",
    "source",
    "reference",
    "controllers",
    "active",
    "sweep",
    "events",
    "criteria",
)
PLANT_NODE = nodes.PLANT
CONTROLLER_KEYS = ("type", "law", "path", "gains", "design")
#: Controller types: the built-in laws and a user's own (``law: "module:ClassName"``).
CONTROLLER_TYPES = (*LAWS, custom.CUSTOM)
DESIGN_KEYS = ("voltage_referred", "inertia_bounds")


@dataclass(frozen=True)
class ControllerSpec:
    """One controller node of a run: its law, validated gains (ROS values) and design notes."""

    kind: str
    gains: dict[str, Any]
    true_inertia: float | None = None

    @property
    def node(self) -> str:
        """The controller's node name."""
        return f"{self.kind}_controller"


@dataclass(frozen=True)
class ReferenceSpec:
    """The reference profile and the quantity it describes (theta or omega)."""

    quantity: str
    spec: Any

    def generator(self) -> ReferenceGenerator:
        """A fresh generator of ``Reference(theta, omega, accel)``."""
        return ReferenceGenerator(self.spec, self.quantity)

    @property
    def text(self) -> str:
        """The profile as the YAML string the reference node takes."""
        return yaml_text(self.spec)


@dataclass(frozen=True)
class Experiment:
    """A validated experiment; ``plant_params`` are the flat parameters of the plant node."""

    path: Path
    name: str
    description: str
    duration: float
    plant_params: dict[str, Any]
    plant_settings: PlantSettings
    voltage_profile: Any | None
    voltage_spec: Any | None
    reference: ReferenceSpec | None
    controllers: tuple[ControllerSpec, ...]
    active: str | None
    variant: str = ""
    sweep_value: Any = None
    events: tuple[Event, ...] = ()
    raw: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def steps(self) -> int:
        """Number of plant steps (periods) in the run."""
        return round(self.duration / self.plant_settings.period)

    @property
    def closed_loop(self) -> bool:
        """Whether controllers drive the plant."""
        return bool(self.controllers)

    @property
    def driver_nodes(self) -> list[str]:
        """Nodes that answer plant steps: the voltage source, or reference and controllers."""
        if not self.closed_loop:
            return [nodes.VOLTAGE_SOURCE]
        return [nodes.REFERENCE, *[c.node for c in self.controllers]]

    def events_for(self, node: str) -> list[Event]:
        """The scheduled events ``node`` applies."""
        return [e for e in self.events if e.node == node]

    def controller_info(self) -> dict[str, Any] | None:
        """What run.json records about the active controller."""
        for c in self.controllers:
            if c.node == self.active:
                return {
                    "type": c.kind,
                    "node": c.node,
                    "gains": c.gains,
                    "true_inertia": c.true_inertia,
                }
        return None


def yaml_text(spec: Any) -> str:
    """A profile spec as the one-line YAML string a node parameter takes."""
    return yaml.safe_dump(spec, default_flow_style=True).strip()


def _mapping(doc: LocatedYaml, value: Any, key: tuple) -> dict:
    if not isinstance(value, dict):
        raise doc.error(key, f"expected a mapping, got {type(value).__name__}")
    return value


def _error_at(doc: LocatedYaml, text: str) -> ConfigError:
    """A ConfigError located at the key path a message starts with ("events[2].t: ...")."""
    dotted, _, message = text.partition(": ")
    parts = tuple(
        int(p) if p.isdigit() else p
        for p in dotted.replace("[", ".").replace("]", "").split(".")
        if p
    )
    return doc.error(parts, message)


def _profile(doc: LocatedYaml, spec: Any, key: tuple) -> Any:
    try:
        return parse_profile(spec, ".".join(str(k) for k in key))
    except ProfileError as err:
        raise _error_at(doc, str(err)) from err


def _set_dotted(data: dict, dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node: Any = data
    for part in parts[:-1]:
        node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


def load_experiments(path: str | Path, overrides: dict[str, Any] | None = None) -> list[Experiment]:
    """All runs of an experiment file: one, or one per value of its ``sweep``.

    ``overrides`` maps dotted keys (``duration``, ``plant.period``) to values set before
    validation, e.g. to shorten a scenario.
    """
    return _runs(LocatedYaml(path), overrides)


def experiment_from_mapping(data: dict[str, Any], where: str = "simulate()") -> Experiment:
    """The single run of an experiment given as the mapping a file would hold (paths absolute or
    relative to the current directory), validated as a file is; errors name ``where``."""
    runs = _runs(LocatedYaml.from_data(data, where), None)
    if len(runs) != 1:
        raise ConfigError(where, "sweep", f"the mapping defines {len(runs)} runs (a sweep)")
    return runs[0]


def _runs(doc: LocatedYaml, overrides: dict[str, Any] | None) -> list[Experiment]:
    """Every run of the experiment document ``doc``."""
    data = copy.deepcopy(_mapping(doc, doc.data, ()))
    for dotted, value in (overrides or {}).items():
        _set_dotted(data, dotted, value)
    sweep = data.get("sweep")
    if sweep is None:
        return [_build(doc, data)]
    sweep = _mapping(doc, sweep, ("sweep",))
    if len(sweep) != 1:
        raise doc.error(("sweep",), "expected exactly one 'dotted.key: [values...]' entry")
    ((dotted, values),) = sweep.items()
    if not isinstance(values, list) or not values:
        raise doc.error(("sweep", dotted), "expected a non-empty list of values")
    runs = []
    for value in values:
        variant = copy.deepcopy(data)
        variant.pop("sweep")
        try:
            _set_dotted(variant, dotted, value)
        except (KeyError, IndexError, ValueError, TypeError, AttributeError) as err:
            raise doc.error(("sweep", dotted), f"cannot set this key ({err})") from err
        label = f"{dotted.split('.')[-1]}_{value}"
        runs.append(_build(doc, variant, variant=label, sweep_value=value))
    return runs


def load_experiment(path: str | Path) -> Experiment:
    """The single run of an experiment file (an error for a sweep: use load_experiments)."""
    runs = load_experiments(path)
    if len(runs) != 1:
        raise ConfigError(path, "sweep", f"the file defines {len(runs)} runs (a sweep)")
    return runs[0]


def _plant_params(doc: LocatedYaml, data: dict) -> dict[str, Any]:
    base = doc.path.parent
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
        flatten("", _mapping(doc, data["plant"], ("plant",)), overrides)
        if "model_file" in overrides:
            overrides["model_file"] = str(base / overrides["model_file"])
        params.update(overrides)
    if "model" in data:
        if not isinstance(data["model"], str):
            raise doc.error(("model",), "expected the path of a model file")
        params["model_file"] = str(base / data["model"])
    if "model_file" not in params:
        raise doc.error(("model",), "no model given (key 'model' or model_file in the parameters)")
    duration = data.get("duration")
    if (
        isinstance(duration, bool)
        or not isinstance(duration, int | float)
        or not (math.isfinite(duration) and duration > 0)
    ):
        raise doc.error(("duration",), f"expected a number of seconds > 0, got {duration!r}")
    params["duration"] = float(duration)
    if "load_torque" in data:
        _profile(doc, data["load_torque"], ("load_torque",))
        params["load_torque_profile"] = yaml_text(data["load_torque"])
    return params


def _events(doc: LocatedYaml, data: dict, params: dict[str, Any]) -> list[Event]:
    """Parse ``events``; load-torque events join the plant's load profile, plant events its
    ``events`` parameter."""
    if "events" not in data:
        return []
    try:
        events = parse_events(data["events"])
    except EventError as err:
        raise _error_at(doc, str(err)) from err
    terms = load_profile_terms(events)
    if terms:
        text = params.get("load_torque_profile")
        base = [fast_yaml.safe_load(text)] if text else []
        params["load_torque_profile"] = yaml_text(base + terms)
    plant_events = [e for e in events if e.node == PLANT_NODE]
    if plant_events:
        params["events"] = to_parameter(plant_events)
    return events


def _settings(doc: LocatedYaml, params: dict[str, Any]) -> PlantSettings:
    try:
        return resolve_settings(params)
    except PlantError as err:
        key, _, message = str(err).partition(": ")
        located: tuple = ("plant", *key.split("."))
        if key in ("model_file", "duration"):
            located = ("model",) if key == "model_file" else ("duration",)
        elif key == "load_torque_profile":
            located = ("load_torque",)
        raise doc.error(located, message) from err
    except ValueError as err:
        raise doc.error(("model",), str(err)) from err


def _controller(doc: LocatedYaml, spec: Any, key: tuple, settings: PlantSettings) -> ControllerSpec:
    spec = _mapping(doc, spec, key)
    for k in spec:
        if k not in CONTROLLER_KEYS:
            raise doc.error((*key, k), f"unknown key (allowed: {', '.join(CONTROLLER_KEYS)})")
    kind = spec.get("type")
    if not isinstance(kind, str) or kind not in CONTROLLER_TYPES:
        raise doc.error((*key, "type"), f"expected one of {sorted(CONTROLLER_TYPES)}, got {kind!r}")
    identity = _custom_law(doc, spec, key) if kind == custom.CUSTOM else {}
    for k in ("law", "path"):
        if k in spec and kind != custom.CUSTOM:
            raise doc.error((*key, k), "only for type custom (a law of your own)")
    gains = default_gains(kind, identity)
    given = _mapping(doc, spec.get("gains", {}), (*key, "gains"))
    for name in given:
        if name in identity:
            raise doc.error((*key, "gains", name), "give it as the controller's key, not a gain")
        if name not in gains:
            raise doc.error(
                (*key, "gains", name),
                f"unknown gain for {kind} (known: {', '.join(sorted(gains))})",
            )
    gains.update(given)
    if kind == "bond_graph" and isinstance(gains.get("model_file"), str) and gains["model_file"]:
        gains["model_file"] = str((doc.path.parent / gains["model_file"]).resolve())
    values = settings.model_values
    true_inertia = values.get("inertia")
    if kind == "pid" and "tach_constant" not in given and "tach_constant" in values:
        gains["tach_constant"] = values["tach_constant"]
    design = _mapping(doc, spec.get("design", {}), (*key, "design"))
    for k in design:
        if k not in DESIGN_KEYS:
            raise doc.error((*key, "design", k), f"unknown key (allowed: {', '.join(DESIGN_KEYS)})")
    if design.get("voltage_referred"):
        try:
            model = voltage_referred_model(values)
        except MotorParameterError as err:
            raise doc.error((*key, "design"), str(err)) from err
        true_inertia = model.inertia
        if kind == "smc":
            gains["inertia"] = model.inertia
        if kind == "arsmc":
            bounds = design.get("inertia_bounds", [0.5, 1.5])
            if not (
                isinstance(bounds, list)
                and len(bounds) == 2
                and all(
                    isinstance(b, int | float)
                    and not isinstance(b, bool)
                    and math.isfinite(b)
                    and b > 0
                    for b in bounds
                )
                and bounds[0] <= bounds[1]
            ):
                raise doc.error(
                    (*key, "design", "inertia_bounds"),
                    f"expected [low, high] with 0 < low <= high, got {bounds!r}",
                )
            low, high = bounds
            gains["inertia_min"] = low * model.inertia
            gains["inertia_max"] = high * model.inertia
    if kind == custom.CUSTOM:  # its ranges are its own: checked here as the node declares them
        reason = gain_reason(kind, gains, given)
        if reason:
            raise doc.error((*key, "gains"), reason)
    try:
        gains_from_parameters(kind, gains)
    except (GainError, TypeError) as err:
        raise doc.error((*key, "gains"), str(err)) from err
    return ControllerSpec(kind=kind, gains=gains, true_inertia=true_inertia)


def _custom_law(doc: LocatedYaml, spec: dict, key: tuple) -> dict[str, str]:
    """``law`` and ``law_path`` of a custom controller, its class loaded and checked once here
    (the node loads it again from the same two parameters)."""
    law = spec.get("law")
    if not isinstance(law, str):
        raise doc.error((*key, "law"), f"expected 'module:ClassName', got {law!r}")
    path = spec.get("path", "")
    if not isinstance(path, str):
        raise doc.error((*key, "path"), f"expected a directory, got {path!r}")
    identity = {custom.LAW: law, custom.LAW_PATH: ""}
    if path:
        identity[custom.LAW_PATH] = str((doc.path.parent / path).resolve())
    try:
        default_gains(custom.CUSTOM, identity)
    except custom.CustomLawError as err:
        raise doc.error((*key, "law"), str(err)) from err
    return identity


def _build(doc: LocatedYaml, data: dict, variant: str = "", sweep_value: Any = None) -> Experiment:
    for key in data:
        if key not in TOP_LEVEL_KEYS:
            raise doc.error((key,), f"unknown key (allowed: {', '.join(TOP_LEVEL_KEYS)})")
    name = data.get("name", doc.path.stem)
    if not isinstance(name, str) or not name:
        raise doc.error(("name",), "expected a non-empty string")
    params = _plant_params(doc, data)
    if isinstance(data.get("plant"), dict) and "command_sources" in data["plant"]:
        raise doc.error(
            ("plant", "command_sources"), "set by servo-sim from the run's nodes; remove it"
        )
    events = _events(doc, data, params)
    settings = _settings(doc, params)

    voltage = voltage_spec = reference = None
    controllers: tuple[ControllerSpec, ...] = ()
    active = None
    if "source" in data:
        if "controllers" in data or "reference" in data:
            raise doc.error(
                ("source",),
                "give either 'source' (open loop) or 'reference' and "
                "'controllers' (closed loop), not both",
            )
        source = _mapping(doc, data["source"], ("source",))
        for key in source:
            if key != "voltage":
                raise doc.error(("source", key), "unknown key (allowed: voltage)")
        if "voltage" not in source:
            raise doc.error(("source",), "missing key 'voltage' (the voltage profile)")
        voltage = _profile(doc, source["voltage"], ("source", "voltage"))
        voltage_spec = source["voltage"]
        # The nodes that send this run's commands (here the voltage source, else the
        # controllers): command_source, at the start and after any change, is one of them.
        params["command_sources"] = nodes.VOLTAGE_SOURCE
        settings = _settings(doc, params)
    elif "controllers" in data:
        ref = _mapping(doc, data.get("reference"), ("reference",))
        quantity = ref.get("quantity", "theta")
        if quantity not in QUANTITIES:
            raise doc.error(("reference", "quantity"), f"expected one of {list(QUANTITIES)}")
        if "profile" not in ref:
            raise doc.error(("reference",), "missing key 'profile'")
        _profile(doc, ref["profile"], ("reference", "profile"))
        reference = ReferenceSpec(quantity=quantity, spec=ref["profile"])
        specs = data["controllers"]
        if not isinstance(specs, list) or not specs:
            raise doc.error(("controllers",), "expected a non-empty list of controllers")
        controllers = tuple(
            _controller(doc, s, ("controllers", i), settings) for i, s in enumerate(specs)
        )
        names = [c.node for c in controllers]
        if len(set(names)) != len(names):
            raise doc.error(("controllers",), "each controller type may appear once")
        active = data.get("active", names[0])
        if active not in names:
            raise doc.error(("active",), f"expected one of {names}, got {active!r}")
        params["command_source"] = active
        params["command_sources"] = ",".join(names)
        settings = _settings(doc, params)
    else:
        raise doc.error((), "missing 'source' (open loop) or 'controllers' (closed loop)")

    run_nodes = {
        nodes.PLANT,
        *([nodes.REFERENCE] if controllers else [nodes.VOLTAGE_SOURCE]),
        *(c.node for c in controllers),
    }
    for i, e in enumerate(events):
        if e.node not in run_nodes:
            raise doc.error(
                ("events", i),
                f"node {e.node!r} is not part of this run (nodes: {sorted(run_nodes)})",
            )
        if e.kind == "swap" and e.value not in {c.node for c in controllers}:
            raise doc.error(
                ("events", i, "controller"), f"{e.value!r} is not a controller of this run"
            )
    return Experiment(
        path=doc.path,
        name=name,
        description=str(data.get("description", "")),
        duration=float(params["duration"]),
        plant_params=params,
        plant_settings=settings,
        voltage_profile=voltage,
        voltage_spec=voltage_spec,
        reference=reference,
        controllers=controllers,
        active=active,
        variant=variant,
        sweep_value=sweep_value,
        events=tuple(events),
        raw=data,
    )
