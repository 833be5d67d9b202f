"""The root of every error ``motor_sim`` raises on purpose.

A :class:`MotorSimError` is a user error (a bad file, parameter or value): the command line and
the node mains print its one-line message and exit 2. Anything else escaping is a bug and ends
with a traceback. The subclasses also derive from ``ValueError``, as they always have.
"""

from __future__ import annotations


class MotorSimError(Exception):
    """Base class of the errors of ``motor_sim`` that name a wrong input."""
