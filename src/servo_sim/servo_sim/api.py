"""``simulate(plant, controller, reference, duration)``: a closed loop as a python-control response.

The arguments become the mapping an experiment file holds, validated by the experiment loader
(:func:`servo_sim.experiment.experiment_from_mapping`) and stepped by the loop of
``servo-sim run --in-process`` (:func:`servo_sim.sim.loop.simulate`): an experiment file is one
way to write these arguments down, and the same run gives the same samples either way. The
response holds the columns ``servo-sim export`` writes for that run (docs/python_api.md).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from controllers import custom
from controllers.base import ControlLaw, Gains
from controllers.registry import AUTO_WHEN_ZERO, LAWS
from servo_sim.experiment import Experiment, experiment_from_mapping

if TYPE_CHECKING:
    import control

#: Exported columns that are the loop's external inputs (the rest are outputs).
INPUT_COLUMNS = ("theta_ref", "omega_ref", "accel_ref", "load_torque")
#: Where the errors of :func:`simulate` say they come from (``simulate(): controllers[0]...``).
WHERE = "simulate()"


@dataclasses.dataclass(frozen=True)
class PlantConfig:
    """The plant of a simulation as an experiment names it: its ``model`` file, ``parameters``
    file (the plant node's ROS parameters) and ``plant`` settings; paths absolute."""

    model: str | None = None
    parameters: str | None = None
    settings: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def keys(self) -> dict[str, Any]:
        """The experiment keys ``model``, ``parameters`` and ``plant`` this plant gives."""
        out: dict[str, Any] = {}
        if self.model is not None:
            out["model"] = self.model
        if self.parameters is not None:
            out["parameters"] = self.parameters
        if self.settings:
            out["plant"] = dict(self.settings)
        return out

    @classmethod
    def build(
        cls,
        model: str | Path | None = None,
        parameters: str | Path | None = None,
        values: Mapping[str, float] | None = None,
        settings: Mapping[str, Any] | None = None,
    ) -> PlantConfig:
        """:func:`plant`'s result (paths resolved against the current directory)."""
        given = dict(settings or {})
        if values:
            given["model"] = dict(values)
        return cls(
            model=None if model is None else str(Path(model).resolve()),
            parameters=None if parameters is None else str(Path(parameters).resolve()),
            settings=given,
        )


def plant(
    model: str | Path | None = None,
    *,
    parameters: str | Path | None = None,
    values: Mapping[str, float] | None = None,
    **settings: Any,
) -> PlantConfig:
    """The plant: a bond-graph ``model`` file and/or a plant ``parameters`` file
    (``config/motor_sim.yaml``), ``values`` overriding the model's values (``plant.model`` of an
    experiment), ``settings`` the plant settings (``period``, ``substeps``, ``voltage_max``,
    ``initial_position`` ...: docs/experiments.md). Paths are relative to the current directory.
    """
    return PlantConfig.build(model, parameters, values, settings)


def simulate(
    plant: PlantConfig | str | Path,
    controller: ControlLaw | Mapping[str, Any] | Sequence[Any] | None,
    reference: float | Mapping[str, Any] | Sequence[Any],
    duration: float,
    *,
    events: Sequence[Mapping[str, Any]] = (),
    quantity: str = "theta",
    load_torque: float | Mapping[str, Any] | Sequence[Any] | None = None,
    active: str | None = None,
    name: str = "simulate",
) -> control.TimeResponseData:
    """Simulate ``plant`` under ``controller`` tracking ``reference`` for ``duration`` s.

    Parameters
    ----------
    plant
        A :class:`PlantConfig` (see :func:`plant`), or a model file.
    controller
        A law (a :class:`controllers.base.ControlLaw`, built in or one's own: its class and
        gains are used, a fresh instance runs), or an experiment's controller entry
        (``{"type": "pid", "gains": {...}}``, ``{"type": "custom", "law": "module:Class",
        "path": "dir", "gains": {...}}``), or a list of these (all run, ``active`` or the first
        drives the plant; a ``swap`` event changes it). ``None``: open loop, ``reference`` is
        then the terminal voltage (V).
    reference
        theta_d in rad (or omega_d in rad/s with ``quantity="omega"``): a number is a step to
        it at t = 0; else a profile as in an experiment (``{"type": "sine", ...}``, a list).
    duration
        Simulated time in s.
    events
        Scheduled changes as in an experiment's ``events`` (load steps, gain changes, swaps).
    load_torque
        Load torque profile in N m at the output shaft (a number: constant).
    name
        The response's title.

    Returns
    -------
    control.TimeResponseData
        ``time`` in s (one sample per plant period, ``duration / period + 1`` of them);
        ``inputs`` the reference (``theta_ref``, ``omega_ref``, ``accel_ref``) and
        ``load_torque`` where present, or the voltage command in open loop; ``outputs`` every
        other column ``servo-sim export`` writes for this run (``theta``, ``omega``,
        ``current``, ``tach_voltage``, ``voltage``, ``voltage_command``, the active law's
        ``error`` ...), by name in ``output_labels``; no states.

    Raises
    ------
    ConfigError
        An argument is invalid; the message names it as an experiment key
        (``simulate(): controllers[0].gains: ...``).
    """
    exp = as_experiment(
        plant, controller, reference, duration, events=events, quantity=quantity,
        load_torque=load_torque, active=active, name=name,
    )  # fmt: skip
    return run(exp)


def as_experiment(
    plant: PlantConfig | str | Path,
    controller: ControlLaw | Mapping[str, Any] | Sequence[Any] | None,
    reference: float | Mapping[str, Any] | Sequence[Any],
    duration: float,
    *,
    events: Sequence[Mapping[str, Any]] = (),
    quantity: str = "theta",
    load_torque: float | Mapping[str, Any] | Sequence[Any] | None = None,
    active: str | None = None,
    name: str = "simulate",
) -> Experiment:
    """The validated :class:`~servo_sim.experiment.Experiment` :func:`simulate` runs."""
    if not isinstance(plant, PlantConfig):
        plant = PlantConfig.build(plant)
    data: dict[str, Any] = {"name": name, **plant.keys(), "duration": duration}
    profile = _profile(reference)
    if controller is None:
        data["source"] = {"voltage": profile}
    else:
        laws = [controller] if isinstance(controller, ControlLaw | Mapping) else list(controller)
        data["reference"] = {"quantity": quantity, "profile": profile}
        data["controllers"] = [_entry(c) for c in laws]
        if active is not None:
            data["active"] = active
    if events:
        data["events"] = [dict(e) for e in events]
    if load_torque is not None:
        data["load_torque"] = _profile(load_torque, kind="constant")
    return experiment_from_mapping(data, WHERE)


def run(exp: Experiment) -> control.TimeResponseData:
    """Step ``exp`` in this process and give its response (as :func:`simulate`)."""
    import control

    from servo_sim.analysis.export import build_table
    from servo_sim.experiment.topology import recorded_topics
    from servo_sim.results.rundir import plant_outputs
    from servo_sim.sim import loop
    from servo_sim.sim.trace_data import trace_run_data

    trace = loop.simulate(exp)
    types = recorded_topics(exp, plant_outputs(exp), ros=False)
    table = build_table(trace_run_data(exp, trace, types, {}, Path(exp.name)))
    numeric = [c for c in table if c not in ("t", "controller")]
    inputs = [c for c in numeric if c in INPUT_COLUMNS]
    if not exp.closed_loop:
        inputs = [c for c in ("voltage_command", "load_torque") if c in table]
    outputs = [c for c in numeric if c not in inputs]
    return control.TimeResponseData(
        table["t"],
        [table[c] for c in outputs],
        inputs=[table[c] for c in inputs],
        output_labels=outputs,
        input_labels=inputs,
        issiso=False,
        title=exp.name,
        sysname=exp.name,
    )


def _profile(value: Any, kind: str = "step") -> Any:
    """A number as a step to it at t = 0 (or a constant), else the profile as given."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        if kind == "constant":
            return {"type": "constant", "value": float(value)}
        return {"type": "step", "final": float(value), "start_time": 0.0}
    return value


def _entry(controller: Any) -> dict[str, Any]:
    """An experiment's controller entry for a law or an entry (paths made absolute)."""
    if isinstance(controller, ControlLaw):
        gains = _parameter_values(controller.gains)
        for kind, (law_cls, _) in LAWS.items():
            if type(controller) is law_cls:
                return {"type": kind, "gains": gains}
        return {"type": custom.CUSTOM, "law": custom.reference_of(type(controller)),
                "gains": gains}  # fmt: skip
    if not isinstance(controller, Mapping):
        raise TypeError(f"controller: expected a ControlLaw or a mapping, got {controller!r}")
    entry = dict(controller)
    if isinstance(entry.get("path"), str):
        entry["path"] = str(Path(entry["path"]).resolve())
    gains = entry.get("gains")
    if isinstance(gains, Mapping) and isinstance(gains.get("model_file"), str):
        entry["gains"] = {**gains, "model_file": str(Path(gains["model_file"]).resolve())}
    return entry


def _parameter_values(gains: Gains) -> dict[str, Any]:
    """A law's gains as an experiment writes them (None, "automatic", as 0.0; lists)."""
    values = {}
    for name, value in gains.as_dict().items():
        if value is None and name in AUTO_WHEN_ZERO:
            value = 0.0
        values[name] = list(value) if isinstance(value, tuple) else value
    return values
