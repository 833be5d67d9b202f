"""The in-process lockstep loop: plant, reference and controllers stepped exactly as the nodes do.

Step k: the plant's sample of step k, the reference of step k, every controller's answer to it
(or the voltage source's), then the plant advances with the active command. The controllers
also answer the final sample, as the nodes do. The result holds every value the nodes would
publish, per step, so a bag written from it equals the recorder's bag of a ROS run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from controllers.base import Measurement
from controllers.change_policy import GainChanges, ReferenceChanges
from controllers.registry import make_law
from motor_sim import nodes
from motor_sim.change_policy import Changes, VoltageSourceChanges, apply_event
from motor_sim.events import Event, Schedule
from motor_sim.plant import PlantSample
from motor_sim.plant_changes import PlantChanges
from motor_sim.plant_settings import build_plant
from motor_sim.profiles import parse_profile_text
from servo_sim.experiment import Experiment

PLANT_FIELDS = ("theta", "omega", "current", "tach_voltage", "torque", "voltage")
# A step stores its sample's fields after (step, stamp_ns) as they are: the same order.
assert PlantSample._fields[2:] == PLANT_FIELDS


@dataclass
class Trace:
    """Per-step arrays of one run (length steps + 1) plus what the drive counted."""

    stamp_ns: np.ndarray
    plant: dict[str, np.ndarray]
    source: list[str]
    reference: dict[str, np.ndarray] = field(default_factory=dict)
    commands: dict[str, np.ndarray] = field(default_factory=dict)
    signals: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    load_torque: np.ndarray | None = None
    events: list[tuple[int, str, Event, str]] = field(default_factory=list)
    rejected_commands: int = 0
    clamped_commands: int = 0

    @property
    def steps(self) -> int:
        """Number of plant steps (periods) simulated."""
        return len(self.stamp_ns) - 1


def simulate(
    exp: Experiment,
    on_step: Callable[[int, float], None] | None = None,
    observe: Callable[[int, Trace], None] | None = None,
) -> Trace:
    """Run ``exp`` in this process and return its trace; ``observe(k, trace)`` sees step k's
    values as soon as they are in the trace (a live view)."""
    plant = build_plant(exp.plant_settings)
    steps = exp.steps
    n = steps + 1
    load_profile = parse_profile_text("load_torque_profile", exp.plant_settings.load_torque_profile)
    reference = exp.reference.generator() if exp.reference is not None else None
    laws = [(spec.node, make_law(spec.kind, spec.gains)) for spec in exp.controllers]
    plant_changes = PlantChanges(exp.plant_params, exp.plant_settings)
    changes: dict[str, Changes] = {
        spec.node: GainChanges(spec.kind, law, spec.gains)
        for spec, (_, law) in zip(exp.controllers, laws, strict=True)
    }
    if reference is None:
        voltage = changes[nodes.VOLTAGE_SOURCE] = VoltageSourceChanges(exp.voltage_profile)
    else:
        references = changes[nodes.REFERENCE] = ReferenceChanges(reference, exp.reference.quantity)
    schedules = {node: Schedule(exp.events_for(node)) for node in (nodes.PLANT, *exp.driver_nodes)}
    active = plant_changes.command_source or nodes.VOLTAGE_SOURCE
    # Each group of columns is one Fortran-order block: a step stores one row, and every
    # column stays a contiguous array (a view) that a live view sees filled as it goes.
    plant_block = np.empty((n, len(PLANT_FIELDS)), order="F")
    trace = Trace(
        stamp_ns=np.arange(n, dtype=np.int64) * plant.period_ns,
        plant={f: plant_block[:, i] for i, f in enumerate(PLANT_FIELDS)},
        source=[""] * n,
        load_torque=np.empty(steps) if load_profile is not None else None,
    )
    if reference is not None:
        ref_block = np.empty((n, 3), order="F")
        trace.reference = {q: ref_block[:, i] for i, q in enumerate(("theta", "omega", "accel"))}
    answering = []
    for node, law in laws:
        command = trace.commands[node] = np.empty(n)
        block = np.empty((n, len(law.SIGNALS)), order="F")
        trace.signals[node] = {name: block[:, i] for i, name in enumerate(law.SIGNALS)}
        answering.append((law, command, block))
    if reference is None:
        voltage_column = trace.commands[nodes.VOLTAGE_SOURCE] = np.empty(n)
    source = ""
    drivers = [(node, schedules[node]) for node in exp.driver_nodes]
    plant_schedule = schedules[nodes.PLANT]
    period_ns = plant.period_ns
    active_column = trace.commands.get(active)
    for k in range(n):
        s = plant.sample()
        t = s.t
        ns = k * period_ns
        plant_block[k] = s[2:]
        trace.source[k] = source
        # The drivers apply their events before answering step k, the plant before stepping.
        for node, schedule in drivers:
            if ns >= schedule.next_ns:
                for event in schedule.due(ns):
                    trace.events.append((ns, node, event, apply_event(changes[node], event)))
        if reference is None:
            voltage_column[k] = voltage.profile(t).value
        else:
            ref = references.generator(t)
            ref_block[k] = ref.theta, ref.omega, ref.accel
            # What /motor/state carries: the tach voltage too where the model has one (NaN else).
            measured = Measurement(s.theta, s.omega, s.tach_voltage)
            for law, command, block in answering:
                command[k] = law.update(t, measured, ref)
                block[k] = law.signal_values()
        if on_step is not None:
            on_step(k, t)
        if observe is not None:
            observe(k, trace)
        if k == steps:
            break
        due = plant_schedule.due(ns) if ns >= plant_schedule.next_ns else None
        if due:
            for event in due:
                trace.events.append((ns, nodes.PLANT, event, apply_event(plant_changes, event)))
            # Only an applied event changes the plant's settings (rebuild, command source).
            plant = plant_changes.rebuild(plant)
            active = plant_changes.command_source or active
            active_column = trace.commands[active]
        load = 0.0
        if load_profile is not None:
            load = load_profile(t).value
            trace.load_torque[k] = load
        source = active
        plant.step(active_column[k], load)
    trace.rejected_commands = plant.rejected_commands
    trace.clamped_commands = plant.clamped_commands
    return trace
