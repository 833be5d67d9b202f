"""What the controllers and the reference generator let change during a run (the rules of
:mod:`motor_sim.change_policy` for these nodes): gains validated as a whole against the law,
a new reference profile parsed like the node's parameter. The nodes' parameter callbacks and
the in-process loop both call these, so a change has the same outcome in both kinds of run.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from controllers import custom
from controllers.base import ControlLaw
from controllers.errors import ControllersError
from controllers.reference import ReferenceGenerator
from controllers.registry import GAIN_RANGES, default_gains, gain_ranges, gains_from_parameters
from motor_sim import nodes
from motor_sim.change_policy import STEPPING_NODE_FIXED, fixed
from motor_sim.errors import MotorSimError
from motor_sim.profiles import load_spec_text

#: Parameters of a controller node fixed for a run, besides the stepping node's own.
CONTROLLER_FIXED = ("signals", "signal_topics", *STEPPING_NODE_FIXED)
#: Gains fixed for a run where a law has them: another model file brings other signals than the
#: node publishes, and RK4 substeps cost each step its time (1e6 of them stall lockstep); a
#: custom law's class and module directory are what the node hosts.
RUN_FIXED_GAINS = ("model_file", "substeps", *custom.IDENTITY)
#: Parameters of the reference generator fixed for a run, besides the stepping node's own.
REFERENCE_FIXED = ("quantity", "duration", *STEPPING_NODE_FIXED)
#: rclpy's relative tolerance at the ends of a declared range (``Node.PARAM_REL_TOL``).
RANGE_REL_TOL = 1e-6


def range_reason(
    name: str, value: Any, ranges: Mapping[str, tuple[float, float]] = GAIN_RANGES
) -> str:
    """Why a gain is outside its declared range (``ranges``, a ROS FloatingPointRange with
    step 0), in rclpy's words, or "": the node refuses it before its callback runs, and the
    in-process loop and the lab refuse it here with the same line."""
    if name not in ranges or isinstance(value, bool) or not isinstance(value, int | float):
        return ""
    value = float(value)
    low, high = ranges[name]
    if math.isclose(value, low, rel_tol=RANGE_REL_TOL) or math.isclose(
        value, high, rel_tol=RANGE_REL_TOL
    ):
        return ""
    if not low < value < high:
        return f"Parameter {name} out of range Min: {low}, Max: {high}, value: {value}"
    return ""


def gain_reason(kind: str, gains: Mapping[str, Any], changes: Mapping[str, Any]) -> str:
    """Why a ``kind`` node would refuse ``changes`` on top of ``gains`` ("" if it accepts them):
    a changed gain's declared range, then the law's validation of the whole set. What a
    controller checks at start and on every change; :class:`GainChanges` adds the rules of a
    running node (fixed parameters, the feedback signal)."""
    reason = _declared_ranges(kind, gains, changes)
    if reason:
        return reason
    try:
        gains_from_parameters(kind, {**gains, **changes})
    except (ControllersError, TypeError, ValueError) as err:
        return str(err)
    return ""


def _declared_ranges(kind: str, gains: Mapping[str, Any], changes: Mapping[str, Any]) -> str:
    """The first changed double gain of ``kind`` outside its declared range, rclpy's words
    (``gains`` name a custom law)."""
    defaults = default_gains(kind, gains)
    ranges = gain_ranges(kind, gains)
    for name, value in changes.items():
        declared = isinstance(defaults.get(name), float)
        reason = range_reason(name, value, ranges) if declared else ""
        if reason:
            return reason
    return ""


def reference_from_text(profile: str, quantity: str) -> ReferenceGenerator:
    """A reference generator from the YAML ``profile`` parameter."""
    return ReferenceGenerator(load_spec_text("profile", profile), quantity, where="profile")


class GainChanges:
    """A controller's gains: a change is validated as a whole and applied to the law at once
    (from its next update); the feedback signal, a model file and substeps are fixed for the
    run."""

    def __init__(self, kind: str, law: ControlLaw, gains: Mapping[str, Any]) -> None:
        self.kind = kind
        self.node = nodes.controller(kind)
        self.law = law
        self.gains = dict(gains)
        defaults = default_gains(kind, gains)
        self._fixed_gains = {g: defaults[g] for g in RUN_FIXED_GAINS if g in defaults}

    def parameters(self) -> tuple[str, ...]:
        return (*default_gains(self.kind, self.gains), *CONTROLLER_FIXED)

    def set(self, changes: Mapping[str, Any]) -> str:
        proposed = dict(self.gains)
        for name, value in changes.items():
            if name in CONTROLLER_FIXED:
                return fixed(name)
            if name in self._fixed_gains and value != self.gains.get(name, self._fixed_gains[name]):
                return fixed(name)
            if name in proposed:
                proposed[name] = value
        reason = _declared_ranges(self.kind, self.gains, changes)
        if reason:
            return reason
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
