"""What the controllers and the reference generator let change during a run (the rules of
:mod:`motor_sim.change_policy` for these nodes): gains validated as a whole against the law,
a new reference profile parsed like the node's parameter. The nodes' parameter callbacks and
the in-process loop both call these, so a change has the same outcome in both kinds of run.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from controllers.base import ControlLaw
from controllers.errors import ControllersError
from controllers.reference import ReferenceGenerator
from controllers.registry import default_gains, gains_from_parameters
from motor_sim import nodes
from motor_sim.change_policy import STEPPING_NODE_FIXED, fixed
from motor_sim.errors import MotorSimError
from motor_sim.profiles import load_spec_text

#: Parameters of a controller node fixed for a run, besides the stepping node's own.
CONTROLLER_FIXED = ("signals", "signal_topics", *STEPPING_NODE_FIXED)
#: Parameters of the reference generator fixed for a run, besides the stepping node's own.
REFERENCE_FIXED = ("quantity", "duration", *STEPPING_NODE_FIXED)


def reference_from_text(profile: str, quantity: str) -> ReferenceGenerator:
    """A reference generator from the YAML ``profile`` parameter."""
    return ReferenceGenerator(load_spec_text("profile", profile), quantity, where="profile")


class GainChanges:
    """A controller's gains: a change is validated as a whole and applied to the law at once
    (from its next update); the feedback signal is fixed for the run."""

    def __init__(self, kind: str, law: ControlLaw, gains: Mapping[str, Any]) -> None:
        self.kind = kind
        self.node = nodes.controller(kind)
        self.law = law
        self.gains = dict(gains)

    def parameters(self) -> tuple[str, ...]:
        return (*default_gains(self.kind), *CONTROLLER_FIXED)

    def set(self, changes: Mapping[str, Any]) -> str:
        proposed = dict(self.gains)
        for name, value in changes.items():
            if name in CONTROLLER_FIXED:
                return fixed(name)
            if name in proposed:
                proposed[name] = value
        try:
            gains = gains_from_parameters(self.kind, proposed)
            if getattr(gains, "feedback", None) != getattr(self.law.gains, "feedback", None):
                return fixed("feedback")
            self.law.set_gains(gains)
        except (ControllersError, TypeError, ValueError) as err:
            return str(err)
        self.gains = proposed
        return ""


class ReferenceChanges:
    """The reference generator's ``profile`` (a YAML string); ``quantity`` is fixed."""

    node = nodes.REFERENCE

    def __init__(self, generator: ReferenceGenerator, quantity: str) -> None:
        self.generator = generator
        self.quantity = quantity

    def parameters(self) -> tuple[str, ...]:
        return ("profile", *REFERENCE_FIXED)

    def set(self, changes: Mapping[str, Any]) -> str:
        generator = self.generator
        for name, value in changes.items():
            if name in REFERENCE_FIXED:
                return fixed(name)
            if name != "profile":
                continue
            if not isinstance(value, str):
                return f"profile: expected a YAML string, got {value!r}"
            try:
                generator = reference_from_text(value, self.quantity)
            except (MotorSimError, ControllersError) as err:
                return str(err)
        self.generator = generator
        return ""
