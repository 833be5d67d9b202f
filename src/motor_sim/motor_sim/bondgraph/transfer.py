"""Transfer functions of a linear bond graph: symbolic (sympy) and numeric (python-control).

``H(s) = C (sI - A)^-1 B + D`` for one input and one output, with common factors cancelled
exactly: the numeric form is computed in exact rational arithmetic from the parameter values
(binary floats are exact rationals) and only then rounded, so an unobservable integrator (theta
for a speed output) cancels exactly instead of leaving a near pole-zero pair.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import sympy as sp

from motor_sim.bondgraph.derive import SymbolicEquations, derive_symbolic
from motor_sim.bondgraph.elements import (
    Bond,
    BondGraphModel,
    Element,
    ElementKind,
    OutputKind,
    OutputSpec,
    SourceRole,
)
from motor_sim.bondgraph.errors import BondGraphError

S = sp.Symbol("s")


def _pick(sym: SymbolicEquations, input_name: str, output_name: str) -> tuple[int, int]:
    """Indices of the named input and output, or an error listing the known names."""
    inputs = [str(u) for u in sym.inputs]
    outputs = list(sym.outputs)
    model = sym.model.name
    if input_name not in inputs:
        raise BondGraphError(f"model '{model}' has no input '{input_name}' (inputs: {inputs})")
    if output_name not in outputs:
        raise BondGraphError(f"model '{model}' has no output '{output_name}' (outputs: {outputs})")
    if not sym.is_linear_form:
        names = sorted({m.element for m in sym.modulations})
        raise BondGraphError(
            f"model '{model}' is nonlinear (signal modulation by {', '.join(names)}): "
            "no transfer function"
        )
    return inputs.index(input_name), outputs.index(output_name)


def _transfer(sym: SymbolicEquations, i: int, j: int, subs: Mapping[sp.Symbol, sp.Expr]) -> sp.Expr:
    """Cancelled ``H(s)`` of input ``i`` to output ``j``, nonlinear R efforts set to zero."""
    m = sym.matrices
    A, B, C, D = (m[k].subs(subs) for k in "ABCD")
    n = A.shape[0]
    if n == 0:
        return sp.cancel(D[j, i])
    x = (S * sp.eye(n) - A).LUsolve(B[:, i])
    return sp.cancel(sp.together((C[j, :] * x)[0] + D[j, i]))


def symbolic_transfer_function(model: BondGraphModel, input_name: str, output_name: str) -> sp.Expr:
    """``H(s)`` over the model's parameter symbols (nonlinear R efforts taken as zero)."""
    sym = derive_symbolic(model)
    i, j = _pick(sym, input_name, output_name)
    return _transfer(sym, i, j, {})


def transfer_coefficients(
    model: BondGraphModel,
    input_name: str,
    output_name: str,
    values: Mapping[str, float] | None = None,
) -> tuple[list[float], list[float]]:
    """Numerator and denominator coefficients (descending powers of s, monic denominator)."""
    sym = derive_symbolic(model)
    i, j = _pick(sym, input_name, output_name)
    resolved = model.resolve_values(values)
    subs = {sym.parameters[k]: sp.Rational(v) for k, v in resolved.items()}
    h = _transfer(sym, i, j, subs)
    num, den = sp.fraction(h)
    num_c = sp.Poly(num, S).all_coeffs()
    den_c = sp.Poly(den, S).all_coeffs()
    lead = den_c[0]
    return [float(c / lead) for c in num_c], [float(c / lead) for c in den_c]


def transfer_function(
    model: BondGraphModel,
    input_name: str,
    output_name: str,
    values: Mapping[str, float] | None = None,
):
    """python-control ``TransferFunction`` from ``input_name`` to ``output_name``."""
    import control

    num, den = transfer_coefficients(model, input_name, output_name, values)
    return control.tf(num, den, inputs=input_name, outputs=output_name)


def cut_at_signal(model: BondGraphModel, signal: str) -> BondGraphModel:
    """``model`` with the activated bond ``signal`` cut open, to read a loop gain.

    Every element driven by the signal reads a new input ``<signal>_cut`` instead (its source
    is a zero-power Se on a sensed node), and the signal itself becomes the output
    ``loop_<signal>``: the loop gain is ``-H(<signal>_cut -> loop_<signal>)``.
    """
    if signal not in model.signal_names():
        raise BondGraphError(
            f"model '{model.name}' has no signal '{signal}' (signals: {list(model.signal_names())})"
        )
    old = sp.Symbol(signal, real=True)
    new = sp.Symbol(f"{signal}_cut", real=True)
    elements = {}
    for name, el in model.elements.items():
        changes = {}
        for attr in ("expression", "modulus"):
            value = getattr(el, attr)
            if value is not None and old in value.free_symbols:
                changes[attr] = value.subs(old, new)
        elements[name] = dataclasses.replace(el, **changes) if changes else el
    src, node, probe = f"{signal}_cut_src", f"{signal}_cut_node", f"{signal}_cut_probe"
    elements[src] = Element(src, ElementKind.SE, role=SourceRole.REFERENCE, input_name=str(new))
    elements[node] = Element(node, ElementKind.ZERO)
    elements[probe] = Element(probe, ElementKind.DE)
    bonds = (
        *model.bonds,
        Bond(f"{signal}_cut_b1", src, node),
        Bond(f"{signal}_cut_b2", node, probe),
    )
    outputs = (*model.outputs, OutputSpec(f"loop_{signal}", OutputKind.EXPRESSION, signal))
    return dataclasses.replace(model, elements=elements, bonds=bonds, outputs=outputs)


def loop_gain_coefficients(
    model: BondGraphModel, signal: str, values: Mapping[str, float] | None = None
) -> tuple[list[float], list[float]]:
    """Loop gain ``L(s)`` broken at ``signal`` (negative feedback sign taken out)."""
    num, den = transfer_coefficients(
        cut_at_signal(model, signal), f"{signal}_cut", f"loop_{signal}", values
    )
    return [-c for c in num], den
