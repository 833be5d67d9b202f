"""State equations of one model at many parameter value sets at once: ``(N, ...)`` stacks.

A Monte-Carlo study needs the bond graph's matrices for every set; deriving them one set at a
time (``models.equations``: settings validated, an on-disk cache entry written per set) cost
more than simulating the set. Here each matrix entry of the symbolic equations is compiled
once and evaluated on arrays of values, with the same arithmetic per set as ``derive`` (tested
bit for bit against it), so a set's matrices do not depend on how many sets are evaluated.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motor_sim import models
from motor_sim.statespace import StateEquations

MATRICES = ("A", "B", "G", "C", "D")


@dataclass(frozen=True)
class EquationStack:
    """``A (N, states, states)``, ``B``, ``G`` (nonlinear effort gains), ``C``, ``D`` and the
    Coulomb level of each nonlinear resistor ``(N, resistors)``; ``eqs`` is the base set's."""

    eqs: StateEquations
    matrices: dict[str, np.ndarray]
    coulomb_levels: np.ndarray


@functools.lru_cache(maxsize=8)
def _compiled(path: str, mtime_ns: int):
    """(parameter names, {matrix: [[entry function or constant]]}, level functions) of a
    linear-form bond graph whose nonlinear resistors are all Coulomb laws, else None."""
    import sympy as sp

    from motor_sim.bondgraph.derive import derive_symbolic

    sym = derive_symbolic(models.load(path))
    if not sym.is_linear_form or any(r.coulomb_level is None for r in sym.resistors):
        return None
    params = list(sym.parameters.values())

    def compile_entry(expr) -> Callable[..., object] | float:
        if expr.is_Number:
            return float(expr)
        return sp.lambdify(params, expr, "numpy")

    entries = {
        k: [[compile_entry(e) for e in row] for row in sym.matrices[k].tolist()] for k in MATRICES
    }
    levels = [compile_entry(r.coulomb_level) for r in sym.resistors]
    return list(sym.parameters), entries, levels


def _evaluate(entry, args: list[np.ndarray], n: int) -> np.ndarray:
    if isinstance(entry, float):
        return np.full(n, entry)
    return np.broadcast_to(np.asarray(entry(*args), dtype=float), (n,))


def equation_stack(
    model_file: str,
    kind: str,
    values: Mapping[str, np.ndarray | float],
    n: int,
    base: Mapping[str, float],
) -> EquationStack | None:
    """The equations of ``model_file`` for ``n`` sets of model ``values`` (name -> array of n
    or a float shared by all; every parameter given), or None where only per-set derivation
    applies (hand-written ODEs, nonlinear modulation, static nonlinear laws). ``base`` are the
    study's nominal values, whose equations (one cache entry, not one per set) give the names,
    input defaults and nonlinear elements."""
    if kind != "bond_graph":
        return None
    path = Path(model_file).resolve()
    compiled = _compiled(str(path), path.stat().st_mtime_ns)
    if compiled is None:
        return None
    names, entries, levels = compiled
    args = [np.broadcast_to(np.asarray(values[name], dtype=float), (n,)) for name in names]
    eqs = models.equations(model_file, base, kind)
    mats = {
        k: (
            np.stack([np.stack([_evaluate(e, args, n) for e in row], axis=1) for row in rows], 1)
            if rows and rows[0]
            else np.zeros((n, len(rows), 0))
        )
        for k, rows in entries.items()
    }
    coulomb = (
        np.stack([_evaluate(e, args, n) for e in levels], axis=1) if levels else np.zeros((n, 0))
    )
    return EquationStack(eqs=eqs, matrices=mats, coulomb_levels=coulomb)


__all__ = ["EquationStack", "equation_stack"]
