"""Exceptions of the bond graph package, all derived from one base class."""

from __future__ import annotations

from motor_sim.errors import MotorSimError


class BondGraphError(MotorSimError, ValueError):
    """Base class of every error raised by ``motor_sim.bondgraph``."""


class ModelFileError(BondGraphError):
    """A model file that cannot be read: names the file, the offending key and its line.

    Parameters
    ----------
    path
        File the error was found in.
    key
        Dotted key path of the offending node, e.g. ``elements.gear.type`` (empty if none).
    line
        1-based line number, or ``None`` when unknown.
    message
        What is wrong, without the location prefix.
    """

    def __init__(self, path: str, key: str, line: int | None, message: str) -> None:
        self.path = path
        self.key = key
        self.line = line
        self.message = message
        where = f"{path}:{line}" if line is not None else path
        super().__init__(f"{where}: {key}: {message}" if key else f"{where}: {message}")


class CausalityError(BondGraphError):
    """A causal conflict or unresolvable derivative causality; ``elements`` names the culprits."""

    def __init__(self, message: str, elements: tuple[str, ...]) -> None:
        self.elements = elements
        super().__init__(message)
