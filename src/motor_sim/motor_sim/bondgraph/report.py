"""Plain-text report of a model: elements, causality, states, inputs, equations and outputs."""

from __future__ import annotations

import sympy as sp

from motor_sim.bondgraph.derive import SymbolicEquations, derive_symbolic
from motor_sim.bondgraph.elements import BondGraphModel, Element, ElementKind


def _element_line(el: Element) -> str:
    """One line describing an element and its parameter or input."""
    text = f"  {el.label():<14}"
    if el.kind.is_source:
        role = el.role.value if el.role else ""
        text += f" input '{el.input_name}' ({role}, default {el.default:g})"
    elif el.kind.is_junction:
        text += f" {el.kind.value}-junction '{el.name}'"
    elif el.modulus is not None and el.law.value == "linear":
        text += f" {sp.sstr(el.modulus)}"
    if el.kind in (ElementKind.TF, ElementKind.MTF) and el.efficiency is not None:
        text += f", efficiency {sp.sstr(el.efficiency)}"
    if el.is_nonlinear:
        law = (
            el.modulus * sp.sign(sp.Symbol("flow"))
            if el.law.value == "coulomb"
            else (el.law_expression)
        )
        text += f" effort = {sp.sstr(law)}"
    if el.description:
        text += f"  -- {el.description}"
    return text


def describe(model: BondGraphModel) -> str:
    """Text a student reads: elements, causality per bond, states, inputs, equations, outputs."""
    sym: SymbolicEquations = derive_symbolic(model)
    causal = sym.causality
    lines = [f"Bond graph model '{model.name}'" + (f" ({model.path})" if model.path else "")]
    if model.description:
        lines.append(model.description)
    lines += ["", "Parameters:"]
    for p in model.parameters.values():
        lines.append(
            f"  {p.name} = {p.default:g} {p.unit}  range {p.range_text()}  {p.description}"
        )
    lines += ["", "Elements:"]
    lines += [_element_line(el) for el in model.elements.values()]
    lines += [
        "",
        "Bonds (half-arrow tail -> head) and causality (stroke at the end that receives "
        "the effort):",
    ]
    for b in model.bonds:
        stroke = causal.stroke_end[b.name]
        lines.append(
            f"  {b.name:<4} {b.tail:>10} -> {b.head:<10}  effort imposed by "
            f"{causal.effort_imposer(b.name)}, stroke at {stroke}"
        )
    lines += ["", "Storage causality:"]
    for s in causal.storage.values():
        lines.append(f"  {s.element}: {s.text()}")
    lines += ["", "States:"]
    for x in sym.states:
        lines.append(f"  {x}  [{sym.state_units.get(str(x), '')}]")
    lines += ["", "Inputs:"]
    for u, src in zip(sym.inputs, model.sources(), strict=False):
        lines.append(f"  {u}  (source {src.name}, {src.role.value if src.role else ''})")
    for name in model.signal_inputs:
        lines.append(f"  {name}  (signal input)")
    if sym.signals:
        lines += ["", "Signals (activated bonds):"]
        for name, expr in sym.signals.items():
            lines.append(f"  {name} = {sp.sstr(expr)}")
    if sym.modulations:
        lines += ["", "Nonlinear modulations (evaluated in this order):"]
        for m in sym.modulations:
            lines.append(f"  {m.symbol} ({m.element}) = {sp.sstr(m.expression)}")
    if sym.resistors:
        lines += ["", "Nonlinear resistors (effort symbol = law of flow):"]
        for r in sym.resistors:
            lines.append(f"  {r.effort} = {sp.sstr(r.law)},  flow = {sp.sstr(r.flow)}")
    lines += ["", "State equations x' = f(x, u):"]
    for x, rate in zip(sym.states, sym.rhs, strict=True):
        lines.append(f"  d{x}/dt = {sp.sstr(rate)}")
    lines += ["", "Outputs:"]
    for name, expr in sym.outputs.items():
        lines.append(f"  {name} = {sp.sstr(expr)}")
    return "\n".join(lines) + "\n"
