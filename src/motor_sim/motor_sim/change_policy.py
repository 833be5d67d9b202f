"""One policy for changes during a run: which event or parameter change a node accepts, what is
refused, and how the outcome is worded. The nodes (through their parameter callbacks) and the
in-process loop both call it, so a change has the same outcome in both kinds of run.

An event becomes a parameter change (:func:`event_parameter`) that the node's :class:`Changes`
validates as a whole: the plant's rules are :mod:`motor_sim.plant_changes` (settings table,
structural settings refused), the voltage source's :class:`VoltageSourceChanges`, the
controllers' and the reference generator's :mod:`controllers.change_policy`. Accepted changes apply
at the next step boundary (the plant, which may need a rebuild) or from the next answer.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import yaml

from motor_sim import nodes
from motor_sim.errors import MotorSimError
from motor_sim.profiles import parse_profile_text

APPLIED = "applied"
#: Parameters every stepping node (controllers, reference, voltage source) has, fixed for a run.
STEPPING_NODE_FIXED = (
    "plant_node",
    "wait_for_subscribers",
    "wait_for_observers",
    "skip_stale_steps",
    "events",
)


def rejected(reason: str) -> str:
    """The recorded outcome of a refused change."""
    return f"rejected: {reason}"


def fixed(name: str) -> str:
    """Why a parameter fixed for the run is refused."""
    return f"{name}: cannot change during a run"


def no_parameter(node: str, name: str) -> str:
    """Why a change of a parameter the node does not have is refused."""
    return f"{node} has no parameter {name!r}"


def event_parameter(event: Any) -> tuple[str, Any]:
    """The parameter change an event stands for: a reference event sets ``profile`` to its YAML
    text, a swap sets ``command_source``, a parameter event sets ``name`` to ``value``."""
    value = event.value
    if event.kind == "reference":
        value = yaml.safe_dump(value, default_flow_style=True).strip()
    return event.name, value


class Changes(Protocol):
    """What a node lets change during a run (its parameters), validated as a whole."""

    node: str

    def parameters(self) -> tuple[str, ...]:
        """The parameter names an event may address."""

    def set(self, changes: Mapping[str, Any]) -> str:
        """Validate and apply ``changes``: "" when accepted, else the reason (nothing applied)."""


def apply_event(target: Changes, event: Any) -> str:
    """Apply a scheduled event to ``target`` as a parameter change: "applied" or the rejection
    (what the node records on /servo_sim/events). A load-torque event is compiled into the
    plant's load profile, so it is applied by construction."""
    if event.kind == "load_torque":
        return APPLIED
    name, value = event_parameter(event)
    if name not in target.parameters():
        return rejected(no_parameter(target.node, name))
    reason = target.set({name: value})
    return rejected(reason) if reason else APPLIED


class VoltageSourceChanges:
    """The voltage source's ``profile``; an empty profile is refused (the source has to say what
    voltage it applies; accepting it and keeping the old one would hide the mistake)."""

    node = nodes.VOLTAGE_SOURCE

    def __init__(self, profile: Any) -> None:
        self.profile = profile

    def parameters(self) -> tuple[str, ...]:
        return ("profile", *STEPPING_NODE_FIXED)

    def set(self, changes: Mapping[str, Any]) -> str:
        profile = self.profile
        for name, value in changes.items():
            if name in STEPPING_NODE_FIXED:
                return fixed(name)
            if name != "profile":
                continue
            if not isinstance(value, str):
                return f"profile: expected a YAML string, got {value!r}"
            try:
                profile = parse_profile_text("profile", value)
            except MotorSimError as err:
                return str(err)
            if profile is None:
                return "profile: empty; give a voltage profile, e.g. {type: constant, value: 0.0}"
        self.profile = profile
        return ""
