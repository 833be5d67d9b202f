"""The plant's settings: one table of parameters (type, default, range, description) for both the
ROS node, which declares them with descriptors, and in-process runs, which validate the same way.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from motor_sim import models
from motor_sim.plant import Plant, PlantError, period_to_ns
from motor_sim.profiles import ProfileError, parse_profile_text
from motor_sim.statespace import StateEquations


@dataclass(frozen=True)
class Setting:
    """One plant parameter: its default, description (with unit) and allowed values."""

    name: str
    default: Any
    description: str
    minimum: float | None = None
    maximum: float | None = None
    minimum_exclusive: bool = False
    choices: tuple[str, ...] = ()

    def check(self, value: Any) -> str | None:
        """A reason why ``value`` is not allowed, or ``None`` when it is."""
        kind = type(self.default)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not kind:
            return f"{self.name}: expected {kind.__name__}, got {value!r}"
        if self.choices and value not in self.choices:
            return f"{self.name}: {value!r} is not one of {list(self.choices)}"
        if kind in (int, float):
            if not math.isfinite(value):
                return f"{self.name}: {value!r} is not finite"
            low_ok = self.minimum is None or (
                value > self.minimum if self.minimum_exclusive else value >= self.minimum
            )
            high_ok = self.maximum is None or value <= self.maximum
            if not (low_ok and high_ok):
                low = "(" if self.minimum_exclusive else "["
                return f"{self.name}: {value!r} is outside {low}{self.minimum}, {self.maximum}]"
        return None


SETTINGS: tuple[Setting, ...] = (
    Setting("model_file", "", "Bond graph model YAML (config/models/*.yaml)."),
    Setting(
        "plant_equations",
        "bond_graph",
        "Equations to simulate: derived from the bond graph "
        "or the hand-written ODE of the same model.",
        choices=("bond_graph", "ode"),
    ),
    Setting("period", 1e-3, "Step, publish and control period in s.", 1e-6, 1.0),
    Setting(
        "substeps", 10, "Substeps per period for nonlinear elements (Coulomb friction).", 1, 100000
    ),
    Setting(
        "timing_mode",
        "lockstep",
        "lockstep: wait for the command of each step; realtime: "
        "one step per period of wall-clock time with the latest command held.",
        choices=("lockstep", "realtime"),
    ),
    Setting(
        "realtime_priority",
        0,
        "realtime only: run the plant's loop with SCHED_FIFO at this priority (1-99, as "
        "pendulum_control does; needs CAP_SYS_NICE or an rtprio limit); 0 keeps the normal "
        "scheduler.",
        0,
        99,
    ),
    Setting("duration", 0.0, "Simulated time to run in s; 0 runs until stopped.", 0.0, 1e7),
    Setting(
        "voltage_max",
        12.0,
        "Terminal voltage limit in V (drive saturation).",
        0.0,
        1e6,
        minimum_exclusive=True,
    ),
    Setting("saturation_enabled", True, "Clamp commands to +-voltage_max."),
    Setting(
        "output_torque_rating",
        1.8,
        "Continuous torque rating of the gear output in N m (Table 2: 1.8 N m for gearhead "
        "110396); the drive torque past it is reported on /diagnostics and in run.json "
        "(motor_sim.torque_rating); 0 turns the report off (a model without a rated gear).",
        0.0,
        1e6,
    ),
    Setting("initial_position", 0.0, "Initial output-shaft angle in rad.", -1e9, 1e9),
    Setting("initial_velocity", 0.0, "Initial output-shaft speed in rad/s.", -1e6, 1e6),
    Setting(
        "initial_current", 0.0, "Initial armature current in A (models with a current).", -1e3, 1e3
    ),
    Setting(
        "load_torque_profile",
        "",
        "Load torque in N m as a YAML profile of sim time (positive opposes rotation), added to "
        "any external /motor/load_torque; empty for none. Deterministic in lockstep.",
    ),
    Setting(
        "events",
        "",
        "Scheduled changes of the plant (YAML list, see motor_sim.events): controller swaps, "
        "parameter changes, load-torque events (recorded; their load is in load_torque_profile).",
    ),
    Setting(
        "safe_state",
        "coast",
        "What the drive does without a valid command for command_timeout: coast (open bridge, "
        "no current, no torque) or brake (terminals shorted, 0 V).",
        choices=("coast", "brake"),
    ),
    Setting(
        "diagnostics_every",
        100,
        "Publish the drive status on /diagnostics every this many steps (and on every change).",
        1,
        1000000,
    ),
    Setting(
        "command_source",
        "",
        "Node whose voltage commands drive the plant (the command's header.frame_id); empty "
        "accepts any. Changing it mid-run hot-swaps controllers at a step boundary; it must "
        "name one of command_sources (or, without them, a node publishing commands).",
    ),
    Setting(
        "command_sources",
        "",
        "The nodes that send this run's commands, comma-separated (servo-sim gives the run's "
        "controllers, or voltage_source in open loop): command_source must be one of them or "
        "empty. Empty: the nodes publishing /motor/voltage_command when it changes.",
    ),
    Setting(
        "wait_for_subscribers",
        0,
        "Before step 0, wait until /joint_states has this many "
        "matched subscribers (and every other topic one, the recorder, plus "
        "wait_for_observers).",
        0,
        1000,
    ),
    Setting(
        "wait_for_state_subscribers",
        0,
        "Before step 0, wait until /motor/state has this many matched subscribers (the drivers, "
        "the reference generator and a recorder deriving the contract topics from it); the "
        "contract topics then wait for wait_for_observers each, and wait_for_subscribers, "
        "wait_for_clock_subscribers and wait_for_tach_subscribers are not used.",
        0,
        1000,
    ),
    Setting(
        "wait_for_clock_subscribers",
        0,
        "Before step 0, wait until /clock has this many matched subscribers (the recorder and "
        "a reference generator); 0 takes 1 when wait_for_subscribers is set.",
        0,
        1000,
    ),
    Setting(
        "wait_for_tach_subscribers",
        0,
        "Before step 0, wait until /motor/tach_voltage has this many matched subscribers "
        "(the recorder and the controllers fed back on it); 0 takes 1.",
        0,
        1000,
    ),
    Setting(
        "wait_for_observers",
        0,
        "Subscribers besides the recorder that every output also waits for (a live view or a "
        "Foxglove bridge), so an observer matched early cannot stand in for the recorder.",
        0,
        1000,
    ),
    Setting(
        "startup_timeout",
        30.0,
        "Wall time in s to wait for subscribers and the command publisher before giving up.",
        0.0,
        3600.0,
        minimum_exclusive=True,
    ),
    Setting(
        "command_timeout",
        1.0,
        "Wall time in s to wait for a command before the drive goes to its safe state.",
        0.0,
        3600.0,
        minimum_exclusive=True,
    ),
)
SETTINGS_BY_NAME = {s.name: s for s in SETTINGS}
MODEL_PREFIX = "model."


@dataclass(frozen=True)
class PlantSettings:
    """Validated plant settings plus the model's parameter values (SI)."""

    values: Mapping[str, Any]
    model_values: Mapping[str, float]

    def __getattr__(self, name: str) -> Any:
        if name == "values":  # not set yet (unpickling): no lookup in itself, endlessly
            raise AttributeError(name)
        try:
            return self.values[name]
        except KeyError as err:
            raise AttributeError(name) from err


def resolve_settings(params: Mapping[str, Any], base_dir: Path | None = None) -> PlantSettings:
    """Validate flat parameters (``period``, ``model.gear_ratio``, ...) against the table and model.

    Raises :class:`PlantError` naming the parameter, its value and the allowed range.
    """
    values = {s.name: s.default for s in SETTINGS}
    model_overrides: dict[str, Any] = {}
    for name, value in params.items():
        if name.startswith(MODEL_PREFIX):
            model_overrides[name[len(MODEL_PREFIX) :]] = value
            continue
        setting = SETTINGS_BY_NAME.get(name)
        if setting is None:
            raise PlantError(f"{name}: unknown plant parameter (known: {sorted(SETTINGS_BY_NAME)})")
        reason = setting.check(value)
        if reason:
            raise PlantError(reason)
        values[name] = float(value) if isinstance(setting.default, float) else value
    if not values["model_file"]:
        raise PlantError("model_file: no model file given")
    path = Path(values["model_file"])
    if base_dir is not None and not path.is_absolute():
        path = base_dir / path
    values["model_file"] = str(path)
    period_to_ns(values["period"])
    sources = source_names(values)
    if sources and command_source_reason(values["command_source"], sources):
        raise PlantError(command_source_reason(values["command_source"], sources))
    try:
        parse_profile_text("load_torque_profile", values["load_torque_profile"])
    except ProfileError as err:
        raise PlantError(str(err)) from err
    model = models.summary(path)
    model_values = models.resolve_values(model, model_overrides, prefix=MODEL_PREFIX)
    return PlantSettings(values=values, model_values=model_values)


def source_names(values: Mapping[str, Any]) -> tuple[str, ...]:
    """The names ``command_sources`` lists (empty: the run did not say)."""
    return tuple(n.strip() for n in values["command_sources"].split(",") if n.strip())


def command_source_reason(source: str, sources: Sequence[str]) -> str:
    """Why ``source`` cannot drive the plant when ``sources`` send the commands ("" if it can).

    A name no node sends commands under would leave every step to wait out the command timeout
    (in lockstep) or hold the safe state (in realtime); empty takes whichever source answers.
    """
    if not source or source in sources:
        return ""
    known = ", ".join(sources) if sources else "none seen"
    return (
        f"command_source: {source!r} is not a command source of this run ({known}; "
        "empty takes any of them)"
    )


def plant_setup(settings: PlantSettings) -> tuple[StateEquations, dict[str, float], float]:
    """The state equations, initial outputs and voltage limit (V, inf without saturation) those
    settings describe: what :func:`build_plant` builds one plant from and a batch run many."""
    eqs = models.equations(settings.model_file, settings.model_values, settings.plant_equations)
    initial = {"theta": settings.initial_position, "omega": settings.initial_velocity}
    if "current" in eqs.output_names:
        initial["current"] = settings.initial_current
    elif settings.initial_current != 0.0:
        raise PlantError("initial_current: the model has no armature current")
    voltage_max = settings.voltage_max if settings.saturation_enabled else math.inf
    return eqs, initial, float(voltage_max)


def build_plant(settings: PlantSettings) -> Plant:
    """The plant those settings describe, at its initial state."""
    eqs, initial, voltage_max = plant_setup(settings)
    return Plant(eqs, settings.period, settings.substeps, voltage_max, initial)


_PLANT_SHAPING = ("substeps", "voltage_max", "saturation_enabled", "plant_equations")


def same_plant(old: PlantSettings, new: PlantSettings) -> bool:
    """Whether two settings build the same plant (a controller swap needs no rebuild)."""
    return dict(old.model_values) == dict(new.model_values) and all(
        old.values[k] == new.values[k] for k in _PLANT_SHAPING
    )


def rebuilt(plant: Plant, old: PlantSettings, new: PlantSettings) -> Plant:
    """The plant after a parameter change: the same one if it builds the same plant, else a new
    one continuing from its physical state and step (the node and the in-process loop share
    this, so both apply a change identically)."""
    if same_plant(old, new):
        return plant
    fresh = build_plant(new)
    fresh.take_state_from(plant)
    return fresh
