"""Numeric state equations of any bond graph, signal modulation included: ``x' = f(x, u)``.

For models whose modulated terms (MTF/MGY moduli that are signals, nonlinear MSe/MSf
expressions) leave the linear form that :func:`motor_sim.bondgraph.derive` hands the exact
integrator. The closed right-hand side (every modulation and nonlinear R law substituted in
evaluation order) is compiled once with ``lambdify`` (:mod:`motor_sim.compiled`: the functions
keep their source, so the equations pickle); step it with
:class:`motor_sim.rk4.RungeKutta4Stepper`. Linear models work too (the same numbers as ``derive``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from motor_sim.bondgraph.derive import derive_symbolic
from motor_sim.bondgraph.elements import BondGraphModel
from motor_sim.compiled import Chain, Compiled, lambdify


@dataclass(frozen=True)
class GeneralEquations:
    """``x' = f(x, u)``, ``y = g(x, u)`` and the signals ``s(x, u)``, with named vectors (SI)."""

    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    signal_names: tuple[str, ...]
    initial_state: np.ndarray
    _rhs: Chain = field(repr=False)
    _out: Chain = field(repr=False)
    _sig: Chain = field(repr=False)
    input_defaults: dict[str, float] = field(default_factory=dict)
    _both: Chain | None = field(default=None, repr=False)

    @property
    def n_states(self) -> int:
        """Number of states."""
        return len(self.state_names)

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Right-hand side ``x'`` at state ``x`` and input ``u``."""
        return self._rhs.vector(x, u)

    def outputs(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Output vector at state ``x`` and input ``u``."""
        return self._out.vector(x, u)

    def outputs_and_derivative(self, x: Sequence[float], u: Sequence[float]) -> list[float]:
        """``[*y, *x']`` at ``x`` and ``u`` from one evaluation of the modulations, on floats
        (what a sampled explicit-Euler law needs each update, at a third of two numpy calls)."""
        return self._both(*x, *u)

    def functions(self) -> tuple[Callable[..., np.ndarray], Callable[..., np.ndarray], Callable]:
        """:meth:`derivative`, :meth:`outputs` and :meth:`outputs_and_derivative` as functions
        that pickle without this class, and so load without sympy (a stored controller)."""
        return self._rhs.vector, self._out.vector, self._both.floats

    def signals(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Signal vector (the activated bonds) at state ``x`` and input ``u``."""
        return self._sig.vector(x, u)


def derive_general(
    model: BondGraphModel, values: Mapping[str, float] | None = None
) -> GeneralEquations:
    """Compiled nonlinear state equations of ``model`` at parameter ``values``."""
    resolved = model.resolve_values(values)
    sym = derive_symbolic(model)
    subs = {sym.parameters[n]: v for n, v in resolved.items()}
    known = [*sym.states, *sym.inputs]
    # Each nonlinear node (modulation, nonlinear R effort) is compiled on its own and evaluated
    # in order: substituting them into each other would blow the expressions up.
    nodes: list[Compiled] = []
    for symbol, expr in sym.evaluation:
        nodes.append(lambdify(known, expr.subs(subs)))
        known.append(symbol)

    def compile_(exprs: list[sp.Expr]) -> Chain:
        return Chain(nodes, lambdify(known, [e.subs(subs) for e in exprs]) if exprs else None)

    x0 = np.array(
        [float(sym.initial[x].subs(subs)) if x in sym.initial else 0.0 for x in sym.states]
    )
    return GeneralEquations(
        state_names=tuple(str(x) for x in sym.states),
        input_names=tuple(str(u) for u in sym.inputs),
        output_names=tuple(sym.outputs),
        signal_names=tuple(sym.signals),
        initial_state=x0,
        _rhs=compile_(list(sym.rhs)),
        _out=compile_(list(sym.outputs.values())),
        _sig=compile_(list(sym.signals.values())),
        input_defaults=model.input_defaults(),
        _both=compile_([*sym.outputs.values(), *sym.rhs]),
    )
