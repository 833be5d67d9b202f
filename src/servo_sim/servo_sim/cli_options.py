"""Checked numeric options of the subcommands (argparse ``type=`` functions) and a parser whose
errors are one line.

A bad value is refused while the command line is parsed, before anything runs:
``servo-sim run: argument --timeout: expected a number > 0, got '-5' (servo-sim run -h)`` and
exit 2, as every other user error. Imports nothing but the standard library: the CLI builds its
parser on every start.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import NoReturn

#: The largest ROS domain id (ROS 2 allows 0..232 on Linux; Fast DDS's ports overflow above).
MAX_DOMAIN_ID = 232
MAX_PORT = 65535


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser, with each error one line on stderr and exit 2 (no usage block)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message} ({self.prog} -h)\n")


def _float(text: str, accept: Callable[[float], bool], wanted: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and accept(value)):
        raise argparse.ArgumentTypeError(f"expected {wanted}, got {text!r}")
    return value


def _int(text: str, low: int, high: int | None, wanted: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {wanted}, got {text!r}") from None
    if value < low or (high is not None and value > high):
        raise argparse.ArgumentTypeError(f"expected {wanted}, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (durations, timeouts in s)."""
    return _float(text, lambda v: v > 0, "a number > 0")


def non_negative_float(text: str) -> float:
    """A finite number >= 0 (a rate where 0 means as fast as possible)."""
    return _float(text, lambda v: v >= 0, "a number >= 0")


def positive_int(text: str) -> int:
    """An integer >= 1 (workers, sets, chunk sizes)."""
    return _int(text, 1, None, "an integer >= 1")


def non_negative_int(text: str) -> int:
    """An integer >= 0 (counts, seeds, set ids)."""
    return _int(text, 0, None, "an integer >= 0")


def port(text: str) -> int:
    """A TCP port, 0..65535 (0: any free port)."""
    return _int(text, 0, MAX_PORT, f"a port number in 0..{MAX_PORT}")


def domain_id(text: str) -> int:
    """A ROS domain id, 0..232."""
    return _int(text, 0, MAX_DOMAIN_ID, f"a ROS domain id in 0..{MAX_DOMAIN_ID}")
