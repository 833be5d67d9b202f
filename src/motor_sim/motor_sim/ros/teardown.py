"""A node process's last phase: once its node leaves its executor, the process only ends.

Measured beside a CPU hog (load 20 on 2 cores), a controller process took 4-14 s to exit *after*
its node was destroyed and rclpy shut down (0.05-0.16 s with ``os._exit``): the interpreter's
finalization, a garbage collection of ~1600 modules (numpy, scipy, python-control) in C, outlasted
the run's EXIT_GRACE, so the run had to stop the node. So a node process (:func:`final_process`,
set by ``run_node``):

- from the moment its node leaves its executor (:func:`begin`, called by
  :func:`motor_sim.ros.executors.release`) takes SIGINT and SIGTERM with their default action:
  the process ends at once wherever it is, instead of a KeyboardInterrupt that would abort the
  teardown half-way (the executor not shut down, the node not destroyed, rclpy not shut down);
- prints every thread's stack to its log when the teardown takes over :data:`REPORT` s;
- once torn down (node destroyed, context shut down and destroyed: its DDS participant is gone),
  ends with ``os._exit`` (:func:`end`), skipping the interpreter's finalization.

The recorder, which closes its bag after leaving its executor, enters this phase (final_process,
begin, end) once the bag is closed; the CLI, the lab and the tools are unaffected.
"""

from __future__ import annotations

import contextlib
import faulthandler
import os
import signal
import sys
import threading
from typing import NoReturn

#: s of teardown after which the node's stacks go to its log (and again every REPORT s).
REPORT = 3.0

_final = False
_begun = False


def show_crash_stacks() -> None:
    """A crash in native code (a segfault in the middleware) prints every thread's Python stack
    to the node's stderr, its log in a run, instead of leaving only an exit code (rclpy's
    EventsExecutor turns this on; nodes on the SingleThreadedExecutor need it too)."""
    faulthandler.enable(all_threads=True)


def final_process() -> None:
    """This process ends when its node is torn down (``run_node`` calls it after init); its
    crashes show their stacks (:func:`show_crash_stacks`)."""
    global _final
    _final = True
    show_crash_stacks()


def begin() -> None:
    """The node's work is over: signals now end the process, a slow teardown shows its stacks."""
    global _begun
    if not _final or _begun:
        return
    _begun = True
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    faulthandler.dump_traceback_later(REPORT, repeat=True, file=sys.stderr)


def end(code: int) -> NoReturn:
    """End the torn-down process with ``code`` now, without the interpreter's finalization."""
    faulthandler.cancel_dump_traceback_later()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe: nothing to flush to
            stream.flush()
    os._exit(code)
