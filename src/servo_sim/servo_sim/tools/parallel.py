"""Independent work of ``servo-sim reproduce`` (in-process runs, study runs, figures) spread over
the machine's cores in forked worker processes, or run in line where that is not possible.

Every task is a pure function of its arguments that writes its own files, so the outputs do not
depend on the number of workers (``tests/test_reproduce.py`` compares 1 and 2). Workers are
forked only while rclpy is not loaded in this process (forking a live DDS participant is
unsafe); ``$SERVO_SIM_WORKERS`` sets their number (default: the cores this process may use,
``1`` runs everything in line).
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import Any

WORKERS_ENV = "SERVO_SIM_WORKERS"


class InlineExecutor(Executor):
    """Runs each task when it is submitted, in this process."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as err:  # handed to the caller by future.result(), as a pool does
            future.set_exception(err)
        return future


def workers() -> int:
    """Worker processes to use: ``$SERVO_SIM_WORKERS`` or the cores available to this process."""
    value = os.environ.get(WORKERS_ENV, "")
    if value:
        try:
            return max(1, int(value))
        except ValueError:
            from servo_sim.errors import ServoSimError

            raise ServoSimError(f"${WORKERS_ENV} = {value!r}: expected a whole number") from None
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def executor(count: int | None = None) -> Executor:
    """A pool of ``count`` (default :func:`workers`) forked processes, or an inline executor."""
    count = workers() if count is None else count
    forkable = "fork" in multiprocessing.get_all_start_methods() and "rclpy" not in sys.modules
    if count <= 1 or not forkable:
        return InlineExecutor()
    return ProcessPoolExecutor(count, mp_context=multiprocessing.get_context("fork"))
