"""The root of every error ``controllers`` raises on purpose.

A :class:`ControllersError` is a user error (bad gains, a bad design input, an unknown signal):
the command line and the node mains print its one-line message and exit 2. Anything else
escaping is a bug and ends with a traceback.
"""

from __future__ import annotations

from motor_sim.errors import MotorSimError


class ControllersError(Exception):
    """Base class of the errors of ``controllers`` that name a wrong input."""


class ControllerConfigError(ControllersError, ValueError):
    """A controller or reference node parameter that is not one of the allowed values."""


#: What a controllers node reports as a configuration error (one line, exit 2): its own and
#: motor_sim's user errors.
USER_ERRORS: tuple[type[Exception], ...] = (MotorSimError, ControllersError)
