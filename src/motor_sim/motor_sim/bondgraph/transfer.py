"""Transfer functions of a linear bond graph: symbolic (sympy) and numeric (python-control).

``H(s) = C (sI - A)^-1 B + D`` for one input and one output, with common factors cancelled
exactly: the numeric form is computed in exact rational arithmetic from the parameter values
(binary floats are exact rationals) and only then rounded, so an unobservable integrator (theta
for a speed output) cancels exactly instead of leaving a near pole-zero pair.
"""

from __future__ import annotations

from collections.abc import Mapping

import sympy as sp

from motor_sim.bondgraph.derive import SymbolicEquations, derive_symbolic
from motor_sim.bondgraph.elements import BondGraphModel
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
