"""The ``main()`` every node shares: init, build, spin, and a clean shutdown on the way out.

SIGINT (Ctrl-C) shuts rclpy down at once, as rclpy does. SIGTERM asks the node to stop
gracefully (``node.stop_requested``): it finishes the current step, publishes its report and
waits for it to be acknowledged, which is how ``servo-sim run`` stops a run early.

When ``spin`` returns, the node's work is done: it says so on stdout (``node_finished``), so
``servo-sim run`` can stop a node whose teardown hangs without failing the run. ``spin`` must
leave its executor through :func:`motor_sim.ros.executors.spinning`, so the node is destroyed
only once no executor holds it. From there the process only ends (:mod:`motor_sim.ros.teardown`):
a signal ends it at once, the participant's listener is detached with a bounded wait
(:mod:`motor_sim.ros.participant_teardown`: rmw's unbounded one could spin for minutes), and once
torn down it exits without the interpreter's finalization.
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from motor_sim import run_events
from motor_sim.errors import MotorSimError
from motor_sim.ros import affinity, participant_teardown, teardown

USER_ERROR = 2
#: Directory to write each node's cProfile of its spin to (unset: no profile).
PROFILE_VARIABLE = "SERVO_SIM_PROFILE"


def run_node(
    name: str,
    build: Callable[[], Any],
    spin: Callable[[Any], None],
    args: list[str] | None = None,
    user_errors: tuple[type[Exception], ...] = (MotorSimError,),
    end_process: bool = True,
) -> int:
    """Build a node and spin it; a configuration error (a parameter rclpy refuses, or one of
    ``user_errors``: the roots of the packages the node uses) prints one line and exits 2.
    Anything else is a bug and propagates with its traceback. The process ends with the exit
    code once the node is torn down (``end_process=False``: the code is returned instead)."""
    affinity.apply_from_environment(name)  # before rclpy starts the DDS threads
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.SIGINT)
    if end_process:
        teardown.final_process()
    node = None
    code = 0
    try:
        node = build()
        signal.signal(signal.SIGTERM, lambda signum, frame: setattr(node, "stop_requested", True))
        _spin_profiled(spin, node, name)
        run_events.emit(run_events.NODE_FINISHED, node=name)
    except (InvalidParameterValueException, InvalidParameterTypeException, *user_errors) as err:
        print(f"{name}: {err}", file=sys.stderr)
        code = USER_ERROR
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        teardown.begin()  # also when spin never reached its executor (an error, a signal)
        if node is not None:
            # rmw's own wait for the participant's listener can livelock (participant_teardown)
            participant_teardown.detach_listener(node)
            node.destroy_node()
        # try_shutdown also when a signal already shut the context down: it uninstalls rclpy's
        # signal handlers (and their thread); destroying the context deletes the DDS participant.
        rclpy.try_shutdown()
        rclpy.get_default_context().destroy()
    if end_process:
        teardown.end(code)
    return code


def _spin_profiled(spin: Callable[[Any], None], node: Any, name: str) -> None:
    """``spin(node)``; with ``SERVO_SIM_PROFILE=DIR`` under cProfile, written to DIR/<name>.prof
    (the benchmarks' breakdown of a lockstep step, BENCHMARKS.md section 3)."""
    out = os.environ.get(PROFILE_VARIABLE)
    if not out:
        spin(node)
        return
    import cProfile

    profile = cProfile.Profile()
    try:
        profile.runcall(spin, node)
    finally:
        profile.dump_stats(os.path.join(out, f"{name}.prof"))
