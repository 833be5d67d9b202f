"""Time profiles (step, ramp, sine and sums of them) with analytic first and second derivatives.

Used for voltage sources and controller references alike; derivatives are exact, never numerical.
A step's derivative is taken as zero (its impulse is not representable in a sampled signal).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import yaml

from motor_sim import fast_yaml
from motor_sim.errors import MotorSimError


class ProfileError(MotorSimError, ValueError):
    """A profile specification is malformed; the message names the offending key."""


class Sample(NamedTuple):
    """Value and its first two time derivatives at one instant (a named tuple: one a step)."""

    value: float
    rate: float
    accel: float

    def __add__(self, other: Sample) -> Sample:
        return Sample(self.value + other.value, self.rate + other.rate, self.accel + other.accel)


@dataclass(frozen=True)
class Constant:
    """A constant ``value``."""

    value: float = 0.0

    def __call__(self, t: float) -> Sample:
        return Sample(self.value, 0.0, 0.0)


@dataclass(frozen=True)
class Step:
    """``initial`` before ``start_time``, ``final`` from then on (s, signal units)."""

    final: float
    start_time: float = 0.0
    initial: float = 0.0

    def __call__(self, t: float) -> Sample:
        return Sample(self.final if t >= self.start_time else self.initial, 0.0, 0.0)


@dataclass(frozen=True)
class Ramp:
    """``slope * (t - start_time)`` from ``start_time``, saturating at ``final`` when given."""

    slope: float
    start_time: float = 0.0
    initial: float = 0.0
    final: float | None = None

    def __call__(self, t: float) -> Sample:
        if t < self.start_time:
            return Sample(self.initial, 0.0, 0.0)
        value = self.initial + self.slope * (t - self.start_time)
        if self.final is not None and (value - self.final) * math.copysign(1.0, self.slope) >= 0:
            return Sample(self.final, 0.0, 0.0)
        return Sample(value, self.slope, 0.0)


@dataclass(frozen=True)
class Sine:
    """``amplitude * sin(2 pi frequency t + phase) + offset`` (Hz, rad)."""

    amplitude: float
    frequency: float
    phase: float = 0.0
    offset: float = 0.0

    def __call__(self, t: float) -> Sample:
        w = 2.0 * math.pi * self.frequency
        arg = w * t + self.phase
        a = self.amplitude
        sin = math.sin(arg)
        return Sample(a * sin + self.offset, a * w * math.cos(arg), -a * w * w * sin)


@dataclass(frozen=True)
class Sum:
    """The sum of several profiles."""

    terms: tuple[Any, ...]

    def __call__(self, t: float) -> Sample:
        total = Sample(0.0, 0.0, 0.0)
        for term in self.terms:
            total = total + term(t)
        return total


_KINDS: dict[str, type] = {"constant": Constant, "step": Step, "ramp": Ramp, "sine": Sine}


def _number(spec: Mapping[str, Any], key: str, where: str) -> float:
    value = spec[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ProfileError(f"{where}.{key}: expected a finite number, got {value!r}")
    return float(value)


def parse_profile(spec: Any, where: str = "profile") -> Any:
    """Build a profile from a mapping like ``{type: sine, amplitude: 1.0, frequency: 0.159}``.

    A list builds a :class:`Sum`. ``angular_frequency`` (rad/s) may replace ``frequency`` (Hz)
    for sines, since the paper writes ``sin(t)``. Errors name the key path given in ``where``.
    """
    if isinstance(spec, Sequence) and not isinstance(spec, str):
        if not spec:
            raise ProfileError(f"{where}: an empty list is not a profile")
        return Sum(tuple(parse_profile(s, f"{where}[{i}]") for i, s in enumerate(spec)))
    if not isinstance(spec, Mapping):
        raise ProfileError(f"{where}: expected a mapping with a 'type', got {spec!r}")
    kind = spec.get("type")
    if not isinstance(kind, str) or kind not in _KINDS:
        raise ProfileError(f"{where}.type: expected one of {sorted(_KINDS)}, got {kind!r}")
    cls = _KINDS[kind]
    fields = dict(spec)
    fields.pop("type")
    if kind == "sine" and "angular_frequency" in fields:
        if "frequency" in fields:
            raise ProfileError(f"{where}: give either frequency or angular_frequency, not both")
        fields["frequency"] = _number(fields, "angular_frequency", where) / (2.0 * math.pi)
        fields.pop("angular_frequency")
    allowed = set(cls.__dataclass_fields__)
    unknown = sorted(set(fields) - allowed)
    if unknown:
        raise ProfileError(
            f"{where}.{unknown[0]}: unknown key for a {kind} (allowed: {sorted(allowed)})"
        )
    kwargs = {k: (None if v is None else _number(fields, k, where)) for k, v in fields.items()}
    try:
        return cls(**kwargs)
    except TypeError as err:
        raise ProfileError(f"{where}: {kind} is missing a required key ({err})") from err


def load_spec_text(name: str, text: str) -> Any:
    """The profile spec in a YAML string (a ROS parameter); errors name the parameter."""
    try:
        return fast_yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ProfileError(f"{name}: not valid YAML ({err})") from err


def parse_profile_text(name: str, text: str) -> Any:
    """A profile from a YAML string (a ROS parameter), or None for an empty string."""
    if not text.strip():
        return None
    return parse_profile(load_spec_text(name, text), name)
