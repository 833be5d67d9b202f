"""Data model of a bond graph: parameters, elements, bonds, outputs and the model holding them."""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import sympy as sp

from motor_sim.bondgraph.errors import BondGraphError


class ElementKind(enum.Enum):
    """Element types; the value is the spelling used in model files."""

    SE = "Se"
    SF = "Sf"
    R = "R"
    C = "C"
    I = "I"  # noqa: E741 - the standard bond graph name of the inertance element
    TF = "TF"
    MTF = "MTF"
    GY = "GY"
    MGY = "MGY"
    MSE = "MSe"
    MSF = "MSf"
    OPAMP = "OpAmp"
    DE = "De"
    DF = "Df"
    ZERO = "0"
    ONE = "1"

    @property
    def is_source(self) -> bool:
        """Whether the element is an effort or flow source."""
        return self in (ElementKind.SE, ElementKind.SF)

    @property
    def imposes_effort(self) -> bool:
        """Fixed-causality one-ports that impose effort: Se, MSe, OpAmp and the flow sensor Df."""
        return self in (ElementKind.SE, ElementKind.MSE, ElementKind.OPAMP, ElementKind.DF)

    @property
    def imposes_flow(self) -> bool:
        """Fixed-causality one-ports that impose flow: Sf, MSf and the effort sensor De."""
        return self in (ElementKind.SF, ElementKind.MSF, ElementKind.DE)

    @property
    def is_sensor(self) -> bool:
        """Whether the element is an activated bond's sensing end (De, Df): it draws no power."""
        return self in (ElementKind.DE, ElementKind.DF)

    @property
    def is_gyrator(self) -> bool:
        """Whether the element is a (modulated) gyrator."""
        return self in (ElementKind.GY, ElementKind.MGY)

    @property
    def is_storage(self) -> bool:
        """Whether the element stores energy (I or C)."""
        return self in (ElementKind.I, ElementKind.C)

    @property
    def is_junction(self) -> bool:
        """Whether the element is a 0- or 1-junction."""
        return self in (ElementKind.ZERO, ElementKind.ONE)

    @property
    def is_two_port(self) -> bool:
        """Whether the element is a transformer or gyrator."""
        return self in (ElementKind.TF, ElementKind.MTF, ElementKind.GY, ElementKind.MGY)

    @property
    def n_ports(self) -> int | None:
        """Number of bonds the element takes; ``None`` for junctions (two or more)."""
        if self.is_junction:
            return None
        return 2 if self.is_two_port else 1


class SourceRole(enum.Enum):
    """What a source stands for, so the plant node knows how to drive it."""

    COMMAND = "command"
    LOAD_TORQUE = "load_torque"
    FIXED = "fixed"
    REFERENCE = "reference"


class ResistorLaw(enum.Enum):
    """Constitutive laws of R elements."""

    LINEAR = "linear"
    COULOMB = "coulomb"
    EXPRESSION = "expression"


@dataclass(frozen=True)
class ParameterSpec:
    """A model parameter with its SI default, unit and admissible range (what ROS declares)."""

    name: str
    default: float
    unit: str
    description: str
    minimum: float
    maximum: float
    minimum_exclusive: bool = False

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies in the admissible range."""
        if not math.isfinite(value) or value > self.maximum:
            return False
        return value > self.minimum if self.minimum_exclusive else value >= self.minimum

    def range_text(self) -> str:
        """The range in interval notation, e.g. ``(0, 1e+06]``."""
        return f"{'(' if self.minimum_exclusive else '['}{self.minimum:g}, {self.maximum:g}]"


@dataclass(frozen=True)
class Element:
    """One bond graph element.

    ``modulus`` is the parameter expression (resistance, inertance, compliance, TF/GY modulus or
    Coulomb level); ``efficiency`` is the TF/MTF efficiency expression; sources carry an input name,
    a role and a default value; nonlinear R elements carry ``law`` and ``law_expression`` (in the
    symbol ``flow``). Signal-driven elements: ``expression`` is the effort (MSe) or flow (MSf) in
    signals, inputs and parameters; an MTF/MGY ``modulus`` may contain signals; an OpAmp senses the
    efforts of ``minus`` and ``plus`` (``None`` = ground) with open-loop ``modulus`` (gain) G, or
    the limit G -> oo when ``ideal``.
    """

    name: str
    kind: ElementKind
    modulus: sp.Expr | None = None
    efficiency: sp.Expr | None = None
    role: SourceRole | None = None
    input_name: str | None = None
    default: float = 0.0
    law: ResistorLaw = ResistorLaw.LINEAR
    law_expression: sp.Expr | None = None
    expression: sp.Expr | None = None
    minus: str | None = None
    plus: str | None = None
    ideal: bool = False
    description: str = ""
    line: int | None = None

    @property
    def is_nonlinear(self) -> bool:
        """Whether the element is an R with a nonlinear law."""
        return self.kind is ElementKind.R and self.law is not ResistorLaw.LINEAR

    def label(self) -> str:
        """Standard ``type : name`` label (junctions are just their symbol)."""
        if self.kind.is_junction:
            return self.kind.value
        return f"{self.kind.value} : {self.name}"


@dataclass(frozen=True)
class Bond:
    """A power bond; the half-arrow points from ``tail`` to ``head`` (positive power direction)."""

    name: str
    tail: str
    head: str
    line: int | None = None

    def other(self, element: str) -> str:
        """The element at the opposite end from ``element``."""
        return self.head if element == self.tail else self.tail

    def points_into(self, element: str) -> bool:
        """Whether positive power flows into ``element`` along this bond."""
        return self.head == element


class OutputKind(enum.Enum):
    """How an output is computed."""

    FLOW = "flow"
    EFFORT = "effort"
    INTEGRAL_OF_FLOW = "integral_of_flow"
    EXPRESSION = "expression"


@dataclass(frozen=True)
class OutputSpec:
    """A declared output: ``target`` is an element, junction or bond name, or an expression text."""

    name: str
    kind: OutputKind
    target: str
    unit: str = ""
    description: str = ""
    line: int | None = None


class InitialKind(enum.Enum):
    """How an initial condition of a storage element is given."""

    EFFORT = "effort"  # C: q(0) = C e(0)
    FLOW = "flow"  # I: p(0) = I f(0)
    STATE = "state"  # the charge or momentum itself


@dataclass(frozen=True)
class InitialCondition:
    """Initial value of one storage element's state, as a parameter expression."""

    element: str
    kind: InitialKind
    value: sp.Expr
    line: int | None = None


@dataclass(frozen=True, eq=False)
class BondGraphModel:
    """A loaded bond graph model; compared and hashed by identity so derivations can be cached."""

    name: str
    description: str
    parameters: Mapping[str, ParameterSpec]
    elements: Mapping[str, Element]
    bonds: tuple[Bond, ...]
    outputs: tuple[OutputSpec, ...]
    layout: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    path: str = ""
    signals: tuple[OutputSpec, ...] = ()
    initial: Mapping[str, InitialCondition] = field(default_factory=dict)
    #: Signal inputs (activated bonds from outside the graph: measurements, references), by
    #: name -> default value; they follow the sources' inputs in the input order.
    signal_inputs: Mapping[str, float] = field(default_factory=dict)

    def input_names(self) -> tuple[str, ...]:
        """Every input in order: the sources' inputs, then the signal inputs."""
        return tuple(str(s.input_name) for s in self.sources()) + tuple(self.signal_inputs)

    def input_defaults(self) -> dict[str, float]:
        """Default value of every input, by name."""
        out = {str(s.input_name): s.default for s in self.sources()}
        out.update(self.signal_inputs)
        return out

    def defaults(self) -> dict[str, float]:
        """Default value of every parameter, by name."""
        return {name: spec.default for name, spec in self.parameters.items()}

    def bonds_of(self, element: str) -> tuple[Bond, ...]:
        """Bonds attached to ``element``, in file order."""
        return tuple(b for b in self.bonds if element in (b.tail, b.head))

    def signal_names(self) -> tuple[str, ...]:
        """Names of the signals (activated bonds): the ``signals:`` block, then De/Df sensors."""
        sensors = tuple(n for n, e in self.elements.items() if e.kind.is_sensor)
        return tuple(s.name for s in self.signals) + sensors

    def sources(self) -> tuple[Element, ...]:
        """Source elements in file order (their order is the input order)."""
        return tuple(e for e in self.elements.values() if e.kind.is_source)

    def symbols(self) -> dict[str, sp.Symbol]:
        """Real sympy symbol of every parameter, by name."""
        return {name: sp.Symbol(name, real=True) for name in self.parameters}

    def resolve_values(self, values: Mapping[str, float] | None = None) -> dict[str, float]:
        """Defaults overridden by ``values``, rejecting unknown names and out-of-range values."""
        merged = self.defaults()
        if values:
            unknown = sorted(set(values) - set(self.parameters))
            if unknown:
                raise BondGraphError(
                    f"model '{self.name}' has no parameter(s) {', '.join(map(repr, unknown))} "
                    f"(known: {', '.join(self.parameters)})"
                )
            merged.update({k: float(v) for k, v in values.items()})
        for name, value in merged.items():
            spec = self.parameters[name]
            if not spec.contains(value):
                raise BondGraphError(
                    f"parameter '{name}' = {value!r} is outside its range {spec.range_text()}"
                    f" {spec.unit}".rstrip()
                )
        return merged
