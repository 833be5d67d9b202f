"""Functions of floats compiled from sympy expressions and kept as their Python source.

sympy's ``lambdify`` writes plain Python over ``math``; a :class:`Compiled` keeps that source,
so it pickles and a derived bond-graph controller can live in the disk cache
(:mod:`motor_sim.model_cache`) and start without importing sympy. This module imports neither
sympy (only :func:`lambdify` does, when called) nor anything of :mod:`motor_sim.bondgraph`.
"""

from __future__ import annotations

import builtins
import inspect
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np


def sign(v: float) -> float:
    """sympy's ``sign`` on a float: -1, 0 or 1."""
    return float((v > 0) - (v < 0))


def heaviside(v: float, at_zero: float = 0.5) -> float:
    """sympy's ``Heaviside`` on a float (``at_zero`` at 0)."""
    return 1.0 if v > 0 else (0.0 if v < 0 else at_zero)


#: The modules lambdify compiles against: math (plain floats are ~10x numpy on one value).
MODULES = ({"sign": sign, "Heaviside": heaviside}, "math")
_NAMESPACE = {
    **{name: value for name, value in vars(math).items() if not name.startswith("__")},
    "sign": sign,
    "Heaviside": heaviside,
    "builtins": builtins,
}
_NAME = "_lambdifygenerated"


class Compiled:
    """A function of floats rebuilt from its source in a namespace of ``math`` and
    :data:`MODULES`; it pickles as that source. ``fn`` calls it without this wrapper."""

    __slots__ = ("fn", "source")

    def __init__(self, source: str) -> None:
        namespace = dict(_NAMESPACE)
        exec(compile(source, "<compiled>", "exec"), namespace)
        self.source = source
        self.fn: Callable[..., Any] = namespace[_NAME]

    def __call__(self, *args: float) -> Any:
        return self.fn(*args)

    def __reduce__(self) -> tuple:
        return Compiled, (self.source,)


def lambdify(args: Sequence[Any], expr: Any) -> Compiled:
    """``sympy.lambdify(args, expr)`` over :data:`MODULES` as a :class:`Compiled`.

    Raises ``ValueError`` if the generated code reads a global this module's namespace does not
    give the same object (a sympy printer that needs more than math), rather than a function
    that would compute something else once reloaded.
    """
    import sympy as sp  # only when deriving

    fn = sp.lambdify(list(args), expr, list(MODULES))
    compiled = Compiled(inspect.getsource(fn))
    for name in fn.__code__.co_names:
        if name in fn.__globals__ and compiled.fn.__globals__.get(name) is not fn.__globals__[name]:
            raise ValueError(f"lambdify's code reads {name!r}, which the namespace lacks")
    return compiled


class Chain:
    """``f(*x, *u)``: intermediate nodes evaluated in order, each from the values so far (the
    states and inputs, then the earlier nodes), then the final expressions of all of them."""

    __slots__ = ("_final", "_fns", "final", "nodes")

    def __init__(self, nodes: Sequence[Compiled], final: Compiled | None) -> None:
        self.nodes = tuple(nodes)
        self.final = final
        self._fns = tuple(node.fn for node in self.nodes)
        self._final = final.fn if final is not None else None

    def __call__(self, *args: float) -> list[float]:
        if self._final is None:
            return []
        values = list(args)
        for fn in self._fns:
            values.append(fn(*values))
        return self._final(*values)

    def floats(self, x: Sequence[float], u: Sequence[float]) -> list[float]:
        """The final values at state ``x`` and input ``u``."""
        return self(*x, *u)

    def vector(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The final values at state ``x`` and input ``u`` as a float vector."""
        return np.asarray(self(*x, *u), dtype=float).reshape(-1)

    def __reduce__(self) -> tuple:
        return Chain, (self.nodes, self.final)
