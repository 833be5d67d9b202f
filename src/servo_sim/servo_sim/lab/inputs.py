"""What the lab accepts from a request: one parser per kind of input, each raising
:class:`LabError` with the HTTP status and one line naming what is wrong.

The routes read their bodies, query and path values only through these, so a client mistake
is a 4xx with ``{"error": ...}`` whatever the route, and only a bug in the lab is a 5xx.
Messages quote the client's own value (shortened), never a file's contents.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Collection, Mapping
from typing import Any

from servo_sim.errors import ServoSimError

#: Runs a lab keeps going at once (``servo-sim lab --max-runs``); more are refused with 429.
MAX_RUNS = 2

#: Bytes of a request body at most (the page's largest, a run with every gain, is ~2 KiB).
MAX_BODY = 64 * 1024
#: Characters of a name, a label or a text gain at most.
MAX_TEXT = 1000
#: Digits of an integer in a path or query (a run id, ``since``).
MAX_DIGITS = 12
#: Nesting of a JSON body at most (the page sends two levels).
MAX_DEPTH = 8
#: Characters of a text gain (a bond-graph controller's inputs, parameters, state limits).
MAX_EXPRESSION = 500
#: What a text gain may hold: names, numbers, + - * / ( ) , ; = and spaces. No powers (sympy
#: computes a tower like 9**9**9 exactly, for hours), quotes or attributes (the controller parses
#: it with ``eval``); the experiment files, trusted, take any expression.
EXPRESSION = re.compile(r"[A-Za-z0-9_ +\-*/(),;=.]*")
#: Items of a list gain at most.
MAX_ITEMS = 64
#: Names an error message lists at most.
MAX_OFFERED = 20
#: Strings the page sends for infinite values (JSON has none).
INFINITIES = {
    "inf": math.inf,
    "+inf": math.inf,
    ".inf": math.inf,
    "infinity": math.inf,
    "-inf": -math.inf,
    "-.inf": -math.inf,
    "-infinity": -math.inf,
}


class LabError(ServoSimError, ValueError):
    """A request the lab refuses; ``status`` is the HTTP status of the answer."""

    def __init__(self, message: str, status: int = 400) -> None:
        super().__init__(message)
        self.status = status


def shown(value: Any, limit: int = 60) -> str:
    """``repr`` of a client's value, cut to ``limit`` characters (messages stay one line)."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 3]}..."


def json_object(raw: bytes, fields: Collection[str]) -> dict[str, Any]:
    """The request body: a JSON object whose keys are among ``fields``."""
    try:
        value = json.loads(raw, parse_constant=_no_constant, parse_float=_finite_float)
    except RecursionError:
        raise LabError("body: JSON nested too deeply") from None
    except LabError:
        raise
    except ValueError as err:  # JSONDecodeError, UnicodeDecodeError, a 5000-digit integer
        raise LabError(f"body is not JSON: {err}") from None
    if not isinstance(value, dict):
        raise LabError(f"body must be a JSON object, got {type(value).__name__}")
    if _depth(value) > MAX_DEPTH:
        raise LabError(f"body: JSON nested deeper than {MAX_DEPTH} levels")
    unknown = sorted(set(value) - set(fields))
    if unknown:
        raise LabError(f"unknown field {shown(unknown[0])} (fields: {', '.join(sorted(fields))})")
    return value


def _no_constant(name: str) -> float:
    raise LabError(f'{name} is not a number the lab takes (send "inf" or "-inf" as strings)')


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise LabError(f"number {shown(text)} is out of range")
    return value


def _depth(value: Any) -> int:
    """Levels of objects and lists in ``value`` (a scalar has none), counted to MAX_DEPTH + 1."""
    level, depth = [value], 0
    while depth <= MAX_DEPTH:
        level = [child for c in level for child in _children(c)]
        if not level:
            return depth
        depth += 1
    return depth


def _children(value: Any) -> list[Any]:
    if isinstance(value, dict):
        return list(value.values())
    return value if isinstance(value, list) else []


def text(value: Any, where: str, limit: int = MAX_TEXT) -> str:
    """A string of at most ``limit`` characters, valid Unicode (no lone surrogates)."""
    if not isinstance(value, str):
        raise LabError(f"{where} must be a string, got {shown(value)}")
    if len(value) > limit:
        raise LabError(f"{where} is longer than {limit} characters")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise LabError(f"{where} is not valid Unicode") from None
    return value


def choice(value: Any, where: str, choices: Collection[str]) -> str:
    """One of ``choices``."""
    name = text(value, where)
    if name not in choices:
        raise LabError(f"{where} {shown(name)}: must be one of {', '.join(sorted(choices))}")
    return name


def number(value: Any, where: str, infinite: bool = False) -> float:
    """A finite real number (an int, a float; ``"inf"``-like strings if ``infinite``)."""
    if isinstance(value, str) and infinite and value.strip().lower() in INFINITIES:
        return INFINITIES[value.strip().lower()]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise LabError(f"{where} must be a number, got {shown(value)}")
    try:
        out = float(value)
    except OverflowError:
        raise LabError(f"{where}: {shown(value)} is out of range") from None
    if not math.isfinite(out):
        raise LabError(f"{where}: {shown(value)} is out of range")
    return out


def mapping(value: Any, where: str) -> dict[str, Any]:
    """A JSON object (None counts as empty)."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise LabError(f"{where} must be an object, got {shown(value)}")
    return value


def scalar(value: Any, where: str) -> Any:
    """A gain value as the page sends it: a number, ``"inf"``-like string, text, boolean, or
    a list of numbers (an LTI law's coefficients)."""
    if isinstance(value, str):
        return INFINITIES.get(value.strip().lower(), text(value, where))
    if isinstance(value, bool):
        return value
    if isinstance(value, int | float):
        return number(value, where)
    if isinstance(value, list) and len(value) <= MAX_ITEMS:
        return [number(v, f"{where}[{i}]", infinite=True) for i, v in enumerate(value)]
    raise LabError(
        f"{where} must be a number, a string, a boolean or a list of at most {MAX_ITEMS} "
        f"numbers, got {shown(value)}"
    )


def expression(value: str, where: str) -> str:
    """A text gain as the lab takes it (see :data:`EXPRESSION`)."""
    value = text(value, where, MAX_EXPRESSION)
    if not EXPRESSION.fullmatch(value) or "**" in value or re.search(r"\.\s*[A-Za-z_]", value):
        raise LabError(
            f"{where} {shown(value)}: the lab takes names, numbers, + - * / ( ) , ; = only "
            "(no powers; an experiment file takes any expression)"
        )
    return value


def integer(value: str, where: str) -> int:
    """A non-negative integer written in a path or query."""
    if not value.isascii() or not value.isdigit() or len(value) > MAX_DIGITS:
        raise LabError(f"{where} must be an integer >= 0, got {shown(value)}")
    return int(value)


def query(params: Any, fields: Collection[str]) -> dict[str, str]:
    """A request's query parameters: each of ``fields`` at most once, no other."""
    out: dict[str, str] = {}
    for key, value in params.multi_items():
        if key not in fields:
            known = ", ".join(sorted(fields)) or "none"
            raise LabError(f"unknown query parameter {shown(key)} (parameters: {known})")
        if key in out:
            raise LabError(f"query parameter {key} given twice")
        out[key] = text(value, key)
    return out


def known(name: Any, catalog: Mapping[Any, Any], what: str, status: int = 404) -> Any:
    """``catalog[name]``, or a :class:`LabError` naming (some of) what is offered."""
    if name not in catalog:
        names = sorted(str(n) for n in catalog)
        offered = ", ".join(names[:MAX_OFFERED]) or "none"
        if len(names) > MAX_OFFERED:
            offered += f", ... ({len(names)} in all)"
        raise LabError(f"no {what} {shown(name)} (offered: {offered})", status)
    return catalog[name]
