"""Scheduled events: changes at given simulation times, applied by the node that owns them.

Each node receives the events it executes (a YAML list in its ``events`` parameter) and applies
an event at the first step whose stamp is at or after the event time, before answering that
step, so a lockstep run and the in-process loop apply it at the same step. Kinds:

* ``parameter``: set ``name`` to ``value`` on ``node`` (validated like any parameter change);
* ``reference``: the reference generator switches to a new ``profile``;
* ``swap``: the plant's ``command_source`` becomes ``controller``;
* ``load_torque``: a load-torque ``step`` (N m) or ``ramp`` (N m/s, up to ``final``), added to the
  plant's load profile (compiled into it, so it is exact at the step) and recorded as an event.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from motor_sim import fast_yaml, nodes
from motor_sim.errors import MotorSimError

KINDS = ("parameter", "reference", "swap", "load_torque")
PLANT_NODE = nodes.PLANT
REFERENCE_NODE = nodes.REFERENCE


class EventError(MotorSimError, ValueError):
    """An event is malformed; the message names its index and key."""


@dataclass(frozen=True)
class Event:
    """One scheduled change (``t`` in s of simulation time)."""

    t: float
    kind: str
    node: str
    name: str = ""
    value: Any = None
    label: str = ""

    @property
    def stamp_ns(self) -> int:
        """The event time in integer nanoseconds."""
        return round(self.t * 1e9)

    def as_dict(self) -> dict[str, Any]:
        """Plain form (for parameters, run.json and plots)."""
        return {
            "t": self.t,
            "kind": self.kind,
            "node": self.node,
            "name": self.name,
            "value": self.value,
            "label": self.label,
        }


def _need(spec: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in spec:
        raise EventError(f"{where}: missing key '{key}'")
    return spec[key]


def parse_event(spec: Any, where: str = "events[0]") -> Event:
    """An event from its experiment-file form (see the module docstring)."""
    if not isinstance(spec, Mapping):
        raise EventError(f"{where}: expected a mapping with 't' and 'kind'")
    t = _need(spec, "t", where)
    if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t) or t < 0:
        raise EventError(f"{where}.t: expected a time in s >= 0, got {t!r}")
    kind = _need(spec, "kind", where)
    if kind not in KINDS:
        raise EventError(f"{where}.kind: expected one of {list(KINDS)}, got {kind!r}")
    allowed = {"t", "kind", "label"} | {
        "parameter": {"node", "name", "value"},
        "reference": {"profile"},
        "swap": {"controller"},
        "load_torque": {"step", "ramp", "final"},
    }[kind]
    unknown = sorted(set(spec) - allowed)
    if unknown:
        raise EventError(
            f"{where}.{unknown[0]}: unknown key for a {kind} event (allowed: {sorted(allowed)})"
        )
    t = float(t)
    if kind == "parameter":
        node, name, value = (_need(spec, k, where) for k in ("node", "name", "value"))
        label = spec.get("label", f"{name} = {value}")
        return Event(t, kind, str(node), str(name), value, label)
    if kind == "reference":
        profile = _need(spec, "profile", where)
        return Event(t, kind, REFERENCE_NODE, "profile", profile, spec.get("label", "reference"))
    if kind == "swap":
        controller = str(_need(spec, "controller", where))
        return Event(
            t,
            kind,
            PLANT_NODE,
            "command_source",
            controller,
            spec.get("label", f"swap to {controller}"),
        )
    if ("step" in spec) == ("ramp" in spec):
        raise EventError(f"{where}: a load_torque event has either 'step' or 'ramp'")
    key = "step" if "step" in spec else "ramp"
    amount = spec[key]
    if isinstance(amount, bool) or not isinstance(amount, int | float) or not math.isfinite(amount):
        raise EventError(f"{where}.{key}: expected a number (N m or N m/s), got {amount!r}")
    unit = "N m" if key == "step" else "N m/s"
    # Keys in sorted order, as a node reads them back from its YAML ``events`` parameter: the
    # event's record (``str(value)`` on /servo_sim/events) is then the same in both kinds of run.
    value = {"amount": float(amount), "final": spec.get("final"), "type": key}
    return Event(
        t, kind, PLANT_NODE, key, value, spec.get("label", f"load {key} {amount:g} {unit}")
    )


def parse_events(specs: Any, where: str = "events") -> list[Event]:
    """Events of an experiment file, sorted by time (stable for equal times)."""
    if not isinstance(specs, Sequence) or isinstance(specs, str):
        raise EventError(f"{where}: expected a list of events")
    events = [parse_event(s, f"{where}[{i}]") for i, s in enumerate(specs)]
    return sorted(events, key=lambda e: e.t)


def load_profile_terms(events: Sequence[Event]) -> list[dict[str, Any]]:
    """Profile specs (motor_sim.profiles) of the load-torque events, to add to the load profile."""
    terms = []
    for e in events:
        if e.kind != "load_torque":
            continue
        if e.value["type"] == "step":
            terms.append({"type": "step", "final": e.value["amount"], "start_time": e.t})
        else:
            ramp = {"type": "ramp", "slope": e.value["amount"], "start_time": e.t}
            if e.value["final"] is not None:
                ramp["final"] = float(e.value["final"])
            terms.append(ramp)
    return terms


def to_parameter(events: Sequence[Event]) -> str:
    """The ``events`` parameter of a node: its events as one YAML string."""
    return yaml.safe_dump([e.as_dict() for e in events], default_flow_style=True).strip()


def from_parameter(text: str) -> list[Event]:
    """Events back from a node's ``events`` parameter."""
    if not text.strip():
        return []
    try:
        items = fast_yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise EventError(f"events: not valid YAML ({err})") from err
    if not isinstance(items, list):
        raise EventError("events: expected a YAML list")
    return [
        Event(
            float(i["t"]),
            i["kind"],
            i["node"],
            i.get("name", ""),
            i.get("value"),
            i.get("label", ""),
        )
        for i in items
    ]


class Schedule:
    """The events of one node, handed out once each when their step comes."""

    def __init__(self, events: Sequence[Event]) -> None:
        self._pending = sorted(events, key=lambda e: e.stamp_ns)
        #: Stamp (ns) of the next event not handed out yet (inf: none): a loop that compares
        #: its step's stamp with it calls :meth:`due` only when something is due.
        self.next_ns: float = self._pending[0].stamp_ns if self._pending else math.inf

    def due(self, stamp_ns: int) -> list[Event]:
        """Events with time at or before ``stamp_ns`` not handed out yet, in time order."""
        if not self._pending or self._pending[0].stamp_ns > stamp_ns:
            return []  # the common case, checked in O(1): called at every step
        ready = [e for e in self._pending if e.stamp_ns <= stamp_ns]
        if ready:
            self._pending = self._pending[len(ready) :]
            self.next_ns = self._pending[0].stamp_ns if self._pending else math.inf
        return ready

    def __len__(self) -> int:
        return len(self._pending)
