"""Loading of bond graph model files (YAML), with every error located by file, key and line."""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import sympy as sp
import yaml

from motor_sim import fast_yaml
from motor_sim.bondgraph.elements import (
    Bond,
    BondGraphModel,
    Element,
    ElementKind,
    InitialCondition,
    InitialKind,
    OutputKind,
    OutputSpec,
    ParameterSpec,
    ResistorLaw,
    SourceRole,
)
from motor_sim.bondgraph.errors import ModelFileError
from motor_sim.bondgraph.expressions import ExpressionError, parse_expression

_TOP_REQUIRED = ("name", "parameters", "elements", "bonds", "outputs")
_TOP_OPTIONAL = ("description", "layout", "inputs", "signals", "initial")
_PARAM_REQUIRED = ("value", "unit", "description", "min", "max")
_PARAM_OPTIONAL = ("min_exclusive",)
_COMMON = ("type", "description")
# Keys each element type accepts (beyond type/description) and which of them are required.
_ELEMENT_KEYS: dict[ElementKind, tuple[tuple[str, ...], tuple[str, ...]]] = {
    ElementKind.SE: (("role", "input", "value"), ("role",)),
    ElementKind.SF: (("role", "input", "value"), ("role",)),
    ElementKind.R: (("parameter", "law", "expression"), ()),
    ElementKind.C: (("parameter",), ("parameter",)),
    ElementKind.I: (("parameter",), ("parameter",)),
    ElementKind.TF: (("parameter", "efficiency"), ("parameter",)),
    ElementKind.MTF: (("parameter", "efficiency", "orientation"), ("parameter",)),
    ElementKind.GY: (("parameter",), ("parameter",)),
    ElementKind.MGY: (("parameter",), ("parameter",)),
    ElementKind.MSE: (("expression",), ("expression",)),
    ElementKind.MSF: (("expression",), ("expression",)),
    ElementKind.OPAMP: (("minus", "plus", "gain", "ideal"), ("minus",)),
    ElementKind.DE: ((), ()),
    ElementKind.DF: ((), ()),
    ElementKind.ZERO: ((), ()),
    ElementKind.ONE: ((), ()),
}
_OUTPUT_KINDS = tuple(k.value for k in OutputKind)
# MTF orientations: the project's TF convention, or the BondLib/20-sim one (modulus inverted).
_ORIENTATIONS = ("f1 = m f2", "f2 = m f1")


class _Reader:
    """Walks a composed YAML node tree, converting values and raising located errors."""

    def __init__(self, path: str) -> None:
        self.path = path
        self._constructor = yaml.SafeLoader("")

    def error(self, node: yaml.Node | None, key: str, message: str) -> ModelFileError:
        """A ``ModelFileError`` located at ``node``."""
        line = node.start_mark.line + 1 if node is not None else None
        return ModelFileError(self.path, key, line, message)

    def mapping(
        self,
        node: yaml.Node,
        key: str,
        required: tuple[str, ...] = (),
        optional: tuple[str, ...] | None = (),
    ) -> dict[str, tuple[yaml.Node, yaml.Node]]:
        """Entries of a mapping node as ``name -> (key node, value node)``, checking the keys.

        ``optional=None`` accepts any key (for user-named entries such as element names).
        """
        if not isinstance(node, yaml.MappingNode):
            raise self.error(node, key, f"expected a mapping, got {_describe(node)}")
        entries: dict[str, tuple[yaml.Node, yaml.Node]] = {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                raise self.error(knode, key, "mapping keys must be plain names")
            name = str(knode.value)
            sub = f"{key}.{name}" if key else name
            if name in entries:
                raise self.error(knode, sub, "duplicate key")
            if optional is not None and name not in required and name not in optional:
                allowed = ", ".join(required + optional)
                raise self.error(knode, sub, f"unknown key '{name}' (allowed: {allowed})")
            entries[name] = (knode, vnode)
        for name in required:
            if name not in entries:
                raise self.error(node, f"{key}.{name}" if key else name, "missing required key")
        return entries

    def scalar(self, node: yaml.Node, key: str) -> Any:
        """Python value of a scalar node."""
        if not isinstance(node, yaml.ScalarNode):
            raise self.error(node, key, f"expected a single value, got {_describe(node)}")
        return self._constructor.construct_object(node)

    def string(self, node: yaml.Node, key: str) -> str:
        """A non-empty string value (numbers are accepted as their text, e.g. junction ``1``)."""
        value = self.scalar(node, key)
        if value is None or isinstance(value, bool) or str(node.value).strip() == "":
            raise self.error(node, key, "expected a non-empty string")
        return str(node.value)

    def number(self, node: yaml.Node, key: str) -> float:
        """A finite real number."""
        value = self.scalar(node, key)
        if isinstance(value, str) and not node.style:
            # YAML 1.1 reads plain ``1.0e6`` (no exponent sign) as a string; accept it as a number.
            # (A plain scalar's style is None from PyYAML's parser, "" from libyaml's.)
            with contextlib.suppress(ValueError):
                value = float(value)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(node, key, f"expected a number, got {node.value!r}")
        if not math.isfinite(float(value)):
            raise self.error(node, key, f"expected a finite number, got {node.value!r}")
        return float(value)

    def boolean(self, node: yaml.Node, key: str) -> bool:
        """A boolean."""
        value = self.scalar(node, key)
        if not isinstance(value, bool):
            raise self.error(node, key, f"expected true or false, got {node.value!r}")
        return value

    def identifier(self, node: yaml.Node, key: str) -> str:
        """A name usable as a symbol: a Python identifier."""
        name = self.string(node, key)
        if not name.isidentifier():
            raise self.error(node, key, f"'{name}' is not a valid name (letters, digits, _)")
        return name

    def expression(self, node: yaml.Node, key: str, symbols: Mapping[str, sp.Symbol]) -> sp.Expr:
        """A sympy expression over ``symbols``."""
        value = self.scalar(node, key)
        if isinstance(value, bool) or value is None:
            raise self.error(node, key, "expected an expression")
        try:
            return parse_expression(str(node.value), symbols)
        except ExpressionError as err:
            raise self.error(node, key, str(err)) from err


def _describe(node: yaml.Node) -> str:
    """Short name of a node's kind for error messages."""
    if isinstance(node, yaml.MappingNode):
        return "a mapping"
    if isinstance(node, yaml.SequenceNode):
        return "a list"
    return f"{node.value!r}"


def load_model(path: str | os.PathLike[str]) -> BondGraphModel:
    """Load and validate a bond graph model file.

    Parameters
    ----------
    path
        YAML model file (format in ``docs/bond_graph.md``).

    Returns
    -------
    BondGraphModel
        The validated model.

    Raises
    ------
    ModelFileError
        On unreadable files, bad YAML, unknown/missing keys, wrong types, dangling bonds or
        undefined parameters; the message starts with ``path:line: key:``.
    """
    shown = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise ModelFileError(shown, "", None, f"cannot read model file: {err}") from err
    try:
        root = fast_yaml.compose(text)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        line = mark.line + 1 if mark is not None else None
        raise ModelFileError(shown, "", line, f"invalid YAML: {err.problem}") from err
    except yaml.YAMLError as err:
        raise ModelFileError(shown, "", None, f"invalid YAML: {err}") from err
    if root is None:
        raise ModelFileError(shown, "", 1, "empty model file")
    return _parse_model(_Reader(shown), root)


def _parse_model(r: _Reader, root: yaml.Node) -> BondGraphModel:
    """Build the model from the root node."""
    top = r.mapping(root, "", _TOP_REQUIRED, _TOP_OPTIONAL)
    name = r.identifier(top["name"][1], "name")
    description = r.string(top["description"][1], "description") if "description" in top else ""
    parameters = _parse_parameters(r, top["parameters"][1])
    symbols = {n: sp.Symbol(n, real=True) for n in parameters}
    signal_node = top["signals"][1] if "signals" in top else None
    signal_inputs = _parse_inputs(r, top["inputs"][1], symbols) if "inputs" in top else {}
    extra = _signal_symbols(r, top["elements"][1], signal_node, symbols)
    for signal in signal_inputs:  # not ``name``: that is the model's
        if signal in extra:
            raise r.error(
                top["inputs"][1], f"inputs.{signal}", f"'{signal}' is already a signal or input"
            )
        extra[signal] = sp.Symbol(signal, real=True)
    elements = _parse_elements(r, top["elements"][1], symbols, extra)
    bonds = _parse_bonds(r, top["bonds"][1], elements)
    _check_ports(r, top["elements"][1], elements, bonds)
    _check_signal_ends(r, top["elements"][1], elements, bonds)
    signals = (
        _parse_outputs(r, signal_node, elements, bonds, {**symbols, **extra}, "signals")
        if signal_node is not None
        else ()
    )
    outputs = _parse_outputs(r, top["outputs"][1], elements, bonds, {**symbols, **extra})
    clash = {o.name for o in outputs} & {s.name for s in signals}
    if clash:
        both = sorted(clash)[0]
        raise r.error(top["outputs"][1], f"outputs.{both}", f"'{both}' is also a signal name")
    initial = _parse_initial(r, top["initial"][1], elements, symbols) if "initial" in top else {}
    layout = _parse_layout(r, top["layout"][1], elements) if "layout" in top else {}
    return BondGraphModel(
        name=name,
        description=description,
        parameters=parameters,
        elements=elements,
        bonds=bonds,
        outputs=outputs,
        layout=layout,
        path=r.path,
        signals=signals,
        initial=initial,
        signal_inputs=signal_inputs,
    )


def _parse_parameters(r: _Reader, node: yaml.Node) -> dict[str, ParameterSpec]:
    """The ``parameters:`` section."""
    specs: dict[str, ParameterSpec] = {}
    for pname, (knode, vnode) in r.mapping(node, "parameters", optional=None).items():
        key = f"parameters.{pname}"
        r.identifier(knode, key)
        fields = r.mapping(vnode, key, _PARAM_REQUIRED, _PARAM_OPTIONAL)
        value = r.number(fields["value"][1], f"{key}.value")
        lo = r.number(fields["min"][1], f"{key}.min")
        hi = r.number(fields["max"][1], f"{key}.max")
        excl = (
            r.boolean(fields["min_exclusive"][1], f"{key}.min_exclusive")
            if ("min_exclusive" in fields)
            else False
        )
        spec = ParameterSpec(
            name=pname,
            default=value,
            unit=str(r.scalar(fields["unit"][1], f"{key}.unit") or ""),
            description=r.string(fields["description"][1], f"{key}.description"),
            minimum=lo,
            maximum=hi,
            minimum_exclusive=excl,
        )
        if lo > hi:
            raise r.error(fields["min"][1], f"{key}.min", f"min {lo:g} exceeds max {hi:g}")
        if not spec.contains(value):
            raise r.error(
                fields["value"][1],
                f"{key}.value",
                f"default {value:g} is outside the range {spec.range_text()}",
            )
        specs[pname] = spec
    return specs


def _parse_elements(
    r: _Reader,
    node: yaml.Node,
    symbols: Mapping[str, sp.Symbol],
    signals: Mapping[str, sp.Symbol],
) -> dict[str, Element]:
    """The ``elements:`` section; ``signals`` are the names signal-driven elements may use."""
    elements: dict[str, Element] = {}
    inputs: set[str] = set()
    kinds = {k.value: k for k in ElementKind}
    for ename, (knode, vnode) in r.mapping(node, "elements", optional=None).items():
        key = f"elements.{ename}"
        r.identifier(knode, key)
        if ename in symbols:
            raise r.error(knode, key, f"element name '{ename}' is also a parameter name")
        fields = r.mapping(vnode, key, ("type",), None)
        type_text = r.string(fields["type"][1], f"{key}.type")
        if type_text not in kinds:
            raise r.error(
                fields["type"][1],
                f"{key}.type",
                f"unknown element type '{type_text}' (expected one of {', '.join(kinds)})",
            )
        kind = kinds[type_text]
        allowed, required = _ELEMENT_KEYS[kind]
        fields = r.mapping(vnode, key, ("type", *required), _COMMON + allowed)
        values: dict[str, Any] = {"name": ename, "kind": kind, "line": knode.start_mark.line + 1}
        if "description" in fields:
            values["description"] = r.string(fields["description"][1], f"{key}.description")
        if "parameter" in fields:
            allowed_names = {**symbols, **signals} if kind.is_two_port else symbols
            values["modulus"] = r.expression(
                fields["parameter"][1], f"{key}.parameter", allowed_names
            )
            if kind in (ElementKind.TF, ElementKind.GY) and values["modulus"].free_symbols & set(
                signals.values()
            ):
                raise r.error(fields["parameter"][1], f"{key}.parameter", "use MTF/MGY")
        if "orientation" in fields:
            text = r.string(fields["orientation"][1], f"{key}.orientation")
            if text not in _ORIENTATIONS:
                raise r.error(
                    fields["orientation"][1],
                    f"{key}.orientation",
                    f"unknown orientation '{text}' (expected one of {', '.join(_ORIENTATIONS)})",
                )
            if text == _ORIENTATIONS[1]:
                values["modulus"] = 1 / values["modulus"]
        if "expression" in fields and kind in (ElementKind.MSE, ElementKind.MSF):
            values["expression"] = r.expression(
                fields["expression"][1], f"{key}.expression", {**symbols, **signals}
            )
        if kind is ElementKind.OPAMP:
            values.update(_parse_opamp(r, fields, key, symbols))
        if "efficiency" in fields:
            values["efficiency"] = r.expression(
                fields["efficiency"][1], f"{key}.efficiency", symbols
            )
        if kind.is_source:
            values.update(_parse_source(r, fields, key, ename, inputs))
        if kind is ElementKind.R:
            values.update(_parse_resistor(r, fields, key, symbols))
        elements[ename] = Element(**values)
    return elements


def _parse_opamp(
    r: _Reader,
    fields: dict[str, tuple[yaml.Node, yaml.Node]],
    key: str,
    symbols: Mapping[str, sp.Symbol],
) -> dict[str, Any]:
    """Sensed nodes, open-loop gain and ideality of an OpAmp."""
    values: dict[str, Any] = {"minus": r.string(fields["minus"][1], f"{key}.minus")}
    if "plus" in fields:
        values["plus"] = r.string(fields["plus"][1], f"{key}.plus")
    ideal = r.boolean(fields["ideal"][1], f"{key}.ideal") if "ideal" in fields else False
    values["ideal"] = ideal
    if "gain" in fields:
        values["modulus"] = r.expression(fields["gain"][1], f"{key}.gain", symbols)
    elif not ideal:
        raise r.error(fields["type"][1], f"{key}.gain", "missing required key (or ideal: true)")
    return values


def _signal_symbols(
    r: _Reader,
    elements: yaml.Node,
    signals: yaml.Node | None,
    symbols: Mapping[str, sp.Symbol],
) -> dict[str, sp.Symbol]:
    """Names usable in signal expressions: signals, De/Df sensors and source inputs.

    A lenient pre-scan: the sections are validated in full when they are parsed.
    """
    names: list[str] = []
    if isinstance(elements, yaml.MappingNode):
        for knode, vnode in elements.value:
            if not isinstance(vnode, yaml.MappingNode):
                continue
            fields = {str(k.value): v for k, v in vnode.value if isinstance(k, yaml.ScalarNode)}
            kind = fields.get("type")
            kind_text = str(kind.value) if isinstance(kind, yaml.ScalarNode) else ""
            if kind_text in ("De", "Df"):
                names.append(str(knode.value))
            if kind_text in ("Se", "Sf"):
                inp = fields.get("input")
                names.append(
                    str(inp.value) if isinstance(inp, yaml.ScalarNode) else str(knode.value)
                )
    if signals is not None:
        for name, (knode, _) in r.mapping(signals, "signals", optional=None).items():
            r.identifier(knode, f"signals.{name}")
            if name in symbols:
                raise r.error(knode, f"signals.{name}", f"signal '{name}' is also a parameter name")
            names.append(name)
    return {n: sp.Symbol(n, real=True) for n in names}


def _check_signal_ends(
    r: _Reader, node: yaml.Node, elements: Mapping[str, Element], bonds: tuple[Bond, ...]
) -> None:
    """Sensors sit on the junction whose variable is single-valued; op-amps sense efforts."""
    entries = r.mapping(node, "elements", optional=None)
    bond_names = {b.name for b in bonds}
    for ename, el in elements.items():
        knode = entries[ename][0]
        if el.kind.is_sensor:
            (b,) = [x for x in bonds if ename in (x.tail, x.head)]
            other = elements[b.other(ename)]
            wanted = ElementKind.ZERO if el.kind is ElementKind.DE else ElementKind.ONE
            if other.kind is not wanted:
                what = (
                    "an effort sensor (De)" if wanted is ElementKind.ZERO else "a flow sensor (Df)"
                )
                raise r.error(
                    knode,
                    f"elements.{ename}",
                    f"{what} must be bonded to a {wanted.value}-junction, not to '{other.name}'",
                )
        if el.kind is ElementKind.OPAMP:
            fields = r.mapping(entries[ename][1], f"elements.{ename}", optional=None)
            for end in ("minus", "plus"):
                target = getattr(el, end)
                if target is None:
                    continue
                tnode = fields[end][1]
                if target not in elements and target not in bond_names:
                    raise r.error(
                        tnode,
                        f"elements.{ename}.{end}",
                        f"'{target}' is not a declared element or bond",
                    )
                _check_output_target(
                    r, tnode, f"elements.{ename}.{end}", OutputKind.EFFORT, elements.get(target)
                )


def _parse_inputs(
    r: _Reader, node: yaml.Node, symbols: Mapping[str, sp.Symbol]
) -> dict[str, float]:
    """The optional ``inputs:`` section: signal inputs ``name: {value, unit, description}``."""
    out: dict[str, float] = {}
    for name, (knode, vnode) in r.mapping(node, "inputs", optional=None).items():
        key = f"inputs.{name}"
        r.identifier(knode, key)
        if name in symbols:
            raise r.error(knode, key, f"input '{name}' is also a parameter name")
        fields = r.mapping(vnode, key, (), ("value", "unit", "description"))
        out[name] = r.number(fields["value"][1], f"{key}.value") if "value" in fields else 0.0
    return out


def _parse_initial(
    r: _Reader,
    node: yaml.Node,
    elements: Mapping[str, Element],
    symbols: Mapping[str, sp.Symbol],
) -> dict[str, InitialCondition]:
    """The optional ``initial:`` section: ``C: {effort: e0}``, ``I: {flow: f0}`` or ``{state:}``."""
    out: dict[str, InitialCondition] = {}
    for ename, (knode, vnode) in r.mapping(node, "initial", optional=None).items():
        key = f"initial.{ename}"
        el = elements.get(ename)
        if el is None or not el.kind.is_storage:
            raise r.error(knode, key, f"'{ename}' is not a declared I or C element")
        allowed = ("effort", "state") if el.kind is ElementKind.C else ("flow", "state")
        fields = r.mapping(vnode, key, (), allowed)
        if len(fields) != 1:
            raise r.error(vnode, key, f"give exactly one of {', '.join(allowed)}")
        (kname,) = fields
        value = r.expression(fields[kname][1], f"{key}.{kname}", symbols)
        out[ename] = InitialCondition(ename, InitialKind(kname), value, knode.start_mark.line + 1)
    return out


def _parse_source(
    r: _Reader,
    fields: dict[str, tuple[yaml.Node, yaml.Node]],
    key: str,
    ename: str,
    inputs: set[str],
) -> dict[str, Any]:
    """Role, input name and default value of a source."""
    roles = {s.value: s for s in SourceRole}
    role_text = r.string(fields["role"][1], f"{key}.role")
    if role_text not in roles:
        raise r.error(
            fields["role"][1],
            f"{key}.role",
            f"unknown role '{role_text}' (expected one of {', '.join(roles)})",
        )
    input_name = r.identifier(fields["input"][1], f"{key}.input") if "input" in fields else ename
    if input_name in inputs:
        raise r.error(
            fields.get("input", fields["role"])[1],
            f"{key}.input",
            f"input name '{input_name}' is used by another source",
        )
    inputs.add(input_name)
    default = r.number(fields["value"][1], f"{key}.value") if "value" in fields else 0.0
    return {"role": roles[role_text], "input_name": input_name, "default": default}


def _parse_resistor(
    r: _Reader,
    fields: dict[str, tuple[yaml.Node, yaml.Node]],
    key: str,
    symbols: Mapping[str, sp.Symbol],
) -> dict[str, Any]:
    """Law of an R element and the key checks that depend on it."""
    laws = {law.value: law for law in ResistorLaw}
    law_text = r.string(fields["law"][1], f"{key}.law") if "law" in fields else "linear"
    if law_text not in laws:
        raise r.error(
            fields["law"][1],
            f"{key}.law",
            f"unknown law '{law_text}' (expected one of {', '.join(laws)})",
        )
    law = laws[law_text]
    values: dict[str, Any] = {"law": law}
    if law is ResistorLaw.EXPRESSION:
        if "expression" not in fields:
            raise r.error(fields["law"][1], f"{key}.expression", "missing required key")
        flow = sp.Symbol("flow", real=True)
        values["law_expression"] = r.expression(
            fields["expression"][1], f"{key}.expression", {**symbols, "flow": flow}
        )
    else:
        if "parameter" not in fields:
            raise r.error(fields["type"][1], f"{key}.parameter", "missing required key")
        if "expression" in fields:
            raise r.error(
                fields["expression"][0],
                f"{key}.expression",
                f"only allowed with law 'expression', not '{law_text}'",
            )
    return values


def _parse_bonds(r: _Reader, node: yaml.Node, elements: Mapping[str, Element]) -> tuple[Bond, ...]:
    """The ``bonds:`` list."""
    if not isinstance(node, yaml.SequenceNode):
        raise r.error(node, "bonds", f"expected a list, got {_describe(node)}")
    bonds: list[Bond] = []
    names: set[str] = set()
    for index, item in enumerate(node.value):
        key = f"bonds[{index}]"
        fields = r.mapping(item, key, ("from", "to"), ("name",))
        ends = []
        for end in ("from", "to"):
            target = r.string(fields[end][1], f"{key}.{end}")
            if target not in elements:
                raise r.error(
                    fields[end][1],
                    f"{key}.{end}",
                    f"bond endpoint '{target}' is not a declared element",
                )
            ends.append(target)
        if ends[0] == ends[1]:
            raise r.error(item, key, f"bond connects '{ends[0]}' to itself")
        name = (
            r.identifier(fields["name"][1], f"{key}.name")
            if "name" in fields
            else (f"b{index + 1}")
        )
        if name in names or name in elements:
            raise r.error(item, f"{key}.name", f"bond name '{name}' is already used")
        names.add(name)
        bonds.append(Bond(name, ends[0], ends[1], item.start_mark.line + 1))
    return tuple(bonds)


def _check_ports(
    r: _Reader, node: yaml.Node, elements: Mapping[str, Element], bonds: tuple[Bond, ...]
) -> None:
    """Every element has as many bonds as it has ports; two-ports have one bond in, one out."""
    entries = r.mapping(node, "elements", optional=None)
    for ename, element in elements.items():
        attached = [b for b in bonds if ename in (b.tail, b.head)]
        knode = entries[ename][0]
        ports = element.kind.n_ports
        if ports is None:
            if len(attached) < 2:
                raise r.error(
                    knode,
                    f"elements.{ename}",
                    f"junction needs at least 2 bonds, has {len(attached)}",
                )
        elif len(attached) != ports:
            raise r.error(
                knode,
                f"elements.{ename}",
                f"{element.kind.value} element needs {ports} bond(s), has {len(attached)}",
            )
        if element.kind.is_two_port and sum(b.head == ename for b in attached) != 1:
            raise r.error(
                knode,
                f"elements.{ename}",
                "two-port needs one bond pointing in (port 1) and one pointing out (port 2)",
            )


def _parse_outputs(
    r: _Reader,
    node: yaml.Node,
    elements: Mapping[str, Element],
    bonds: tuple[Bond, ...],
    symbols: Mapping[str, sp.Symbol],
    section: str = "outputs",
) -> tuple[OutputSpec, ...]:
    """The ``outputs:`` (or ``signals:``) section; expressions are checked for names here."""
    entries = r.mapping(node, section, optional=None)
    if not entries and section == "outputs":
        raise r.error(node, "outputs", "a model needs at least one output (theta, omega, ...)")
    names = set(entries)
    bond_names = {b.name for b in bonds}
    outputs: list[OutputSpec] = []
    for oname, (knode, vnode) in entries.items():
        key = f"{section}.{oname}"
        r.identifier(knode, key)
        if (section == "outputs" and oname in symbols) or oname in elements:
            raise r.error(knode, key, f"output name '{oname}' clashes with a parameter/element")
        fields = r.mapping(vnode, key, (), (*_OUTPUT_KINDS, "unit", "description"))
        kinds = [k for k in _OUTPUT_KINDS if k in fields]
        if len(kinds) != 1:
            raise r.error(vnode, key, f"give exactly one of {', '.join(_OUTPUT_KINDS)}")
        kind = OutputKind(kinds[0])
        tnode = fields[kinds[0]][1]
        target = r.string(tnode, f"{key}.{kind.value}")
        if kind is OutputKind.EXPRESSION:
            others = {n: sp.Symbol(n, real=True) for n in names if n != oname}
            r.expression(tnode, f"{key}.expression", {**symbols, **others})
        elif target not in elements and target not in bond_names:
            raise r.error(
                tnode, f"{key}.{kind.value}", f"'{target}' is not a declared element or bond"
            )
        else:
            _check_output_target(r, tnode, f"{key}.{kind.value}", kind, elements.get(target))
        outputs.append(
            OutputSpec(
                name=oname,
                kind=kind,
                target=target,
                unit=str(r.scalar(fields["unit"][1], f"{key}.unit")) if "unit" in fields else "",
                description=(
                    r.string(fields["description"][1], f"{key}.description")
                    if "description" in fields
                    else ""
                ),
                line=knode.start_mark.line + 1,
            )
        )
    return tuple(outputs)


def _check_output_target(
    r: _Reader, node: yaml.Node, key: str, kind: OutputKind, element: Element | None
) -> None:
    """Reject power variables that are not single-valued (two-ports, the wrong junction)."""
    if element is None:
        return
    if element.kind.is_two_port:
        raise r.error(node, key, f"'{element.name}' is a two-port; name one of its bonds instead")
    wants_flow = kind is not OutputKind.EFFORT
    if element.kind is ElementKind.ZERO and wants_flow:
        raise r.error(
            node, key, f"a 0-junction has no single flow; name a bond of '{element.name}'"
        )
    if element.kind is ElementKind.ONE and not wants_flow:
        raise r.error(
            node, key, f"a 1-junction has no single effort; name a bond of '{element.name}'"
        )


def _parse_layout(
    r: _Reader, node: yaml.Node, elements: Mapping[str, Element]
) -> dict[str, tuple[float, float]]:
    """The optional ``layout:`` section: ``element: [x, y]``."""
    layout: dict[str, tuple[float, float]] = {}
    for ename, (knode, vnode) in r.mapping(node, "layout", optional=None).items():
        key = f"layout.{ename}"
        if ename not in elements:
            raise r.error(knode, key, f"'{ename}' is not a declared element")
        if not isinstance(vnode, yaml.SequenceNode) or len(vnode.value) != 2:
            raise r.error(vnode, key, "expected a position [x, y]")
        x, y = (r.number(v, key) for v in vnode.value)
        layout[ename] = (x, y)
    return layout
