"""Declare parameters with descriptors and ranges from the settings table and the model file."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

if TYPE_CHECKING:  # the plant's modules import sympy and scipy; the controllers need neither
    from motor_sim.plant_settings import Setting


def descriptor(
    description: str,
    default: Any,
    minimum=None,
    maximum=None,
    read_only=False,
    choices: Iterable[str] = (),
) -> ParameterDescriptor:
    """A ParameterDescriptor with a range rclpy enforces (float or integer) and the description."""
    text = description
    choices = tuple(choices)
    if choices:
        text += f" One of: {', '.join(choices)}."
    d = ParameterDescriptor(description=text, read_only=read_only)
    if isinstance(default, float) and minimum is not None and maximum is not None:
        d.floating_point_range = [
            FloatingPointRange(from_value=float(minimum), to_value=float(maximum), step=0.0)
        ]
    elif isinstance(default, int) and not isinstance(default, bool) and minimum is not None:
        d.integer_range = [IntegerRange(from_value=int(minimum), to_value=int(maximum), step=1)]
    return d


def declare_settings(node: Node, settings: Iterable[Setting]) -> None:
    """Declare every setting with its typed default, description and range."""
    for s in settings:
        node.declare_parameter(
            s.name,
            s.default,
            descriptor(s.description, s.default, s.minimum, s.maximum, choices=s.choices),
        )


def declare_model_parameters(node: Node, model_file: str, prefix: str) -> None:
    """Declare the model's parameters (``prefix`` + name) with unit, description and range."""
    from motor_sim import models

    model = models.load(model_file)
    for name, spec in model.parameters.items():
        maximum = spec.maximum if spec.maximum is not None else 1e12
        minimum = spec.minimum if spec.minimum is not None else -1e12
        text = f"{spec.description} [{spec.unit}]"
        if spec.minimum_exclusive:
            text += f" Must be > {spec.minimum}."
        node.declare_parameter(
            prefix + name, float(spec.default), descriptor(text, 1.0, minimum, maximum)
        )


def parameter_values(node: Node) -> dict[str, Any]:
    """All declared parameters of ``node`` as a flat name -> value mapping (no use_sim_time)."""
    names = [n for n in node.list_parameters([], 0).names if n != "use_sim_time"]
    return {p.name: p.value for p in node.get_parameters(names)}


def apply_event(node: Node, event: Any) -> str:
    """Apply a scheduled event to ``node`` as a parameter change (:mod:`motor_sim.change_policy`):
    "applied" or the rejection. The node's parameter callback validates it with the same
    rules the in-process loop uses."""
    from rclpy.exceptions import ParameterException
    from rclpy.parameter import Parameter

    from motor_sim.change_policy import APPLIED, event_parameter, fixed, no_parameter, rejected

    if event.kind == "load_torque":
        return APPLIED
    name, value = event_parameter(event)
    if not node.has_parameter(name):
        return rejected(no_parameter(node.get_name(), name))
    if node.describe_parameter(name).read_only:
        return rejected(fixed(name))
    current = node.get_parameter(name).value
    if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    try:
        result = node.set_parameters([Parameter(name, value=value)])[0]
    except (ValueError, TypeError, ParameterException) as err:
        return rejected(str(err))
    return APPLIED if result.successful else rejected(result.reason)
