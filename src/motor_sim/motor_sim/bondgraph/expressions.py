"""Restricted parsing of the small sympy expressions that model files contain (``eval`` with
restricted globals: not a sandbox, so model files are trusted input)."""

from __future__ import annotations

import io
import tokenize
from collections.abc import Mapping

import sympy as sp
from sympy.parsing.sympy_parser import parse_expr

from motor_sim.errors import MotorSimError


def _sat(x: sp.Expr) -> sp.Expr:
    """Unit saturation ``sat(x) = max(-1, min(1, x))``, the boundary-layer switching function."""
    return sp.Max(-1, sp.Min(1, x))


# Names an expression may use besides its own symbols; nothing else of sympy is reachable.
_FUNCTIONS: dict[str, object] = {
    "Piecewise": sp.Piecewise,
    "Heaviside": sp.Heaviside,
    "And": sp.And,
    "Or": sp.Or,
    "sat": _sat,
    "sign": sp.sign,
    "Abs": sp.Abs,
    "abs": sp.Abs,
    "sqrt": sp.sqrt,
    "exp": sp.exp,
    "log": sp.log,
    "tanh": sp.tanh,
    "atan": sp.atan,
    "sin": sp.sin,
    "cos": sp.cos,
    "Min": sp.Min,
    "Max": sp.Max,
    "pi": sp.pi,
}
_PARSER_NAMES: dict[str, object] = {
    "Integer": sp.Integer,
    "Float": sp.Float,
    "Rational": sp.Rational,
    "Symbol": sp.Symbol,
}


class ExpressionError(MotorSimError, ValueError):
    """An expression text that does not parse or uses names it may not use."""


def _refuse_escapes(text: str) -> None:
    """Refuse attribute access, dunder names and string literals before ``eval``: without them
    an expression reaches only the names above (``Integer.__new__.__globals__`` reached
    ``open``, and a lab page or a Foxglove client sends a bond-graph controller's inputs)."""
    try:
        tokens = list(tokenize.generate_tokens(io.StringIO(text).readline))
    except (tokenize.TokenError, SyntaxError):
        return  # parse_expr says what is wrong
    for tok in tokens:
        if (
            (tok.type == tokenize.OP and tok.string == ".")
            or (tok.type == tokenize.NAME and "__" in tok.string)
            or tok.type == tokenize.STRING
        ):
            raise ExpressionError(
                f"{text!r}: {tok.string!r} is not allowed in an expression (no attributes, "
                "no strings)"
            )


def parse_expression(text: str, symbols: Mapping[str, sp.Symbol]) -> sp.Expr:
    """Parse ``text`` into a sympy expression over ``symbols`` (and a few elementary functions).

    Raises
    ------
    ExpressionError
        If the text is not an expression or names something undefined.
    """
    _refuse_escapes(str(text))
    local = {**_FUNCTIONS, **symbols}
    try:
        expr = parse_expr(str(text), local_dict=local, global_dict=dict(_PARSER_NAMES))
    except (
        SyntaxError,
        TypeError,
        ValueError,
        AttributeError,
        NameError,
        tokenize.TokenError,  # unbalanced brackets
    ) as err:
        raise ExpressionError(f"cannot parse expression {text!r}: {err}") from err
    if not isinstance(expr, sp.Expr):
        raise ExpressionError(f"{text!r} is not an arithmetic expression")
    allowed = set(symbols.values())
    undefined = sorted(s.name for s in expr.free_symbols if s not in allowed)
    if undefined:
        raise ExpressionError(
            f"undefined name(s) {', '.join(map(repr, undefined))} in expression {text!r}"
        )
    return expr
