"""The root of every error ``servo_sim`` raises on purpose, and the exit codes of the CLI.

A :class:`ServoSimError` (or a ``MotorSimError`` / ``ControllersError``) is a user error: the
command prints one line naming the file, key or value that is wrong and exits
:data:`USER_ERROR`. A run that fails exits 1 with a message naming the node
(:class:`servo_sim.orchestration.ros_run.RunError`). A command stopped by SIGINT, SIGTERM or
SIGHUP cleans up and exits 128 + the signal's number (:mod:`servo_sim.termination`). Anything
else is a bug: a traceback and exit 1.
"""

from __future__ import annotations

from controllers.errors import ControllersError
from motor_sim.errors import MotorSimError

#: Exit code of a user error (bad input): one line on stderr, no traceback.
USER_ERROR = 2
#: Exit code after Ctrl-C, as a shell reports SIGINT.
INTERRUPTED = 130
#: Exit code after SIGTERM (``timeout``, systemd, docker), as a shell reports it.
TERMINATED = 143
#: Exit code after SIGHUP (the terminal closed), as a shell reports it.
HUNG_UP = 129


class ServoSimError(Exception):
    """Base class of the errors of ``servo_sim`` that name a wrong input."""


class DomainError(ServoSimError, ValueError):
    """A requested ROS domain id is out of range or taken, or none is free."""


#: Every user error of the three packages: what the CLI and the node mains report in one line.
USER_ERRORS: tuple[type[Exception], ...] = (MotorSimError, ControllersError, ServoSimError)
